"""Shared pieces of the scripts: ``--config key=value`` parsing, help formatting, one episode.

Policy specs live in :mod:`agents.registry` (building a policy needs nothing of the scripts);
``make_policy``, ``check_policy_spec``, ``policy_specs_help`` and ``POLICY_SPECS`` are
re-exported here, the same objects, for the scripts and old imports.
"""

from __future__ import annotations

import argparse
import json
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from agents.mi_gradient import MIGradientPolicy
from agents.registry import POLICY_SPECS, check_policy_spec, make_policy, policy_specs_help
from hazard_search_env import scenarios
from hazard_search_env.beliefs.exact import information
from hazard_search_env.core.comms import disk_adjacency
from hazard_search_env.core.config import HazardSearchConfig
from hazard_search_env.core.metrics import ospa_and_gospa
from hazard_search_env.env.parallel import HazardSearchParallelEnv
from hazard_search_env.env.views import RobotView

__all__ = ["make_policy", "check_policy_spec", "policy_specs_help", "POLICY_SPECS", "HelpFormatter",
           "parse_overrides", "EpisodeResult", "run_episode", "ff_clique_cut", "QUICK",
           "add_env_options", "env_config", "scenario_name"]

#: The tiny config of every script's ``--quick`` run (tests and smoke runs).
QUICK = dict(n_robots=2, width=10.0, height=10.0, root_cells=(2, 2), max_leaves=16,
             max_targets=2, max_hazards=1, hazard_cells=(4, 4), hazard_base_clearance=2.0)


class HelpFormatter(argparse.ArgumentDefaultsHelpFormatter, argparse.RawDescriptionHelpFormatter):
    """Defaults in the help (but not an empty or unset one) and a verbatim epilog."""

    def _get_help_string(self, action):
        if action.default is None or action.default is False or action.default == []:
            return action.help
        return super()._get_help_string(action)


def parse_overrides(items: list[str] | None, scenario: str = "paper") -> dict:
    """``["key=value", ...]`` to a dict; values are parsed as JSON when possible (numbers,
    booleans, lists), ``a,b`` as a pair, else kept as strings.  Keys are checked by the config
    (of the preset ``scenario``)."""
    out: dict = {}
    for item in items or []:
        key, sep, raw = item.partition("=")
        if not sep:
            raise ValueError(f"--config expects key=value, got {item!r}")
        try:
            val = json.loads(raw)
        except json.JSONDecodeError:
            val = [json.loads(x) for x in raw.split(",")] if "," in raw else raw
        if isinstance(val, list):
            val = tuple(val)
        out[key.strip()] = val
    HazardSearchConfig.from_scenario(scenario, **out)  # validate now, naming the field
    return out


def scenario_name(text: str) -> str:
    """An argparse ``type``: a registered scenario's name (the error names the registered ones
    and the closest)."""
    try:
        scenarios.get(text)
    except ValueError as err:
        raise argparse.ArgumentTypeError(str(err)) from None
    return text


def add_env_options(p: argparse.ArgumentParser, scenario_default: str | None = "paper",
                    scenario_help: str | None = None) -> None:
    """The options of every command that builds an env: ``--scenario NAME`` (the preset the
    config starts from) and ``--config KEY=VALUE ...`` (overrides on top)."""
    p.add_argument("--scenario", type=scenario_name, default=scenario_default, metavar="NAME",
                   help=scenario_help or "the preset the config starts from ("
                   + ", ".join(scenarios.names()) + "); --config overrides apply on top")
    p.add_argument("--config", nargs="*", default=[], metavar="KEY=VALUE",
                   help="env config overrides, e.g. n_robots=6 comm_radius=8 (a field of "
                        "HazardSearchConfig; values are JSON, a,b a pair)")


def env_config(args: argparse.Namespace, **extra) -> HazardSearchConfig:
    """The config of ``args.scenario`` with ``extra`` then ``args.config`` applied (the user's
    overrides win)."""
    overrides = {**extra, **parse_overrides(args.config, scenario=args.scenario)}
    return HazardSearchConfig.from_scenario(args.scenario, **overrides)


def horizon_note(spec: str, steps: int) -> str | None:
    """A note when an episode of ``steps`` steps runs a learned policy trained on another
    ``max_cycles``: the harness makes ``steps`` the episode's ``max_cycles``, which the
    observation's time channels are scaled by (``t / max_cycles``).  ``ppo:`` refuses the
    mismatch, ``rllib:`` warns; ``learned:`` does not read ``max_cycles`` (its inputs leave the
    horizon out), so it gets no note.  Reads only the model's ``config.json``."""
    name, _, param = spec.partition(":")
    if name not in ("ppo", "rllib") or not param:
        return None
    path = Path(param) / "config.json"
    try:
        trained = json.loads(path.read_text()).get("max_cycles")
    except (OSError, ValueError, AttributeError):
        return None
    if not isinstance(trained, int) or trained == steps:
        return None
    what = ("refuses to run there" if name == "ppo" else "runs there with a warning, off the "
            "horizon it was trained on")
    return (f"{spec} was trained with max_cycles={trained}, but these episodes are {steps} "
            f"steps: --steps sets max_cycles, which scales the observation's time channels "
            f"(t / max_cycles), so the policy {what}; use --steps {trained} (or leave "
            "--steps out) to compare it on its own horizon")


