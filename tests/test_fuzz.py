"""Hypothesis fuzz over config fields, reset options and actions.

Every input is either accepted, and then used as declared (numbers with their declared types,
a hashable config that round-trips, finite observations), or refused with a ``ValueError``
naming what was wrong; nothing else escapes (no ``OverflowError``, ``TypeError``, numpy
errors).  A fast profile: a few hundred inputs, well under a minute.  The count of inputs per
class is printed at the end (``pytest -s tests/test_fuzz.py``).
"""

import dataclasses
import warnings
from collections import Counter

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from hazard_search_env.core.config import HazardSearchConfig
from hazard_search_env.env.parallel import HazardSearchParallelEnv

COUNTS: Counter = Counter()
FIELDS = {f.name: f for f in dataclasses.fields(HazardSearchConfig)}
DEFAULT = HazardSearchConfig()

junk = st.one_of(
    st.none(), st.booleans(), st.text(max_size=6), st.binary(max_size=3),
    st.integers(-10**400, 10**400), st.floats(allow_nan=True, allow_infinity=True),
    st.complex_numbers(max_magnitude=10, allow_nan=False),
    st.lists(st.integers(-3, 30), max_size=3), st.dictionaries(st.integers(0, 2), st.integers(),
                                                               max_size=2),
    st.sets(st.integers(0, 9), max_size=3), st.just(np.array(["sets"])),
    st.just(np.float32(2.5)), st.just(np.int64(3)), st.just(np.str_("exact")),
)


def near(value):
    """Values around a field's default: scaled, shifted, numpy-typed."""
    if isinstance(value, bool):
        return st.booleans() | st.just(np.bool_(value))
    if isinstance(value, int):
        return st.integers(-2, 3 * max(value, 2)) | st.integers(-2, 3).map(np.int64)
    if isinstance(value, float):
        return (st.floats(-0.5, 3.0).map(lambda s: s * value)
                | st.floats(0.0, 1.0) | st.floats(0.0, 1.0).map(np.float32))
    if isinstance(value, str):
        return st.sampled_from(["exact", "factored", "sets", "cardinality", "paper",
                                "conserving", "ff", "pw", "sn", "mi", "entropy", "arc",
                                "lattice", "EXACT", ""])
    if isinstance(value, tuple):
        return st.tuples(near(value[0]), near(value[1])) | st.lists(near(value[0]), max_size=3)
    return st.none() | st.integers(0, 5)  # n_targets, n_hazards


field_values = {name: near(getattr(DEFAULT, name)) | junk for name in FIELDS}


def _declared(cfg):
    for name, f in FIELDS.items():
        v = getattr(cfg, name)
        kind = f.type if isinstance(f.type, str) else f.type.__name__
        if kind == "float":
            assert type(v) is float, (name, v)
        elif kind in ("int", "bool", "str"):
            assert type(v).__name__ == kind, (name, v)
        elif kind.startswith("tuple"):
            assert type(v) is tuple and len(v) == 2, (name, v)
        elif kind == "int | None":
            assert v is None or type(v) is int, (name, v)


near_values = {name: near(getattr(DEFAULT, name)) for name in FIELDS}
# a few fields near their defaults (mostly accepted), or any fields with any values
configs = (st.lists(st.sampled_from(sorted(FIELDS)), max_size=3, unique=True)
           .flatmap(lambda names: st.fixed_dictionaries({n: near_values[n] for n in names}))
           | st.fixed_dictionaries({}, optional=field_values))


@settings(max_examples=400, deadline=None, suppress_health_check=list(HealthCheck))
@given(configs)
def test_fuzz_config_fields(fields):
    try:
        cfg = HazardSearchConfig(**fields)
    except ValueError as err:
        COUNTS["config refused"] += 1
        msg = str(err)
        assert any(name in msg for name in FIELDS), msg  # names a field
        return
    COUNTS["config accepted"] += 1
    _declared(cfg)
    hash(cfg)
    assert HazardSearchConfig.from_dict(cfg.to_dict()) == cfg
    assert cfg.memory_estimate()["total"] <= cfg.memory_budget


coordinate = st.floats(-5, 25) | st.integers(-5, 25) | junk
points = (st.lists(st.tuples(coordinate, coordinate), max_size=4)
          | st.lists(st.lists(coordinate, max_size=3), max_size=3)
          | st.lists(st.tuples(st.floats(0, 20), st.floats(0, 20)), min_size=1, max_size=4)
          .map(np.array)
          | st.lists(st.tuples(st.floats(0, 20), st.floats(0, 20)), min_size=1, max_size=4)
          .map(lambda p: np.array(p, dtype=object))
          | junk)


@settings(max_examples=60, deadline=None, suppress_health_check=list(HealthCheck))
@given(st.fixed_dictionaries({}, optional={"targets": points, "hazards": points,
                                           "robots": points}))
def test_fuzz_reset_options(options):
    env = HazardSearchParallelEnv(n_robots=2, max_cycles=3)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            obs, _ = env.reset(seed=0, options=options)
    except ValueError as err:
        COUNTS["reset refused"] += 1
        assert any(k in str(err) for k in options), str(err)
        return
    COUNTS["reset accepted"] += 1
    for name, arr in (("targets", env.world.targets), ("hazards", env.world.hazards),
                      ("robots", env.world.positions)):
        assert arr.dtype == np.float64 and arr.ndim == 2 and np.all(np.isfinite(arr)), name
    assert all(np.all(np.isfinite(o)) for o in obs.values())


action = (st.lists(st.floats(-3, 3), min_size=2, max_size=2)
          | st.tuples(st.floats(-3, 3, width=32), st.floats(-3, 3, width=32)).map(np.float32)
          | st.lists(st.floats(-3, 3), min_size=2, max_size=2).map(np.array)
          .map(lambda a: a.reshape(2, 1))
          | st.lists(st.floats(allow_nan=True, allow_infinity=True) | junk, min_size=0,
                     max_size=3)
          | junk)


@settings(max_examples=60, deadline=None, suppress_health_check=list(HealthCheck))
@given(st.lists(action, min_size=1, max_size=4))
def test_fuzz_actions(actions):
    env = HazardSearchParallelEnv(n_robots=2, max_cycles=8)
    env.reset(seed=0)
    for act in actions:
        t = env.t
        try:
            obs, *_ = env.step({"robot_1": act})
        except ValueError as err:
            COUNTS["action refused"] += 1
            assert "action of robot_1" in str(err) and env.t == t
            continue
        COUNTS["action accepted"] += 1
        arr = np.asarray(act)
        assert arr.shape == (2,) and arr.dtype.kind in "iuf" and np.all(np.isfinite(arr))
        assert np.all(np.isfinite(np.concatenate(list(obs.values()))))


def test_zz_report_counts(capsys):
    with capsys.disabled():
        print("\nfuzz inputs per class:", dict(sorted(COUNTS.items())))
    if COUNTS:  # run with the tests above (not alone with -k)
        for kind in ("config", "reset", "action"):
            assert COUNTS[f"{kind} refused"] > 0 and COUNTS[f"{kind} accepted"] > 0, COUNTS
