"""A rough forecast of a campaign's cost: scenarios, control periods, time and memory.

:meth:`ftc_pin.studies.campaign.spec.Campaign.estimate` fills a
:class:`CampaignEstimate`; ``ftc-pin campaign`` prints it before a large plan
starts. The time per period is a measured constant, good for an order of
magnitude only.
"""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ["ROW_BYTES", "STEP_US", "STEP_US_PER_DOF", "CampaignEstimate"]

#: rough wall time of one simulated control period on one core [µs]:
#: ``STEP_US + STEP_US_PER_DOF * n`` for an n-joint arm. Measured on the bundled
#: campaigns (two_link at 1e-4 s: about 80 µs; the Panda at 1e-3 s: about 130 µs) on a
#: loaded 2-core machine; only good for an order of magnitude (:meth:`Campaign.estimate`).
STEP_US = 60.0
STEP_US_PER_DOF = 10.0

#: rough size of one row (its JSON file, and its line of the table) [bytes]
ROW_BYTES = 1_000


@dataclass(frozen=True)
class CampaignEstimate:
    """A rough forecast of a campaign's cost (:meth:`Campaign.estimate`).

    Attributes:
        scenarios: runs in the plan.
        steps: simulated control periods, all runs together.
        cpu_seconds: one core's time for all of them [s] (:data:`STEP_US`: rough).
        rows_bytes: the rows on disk and the table in memory [bytes].
        run_bytes: the time series one run holds in memory, in each worker [bytes].
        series_bytes: with ``keep_series``, the series on disk (uncompressed) [bytes].
    """

    scenarios: int
    steps: int
    cpu_seconds: float
    rows_bytes: int
    run_bytes: int
    series_bytes: int

    def wall_seconds(self, workers: int = 1) -> float:
        """The wall time on ``workers`` processes [s], as rough as :attr:`cpu_seconds`."""
        return self.cpu_seconds / max(1, int(workers))

    def describe(self, workers: int = 1) -> str:
        """One line: sizes, time on ``workers`` processes and memory."""
        series = f", series {_size(self.series_bytes)} on disk" if self.series_bytes else ""
        return (
            f"{self.scenarios} scenarios, {self.steps:.3g} control periods: roughly "
            f"{_duration(self.wall_seconds(workers))} on {max(1, int(workers))} process(es) "
            f"(a rough {STEP_US:g} + {STEP_US_PER_DOF:g} n µs per period of an n-joint arm), "
            f"rows {_size(self.rows_bytes)}, {_size(self.run_bytes)} per run in each "
            f"worker{series}"
        )


def _size(n: float) -> str:
    for unit in ("B", "kB", "MB", "GB"):
        if n < 1000:
            return f"{n:.3g} {unit}"
        n /= 1000
    return f"{n:.3g} TB"


def _duration(s: float) -> str:
    if s < 120:
        return f"{s:.0f} s"
    if s < 7200:
        return f"{s / 60:.0f} min"
    return f"{s / 3600:.1f} h"
