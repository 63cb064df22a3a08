"""The tuning's part of the benchmark page: its table and its curves (best cost per trial)."""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["box_table", "tuning_figure", "tuning_table"]


def tuning_table(presets_doc: Mapping[str, Any]) -> list[str]:
    """The tuning's table: parameters, costs, trials and stop per controller and seed."""
    lines = [
        "| robot | plant | controller | tuned parameters | best cost (seed) | for_robot cost | "
        "cost per seed | trials per seed | stopped by | at an edge of the box |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for p in presets_doc["presets"]:
        seeds = p.get("seeds", [p])
        lines.append(
            "| "
            + " | ".join(
                [
                    p["robot"],
                    p["plant"],
                    p["controller"],
                    str(len(p["params"])),
                    f"{p['cost']:.3f} ({p.get('seed', '-')})",
                    f"{p['for_robot_cost']:.3f}",
                    ", ".join(f"{s['cost']:.3f}" for s in seeds),
                    ", ".join(str(s["trials"]) for s in seeds),
                    ", ".join("plateau" if s.get("converged") else "budget" for s in seeds),
                    "; ".join(p.get("binds", [])) or "none",
                ]
            )
            + " |"
        )
    return lines


def box_table(presets_doc: Mapping[str, Any]) -> list[str]:
    """The boxes the presets were tuned in: per controller and parameter, its log-scaled
    range and start (a preset written before the boxes were recorded: today's box)."""
    from .families import family
    from .tune import BIND_FRACTION

    lines = [
        f"Tuning boxes (log-scaled; the start is the for_robot point). A parameter within "
        f"{BIND_FRACTION:.0%} of a box's log-width of an edge binds there (the last column "
        "above); a box that binds is widened in `ftc_pin/studies/benchmark/families.py` "
        "and the tuning rerun.",
        "",
        "| controller | parameter | low | high | start |",
        "|---|---|---|---|---|",
    ]
    seen: set[str] = set()
    for p in presets_doc["presets"]:
        name = p["controller"]
        if name in seen:
            continue
        seen.add(name)
        space = family(name).space
        box = p.get("box") or {k: v[:2] for k, v in space.items()}
        for k, (lo, hi) in box.items():
            start = space[k][2] if k in space else float("nan")
            lines.append(f"| {name} | {k} | {lo:g} | {hi:g} | {start:g} |")
    return lines


def tuning_figure(presets_doc: Mapping[str, Any], path: str | Path) -> Path:
    """The tuning curves: best cost so far against the trial, per controller and seed."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    presets = presets_doc["presets"]
    fig, axes = plt.subplots(1, max(1, len(presets)), figsize=(3.2 * len(presets), 3.0))
    axes = np.atleast_1d(axes)
    for ax, p in zip(axes, presets):
        for s in p.get("seeds", [p]):
            c = np.minimum.accumulate(np.asarray(s["curve"], dtype=float))
            ax.step(np.arange(len(c)), c, where="post", label=f"seed {s['seed']}")
        ax.set_title(f"{p['controller']}\n{p['robot']}, {p['plant']}", fontsize=9)
        ax.set_xlabel("trial")
        ax.set_yscale("log")
        ax.grid(True, which="both", alpha=0.3)
    axes[0].set_ylabel("best training cost so far")
    axes[0].legend(fontsize=7)
    fig.tight_layout()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path
