"""Size budgets before allocation, every bad input named, reset copies its options."""

import tracemalloc
import warnings

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from hazard_search_env.core import limits, sets
from hazard_search_env.core.config import HazardSearchConfig
from hazard_search_env.env.gym_env import HazardSearchTeamGymEnv
from hazard_search_env.env.parallel import HazardSearchParallelEnv

# ---- size budgets ---------------------------------------------------------------------------


@pytest.mark.parametrize("fields, parts", [
    ({"max_targets": 6}, ("target_sets", "max_targets", "max_leaves")),
    ({"hazard_cells": (16, 16), "max_hazards": 4}, ("hazard_sets", "hazard_cells")),
    ({"sensor_radius": 1e4}, ("rasters", "sensor_radius")),
    ({"n_robots": 64, "max_cycles": 100_000}, ("episode_logs", "max_cycles")),
])
def test_configs_over_the_budget_are_refused_naming_fields_size_and_budget(fields, parts):
    with pytest.raises(ValueError) as err:
        HazardSearchConfig(**fields)
    msg = str(err.value)
    for word in (*parts, "memory_budget=4.0 GiB", "bytes", "factored belief"):
        assert word in msg, (word, msg)


def test_the_budget_is_configurable_and_the_estimate_is_itemized():
    parts = HazardSearchConfig().memory_estimate()
    assert parts["total"] == sum(v for k, v in parts.items() if k != "total")
    assert parts["total"] < limits.DEFAULT_MEMORY_BUDGET
    with pytest.raises(ValueError, match="memory_budget"):
        HazardSearchConfig(memory_budget=parts["total"] - 1)
    HazardSearchConfig(memory_budget=parts["total"])
    big = HazardSearchConfig(max_targets=6, memory_budget=2**40)  # built, nothing allocated
    assert big.memory_estimate()["target_sets"] > 2**30
    with pytest.raises(ValueError, match="belief must be one of"):
        limits.memory_estimate(big, "quantum")
    with pytest.raises(ValueError, match='belief="factored"'):
        HazardSearchConfig(max_targets=6)  # the exact belief's message points to the factored


def test_the_required_sizes_fit():
    for fields in ({"max_cycles": 100_000}, {"n_robots": 64}, {"width": 200.0, "height": 200.0}):
        HazardSearchConfig(**fields)


@pytest.mark.parametrize("field, value, words", [
    ("sensor_sigma", 1e300, "sensor_sigma must lie in"),
    ("sensor_sigma", 1e-300, "sensor_sigma must lie in"),
    ("hazard_radius", 1e300, "hazard_radius must lie in"),
    ("width", 1e6, "width must lie in"),
    ("max_cycles", 10**9, "max_cycles must lie in"),
    ("sample_spacing", 1e-9, "sample_spacing must lie in"),
    ("comm_drop_prob", 1.5, "comm_drop_prob must lie in"),
    ("comm_delay", -1, "comm_delay must lie in"),
    ("comm_delay", 1.5, "comm_delay must be an integer"),
    ("memory_budget", 0, "memory_budget must lie in"),
    ("max_targets", 0, "max_targets must be >= 1 when n_targets is None"),
    ("n_robots", True, "n_robots must be an integer"),
    ("shared_belief", 1, "shared_belief must be a bool"),
])
def test_size_like_fields_have_bounds_named_in_the_error(field, value, words):
    with pytest.raises(ValueError, match=words):
        HazardSearchConfig(**{field: value})


def test_max_targets_zero_with_a_fixed_count_runs():
    env = HazardSearchParallelEnv(max_targets=0, n_targets=0, max_cycles=2)
    env.reset(seed=0)
    env.step({})
    assert len(env.world.targets) == 0


def test_numpy_scalars_are_accepted_and_stored_as_python_numbers():
    c = HazardSearchConfig(n_robots=np.int64(3), width=np.float32(20.0), max_cycles=np.int32(9),
                           root_cells=(np.int64(4), np.int64(4)), shared_belief=np.bool_(False),
                           base_station=(np.float64(1.0), np.int64(1)))
    assert type(c.n_robots) is int and type(c.width) is float and type(c.max_cycles) is int
    assert type(c.shared_belief) is bool and c.root_cells == (4, 4)
    assert c == HazardSearchConfig(n_robots=3, max_cycles=9)
    assert HazardSearchConfig.from_dict(c.to_dict()) == c


