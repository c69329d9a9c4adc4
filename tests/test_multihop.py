"""Multi-hop communication (``comm_multihop``): every node relays what it
received, each reading reaches a node at most once, nothing is counted twice, under the faults
too; determinism, outbox pruning, and the default (off) untouched."""

import numpy as np
import pytest

from hazard_search_env.core.comms import Communication
from hazard_search_env.core.config import HazardSearchConfig
from hazard_search_env.core.world import Measurement
from hazard_search_env.env.parallel import HazardSearchParallelEnv
from tests.test_faults import beliefs, fingerprint

OPTIONS = {"targets": [[6.0, 6.0], [14.0, 12.0]], "hazards": [[4.0, 4.5]]}
NO_FAIL = np.zeros(3, dtype=bool)


def m(robot, step, inc=0, f=0):
    return Measurement((robot, inc, step), (0.0, 0.0), 0, f)


class Checked(HazardSearchParallelEnv):
    """Asserts at every incorporate that no node is handed a reading twice: no key twice in a
    batch, and none its belief holds already (each reading delivered once per robot)."""

    def _incorporate(self, batches, failed):
        nodes = [*self.estimators, self.base_estimator]
        for j, (belief, batch) in enumerate(zip(nodes, batches, strict=True)):
            if j < len(failed) and failed[j]:
                continue
            keys = [x.key for x in batch]
            assert len(keys) == len(set(keys)), f"node {j}: a key twice in one batch"
            dup = set(keys) & belief.keys
            assert not dup, f"t={self.t} node {j}: readings it holds sent again: {dup}"
        return super()._incorporate(batches, failed)


def run(steps=80, seed=0, options=OPTIONS, cls=Checked, **fields):
    env = cls(max_cycles=steps, **fields)
    env.reset(seed=seed, options=options)
    rng = np.random.default_rng(seed)
    while env.agents:
        drift = np.array([0.6, 0.6])
        env.step({a: np.clip(drift + rng.normal(0, 0.7, 2), -1, 1) for a in env.agents})
    return env




# ---- the protocol, unit -----------------------------------------------------------------------

CHAIN = np.array([[0.0, 0.0], [4.0, 0.0], [8.0, 0.0], [50.0, 50.0]])  # 0 - 1 - 2, base far


def test_a_reading_travels_one_hop_per_step_along_a_chain():
    for multihop in (False, True):
        c = Communication(n_robots=3, radius=5.0, multihop=multihop)
        got = {}
        for t in (1, 2, 3):
            for r in range(3):
                c.record(m(r, t))
            _, inbox = c.exchange(t, CHAIN)
            got[t] = sorted(x.key for x in inbox[2])
        assert got[1] == [(1, 0, 1)]  # its neighbour's own reading, both modes
        if multihop:
            # robot 0's reading of step 1 reaches robot 2 through robot 1 one step later
            assert got[2] == [(0, 0, 1), (1, 0, 2)] and got[3] == [(0, 0, 2), (1, 0, 3)]
        else:
            assert all(k[0] == 1 for t in got for k in got[t])  # never robot 0's: one hop


def test_each_reading_reaches_each_node_once_in_a_clique_and_the_base_relays():
    c = Communication(n_robots=3, radius=5.0, multihop=True)
    pos = np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 1.0], [50.0, 50.0]])
    seen = [[] for _ in range(4)]
    for t in range(1, 6):
        _, batches = c.route(t, pos[:3], pos[3], [m(r, t) for r in range(3)], NO_FAIL)
        for j in range(4):
            seen[j] += [x.key for x in batches[j]]
    for j in range(3):  # own readings and every other robot's, each once
        assert sorted(seen[j]) == sorted({(r, 0, t) for r in range(3) for t in range(1, 6)})
    assert seen[3] == []  # the base is out of range
    assert c.relay_backlog()[:3] == [15, 15, 15]  # the base holds none: nothing pruned
    # robot 2 meets the base alone: it relays everything, once; the base relays it back to 0
    pos2 = np.array([[48.0, 50.0], [20.0, 20.0], [30.0, 30.0], [50.0, 50.0]])
    _, b = c.route(6, pos2[:3], pos2[3], [m(r, 6) for r in range(3)], NO_FAIL)
    assert sorted(x.key for x in b[3]) == sorted([(r, 0, t) for r in range(3)
                                                 for t in range(1, 6)] + [(0, 0, 6)])
    _, b = c.route(7, pos2[:3], pos2[3], [m(r, 7) for r in range(3)], NO_FAIL)
    assert sorted(x.key for x in b[0]) == [(0, 0, 7)]  # robot 0 already holds all but 0's own
    assert (0, 0, 6) not in {x.key for x in b[3]}


