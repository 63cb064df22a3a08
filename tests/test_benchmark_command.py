"""``ftc-pin benchmark`` end to end on the smallest plan: tune, judge, report, reuse."""

from __future__ import annotations

import csv
import json

from ftc_pin.cli import main


def _rows(out):
    with open(out / "held_out.csv", newline="") as f:
        return [{k: v for k, v in r.items() if k != "wall_time"} for r in csv.DictReader(f)]


def _same_on_a_dask_cluster(argv, out, other):
    """``--scheduler``: the same trials, presets and held-out rows as the local pool."""
    from dask.distributed import LocalCluster

    plan = argv[: argv.index("--workers")]  # the plan, without where it runs and writes
    with LocalCluster(
        n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None
    ) as cluster:
        assert main([*plan, "--out", str(other), "--scheduler", cluster.scheduler_address]) == 0

    def key(o):
        return [
            (p["params"], p["cost"], p["curve"])
            for p in json.loads((o / "presets.json").read_text())["presets"]
        ]

    assert key(other) == key(out)
    assert len(_rows(other)) == len(_rows(out)) > 30
    assert _rows(other) == _rows(out)


def test_the_benchmark_command_tunes_judges_and_writes_its_page(tmp_path, capsys):
    out, doc = tmp_path / "out", tmp_path / "benchmark.md"
    argv = [
        "benchmark",
        "--robots", "two_link",
        "--plants", "ideal",
        "--transfer-plants", "ideal",
        "--controllers", "CTC-PD",
        "--trials", "2", "--min-trials", "1", "--patience", "1", "--seeds", "2",
        "--workers", "1",
        "--out", str(out),
        "--doc", str(doc),
    ]  # fmt: skip
    assert main(argv) == 0
    presets = json.loads((out / "presets.json").read_text())
    _same_on_a_dask_cluster(argv, out, tmp_path / "dask")
    (p,) = presets["presets"]
    assert [s["seed"] for s in p["seeds"]] == [0, 1]
    assert all(s["trials"] <= 2 and s["converged"] in (True, False) for s in p["seeds"])
    assert p["cost"] == min(s["cost"] for s in p["seeds"])
    text = doc.read_text()
    assert "## Verdict" in text and "## two_link, ideal plant, tuned" in text
    assert (tmp_path / "benchmark" / "tuning_curves.png").stat().st_size > 1000
    # the stored rows are reused for the page, and refused once edited
    assert main([*argv, "--report-only"]) == 0
    csv = out / "held_out.csv"
    csv.write_text(csv.read_text().replace("two_link", "two_link "))
    assert main([*argv, "--report-only"]) != 0
    assert "edited after it was computed" in capsys.readouterr().err


def test_a_scheduler_timeout_without_a_scheduler_is_refused(tmp_path, capsys):
    argv = ["benchmark", "--robots", "two_link", "--plants", "ideal", "--controllers", "CTC-PD",
            "--scheduler-timeout", "5", "--out", str(tmp_path / "out")]  # fmt: skip
    assert main(argv) != 0
    assert "without --scheduler" in capsys.readouterr().err
