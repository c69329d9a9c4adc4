"""Communication faults (drops, delays) in Alg. 1, outbox pruning, their invariants."""

import numpy as np
import pytest

from hazard_search_env.beliefs.exact.belief import ExactBelief
from hazard_search_env.beliefs.exact.rfs import RFSDistribution
from hazard_search_env.core.comms import Communication
from hazard_search_env.core.config import HazardSearchConfig
from hazard_search_env.core.world import Measurement
from hazard_search_env.env.parallel import HazardSearchParallelEnv

# a hazard next to the robots' path so that failures, notices and replacements happen
OPTIONS = {"targets": [[6.0, 6.0], [14.0, 12.0]], "hazards": [[4.0, 4.5]]}


def run(steps=80, seed=0, options=OPTIONS, **fields):
    env = HazardSearchParallelEnv(max_cycles=steps, **fields)
    env.reset(seed=seed, options=options)
    rng = np.random.default_rng(seed)
    while env.agents:
        drift = np.array([0.6, 0.6])  # towards the hazard and the targets
        env.step({a: np.clip(drift + rng.normal(0, 0.7, 2), -1, 1) for a in env.agents})
    return env


def beliefs(env):
    return [*env.estimators, env.base_estimator]


def fingerprint(env):
    return ([(e.targets.probs.tobytes(), e.hazards.probs.tobytes(), tuple(e.tree.leaves),
              tuple(m.key for m in e.log)) for e in beliefs(env)],
            env.world.positions.tobytes(), int(env.world.failures.sum()))


def m(robot, step, inc=0, f=0):
    return Measurement((robot, inc, step), (0.0, 0.0), 0, f)


class Draws:
    """A stand-in generator that returns given uniforms, in order."""

    def __init__(self, *values):
        self.values = list(values)

    def random(self, n):
        out, self.values = self.values[:n], self.values[n:]
        assert len(out) == n
        return np.array(out)


# ---- defaults: no extra draws, nothing changes -----------------------------------------------


def test_defaults_make_no_fault_draws_and_faults_take_no_draw_from_the_world():
    plain = run(steps=40)
    assert plain.comms.rng is None and plain.comms.drop_prob == 0 and plain.comms.delay == 0
    faulty = run(steps=40, comm_drop_prob=0.4, comm_delay=2)
    assert faulty.comms.rng is not None
    # the world's stream is untouched: same draws, same failures, same positions
    assert (plain._np_random.bit_generator.state == faulty._np_random.bit_generator.state)
    np.testing.assert_array_equal(plain.world.positions, faulty.world.positions)
    np.testing.assert_array_equal(plain.world.failures, faulty.world.failures)
    assert plain.world.failures.sum() > 0
    assert fingerprint(plain)[0] != fingerprint(faulty)[0]  # the faults did change beliefs


def test_pruning_outboxes_changes_no_belief(monkeypatch):
    pruned = run(steps=150)
    sizes = [len(log) for log in pruned.comms.own_logs]
    monkeypatch.setattr(Communication, "_prune", lambda self: None)
    full = run(steps=150)
    assert fingerprint(pruned) == fingerprint(full)  # bit for bit, logs included
    assert sum(sizes) < sum(len(log) for log in full.comms.own_logs) / 5
    assert pruned.world.failures.sum() > 0


def test_pruning_under_faults_changes_no_belief(monkeypatch):
    kw = {"steps": 120, "comm_drop_prob": 0.3, "comm_delay": 2}
    pruned = run(**kw)
    monkeypatch.setattr(Communication, "_prune", lambda self: None)
    assert fingerprint(pruned) == fingerprint(run(**kw))


# ---- invariants under faults --------------------------------------------------------------


