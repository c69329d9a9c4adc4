"""No reading is lost or silently skipped.

Under ``batch_invariant`` a delivery of any size is applied (the fixed-point sums are taken in
chunks, which changes no bit), and ``incorporate`` is all or nothing in both beliefs: a refused
batch leaves no key and no log entry behind, so a corrected retry is applied.
"""

import numpy as np
import pytest

from hazard_search_env.beliefs.exact.belief import ExactBelief
from hazard_search_env.beliefs.exact.exact_sums import EpochPosterior
from hazard_search_env.beliefs.factored.belief import FactoredBelief
from hazard_search_env.core.config import HazardSearchConfig
from hazard_search_env.core.world import Measurement
from hazard_search_env.env.parallel import HazardSearchParallelEnv

# the reproducer: one robot far from the base (outside R_c) piles up its readings, then
# walks back and delivers them all in one message; the cells never adapt (one epoch)
REPRO = dict(n_robots=1, comm_radius=5.0, max_targets=1, max_hazards=1, hazard_cells=(2, 2),
             root_cells=(2, 2), max_leaves=4, min_leaf_size=10.0, p_f=1e-12)


def _deliver(batch_invariant: bool, away: int):
    env = HazardSearchParallelEnv(**REPRO, batch_invariant=batch_invariant, max_cycles=away + 60,
                                  metrics_every=1000)
    env.reset(seed=0, options={"robots": [[19, 19]], "hazards": []})
    for _ in range(away):
        env.step({"robot_0": [0.0, 0.0]})
    assert len(env.base_belief.keys) == 0  # nothing delivered yet
    while len(env.base_belief.keys) == 0:
        env.step({"robot_0": [-1.0, -1.0]})
    return env, env.t


def test_10000_readings_in_one_delivery_are_all_applied_under_batch_invariant():
    away = 10_050
    inv, t = _deliver(True, away)
    base, robot = inv.base_belief, inv.beliefs[0]
    assert len(base.keys) == t >= away  # every reading, delivered in one batch
    assert base.keys == robot.keys and len(base.log) == t
    assert robot.n_target_cells == base.n_target_cells == 4  # one epoch: no adaptation
    # batch invariance: one batch of 10,000+ equals the robot's one-by-one updates, bit for bit
    np.testing.assert_array_equal(base.targets.probs, robot.targets.probs)
    np.testing.assert_array_equal(base.hazards.probs, robot.hazards.probs)
    # the default (floating-point) path, given the same delivery, agrees up to the fixed
    # point's rounding (2^-41 nats per reading)
    ref = ExactBelief(inv.config.replace(batch_invariant=False))
    assert ref.incorporate(list(base.log)).n_new == t
    for got, want in ((base.targets, ref.targets), (base.hazards, ref.hazards)):
        np.testing.assert_allclose(got.probs, want.probs, rtol=1e-6, atol=1e-200)


def test_epoch_sums_of_any_size_equal_the_chunked_sums_bit_for_bit():
    rng = np.random.default_rng(0)
    ll = np.log(rng.uniform(0.05, 1.0, (10_000, 7)))
    one = EpochPosterior(np.full(7, 1 / 7)).add(ll)
    e = EpochPosterior(np.full(7, 1 / 7))
    for lo in range(0, 10_000, 333):
        e = e.add(ll[lo:lo + 333])
    np.testing.assert_array_equal(one.sums, e.sums)
    np.testing.assert_array_equal(one.probabilities(), e.probabilities())


def _m(step, z=0, f=0, pos=(5.0, 5.0)):
    return Measurement((0, 0, step), pos, z, f)


@pytest.mark.parametrize("kind", ["exact", "exact_invariant", "factored"])
@pytest.mark.parametrize("bad, words", [
    (dict(z=2), "measurement z must be 0 or 1"),
    (dict(f=-1), "measurement f must be 0 or 1"),
    (dict(pos=(np.nan, 1.0)), "measurement position"),
    (dict(pos=(1.0, 2.0, 3.0)), "measurement position"),
    (dict(pos="ab"), "measurement position"),
])
def test_a_refused_batch_leaves_nothing_behind_and_the_retry_is_applied(kind, bad, words):
    cfg = HazardSearchConfig(belief="factored" if kind == "factored" else "exact",
                             batch_invariant=kind == "exact_invariant")
    belief = (FactoredBelief if kind == "factored" else ExactBelief)(cfg)
    fresh = belief.copy()
    belief.incorporate([_m(1)])
    fresh.incorporate([_m(1)])
    before = (set(belief.keys), list(belief.log), belief.entropy(),
              belief.target_occupancy().copy())
    with pytest.raises(ValueError, match=words):
        belief.incorporate([_m(2, z=1), _m(3, **bad)])
    assert set(belief.keys) == before[0] and belief.log == before[1]
    assert belief.entropy() == before[2]
    np.testing.assert_array_equal(belief.target_occupancy(), before[3])
    res = belief.incorporate([_m(2, z=1), _m(3)])  # the corrected retry, same keys
    assert res.n_new == 2 and (0, 0, 3) in belief.keys
    fresh.incorporate([_m(2, z=1), _m(3)])
    np.testing.assert_array_equal(belief.target_occupancy(), fresh.target_occupancy())
    np.testing.assert_array_equal(belief.hazard_occupancy(), fresh.hazard_occupancy())


def test_a_refused_target_update_restores_the_hazards(monkeypatch):
    belief = ExactBelief(HazardSearchConfig())
    h = belief.hazards.probs.copy()

    targets = belief._targets
    real = type(targets).update

    def update(self, likelihood):
        if self is targets:
            raise ValueError("likelihood is zero everywhere: the update is undefined")
        return real(self, likelihood)

    monkeypatch.setattr(type(targets), "update", update)
    with pytest.raises(ValueError, match="undefined"):
        belief.incorporate([_m(1, z=1)])
    np.testing.assert_array_equal(belief.hazards.probs, h)
    assert not belief.keys and not belief.log
