"""``large``: a 100 m world with 32 robots and the factored belief."""

from __future__ import annotations

from hazard_search_env.scenarios.base import Scenario, register


@register
class Large(Scenario):
    name = "large"
    purpose = ("100 m x 100 m, 32 robots, 20 targets, 6 hazards, the factored belief on an "
               "80 x 80 target grid (1.25 m cells) and a 40 x 40 hazard grid (2.5 m, the "
               "paper's hazard cell), the base station in the middle, the robots starting on a "
               "6 x 6 lattice (16.7 m apart: farther than two sensor footprints, so the team "
               "starts as 32 cliques of one), 300 steps (the team sweeps about 190 m^2 per step "
               "with 12 m footprints at 0.5 m per step: about three passes). Tests scale: "
               "whether a policy spreads a team over a world much larger than its footprints, "
               "where one-hop exchange leaves each robot's own map mostly prior and the team "
               "metric decides.")
    fields = {
        "width": 100.0, "height": 100.0, "n_robots": 32, "base_station": (50.0, 50.0),
        "n_targets": 20, "max_targets": 40, "n_hazards": 6, "max_hazards": 12,
        "hazard_base_clearance": 10.0, "belief": "factored", "min_leaf_size": 1.25,
        "hazard_cells": (40, 40), "start_layout": "lattice", "max_cycles": 300,
    }
