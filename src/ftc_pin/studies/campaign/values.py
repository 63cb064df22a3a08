"""The checks of a campaign's values: type, range and finiteness, each naming its key.

One place for them: :mod:`~ftc_pin.studies.campaign.toml` applies them to a
TOML file's tables and :class:`~ftc_pin.studies.campaign.spec.Campaign` to its
own fields, so a plan built in Python is checked the same way. Each raises
:class:`~ftc_pin.CampaignError` with the key, the value and what was expected.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from typing import Any

from ...exceptions import CampaignError
from ..rigs import RIG_PRESETS

__all__ = [
    "MAX_SCENARIOS",
    "ENGINES",
    "FRICTIONS",
    "PLANT_PRESETS",
    "REFERENCE_KEYS",
    "REFERENCE_KINDS",
    "bad",
    "boolean",
    "disturbance_table",
    "joint_list",
    "need",
    "number",
    "numbers",
    "pair",
    "plant_table",
    "multisine_table",
    "reference_table",
    "table",
    "tables",
    "text",
    "text_list",
    "whole",
]

#: references a campaign's robot may track
REFERENCE_KINDS = ("paper", "sinusoid", "panda_path", "multisine")

#: the true plants a campaign's robot may have (the one plant builder's, :mod:`..rigs`)
PLANT_PRESETS = RIG_PRESETS
#: the joint frictions a plant may add that no controller's model has
FRICTIONS = ("none", "panda")
#: the plant engines a campaign's robot may run on
ENGINES = ("pinocchio", "mujoco")

#: the largest plan a campaign accepts: robots x controllers x faults scenarios (and the
#: largest ``faults.random.count``, checked before anything is drawn); split larger plans
MAX_SCENARIOS = 100_000

#: the keys of a robot's ``reference`` table, by kind (besides ``kind``), and the required ones
REFERENCE_KEYS: Mapping[str, tuple[str, ...]] = {
    "paper": (),
    "sinusoid": ("amplitude", "frequency", "phase", "offset"),
    "panda_path": ("segment",),
    "multisine": ("path", "home"),
}
_REFERENCE_REQUIRED: Mapping[str, tuple[str, ...]] = {
    "sinusoid": ("amplitude", "frequency"),
    "multisine": ("path",),
}


def _shown(value: Any) -> str:
    s = repr(value)
    return s if len(s) <= 120 else s[:117] + "..."


def bad(key: str, value: Any, expected: str) -> CampaignError:
    """The error for ``key = value``: what was given and what was expected."""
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
        raise bad(key, value, what)
    x = float(value)
    if not finite:
        return x
    if not math.isfinite(x):
        raise bad(key, value, f"a finite {what[2:]}")
    if (minimum is not None and not x >= minimum) or (above is not None and not x > above):
        raise bad(key, value, what)
    return x


def whole(value: Any, key: str, *, minimum: int = 0, maximum: int | None = None) -> int:
    """``value`` as an int: a whole number (``3`` or ``3.0``) in ``[minimum, maximum]``."""
    what = f"a whole number >= {minimum}"
    if maximum is not None:
        what = f"a whole number in [{minimum}, {maximum}]"
    if not _is_number(value) or not math.isfinite(value) or value != int(value):
        raise bad(key, value, what)
    n = int(value)
    if n < minimum or (maximum is not None and n > maximum):
        raise bad(key, value, what)
    return n


def boolean(value: Any, key: str) -> bool:
    """``value`` if it is a bool (TOML ``true``/``false``); a string ``"false"`` is refused."""
    if not isinstance(value, bool):
        raise bad(key, value, "true or false (a TOML boolean, not a string)")
    return value


def text(value: Any, key: str, choices: Iterable[str] | None = None) -> str:
    """``value`` if it is a non-empty string (one of ``choices`` when given)."""
    if choices is not None:
        choices = tuple(choices)
        if not (isinstance(value, str) and value in choices):
            raise bad(key, value, f"one of {', '.join(choices)}")
        return value
    if not isinstance(value, str) or not value:
        raise bad(key, value, "a non-empty string")
    return value


def _list(value: Any, key: str, what: str) -> Sequence[Any]:
    if isinstance(value, (str, bytes)) or not isinstance(value, (list, tuple)):
        raise bad(key, value, f"a list of {what}")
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
            raise bad(f"{key}[{i}]", x, "a joint name or index")
    return tuple(out)


def numbers(value: Any, key: str, **bounds: Any) -> tuple[float, ...]:
    """``value`` as a tuple of floats, each checked by :func:`number` with ``bounds``."""
    items = _list(value, key, "numbers")
    return tuple(number(x, f"{key}[{i}]", **bounds) for i, x in enumerate(items))


def pair(value: Any, key: str, **bounds: Any) -> tuple[float, float]:
    """``value`` as ``(low, high)`` with ``low <= high``, each checked by :func:`number`."""
    out = numbers(value, key, **bounds)
    if len(out) != 2 or not out[0] <= out[1]:
        raise bad(key, value, "[low, high] with low <= high")
    return out  # type: ignore[return-value]


def table(value: Any, key: str, allowed: Iterable[str] | None = None) -> Mapping[str, Any]:
    """``value`` if it is a table whose keys are all in ``allowed`` (any keys if None)."""
    if not isinstance(value, Mapping):
        raise bad(key, value, "a table, e.g. { key = value }")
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
            raise bad(key, value, "a number or a non-empty list of numbers")
        numbers(value, key, **bounds)
    else:
        number(value, key, **bounds)


def _is_real(x: Any) -> bool:
    return isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x)


def multisine_table(ref: Mapping[str, Any]) -> Mapping[str, Any]:
    """A ``multisine`` reference with a whole ``path`` as an int and a numeric ``home``
    as floats (``7.0`` and ``7``, ``[0, 1]`` and ``[0.0, 1.0]`` are the same path and
    so the same scenario id); anything else is left for the validation to name."""
    out = dict(ref)
    path = out.get("path")
    if _is_real(path) and path == int(path):
        out["path"] = int(path)
    home = out.get("home")
    if isinstance(home, (list, tuple)) and home and all(_is_real(x) for x in home):
        out["home"] = [float(x) for x in home]
    return out


def reference_table(value: Any, key: str) -> Mapping[str, Any]:
    """A robot's ``reference``: ``kind`` and only the keys of that kind, each of its type.

    ``paper`` takes none; ``sinusoid`` takes ``amplitude`` and ``frequency``
    (required), ``phase`` and ``offset`` (numbers or lists of numbers, per
    joint; :class:`~ftc_pin.references.Sinusoid`); ``panda_path`` takes
    ``segment`` (seconds per segment, > 0); ``multisine`` (the benchmark's paths,
    :func:`~ftc_pin.studies.paths.multisine`) takes ``path`` (its seed, a whole
    number >= 0, required) and ``home`` (the pose it moves about [rad], one per
    joint; default: the middle of the joint ranges). Returned unchanged (scenario
    ids hash it).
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
        if k == "path":
            whole(v, f"{key}.{k}")
        elif k == "home":
            numbers(v, f"{key}.{k}", unit="rad")
        elif k == "frequency":
            _number_or_numbers(v, f"{key}.{k}", minimum=0.0, unit="Hz")
        elif k == "segment":
            _number_or_numbers(v, f"{key}.{k}", above=0.0, unit="s")
        else:
            _number_or_numbers(v, f"{key}.{k}", unit="rad")
    for k in _REFERENCE_REQUIRED.get(kind, ()):
        what = "a number or a list of numbers"
        if k == "path":
            what = "a whole number >= 0 (the path's seed)"
        need(ref, k, key, f"{what} for a {kind} reference")
    return value


