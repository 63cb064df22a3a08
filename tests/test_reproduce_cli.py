"""The reproduction command writes its table, JSON and figures, and reports divergence as such."""

from __future__ import annotations

import json
import re

import numpy as np
import pytest
from PIL import Image

from ftc_pin import (
    AdaptiveDSMC,
    ComputedTorquePD,
    CTCGains,
    DSMCGains,
    LossOfEffectiveness,
    Sinusoid,
    Step,
    simulate,
)
from ftc_pin.cli import main
from ftc_pin.plots import (
    _plt,
    plot_errors,
    plot_estimates,
    plot_torques,
    plot_tracking,
    pyplot,
)
from ftc_pin.references import MinimumJerkPath
from ftc_pin.studies.panda import PANDA_WAYPOINTS


def test_reproduce_command_writes_table_json_and_doc(tmp_path, capsys):
    # at dt = 1e-3 s the documented gains chatter into divergence: the table must say so
    out = tmp_path / "rep"
    doc = tmp_path / "docs" / "reproduction.md"
    rc = main(
        [
            "reproduce",
            "--dt",
            "1e-3",
            "--out",
            str(out),
            "--workers",
            "2",
            "--no-figures",
            "--doc",
            str(doc),
        ]
    )
    assert rc == 0
    printed, err = capsys.readouterr()
    assert "| case | link | quantity | paper claim [s]" in printed
    # stderr is not a terminal here: progress is logged as lines (done/total, rate, ETA)
    assert "paper cases: 8 runs to do" in err
    assert re.search(r"paper cases: 8/8 done \(100 %\), [\d.]+ runs/s, elapsed .* ETA 0 s", err)
    data = json.loads((out / "table1.json").read_text())
    assert len(data["table1"]) == 4 * 2 * 3
    assert data["settings"]["dt"] == 1e-3
    runs = {(r["gains"], r["case"]): r for r in data["runs"]}
    assert len(runs) == 8
    for r in runs.values():
        if r["diverged"]:
            assert "diverged at t =" in r["diverged"]
        else:
            assert all(
                v is None or isinstance(v, (int, float, str))
                for t in r["times"].values()
                for v in t
            )
    md = (out / "table1.md").read_text()
    assert "## Table 1" in md and "printed" in md
    text = doc.read_text()
    assert "ftc-pin reproduce --check-dt" in text and "## Table 1" in text


def test_info_command(capsys):
    assert main(["info", "two_link"]) == 0
    assert "joint1" in capsys.readouterr().out
    assert main(["info", "nope.urdf"]) == 2
    assert "does not exist" in capsys.readouterr().err


def test_figures_render(two_link, tmp_path):
    dt = 1e-3
    ctrl = AdaptiveDSMC(two_link, DSMCGains.two_link_tuned(), dt)
    res = simulate(
        two_link,
        ctrl,
        Sinusoid.paper(),
        duration=1.0,
        dt=dt,
        faults=[LossOfEffectiveness(1, schedule=Step(0.5), factor=0.5)],
    )
    for fig in (
        plot_tracking(res, labels=["a"]),
        plot_torques([res, res], labels=["a", "b"]),
        plot_estimates([res], labels=["a"]),
        plot_errors([res], labels=["a"], position_band=0.02),
    ):
        p = tmp_path / "f.png"
        fig.savefig(p)  # outside any style context: the figure carries its 150 dpi
        assert p.stat().st_size > 10_000
        assert Image.open(p).info["dpi"] == pytest.approx((150, 150), abs=0.1)
        # one legend for the figure, outside the axes (never on the curves)
        assert len(fig.legends) == 1 and all(ax.get_legend() is None for ax in fig.axes)
        pyplot().close(fig)
    assert np.isfinite(res.q).all()
    assert _plt is pyplot  # the former private name still works


def test_the_panda_error_figure_is_a_grid(panda, tmp_path):
    dt = 1e-3
    res = simulate(
        panda,
        ComputedTorquePD(panda, CTCGains.panda(), dt),
        MinimumJerkPath(PANDA_WAYPOINTS, 0.25),
        duration=0.3,
        dt=dt,
    )
    fig = plot_errors([res], labels=["CTC"], position_band=0.01)
    shown = [ax for ax in fig.axes if ax.get_visible()]
    assert len(shown) == 7
    assert {ax.get_title() for ax in shown} == set(panda.joint_names)
    p = tmp_path / "errors.png"
    fig.savefig(p)
    w, h = Image.open(p).size
    # 4 x 2 panels: a page-width figure, not a 2772 x 330 strip
    assert 1200 <= w <= 2000 and h >= 0.35 * w
    pyplot().close(fig)


