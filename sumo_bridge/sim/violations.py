"""Traffic-rule violations over a run, counted from each SUMO step's :class:`~sumo_bridge.sim.loop.TrafficContext`.

The traffic side (``sumo_bridge.sumo.rules``) judges every stop line the ego passes from SUMO's link state
and reports a red-light or right-of-way violation on the step it happens; :class:`RuleTally` counts them
with the first time and the first of each kind in words, for the run's summary. SUMO-agnostic.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

RULE_MODES = ("obeyed", "ignored", "none")
"""``RunSummary.traffic_rules``: the ego obeys signals and right of way, ignores them
(``ignore_traffic_rules``), or the run has no SUMO (offline) and no rules."""


@dataclass
class RuleTally:
    """Red-light and right-of-way violations of one run (``mode``: one of :data:`RULE_MODES`)."""

    mode: str
    red: int = 0
    first_red_s: float = math.nan
    row: int = 0
    first_row_s: float = math.nan
    notes: list[str] = field(default_factory=list)

    def take(self, ctx, t_s: float) -> None:
        """Count the violations a step's context reports (its ``red_light_violation`` and
        ``right_of_way_violation`` texts, "" for none) at time ``t_s`` [s]."""
        if ctx.red_light_violation:
            self.red += 1
            if self.red == 1:
                self.first_red_s = t_s
                self.notes.append(f"red light at t = {t_s:.2f} s: {ctx.red_light_violation}")
        if ctx.right_of_way_violation:
            self.row += 1
            if self.row == 1:
                self.first_row_s = t_s
                self.notes.append(f"right of way at t = {t_s:.2f} s: {ctx.right_of_way_violation}")

    def summary_fields(self) -> dict:
        """The :class:`~sumo_bridge.sim.results.RunSummary` fields of the tally."""
        return dict(traffic_rules=self.mode, red_light_violations=self.red,
                    first_red_light_violation_s=self.first_red_s, right_of_way_violations=self.row,
                    first_right_of_way_violation_s=self.first_row_s, traffic_violations="; ".join(self.notes))


__all__ = ["RuleTally", "RULE_MODES"]