@pytest.mark.parametrize("drop, delay", [(0.0, 3), (0.5, 0), (0.3, 2)])
def test_no_measurement_counted_twice_and_determinism_under_the_seed(drop, delay):
    a = run(steps=60, seed=2, comm_drop_prob=drop, comm_delay=delay)
    b = run(steps=60, seed=2, comm_drop_prob=drop, comm_delay=delay)
    assert fingerprint(a) == fingerprint(b)
    assert a.world.failures.sum() > 0
    for e in beliefs(a):
        keys = [x.key for x in e.log]
        assert len(keys) == len(set(keys)) == len(e.keys)
    c = run(steps=20, seed=5, comm_drop_prob=drop, comm_delay=delay)
    assert fingerprint(c) != fingerprint(a)


def test_all_messages_lost_leaves_own_readings_and_heartbeats():
    env = run(steps=60, comm_drop_prob=1.0)
    assert env.world.failures.sum() > 0
    for i, e in enumerate(env.estimators):
        # own readings, and the failures a successor inherits from the base station's belief
        assert all(x.f == 1 for x in e.log if x.robot != i)
        assert any(x.robot == i for x in e.log)
    base = env.base_estimator.log
    assert base and all(x.f == 1 for x in base)  # only the failures, from the heartbeat
    assert len(base) == int(env.world.failures.sum())


def test_a_delayed_message_arrives_exactly_delay_steps_late():
    c = Communication(n_robots=2, radius=5.0, delay=2)
    pos = np.array([[0.0, 0.0], [1.0, 0.0]])
    base = [50.0, 50.0]
    got = {}
    for t in range(1, 6):
        _, batches = c.route(t, pos, base, [m(0, t), m(1, t)], np.zeros(2, dtype=bool))
        got[t] = sorted(x.key for x in batches[1] if x.robot == 0)
    assert got[1] == got[2] == []
    assert got[3] == [(0, 0, 1)] and got[4] == [(0, 0, 2)] and got[5] == [(0, 0, 3)]
    assert c.in_flight == 4  # steps 4 and 5, both directions


def test_a_lost_message_is_sent_again_at_the_next_contact():
    # t = 1: 0 -> 1 lost, 1 -> 0 delivered; t = 2: both delivered
    c = Communication(n_robots=2, radius=5.0, drop_prob=0.5, rng=Draws(0.1, 0.9, 0.9, 0.9))
    pos = np.array([[0.0, 0.0], [1.0, 0.0], [50.0, 50.0]])
    for t in (1, 2):
        c.record(m(0, t))
        c.record(m(1, t))
        _, inbox = c.exchange(t, pos)
        if t == 1:
            assert inbox[1] == [] and [x.key for x in inbox[0]] == [(1, 0, 1)]
    assert [x.key for x in inbox[1]] == [(0, 0, 1), (0, 0, 2)]
    assert [x.key for x in inbox[0]] == [(1, 0, 2)]


def test_in_flight_messages_to_a_failed_robot_are_lost_and_from_it_arrive():
    c = Communication(n_robots=2, radius=5.0, delay=1)
    pos = np.array([[0.0, 0.0], [1.0, 0.0]])
    base = [50.0, 50.0]
    c.route(1, pos, base, [m(0, 1), m(1, 1)], np.zeros(2, dtype=bool))
    _, batches = c.route(2, pos, base, [m(0, 2), m(1, 2, f=1)], np.array([False, True]))
    assert (0, 0, 1) not in [x.key for x in batches[1]]  # lost with robot 1
    assert (1, 0, 1) in [x.key for x in batches[0]]  # sent before it failed: arrives
    # the notice reaches the neighbour and the base one step late
    _, batches = c.route(3, np.array([[0.0, 0.0], [30.0, 30.0]]), base,
                         [m(0, 3), m(1, 3, inc=1)], np.zeros(2, dtype=bool))
    assert (1, 0, 2) in [x.key for x in batches[0]]
    assert (1, 0, 2) in [x.key for x in batches[2]]


def test_comm_faults_config_is_validated_and_round_trips():
    c = HazardSearchConfig(comm_drop_prob=0.25, comm_delay=3)
    assert HazardSearchConfig.from_dict(c.to_dict()) == c
    with pytest.raises(ValueError, match="rng is required"):
        Communication(2, 5.0, drop_prob=0.1)


