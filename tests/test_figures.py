"""The main job: every curve at default settings against a tight independent reference,
and the figures' publication properties (size, formats, colours, labels, legends)."""

import struct

import numpy as np
import pytest
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.colors import rgb_to_hsv, to_rgb

import rheoframe as rf
from rheoframe.apps import figures, palette
from rheoframe.apps.cli import main
from rheoframe.apps.figures import figure_data, protocol_data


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
    monkeypatch.setattr(figures, "figure_data", lambda n, progress: small_panels())
    monkeypatch.setattr(figures, "protocol_data", lambda progress: [])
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
    assert [figures.p0_colour(p0) for p0 in palette.PAPER_P0] == list(palette.PAPER_COLOURS)
    for bad in (float("nan"), float("inf")):
        with pytest.raises(ValueError, match="p0"):
            figures.p0_colour(bad)


def distance(a, b):
    return float(np.abs(np.subtract(to_rgb(a), to_rgb(b))).max())


def test_one_continuous_colour_map_through_the_papers_colours():
    """Off the paper's values every p0 still gets a colour of its own (3.62 is neither
    3.60's green nor 3.65's blue), continuously: close p0, close colours."""
    colour = figures.p0_colour
    assert colour(3.62) not in (colour(3.60), colour(3.65))
    assert distance(colour(3.62), colour(3.60)) > 0.1
    fine = np.round(np.arange(3.30, 4.5001, 0.01), 2)
    assert len({colour(p) for p in fine}) == fine.size               # every 0.01 its own
    for p0 in (3.30, 3.50, 3.52, 3.60, 3.85, 4.00, 4.10, 4.40):      # continuous
        assert distance(colour(p0), colour(p0 + 1e-4)) < 0.01
        assert distance(colour(p0), colour(p0 - 1e-4)) < 0.01
    assert colour(3.6 + 1e-12) == colour(3.60)                      # rounding error
    assert colour(np.float64(3.55)) == colour(3.55) == palette.PAPER_COLOURS[1]


def test_figures_and_paper_use_the_same_colours():
    from rheoframe.apps import paper

    for p0 in (*palette.PAPER_P0, 3.62, 3.47, 4.3):
        assert paper.p0_colour(p0) == figures.p0_colour(p0) == palette.p0_colour(p0)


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


@pytest.fixture(scope="module")
def paper_panels():
    return figure_data(n=101)


def test_labels_are_mathtext_with_units_and_legends_are_off_the_data(paper_panels):
    paper = paper_panels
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
                    if other is not ax and other.get_legend() is not None:   # and legends
                        assert not overlaps(box, other.get_legend().get_window_extent(
                            renderer)), ax.get_title()
    # every panel with several p0 curves has a legend
    assert all(figures.plot_panel(p).axes[0].get_legend() is not None for p in panels
               if len(p.columns) > 2)


def test_a_warm_figures_process_does_no_sympy_work(tmp_path):
    """After one figures run (in this process, into the session's cache: cold or warm), a new
    process makes every figure from the cache without importing sympy.  (A cold run's
    message is tested in ``test_a_cold_cli_run_says_it_derives_and_compiles``.)"""
    import os
    import subprocess
    import sys

    assert main(["figures", "--out", str(tmp_path / "first"), "--n", "101"]) == 0
    code = ("import sys\nfrom rheoframe.apps.cli import main\n"
            f"main(['figures', '--out', {str(tmp_path / 'out')!r}, '--n', '101'])\n"
            "print('sympy' in sys.modules)\n")
    env = {"RHEOFRAME_CACHE_DIR": os.environ["RHEOFRAME_CACHE_DIR"], "PATH": "/usr/bin:/bin",
           "MPLBACKEND": "Agg"}
    run = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         env=env, check=True)
    assert run.stdout.split()[-1] == "False"
    assert "sympy" not in run.stderr and "Fig. 1a" in run.stderr


def shown_colours(fig, ax, colours, tol=0.12):
    """How many pixels inside ``ax`` (not its legend) have each colour."""
    canvas = FigureCanvasAgg(fig)
    canvas.draw()
    pixels = np.asarray(canvas.buffer_rgba())[..., :3] / 255.0
    box = ax.get_window_extent(canvas.get_renderer())
    height = pixels.shape[0]
    inside = pixels[int(height - box.y1) + 2:int(height - box.y0) - 2,
                    int(box.x0) + 2:int(box.x1) - 2]
    return {c: int(np.sum(np.abs(inside - to_rgb(c)).max(axis=-1) < tol)) for c in colours}


def test_coinciding_finds_which_curves_overlap_and_where():
    x = np.linspace(0.0, 1.0, 101)
    base = np.sin(3 * x)
    joins = np.where(x < 0.5, base + 0.5 * (0.5 - x), base)    # meets base at x = 0.5
    far = base + 1.0
    width = figures.COINCIDE_TOL * np.ptp([base, joins, far])
    j = int(np.argmax(0.5 * (0.5 - x) <= width))                # first sample within reach
    assert 0 < j < 50
    assert figures.coinciding([base, base + 1e-12, joins, far]) == [
        ((0, 1), 0, j), ((0, 1, 2), j, 101)]
    assert figures.coinciding([base, far]) == []
    # no chaining: 0.6 and 1.2 tolerances apart is one pair and a single curve
    zero, one = np.zeros(5), np.ones(5)
    step = figures.COINCIDE_TOL
    assert figures.coinciding([zero, zero + 0.6 * step, zero + 1.2 * step, one]) == [
        ((0, 1), 0, 5)]
    # on a log axis, what matters is the ratio
    small = np.full(5, 1e-3)
    assert figures.coinciding([small, 2 * small, one]) == [((0, 1), 0, 5)]
    assert figures.coinciding([small, 2 * small, one], log=True) == []
    assert figures.coinciding([small, small * (1 + 1e-6), one], log=True) == [
        ((0, 1), 0, 5)]


