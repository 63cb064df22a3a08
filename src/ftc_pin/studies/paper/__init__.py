"""The paper's simulation study: its cases as scenarios, the reproduction of Table 1, its page."""

from .cases import PAPER_CASES, TABLE1_CLAIMS, PaperCase, paper_case, paper_scenario
from .reproduce import Reproduction, ReproductionSettings, reproduce, run_paper_case

__all__ = [
    "PAPER_CASES",
    "TABLE1_CLAIMS",
    "PaperCase",
    "Reproduction",
    "ReproductionSettings",
    "paper_case",
    "paper_scenario",
    "reproduce",
    "run_paper_case",
]
