"""A campaign's report: the summary table per robot and controller, and its figures."""

from __future__ import annotations

import math
import warnings
from pathlib import Path

from ...exceptions import CampaignError
from ..provenance import stamp
from .storage import RowWarning, load_plan, load_rows, pandas, rows_dir, write_table

__all__ = ["report", "summarize"]


def summarize(df):
    """Per robot, plant and controller: runs, recoveries, errors while moving, failures.

    ``faulted runs`` and ``healthy runs`` count every run; ``recoverable``
    counts the faulted runs the feasibility oracle calls physically
    recoverable, and the recovery rate is over those (the others are listed
    apart, in ``infeasible``). ``healthy recovered`` counts the healthy runs
    that met the same bands. The medians and the worst case are over every
    recoverable faulted run, the aborted, diverged and failed ones included
    (their error counts as the divergence bound, 1 rad); the recovery time's
    median is over the recovered runs. ``aborted`` counts the runs the robot's
    rules stopped; ``diverged or failed`` the others that did not finish.
    """
    pd = pandas()
    rows: list[dict[str, object]] = []
    for (robot, plant, ctrl), all_runs in df.groupby(["robot", "plant", "controller"], sort=True):
        faulted = all_runs[all_runs["fault_kind"] != "none"]
        healthy = all_runs[all_runs["fault_kind"] == "none"]
        feasible = faulted["feasible"].astype(bool)
        g = faulted[feasible]
        rec = g["recovered"].astype(bool)
        rows.append(
            {
                "robot": robot,
                "plant": plant,
                "controller": ctrl,
                "faulted runs": len(faulted),
                "recoverable": len(g),
                "infeasible": int((~feasible).sum()),
                "recovered": int(rec.sum()),
                "recovery rate": float(rec.mean()) if len(g) else math.nan,
                "healthy runs": len(healthy),
                "healthy recovered": int(healthy["recovered"].astype(bool).sum()),
                "aborted": int((all_runs["status"] == "aborted").sum()),
                "diverged or failed": int(all_runs["status"].isin(["diverged", "failed"]).sum()),
                "median recovery time [s]": float(g.loc[rec, "recover_time"].median()),
                "median RMS while moving [rad]": float(g["rms_motion"].median()),
                "worst error while moving [rad]": float(g["worst_motion"].max())
                if len(g)
                else math.nan,
                "median peak effort": float(g["peak_effort"].median()),
                "median xi_hat - 1/e at the end": float(g["xi_error"].median()),
            }
        )
    return pd.DataFrame(rows, columns=_SUMMARY)


_SUMMARY = [
    "robot",
    "plant",
    "controller",
    "faulted runs",
    "recoverable",
    "infeasible",
    "recovered",
    "recovery rate",
    "healthy runs",
    "healthy recovered",
    "aborted",
    "diverged or failed",
    "median recovery time [s]",
    "median RMS while moving [rad]",
    "worst error while moving [rad]",
    "median peak effort",
    "median xi_hat - 1/e at the end",
]


def report(out_dir: str | Path, *, figures: bool = True) -> list[Path]:
    """Write ``summary.md``, ``summary.csv`` and plots from a campaign folder.

    Only the rows of the folder's plan (``campaign.json``) that the code in use
    computed for it are read (see :func:`~ftc_pin.studies.campaign.storage.load_rows`);
    the others are named in a warning and left in place, not counted.

    Raises:
        CampaignError: no plan or no current row in the folder.
    """
    out = Path(out_dir)
    if not rows_dir(out).is_dir():
        raise CampaignError(f"{out}: no rows/ folder; run the campaign first")
    plan, plan_digest = load_plan(out)
    rows = load_rows(out, plan, quarantine=False)
    if not rows:
        raise CampaignError(
            f"{out}: none of the plan's {len(plan)} scenarios has a current row; run the "
            "campaign again"
        )
    if len(rows) < len(plan):
        warnings.warn(
            RowWarning(
                f"{out}: {len(plan) - len(rows)} of the plan's {len(plan)} scenarios have no "
                "current row (not run yet, or set apart); the report counts the other "
                f"{len(rows)}; run the campaign again to complete it"
            ),
            stacklevel=2,
        )
    df = write_table(out, rows)
    summary = summarize(df)
    files = [out / "summary.csv", out / "summary.md"]
    summary.to_csv(files[0], index=False)
    lines = ["| " + " | ".join(summary.columns) + " |", "|" + "---|" * len(summary.columns)]
    for _, r in summary.iterrows():
        cells = []
        for v in r.values:
            cells.append(f"{v:.3g}" if isinstance(v, float) else str(v))
        lines.append("| " + " | ".join(cells) + " |")
    lines += ["", stamp(plan_digest, len(rows), len(plan))]
    files[1].write_text("\n".join(lines) + "\n")
    if figures:
        files += _plots(df, out)
    return files


