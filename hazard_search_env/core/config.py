"""One frozen, validated configuration for the hazard world, the filters and the environment.

Defaults follow Sec. VI of the paper where it says, and our documented choices where it is silent
(``docs/design.md``, "Defaults").  Every field is checked in ``__post_init__``; a bad value raises
``ValueError`` naming the field and its allowed range.  Derived objects (the point models, the
binary models, the grid sizes) are properties, never stored copies.  ``to_dict``/``from_dict``
round-trip the config (for saving it next to a trained model); an unknown key raises.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from hazard_search_env.core import kinds, limits
from hazard_search_env.core.likelihood import BinaryModel
from hazard_search_env.core.models import TruncatedGaussian

__all__ = ["HazardSearchConfig", "REFINE_RULES", "REWARD_MODES", "APPROXIMATIONS",
           "START_LAYOUTS"]

REFINE_RULES = ("paper", "conserving")
REWARD_MODES = ("mi", "entropy")
APPROXIMATIONS = ("full", "sn", "pw", "fi", "ff")
PRIORS = ("cardinality", "sets")
START_LAYOUTS = ("arc", "lattice")


def _number(name, value, integer=False):
    """``value`` as a Python int (``integer``) or float (its declared type), numpy scalars
    included; bools, strings and arrays refused."""
    if isinstance(value, (bool, np.bool_)):
        raise ValueError(f"{name} must be {'an integer' if integer else 'a number'}, "
                         f"got {value!r}")
    if integer:
        if not isinstance(value, (int, np.integer)):
            raise ValueError(f"{name} must be an integer, got {value!r}")
        return int(value)
    if not isinstance(value, (int, float, np.integer, np.floating)):
        raise ValueError(f"{name} must be a number, got {value!r}")
    return value


def _range_text(low, high, low_open, high_open) -> str:
    lb = "(" if (low_open or low is None) else "["
    rb = ")" if (high_open or high is None) else "]"
    return f"{lb}{'-inf' if low is None else low}, {'inf' if high is None else high}{rb}"


def check_range(name, value, low=None, high=None, low_open=False, high_open=False, integer=False):
    """Check ``value`` and return it as a Python ``int`` (``integer``) or ``float``; numpy
    scalars are accepted, an integer too large for a float is refused by its range."""
    value = _number(name, value, integer)
    rng = _range_text(low, high, low_open, high_open)
    if not integer:
        try:
            value = float(value)
        except OverflowError:  # an int beyond the float range: outside any finite bound
            raise ValueError(f"{name} must lie in {rng}, got an integer of "
                             f"{len(str(abs(int(value))))} digits") from None
        if not math.isfinite(value):
            raise ValueError(f"{name} must be finite, got {value!r}")
    # Python compares int with float exactly (no conversion): huge ints are just out of range
    too_low = low is not None and (value <= low if low_open else value < low)
    too_high = high is not None and (value >= high if high_open else value > high)
    if too_low or too_high:
        shown = repr(value) if not integer or abs(value) < 10**30 else (
            f"an integer of {len(str(abs(value)))} digits")
        raise ValueError(f"{name} must lie in {rng}, got {shown}")
    return value


def _choice(name, value, allowed) -> str:
    """``value`` as a ``str`` if it is one of ``allowed`` (a numpy string scalar is a string;
    an array of one is not)."""
    if not isinstance(value, str) or value not in allowed:
        raise ValueError(f"{name} must be one of {tuple(allowed)}, got {value!r}")
    return str(value)


@dataclass(frozen=True)
class HazardSearchConfig:
    """Scenario, model, filter and environment parameters (all SI units: metres, steps).

    World
    -----
    width, height : size of the world ``[0, W] x [0, H]`` (default 20 m x 20 m).
    n_robots : team size (default 4).
    base_station : where replacement robots start, ``(1, 1)`` (Sec. VI).
    n_targets, n_hazards : fixed true counts, or ``None`` to draw ``1..max_targets`` and
        ``0..max_hazards`` uniformly at reset.
    target_min_separation : minimum distance between true targets (>= the smallest leaf).
    hazard_base_clearance : minimum distance of a true hazard from the base station.
    start_arc_radius : robots start spread on an arc of this radius around the base station.
    start_layout : ``"arc"`` (that arc, the paper's start) or ``"lattice"`` (one robot per cell
        of a ``ceil(sqrt(n)) x ceil(sqrt(n))`` lattice over the world, so a large team does not
        start as one clique); replacements always start at the base station.

    Models (Sec. VI)
    ----------------
    sensor_p_fn, sensor_sigma, sensor_radius : target sensor ``g_s`` (0.05, 2 m, 6 m).
    hazard_p_s, hazard_sigma, hazard_radius : failure model ``g_h`` (0.1, 1.5 m, 2 m); peak
        failure probability ``1 - p_s`` (our reading of the paper).
    p_fp : false-positive probability (0.01).  p_f : failure probability from other causes (0.001).
    sample_spacing : sample-point lattice spacing in cells (eqs. 7-8), <= ``hazard_sigma / 2``.

    Filters (Sec. III, V)
    ---------------------
    belief : ``"exact"`` (the paper's RFS filters on an adaptive quadtree, default) or
        ``"factored"`` (independent Bernoulli cells on fixed grids, for large worlds:
        :mod:`.factored`).  Under ``"factored"`` the target cells are a regular grid of side
        ``min_leaf_size`` and ``root_cells``, ``max_leaves``, ``tau_o``, ``tau_e``,
        ``refine_rule`` and ``conserving_multi_share`` are ignored; ``max_targets`` and
        ``max_hazards`` bound the drawn truth and the reported estimate, not the belief.
    max_targets, max_hazards : ``k_max`` of the target and hazard RFS (4 and 2).
    prior : ``"cardinality"`` (uniform over 0..k_max, then within) or ``"sets"``.
    root_cells : the target quadtree's initial grid (4 x 4 cells of 5 m).
    min_leaf_size : smallest leaf side (1.25 m).  max_leaves : cap on target cells (48).
    tau_o, tau_e : refine above ``tau_o``, merge four siblings all below ``tau_e``.
    refine_rule : ``"paper"`` (Alg. 4 + symmetric Alg. 3) or ``"conserving"``.
    conserving_multi_share : share of a split parent's mass given to multi-child sets.
    hazard_cells : the fixed hazard grid (8 x 8 cells of 2.5 m).
    batch_invariant : exact belief only (``False``).  ``True`` sums each reading's
        log-likelihood in fixed point (:mod:`.exact_sums`), so a posterior depends only on its
        epoch's prior and the *set* of readings, bit for bit, however they were batched (with
        faulty communication, robots receive the same readings in different batches); the
        default multiplies batch by batch in floating point, exact to rounding (``2e-13``).

    Control and communication (Sec. II-E, IV)
    -----------------------------------------
    step_size : ``k`` of eq. 23 (0.5 m).  epsilon : ``epsilon`` of eq. 23 (1e-6).
    comm_radius : disk-model communication radius ``R_c`` (12 m).
    comm_drop_prob : probability that one message of Alg. 1 (a contact's packet in one
        direction, or a failure notice to a neighbour) is lost (0).  A lost packet is sent again
        at the next contact; see ``docs/design.md``, "Communication faults".
    comm_delay : every delivered message arrives exactly this many steps after it was sent (0).
    comm_radio_failure_prob : per-step probability that a working robot's radio fails for the
        rest of its life (0): it neither sends nor receives, and its failure goes unheard.
    comm_multihop : ``False`` (Alg. 1: a robot sends only its own readings, one hop) or
        ``True``: every node also relays the readings it received, each reaching a node at
        most once (:mod:`.comms`, "Multi-hop").  Not the paper's protocol.
    approximation : MI approximation for the reference controller (``"ff"``).

    Environment
    -----------
    max_cycles : truncation length in steps.  shared_belief : one team belief (centralized).
    reward_mode : ``"mi"`` (expected information gain) or ``"entropy"`` (realized entropy drop).
    team_reward : every robot receives the mean of the robots' rewards.
    failure_penalty : subtracted from a robot's reward when it fails.
    terminate_on_confidence : end the episode once every robot's entropy is below
        ``confidence_entropy`` (nats).
    metrics_every : compute OSPA/GOSPA in ``infos`` every this many steps (and the last step).

    Limits
    ------
    memory_budget : bytes an env of this config may need (default 4 GiB).  The config computes
        what the env will allocate (:meth:`memory_estimate`, :mod:`.limits`) and refuses a
        config above the budget, naming the fields to lower.  Size-like fields have upper
        bounds (:func:`.limits.field_limits`); numpy scalars are accepted for numbers.
    """

    # world
    width: float = 20.0
    height: float = 20.0
    n_robots: int = 4
    base_station: tuple[float, float] = (1.0, 1.0)
    n_targets: int | None = None
    n_hazards: int | None = None
    target_min_separation: float = 2.0
    hazard_base_clearance: float = 4.0
    start_arc_radius: float = 1.0
    start_layout: str = "arc"
    # models
    sensor_p_fn: float = 0.05
    sensor_sigma: float = 2.0
    sensor_radius: float = 6.0
    hazard_p_s: float = 0.1
    hazard_sigma: float = 1.5
    hazard_radius: float = 2.0
    p_fp: float = 0.01
    p_f: float = 0.001
    sample_spacing: float = 0.75
    # filters
    belief: str = "exact"
    max_targets: int = 4
    max_hazards: int = 2
    prior: str = "cardinality"
    root_cells: tuple[int, int] = (4, 4)
    min_leaf_size: float = 1.25
    max_leaves: int = 48
    tau_o: float = 0.6
    tau_e: float = 0.05
    refine_rule: str = "conserving"
    conserving_multi_share: float = 0.05
    hazard_cells: tuple[int, int] = (8, 8)
    batch_invariant: bool = False
    # control and communication
    step_size: float = 0.5
    epsilon: float = 1e-6
    comm_radius: float = 12.0
    comm_drop_prob: float = 0.0
    comm_delay: int = 0
    comm_radio_failure_prob: float = 0.0
    comm_multihop: bool = False
    approximation: str = "ff"
    # environment
    max_cycles: int = 200
    shared_belief: bool = False
    reward_mode: str = "mi"
    team_reward: bool = False
    failure_penalty: float = 1.0
    terminate_on_confidence: bool = False
    confidence_entropy: float = 0.5
    metrics_every: int = 1
    memory_budget: float = limits.DEFAULT_MEMORY_BUDGET

    def __post_init__(self) -> None:
        kind = kinds.get(self.belief)
        object.__setattr__(self, "belief", str(self.belief))
        for name, allowed in (("start_layout", START_LAYOUTS), ("prior", PRIORS),
                              ("refine_rule", REFINE_RULES), ("approximation", APPROXIMATIONS),
                              ("reward_mode", REWARD_MODES)):
            object.__setattr__(self, name, _choice(name, getattr(self, name), allowed))
        lim = kind.field_limits
        low_len = limits.MIN_LENGTHS

        def set_(name, value):
            object.__setattr__(self, name, value)

        def r(name, low=None, high=None, low_open=False, high_open=False, integer=False):
            set_(name, check_range(name, getattr(self, name), low, high, low_open, high_open,
                                    integer))

        def length(name, low=0.0, low_open=True):
            r(name, max(low, low_len.get(name, low)), lim[name],
              low_open=low_open and name not in low_len)

        for name in ("shared_belief", "team_reward", "terminate_on_confidence",
                     "batch_invariant", "comm_multihop"):
            v = getattr(self, name)
            if not isinstance(v, (bool, np.bool_)):
                raise ValueError(f"{name} must be a bool, got {v!r}")
            set_(name, bool(v))
        if self.batch_invariant and not kind.batch_invariant:
            raise ValueError(f"batch_invariant=True is not supported by belief={self.belief!r} "
                             f"(supported by: "
                             f"{[k for k in kinds.names() if kinds.get(k).batch_invariant]}; "
                             f"the factored belief's event projection depends on its batches)")
        set_("base_station", _pair("base_station", self.base_station, float))
        set_("root_cells", _pair("root_cells", self.root_cells, int))
        set_("hazard_cells", _pair("hazard_cells", self.hazard_cells, int))
        length("width")
        length("height")
        r("n_robots", 1, lim["n_robots"], integer=True)
        bx, by = self.base_station
        if not (0 <= bx <= self.width and 0 <= by <= self.height):
            raise ValueError(
                f"base_station must lie in [0, {self.width}] x [0, {self.height}], "
                f"got {self.base_station}"
            )
        r("max_targets", 0, lim["max_targets"], integer=True)
        r("max_hazards", 0, lim["max_hazards"], integer=True)
        if self.n_targets is not None:
            r("n_targets", 0, self.max_targets, integer=True)
        elif self.max_targets < 1:
            raise ValueError("max_targets must be >= 1 when n_targets is None (the true count "
                             f"is drawn from 1..max_targets), got {self.max_targets}")
        if self.n_hazards is not None:
            r("n_hazards", 0, self.max_hazards, integer=True)
        length("target_min_separation", low_open=False)
        length("hazard_base_clearance", low_open=False)
        length("start_arc_radius", low_open=False)
        r("sensor_p_fn", 0, 1, high_open=True)
        length("sensor_sigma")
        length("sensor_radius")
        r("hazard_p_s", 0, 1)
        length("hazard_sigma")
        length("hazard_radius")
        r("p_fp", 0, 1, low_open=True, high_open=True)
        r("p_f", 0, 1, low_open=True, high_open=True)
        r("sample_spacing", low_len["sample_spacing"], self.hazard_sigma / 2)
        for name in ("root_cells", "hazard_cells"):
            nx, ny = getattr(self, name)
            check_range(f"{name}[0]", nx, 1, lim[name], integer=True)
            check_range(f"{name}[1]", ny, 1, lim[name], integer=True)
        r("min_leaf_size", low_len["min_leaf_size"])
        if kind.check_config is not None:
            kind.check_config(self, lim)
        n_root = self.root_cells[0] * self.root_cells[1]
        r("max_leaves", max(n_root, 1), lim["max_leaves"], integer=True)
        r("tau_o", 0, 1, low_open=True, high_open=True)
        r("tau_e", 0, self.tau_o, low_open=True, high_open=True)
        r("conserving_multi_share", 0, 1, high_open=True)
        length("step_size")
        length("epsilon")
        length("comm_radius", low_open=False)
        r("comm_drop_prob", 0, 1)
        r("comm_delay", 0, lim["comm_delay"], integer=True)
        r("comm_radio_failure_prob", 0, 1)
        r("max_cycles", 1, lim["max_cycles"], integer=True)
        r("failure_penalty", 0)
        r("confidence_entropy", 0, low_open=True)
        r("metrics_every", 1, lim["metrics_every"], integer=True)
        r("memory_budget", 0, lim["memory_budget"], low_open=True)
        self._check_placements()
        parts = self.memory_estimate()
        if parts["total"] > self.memory_budget:
            raise ValueError(limits.budget_error(self, parts, self.memory_budget))

    def _check_placements(self) -> None:
        """Refuse truths that can never be drawn (the rejection sampling at reset would only
        fail): more targets than fit ``max(target_min_separation, min_leaf_size)`` apart,
        more hazards than fit ``hazard_radius`` apart, or no room ``hazard_base_clearance``
        from the base (:func:`placement_capacity`)."""
        n_t = self.max_targets if self.n_targets is None else self.n_targets
        sep = max(self.target_min_separation, self.min_leaf_size)
        cap = placement_capacity(self.width, self.height, sep)
        if n_t > cap:
            name = "max_targets" if self.n_targets is None else "n_targets"
            raise ValueError(
                f"{name}={n_t} targets cannot be placed max(target_min_separation, "
                f"min_leaf_size)={sep:g} m apart in a {self.width:g} x {self.height:g} m world "
                f"(at most {cap} fit); lower {name} or target_min_separation")
        n_h = self.max_hazards if self.n_hazards is None else self.n_hazards
        if n_h == 0:
            return
        name = "max_hazards" if self.n_hazards is None else "n_hazards"
        bx, by = self.base_station
        far = max(math.hypot(x - bx, y - by) for x in (0.0, self.width) for y in (0.0,
                                                                                   self.height))
        if far <= self.hazard_base_clearance:
            raise ValueError(
                f"hazard_base_clearance={self.hazard_base_clearance:g} m leaves no room for "
                f"hazards: every point of the world is within {far:.4g} m of the base station "
                f"(with {name}={n_h}); lower hazard_base_clearance")
        cap = placement_capacity(self.width, self.height, self.hazard_radius)
        if n_h > cap:
            raise ValueError(
                f"{name}={n_h} hazards cannot be placed hazard_radius={self.hazard_radius:g} m "
                f"apart in a {self.width:g} x {self.height:g} m world (at most {cap} fit); "
                f"lower {name} or hazard_radius")

    def memory_estimate(self) -> dict[str, int]:
        """Upper estimate in bytes of what an env of this config allocates, by part
        (:func:`.limits.memory_estimate`); checked against ``memory_budget`` when built."""
        return limits.memory_estimate(self, self.belief)

    # ---- derived values -------------------------------------------------------------------
    @property
    def sensor_model(self) -> TruncatedGaussian:
        """The target sensor ``g_s`` (Sec. VI)."""
        return TruncatedGaussian(self.sensor_p_fn, self.sensor_sigma, self.sensor_radius)

    @property
    def failure_model(self) -> TruncatedGaussian:
        """The failure model ``g_h`` (Sec. VI); peak failure probability ``1 - hazard_p_s``."""
        return TruncatedGaussian(self.hazard_p_s, self.hazard_sigma, self.hazard_radius)

    @property
    def detection(self) -> BinaryModel:
        """The target detection model of eq. (3): kernel ``g_s``, leak ``p_fp``."""
        return BinaryModel(self.sensor_model, self.p_fp)

    @property
    def failure(self) -> BinaryModel:
        """The failure model of eq. (2): kernel ``g_h``, leak ``p_f``."""
        return BinaryModel(self.failure_model, self.p_f)

    @property
    def target_grid_shape(self) -> tuple[int, int]:
        """Cells of the factored belief's target grid: ``ceil(W / min_leaf_size)`` along x."""
        return (max(1, math.ceil(self.width / self.min_leaf_size - 1e-9)),
                max(1, math.ceil(self.height / self.min_leaf_size - 1e-9)))

    @property
    def root_cell_size(self) -> tuple[float, float]:
        """Side lengths of the target quadtree's root cells."""
        return (self.width / self.root_cells[0], self.height / self.root_cells[1])

    @property
    def hazard_cell_size(self) -> tuple[float, float]:
        """Side lengths of the hazard grid's cells."""
        return (self.width / self.hazard_cells[0], self.height / self.hazard_cells[1])

    @property
    def agents(self) -> list[str]:
        """Agent ids ``robot_0 .. robot_{n-1}``."""
        return [f"robot_{i}" for i in range(self.n_robots)]

    # ---- (de)serialization ------------------------------------------------------------------
    def to_dict(self) -> dict[str, Any]:
        """A JSON-friendly dict of every field (tuples become lists)."""
        out = {}
        for f in dataclasses.fields(self):
            v = getattr(self, f.name)
            out[f.name] = list(v) if isinstance(v, tuple) else v
        return out

    @classmethod
    def from_scenario(cls, name: str, **overrides: Any) -> HazardSearchConfig:
        """The config of a named preset of :data:`~hazard_search_env.scenarios.presets.SCENARIOS`
        with
        ``overrides`` applied (validated; unknown keys raise)."""
        from hazard_search_env.scenarios.presets import scenario_fields

        fields = scenario_fields(name)
        fields.update(overrides)
        return cls.from_dict(fields)

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> HazardSearchConfig:
        """Build a config from ``to_dict`` output; unknown keys raise ``ValueError``."""
        _check_keys(data, {f.name for f in dataclasses.fields(cls)})
        return cls(**data)

    def replace(self, **changes: Any) -> HazardSearchConfig:
        """A copy with ``changes`` applied (validated; unknown keys raise)."""
        _check_keys(changes, {f.name for f in dataclasses.fields(self)})
        return dataclasses.replace(self, **changes)


