"""The TOML form of a campaign (see :mod:`ftc_pin.studies.campaign.spec` for an example).

Unknown keys and bad values raise :class:`~ftc_pin.CampaignError` naming the
file (once), the key, the value and what was expected.

The value checks live here, in one place: :func:`number`, :func:`whole`,
:func:`boolean`, :func:`text`, :func:`text_list`, :func:`numbers`,
:func:`pair`, :func:`table` and the per-table checks :func:`reference_table`,
:func:`plant_table` and :func:`disturbance_table`. Each raises a
:class:`~ftc_pin.CampaignError` ``"<key> = <value>; expected <what>"``
without a file or campaign name; the caller adds that prefix once.
:class:`~ftc_pin.studies.campaign.spec.Campaign` uses the same checks on the
values it is built with, so a campaign built in Python is checked alike, and
adds the checks between fields (onset against duration, dt against
duration, factor ranges per fault kind, the size of the plan).
"""

from __future__ import annotations

import math
import sys
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

from ...exceptions import CampaignError
from .spec import (
    MAX_SCENARIOS,
    PLANT_PRESETS,
    REFERENCE_KINDS,
    Campaign,
    ControllerSpec,
    FaultSet,
    RobotSpec,
)

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

__all__ = [
    "boolean",
    "campaign_from_dict",
    "disturbance_table",
    "joint_list",
    "load_campaign",
    "number",
    "numbers",
    "pair",
    "plant_table",
    "reference_table",
    "table",
    "tables",
    "text",
    "text_list",
    "whole",
]

#: the keys of a robot's ``reference`` table, by kind (besides ``kind``), and the required ones
REFERENCE_KEYS: Mapping[str, tuple[str, ...]] = {
    "paper": (),
    "sinusoid": ("amplitude", "frequency", "phase", "offset"),
    "panda_path": ("segment",),
}
_REFERENCE_REQUIRED: Mapping[str, tuple[str, ...]] = {"sinusoid": ("amplitude", "frequency")}


def load_campaign(path: str | Path) -> Campaign:
    """Read a campaign file; unknown keys and bad values name the file, the key and the value."""
    path = Path(path)
    try:
        raw = path.read_bytes()
    except OSError as exc:
        raise CampaignError(
            f"{path}: cannot read the campaign file ({exc.strerror or exc})"
        ) from None
    try:
        text_ = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise CampaignError(
            f"{path}: not a text file (byte {exc.start} is not UTF-8); "
            "expected a TOML campaign plan"
        ) from None
    try:
        data = tomllib.loads(text_)
    except tomllib.TOMLDecodeError as exc:
        raise CampaignError(f"{path}: not valid TOML: {exc}") from None
    return campaign_from_dict(data, source=str(path))


def campaign_from_dict(data: Mapping[str, Any], *, source: str = "<dict>") -> Campaign:
    """Build a campaign from the TOML structure (a dict); errors start with ``source``."""
    try:
        return _campaign(data, source)
    except CampaignError as exc:
        raise CampaignError(f"{source}: {exc}") from None


# ------------------------------------------------------------------ value checks
def _shown(value: Any) -> str:
    s = repr(value)
    return s if len(s) <= 120 else s[:117] + "..."


def _bad(key: str, value: Any, expected: str) -> CampaignError:
    return CampaignError(f"{key} = {_shown(value)}; expected {expected}")


def _is_number(value: Any) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def number(
    value: Any,
    key: str,
    *,
    minimum: float | None = None,
    above: float | None = None,
    finite: bool = True,
    unit: str = "",
) -> float:
    """``value`` as a float: a number (not a bool), finite unless ``finite=False``
    (then any float, for a check of its own later), ``>= minimum`` and ``> above`` when given."""
    what = "a number"
    if minimum is not None:
        what = f"a number >= {minimum:g}"
    if above is not None:
        what = f"a number > {above:g}"
    what += f" [{unit}]" if unit else ""
    if not _is_number(value):
        raise _bad(key, value, what)
    x = float(value)
    if not finite:
        return x
    if not math.isfinite(x):
        raise _bad(key, value, f"a finite {what[2:]}")
    if (minimum is not None and not x >= minimum) or (above is not None and not x > above):
        raise _bad(key, value, what)
    return x