def test_a_relayed_failure_notice_and_the_successor_holds_the_base_s_readings():
    c = Communication(n_robots=3, radius=5.0, multihop=True)
    near_base = np.array([[0.0, 0.0], [4.0, 0.0], [8.0, 0.0]])
    base = [-3.0, 0.0]  # within range of robot 0 only
    c.route(1, near_base, base, [m(r, 1) for r in range(3)], NO_FAIL)
    failed = np.array([False, False, True])
    _, b = c.route(2, near_base, base, [m(0, 2), m(1, 2), m(2, 2, f=1)], failed)
    assert (2, 0, 2) in {x.key for x in b[1]}  # its neighbour hears the notice
    assert (2, 0, 2) in {x.key for x in b[3]}  # the base hears the heartbeat
    assert c.held[2] == c.held[3]  # the successor starts from the base's belief
    base_held = set(c.held[3])
    assert (2, 0, 2) not in {x.key for x in b[0]}  # robot 0 is out of robot 2's range
    _, b = c.route(3, near_base, base, [m(0, 3), m(1, 3), m(2, 3, inc=1)], NO_FAIL)
    # a step later the notice reaches robot 0, relayed by robot 1 and by the base: once
    assert [x.key for x in b[0]].count((2, 0, 2)) == 1
    # the successor holds what the base held (robot 1's first reading, via robot 0) and is
    # sent the rest: its predecessor's own first reading, which the base never got, survives
    # in robot 1's relay log
    assert (1, 0, 1) in base_held and (1, 0, 1) not in {x.key for x in b[2]}
    assert (2, 0, 1) not in base_held and (2, 0, 1) in {x.key for x in b[2]}
    _, b = c.route(4, near_base, base, [m(0, 4), m(1, 4), m(2, 4, inc=1)], NO_FAIL)
    assert (2, 0, 2) not in {x.key for b_ in b for x in b_}  # never again


def test_multihop_is_validated():
    with pytest.raises(ValueError, match="multihop must be a bool"):
        Communication(2, 5.0, multihop=1)
    with pytest.raises(ValueError, match="comm_multihop must be a bool"):
        HazardSearchConfig(comm_multihop="yes")
    c = HazardSearchConfig(comm_multihop=True)
    assert HazardSearchConfig.from_dict(c.to_dict()) == c
    assert HazardSearchConfig().comm_multihop is False


# ---- the env: invariants, with and without faults -------------------------------------------

FAULTS = [{}, {"comm_delay": 2}, {"comm_drop_prob": 0.4}, {"comm_drop_prob": 0.3, "comm_delay": 1},
          {"comm_radio_failure_prob": 0.02}]


@pytest.mark.parametrize("faults", FAULTS, ids=lambda f: ",".join(f"{k}={v}" for k, v in f.items())
                         or "none")
def test_nothing_counted_twice_and_determinism_under_the_seed(faults):
    a = run(steps=60, seed=2, comm_multihop=True, **faults)  # Checked asserts at every step
    b = run(steps=60, seed=2, comm_multihop=True, **faults)
    assert a.comms.multihop and fingerprint(a) == fingerprint(b)
    assert a.world.failures.sum() > 0
    for e in beliefs(a):
        keys = [x.key for x in e.log]
        assert len(keys) == len(set(keys)) == len(e.keys)
    # the world's stream is that of one hop: multi-hop makes no draw
    one = run(steps=60, seed=2, cls=HazardSearchParallelEnv, **faults)  # (one hop resends)
    assert one._np_random.bit_generator.state == a._np_random.bit_generator.state
    np.testing.assert_array_equal(one.world.failures, a.world.failures)
    if faults.get("comm_drop_prob", 0) or faults.get("comm_radio_failure_prob", 0):
        assert (one.comms.rng.bit_generator.state == a.comms.rng.bit_generator.state)


def test_multihop_holds_at_least_what_one_hop_holds_without_faults():
    # a short range, so that the team is not one clique (in the paper's 20 m world R_c = 12 m
    # joins nearly every pair and the two protocols deliver the same)
    one = run(steps=80, seed=4, cls=HazardSearchParallelEnv, comm_radius=4.0)
    multi = run(steps=80, seed=4, comm_multihop=True, comm_radius=4.0)
    np.testing.assert_array_equal(one.world.positions, multi.world.positions)
    more = 0
    for a, b in zip(beliefs(one), beliefs(multi), strict=True):
        assert a.keys <= b.keys
        more += len(b.keys) - len(a.keys)
    assert more > 0


@pytest.mark.parametrize("faults", [{}, {"comm_drop_prob": 0.3, "comm_delay": 2},
                                    {"comm_radio_failure_prob": 0.02}])
def test_pruning_relay_logs_changes_no_belief(monkeypatch, faults):
    pruned = run(steps=120, comm_multihop=True, **faults)
    live = sum(pruned.comms.relay_backlog())
    monkeypatch.setattr(Communication, "_prune_relays", lambda self: None)
    full = run(steps=120, comm_multihop=True, **faults)
    assert fingerprint(pruned) == fingerprint(full)
    assert live < sum(full.comms.relay_backlog()) / 3
    assert pruned.world.failures.sum() > 0


def test_the_default_is_alg_1_bit_for_bit():
    plain = run(steps=50, cls=HazardSearchParallelEnv)
    off = run(steps=50, cls=HazardSearchParallelEnv, comm_multihop=False)
    assert not plain.comms.multihop and fingerprint(plain) == fingerprint(off)
    assert not hasattr(plain.comms, "relay_logs")


def test_multihop_with_the_factored_belief_in_a_large_world():
    env = Checked(HazardSearchConfig.from_scenario("large", n_robots=12, max_cycles=15,
                                                   comm_multihop=True))
    env.reset(seed=1)
    rng = np.random.default_rng(1)
    while env.agents:
        env.step({a: rng.uniform(-1, 1, 2) for a in env.agents})
    for e in beliefs(env):
        assert len(e.log) == len({x.key for x in e.log})