def _check_keys(data, names: set[str]) -> None:
    """``ValueError`` on keys that are no field: each with its closest field, if any."""
    import difflib

    unknown = sorted(set(data) - names, key=str)
    if unknown:
        hints, all_close = [], True
        for key in unknown:
            close = difflib.get_close_matches(str(key), sorted(names), n=1)
            hints.append(f"{key!r} (did you mean {close[0]!r}?)" if close else repr(key))
            all_close = all_close and bool(close)
        rest = "" if all_close else f"; allowed: {sorted(names)}"
        raise ValueError(f"unknown config keys: {', '.join(hints)}{rest}")


def _short(value) -> str:
    text = repr(value)
    return text if len(text) <= 80 else text[:77] + "..."


def placement_capacity(width: float, height: float, d: float) -> int:
    """At most how many points of a ``width x height`` rectangle are pairwise ``>= d`` apart:
    Oler's bound for a convex region of area ``A`` and perimeter ``P``,
    ``n <= 2 A / (sqrt(3) d^2) + P / (2 d) + 1`` (N. Oler, Can. Math. Bull. 4, 1961)."""
    a, per = width * height, 2.0 * (width + height)
    return int(math.floor(2.0 * a / (math.sqrt(3.0) * d * d) + per / (2.0 * d) + 1.0 + 1e-9))


