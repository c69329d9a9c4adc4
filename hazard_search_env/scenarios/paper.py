"""``paper``: the world of the paper's Sec. VI (the config's defaults)."""

from __future__ import annotations

from hazard_search_env.scenarios.base import Scenario, register


@register
class Paper(Scenario):
    name = "paper"
    purpose = ("The paper's Sec. VI world: 20 m x 20 m, 4 robots starting near the base, 1-4 "
               "targets, 0-2 hazards, the exact RFS filters on an adaptive quadtree. Tests the "
               "method as published: the reference controller and the approximations of Table I "
               "and Fig. 5 are measured here, and the golden episodes replay it.")
    fields = {}