@dataclass
class EpisodeResult:
    """Per-step metrics of one episode; ``(T + 1, n)`` arrays include the reset."""

    policy: str
    seed: int
    ospa: np.ndarray
    entropy: np.ndarray
    expected_targets: np.ndarray
    n_true_targets: int
    failures: int
    steps: int
    wall_time: float
    extra: dict = field(default_factory=dict)
    #: wall time spent inside ``policy.act`` over the episode (s), nothing else
    act_seconds: float = 0.0
    #: OSPA (m) of the evaluation-only team belief fed every reading, after every step
    team_ospa: np.ndarray | None = None

    def time_to_ospa(self, threshold: float = 1.0) -> int | None:
        """First step where the robots' mean OSPA is below ``threshold``, or ``None``."""
        mean = self.ospa.mean(axis=1)
        hit = np.flatnonzero(mean < threshold)
        return int(hit[0]) if hit.size else None


def ff_clique_cut(env: HazardSearchParallelEnv, view: RobotView) -> tuple[int, bool]:
    """Ground-truth statistics of robot ``view.index``'s FF clique (Alg. 2), for the harness.

    Returns the size of the clique the robot can form (footprints under its own belief, edges
    within ``R_c`` among the robots it knows of) and whether it differs from its clique in the
    footprint-overlap graph of the whole team with unlimited communication, which happens when
    ``R_c`` cuts an overlap edge or hides a chain.  Needs the truth (every robot's position),
    so it lives here, never in a policy.
    """
    i = view.index
    q = view.team_positions
    robots = np.concatenate([[i], view.neighbor_indices]).astype(np.intp)
    fp_known = view.belief.mu(q) > 0
    adj_known = disk_adjacency(q, view.config.comm_radius)
    used = set(robots[information.clique_of(0, fp_known, adj_known)].tolist())
    fp_all = env.beliefs[i].mu(env.world.positions) > 0
    uncut = set(information.clique_of(i, fp_all, None).tolist())
    return len(used), uncut != used


def run_episode(config: HazardSearchConfig, policy, seed: int, steps: int | None = None,
                on_step: Callable | None = None, render_mode: str | None = None,
                options: dict | None = None, scenario: str | None = None
                ) -> tuple[EpisodeResult, HazardSearchParallelEnv]:
    """Run ``policy`` for ``steps`` (default ``max_cycles``) from ``reset(seed=seed)``.

    ``scenario``: the registered scenario ``config`` was built from; where it has a
    ``reset_options`` hook, the env is given it so that the hook draws each episode's start
    and truth (a config alone carries the fields only).

    The policy gets each robot's read-only view (``env.view``), never the env.  The harness
    also keeps an evaluation-only *team belief* of the config's kind, fed every robot's reading
    at every step (as the one belief of ``shared_belief`` would be), and records its OSPA
    (``team_ospa``): with one-hop exchange a robot's own map of a large world stays mostly
    prior, so this is the team's map.  No policy ever sees it.  For the
    reference policy with the FF approximation the harness also records how often the
    communication range cuts its cliques (:func:`ff_clique_cut`; ``extra["ff_cut_share"]``
    and ``extra["ff_mean_clique"]``).
    """
    if steps is not None:
        config = config.replace(max_cycles=int(steps))
    if scenario is not None and scenarios.get(scenario).has_reset_hook:
        env = HazardSearchParallelEnv(scenario=scenario, render_mode=render_mode,
                                      **config.to_dict())
    else:
        env = HazardSearchParallelEnv(config, render_mode=render_mode)
    t0 = time.perf_counter()
    obs, infos = env.reset(seed=seed, options=options)
    policy.reset(seed)
    track_ff = isinstance(policy, MIGradientPolicy) and policy.method_for(config) == "ff"
    cliques: list[tuple[int, bool]] = []
    agents = env.possible_agents
    rows = [[(infos[a]["ospa"], infos[a]["entropy"], infos[a]["expected_targets"]) for a in agents]]
    team = env.new_belief()
    team_ospa = [ospa_and_gospa(team.map_positions(), env.world.targets)[0]]
    t = 0
    act_seconds = 0.0
    while env.agents:
        views = {a: env.view(a) for a in obs}
        if track_ff:
            cliques.extend(ff_clique_cut(env, views[a]) for a in obs)
        a0 = time.perf_counter()
        actions = policy.act(views, obs)
        act_seconds += time.perf_counter() - a0
        obs, rew, term, trunc, infos = env.step(actions)
        team.incorporate(env.last_readings)
        team_ospa.append(ospa_and_gospa(team.map_positions(), env.world.targets)[0])
        t += 1
        rows.append([(infos[a]["ospa"], infos[a]["entropy"], infos[a]["expected_targets"])
                     for a in agents])
        if on_step is not None:
            on_step(env, t, infos)
    arr = np.array(rows, dtype=np.float64)
    res = EpisodeResult(
        policy=getattr(policy, "name", type(policy).__name__), seed=int(seed),
        ospa=arr[..., 0], entropy=arr[..., 1], expected_targets=arr[..., 2],
        n_true_targets=len(env.world.targets), failures=int(env.world.failures.sum()), steps=t,
        wall_time=time.perf_counter() - t0, act_seconds=act_seconds,
        team_ospa=np.array(team_ospa, dtype=np.float64),
    )
    if cliques:
        res.extra["ff_cut_share"] = float(np.mean([cut for _, cut in cliques]))
        res.extra["ff_mean_clique"] = float(np.mean([size for size, _ in cliques]))
    return res, env
