"""Figures of simulation results (matplotlib, imported lazily, Agg-safe).

Every figure carries 150 dpi (a PNG written with ``fig.savefig(path)`` is 150 dpi
whatever the style around the call), keeps its legend outside the axes (below
them), and stays a readable size on a page: many joints wrap into a grid.
:func:`pyplot` is the Agg-safe ``matplotlib.pyplot`` the examples use.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:  # pragma: no cover
    from matplotlib.figure import Figure

    from .sim.result import SimulationResult

__all__ = [
    "DPI",
    "plot_errors",
    "plot_estimates",
    "plot_result",
    "plot_torques",
    "plot_tracking",
    "pyplot",
]

#: resolution of every figure (and so of every PNG written from one)
DPI = 150

_STYLE = {
    # the figure itself carries the dpi: savefig() usually runs after the style context
    "figure.dpi": DPI,
    "savefig.dpi": DPI,
    "font.size": 9,
    "axes.grid": True,
    "grid.alpha": 0.3,
    "axes.spines.top": False,
    "axes.spines.right": False,
    "legend.frameon": True,
    "legend.framealpha": 0.9,
    "legend.edgecolor": "0.8",
    "legend.fontsize": 8,
}


def pyplot():
    """``matplotlib.pyplot``, on the Agg backend when no GUI toolkit is available."""
    import matplotlib

    if matplotlib.get_backend().lower() not in ("agg", "module://matplotlib_inline.backend_inline"):
        try:
            import matplotlib.pyplot as plt  # noqa: F401
        except Exception:  # pragma: no cover - headless without a GUI toolkit
            matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


#: the former private name of :func:`pyplot` (kept for scripts that use it)
_plt = pyplot


def _legend_below(fig, ax, ncol: int | None = None) -> None:
    """One legend for the figure, below the axes (never on the curves)."""
    handles, labels = ax.get_legend_handles_labels()
    if not handles:
        return
    n = len(labels) if ncol is None else ncol
    fig.legend(handles, labels, loc="outside lower center", ncol=max(1, min(n, 4)))


def _mark_fault(ax, result: SimulationResult) -> None:
    onset = result.fault_onset
    if onset is not None:
        ax.axvline(onset, color="crimson", lw=0.8, ls=":", zorder=0)


def _labels(results: Sequence[SimulationResult], labels: Sequence[str] | None) -> list[str]:
    if labels is None:
        return [f"run {i + 1}" for i in range(len(results))] if len(results) > 1 else ["actual"]
    return list(labels)


def plot_tracking(
    results: SimulationResult | Sequence[SimulationResult],
    *,
    labels: Sequence[str] | None = None,
    joints: Sequence[int] | None = None,
    title: str | None = None,
) -> Figure:
    """Position and speed tracking per joint (the paper's Figures 1-4).

    One column per joint, rows: position, speed. The reference is dashed
    black; the fault onset a dotted red line.
    """
    plt = pyplot()
    runs = [results] if not isinstance(results, Sequence) else list(results)
    names = _labels(runs, labels)
    first = runs[0]
    js = list(range(first.robot.nv)) if joints is None else list(joints)
    with plt.rc_context(_STYLE):
        fig, axes = plt.subplots(
            2,
            len(js),
            figsize=(3.4 * len(js), 4.6),
            sharex=True,
            squeeze=False,
            layout="constrained",
        )
        for c, j in enumerate(js):
            jn = first.robot.joint_names[j]
            for r, (qty, ref, unit) in enumerate((("q", "q_ref", "rad"), ("v", "v_ref", "rad/s"))):
                ax = axes[r, c]
                ax.plot(first.t, getattr(first, ref)[:, j], "k--", lw=1.0, label="desired")
                for res, name in zip(runs, names):
                    ax.plot(res.t, getattr(res, qty)[:, j], lw=0.9, label=name)
                _mark_fault(ax, first)
                ax.set_ylabel(f"{'position' if qty == 'q' else 'speed'} {jn} [{unit}]")
            axes[-1, c].set_xlabel("time [s]")
        _legend_below(fig, axes[0, 0])
        if title:
            fig.suptitle(title)
    return fig


def plot_torques(
    results: SimulationResult | Sequence[SimulationResult],
    *,
    labels: Sequence[str] | None = None,
    joints: Sequence[int] | None = None,
    smoothing: float = 0.1,
    title: str | None = None,
) -> Figure:
    """Commanded torque per joint (the paper's Figures 5-8).

    The raw torque (which chatters under sgn switching) is drawn thin and
    translucent; a moving average over ``smoothing`` seconds on top.
    """
    from .analysis.metrics import moving_average as _moving_average

    plt = pyplot()
    runs = [results] if not isinstance(results, Sequence) else list(results)
    names = _labels(runs, labels)
    first = runs[0]
    js = list(range(first.robot.nv)) if joints is None else list(joints)
    with plt.rc_context(_STYLE):
        fig, axes = plt.subplots(
            len(js),
            1,
            figsize=(7.0, 2.2 * len(js)),
            sharex=True,
            squeeze=False,
            layout="constrained",
        )
        for r, j in enumerate(js):
            ax = axes[r, 0]
            for i, (res, name) in enumerate(zip(runs, names)):
                color = f"C{i}"
                ax.plot(res.t, res.tau_cmd[:, j], color=color, lw=0.3, alpha=0.25, rasterized=True)
                w = max(1, int(round(smoothing / res.dt)))
                ax.plot(
                    res.t,
                    _moving_average(res.tau_cmd[:, j], w),
                    color=color,
                    lw=1.0,
                    label=f"{name} ({smoothing * 1e3:g} ms mean)",
                )
            _mark_fault(ax, first)
            ax.set_ylabel(f"torque {first.robot.joint_names[j]} [N m]")
            lo, hi = _robust_limits([res.tau_cmd[:, j] for res in runs])
            ax.set_ylim(lo, hi)
        axes[-1, 0].set_xlabel("time [s]")
        _legend_below(fig, axes[0, 0])
        if title:
            fig.suptitle(title)
    return fig


def _robust_limits(series: Sequence[np.ndarray]) -> tuple[float, float]:
    x = np.concatenate([np.asarray(s) for s in series])
    lo, hi = np.percentile(x, [0.5, 99.5])
    pad = 0.1 * max(hi - lo, 1e-9)
    return float(lo - pad), float(hi + pad)


def plot_estimates(
    results: Sequence[SimulationResult],
    *,
    labels: Sequence[str],
    title: str | None = None,
) -> Figure:
    """The adaptive estimates K_hat and xi_hat over time."""
    plt = pyplot()
    with plt.rc_context(_STYLE):
        fig, axes = plt.subplots(1, 2, figsize=(8.0, 3.0), layout="constrained")
        for i, (res, name) in enumerate(zip(results, labels)):
            st = res.controller_states
            if "K_hat" in st:
                axes[0].plot(res.t, st["K_hat"], color=f"C{i}", lw=1.0, label=name)
                axes[1].plot(res.t, st["xi_hat"], color=f"C{i}", lw=1.0, label=name)
            _mark_fault(axes[0], res)
            _mark_fault(axes[1], res)
        axes[0].set_ylabel(r"$\hat K$ [N m]")
        axes[1].set_ylabel(r"$\hat\xi$")
        for ax in axes:
            ax.set_xlabel("time [s]")
        _legend_below(fig, axes[1])
        if title:
            fig.suptitle(title)
    return fig


def plot_errors(
    results: Sequence[SimulationResult],
    *,
    labels: Sequence[str],
    position_band: float | None = None,
    title: str | None = None,
    ncols: int = 4,
) -> Figure:
    """|q - q_ref| per joint on a log scale, with the tolerance band.

    One panel per joint, ``ncols`` panels a row at most (the Panda's seven joints
    are a 4 x 2 grid), one legend below.
    """
    plt = pyplot()
    first = results[0]
    nv = first.robot.nv
    ncol = max(1, min(int(ncols), nv))
    nrow = -(-nv // ncol)
    with plt.rc_context(_STYLE):
        fig, axes = plt.subplots(
            nrow,
            ncol,
            figsize=(2.9 * ncol + 0.4, 2.3 * nrow + 0.7),
            squeeze=False,
            sharex=True,
            layout="constrained",
        )
        for ax in axes.flat[nv:]:
            ax.set_visible(False)
        for j in range(nv):
            ax = axes.flat[j]
            for i, (res, name) in enumerate(zip(results, labels)):
                ax.semilogy(res.t, np.abs(res.z[:, j]) + 1e-12, color=f"C{i}", lw=0.8, label=name)
            if position_band:
                ax.axhline(position_band, color="k", lw=0.8, ls="--", label="band")
            _mark_fault(ax, first)
            ax.set_ylim(1e-6, None)
            ax.set_title(first.robot.joint_names[j], fontsize=9)
            if j % ncol == 0:
                ax.set_ylabel("|z| [rad]")
            if j + ncol >= nv:
                ax.set_xlabel("time [s]")
                ax.xaxis.set_tick_params(labelbottom=True)
        _legend_below(fig, axes.flat[0])
        if title:
            fig.suptitle(title)
    return fig


def plot_result(result: SimulationResult, **kw: object) -> Figure:
    """Tracking of one run (positions and speeds per joint)."""
    return plot_tracking(result, **kw)  # type: ignore[arg-type]