def whole(value: Any, key: str, *, minimum: int = 0, maximum: int | None = None) -> int:
    """``value`` as an int: a whole number (``3`` or ``3.0``) in ``[minimum, maximum]``."""
    what = f"a whole number >= {minimum}"
    if maximum is not None:
        what = f"a whole number in [{minimum}, {maximum}]"
    if not _is_number(value) or not math.isfinite(value) or value != int(value):
        raise _bad(key, value, what)
    n = int(value)
    if n < minimum or (maximum is not None and n > maximum):
        raise _bad(key, value, what)
    return n


def boolean(value: Any, key: str) -> bool:
    """``value`` if it is a bool (TOML ``true``/``false``); a string ``"false"`` is refused."""
    if not isinstance(value, bool):
        raise _bad(key, value, "true or false (a TOML boolean, not a string)")
    return value


def text(value: Any, key: str, choices: Iterable[str] | None = None) -> str:
    """``value`` if it is a non-empty string (one of ``choices`` when given)."""
    if choices is not None:
        choices = tuple(choices)
        if not (isinstance(value, str) and value in choices):
            raise _bad(key, value, f"one of {', '.join(choices)}")
        return value
    if not isinstance(value, str) or not value:
        raise _bad(key, value, "a non-empty string")
    return value


def _list(value: Any, key: str, what: str) -> Sequence[Any]:
    if isinstance(value, (str, bytes)) or not isinstance(value, (list, tuple)):
        raise _bad(key, value, f"a list of {what}")
    return value


def text_list(value: Any, key: str) -> tuple[str, ...]:
    """``value`` as a tuple of strings; a lone string is refused (write ``["joint2"]``)."""
    items = _list(value, key, 'strings, e.g. ["joint2"]')
    return tuple(text(x, f"{key}[{i}]") for i, x in enumerate(items))


def joint_list(value: Any, key: str) -> tuple[str | int, ...]:
    """``value`` as a tuple of joint names or indices (>= 0); a lone string is refused."""
    items = _list(value, key, 'joint names or indices, e.g. ["joint2"]')
    out: list[str | int] = []
    for i, x in enumerate(items):
        if isinstance(x, str):
            out.append(text(x, f"{key}[{i}]"))
        elif _is_number(x):
            out.append(whole(x, f"{key}[{i}]"))
        else:
            raise _bad(f"{key}[{i}]", x, "a joint name or index")
    return tuple(out)


def numbers(value: Any, key: str, **bounds: Any) -> tuple[float, ...]:
    """``value`` as a tuple of floats, each checked by :func:`number` with ``bounds``."""
    items = _list(value, key, "numbers")
    return tuple(number(x, f"{key}[{i}]", **bounds) for i, x in enumerate(items))


def pair(value: Any, key: str, **bounds: Any) -> tuple[float, float]:
    """``value`` as ``(low, high)`` with ``low <= high``, each checked by :func:`number`."""
    out = numbers(value, key, **bounds)
    if len(out) != 2 or not out[0] <= out[1]:
        raise _bad(key, value, "[low, high] with low <= high")
    return out  # type: ignore[return-value]


def table(value: Any, key: str, allowed: Iterable[str] | None = None) -> Mapping[str, Any]:
    """``value`` if it is a table whose keys are all in ``allowed`` (any keys if None)."""
    if not isinstance(value, Mapping):
        raise _bad(key, value, "a table, e.g. { key = value }")
    if allowed is not None:
        allowed = tuple(allowed)
        unknown = sorted(str(k) for k in set(value) - set(allowed))
        if unknown:
            raise CampaignError(
                f"unknown key {key + '.' if key else ''}{unknown[0]!r}; "
                f"expected one of {', '.join(sorted(allowed))}"
            )
    return value