def test_measured_memory_stays_below_the_estimate():
    # the root grid at the leaf cap: every belief holds the largest enumeration from the start
    cfg = HazardSearchConfig(max_targets=5, root_cells=(6, 6), max_leaves=36, max_cycles=12,
                             n_robots=2, min_leaf_size=20 / 6)
    tracemalloc.start()
    try:
        env = HazardSearchParallelEnv(cfg)
        env.reset(seed=3)
        rng = np.random.default_rng(0)
        while env.agents:
            env.step({a: rng.uniform(-1, 1, 2) for a in env.agents})
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    est = cfg.memory_estimate()
    assert peak < est["total"], (peak, est)
    s_t = sets.n_sets(36, 5)
    assert peak > 8 * s_t * 3  # at least the three beliefs' target vectors were measured


# ---- bad inputs named -----------------------------------------------------------------------


def small_env(**kw):
    kw.setdefault("max_cycles", 5)
    return HazardSearchParallelEnv(**kw)


def test_calls_before_reset_raise_runtime_error():
    env = small_env()
    for call in (lambda: env.step({}), env.state, lambda: env.information_gain(0),
                 lambda: env.view("robot_0")):
        with pytest.raises(RuntimeError, match="before reset"):
            call()
    with pytest.raises(RuntimeError, match="before reset"):
        small_env(render_mode="rgb_array").render()


def test_bad_arguments_are_named():
    env = small_env()
    env.reset(seed=0)
    with pytest.raises(ValueError, match="action of robot_0 must be 2 numbers"):
        env.step({"robot_0": "ab"})
    with pytest.raises(ValueError, match="action of robot_0 must be 2 numbers"):
        env.step({"robot_0": object()})
    with pytest.raises(ValueError, match="action of robot_1 must have shape"):
        env.step({"robot_1": [1.0, 2.0, 3.0]})
    with pytest.raises(ValueError, match="action of robot_0 must be finite"):
        env.step({"robot_0": [np.nan, 0.0]})
    with pytest.raises(ValueError, match="unknown agent"):
        env.step({"robot_9": [0.0, 0.0]})
    with pytest.raises(ValueError, match=r"i must be a robot index in \[0, 3\]"):
        env.information_gain(4)
    with pytest.raises(ValueError, match="q must be a finite point"):
        env.information_gain(0, [1.0, np.inf])
    with pytest.raises(ValueError, match="seed must be a non-negative integer"):
        env.reset(seed="x")
    with pytest.raises(ValueError, match="seed must be a non-negative integer"):
        env.reset(seed=-1)
    with pytest.raises(ValueError, match="options must be a dict"):
        env.reset(options=[1, 2])
    env.reset(seed=np.int64(3))  # numpy integers are seeds
    assert env.information_gain(np.int64(1)) >= 0.0


def test_actions_outside_the_box_are_clipped():
    a, b = small_env(), small_env()
    a.reset(seed=1)
    b.reset(seed=1)
    a.step({"robot_0": [5.0, -7.0]})
    b.step({"robot_0": [1.0, -1.0]})
    np.testing.assert_array_equal(a.world.positions, b.world.positions)


@pytest.mark.parametrize("option, value, words", [
    ("hazards", [[5.0, 5.0], [9.0, 9.0], [15.0, 15.0]], "hazards may hold at most max_hazards=2"),
    ("targets", np.full((5, 2), 3.0), "targets may hold at most max_targets=4"),
    ("robots", [[1.0, 1.0]], "robots must hold n_robots=4"),
    ("robots", np.ones((5, 2)), "robots may hold at most n_robots=4"),
    ("targets", "abc", "targets must be an array of"),
    ("targets", [[1.0, 2.0, 3.0]], "targets must have last axis of size 2"),
    ("hazards", [[np.nan, 1.0]], "hazards must be finite"),
    ("targets", [[25.0, 1.0]], r"targets must lie in \[0, 20.0\]"),
])
def test_reset_options_are_checked_like_the_config(option, value, words):
    env = small_env()
    with pytest.raises(ValueError, match=words):
        env.reset(seed=0, options={option: value})


def test_reset_copies_its_inputs():
    env = small_env()
    targets = np.array([[5.0, 5.0], [12.0, 14.0]])
    hazards = np.array([[15.0, 3.0]])
    robots = np.array([[1.0, 1.0], [1.5, 1.0], [1.0, 1.5], [2.0, 2.0]])
    env.reset(seed=0, options={"targets": targets, "hazards": hazards, "robots": robots})
    targets[:] = 0.0
    hazards[:] = 0.0
    robots[:] = 7.0
    np.testing.assert_array_equal(env.world.targets, [[5.0, 5.0], [12.0, 14.0]])
    np.testing.assert_array_equal(env.world.hazards, [[15.0, 3.0]])
    assert env.world.positions[0].tolist() == [1.0, 1.0]