def test_campaign_fault_tolerance_figure_shows_the_runs_that_left_the_band(tmp_path, monkeypatch):
    import pandas as pd
    from matplotlib.figure import Figure

    from ftc_pin.studies.campaign.report import _plots

    rows = []
    runs = [("A", 0.0, True)] * 8 + [("A", 0.4, True), ("A", 2.5, True), ("B", 0.0, True)]
    for ctrl, ft, rec in runs + [("B", float("nan"), False)] * 2:
        rows.append(
            dict(
                robot="two_link",
                plant="ideal",
                controller=ctrl,
                fault_kind="loss_of_effectiveness",
                fault_joint="joint1",
                factor=0.5,
                status="ok",
                recovered=rec,
                recover_time=ft,
            )
        )
    figures = []
    real_savefig = Figure.savefig

    def keep(fig, path, *a, **k):
        figures.append(fig)
        return real_savefig(fig, path, *a, **k)

    monkeypatch.setattr(Figure, "savefig", keep)
    files = _plots(pd.DataFrame(rows), tmp_path)
    assert [p.name for p in files] == [
        "recovery_vs_factor_two_link_ideal.png",
        "recovery_time_two_link_ideal.png",
    ]
    ax = figures[1].axes[0]
    assert ax.get_xscale() == "log"
    dots = [x for line in ax.get_lines() if line.get_marker() == "o" for x in line.get_xdata()]
    assert sorted(dots) == [0.4, 2.5]  # the zeros are counted, not drawn
    labels = [t.get_text() for t in ax.get_yticklabels()]
    assert labels == [
        "A\n2 back, 8 never left, 0 not recovered",
        "B\n0 back, 1 never left, 2 not recovered",
    ]
    for p in files:
        assert Image.open(p).info["dpi"] == pytest.approx((150, 150), abs=0.1)


def test_campaign_plots_keep_plants_apart_and_titles_inside(tmp_path, monkeypatch):
    """Issue 19, item 8: one recovery curve per robot *and plant*, the title inside the figure."""
    import pandas as pd
    from matplotlib.figure import Figure

    from ftc_pin.studies.campaign.report import _plots

    rows = []
    for plant, rec in (("ideal", True), ("from_urdf + 0.43 kg payload", False)):
        for factor in (0.2, 0.6):
            rows.append(
                dict(
                    robot="two_link",
                    plant=plant,
                    controller="a rather long controller name",
                    fault_kind="loss_of_effectiveness",
                    fault_joint="joint1",
                    factor=factor,
                    status="ok",
                    recovered=rec,
                    recover_time=0.5 if rec else float("inf"),
                )
            )
    figures = []
    real_savefig = Figure.savefig

    def keep(fig, path, *a, **k):
        figures.append(fig)
        return real_savefig(fig, path, *a, **k)

    monkeypatch.setattr(Figure, "savefig", keep)
    files = _plots(pd.DataFrame(rows), tmp_path)
    assert [p.name for p in files] == [
        "recovery_vs_factor_two_link_from_urdf_0.43_kg_payload.png",
        "recovery_time_two_link_from_urdf_0.43_kg_payload.png",
        "recovery_vs_factor_two_link_ideal.png",
        "recovery_time_two_link_ideal.png",
    ]
    curves = {}
    for fig, p in zip(figures, files):
        if p.name.startswith("recovery_vs_factor"):
            (line,) = [ln for ln in fig.axes[0].get_lines() if len(ln.get_xdata())]
            curves[p.name] = list(line.get_ydata())
        from matplotlib.backends.backend_agg import FigureCanvasAgg

        canvas = FigureCanvasAgg(fig)
        canvas.draw()
        box = fig._suptitle.get_window_extent(canvas.get_renderer())
        assert box.x0 >= 0 and box.x1 <= fig.bbox.width, f"{p.name}: title clipped"
    assert curves["recovery_vs_factor_two_link_ideal.png"] == [1.0, 1.0]
    assert curves["recovery_vs_factor_two_link_from_urdf_0.43_kg_payload.png"] == [0.0, 0.0]