def tables(value: Any, key: str) -> tuple[Mapping[str, Any], ...]:
    """``value`` as an array of tables (``[[key]]`` in TOML)."""
    items = _list(value, key, f"tables ([[{key}]] in TOML)")
    return tuple(table(x, f"{key}[{i}]") for i, x in enumerate(items))


def need(t: Mapping[str, Any], key: str, where: str, expected: str = "") -> Any:
    """``t[key]``, or an error ``"<where>.<key> is missing"``."""
    if key not in t:
        more = f"; expected {expected}" if expected else ""
        raise CampaignError(f"{where + '.' if where else ''}{key} is missing{more}")
    return t[key]


def _number_or_numbers(value: Any, key: str, **bounds: Any) -> None:
    if isinstance(value, (list, tuple)):
        if not value:
            raise _bad(key, value, "a number or a non-empty list of numbers")
        numbers(value, key, **bounds)
    else:
        number(value, key, **bounds)


def reference_table(value: Any, key: str) -> Mapping[str, Any]:
    """A robot's ``reference``: ``kind`` and only the keys of that kind, each of its type.

    ``paper`` takes none; ``sinusoid`` takes ``amplitude`` and ``frequency``
    (required), ``phase`` and ``offset`` (numbers or lists of numbers, per
    joint; :class:`~ftc_pin.references.Sinusoid`); ``panda_path`` takes
    ``segment`` (seconds per segment, > 0). Returned unchanged (scenario ids hash it).
    """
    ref = table(value, key)
    kind = text(
        need(ref, "kind", key, f"one of {', '.join(REFERENCE_KINDS)}"),
        f"{key}.kind",
        REFERENCE_KINDS,
    )
    allowed = REFERENCE_KEYS[kind]
    unknown = sorted(str(k) for k in set(ref) - {"kind", *allowed})
    if unknown:
        takes = f"one of {', '.join(sorted(allowed))}" if allowed else "no key but kind"
        raise CampaignError(
            f"unknown key {key}.{unknown[0]!r} for a {kind} reference; it takes {takes}"
        )
    for k, v in ref.items():
        if k == "kind":
            continue
        if k == "frequency":
            _number_or_numbers(v, f"{key}.{k}", minimum=0.0, unit="Hz")
        elif k == "segment":
            _number_or_numbers(v, f"{key}.{k}", above=0.0, unit="s")
        else:
            _number_or_numbers(v, f"{key}.{k}", unit="rad")
    for k in _REFERENCE_REQUIRED.get(kind, ()):
        need(ref, k, key, f"a number or a list of numbers for a {kind} reference")
    return value


def plant_table(value: Any, key: str) -> Mapping[str, Any]:
    """A robot's ``plant``: ``preset``, ``seed`` (a whole number >= 0, of the sensor noise)
    and ``payload`` (``link``, ``mass`` > 0 [kg], ``com`` [x, y, z] [m]). Returned unchanged."""
    p = table(value, key, ("preset", "payload", "seed"))
    if "preset" in p:
        text(p["preset"], f"{key}.preset", PLANT_PRESETS)
    if "seed" in p:
        whole(p["seed"], f"{key}.seed")
    if "payload" in p:
        where = f"{key}.payload"
        pl = table(p["payload"], where, ("link", "mass", "com"))
        text(need(pl, "link", where, "the name of the link that carries it"), f"{where}.link")
        number(need(pl, "mass", where, "its mass > 0 kg"), f"{where}.mass", above=0.0, unit="kg")
        if "com" in pl:
            com = numbers(pl["com"], f"{where}.com", unit="m")
            if len(com) != 3:
                raise _bad(f"{where}.com", pl["com"], "[x, y, z] in the link's frame [m]")
    return value


def disturbance_table(value: Any, key: str) -> Mapping[str, Any]:
    """The ``disturbance``: ``kind = "sinusoidal_velocity"`` and ``amplitude`` >= 0 [N m]."""
    d = table(value, key, ("kind", "amplitude"))
    if "kind" in d:
        text(d["kind"], f"{key}.kind", ("sinusoidal_velocity",))
    if "amplitude" in d:
        number(d["amplitude"], f"{key}.amplitude", minimum=0.0, unit="N m")
    return value


