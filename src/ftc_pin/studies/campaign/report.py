"""A campaign's report: the summary table per robot and controller, and its figures."""

from __future__ import annotations

import math
from pathlib import Path

from ...exceptions import CampaignError
from .storage import pandas, rows_dir, write_table

__all__ = ["report", "summarize"]


def summarize(df):
    """Per robot and controller: runs, recovery rate, median fault-tolerance time, median RMS."""
    pd = pandas()
    faulted = df[df["fault_kind"] != "none"]
    rows: list[dict[str, object]] = []
    for (robot, ctrl), g in faulted.groupby(["robot", "controller"], sort=True):
        ok = g[g["status"] == "ok"]
        rec = g["recovered"].astype(bool)
        rows.append(
            {
                "robot": robot,
                "controller": ctrl,
                "runs": len(g),
                "diverged or failed": int((g["status"] != "ok").sum()),
                "recovery rate": float(rec.mean()) if len(g) else math.nan,
                "median fault-tolerance time [s]": float(
                    ok.loc[ok["recovered"].astype(bool), "fault_tolerance_time"].median()
                ),
                "median post-fault RMS [rad]": float(ok["rms_after"].median()),
                "median peak torque [N m]": float(ok["peak_torque"].median()),
            }
        )
    columns = [
        "robot",
        "controller",
        "runs",
        "diverged or failed",
        "recovery rate",
        "median fault-tolerance time [s]",
        "median post-fault RMS [rad]",
        "median peak torque [N m]",
    ]
    return pd.DataFrame(rows, columns=columns)


def report(out_dir: str | Path, *, figures: bool = True) -> list[Path]:
    """Write ``summary.md``, ``summary.csv`` and plots from a campaign folder."""
    out = Path(out_dir)
    if not rows_dir(out).is_dir():
        raise CampaignError(f"{out}: no rows/ folder; run the campaign first")
    df = write_table(out)
    if not len(df):
        raise CampaignError(f"{out}: rows/ holds no valid row; run the campaign first")
    summary = summarize(df)
    files = [out / "summary.csv", out / "summary.md"]
    summary.to_csv(files[0], index=False)
    lines = ["| " + " | ".join(summary.columns) + " |", "|" + "---|" * len(summary.columns)]
    for _, r in summary.iterrows():
        cells = []
        for v in r.values:
            cells.append(f"{v:.3g}" if isinstance(v, float) else str(v))
        lines.append("| " + " | ".join(cells) + " |")
    files[1].write_text("\n".join(lines) + "\n")
    if figures:
        files += _plots(df, out)
    return files


def _plots(df, out: Path) -> list[Path]:
    from ...analysis.plots import _STYLE, _plt

    plt = _plt()
    files = []
    faulted = df[df["fault_kind"] != "none"]
    markers = "osD^vP*X"
    for robot, g in faulted.groupby("robot"):
        joints = sorted(g["fault_joint"].unique())
        ncol = min(4, len(joints))
        nrow = -(-len(joints) // ncol)
        ctrls = sorted(g["controller"].unique())
        with plt.rc_context(_STYLE):
            fig, axes = plt.subplots(
                nrow,
                ncol,
                figsize=(3.3 * ncol, 2.6 * nrow + 0.6),
                squeeze=False,
                sharey=True,
                layout="constrained",
            )
            for ax in axes.flat[len(joints) :]:
                ax.set_visible(False)
            for ax, j in zip(axes.flat, joints):
                gj = g[g["fault_joint"] == j]
                for i, ctrl in enumerate(ctrls):
                    gc = gj[gj["controller"] == ctrl]
                    if not len(gc):
                        continue
                    # random draws are binned to 0.1; a small offset keeps equal curves apart
                    rate = gc.groupby(gc["factor"].round(1))["recovered"].mean()
                    off = (i - (len(ctrls) - 1) / 2) * 0.012
                    ax.plot(
                        rate.index + off,
                        rate.values,
                        marker=markers[i % len(markers)],
                        ls="-",
                        color=f"C{i}",
                        ms=4,
                        lw=1.0,
                        label=ctrl,
                    )
                ax.set_title(str(j), fontsize=9)
                ax.set_xlabel("fault factor e")
                ax.set_ylim(-0.05, 1.05)
            for ax in axes[:, 0]:
                ax.set_ylabel("recovered (fraction)")
            handles, labels = axes.flat[0].get_legend_handles_labels()
            fig.legend(
                handles, labels, loc="outside lower center", ncol=min(len(ctrls), 5), fontsize=8
            )
            fig.suptitle(
                f"{robot}: recovery against fault factor "
                f"(|z| and |z'| back in their bands for good)"
            )
            p = out / f"recovery_vs_factor_{Path(str(robot)).stem}.png"
            fig.savefig(p)
            plt.close(fig)
            files.append(p)
            fig, ax = plt.subplots(figsize=(6.0, 3.0), layout="constrained")
            data, labels = [], []
            for ctrl, gc in g.groupby("controller"):
                ft = gc.loc[gc["recovered"].astype(bool), "fault_tolerance_time"]
                data.append(ft.to_numpy(dtype=float))
                labels.append(f"{ctrl} (n={len(ft)})")
            ax.boxplot(data, orientation="horizontal", tick_labels=labels)
            ax.set_xlabel("fault-tolerance time of recovered runs [s]")
            fig.suptitle(f"{robot}: fault-tolerance time")
            p = out / f"fault_tolerance_time_{Path(str(robot)).stem}.png"
            fig.savefig(p)
            plt.close(fig)
            files.append(p)
    return files
