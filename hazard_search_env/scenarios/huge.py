"""``huge``: a 200 m world with 64 robots."""

from __future__ import annotations

from hazard_search_env.scenarios.base import Scenario, register


@register
class Huge(Scenario):
    name = "huge"
    purpose = ("200 m x 200 m, 64 robots on an 8 x 8 lattice (25 m apart), 40 targets, 12 "
               "hazards, the factored belief on a 160 x 160 target grid (1.25 m; 25,600 cells "
               "per belief, 65 beliefs) and an 80 x 80 hazard grid (2.5 m), the base in the "
               "middle, 600 steps (the team sweeps about 380 m^2 per step: about six passes "
               "over the 40,000 m^2). Tests scaling in the team and the world at once: the "
               "cost per step of the env and of a policy with 64 robots (beliefs, cliques, "
               "communication), and whether coverage and the team metric hold up when each "
               "robot sees 0.3 % of the world at a time.")
    fields = {
        "width": 200.0, "height": 200.0, "n_robots": 64, "base_station": (100.0, 100.0),
        "n_targets": 40, "max_targets": 80, "n_hazards": 12, "max_hazards": 24,
        "hazard_base_clearance": 10.0, "belief": "factored", "min_leaf_size": 1.25,
        "hazard_cells": (80, 80), "start_layout": "lattice", "max_cycles": 600,
    }