def plant_table(value: Any, key: str) -> Mapping[str, Any]:
    """A robot's ``plant``: ``preset``, ``seed`` (a whole number >= 0, of the sensor noise;
    refused with the ideal preset, which has none), ``payload`` (``link``, ``mass`` > 0
    [kg], ``com`` [x, y, z] [m]), ``spread`` (a whole number >= 0: the seed of the true
    link parameters' spread) and ``friction`` (one of :data:`FRICTIONS`). Returned unchanged."""
    p = table(value, key, ("preset", "payload", "seed", "spread", "friction"))
    if "spread" in p:
        whole(p["spread"], f"{key}.spread")
    if "friction" in p:
        text(p["friction"], f"{key}.friction", FRICTIONS)
    if "preset" in p:
        text(p["preset"], f"{key}.preset", PLANT_PRESETS)
    if "seed" in p:
        whole(p["seed"], f"{key}.seed")
        if p.get("preset", "ideal") == "ideal":  # the seed would change nothing
            raise bad(
                f"{key}.seed",
                p["seed"],
                'no seed with the ideal plant (preset omitted or "ideal"): it has no sensor '
                "noise to seed; remove it, or choose another preset: "
                + ", ".join(x for x in PLANT_PRESETS if x != "ideal"),
            )
    if "payload" in p:
        where = f"{key}.payload"
        pl = table(p["payload"], where, ("link", "mass", "com"))
        text(need(pl, "link", where, "the name of the link that carries it"), f"{where}.link")
        number(need(pl, "mass", where, "its mass > 0 kg"), f"{where}.mass", above=0.0, unit="kg")
        if "com" in pl:
            com = numbers(pl["com"], f"{where}.com", unit="m")
            if len(com) != 3:
                raise bad(f"{where}.com", pl["com"], "[x, y, z] in the link's frame [m]")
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