def coinciding_panel(distinct: bool):
    x = np.linspace(0.0, 10.0, 201)
    y = 1 - np.exp(-x)
    p0s = (3.50, 3.55, 3.60) + ((3.65,) if distinct else ())
    ys = [y] * 3 + ([y + 0.5] if distinct else [])
    return figures.Panel("same", "same", xlabel="x", ylabel="y",
                         **figures._curves("x", x, p0s, ys))


@pytest.mark.parametrize("distinct", [False, True])
def test_coinciding_curves_show_every_colour_and_the_legend_says_so(distinct):
    """Three identical curves: drawn plainly, only the last colour would show."""
    panel = coinciding_panel(distinct)
    fig = figures.plot_panel(panel)
    ax = fig.axes[0]
    colours = [figures.p0_colour(p) for p in (3.50, 3.55, 3.60)]
    counts = shown_colours(fig, ax, colours)
    assert min(counts.values()) > 0.3 * np.median(list(counts.values())), counts
    labels = [t.get_text() for t in ax.get_legend().get_texts()]
    assert labels[-1] == ("coinciding" if distinct else "all 3 coincide")
    assert labels[:-1] == [f"{p:.2f}" for p in panel.p0.values()]


@pytest.mark.parametrize("crossing", [False, True])
def test_distinct_and_crossing_curves_are_drawn_plainly(crossing):
    x = np.linspace(0.0, 1.0, 1001)
    ys = [x, 0.05 + 0.9 * x] if crossing else [x, x + 1]      # shallow: near for ~8 % of x
    if crossing:                            # within reach at a few samples only
        assert figures.coinciding(ys)
    panel = figures.Panel("apart", "apart", xlabel="x", ylabel="y",
                          **figures._curves("x", x, (3.5, 3.6), ys))
    ax = figures.plot_panel(panel).axes[0]
    assert len(ax.get_lines()) == 2
    assert [t.get_text() for t in ax.get_legend().get_texts()] == ["3.50", "3.60"]


def test_the_p0_independent_curves_of_figs_2_and_3_are_marked(paper_panels):
    """Fig. 2(b) and 3(b, c): the orientation (and the steady perimeter) does not depend on
    p0, so all eleven curves coincide; Fig. 2(c): the solids' perimeters coincide from rest,
    and every p0's after the overshoot."""
    panels = {p.name: p for p in paper_panels}
    k = len(figures.FIG2_P0)

    def curves(name):
        cols = panels[name].columns
        return [cols[c] for c in list(cols)[1:]], len(next(iter(cols.values())))

    for name in ("fig2_orientation", "fig3_orientation", "fig3_perimeter"):
        ys, n = curves(name)
        assert figures.coinciding(ys, log=panels[name].logy) == [(tuple(range(k)), 0, n)]
    ys, n = curves("fig2_perimeter")
    runs = figures.coinciding(ys)
    solids = tuple(i for i, p0 in enumerate(figures.FIG2_P0) if p0 <= 3.85)
    assert any(a == 0 and set(solids) <= set(m) for m, a, _ in runs)
    assert any(m == tuple(range(k)) and b == n for m, _, b in runs)
    colours = [figures.p0_colour(p) for p in figures.FIG2_P0]
    for stem in ("fig2_startup", "fig3_flow_curves"):
        fig = figures.plot_stack(stem, figures.layouts(paper_panels)[stem])
        ax = fig.axes[1]                                         # (b): the orientation
        assert [t.get_text() for t in ax.get_legend().get_texts()] == [f"all {k} coincide"]
        counts = shown_colours(fig, ax, colours)      # (anti-aliasing adds to some)
        assert min(counts.values()) > 0.3 * np.median(list(counts.values())), (stem, counts)


def test_figure_data_says_what_it_does_before_it_starts(monkeypatch):
    messages = []

    class Stop(Exception):
        pass

    class Startup:
        def __init__(self, *args, **kwargs):
            pass

        def run(self, *args, **kwargs):
            messages.append("run")
            raise Stop

    monkeypatch.setattr(figures, "Startup", Startup)
    with pytest.raises(Stop):
        figure_data(n=11, progress=messages.append)
    assert messages[0].startswith("Fig. 1a: shear startup") and messages[1] == "run"


def test_a_cold_cli_run_says_it_derives_and_compiles(tmp_path, monkeypatch, capsys):
    monkeypatch.setattr(figures, "figure_data", lambda n, progress: small_panels())
    monkeypatch.setattr(figures, "protocol_data", lambda progress: (progress("creep"), [])[1])
    cache_dir = tmp_path / "cache"
    cache_dir.mkdir()
    monkeypatch.setenv("RHEOFRAME_CACHE_DIR", str(cache_dir))
    assert main(["figures", "--out", str(tmp_path / "out"), "--dpi", "50"]) == 0
    err = capsys.readouterr().err.splitlines()
    assert "sympy" in err[0] and "numba" in err[0] and "first run" in err[0]
    assert all(line.startswith("rheoframe figures") for line in err), err
    assert "creep" in err[1] and "plotting" in err[2]
    (cache_dir / "rf_tissuemodel_0123abcd.py").write_text("CACHE_KEY = '0123abcd'\n")
    assert main(["figures", "--out", str(tmp_path / "out"), "--dpi", "50"]) == 0
    err = capsys.readouterr().err
    assert "sympy" not in err and "plotting" in err
