"""Per-cycle timing of the control tick, and its deadline statistics."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

__all__ = ["TickTiming"]


@dataclass(frozen=True)
class TickTiming:
    """How long the tick took, period by period.

    Attributes:
        tick: seconds spent in :meth:`ControlLoop.step` (controller, observer,
            fault injection, safety, recorder), per period.
        cycle: seconds between two readings of the robot, per period (the first
            is 0); on a simulated robot, the wall time of a whole period.
        deadline: the control period [s].
        gc: what the runner did with Python's garbage collector during the loop.
    """

    tick: np.ndarray = field(repr=False)
    cycle: np.ndarray = field(repr=False)
    deadline: float
    gc: str = "enabled"

    def percentiles(self, which: str = "tick") -> dict[str, float]:
        """p50, p99, p99.9 and max [s] of ``"tick"`` or ``"cycle"``."""
        x = self.tick if which == "tick" else self.cycle[1:]
        if x.size == 0:
            return {
                "p50": float("nan"),
                "p99": float("nan"),
                "p99.9": float("nan"),
                "max": float("nan"),
            }
        p50, p99, p999 = np.percentile(x, [50, 99, 99.9])
        return {"p50": float(p50), "p99": float(p99), "p99.9": float(p999), "max": float(x.max())}

    def misses(self) -> int:
        """Ticks that took longer than the period (the deadline)."""
        return int(np.count_nonzero(self.tick > self.deadline))

    def summary(self) -> str:
        p = self.percentiles()
        return (
            f"tick over {self.tick.size} periods: p50 {p['p50'] * 1e6:.1f} us, "
            f"p99 {p['p99'] * 1e6:.1f} us, p99.9 {p['p99.9'] * 1e6:.1f} us, "
            f"max {p['max'] * 1e6:.1f} us; {self.misses()} past the {self.deadline * 1e3:g} ms "
            f"deadline (gc {self.gc})"
        )
