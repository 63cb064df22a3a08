"""Campaign storage: one JSON row per scenario, written atomically, checked when read.

Every row is sealed (:mod:`ftc_pin.studies.provenance`): it carries the digest
of its scenario's full recipe, the version and source digest of the code that
computed it, and the digest of its own contents. :func:`load_rows` reads only
the rows of the plan it is given, and only those that prove the current code
computed them for it. The others are set apart, one warning line per reason,
and their scenarios are recomputed by the next run:

- ``rows/bad/``: empty, truncated, not JSON, a missing column, no provenance,
  edited (contents and digest differ), columns that do not match the plan;
- ``rows/foreign/``: computed for another recipe under the same id;
- ``rows/stale/``: computed by another version of the code.

Row files of scenarios that are not in the plan stay where they are and are
not read (a warning counts them).
"""

from __future__ import annotations

import json
import math
import os
import warnings
from collections.abc import Mapping
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np

from ..._atomic import replacing, write_text
from ...exceptions import CampaignError, FtcPinError
from ..provenance import PROVENANCE_KEYS, digest, seal, why_not_current
from ..rows import METRICS

__all__ = [
    "PLAN_FILE",
    "ROW_COLUMNS",
    "RowWarning",
    "Planned",
    "from_json",
    "json_safe",
    "load_plan",
    "load_rows",
    "pandas",
    "rows_dir",
    "write_plan",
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
    "feasible",
    "why",
    *METRICS,
)
STATUSES = ("ok", "aborted", "diverged", "failed")
#: the plan of a campaign folder
PLAN_FILE = "campaign.json"


#: where a row that may not be reused goes, by its :class:`~ftc_pin.studies.provenance.NotCurrent`
_FOLDERS = {"unsealed": "bad", "edited": "bad", "foreign": "foreign", "stale": "stale"}


class RowWarning(UserWarning):
    """Row files of a campaign folder that were set apart or not read (one line each)."""


class Planned(NamedTuple):
    """What the plan says of one scenario: its recipe's digest and its parameter columns."""

    digest: str
    params: Mapping[str, Any]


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


def json_safe(x: Any) -> Any:
    """``x`` as standard JSON: inf as ``"inf"``, NaN as ``None``, numpy scalars as Python."""
    if isinstance(x, float) and not math.isfinite(x):
        return None if math.isnan(x) else ("inf" if x > 0 else "-inf")
    if isinstance(x, (np.floating, np.integer, np.bool_)):
        return json_safe(x.item())
    return x


def from_json(x: Any) -> Any:
    """The inverse of :func:`json_safe`."""
    if x == "inf":
        return math.inf
    if x == "-inf":
        return -math.inf
    return math.nan if x is None else x


def write_row(out: str | Path, row: Mapping[str, Any], plan_digest: str) -> Path:
    """Seal one row for ``plan_digest``; write it atomically (inf as ``"inf"``, NaN as ``null``)."""
    path = rows_dir(out) / f"{row['scenario']}.json"
    sealed = seal({k: json_safe(v) for k, v in row.items()}, plan_digest)
    write_text(path, json.dumps(sealed, allow_nan=False))
    return path


def write_series(path: Path, **arrays: np.ndarray) -> None:
    """Write a run's time series atomically as a compressed ``.npz``."""
    with replacing(path) as tmp, open(tmp, "wb") as f:
        np.savez_compressed(f, **arrays)


def write_plan(out: str | Path, campaign: Mapping[str, Any], plan: Mapping[str, Planned]) -> None:
    """Write a campaign folder's plan (``campaign.json``), sealed: the campaign as given and
    every scenario's id, recipe digest and parameter columns."""
    scenarios = {
        k: {"digest": p.digest, "params": {c: json_safe(v) for c, v in p.params.items()}}
        for k, p in plan.items()
    }
    doc = seal({"campaign": campaign, "scenarios": scenarios}, digest(scenarios))
    path = Path(out) / PLAN_FILE
    write_text(path, json.dumps(doc, indent=1, default=str))


def load_plan(out_dir: str | Path) -> tuple[dict[str, Planned], str]:
    """The plan a campaign folder was run for (``campaign.json``), checked, and its digest.

    Raises:
        CampaignError: no plan, or one that was edited or written by other code.
    """
    path = Path(out_dir) / PLAN_FILE
    try:
        doc = json.loads(path.read_text())
        scenarios = doc["scenarios"]
        plan = {
            k: Planned(v["digest"], {c: from_json(x) for c, x in v["params"].items()})
            for k, v in scenarios.items()
        }
    except FileNotFoundError:
        raise CampaignError(f"{path}: no campaign plan here; run the campaign first") from None
    except (OSError, ValueError, KeyError, TypeError, AttributeError) as exc:
        raise CampaignError(
            f"{path}: not a campaign plan ({type(exc).__name__}: {exc}); run the campaign again"
        ) from None
    why = why_not_current(doc, digest(scenarios))
    if why is not None:
        raise CampaignError(
            f"{path}: {why.reason}; run the campaign again (ftc-pin campaign PLAN.toml --out "
            f"{Path(out_dir)}) to recompute its rows"
        )
    return plan, str(doc["plan_digest"])


