"""The TOML form of a campaign (see :mod:`ftc_pin.studies.campaign.spec` for an example).

Unknown keys and bad values raise :class:`~ftc_pin.CampaignError` naming the
file and the key.
"""

from __future__ import annotations

import sys
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

from ...exceptions import CampaignError
from .spec import Campaign, ControllerSpec, FaultSet, RobotSpec

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

__all__ = ["campaign_from_dict", "load_campaign"]


def load_campaign(path: str | Path) -> Campaign:
    """Read a campaign file; unknown keys and bad values name the key and the file."""
    path = Path(path)
    try:
        text = path.read_text()
    except OSError as exc:
        raise CampaignError(f"{path}: cannot read the campaign file ({exc.strerror})") from None
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise CampaignError(f"{path}: not valid TOML: {exc}") from None
    return campaign_from_dict(data, source=str(path))


def campaign_from_dict(data: Mapping[str, Any], *, source: str = "<dict>") -> Campaign:
    """Build a campaign from the TOML structure (a dict)."""

    def check(table: Mapping[str, Any], allowed: Iterable[str], where: str) -> None:
        if not isinstance(table, Mapping):
            raise CampaignError(f"{source}: {where} must be a table, got {table!r}")
        unknown = sorted(set(table) - set(allowed))
        if unknown:
            raise CampaignError(
                f"{source}: unknown key {where + '.' if where else ''}{unknown[0]!r}; "
                f"expected one of {', '.join(sorted(allowed))}"
            )

    def need(table: Mapping[str, Any], key: str, where: str) -> Any:
        if key not in table:
            raise CampaignError(f"{source}: missing key {where}.{key}")
        return table[key]

    def number(value: Any, key: str, kind: type = float) -> Any:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise CampaignError(f"{source}: {key} = {value!r}; expected a number")
        if kind is int and value != int(value):
            raise CampaignError(f"{source}: {key} = {value!r}; expected a whole number")
        return kind(value)

    def numbers(value: Any, key: str) -> tuple[float, ...]:
        if not isinstance(value, (list, tuple)):
            raise CampaignError(f"{source}: {key} = {value!r}; expected a list of numbers")
        return tuple(number(x, f"{key}[{i}]") for i, x in enumerate(value))

    def pair(value: Any, key: str) -> tuple[float, float]:
        out = numbers(value, key)
        if len(out) != 2 or not out[0] <= out[1]:
            raise CampaignError(
                f"{source}: {key} = {value!r}; expected [low, high] with low <= high"
            )
        return out  # type: ignore[return-value]

    check(data, ("campaign", "robots", "controllers", "faults", "disturbance"), "")
    head = data.get("campaign", {})
    check(
        head,
        ("name", "duration", "dt", "seed", "position_band", "speed_band", "min_hold"),
        "campaign",
    )
    robots = []
    for i, r in enumerate(need(data, "robots", "")):
        where = f"robots[{i}]"
        check(
            r,
            ("source", "gravity", "locked_joints", "reference", "start_on_reference", "plant"),
            where,
        )
        ref = dict(r.get("reference", {"kind": "paper"}))
        robots.append(
            RobotSpec(
                source=str(need(r, "source", where)),
                gravity=None
                if r.get("gravity") is None
                else number(r["gravity"], f"{where}.gravity"),
                locked_joints=tuple(r.get("locked_joints", ())),
                reference=ref,
                start_on_reference=bool(r.get("start_on_reference", False)),
                plant=dict(r.get("plant", {})),
            )
        )
    controllers = []
    for i, c in enumerate(need(data, "controllers", "")):
        where = f"controllers[{i}]"
        check(c, ("name", "kind", "gains", "options"), where)
        controllers.append(
            ControllerSpec(
                name=str(need(c, "name", where)),
                kind=str(need(c, "kind", where)),
                gains=c.get("gains", "default"),
                options=dict(c.get("options", {})),
            )
        )
    fd = data.get("faults", {})
    check(fd, ("kind", "joints", "factors", "onsets", "random", "healthy"), "faults")
    rnd = fd.get("random", {})
    check(rnd, ("count", "factor", "onset"), "faults.random")
    kinds = fd.get("kind", "loss_of_effectiveness")
    faults = FaultSet(
        kinds=(kinds,) if isinstance(kinds, str) else tuple(str(k) for k in kinds),
        joints=tuple(fd.get("joints", ())),
        factors=numbers(fd.get("factors", []), "faults.factors"),
        onsets=numbers(fd.get("onsets", []), "faults.onsets"),
        random_count=number(rnd.get("count", 0), "faults.random.count", int),
        random_factor=pair(rnd.get("factor", [0.1, 1.0]), "faults.random.factor"),
        random_onset=pair(rnd.get("onset", [1.0, 1.0]), "faults.random.onset"),
        healthy=bool(fd.get("healthy", False)),
    )
    dist = data.get("disturbance")
    if dist is not None:
        check(dist, ("kind", "amplitude"), "disturbance")
        if dist.get("kind", "sinusoidal_velocity") != "sinusoidal_velocity":
            raise CampaignError(
                f"{source}: disturbance.kind = {dist.get('kind')!r}; expected 'sinusoidal_velocity'"
            )
    try:
        return Campaign(
            name=str(head.get("name", Path(source).stem)),
            robots=tuple(robots),
            controllers=tuple(controllers),
            faults=faults,
            duration=number(need(head, "duration", "campaign"), "campaign.duration"),
            dt=number(need(head, "dt", "campaign"), "campaign.dt"),
            disturbance=dict(dist) if dist is not None else None,
            seed=number(head.get("seed", 0), "campaign.seed", int),
            position_band=number(head.get("position_band", 0.02), "campaign.position_band"),
            speed_band=number(head.get("speed_band", 0.1), "campaign.speed_band"),
            min_hold=number(head.get("min_hold", 1.0), "campaign.min_hold"),
        )
    except CampaignError as exc:
        raise CampaignError(f"{source}: {exc}") from None
