"""Why the fitted continuum parameters sit where they do: refits of the committed vertex data
of ``rheoframe paper`` (``OUT/data``) with the data or the freedoms changed one at a time.

Each variant is :func:`~rheoframe.apps.paper.fit_continuum` with some observables or curves
left out, some parameters held at the paper's values, or more parameters free; comparing
their parameters and reduced chi-squares says which data set ``alpha`` and ``beta`` and
whether the paper's values are compatible with the vertex data.  The run is resumable: the
JSON file is rewritten after each variant and finished variants are not refitted.

``python -m rheoframe.apps.paper_variants DATA --json FILE [--only NAME ...]``.
"""

from __future__ import annotations

import argparse
import json
import time
from dataclasses import replace
from pathlib import Path

from rheoframe.apps.paper import PAPER_VALUES, fit_continuum
from rheoframe.apps.paper_data import load_data

__all__ = ["VARIANTS", "refit_variants", "table", "main"]

#: Name -> what changes from the default fit (keywords of ``fit_continuum`` and settings).
VARIANTS: dict[str, dict] = {
    "baseline": {},
    "no_orientation": {"observables": ("shear_stress", "perimeter")},
    "stress_only": {"observables": ("shear_stress",)},
    "startup_only": {"kinds": ("startup",)},
    "flow_only": {"kinds": ("flow",)},
    "paper_alpha_beta_tau_p": {"hold": {k: PAPER_VALUES[k] for k in ("alpha", "beta", "tau_p")}},
    "joint_p0_star_free_tau0": {"settings": {"joint_p0_star": True, "vary_time_scale": True}},
}


def _record(result, seconds: float) -> dict:
    return {"reduced_chi2": float(result.chi2 / result.dof), "dof": int(result.dof),
            "seconds": round(seconds, 1),
            "parameters": {n: {"value": float(v), "error": float(e)}
                           for n, v, e in zip(result.names, result.values, result.errors,
                                              strict=True)}}


def refit_variants(data: str | Path, path: str | Path, names: list[str] | None = None,
                   starts: int = 3) -> dict:
    """Refit the data in directory ``data`` (``rheoframe paper``'s ``OUT/data``) under each
    variant of :data:`VARIANTS` (or those in ``names``); returns and writes ``{name:
    record}`` to the JSON file ``path``, each record with ``reduced_chi2``, ``dof``,
    ``seconds`` (wall time of the fit) and ``parameters`` (``{name: {value, error}}``).
    Variants already in ``path`` are kept, not refitted.
    """
    names = list(VARIANTS) if names is None else names
    unknown = [n for n in names if n not in VARIANTS]
    if unknown:
        raise ValueError(f"refit_variants: unknown variant(s) {unknown}; known: {list(VARIANTS)}")
    curves, settings, _ = load_data(data)
    path = Path(path)
    done = json.loads(path.read_text()) if path.exists() else {}
    for name in names:
        if name in done:
            continue
        options = dict(VARIANTS[name])
        variant_settings = replace(settings, **options.pop("settings", {}))
        t0 = time.perf_counter()
        _, result = fit_continuum(curves, variant_settings, starts=starts, **options)
        done[name] = _record(result, time.perf_counter() - t0)
        path.write_text(json.dumps(done, indent=1) + "\n")
    return {n: done[n] for n in names}


def table(records: dict) -> str:
    """A Markdown table of the variants: reduced chi-square and every parameter +- error."""
    columns = ["p0_star", "alpha", "beta", "tau_p", "C", "orientation_scale", "tau0"]
    lines = ["| variant | reduced chi2 | " + " | ".join(columns) + " |",
             "|---" * (len(columns) + 2) + "|"]
    for name, rec in records.items():
        cells = []
        for c in columns:
            p = rec["parameters"].get(c)
            held = VARIANTS[name].get("hold", {})
            cells.append(f"{held[c]:g} (held)" if p is None and c in held else
                         "-" if p is None else f"{p['value']:.3g} ± {p['error']:.2g}")
        lines.append(f"| {name} | {rec['reduced_chi2']:.2f} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    """``python -m rheoframe.apps.paper_variants DATA --json FILE [--only NAME ...]``."""
    parser = argparse.ArgumentParser(prog="python -m rheoframe.apps.paper_variants",
                                     description="refit rheoframe paper's vertex data under "
                                                 "variants of the fit")
    parser.add_argument("data", help="the data directory of a rheoframe paper run (OUT/data)")
    parser.add_argument("--json", required=True, help="results (resumable)")
    parser.add_argument("--only", nargs="+", choices=list(VARIANTS), help="these variants")
    parser.add_argument("--table", help="also write a Markdown table here")
    args = parser.parse_args(argv)
    records = refit_variants(args.data, args.json, args.only)
    text = table(records)
    print(text, end="")
    if args.table:
        Path(args.table).write_text(text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
