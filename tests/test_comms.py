"""Alg. 1: own measurements since last contact, one hop, within R_c only."""

import numpy as np

from hazard_search_env.core.comms import Communication, disk_adjacency
from hazard_search_env.core.world import Measurement


def m(robot, step):
    return Measurement((robot, 0, step), (0.0, 0.0), 0, 0)


def test_disk_adjacency():
    adj = disk_adjacency(np.array([[0.0, 0.0], [3.0, 4.0], [10.0, 0.0]]), 5.0)
    np.testing.assert_array_equal(adj, [[False, True, False], [True, False, False],
                                        [False, False, False]])


def test_exchange_sends_own_measurements_since_last_contact():
    c = Communication(n_robots=3, radius=5.0)
    near = np.array([[0.0, 0.0], [1.0, 0.0], [50.0, 50.0], [40.0, 40.0]])  # base far away
    for t in (1, 2, 3):
        for r in range(3):
            c.record(m(r, t))
    _, inbox = c.exchange(3, near)
    assert sorted(x.key for x in inbox[1]) == [(0, 0, 1), (0, 0, 2), (0, 0, 3)]
    assert sorted(x.key for x in inbox[0]) == [(1, 0, 1), (1, 0, 2), (1, 0, 3)]
    assert inbox[2] == [] and inbox[3] == []
    c.record(m(0, 4))
    c.record(m(2, 4))
    _, inbox = c.exchange(4, near)
    assert [x.key for x in inbox[1]] == [(0, 0, 4)]  # only what is new since step 3
    # robot 2 meets robot 1 later: it gets robot 1's own readings, not robot 0's (one hop)
    moved = near.copy()
    moved[2] = [1.5, 1.0]
    _, inbox = c.exchange(5, moved)
    assert {x.robot for x in inbox[2]} == {0, 1}  # both are within range now
    assert all(x.robot == 2 for x in inbox[1] if x.robot != 0)


def test_inactive_nodes_do_not_communicate_and_forget_clears():
    c = Communication(n_robots=2, radius=5.0)
    pos = np.array([[0.0, 0.0], [1.0, 0.0], [2.0, 0.0]])
    c.record(m(0, 1))
    adj, inbox = c.exchange(1, pos, active=[False, True, True])
    assert not adj[0].any() and inbox[1] == []
    c.forget(0)
    _, inbox = c.exchange(2, pos)
    assert inbox[1] == [] and inbox[2] == []
