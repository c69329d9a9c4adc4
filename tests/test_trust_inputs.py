"""Every bad config value, reset option and action refused by name.

Numbers are stored with their declared types (float fields as ``float``, counts as ``int``);
an integer too large for a float is out of range, not an ``OverflowError``; enum fields take
strings only; pairs are tuples, lists or 1-D arrays; placements that can never be drawn are
refused at construction (Oler's packing bound) and the draws at reset are capped.
"""

import time
import warnings

import numpy as np
import pytest

from hazard_search_env import hazard_search_v0
from hazard_search_env.core.config import HazardSearchConfig, placement_capacity
from hazard_search_env.env.parallel import HazardSearchParallelEnv

INT_FIELDS = ("n_robots", "max_targets", "max_hazards", "max_leaves", "comm_delay", "max_cycles",
              "metrics_every")
FLOAT_FIELDS = ("width", "height", "target_min_separation", "hazard_base_clearance",
                "start_arc_radius", "sensor_p_fn", "sensor_sigma", "sensor_radius",
                "hazard_p_s", "hazard_sigma", "hazard_radius", "p_fp", "p_f", "sample_spacing",
                "min_leaf_size", "tau_o", "tau_e", "conserving_multi_share", "step_size",
                "epsilon", "comm_radius", "comm_drop_prob", "comm_radio_failure_prob",
                "failure_penalty", "confidence_entropy", "memory_budget")
ENUM_FIELDS = {"belief": "exact", "prior": "sets", "refine_rule": "paper", "approximation": "pw",
               "reward_mode": "entropy", "start_layout": "lattice"}
PAIR_FIELDS = ("base_station", "root_cells", "hazard_cells")


@pytest.mark.parametrize("name", INT_FIELDS + FLOAT_FIELDS + ("n_targets", "n_hazards"))
@pytest.mark.parametrize("sign", [1, -1])
def test_huge_integers_are_refused_by_range_naming_the_field(name, sign):
    with pytest.raises(ValueError, match=f"^{name} must lie in"):
        HazardSearchConfig(**{name: sign * 10**400})


@pytest.mark.parametrize("name", PAIR_FIELDS)
def test_huge_integers_in_pairs_are_refused(name):
    with pytest.raises(ValueError, match=name):
        HazardSearchConfig(**{name: (10**400, 1)})


def test_numbers_are_stored_with_their_declared_types():
    c = HazardSearchConfig(width=20, failure_penalty=10**30, memory_budget=2**31, tau_o=1 - 0.4,
                           base_station=np.array([1, 1]))
    for name in FLOAT_FIELDS:
        assert type(getattr(c, name)) is float, name
    for name in INT_FIELDS:
        assert type(getattr(c, name)) is int, name
    assert c.base_station == (1.0, 1.0) and type(c.base_station[0]) is float
    assert c.failure_penalty == 1e30
    env = HazardSearchParallelEnv(config=c, max_cycles=3)
    env.reset(seed=0)
    env.step({})  # used to crash: an int penalty times a bool array
    assert hash(c) == hash(HazardSearchConfig(width=20.0, failure_penalty=1e30,
                                              memory_budget=float(2**31), tau_o=0.6))


@pytest.mark.parametrize("name, good", sorted(ENUM_FIELDS.items()))
@pytest.mark.parametrize("wrap", [lambda v: np.array([v]), lambda v: [v], lambda v: (v,),
                                  lambda v: v.encode(), lambda v: 1])
def test_enum_fields_take_strings_only(name, good, wrap):
    with pytest.raises(ValueError, match=f"{name} must be one of"):
        HazardSearchConfig(**{name: wrap(good)})


@pytest.mark.parametrize("name, good", sorted(ENUM_FIELDS.items()))
def test_a_numpy_string_scalar_is_stored_as_a_str(name, good):
    c = HazardSearchConfig(**{name: np.str_(good)})
    assert type(getattr(c, name)) is str and getattr(c, name) == good
    hash(c)


@pytest.mark.parametrize("name", PAIR_FIELDS)
@pytest.mark.parametrize("value", [{3, 1}, {"a": 1, "b": 2}, "ab", (1, 2, 3), np.ones((2, 1)),
                                   (True, 1), frozenset({1, 2})])
def test_pairs_are_ordered_pairs(name, value):
    with pytest.raises(ValueError, match=name):
        HazardSearchConfig(**{name: value})


def test_tiny_radii_are_refused_at_construction():
    for belief in ("exact", "factored"):
        for name in ("sensor_radius", "hazard_radius"):
            with pytest.raises(ValueError, match=f"{name} must lie in \\[0.001"):
                HazardSearchConfig(belief=belief, **{name: 1e-300})


