"""The pipeline in one place: field -> local frame -> planner -> Plan."""

from __future__ import annotations

from .field import Field, localize
from .params import PlanParams
from .plan import Plan
from .planners import PLANNERS, PlannerOptions, resolve


def solve(field: Field, params: PlanParams, algorithm: str, options: PlannerOptions | None = None) -> Plan:
    """Plan ``field`` with the named planner (registry or paper name)."""
    planner = PLANNERS[resolve(algorithm)]
    return planner(localize(field, params.heading_deg), params, options or PlannerOptions())
