"""Campaign storage: one JSON row per scenario, written atomically, validated when read.

A row file that is empty, truncated, not JSON or missing a column is never
counted as done: :func:`load_rows` moves it to ``rows/bad/`` (naming it in a
warning), so the scenario is recomputed by the next run.
"""

from __future__ import annotations

import json
import math
import os
import warnings
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from ...exceptions import FtcPinError

__all__ = [
    "ROW_COLUMNS",
    "load_rows",
    "pandas",
    "rows_dir",
    "write_row",
    "write_series",
    "write_table",
]

#: every column a stored row must have
ROW_COLUMNS = (
    "scenario",
    "robot",
    "plant",
    "reference",
    "controller",
    "fault_kind",
    "fault_joint",
    "factor",
    "onset",
    "duration",
    "dt",
    "status",
    "error",
    "recovered",
    "fault_tolerance_time",
    "rms_before",
    "max_before",
    "rms_after",
    "max_after",
    "peak_torque",
    "saturation_time",
    "chattering",
    "energy",
)
STATUSES = ("ok", "diverged", "failed")


def pandas():
    """The pandas module, or an error that names the extra to install."""
    try:
        import pandas as pd
    except ImportError:  # pragma: no cover - an extra
        raise FtcPinError("campaign tables need pandas: pip install 'ftc_pin[campaign]'") from None
    return pd


def rows_dir(out: str | Path) -> Path:
    """The folder of the row files of a campaign folder."""
    return Path(out) / "rows"


def _json_safe(x: Any) -> Any:
    if isinstance(x, float) and not math.isfinite(x):
        return None if math.isnan(x) else ("inf" if x > 0 else "-inf")
    if isinstance(x, (np.floating, np.integer, np.bool_)):
        return _json_safe(x.item())
    return x


def _from_json(x: Any) -> Any:
    if x == "inf":
        return math.inf
    if x == "-inf":
        return -math.inf
    return math.nan if x is None else x


def write_row(out: str | Path, row: Mapping[str, Any]) -> Path:
    """Write one row atomically (standard JSON: inf as ``"inf"``, NaN as ``null``)."""
    path = rows_dir(out) / f"{row['scenario']}.json"
    tmp = path.with_name(path.name + f".{os.getpid()}.tmp")
    tmp.write_text(json.dumps({k: _json_safe(v) for k, v in row.items()}, allow_nan=False))
    os.replace(tmp, path)
    return path


def write_series(path: Path, **arrays: np.ndarray) -> None:
    """Write a run's time series atomically as a compressed ``.npz``."""
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".tmp")
    with open(tmp, "wb") as f:
        np.savez_compressed(f, **arrays)
    os.replace(tmp, path)


def _read_row(path: Path) -> dict[str, Any] | str:
    """The row, or the reason it is bad."""
    try:
        data = json.loads(path.read_text())
    except (OSError, ValueError) as exc:
        return f"not valid JSON ({exc})"
    if not isinstance(data, dict):
        return "not a JSON object"
    missing = [c for c in ROW_COLUMNS if c not in data]
    if missing:
        return f"missing column {missing[0]!r}"
    if data["scenario"] != path.stem:
        return f"its scenario {data['scenario']!r} does not match the file name"
    if data["status"] not in STATUSES:
        return f"status {data['status']!r} is not one of {', '.join(STATUSES)}"
    return {k: _from_json(v) for k, v in data.items()}


def load_rows(out: str | Path, *, quarantine: bool = True) -> list[dict[str, Any]]:
    """Every valid row of a campaign folder; bad row files are moved to ``rows/bad/``."""
    rows = []
    for p in sorted(rows_dir(out).glob("*.json")):
        row = _read_row(p)
        if isinstance(row, str):
            warnings.warn(
                f"{p}: bad campaign row ({row}); moved to rows/bad/, it will be recomputed",
                stacklevel=2,
            )
            if quarantine:
                bad = p.parent / "bad"
                bad.mkdir(exist_ok=True)
                os.replace(p, bad / p.name)
            continue
        rows.append(row)
    return rows


def write_table(out: str | Path, rows: list[dict[str, Any]] | None = None):
    """Write ``results.csv`` (and ``results.parquet`` with pyarrow); return the table."""
    pd = pandas()
    out = Path(out)
    rows = load_rows(out) if rows is None else rows
    # wall times stay in the row files: the committed table is the same on every rerun
    extra = [c for c in ("xi_hat_end", "xi_true", "xi_error") if any(c in r for r in rows)]
    df = pd.DataFrame(rows, columns=list(ROW_COLUMNS) + extra)
    if len(df):
        df = df.sort_values(
            ["robot", "plant", "controller", "fault_joint", "factor", "onset", "scenario"]
        ).reset_index(drop=True)
    tmp = out / "results.csv.tmp"
    df.to_csv(tmp, index=False)
    os.replace(tmp, out / "results.csv")
    try:
        import pyarrow  # noqa: F401
    except ImportError:  # pragma: no cover - an extra
        return df
    tmp = out / "results.parquet.tmp"
    df.to_parquet(tmp, index=False)
    os.replace(tmp, out / "results.parquet")
    return df
