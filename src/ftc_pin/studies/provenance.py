"""Where a stored result comes from: digests of its plan, of the code, and of itself.

A study (a campaign, the benchmark's tuning and held-out evaluation) stores its
results as records (rows, trials, presets) and reuses them when it is run again.
A reused record is only trusted if it proves that the current code computed it
for the current plan:

- ``plan_digest``: the SHA-256 of the record's full, normalised recipe (for a
  campaign row, its :class:`~ftc_pin.studies.campaign.spec.ScenarioSpec`);
- ``code_version`` and ``code_digest``: the package version and the SHA-256 of
  every source file of the installed ``ftc_pin`` package (``*.py`` and the
  bundled URDFs) and of the versions of Pinocchio, numpy, numba and MuJoCo, so
  that any change to the code or to those libraries makes older records stale;
- ``record_digest``: the SHA-256 of the record's own contents, so that an edited
  record is recognised.

:func:`seal` adds the three, :func:`why_not_current` says why a record may not be
reused (or returns ``None``). These digests detect edits, stale and foreign
records; they are not a signature: someone who recomputes the digest after an
edit is not stopped.
"""

from __future__ import annotations

import hashlib
import json
import math
from collections.abc import Mapping
from functools import lru_cache
from pathlib import Path
from typing import Any, NamedTuple

__all__ = [
    "DEPENDENCIES",
    "PROVENANCE_KEYS",
    "NotCurrent",
    "code_identity",
    "digest",
    "seal",
    "stamp",
    "why_not_current",
]

#: the keys :func:`seal` adds to a record
PROVENANCE_KEYS = ("plan_digest", "code_version", "code_digest", "record_digest")


def _canonical(x: Any) -> Any:
    """A JSON-ready copy with a single spelling for every value (tuples as lists, inf as text)."""
    if isinstance(x, Mapping):
        return {str(k): _canonical(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_canonical(v) for v in x]
    if hasattr(x, "item") and callable(x.item) and getattr(x, "ndim", 1) == 0:
        x = x.item()  # numpy scalars
    if isinstance(x, float):
        if math.isnan(x):
            return None
        if math.isinf(x):
            return "inf" if x > 0 else "-inf"
        return x
    if x is None or isinstance(x, (bool, int, str)):
        return x
    return str(x)


def digest(obj: Any) -> str:
    """The SHA-256 (hex) of ``obj`` as canonical JSON (sorted keys; tuples and lists alike)."""
    blob = json.dumps(_canonical(obj), sort_keys=True, separators=(",", ":"), allow_nan=False)
    return hashlib.sha256(blob.encode()).hexdigest()


#: the installed distributions whose versions are part of the code's identity (the
#: dynamics, the arrays, the compiled kernels, the second engine)
DEPENDENCIES = ("pin", "numpy", "numba", "mujoco")


def _dependency_versions() -> str:
    from importlib import metadata

    out = []
    for name in DEPENDENCIES:
        try:
            out.append(f"{name}=={metadata.version(name)}")
        except metadata.PackageNotFoundError:
            out.append(f"{name} absent")
    return ", ".join(out)


@lru_cache(maxsize=1)
def code_identity() -> tuple[str, str]:
    """``(version, digest)`` of the code in use: the SHA-256 covers every source file of
    the ``ftc_pin`` package and the versions of :data:`DEPENDENCIES` (once per process)."""
    from .. import __version__

    root = Path(__file__).resolve().parent.parent
    h = hashlib.sha256(_dependency_versions().encode() + b"\0")
    for p in source_files():
        h.update(p.relative_to(root).as_posix().encode() + b"\0")
        h.update(p.read_bytes() + b"\0")
    return __version__, h.hexdigest()


#: what :func:`code_identity` hashes: the Python, the bundled URDFs and the compiled
#: plant step's C++ source (:mod:`ftc_pin.plant.native`)
SOURCE_SUFFIXES = (".py", ".urdf", ".cpp")


def source_files() -> list[Path]:
    """The installed package's files that :func:`code_identity` covers, in its order."""
    root = Path(__file__).resolve().parent.parent
    found = (p for p in root.rglob("*") if p.suffix in SOURCE_SUFFIXES and p.is_file())
    return sorted(p for p in found if "__pycache__" not in p.parts)


class NotCurrent(NamedTuple):
    """Why a record may not be reused: ``kind`` (``unsealed``, ``edited``, ``foreign`` or
    ``stale``) and a sentence for the user."""

    kind: str
    reason: str


def _contents(record: Mapping[str, Any]) -> dict[str, Any]:
    return {k: v for k, v in record.items() if k != "record_digest"}


def seal(record: Mapping[str, Any], plan_digest: str) -> dict[str, Any]:
    """``record`` with its plan digest, the code's identity and its own digest added."""
    version, code = code_identity()
    out = {k: v for k, v in record.items() if k not in PROVENANCE_KEYS}
    out.update(plan_digest=plan_digest, code_version=version, code_digest=code)
    out["record_digest"] = digest(out)
    return out


def why_not_current(record: Mapping[str, Any], plan_digest: str) -> NotCurrent | None:
    """Why ``record`` may not be reused for this plan by this code; ``None`` if it may.

    Checked in this order: no provenance (``unsealed``: written before records
    were sealed, or by hand), its digest does not match its contents (``edited``),
    computed for another plan (``foreign``), computed by other code (``stale``).
    """
    missing = [k for k in PROVENANCE_KEYS if k not in record]
    if missing:
        return NotCurrent(
            "unsealed", f"it has no {missing[0]} (written by hand or by ftc_pin < 0.3)"
        )
    if record["record_digest"] != digest(_contents(record)):
        return NotCurrent("edited", "its contents do not match its digest (edited after the run)")
    if record["plan_digest"] != plan_digest:
        return NotCurrent("foreign", "it was computed for another plan (its plan digest differs)")
    version, code = code_identity()
    if record["code_digest"] != code:
        if record["code_version"] != version:
            return NotCurrent(
                "stale", f"it was computed by ftc_pin {record['code_version']}, not {version}"
            )
        return NotCurrent(
            "stale",
            f"it was computed by other code (ftc_pin {version} with another source or "
            "dependency digest)",
        )
    return None


def stamp(plan_digest: str, rows: int, planned: int | None = None) -> str:
    """The provenance line of a published table: the code and the plan its rows come from."""
    version, code = code_identity()
    of = f" of the plan's {planned}" if planned is not None else ""
    return (
        f"Computed from {rows}{of} rows, every one sealed by ftc_pin {version} "
        f"(source SHA-256 {code[:12]}) for plan {plan_digest[:12]} "
        "(`ftc_pin.studies.provenance`)."
    )
