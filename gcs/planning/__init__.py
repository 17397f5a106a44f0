"""Offline planning (paper section 3) and bound design (section 4.2): mission -> PlanResult."""

from __future__ import annotations

from dataclasses import dataclass

from gcs.control.design import Design, DesignReport, design_bounds
from gcs.mission.model import Mission
from gcs.planning.plan import Plan
from gcs.planning.planner import Planner, PlanReport


@dataclass(frozen=True)
class PlanResult:
    """A verified plan, its report and the tracker's bound design."""

    mission: Mission
    plan: Plan
    report: PlanReport
    design: Design
    design_report: DesignReport

    @property
    def ok(self) -> bool:
        return self.report.dense.ok


def plan_mission(mission: Mission, planner: Planner | None = None) -> PlanResult:
    """Plan (32) with the mission's constraint mode, verify densely, then design the bounds (51)."""
    plan, report = (planner or Planner()).plan(mission)
    g = mission.gains
    design, design_report = design_bounds(
        max_abs_acc=report.dense.max_abs_acc_m_s2,
        eps_d=mission.eps_d,
        delta_g=mission.delta_g_m_s2,
        thrust_limit=mission.thrust_limit_m_s2,
        g=mission.g,
        k1=(g[0].k1, g[1].k1, g[2].k1),
        k2=(g[0].k2, g[1].k2, g[2].k2),
        eps_c=mission.eps_c,
    )
    return PlanResult(mission=mission, plan=plan, report=report, design=design, design_report=design_report)


__all__ = ["Plan", "PlanReport", "PlanResult", "Planner", "plan_mission"]
