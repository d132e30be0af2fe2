"""``rheoframe vertex``: shear startup, startup of planar extension (Kraynik-Reinelt box) and
quasistatic shear of the vertex model (CSV + PNG).

Bad flags are argparse errors (one line naming the flag, exit status 2), checked before any
simulation starts: ``--strain``, ``--rate``, ``--step`` finite and > 0, ``--n >= 2``,
``--cells >= 16`` (and small enough to fit in memory), output times that
``--strain / --rate`` and ``--n`` can represent, a writable ``--out`` directory and
``--checkpoint``, ``--resume`` only with an existing ``--checkpoint`` (which is read and
validated first; what it resumes is printed; one of another run is refused, naming the
flags that differ).

A run that stops part-way (a :class:`~rheoframe.models.vertex.dynamics.VertexRunError`, e.g.
``StepStallError``) ends in one line on stderr and exit status 2, after saving the outputs
reached where the full result would go, marked partial in the file names:
``OUT/vertex_<mode>.partial.csv`` and ``.partial.png`` (whose title says where and why the
run stopped).
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path

import numpy as np

from rheoframe.analysis.response import Response
from rheoframe.flow import Flow
from rheoframe.validation import writable_directory

__all__ = ["add_subparser", "run"]

#: The flag of each setting a checkpoint's run is compared on (``--resume``).
FLAGS = {"p0": "--p0", "n_cells": "--cells", "seed": "--seed", "flow.rate": "--rate",
         "times": "--strain/--n/--rate"}


def _positive_float(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not (math.isfinite(value) and value > 0):
        raise argparse.ArgumentTypeError(f"must be a finite number > 0, got {text!r}")
    return value


def _int_at_least(low: int):
    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected an integer, got {text!r}") from None
        if value < low:
            raise argparse.ArgumentTypeError(f"must be an integer >= {low}, got {text!r}")
        return value

    return parse


def _seconds(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not (math.isfinite(value) and value >= 0):
        raise argparse.ArgumentTypeError(f"must be a finite number of seconds >= 0, got {text!r}")
    return value


def add_subparser(subparsers: argparse._SubParsersAction) -> argparse.ArgumentParser:
    """Add the ``vertex`` command (``startup``, ``extension``, ``quasistatic``) to an argparse
    subparsers set.
    """
    vertex = subparsers.add_parser("vertex", help="vertex-model simulations (CSV + PNG)")
    modes = vertex.add_subparsers(dest="mode", required=True)
    for mode, text in (
        ("startup", "shear startup at constant rate"),
        ("extension", "startup of planar extension at constant rate (Kraynik-Reinelt box)"),
        ("quasistatic", "athermal quasistatic shear (FIRE)"),
    ):
        p = modes.add_parser(mode, help=text)
        p.add_argument("--cells", type=_int_at_least(16), default=256,
                       help="number of cells (>= 16, default 256)")  # fmt: skip
        p.add_argument("--p0", type=_positive_float, default=3.8,
                       help="target shape index (default 3.8)")  # fmt: skip
        p.add_argument("--strain", type=_positive_float, default=2.0,
                       help="final strain, Hencky strain for extension (> 0, default 2)")
        p.add_argument("--seed", type=_int_at_least(0), default=0, help="tiling seed (default 0)")
        p.add_argument("--out", default="out", help="output directory (default: out)")
        if mode != "quasistatic":
            p.add_argument("--rate", type=_positive_float, default=1e-2,
                           help="shear rate, or extension rate e (v_x = e x, v_y = -e y) "
                                "(> 0, default 1e-2)")  # fmt: skip
            p.add_argument("--n", type=_int_at_least(2), default=101,
                           help="number of outputs (>= 2, default 101)")  # fmt: skip
            p.add_argument("--checkpoint", default=None, help="checkpoint file (.npz)")
            p.add_argument("--checkpoint-interval", type=_seconds, default=60.0,
                           help="wall seconds between checkpoints (default 60)")  # fmt: skip
            p.add_argument("--resume", action="store_true",
                           help="resume from the existing --checkpoint file")  # fmt: skip
        else:
            p.add_argument("--step", type=_positive_float, default=0.01,
                           help="strain step (> 0, default 0.01)")  # fmt: skip
        p.add_argument("--quiet", action="store_true", help="no progress bar")
        p.set_defaults(func=run, parser=p)
    return vertex


def _plot(response: Response, path: Path, title: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    extension = response.flow.get("kind") == "planar_extension"
    fig, axes = plt.subplots(3, 1, figsize=(5, 8), sharex=True)
    response.plot("first_normal_stress_difference" if extension else "shear_stress", ax=axes[0])
    response.plot("orientation_xx" if extension else "orientation_xy", ax=axes[1])
    response.plot("perimeter", ax=axes[2])
    axes[0].set_title(title)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def _check_startup(args: argparse.Namespace) -> None:
    """Checkpoint and resume checks, before anything is simulated (argparse errors)."""
    from .checkpoint import CheckpointError, check_writable, load_checkpoint

    error = args.parser.error
    if args.resume and args.checkpoint is None:
        error("--resume needs --checkpoint FILE")
    if args.checkpoint is None:
        return
    if args.resume:
        if not Path(args.checkpoint).exists():
            error(f"--resume: checkpoint {args.checkpoint} does not exist")
        try:
            _, time, records, header = load_checkpoint(args.checkpoint)
        except CheckpointError as exc:
            error(f"--checkpoint: {exc}")
        done, total = header["counters"][2], len(header["times"])
        strain = float(records["strain"][-1]) if done else 0.0
        print(f"resuming {args.checkpoint}: t = {time:.6g}, {done} of {total} outputs "
              f"recorded (strain {strain:.4g} at the last output)")  # fmt: skip
    try:
        check_writable(args.checkpoint)
    except CheckpointError as exc:
        error(f"--checkpoint: {exc}")


def _startup_times(args: argparse.Namespace) -> np.ndarray:
    """The output times of ``startup``, refused (argparse error) unless representable."""
    with np.errstate(over="ignore"):
        times = np.linspace(0.0, args.strain, args.n) / args.rate
    if not (np.all(np.isfinite(times)) and np.all(np.diff(times) > 0)):
        args.parser.error(f"--strain {args.strain:g} / --rate {args.rate:g} with --n {args.n} "
                          f"gives output times that are not finite and increasing")
    return times


def _model(args: argparse.Namespace):
    """The :class:`VertexModel` of the flags (its refusals are argparse errors)."""
    from .model import VertexModel

    try:
        return VertexModel(args.p0, n_cells=args.cells, seed=args.seed)
    except (TypeError, ValueError) as exc:
        flag = "--cells" if "n_cells" in str(exc) else "--p0"
        args.parser.error(f"{flag}: {exc}")


def _simulate(args: argparse.Namespace, model, times: np.ndarray | None) -> Response:
    """The run the flags describe."""
    from .quasistatic import QuasistaticShear
    from .run import ResumeMismatch

    if times is None:
        return QuasistaticShear(args.strain, args.step).run(model, progress=not args.quiet)
    flow = Flow.planar_extension if args.mode == "extension" else Flow.simple_shear
    try:
        return model.respond(
            flow(args.rate),
            times,
            progress=not args.quiet,
            checkpoint=args.checkpoint,
            checkpoint_interval=args.checkpoint_interval,
            resume=args.resume,
        )
    except ResumeMismatch as exc:  # the checkpoint of another run
        flags = ", ".join(dict.fromkeys(FLAGS.get(d, d) for d in exc.differences))
        args.parser.error(f"--checkpoint: {exc}; differing flags: {flags}")


def _title(args: argparse.Namespace) -> str:
    if args.mode != "quasistatic":
        return f"vertex {args.mode}: p0 = {args.p0}, rate = {args.rate:g}, N_c = {args.cells}"
    return f"vertex quasistatic: p0 = {args.p0}, N_c = {args.cells}"


def _save(response: Response, out: Path, name: str, title: str) -> tuple[Path, Path]:
    """Write ``out/<name>.csv`` and ``out/<name>.png``."""
    csv = response.to_csv(out / f"{name}.csv")
    png = out / f"{name}.png"
    _plot(response, png, title)
    return csv, png


def _stopped(args: argparse.Namespace, out: Path, exc: Exception) -> str:
    """Save a stopped run's partial response (if any); the one-line message to exit with."""
    what = f"{type(exc).__name__}: {' '.join(str(exc).split())}"
    partial = getattr(exc, "partial", None)
    if partial is None:
        return f"{what}; no output was reached, nothing was saved"
    strain = float(partial.strain[-1])
    title = f"PARTIAL (stopped by {type(exc).__name__} after strain {strain:.4g})\n{_title(args)}"
    csv, png = _save(partial, out, f"vertex_{args.mode}.partial", title)
    return (f"{what}; the {partial.strain.size} outputs reached (up to strain {strain:.4g}) "
            f"are saved in {csv} and {png}")