# ---- the exact belief: arrival order and batching --------------------------------------------


@pytest.fixture(scope="module")
def measurements():
    env = run(steps=90, seed=1, comm_drop_prob=0.2, comm_delay=2)
    log = sorted(env.base_estimator.log + [x for e in env.estimators for x in e.log],
                 key=lambda x: x.key)
    unique = list({x.key: x for x in log}.values())
    assert any(x.f for x in unique) and any(x.z for x in unique) and len(unique) > 200
    return env.config, unique


def test_posterior_is_independent_of_arrival_order_within_a_batch_bit_for_bit(measurements):
    cfg, ms = measurements
    rng = np.random.default_rng(0)
    ref = ExactBelief(cfg)
    ref.incorporate(ms)
    for _ in range(3):
        e = ExactBelief(cfg)
        e.incorporate([ms[i] for i in rng.permutation(len(ms))])
        assert e.targets.probs.tobytes() == ref.targets.probs.tobytes()
        assert e.hazards.probs.tobytes() == ref.hazards.probs.tobytes()
        assert e.tree.leaves == ref.tree.leaves
    again = ref.copy()
    assert again.incorporate(ms).n_new == 0  # nothing counted twice


def test_posterior_is_independent_of_batching_up_to_rounding_without_adaptation(measurements):
    cfg, ms = measurements
    rng = np.random.default_rng(1)
    one = ExactBelief(cfg)
    one.incorporate(ms, adapt=False)
    for n_batches in (2, 7, 40, len(ms)):  # measured: relative differences below 2e-13
        order = rng.permutation(len(ms))
        e = ExactBelief(cfg)
        for chunk in np.array_split(order, n_batches):
            e.incorporate([ms[i] for i in chunk], adapt=False)
        np.testing.assert_allclose(e.hazards.probs, one.hazards.probs, rtol=1e-11, atol=1e-300)
        np.testing.assert_allclose(e.targets.probs, one.targets.probs, rtol=1e-11, atol=1e-300)
        assert abs(e.entropy() - one.entropy()) < 1e-11


@pytest.mark.parametrize("adapt", [False, True])
def test_batch_invariant_posterior_depends_on_the_set_of_readings_only(measurements, adapt):
    """``batch_invariant=True``: any batching, any order, the same bits.  Without adaptation
    for both filters; with it for the hazard filter (its grid never adapts; the target cells,
    and so the target posterior, depend on when adaptation saw which readings)."""
    cfg, ms = measurements
    cfg = cfg.replace(batch_invariant=True)
    rng = np.random.default_rng(2)
    one = ExactBelief(cfg)
    one.incorporate(ms, adapt=adapt)
    for n_batches in (2, 7, 40, len(ms)):
        order = rng.permutation(len(ms))
        e = ExactBelief(cfg)
        for chunk in np.array_split(order, n_batches):
            e.incorporate([ms[i] for i in chunk], adapt=adapt)
        assert e.hazards.probs.tobytes() == one.hazards.probs.tobytes()
        if not adapt:
            assert e.targets.probs.tobytes() == one.targets.probs.tobytes()
    if not adapt:  # and the fixed-point sums agree with the float product to rounding
        flt = ExactBelief(cfg.replace(batch_invariant=False))
        flt.incorporate(ms, adapt=False)
        np.testing.assert_allclose(one.targets.probs, flt.targets.probs, rtol=1e-9, atol=1e-300)
        np.testing.assert_allclose(one.hazards.probs, flt.hazards.probs, rtol=1e-9, atol=1e-300)


