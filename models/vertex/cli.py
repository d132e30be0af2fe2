"""``rheoframe vertex``: shear startup and quasistatic shear of the vertex model (CSV + PNG)."""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from rheoframe.flow import Flow
from rheoframe.response import Response

__all__ = ["add_subparser", "run"]


def add_subparser(subparsers: argparse._SubParsersAction) -> argparse.ArgumentParser:
    """Add the ``vertex`` command (``startup``, ``quasistatic``) to an argparse subparsers set."""
    vertex = subparsers.add_parser("vertex", help="vertex-model simulations (CSV + PNG)")
    modes = vertex.add_subparsers(dest="mode", required=True)
    for mode, text in (
        ("startup", "shear startup at constant rate"),
        ("quasistatic", "athermal quasistatic shear (FIRE)"),
    ):
        p = modes.add_parser(mode, help=text)
        p.add_argument("--cells", type=int, default=256, help="number of cells (default 256)")
        p.add_argument("--p0", type=float, default=3.8, help="target shape index (default 3.8)")
        p.add_argument("--strain", type=float, default=2.0, help="final strain (default 2)")
        p.add_argument("--seed", type=int, default=0, help="tiling seed (default 0)")
        p.add_argument("--out", default="out", help="output directory (default: out)")
        if mode == "startup":
            p.add_argument("--rate", type=float, default=1e-2, help="shear rate (default 1e-2)")
            p.add_argument("--n", type=int, default=101, help="number of outputs (default 101)")
            p.add_argument("--checkpoint", default=None, help="checkpoint file (.npz)")
            p.add_argument("--resume", action="store_true", help="resume from --checkpoint")
        else:
            p.add_argument("--step", type=float, default=0.01, help="strain step (default 0.01)")
        p.add_argument("--quiet", action="store_true", help="no progress bar")
        p.set_defaults(func=run)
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


def run(args: argparse.Namespace) -> tuple[Path, Path]:
    """Run ``rheoframe vertex startup|quasistatic``; returns the CSV and PNG paths."""
    from .model import VertexModel
    from .quasistatic import QuasistaticShear

    model = VertexModel(args.p0, n_cells=args.cells, seed=args.seed)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    if args.mode == "startup":
        if not args.rate > 0:
            raise SystemExit(f"--rate must be > 0, got {args.rate}")
        times = np.linspace(0.0, args.strain, args.n) / args.rate
        response = model.respond(
            Flow.simple_shear(args.rate),
            times,
            progress=not args.quiet,
            checkpoint=args.checkpoint,
            resume=args.resume,
        )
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
