"""The realistic-plant example runs headless and shows the observer's recovery."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "realistic_panda.py"


def test_realistic_panda_example_runs_and_the_observer_recovers(tmp_path):
    out = subprocess.run(
        [sys.executable, str(EXAMPLE), "--plot", str(tmp_path / "f.png")],
        capture_output=True,
        text=True,
        timeout=300,
        check=True,
    ).stdout
    last = [float(x) for x in re.findall(r"last second ([0-9.]+) rad", out)]
    assert len(last) == 2, out
    # the observer's feed-forward brings the arm back under the unmodelled payload and fault
    assert last[1] < 0.01 < last[0], out
    assert (tmp_path / "f.png").stat().st_size > 10_000
