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

import sys
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from ...exceptions import CampaignError
from .spec import Campaign, ControllerSpec, FaultSet, RobotSpec
from .validate import min_hold_error
from .values import (
    ENGINES,
    MAX_SCENARIOS,
    bad,
    boolean,
    joint_list,
    need,
    number,
    numbers,
    pair,
    table,
    tables,
    text,
    text_list,
    whole,
)

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

__all__ = ["campaign_from_dict", "load_campaign"]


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
    except RecursionError:  # tomllib parses nested arrays and tables recursively
        raise CampaignError(
            f"{path}: arrays or tables nested too deeply to read; "
            "expected a TOML campaign plan (docs/campaigns.md)"
        ) from None
    return campaign_from_dict(data, source=str(path))


def campaign_from_dict(data: Mapping[str, Any], *, source: str = "<dict>") -> Campaign:
    """Build a campaign from the TOML structure (a dict); errors start with ``source``."""
    try:
        return _campaign(data, source)
    except CampaignError as exc:
        raise CampaignError(f"{source}: {exc}") from None
    except RecursionError:  # a value nested too deeply for the checks (or the digest)
        raise CampaignError(
            f"{source}: a value is nested too deeply; expected the tables of a campaign plan"
        ) from None


# ------------------------------------------------------------------ value checks
def _numeric(x: Any) -> bool:
    return isinstance(x, (int, float)) and not isinstance(x, bool) and x == x


def _campaign(data: Mapping[str, Any], source: str) -> Campaign:
    table(data, "", ("campaign", "robots", "controllers", "faults", "disturbance"))
    head = table(
        data.get("campaign", {}),
        "campaign",
        (
            "name",
            "duration",
            "dt",
            "seed",
            "position_band",
            "speed_band",
            "min_hold",
            "healthy_from",
        ),
    )
    robots = []
    for i, r in enumerate(tables(need(data, "robots", "", "[[robots]] tables"), "robots")):
        where = f"robots[{i}]"
        table(
            r,
            where,
            (
                "source",
                "gravity",
                "locked_joints",
                "reference",
                "start_on_reference",
                "plant",
                "engine",
            ),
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
                engine=text(r.get("engine", "pinocchio"), f"{where}.engine", ENGINES),
            )
        )
    controllers = []
    for i, c in enumerate(
        tables(need(data, "controllers", "", "[[controllers]] tables"), "controllers")
    ):
        where = f"controllers[{i}]"
        table(c, where, ("name", "kind", "gains", "options", "observer", "command_rate", "hedge"))
        gains = c.get("gains", "default")
        if not isinstance(gains, (str, Mapping)):
            raise bad(f"{where}.gains", gains, "a preset name or a table of gain values")
        controllers.append(
            ControllerSpec(
                name=text(need(c, "name", where, "a label for the table"), f"{where}.name"),
                kind=text(need(c, "kind", where, "a controller kind"), f"{where}.kind"),
                gains=gains if isinstance(gains, str) else dict(gains),
                options=dict(table(c.get("options", {}), f"{where}.options")),
                observer=_optional(c, "observer", where, "1/s"),
                command_rate=_optional(c, "command_rate", where, "N m/s"),
                hedge=_optional(c, "hedge", where, "rad/s"),
            )
        )
    fd = table(
        data.get("faults", {}),
        "faults",
        ("kind", "joints", "factors", "onsets", "random", "healthy"),
    )
    rnd = table(fd.get("random", {}), "faults.random", ("count", "factor", "onset"))
    kinds = fd.get("kind", "loss_of_effectiveness")
    if "factor" in rnd and kinds in ("locked", ["locked"]):  # the draw would be ignored
        raise bad(
            "faults.random.factor",
            rnd["factor"],
            'no factor with faults.kind = "locked": a locked joint has none (its random '
            "draws are a joint and an onset); remove it",
        )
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
    if "min_hold" in head and _numeric(head["min_hold"]) and _numeric(head.get("duration")):
        if not head["min_hold"] < head["duration"]:  # given, even = the default: refused
            raise min_hold_error(head["min_hold"], head["duration"])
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
        healthy_from=number(
            head.get("healthy_from", 0.5), "campaign.healthy_from", minimum=0.0, unit="s"
        ),
    )


def _optional(c: Mapping[str, Any], key: str, where: str, unit: str) -> float | None:
    """``c[key]`` as a number > 0, or None when it is not given."""
    if key not in c:
        return None
    return number(c[key], f"{where}.{key}", above=0.0, unit=unit)
