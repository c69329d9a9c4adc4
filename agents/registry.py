"""Policy specs: one registered :class:`PolicyKind` per kind, and :func:`make_policy`.

A spec is ``NAME[:PARAM]``: ``mi_gradient:sn``, ``lawnmower:2.5``, ``ppo:models/ppo_default``;
a spec whose name is a dotted module path and whose parameter is an identifier
(``package.module:ClassName``) that names no registered kind is a class of yours.  Registering a
kind is one :func:`register_policy` call (or one entry of :data:`POLICY_KINDS`)::

    register_policy(PolicyKind("still", "still", "never moves", build=lambda param, spec: Still()))

Builders of the learned kinds import their modules (torch, SB3, Ray) only when called, so
building a heuristic imports no deep-learning library.  Which inputs are data and which run
code: ``docs/security.md`` (``rllib:`` checkpoints and ``package.module:ClassName``
must be trusted; ``ppo:`` and ``learned:`` directories are data, checked file by file).
"""

from __future__ import annotations

import contextlib
import difflib
import importlib
import textwrap
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

__all__ = ["PolicyKind", "POLICY_KINDS", "POLICY_SPECS", "USER_SPEC", "register_policy",
           "parse_spec", "make_policy", "check_policy_spec", "policy_specs_help"]


@dataclass(frozen=True)
class PolicyKind:
    """One kind of policy spec.

    Parameters
    ----------
    name : the spec's name, before the first ``:``.
    usage : the spec's form for help texts (``lawnmower[:SPACING]``).
    help : one sentence for help texts.
    build : ``build(param, spec) -> policy``; ``param`` is everything after the first ``:``
        (``""`` when absent); raise ``ValueError`` naming ``spec`` on a bad parameter.
    check : ``check(param, spec)``: a cheap check that the spec can work, without loading a
        model (the evaluation workers load it); ``None``: build the policy and drop it.
    """

    name: str
    usage: str
    help: str
    build: Callable[[str, str], object]
    check: Callable[[str, str], None] | None = None


#: The registered kinds, by name.
POLICY_KINDS: dict[str, PolicyKind] = {}

#: The form and help of the user-class spec (no registered kind).
USER_SPEC = ("package.module:ClassName", "your own policy class, built without arguments, with "
             "reset(seed) and act(views, observations); importing it runs its code")


#: The specs' forms and help texts (every registered kind, then the user-class spec), for
#: ``--help`` texts and error messages; kept in step by :func:`register_policy`.
POLICY_SPECS: dict[str, str] = {USER_SPEC[0]: USER_SPEC[1]}


def register_policy(kind: PolicyKind, replace: bool = False) -> PolicyKind:
    """Add ``kind`` to :data:`POLICY_KINDS` (an existing name only with ``replace=True``)."""
    if not kind.name.isidentifier():
        raise ValueError(f"policy kind name {kind.name!r} must be an identifier")
    if kind.name in POLICY_KINDS and not replace:
        raise ValueError(f"policy kind {kind.name!r} is already registered")
    old = POLICY_KINDS.get(kind.name)
    if old is not None:
        POLICY_SPECS.pop(old.usage, None)
    POLICY_KINDS[kind.name] = kind
    specs = {k.usage: k.help for k in POLICY_KINDS.values()}
    specs[USER_SPEC[0]] = USER_SPEC[1]
    POLICY_SPECS.clear()
    POLICY_SPECS.update(specs)
    return kind


def parse_spec(spec: str) -> tuple[str, str]:
    """``"NAME[:PARAM]"`` -> ``(NAME, PARAM)`` (``PARAM`` is ``""`` when absent)."""
    if not isinstance(spec, str):
        raise ValueError(f"a policy spec is a string, got {type(spec).__name__}")
    name, _, param = spec.partition(":")
    return name, param


def _is_user_spec(spec: str) -> bool:
    name, sep, param = spec.partition(":")
    return bool(sep) and param.isidentifier() and all(p.isidentifier() for p in name.split("."))


def _unknown(spec: str) -> ValueError:
    hint = ""
    if isinstance(spec, str):
        name, sep, param = spec.partition(":")
        close = difflib.get_close_matches(name, list(POLICY_KINDS), n=1, cutoff=0.6)
        if close:
            hint = f" (did you mean {close[0] + sep + param!r}?)"
    return ValueError(f"unknown policy {spec!r}{hint}; known: {', '.join(POLICY_SPECS)}")


def make_policy(spec: str):
    """Build a policy from a spec (:data:`POLICY_SPECS`): ``mi_gradient[:ff|full|sn|pw|fi]``
    (without a method: the config's ``approximation``), ``random``, ``lawnmower[:SPACING]``,
    ``ppo:DIR`` (a model saved by ``baselines.train_ppo``), ``learned:DIR`` (a model saved by
    ``baselines.imitate``), ``rllib:DIR`` (a checkpoint of ``baselines.train_rllib``) or
    ``package.module:ClassName`` (a class of yours built without arguments that implements the
    policy interface of :mod:`agents.base`)."""
    name, param = parse_spec(spec)
    kind = POLICY_KINDS.get(name)
    if kind is not None:
        return kind.build(param, spec)
    if _is_user_spec(spec):
        return _user_policy(spec)
    raise _unknown(spec)


