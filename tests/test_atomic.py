"""A write is whole or absent: a stop mid-write keeps the old file and leaves no temporary."""

from __future__ import annotations

import json
import os
import pickle
import signal

import numpy as np
import pytest

from ftc_pin._atomic import replacing, write_bytes, write_text
from ftc_pin.studies.campaign.storage import write_row, write_series
from ftc_pin.studies.runner import Interrupted


def _listing(folder):
    return sorted(p.name for p in folder.iterdir())


def test_a_write_replaces_the_file_whole(tmp_path):
    path = tmp_path / "sub" / "a.json"
    write_text(path, "one")
    write_text(path, "two")
    assert path.read_text() == "two"
    assert _listing(path.parent) == ["a.json"]
    assert oct(path.stat().st_mode & 0o777) == oct(0o644)
    write_bytes(path, b"\x00\x01")
    assert path.read_bytes() == b"\x00\x01"


@pytest.mark.parametrize("exc", [KeyboardInterrupt, Interrupted(signal.SIGTERM), OSError])
def test_a_stop_mid_write_keeps_the_old_file_and_no_temporary(tmp_path, exc):
    path = tmp_path / "row.json"
    path.write_text("old")
    with pytest.raises(type(exc) if isinstance(exc, BaseException) else exc):
        with replacing(path) as tmp:
            tmp.write_text("half a ro")
            raise exc
    assert path.read_text() == "old"
    assert _listing(tmp_path) == ["row.json"]


def test_a_row_stopped_while_it_is_serialised_leaves_nothing(tmp_path, monkeypatch):
    # the runner's SIGINT handler raises in the main process wherever it is: here, in
    # the middle of writing the row's file
    out = tmp_path / "c"
    (out / "rows").mkdir(parents=True)
    real = os.replace

    def stopped(*a):
        raise Interrupted(signal.SIGINT)

    monkeypatch.setattr(os, "replace", stopped)
    with pytest.raises(Interrupted):
        write_row(out, {"scenario": "abc", "rms": 1.0}, "plan")
    monkeypatch.setattr(os, "replace", real)
    assert _listing(out / "rows") == []
    path = write_row(out, {"scenario": "abc", "rms": float("inf")}, "plan")
    assert json.loads(path.read_text())["rms"] == "inf"
    assert _listing(out / "rows") == ["abc.json"]


def test_series_are_written_under_their_own_name(tmp_path):
    path = tmp_path / "s" / "run.npz"
    write_series(path, t=np.arange(3.0))
    assert _listing(path.parent) == ["run.npz"]
    assert np.load(path)["t"].tolist() == [0.0, 1.0, 2.0]


def test_study_stopped_survives_pickling():
    e = pickle.loads(pickle.dumps(Interrupted(signal.SIGTERM)))
    assert e.signum == signal.SIGTERM


def test_a_campaign_start_sweeps_what_killed_writers_left(tmp_path):
    from ftc_pin._atomic import sweep

    (tmp_path / ".abc.json.k2j3.tmp").write_text("half")
    (tmp_path / "abc.json").write_text("{}")
    (tmp_path / "notes.tmp").write_text("not ours: not hidden")
    assert sweep(tmp_path) == 1
    assert _listing(tmp_path) == ["abc.json", "notes.tmp"]
    assert sweep(tmp_path / "absent") == 0


def test_trials_past_999_are_reloaded_in_number_order(tmp_path):
    from ftc_pin.studies.benchmark.tune import _stored_trials
    from ftc_pin.studies.provenance import seal

    for n in (7, 999, 1000, 12345):
        rec = {"number": n, "params": {"omega": 1.0}, "cost": float(n), "recovered": 0}
        write_text(tmp_path / f"{n:03d}.json", json.dumps(seal(rec, "plan")))
    (tmp_path / "presets.json").write_text("{}")  # not a trial
    done = _stored_trials(tmp_path, "plan")
    assert [r["number"] for r in done] == [7, 999, 1000, 12345]