def run(args: argparse.Namespace) -> tuple[Path, Path]:
    """Run ``rheoframe vertex startup|extension|quasistatic``; returns the CSV and PNG paths.

    Raises
    ------
    SystemExit
        With a one-line message (status 2 under ``rheoframe``) after a bad flag, or when the
        run stops part-way; the outputs reached are then saved as
        ``OUT/vertex_<mode>.partial.csv`` and ``.partial.png``.
    """
    from .dynamics import VertexRunError

    if args.mode == "quasistatic" and args.step > args.strain:
        args.parser.error(f"--step must be <= --strain = {args.strain:g}, got {args.step:g}")
    if args.mode == "quasistatic" and not math.isfinite(args.strain / args.step):
        args.parser.error(f"--strain {args.strain:g} / --step {args.step:g} overflows")
    times = None if args.mode == "quasistatic" else _startup_times(args)
    model = _model(args)
    if times is not None:
        _check_startup(args)
    try:
        out = writable_directory(args.out, f"--out {args.out}")
    except OSError as exc:
        args.parser.error(str(exc))
    try:
        response = _simulate(args, model, times)
    except VertexRunError as exc:
        raise SystemExit(_stopped(args, out, exc)) from None
    csv, png = _save(response, out, f"vertex_{args.mode}", _title(args))
    print(f"wrote {csv} and {png}")
    return csv, png