def _pair(name: str, value, kind) -> tuple:
    """A tuple, list or 1-D array of two numbers (a dict or a set has no order: refused)."""
    if isinstance(value, np.ndarray) and value.ndim == 1:
        value = value.tolist()
    if not isinstance(value, (tuple, list)) or len(value) != 2:
        raise ValueError(f"{name} must be a pair (a tuple or list of 2 numbers), got {value!r}")
    a, b = value
    if kind is int:
        for v in (a, b):
            if isinstance(v, (bool, np.bool_)) or not isinstance(v, (int, np.integer)):
                raise ValueError(f"{name} must hold integers, got {value!r}")
        return (int(a), int(b))
    out = []
    for v in (a, b):
        if (isinstance(v, (bool, np.bool_))
                or not isinstance(v, (int, float, np.integer, np.floating))):
            raise ValueError(f"{name} must hold finite numbers, got {value!r}")
        try:
            v = float(v)
        except OverflowError:
            v = math.inf
        if not math.isfinite(v):
            raise ValueError(f"{name} must hold finite numbers, got {_short(value)}")
        out.append(v)
    return tuple(out)


def __getattr__(name: str):
    if name == "BELIEFS":  # the tuple the belief-kind registry replaced
        import warnings

        warnings.warn("config.BELIEFS is deprecated: use hazard_search_env.core.kinds.names()",
                      DeprecationWarning, stacklevel=2)
        return kinds.names()
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
