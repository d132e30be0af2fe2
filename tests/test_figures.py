"""The main job: every curve at default settings against a tight independent reference."""

import numpy as np
import pytest

import rheoframe as rf
from rheoframe.cli import main
from rheoframe.figures import figure_data, protocol_data


@pytest.mark.slow
def test_default_figures_match_the_rtol_1e12_reference():
    """Default solver vs scipy Radau at rtol 1e-12 (same q formulation): 1e-6 relative
    wherever the stress exceeds 1e-8; gamma_c and G0 to 1e-6."""
    fast = {p.name: p for p in figure_data()}
    ref = {p.name: p for p in figure_data(solver=rf.Scipy("Radau", rtol=1e-12, atol=1e-20))}
    for name, panel in fast.items():
        x, *curves = panel.columns
        for col in curves:
            a, b = panel.columns[col], ref[name].columns[col]
            mask = np.abs(b) > 1e-8
            assert mask.any()
            rel = np.abs(a - b)[mask] / np.abs(b[mask])
            assert rel.max() < 1e-6, (name, col, rel.max())
        np.testing.assert_array_equal(panel.columns[x], ref[name].columns[x])
    gc = fast["fig1b_modulus_critical_strain"].columns
    assert np.all(np.isfinite(gc["gamma_c"])) and np.all(gc["gamma_c"] > 0)


def test_cli_writes_every_panel(tmp_path, capsys):
    assert main(["figures", "--out", str(tmp_path), "--n", "101"]) == 0
    out = capsys.readouterr().out
    assert str(tmp_path) in out and " s" in out
    csvs = sorted(tmp_path.glob("*.csv"))
    n_panels = len(figure_data(n=11)) + len(protocol_data())
    assert len(csvs) == n_panels and len(list(tmp_path.glob("*.png"))) == n_panels
    for csv in csvs:
        header = csv.read_text().splitlines()[0].split(",")
        data = np.loadtxt(csv, delimiter=",", skiprows=1)
        assert data.shape[1] == len(header) and header[0] in ("strain", "rate", "p0",
                                                              "amplitude", "time")
        assert np.all(np.isfinite(data))


@pytest.mark.slow
def test_a_warm_figures_process_does_no_sympy_work(tmp_path):
    import subprocess
    import sys

    code = ("import sys\nfrom rheoframe.cli import main\n"
            f"main(['figures', '--out', {str(tmp_path / 'out')!r}, '--n', '101'])\n"
            "print('sympy' in sys.modules)\n")
    env = {"RHEOFRAME_CACHE_DIR": str(tmp_path / "cache"), "PATH": "/usr/bin:/bin",
           "MPLBACKEND": "Agg"}
    runs = [subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                           env=env, check=True).stdout.split()[-1] for _ in range(2)]
    assert runs == ["True", "False"]
