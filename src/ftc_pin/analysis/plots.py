"""Figures of simulation results (matplotlib, imported lazily, Agg-safe)."""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:  # pragma: no cover
    from matplotlib.figure import Figure

    from ..sim.result import SimulationResult

__all__ = ["plot_estimates", "plot_result", "plot_torques", "plot_tracking"]

_STYLE = {
    "figure.dpi": 110,
    "savefig.dpi": 150,
    "font.size": 9,
    "axes.grid": True,
    "grid.alpha": 0.3,
    "axes.spines.top": False,
    "axes.spines.right": False,
    "legend.frameon": False,
}


def _plt():
    import matplotlib

    if matplotlib.get_backend().lower() not in ("agg", "module://matplotlib_inline.backend_inline"):
        try:
            import matplotlib.pyplot as plt  # noqa: F401
        except Exception:  # pragma: no cover - headless without a GUI toolkit
            matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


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
    plt = _plt()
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
        axes[0, 0].legend(loc="best", fontsize=8)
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
    from .metrics import moving_average as _moving_average

    plt = _plt()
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
        axes[0, 0].legend(loc="upper right", fontsize=8)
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
    plt = _plt()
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
        axes[1].legend(fontsize=7, loc="best")
        if title:
            fig.suptitle(title)
    return fig


def plot_errors(
    results: Sequence[SimulationResult],
    *,
    labels: Sequence[str],
    position_band: float | None = None,
    title: str | None = None,
) -> Figure:
    """|q - q_ref| per joint on a log scale, with the tolerance band."""
    plt = _plt()
    first = results[0]
    with plt.rc_context(_STYLE):
        fig, axes = plt.subplots(
            1,
            first.robot.nv,
            figsize=(3.6 * first.robot.nv, 3.0),
            squeeze=False,
            layout="constrained",
        )
        for j in range(first.robot.nv):
            ax = axes[0, j]
            for i, (res, name) in enumerate(zip(results, labels)):
                ax.semilogy(res.t, np.abs(res.z[:, j]) + 1e-12, color=f"C{i}", lw=0.8, label=name)
            if position_band:
                ax.axhline(position_band, color="k", lw=0.8, ls="--")
            _mark_fault(ax, first)
            ax.set_ylim(1e-6, None)
            ax.set_xlabel("time [s]")
            ax.set_ylabel(f"|z| {first.robot.joint_names[j]} [rad]")
        axes[0, 0].legend(fontsize=7)
        if title:
            fig.suptitle(title)
    return fig


def plot_result(result: SimulationResult, **kw: object) -> Figure:
    """Tracking of one run (positions and speeds per joint)."""
    return plot_tracking(result, **kw)  # type: ignore[arg-type]