def check_policy_spec(spec: str) -> None:
    """Fail early, naming the spec, on a spec that cannot work; models are not loaded (the
    evaluation workers do that)."""
    name, param = parse_spec(spec)
    kind = POLICY_KINDS.get(name)
    if kind is not None and kind.check is not None:
        kind.check(param, spec)
    else:
        make_policy(spec)


def policy_specs_help(width: int = 92) -> str:
    """The specs of :data:`POLICY_SPECS`, one per entry, wrapped, for an ``--help`` epilog."""
    key = max(len(k) for k in POLICY_SPECS)
    lines = []
    for k, v in POLICY_SPECS.items():
        lines.extend(textwrap.wrap(v, width, initial_indent=f"  {k:<{key}}  ",
                                   subsequent_indent=" " * (key + 4)))
    return "\n".join(lines)


# ---- the user-class spec ------------------------------------------------------------------------
def _user_policy(spec: str):
    """``package.module:ClassName``: import the module, build the class without arguments and
    check that the result has the policy interface."""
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


# ---- the built-in kinds -------------------------------------------------------------------------
def _mi_gradient(param: str, spec: str):
    from .mi_gradient import MIGradientPolicy

    parts = param.split(":") if param else []
    planner = "noplanner" not in parts
    rest = [x for x in parts if x != "noplanner"]
    if len(rest) > 1:
        raise ValueError(f"policy {spec!r}: mi_gradient takes a method and/or noplanner")
    return MIGradientPolicy(rest[0] if rest else None, planner=planner)


def _random(param: str, spec: str):
    from .heuristics import RandomPolicy

    if param:
        raise ValueError(f"policy {spec!r}: random takes no parameter")
    return RandomPolicy()


def _lawnmower(param: str, spec: str):
    from .heuristics import LawnmowerPolicy

    if not param:
        return LawnmowerPolicy(None)
    try:
        spacing = float(param)
    except ValueError as err:
        raise ValueError(f"policy {spec!r}: lawnmower's spacing must be a number of "
                         f"metres, got {param!r}") from err
    if not spacing > 0 or spacing == float("inf"):
        raise ValueError(f"policy {spec!r}: lawnmower's spacing must be > 0 m and finite, "
                         f"got {param}")
    return LawnmowerPolicy(spacing)


def _ppo(param: str, spec: str):
    from .ppo import PPOPolicy

    if not param:
        raise ValueError("ppo needs a model directory: ppo:DIR")
    return PPOPolicy.load(param)


def _check_ppo(param: str, spec: str) -> None:
    if not param or not Path(param).is_dir():
        raise ValueError(f"policy {spec!r}: no PPO model directory {param!r}")


def _learned_param(param: str, spec: str) -> tuple[str, str]:
    """``DIR`` or ``DIR?inputs=env|factored`` -> the directory and the inputs option."""
    path, sep, query = param.partition("?")
    inputs = "env"
    if sep:
        key, eq, value = query.partition("=")
        if key != "inputs" or not eq or value not in ("env", "factored"):
            raise ValueError(f"policy {spec!r}: the only option of learned:DIR is "
                             f"?inputs=env or ?inputs=factored, got {query!r}")
        inputs = value
    return path, inputs


def _learned(param: str, spec: str):
    from .learned.policy import LearnedPolicy

    if not param:
        raise ValueError("learned needs a model directory: learned:DIR")
    path, inputs = _learned_param(param, spec)
    return LearnedPolicy.load(path, inputs=inputs)


def _check_learned(param: str, spec: str) -> None:
    param, _ = _learned_param(param, spec)
    if not param or not (Path(param) / "weights.pt").is_file():
        raise ValueError(f"policy {spec!r}: no learned model directory {param!r} (with "
                         "weights.pt)")


def _rllib(param: str, spec: str):
    if not param:
        raise ValueError("rllib needs a training directory or checkpoint: rllib:DIR")
    from .rllib import RLlibPolicy

    return RLlibPolicy.load(param)


def _check_rllib(param: str, spec: str) -> None:
    from .rllib import module_path

    if not param:
        raise ValueError("rllib needs a training directory or checkpoint: rllib:DIR")
    try:
        module_path(param)
    except FileNotFoundError as err:
        raise ValueError(f"policy {spec!r}: {err}") from err


for _kind in (
    PolicyKind("mi_gradient", "mi_gradient[:ff|full|sn|pw|fi][:noplanner]",
               "the reference MI-gradient controller (default method: the config's "
               "approximation, ff; noplanner: without its critical-point planner, as in the "
               "paper)", _mi_gradient),
    PolicyKind("random", "random", "uniform random motion", _random),
    PolicyKind("lawnmower", "lawnmower[:SPACING]",
               "each robot sweeps its strip in lanes SPACING m apart (default: 2 sigma of the "
               "sensor model)", _lawnmower),
    PolicyKind("ppo", "ppo:DIR", "a PPO model saved by train-ppo (e.g. ppo:models/ppo_default); "
               "data, checked on load", _ppo, _check_ppo),
    PolicyKind("learned", "learned:DIR", "a decentralized deep-set policy trained by imitate "
               "(e.g. learned:models/learned_default); data, checked on load; "
               "learned:DIR?inputs=factored computes its inputs from its own factored belief "
               "of each robot's readings in an env of another belief", _learned,
               _check_learned),
    PolicyKind("rllib", "rllib:DIR", "an RLlib checkpoint written by train-rllib (needs the "
               "rllib extra; Ray unpickles it: trusted input only)", _rllib, _check_rllib),
):
    register_policy(_kind)
del _kind
