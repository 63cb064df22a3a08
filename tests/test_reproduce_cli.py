"""The reproduction command writes its table, JSON and figures, and reports divergence as such."""

from __future__ import annotations

import json

import numpy as np

from ftc_pin import AdaptiveDSMC, DSMCGains, LossOfEffectiveness, Sinusoid, Step, simulate
from ftc_pin.analysis.plots import plot_errors, plot_estimates, plot_torques, plot_tracking
from ftc_pin.cli import main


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
    printed = capsys.readouterr().out
    assert "| case | link | quantity | paper claim [s]" in printed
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
        fig.savefig(p)
        assert p.stat().st_size > 10_000
    assert np.isfinite(res.q).all()