# ------------------------------------------------------------------ the plan
def _campaign(data: Mapping[str, Any], source: str) -> Campaign:
    table(data, "", ("campaign", "robots", "controllers", "faults", "disturbance"))
    head = table(
        data.get("campaign", {}),
        "campaign",
        ("name", "duration", "dt", "seed", "position_band", "speed_band", "min_hold"),
    )
    robots = []
    for i, r in enumerate(tables(need(data, "robots", "", "[[robots]] tables"), "robots")):
        where = f"robots[{i}]"
        table(
            r,
            where,
            ("source", "gravity", "locked_joints", "reference", "start_on_reference", "plant"),
        )
        gravity = r.get("gravity")
        robots.append(
            RobotSpec(
                source=text(
                    need(r, "source", where, "a robot name or a URDF path"), f"{where}.source"
                ),
                gravity=None if gravity is None else number(gravity, f"{where}.gravity"),
                locked_joints=text_list(r.get("locked_joints", ()), f"{where}.locked_joints"),
                reference=dict(table(r.get("reference", {"kind": "paper"}), f"{where}.reference")),
                start_on_reference=boolean(
                    r.get("start_on_reference", False), f"{where}.start_on_reference"
                ),
                plant=dict(table(r.get("plant", {}), f"{where}.plant")),
            )
        )
    controllers = []
    for i, c in enumerate(
        tables(need(data, "controllers", "", "[[controllers]] tables"), "controllers")
    ):
        where = f"controllers[{i}]"
        table(c, where, ("name", "kind", "gains", "options"))
        gains = c.get("gains", "default")
        if not isinstance(gains, (str, Mapping)):
            raise _bad(f"{where}.gains", gains, "a preset name or a table of gain values")
        controllers.append(
            ControllerSpec(
                name=text(need(c, "name", where, "a label for the table"), f"{where}.name"),
                kind=text(need(c, "kind", where, "a controller kind"), f"{where}.kind"),
                gains=gains if isinstance(gains, str) else dict(gains),
                options=dict(table(c.get("options", {}), f"{where}.options")),
            )
        )
    fd = table(
        data.get("faults", {}),
        "faults",
        ("kind", "joints", "factors", "onsets", "random", "healthy"),
    )
    rnd = table(fd.get("random", {}), "faults.random", ("count", "factor", "onset"))
    kinds = fd.get("kind", "loss_of_effectiveness")
    faults = FaultSet(
        kinds=(kinds,) if isinstance(kinds, str) else text_list(kinds, "faults.kind"),
        joints=joint_list(fd.get("joints", ()), "faults.joints"),
        factors=numbers(fd.get("factors", []), "faults.factors"),
        onsets=numbers(fd.get("onsets", []), "faults.onsets", finite=False),
        # bounded before anything is drawn
        random_count=whole(rnd.get("count", 0), "faults.random.count", maximum=MAX_SCENARIOS),
        random_factor=pair(rnd.get("factor", [0.1, 1.0]), "faults.random.factor"),
        random_onset=pair(rnd.get("onset", [1.0, 1.0]), "faults.random.onset"),
        healthy=boolean(fd.get("healthy", False), "faults.healthy"),
    )
    dist = data.get("disturbance")
    if dist is not None:
        dist = dict(table(dist, "disturbance"))
    return Campaign(
        name=text(head.get("name", Path(source).stem), "campaign.name"),
        robots=tuple(robots),
        controllers=tuple(controllers),
        faults=faults,
        duration=number(
            need(head, "duration", "campaign", "the duration of each run [s]"),
            "campaign.duration",
        ),
        dt=number(need(head, "dt", "campaign", "the control period [s]"), "campaign.dt"),
        disturbance=dist,
        seed=whole(head.get("seed", 0), "campaign.seed"),
        position_band=number(head.get("position_band", 0.02), "campaign.position_band"),
        speed_band=number(head.get("speed_band", 0.1), "campaign.speed_band"),
        min_hold=number(head.get("min_hold", 1.0), "campaign.min_hold"),
    )