def _slug(text: object) -> str:
    """A file-name-safe form of a label (``a + 1.5 kg`` -> ``a_1.5_kg``)."""
    out = "".join(c if c.isalnum() or c in "._-" else "_" for c in str(text))
    return "_".join(x for x in out.split("_") if x)


def _title(fig, text: str, fontsize: float = 10.0) -> None:
    """A figure title wrapped to the figure's width (about 0.55 em per character)."""
    import textwrap

    width = max(20, int(fig.get_figwidth() * 72 / (0.55 * fontsize)) - 4)
    fig.suptitle(textwrap.fill(text, width), fontsize=fontsize)


def _plots(df, out: Path) -> list[Path]:
    import numpy as np

    from ...plots import _STYLE, pyplot

    plt = pyplot()
    files = []
    faulted = df[df["fault_kind"] != "none"]
    markers = "osD^vP*X"
    for (robot, plant), g in faulted.groupby(["robot", "plant"]):
        stem = f"{Path(str(robot)).stem}_{_slug(plant)}"
        joints = sorted(g["fault_joint"].unique())
        ncol = min(4, len(joints))
        nrow = -(-len(joints) // ncol)
        ctrls = sorted(g["controller"].unique())
        with plt.rc_context(_STYLE):
            fig, axes = plt.subplots(
                nrow,
                ncol,
                figsize=(max(3.3 * ncol, 5.0), 2.6 * nrow + 0.9),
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
            _title(
                fig,
                f"{robot}, {plant} plant: recovery against fault factor "
                f"(|z| and |z'| back in their bands for good while the reference moves)",
            )
            p = out / f"recovery_vs_factor_{stem}.png"
            fig.savefig(p)
            plt.close(fig)
            files.append(p)
            # a run that never leaves its bands has a recovery time of 0: those
            # are counted in the labels, and only the runs that left the bands and came
            # back are drawn, one dot each, on a log axis (a boxplot was mostly zeros)
            ctrls_g = sorted(g["controller"].unique())
            fig, ax = plt.subplots(figsize=(6.4, 0.9 + 0.55 * len(ctrls_g)), layout="constrained")
            rng = np.random.default_rng(0)
            labels, drawn = [], []
            for i, ctrl in enumerate(ctrls_g):
                gc = g[g["controller"] == ctrl]
                rec = gc["recovered"].astype(bool)
                ft = gc.loc[rec, "recover_time"].to_numpy(dtype=float)
                left = ft[ft > 0]
                stayed = int((ft <= 0).sum())
                lost = int((~rec).sum())
                labels.append(
                    f"{ctrl}\n{len(left)} back, {stayed} never left, {lost} not recovered"
                )
                if len(left):
                    y = i + rng.uniform(-0.18, 0.18, len(left))
                    ax.plot(left, y, "o", ms=3.5, alpha=0.6, color=f"C{i}", mec="none")
                    med = float(np.median(left))
                    ax.plot([med, med], [i - 0.3, i + 0.3], color="k", lw=1.5)
                    drawn.extend(left.tolist())
            ax.set_yticks(range(len(ctrls_g)), labels, fontsize=7)
            ax.set_ylim(-0.6, len(ctrls_g) - 0.4)
            ax.invert_yaxis()
            if drawn:
                from matplotlib.ticker import FuncFormatter, LogLocator

                ax.set_xscale("log")
                ax.set_xlim(min(drawn) / 1.6, max(drawn) * 1.6)
                plain = FuncFormatter(lambda x, _: f"{x:g}")
                ax.xaxis.set_major_formatter(plain)
                ax.xaxis.set_minor_locator(LogLocator(subs=(2.0, 5.0)))
                ax.xaxis.set_minor_formatter(plain)
            else:
                ax.text(
                    0.5,
                    0.5,
                    "no run left its bands and came back",
                    transform=ax.transAxes,
                    ha="center",
                    va="center",
                )
            ax.set_xlabel("recovery time of runs that left the bands and came back [s]")
            _title(fig, f"{robot}, {plant} plant: recovery time (dots: runs, bar: median)")
            p = out / f"recovery_time_{stem}.png"
            fig.savefig(p)
            plt.close(fig)
            files.append(p)
    return files
