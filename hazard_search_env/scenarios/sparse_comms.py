"""``sparse-comms``: a short communication range in a 60 m world."""

from __future__ import annotations

from hazard_search_env.scenarios.base import Scenario, register


@register
class SparseComms(Scenario):
    name = "sparse-comms"
    purpose = ("60 m x 60 m, 16 robots on a 4 x 4 lattice (15 m apart), 10 targets, 4 hazards, "
               "the factored belief on a 48 x 48 target grid (1.25 m) and a 24 x 24 hazard grid, "
               "the base in the middle, and a communication radius R_c of 4 m (a third of the "
               "default's 12 m, less than one sensor footprint's 12 m diameter), 300 steps. "
               "Robots hear each other only when their footprints overlap heavily, so the FF "
               "cliques are cut by R_c and a robot's map holds little beyond its own readings. "
               "Tests what communication buys: how far each robot's own map (per-robot OSPA) "
               "falls behind the team's, whether a policy that brings robots into contact does "
               "better, and what relaying (comm_multihop=True) recovers.")
    fields = {
        "width": 60.0, "height": 60.0, "n_robots": 16, "base_station": (30.0, 30.0),
        "n_targets": 10, "max_targets": 20, "n_hazards": 4, "max_hazards": 8,
        "hazard_base_clearance": 8.0, "belief": "factored", "min_leaf_size": 1.25,
        "hazard_cells": (24, 24), "start_layout": "lattice", "comm_radius": 4.0,
        "max_cycles": 300,
    }