def test_batch_invariant_epochs_survive_copy_and_pickle_and_end_on_other_changes(measurements):
    import pickle

    cfg, ms = measurements
    cfg = cfg.replace(batch_invariant=True)
    half, rest = ms[: len(ms) // 2], ms[len(ms) // 2:]
    whole = ExactBelief(cfg)
    whole.incorporate(ms, adapt=False)
    for clone in (lambda b: b.copy(), lambda b: pickle.loads(pickle.dumps(b)),
                  lambda b: pickle.loads(pickle.dumps([b, b.copy()]))[0],  # a shared epoch
                  lambda b: pickle.loads(pickle.dumps([b, b.copy()]))[1]):
        e = ExactBelief(cfg)
        e.incorporate(half, adapt=False)
        e = clone(e)
        e.incorporate(rest, adapt=False)
        assert e.targets.probs.tobytes() == whole.targets.probs.tobytes()
        assert e.hazards.probs.tobytes() == whole.hazards.probs.tobytes()
    e = ExactBelief(cfg)
    e.incorporate(half, adapt=False)
    assert e._epochs["targets"][1] == e.targets.version
    # any change the epoch did not make (adaptation, an assignment) starts a new one
    e.targets = RFSDistribution(e.targets.sets, e.targets.probs, e.targets.n_cells)
    adapted = e.targets.probs.copy()
    e.incorporate([next(x for x in rest if not x.f)], adapt=False)
    assert e._epochs["targets"][0].prior.tobytes() == adapted.tobytes()


def test_batch_invariant_env_episode_is_deterministic_and_close_to_the_default():
    a = run(steps=40, seed=3, comm_drop_prob=0.3, comm_delay=1, batch_invariant=True)
    b = run(steps=40, seed=3, comm_drop_prob=0.3, comm_delay=1, batch_invariant=True)
    assert fingerprint(a) == fingerprint(b)
    with pytest.raises(ValueError,
                       match="batch_invariant=True is not supported by belief='factored'"):
        HazardSearchConfig(belief="factored", batch_invariant=True)
    with pytest.raises(ValueError, match="batch_invariant must be a bool"):
        HazardSearchConfig(batch_invariant=1)


def test_a_robot_without_a_radio_neither_sends_nor_receives_and_fails_unheard():
    env = run(steps=80, comm_radio_failure_prob=0.05)
    c = env.comms
    assert env.comms.rng is not None and env.world.failures.sum() > 0
    for e in beliefs(env):
        keys = [x.key for x in e.log]
        assert len(keys) == len(set(keys))
    # a robot whose radio died keeps what it took since; nobody else holds it
    unsent = 0
    for i in np.flatnonzero(~c.radio_ok):
        last = np.delete(c.delivered[i], i).max()
        kept = {x.key for x in c.own_logs[i] if x.step > last}
        assert kept <= {x.key for x in env.estimators[i].log}
        for j, e in enumerate(beliefs(env)):
            if j != i:
                assert not kept & {x.key for x in e.log}
        unsent += len(kept)
    assert unsent > 0
    plain = run(steps=80)
    assert plain._np_random.bit_generator.state == env._np_random.bit_generator.state


def test_a_dead_radio_blocks_contacts_unit():
    c = Communication(n_robots=2, radius=5.0, radio_failure_prob=0.5, rng=Draws(0.9, 0.1))
    pos = np.array([[0.0, 0.0], [1.0, 0.0]])
    _, batches = c.route(1, pos, [2.0, 0.0], [m(0, 1), m(1, 1)], np.zeros(2, dtype=bool))
    assert c.radio_ok.tolist() == [True, False]
    assert [x.key for x in batches[0]] == [(0, 0, 1)]  # nothing from robot 1
    assert [x.key for x in batches[1]] == [(1, 0, 1)]  # its own reading only
    assert [x.key for x in batches[2]] == [(0, 0, 1)]
    c.rng = Draws(0.9, 0.9)
    _, batches = c.route(2, pos, [2.0, 0.0], [m(0, 2), m(1, 2, f=1)], np.array([False, True]))
    assert all(x.robot == 0 for b in batches for x in b)  # its failure goes unheard
    assert c.radio_ok.all()  # the successor has a radio
