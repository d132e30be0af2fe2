"""``rheoframe vertex``: shear startup and quasistatic shear of the vertex model (CSV + PNG).

Bad flags are argparse errors (one line naming the flag, exit status 2), checked before any
simulation starts: ``--strain``, ``--rate``, ``--step`` finite and > 0, ``--n >= 2``,
``--cells >= 16``, a writable ``--checkpoint``, ``--resume`` only with an existing
``--checkpoint`` (which is read and validated first; what it resumes is printed).
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path

import numpy as np

from rheoframe.flow import Flow
from rheoframe.response import Response

__all__ = ["add_subparser", "run"]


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
    """Add the ``vertex`` command (``startup``, ``quasistatic``) to an argparse subparsers set."""
    vertex = subparsers.add_parser("vertex", help="vertex-model simulations (CSV + PNG)")
    modes = vertex.add_subparsers(dest="mode", required=True)
    for mode, text in (
        ("startup", "shear startup at constant rate"),
        ("quasistatic", "athermal quasistatic shear (FIRE)"),
    ):
        p = modes.add_parser(mode, help=text)
        p.add_argument("--cells", type=_int_at_least(16), default=256,
                       help="number of cells (>= 16, default 256)")  # fmt: skip
        p.add_argument("--p0", type=_positive_float, default=3.8,
                       help="target shape index (default 3.8)")  # fmt: skip
        p.add_argument("--strain", type=_positive_float, default=2.0,
                       help="final strain (> 0, default 2)")  # fmt: skip
        p.add_argument("--seed", type=_int_at_least(0), default=0, help="tiling seed (default 0)")
        p.add_argument("--out", default="out", help="output directory (default: out)")
        if mode == "startup":
            p.add_argument("--rate", type=_positive_float, default=1e-2,
                           help="shear rate (> 0, default 1e-2)")  # fmt: skip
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

    fig, axes = plt.subplots(3, 1, figsize=(5, 8), sharex=True)
    response.plot("shear_stress", ax=axes[0])
    response.plot("orientation_xy", ax=axes[1])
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


def run(args: argparse.Namespace) -> tuple[Path, Path]:
    """Run ``rheoframe vertex startup|quasistatic``; returns the CSV and PNG paths."""
    from .model import VertexModel
    from .quasistatic import QuasistaticShear

    if args.mode == "quasistatic" and args.step > args.strain:
        args.parser.error(f"--step must be <= --strain = {args.strain:g}, got {args.step:g}")
    if args.mode == "startup":
        _check_startup(args)
    out = Path(args.out)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        args.parser.error(f"--out: cannot create {out}: {exc.strerror}")
    model = VertexModel(args.p0, n_cells=args.cells, seed=args.seed)
    if args.mode == "startup":
        times = np.linspace(0.0, args.strain, args.n) / args.rate
        try:
            response = model.respond(
                Flow.simple_shear(args.rate),
                times,
                progress=not args.quiet,
                checkpoint=args.checkpoint,
                checkpoint_interval=args.checkpoint_interval,
                resume=args.resume,
            )
        except ValueError as exc:  # the checkpoint of another run
            if not args.resume:
                raise
            args.parser.error(f"--checkpoint: {exc}")
        title = f"vertex startup: p0 = {args.p0}, rate = {args.rate:g}, N_c = {args.cells}"
    else:
        response = QuasistaticShear(args.strain, args.step).run(model, progress=not args.quiet)
        title = f"vertex quasistatic: p0 = {args.p0}, N_c = {args.cells}"
    stem = out / f"vertex_{args.mode}"
    csv = response.to_csv(stem.with_suffix(".csv"))
    png = stem.with_suffix(".png")
    _plot(response, png, title)
    print(f"wrote {csv} and {png}")
    return csv, png