@pytest.mark.parametrize("fields, words", [
    (dict(target_min_separation=100), "max_targets=4 targets cannot be placed"),
    (dict(n_targets=3, target_min_separation=30), "n_targets=3 targets cannot be placed"),
    (dict(hazard_base_clearance=50), "hazard_base_clearance=50 m leaves no room"),
    (dict(width=2.5, height=2.5, root_cells=(1, 1), max_leaves=1, min_leaf_size=1.25),
     "hazard_base_clearance=4 m leaves no room"),
    (dict(belief="factored", n_targets=1000, max_targets=1000), "n_targets=1000 targets"),
    (dict(belief="factored", max_hazards=3, n_hazards=3, hazard_radius=30.0,
          hazard_base_clearance=0.0), "n_hazards=3 hazards"),
])
def test_placements_that_never_fit_are_refused_at_construction(fields, words):
    t0 = time.perf_counter()
    with pytest.raises(ValueError, match=words):
        HazardSearchConfig(**fields)
    assert time.perf_counter() - t0 < 1.0


def test_the_packing_bound_holds_for_lattices():
    # a square lattice of side d packs (floor(W/d)+1)^2 points: the bound must not refuse it
    for w, d in ((20.0, 2.0), (20.0, 7.0), (100.0, 2.0), (2.5, 1.25), (20.0, 100.0)):
        assert placement_capacity(w, w, d) >= (int(w // d) + 1) ** 2


def test_an_unlucky_draw_at_reset_fails_within_a_second():
    # feasible by the bound (a lattice fits) but hopeless by rejection sampling
    env = HazardSearchParallelEnv(n_targets=4, target_min_separation=18.0)
    t0 = time.perf_counter()
    with pytest.raises(ValueError, match="could not place 4 true targets"):
        env.reset(seed=0)
    assert time.perf_counter() - t0 < 1.0
    big = HazardSearchParallelEnv(scenario="large", n_targets=1000, max_targets=1000,
                                  target_min_separation=3.0)
    t0 = time.perf_counter()
    with pytest.raises(ValueError, match="could not place 1000 true targets"):
        big.reset(seed=0)
    assert time.perf_counter() - t0 < 1.0


# ---- reset options and actions --------------------------------------------------------------

BAD_POINTS = [[["1", "2"]], "1,2", [[True, 1.0]], np.array([[1.0, 2.0]], dtype=object),
              np.ma.array([[1.0, 2.0]], mask=[[True, False]]), [[1 + 2j, 1.0]],
              np.array([["1", "2"]]), [{1, 2}], [[b"1", 2.0]]]


@pytest.mark.parametrize("option", ["targets", "hazards", "robots"])
@pytest.mark.parametrize("value", BAD_POINTS, ids=range(len(BAD_POINTS)))
def test_reset_options_must_hold_real_numbers(option, value):
    env = HazardSearchParallelEnv(n_robots=1)
    with pytest.raises(ValueError, match=f"{option} must"):
        env.reset(seed=0, options={option: value})


BAD_ACTIONS = ["12", "0.5", ["0.5", "0.1"], [True, 0.0], np.array([True, False]), [1j, 0.0],
               np.array([0.1, 0.2], dtype=object), np.ma.array([0.0, 0.0], mask=[True, False]),
               np.zeros((2, 1)), np.zeros((1, 2)), np.zeros(3), 0.5, {0: 1.0, 1: 2.0}, None,
               [np.nan, 0.0], [0.0, np.inf]]


@pytest.mark.parametrize("action", BAD_ACTIONS, ids=range(len(BAD_ACTIONS)))
def test_bad_actions_are_refused_naming_the_agent(action):
    env = HazardSearchParallelEnv(max_cycles=3)
    env.reset(seed=0)
    with pytest.raises(ValueError, match="action of robot_1"):
        env.step({"robot_1": action})
    assert env.t == 0  # nothing happened
    env.step({"robot_1": np.float32([0.5, -0.5])})


@pytest.mark.parametrize("action", BAD_ACTIONS[:-2] + [[np.nan, 0.0]], ids=range(15))
def test_the_aec_env_refuses_a_bad_action_when_given(action):
    env = hazard_search_v0.env(max_cycles=3)
    env.reset(seed=0)
    assert env.agent_selection == "robot_0"
    with pytest.raises(ValueError, match="action of robot_0"):
        env.step(action)
    assert env.agent_selection == "robot_0"  # not taken: robot_0 may act again
    for _ in env.possible_agents:
        env.step(np.zeros(2, dtype=np.float32))
    assert env.unwrapped.t == 1


def test_calls_before_reset_raise_runtime_error():
    env = HazardSearchParallelEnv()
    for call in (lambda: env.known_robots(0), lambda: env.view("robot_0"),
                 lambda: env.information_gain(0), lambda: env.state(), lambda: env.step({})):
        with pytest.raises(RuntimeError, match="before reset"):
            call()
    env.reset(seed=0)
    with pytest.raises(ValueError, match="robot index"):
        env.known_robots(7)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert env.known_robots(0).dtype.kind == "i"
