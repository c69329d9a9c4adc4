"""``many-targets``: 50 targets in a 60 m world."""

from __future__ import annotations

from hazard_search_env.scenarios.base import Scenario, register


@register
class ManyTargets(Scenario):
    name = "many-targets"
    purpose = ("60 m x 60 m, 16 robots on a 4 x 4 lattice, 50 targets (at least 2 m apart; "
               "about one per 72 m^2, so a 6 m footprint often holds two or three), 4 hazards, "
               "the factored belief on a 48 x 48 target grid (1.25 m) and a 24 x 24 hazard grid "
               "(2.5 m), the base in the middle, 300 steps. Tests cardinality: with many "
               "targets close together a detection rarely names one cell, so the question is "
               "whether the estimate's count and positions converge (OSPA with c = 10 m "
               "punishes both missed and doubled targets), not only whether the team covers "
               "the world; the exact belief's k_max of a few targets could not hold it.")
    fields = {
        "width": 60.0, "height": 60.0, "n_robots": 16, "base_station": (30.0, 30.0),
        "n_targets": 50, "max_targets": 60, "n_hazards": 4, "max_hazards": 8,
        "hazard_base_clearance": 8.0, "belief": "factored", "min_leaf_size": 1.25,
        "hazard_cells": (24, 24), "start_layout": "lattice", "max_cycles": 300,
    }
