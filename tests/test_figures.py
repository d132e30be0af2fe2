"""The main job: every curve at default settings against a tight independent reference,
and the figures' publication properties (size, formats, colours, labels, legends)."""

import struct

import numpy as np
import pytest
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.colors import rgb_to_hsv, to_rgb

import rheoframe as rf
from rheoframe import figures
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


def png_size(path):
    """(width, height) in pixels from the PNG header (IHDR chunk)."""
    head = path.read_bytes()[:24]
    assert head[:8] == b"\x89PNG\r\n\x1a\n", path
    return struct.unpack(">II", head[16:24])


def test_cli_writes_every_panel_at_print_resolution(tmp_path, capsys):
    assert main(["figures", "--out", str(tmp_path), "--n", "101"]) == 0
    out = capsys.readouterr().out
    assert str(tmp_path) in out and " s" in out
    csvs = sorted(tmp_path.glob("*.csv"))
    n_panels = len(figure_data(n=11)) + len(protocol_data())
    pngs = sorted(tmp_path.glob("*.png"))
    assert len(csvs) == n_panels and len(pngs) == n_panels + len(figures.LAYOUTS)
    assert {p.stem for p in pngs} == {c.stem for c in csvs} | set(figures.LAYOUTS)
    for png in pngs:            # >= 300 dpi at print size: 4.6 in wide -> 1380 px
        width, height = png_size(png)
        assert width >= 1200 and width == round(figures.PANEL_SIZE[0] * 300), (png, width)
    for csv in csvs:
        header = csv.read_text().splitlines()[0].split(",")
        data = np.loadtxt(csv, delimiter=",", skiprows=1)
        assert data.shape[1] == len(header) and header[0] in ("strain", "rate", "p0",
                                                              "amplitude", "time")
        assert np.all(np.isfinite(data))


@pytest.mark.slow
def test_cli_writes_pdf(tmp_path):
    assert main(["figures", "--out", str(tmp_path), "--n", "11", "--format", "pdf"]) == 0
    pdfs = list(tmp_path.glob("*.pdf"))
    assert len(pdfs) == len(list(tmp_path.glob("*.csv"))) + len(figures.LAYOUTS)
    assert not list(tmp_path.glob("*.png"))
    assert all(p.read_bytes()[:5] == b"%PDF-" for p in pdfs)


def small_panels():
    x = np.linspace(0.0, 1.0, 5)
    return [figures.Panel("a", "a", {"x": x, "p0=3.50": x, "p0=3.55": 2 * x}, "x", "y",
                          p0={"p0=3.50": 3.50, "p0=3.55": 3.55})]


@pytest.mark.parametrize("dpi", [72, 150])
def test_dpi_sets_the_pixel_width_and_svg_is_vector(tmp_path, monkeypatch, dpi):
    monkeypatch.setattr(figures, "figure_data", lambda n: small_panels())
    monkeypatch.setattr(figures, "protocol_data", lambda: [])
    figures.write_figures(tmp_path, dpi=dpi)
    assert png_size(tmp_path / "a.png")[0] == round(figures.PANEL_SIZE[0] * dpi)
    figures.write_figures(tmp_path / "svg", fmt="svg")
    text = (tmp_path / "svg" / "a.svg").read_text()
    assert text.lstrip().startswith("<?xml") and "<svg" in text and "<image" not in text


@pytest.mark.parametrize("kwargs, error", [({"fmt": "jpg"}, ValueError),
                                           ({"dpi": 10}, ValueError),
                                           ({"dpi": 300.0}, TypeError)])
def test_bad_output_options_are_refused_before_any_work(tmp_path, kwargs, error):
    with pytest.raises(error, match="fmt|dpi"):
        figures.write_figures(tmp_path / "never", **kwargs)
    assert not (tmp_path / "never").exists()


@pytest.mark.parametrize("argv", [["--format", "jpg"], ["--dpi", "10"], ["--n", "1"]])
def test_cli_refuses_bad_options(argv, capsys):
    with pytest.raises(SystemExit):
        main(["figures", *argv])
    assert "figures" in capsys.readouterr().err


def test_paper_colour_coding():
    """Fig. 2 caption: p0 = 3.50, 3.55, 3.60 ... 4.00 in black, red, green ... orange,
    p0* = 3.85 in purple; every p0 its own colour."""
    hsv = {p0: rgb_to_hsv(to_rgb(figures.p0_colour(p0))) for p0 in figures.FIG2_P0}
    assert hsv[3.50][2] == 0                                           # black
    assert hsv[3.55][0] < 0.03 or hsv[3.55][0] > 0.97                   # red
    assert abs(hsv[3.60][0] - 1 / 3) < 0.05                             # green
    assert 0.72 < hsv[3.85][0] < 0.85 and hsv[3.85][1] > 0.5            # purple
    assert 0.05 < hsv[4.00][0] < 0.12 and hsv[4.00][1] > 0.8            # orange
    colours = [figures.p0_colour(p0) for p0 in figures.FIG1_P0.tolist()
               + figures.FIG2_P0.tolist()]
    assert len(set(colours)) == len(set(figures.FIG1_P0) | set(figures.FIG2_P0))
    for bad in (3.62, 3.45, 4.15, float("nan")):
        with pytest.raises(ValueError, match="p0"):
            figures.p0_colour(bad)


def test_one_colour_per_p0_shared_by_storage_and_loss_moduli():
    sweep = {p.name: p for p in protocol_data()}["oscillatory_amplitude_sweep"]
    fig = figures.plot_panel(sweep)
    lines = {line.get_label(): line for line in fig.axes[0].get_lines()}
    for p0 in figures.PROTOCOL_P0:
        storage, loss = lines[f"{p0:.2f}, G\u2032"], lines[f"{p0:.2f}, G\u2033"]
        assert storage.get_color() == loss.get_color() == figures.p0_colour(p0)
        assert storage.get_linestyle() != loss.get_linestyle()
    assert len({line.get_color() for line in lines.values()}) == len(figures.PROTOCOL_P0)


def overlaps(a, b):
    return a.x0 < b.x1 and b.x0 < a.x1 and a.y0 < b.y1 and b.y0 < a.y1


def test_labels_are_mathtext_with_units_and_legends_are_off_the_data():
    paper = figure_data(n=11)
    panels = paper + protocol_data()
    stacks = [figures.plot_stack(stem, ps) for stem, ps in figures.layouts(paper).items()]
    assert len(stacks) == 3 and all(len(f.axes) == 3 for f in stacks)
    for fig in [figures.plot_panel(p) for p in panels] + stacks:
        renderer = FigureCanvasAgg(fig).get_renderer()
        for ax in fig.axes:
            for label in (ax.get_xlabel(), ax.get_ylabel()):
                if label:
                    assert "$" in label and ("units of" in label or "dimensionless" in label)
            legend = ax.get_legend()
            if legend is not None:
                box = legend.get_window_extent(renderer)
                for other in fig.axes:                   # off every axes of the figure
                    assert not overlaps(box, other.get_window_extent(renderer)), ax.get_title()
    # every panel with several p0 curves has a legend
    assert all(figures.plot_panel(p).axes[0].get_legend() is not None for p in panels
               if len(p.columns) > 2)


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