def _same(a: Any, b: Any) -> bool:
    if isinstance(a, float) and isinstance(b, float) and math.isnan(a) and math.isnan(b):
        return True
    return a == b


def _read_row(path: Path, planned: Planned) -> tuple[dict[str, Any] | None, str, str]:
    """``(row, "", "")``, or ``(None, folder, reason)`` for a row that may not be reused."""
    try:
        data = json.loads(path.read_text())
    except (OSError, ValueError) as exc:
        return None, "bad", f"not valid JSON ({exc})"
    if not isinstance(data, dict):
        return None, "bad", "not a JSON object"
    missing = [c for c in ROW_COLUMNS if c not in data]
    if missing:
        return None, "bad", f"missing column {missing[0]!r}"
    why = why_not_current(data, planned.digest)
    if why is not None:
        return None, _FOLDERS[why.kind], why.reason
    if data["status"] not in STATUSES:
        return None, "bad", f"status {data['status']!r} is not one of {', '.join(STATUSES)}"
    row = {k: from_json(v) for k, v in data.items() if k not in PROVENANCE_KEYS}
    for k, v in planned.params.items():
        if not _same(row.get(k), v):
            return None, "bad", f"its {k} = {row.get(k)!r} is not the plan's {v!r}"
    return row, "", ""


def load_rows(
    out: str | Path,
    plan: Mapping[str, Planned],
    *,
    quarantine: bool = True,
    said: set[str] | None = None,
) -> list[dict[str, Any]]:
    """The rows of ``plan`` (``{scenario id: Planned}``) that the current code computed for it.

    The other row files of the plan are moved to ``rows/bad/``, ``rows/foreign/`` or
    ``rows/stale/`` (``quarantine=False``: left in place), with one :class:`RowWarning`
    per reason; row files of scenarios not in the plan are not read. ``said``: the
    warnings given already (skipped, and the new ones added), so that one run of a
    campaign, which reads its rows before and after computing, gives each once.
    """
    rows = []
    apart: dict[tuple[str, str], list[str]] = {}
    other = 0
    for p in sorted(rows_dir(out).glob("*.json")):
        planned = plan.get(p.stem)
        if planned is None:
            other += 1
            continue
        row, folder, why = _read_row(p, planned)
        if row is not None:
            rows.append(row)
            continue
        apart.setdefault((folder, why), []).append(p.name)
        if quarantine:
            dest = p.parent / folder
            dest.mkdir(exist_ok=True)
            os.replace(p, dest / p.name)
    notes = []
    for (folder, why), names in apart.items():
        shown = ", ".join(names[:3]) + (f" and {len(names) - 3} more" if len(names) > 3 else "")
        where = f"moved to rows/{folder}/" if quarantine else "not used"
        notes.append(
            f"{rows_dir(out)}: {len(names)} bad campaign row(s) ({shown}): {why}; "
            f"{where}, recomputed by the next run"
        )
    if other:
        notes.append(
            f"{rows_dir(out)}: {other} row file(s) of scenarios that are not in this plan; not read"
        )
    for note in notes:
        if said is not None:
            if note in said:
                continue
            said.add(note)
        warnings.warn(note, RowWarning, stacklevel=2)
    return rows


def write_table(out: str | Path, rows: list[dict[str, Any]]):
    """Write ``rows`` as ``results.csv`` (and ``results.parquet`` with pyarrow); return them."""
    pd = pandas()
    out = Path(out)
    # wall times stay in the row files: the committed table is the same on every rerun
    df = pd.DataFrame(rows, columns=list(ROW_COLUMNS))
    if len(df):
        df = df.sort_values(
            ["robot", "plant", "controller", "fault_joint", "factor", "onset", "scenario"]
        ).reset_index(drop=True)
    with replacing(out / "results.csv") as tmp:
        df.to_csv(tmp, index=False)
    try:
        import pyarrow  # noqa: F401
    except ImportError:  # pragma: no cover - an extra
        return df
    with replacing(out / "results.parquet") as tmp:
        df.to_parquet(tmp, index=False)
    return df
