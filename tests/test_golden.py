"""The golden episodes replay bit for bit (see ``tests/golden/episodes.py``)."""

import json

import pytest
from golden.episodes import EPISODES, FIXTURE, run

RECORDED = json.loads(FIXTURE.read_text())


def test_fixture_lists_every_episode():
    assert set(RECORDED) == set(EPISODES)
    assert sum(name.startswith("exact-") for name in EPISODES) == 16


@pytest.mark.parametrize("name", list(EPISODES))
def test_golden_episode_replays_bit_for_bit(name):
    got = run(name)
    want = RECORDED[name]
    assert len(got) == len(want), f"{name}: {len(got)} steps, recorded {len(want)}"
    moved = [t for t, (g, w) in enumerate(zip(got, want, strict=True)) if g != w]
    assert not moved, f"{name}: first step that moved: {moved[0]} (of {len(moved)})"
