"""Shared pieces of the scripts: policy specs, ``--config key=value`` parsing, one episode."""

from __future__ import annotations

import argparse
import contextlib
import json
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from agents.heuristics import LawnmowerPolicy, RandomPolicy
from agents.mi_gradient import MIGradientPolicy
from hazard_search_env.beliefs.exact import information
from hazard_search_env.core.comms import disk_adjacency
from hazard_search_env.core.config import HazardSearchConfig
from hazard_search_env.core.metrics import ospa_and_gospa
from hazard_search_env.env.parallel import HazardSearchParallelEnv
from hazard_search_env.env.views import RobotView

__all__ = ["make_policy", "check_policy_spec", "policy_specs_help", "POLICY_SPECS", "HelpFormatter",
           "parse_overrides", "EpisodeResult", "run_episode", "ff_clique_cut"]


#: The built-in policy specs, for ``--help`` texts and error messages.
POLICY_SPECS = {
    "mi_gradient[:ff|full|sn|pw|fi][:noplanner]": "the reference MI-gradient controller "
                                                  "(default method: the config's "
                                                  "approximation, ff; noplanner: without its "
                                                  "critical-point planner, as in the paper)",
    "random": "uniform random motion",
    "lawnmower[:SPACING]": "each robot sweeps its strip in lanes SPACING m apart (default: "
                           "2 sigma of the sensor model)",
    "ppo:DIR": "a PPO model saved by train-ppo (e.g. ppo:models/ppo_default)",
    "learned:DIR": "a decentralized deep-set policy trained by imitate (e.g. "
                   "learned:models/learned_default)",
    "rllib:DIR": "an RLlib checkpoint written by train-rllib (needs the rllib extra)",
    "package.module:ClassName": "your own policy class, built without arguments, with "
                                "reset(seed) and act(views, observations)",
}


def policy_specs_help(width: int = 92) -> str:
    """The specs of :data:`POLICY_SPECS`, one per entry, wrapped, for an ``--help`` epilog."""
    import textwrap

    key = max(len(k) for k in POLICY_SPECS)
    lines = []
    for k, v in POLICY_SPECS.items():
        lines.extend(textwrap.wrap(v, width, initial_indent=f"  {k:<{key}}  ",
                                   subsequent_indent=" " * (key + 4)))
    return "\n".join(lines)


class HelpFormatter(argparse.ArgumentDefaultsHelpFormatter, argparse.RawDescriptionHelpFormatter):
    """Defaults in the help (but not an empty or unset one) and a verbatim epilog."""

    def _get_help_string(self, action):
        if action.default is None or action.default is False or action.default == []:
            return action.help
        return super()._get_help_string(action)


BUILTIN = ("mi_gradient", "random", "lawnmower", "ppo", "learned", "rllib")


def _user_policy(spec: str):
    """``package.module:ClassName``: import the module, build the class without arguments and
    check that the result has the policy interface."""
    import importlib

    module_name, _, cls_name = spec.partition(":")
    try:
        module = importlib.import_module(module_name)
    except ImportError as err:
        raise ValueError(f"policy {spec!r}: cannot import module {module_name!r} ({err}); known "
                         f"specs: {', '.join(POLICY_SPECS)}") from err
    cls = getattr(module, cls_name, None)
    if cls is None:
        raise ValueError(f"policy {spec!r}: module {module_name!r} has no {cls_name!r}")
    if not callable(cls):
        raise ValueError(f"policy {spec!r}: {cls_name!r} is not a class")
    try:
        policy = cls()
    except TypeError as err:
        raise ValueError(f"policy {spec!r}: {cls_name}() must build without arguments "
                         f"({err})") from err
    missing = [m for m in ("reset", "act") if not callable(getattr(policy, m, None))]
    if missing:
        raise ValueError(f"policy {spec!r}: {cls_name} lacks {' and '.join(missing)}(); the "
                         "interface is reset(seed) and act(views, observations) -> {agent: "
                         "action} (agents.base.Policy)")
    if not isinstance(getattr(policy, "name", None), str):
        with contextlib.suppress(AttributeError):  # a slotted or frozen class keeps its own
            policy.name = spec
    return policy


def make_policy(spec: str):
    """Build a policy from a spec (:data:`POLICY_SPECS`): ``mi_gradient[:ff|full|sn|pw|fi]``
    (without a method: the config's ``approximation``), ``random``, ``lawnmower[:SPACING]``,
    ``ppo:DIR`` (a model saved by ``baselines.train_ppo``), ``learned:DIR`` (a model saved by
    ``baselines.imitate``), ``rllib:DIR`` (a checkpoint of
    ``baselines.train_rllib``) or ``package.module:ClassName`` (a class of yours built without
    arguments that implements the policy interface of :mod:`agents.base`)."""
    name, sep, param = spec.partition(":")
    if name == "mi_gradient":
        parts = param.split(":") if param else []
        planner = "noplanner" not in parts
        rest = [x for x in parts if x != "noplanner"]
        if len(rest) > 1:
            raise ValueError(f"policy {spec!r}: mi_gradient takes a method and/or noplanner")
        return MIGradientPolicy(rest[0] if rest else None, planner=planner)
    if name == "random":
        return RandomPolicy()
    if name == "lawnmower":
        if not param:
            return LawnmowerPolicy(None)
        try:
            spacing = float(param)
        except ValueError as err:
            raise ValueError(f"policy {spec!r}: lawnmower's spacing must be a number of "
                             f"metres, got {param!r}") from err
        if not spacing > 0:
            raise ValueError(f"policy {spec!r}: lawnmower's spacing must be > 0 m, got {param}")
        return LawnmowerPolicy(spacing)
    if name == "ppo":
        from agents.ppo import PPOPolicy

        if not param:
            raise ValueError("ppo needs a model directory: ppo:DIR")
        return PPOPolicy.load(param)
    if name == "learned":
        from agents.learned import LearnedPolicy

        if not param:
            raise ValueError("learned needs a model directory: learned:DIR")
        return LearnedPolicy.load(param)
    if name == "rllib":
        if not param:
            raise ValueError("rllib needs a training directory or checkpoint: rllib:DIR")
        from agents.rllib import RLlibPolicy

        return RLlibPolicy.load(param)
    if sep and param.isidentifier() and all(p.isidentifier() for p in name.split(".")):
        return _user_policy(spec)
    raise ValueError(f"unknown policy {spec!r}; known: {', '.join(POLICY_SPECS)}")


def check_policy_spec(spec: str) -> None:
    """Fail early, naming the spec, on a spec that cannot work; models are not loaded (the
    evaluation workers do that)."""
    name, _, param = spec.partition(":")
    if name == "ppo":
        if not param or not Path(param).is_dir():
            raise ValueError(f"policy {spec!r}: no PPO model directory {param!r}")
    elif name == "learned":
        if not param or not (Path(param) / "weights.pt").is_file():
            raise ValueError(f"policy {spec!r}: no learned model directory {param!r} (with "
                             "weights.pt)")
    elif name == "rllib":
        from agents.rllib import module_path

        if not param:
            raise ValueError("rllib needs a training directory or checkpoint: rllib:DIR")
        try:
            module_path(param)
        except FileNotFoundError as err:
            raise ValueError(f"policy {spec!r}: {err}") from err
    else:
        make_policy(spec)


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
                options: dict | None = None) -> tuple[EpisodeResult, HazardSearchParallelEnv]:
    """Run ``policy`` for ``steps`` (default ``max_cycles``) from ``reset(seed=seed)``.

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