def test_close_targets_and_a_hazard_at_the_base_are_warned_about():
    env = small_env()
    with pytest.warns(UserWarning, match="given targets are 0 m apart"):
        env.reset(seed=0, options={"targets": [[5.0, 5.0], [5.0, 5.0]]})
    assert len(env.world.targets) == 2  # kept as given
    with pytest.warns(UserWarning, match="from the base station"):
        env.reset(seed=0, options={"hazards": [[1.0, 1.0]]})
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        env.reset(seed=0, options={"targets": [[5.0, 5.0], [15.0, 15.0]],
                                   "hazards": [[15.0, 3.0]]})


def test_team_env_checks_the_action_size():
    env = HazardSearchTeamGymEnv(max_cycles=4)
    env.reset(seed=0)
    for bad in (np.zeros(10), np.zeros(7), np.zeros((2, 4)), np.zeros((4, 2, 1))):
        with pytest.raises(ValueError, match=r"action must have shape \(8,\)"):
            env.step(bad)
    with pytest.raises(ValueError, match="action must be 8 numbers"):
        env.step("abcdefgh")
    with pytest.raises(ValueError, match="must be finite"):
        env.step(np.full(8, np.nan))
    obs, *_ = env.step(np.zeros((4, 2)))
    assert obs.shape == env.observation_space.shape
    fresh = HazardSearchTeamGymEnv(max_cycles=4)
    with pytest.raises(RuntimeError, match="before reset"):
        fresh.step(np.zeros(8))


# ---- fuzz ------------------------------------------------------------------------------------

FIELDS = {
    "width": st.floats(-10, 1e5) | st.just(float("nan")), "n_robots": st.integers(-2, 100),
    "max_targets": st.integers(-1, 8), "max_hazards": st.integers(-1, 6),
    "max_leaves": st.integers(0, 200), "sensor_radius": st.floats(-1, 1e5),
    "sensor_sigma": st.floats(0, 1e5), "sample_spacing": st.floats(1e-6, 2.0),
    "hazard_cells": st.tuples(st.integers(0, 80), st.integers(0, 80)),
    "max_cycles": st.integers(-1, 10**8), "comm_drop_prob": st.floats(-0.5, 1.5),
    "comm_delay": st.integers(-2, 10), "n_targets": st.none() | st.integers(-1, 7),
}


@settings(max_examples=150, deadline=500, suppress_health_check=[HealthCheck.too_slow])
@given(st.fixed_dictionaries({}, optional=FIELDS))
def test_fuzz_configs_are_refused_with_value_error_or_fit_the_budget(fields):
    try:
        cfg = HazardSearchConfig(**fields)
    except ValueError as err:
        msg = str(err)
        # a given field, or one whose range depends on it
        assert any(name in msg for name in (*fields, "root_cells", "min_leaf_size",
                                            "memory_budget", "base_station", "max_leaves",
                                            "sample_spacing")), msg
        return
    assert cfg.memory_estimate()["total"] <= cfg.memory_budget


point = st.tuples(st.floats(-5, 25) | st.just(float("nan")), st.floats(-5, 25))
points = st.lists(point, max_size=6)


@settings(max_examples=25, deadline=3000, suppress_health_check=[HealthCheck.too_slow])
@given(targets=st.none() | points, hazards=st.none() | points,
       actions=st.lists(st.lists(st.floats(-3, 3) | st.just(float("nan")), min_size=2,
                                 max_size=2), min_size=1, max_size=6))
def test_fuzz_reset_options_and_action_sequences(targets, hazards, actions):
    env = HazardSearchParallelEnv(max_cycles=4, n_robots=2)
    options = {k: v for k, v in (("targets", targets), ("hazards", hazards)) if v is not None}
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            env.reset(seed=0, options=options)
    except ValueError as err:
        assert "targets" in str(err) or "hazards" in str(err)
        return
    for act in actions:
        if not env.agents:
            with pytest.raises(RuntimeError, match="episode ended"):
                env.step({})
            break
        try:
            obs, *_ = env.step({"robot_0": act})
        except ValueError as err:
            assert "robot_0" in str(err) and not np.all(np.isfinite(act))
            continue
        assert np.all(np.isfinite(np.concatenate(list(obs.values()))))
