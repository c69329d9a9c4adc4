"""``dense-hazards``: a 40 m world thick with hazards, where risk-aware motion decides."""

from __future__ import annotations

from hazard_search_env.scenarios.base import Scenario, register


@register
class DenseHazards(Scenario):
    name = "dense-hazards"
    purpose = ("40 m x 40 m, 8 robots starting on the arc near the base in a corner, 6 targets "
               "and 32 hazards (2 per 100 m^2: four times the paper's densest draw of 2 in "
               "400 m^2, eight times its mean; the 2 m failure disks cover about a quarter of "
               "the world), the "
               "factored belief on a 32 x 32 target grid (1.25 m) and a 16 x 16 hazard grid "
               "(2.5 m), 250 steps. Each hazard destroys a robot that passes within 2 m with "
               "probability up to 0.9, so a team that ignores its hazard map loses robots "
               "(and the readings they had not shared) over and over. Tests risk-aware motion: "
               "does a policy that weighs the failure term of the information (eqs. 6, 15) "
               "keep more robots alive and localize more targets than one that sweeps blindly "
               "(the lawnmower) at the same number of steps?")
    fields = {
        "width": 40.0, "height": 40.0, "n_robots": 8, "base_station": (1.0, 1.0),
        "n_targets": 6, "max_targets": 12, "n_hazards": 32, "max_hazards": 40,
        "hazard_base_clearance": 6.0, "belief": "factored", "min_leaf_size": 1.25,
        "hazard_cells": (16, 16), "start_arc_radius": 2.0, "max_cycles": 250,
    }
