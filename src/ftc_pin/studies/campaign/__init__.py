"""Fault campaigns: the spec and its grid, the TOML form, the runs and their storage, the report."""

from .report import report, summarize
from .run import CampaignResult, run_campaign, run_scenario
from .spec import Campaign, ControllerSpec, FaultSet, RobotSpec, ScenarioSpec
from .toml import campaign_from_dict, load_campaign

__all__ = [
    "Campaign",
    "CampaignResult",
    "ControllerSpec",
    "FaultSet",
    "RobotSpec",
    "ScenarioSpec",
    "campaign_from_dict",
    "load_campaign",
    "report",
    "run_campaign",
    "run_scenario",
    "summarize",
]
