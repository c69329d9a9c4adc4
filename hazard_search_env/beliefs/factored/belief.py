"""The factored belief: independent Bernoulli cells on fixed fine grids (``belief="factored"``).

The exact filter (:class:`~hazard_search_env.beliefs.exact.belief.ExactBelief`) keeps a
distribution over
every set of at most ``k_max`` cells, ``C(m, k_max)`` numbers.  This belief keeps one number per
cell instead, ``p_j = P(j in X)`` on a regular target grid of side ``min_leaf_size`` and
``r_k = P(k in H)`` on the regular hazard grid ``hazard_cells``, and treats the cells as
independent: ``P(X) = prod_j p_j^{x_j} (1 - p_j)^{1 - x_j}``.  Its cost is linear in the cells
a reading can see (the window of :meth:`.grids.RegularGrid.local_average`) and independent of
the world's size, so it runs 100 m worlds with dozens of robots.

Updates (the binary readings of eqs. 2-3; ``b_j = 1 - mu_j``, ``c = 1 - p_fp`` for a target
reading, ``b_k = 1 - alpha_k``, ``c = 1 - p_f`` for a failure reading):

* **No event** (``z = 0`` of a working robot, or ``f = 0``): the likelihood
  ``c prod_j b_j^{x_j}`` is a product over cells, so the posterior is again a product and the
  update ``p_j' = p_j b_j / (1 - p_j (1 - b_j))`` is **exact**.  Several such readings multiply
  their ``b``: the result does not depend on their order or grouping.
* **Events** (``z = 1``, or ``f = 1``): the likelihood ``1 - c prod_j b_j^{x_j}`` couples the
  cells ("one of them did it").  The exact posterior is no longer a product; we keep its exact
  marginals (the mean-field / assumed-density projection, which minimizes
  ``KL(posterior || product)`` over product distributions).  For one event
  ``p_j' = p_j (1 - c b_j E_{-j}) / (1 - c E)``, ``E = prod_l (1 - p_l (1 - b_l))``,
  ``E_{-j} = E / (1 - p_j (1 - b_j))``; for ``g`` events at once the product of their
  likelihoods is expanded over the ``2^g`` subsets of the readings (:func:`_joint_events`),
  which keeps the exact marginals of the whole group.  What is lost is the correlation between
  cells *after* the group: a later reading that explains an event away cannot move the other
  cells of that event up again.
* **Failures**: a failed robot's target reading carries no information (as in the exact
  filter); its failure ``f = 1`` is an event of the hazard belief, ``f = 0`` a no-event.

A batch (one step's readings at one node) is applied as: all no-event readings (exact,
order-free), then the events jointly in groups of :data:`EVENT_GROUP` (6) in key order.  With
at most 6 events in a batch the result is the **exact marginals of the batch posterior**,
whatever the arrival order; more events are grouped by key, so the result still does not depend
on the arrival order.  Batching does matter: readings split over several batches are projected
after each one (measured against brute force in ``tests/test_factored.py``: marginals within
0.25 of the exact posterior's in a 5 m world where every footprint covers every cell, the worst
case for the projection; the same readings in one batch are exact).  A group whose signed sum
cancels (its probability below 1e-8 of its terms) is split in halves.

The prior is uniform: every target cell gets ``E|X| / m_T`` with ``E|X|`` the expected number
of targets of the exact belief's prior of the same config (``max_targets / 2`` for the
``"cardinality"`` prior), the hazards likewise.  ``max_targets``/``max_hazards`` bound the drawn
truth and the size of the reported estimate, not the belief.  The target grid replaces the
quadtree: ``root_cells``, ``max_leaves``, ``tau_o``, ``tau_e``, ``refine_rule`` and
``conserving_multi_share`` are ignored.

The estimate (:meth:`FactoredBelief.map_positions`): the cells that are local maxima of the
occupancy (over their 8 neighbours) and whose 3 x 3 window holds at least half a target, most
massive window first, farther apart than ``target_min_separation``, at most ``max_targets``;
each is placed at its window's occupancy-weighted centroid.  (The exact belief's marginal MAP
set has no counterpart here: a target's mass spreads over neighbouring cells.)
"""

from __future__ import annotations

import math
from collections import OrderedDict
from collections.abc import Iterable, Sequence

import numpy as np

from hazard_search_env.beliefs.approximations import (
    approximation_robots,
    cap_nearest,
    check_approximation,
    combine,
    renamed_method,
)
from hazard_search_env.beliefs.factored import information as factored_mi
from hazard_search_env.beliefs.factored.terms import FactoredTerms
from hazard_search_env.beliefs.protocol import IncorporateResult
from hazard_search_env.core._stamps import new_stamp
from hazard_search_env.core._validation import as_float_array
from hazard_search_env.core.config import HazardSearchConfig
from hazard_search_env.core.grids import LocalRows, RegularGrid
from hazard_search_env.core.models import TruncatedGaussian
from hazard_search_env.core.numerics import binary_entropy
from hazard_search_env.core.pixels import PixelGrid
from hazard_search_env.core.world import Measurement, new_readings

__all__ = ["FactoredBelief", "RowMemo", "reading_informations", "prior_mean"]


def prior_mean(k_max: int, m: int, kind: str) -> float:
    """``E|X|`` of the exact belief's prior over ``m`` cells with at most ``k_max`` members:
    ``k_max / 2`` for ``"cardinality"`` (uniform cardinality), the mean size of a uniformly
    drawn set for ``"sets"``."""
    k = min(k_max, m)
    if kind == "cardinality":
        return k / 2.0
    counts = [math.comb(m, j) for j in range(k + 1)]
    return float(sum(j * c for j, c in enumerate(counts)) / sum(counts))


#: Largest clique whose information the factored belief computes (see information_gradient).
MAX_CLIQUE = 6

#: Larger queries (a planner's lattice) bypass the memo instead of flushing it.
MEMO_BATCH = 256


class RowMemo:
    """Local model rows shared by beliefs on the same grid, keyed by ``(grid, model, q)``.

    The env gives all its factored beliefs one memo, so the rows of a reading that reaches
    several robots (through Alg. 1) are computed once.  Bounded (oldest rows dropped first).
    """

    def __init__(self, max_rows: int = 4096) -> None:
        self.max_rows = int(max_rows)
        self._rows: OrderedDict = OrderedDict()

    def rows(self, grid: RegularGrid, model: TruncatedGaussian, q: np.ndarray,
             gradient: bool = False) -> LocalRows:
        """:meth:`RegularGrid.local_average` of ``model`` at the points ``q (n, 2)``; each
        point's row is remembered on its own (a reading's position recurs at every belief that
        hears it)."""
        q = np.ascontiguousarray(q, dtype=np.float64).reshape(-1, 2)
        if gradient or len(q) > MEMO_BATCH:  # the controller's rows, a planner's lattice:
            return grid.local_average(model, q, gradient=gradient)  # not remembered
        base = (grid.key, model)
        keys = [(base, row.tobytes()) for row in q]
        found = [self._rows.get(k) for k in keys]
        missing = [i for i, f in enumerate(found) if f is None]
        if missing:
            fresh = grid.local_average(model, q[missing])
            for j, i in enumerate(missing):
                found[i] = (fresh.cells[j], fresh.values[j])
                self._rows[keys[i]] = found[i]
            while len(self._rows) > self.max_rows:
                self._rows.popitem(last=False)
        if len(q) == 1:
            c, v = found[0]
            return LocalRows(c[None], v[None], None)
        return LocalRows(np.stack([f[0] for f in found]), np.stack([f[1] for f in found]),
                         None)

    def __getstate__(self) -> dict:
        return {"max_rows": self.max_rows, "_rows": OrderedDict()}


class FactoredBelief:
    """Independent Bernoulli target and hazard cells (see the module docstring).

    Implements :class:`~hazard_search_env.beliefs.protocol.Belief`.

    Parameters
    ----------
    config : HazardSearchConfig
        World, model and grid parameters (``min_leaf_size`` is the target cells' side,
        ``hazard_cells`` the hazard grid).
    memo : RowMemo, optional
        Shared model rows (the env gives all its beliefs one).

    Attributes
    ----------
    target_grid, hazard_grid : RegularGrid
    log : list of Measurement
        Everything incorporated, in arrival order.
    """

    def __init__(self, config: HazardSearchConfig, memo: RowMemo | None = None) -> None:
        c = config
        self.config = c
        self.target_grid = RegularGrid.with_side(c.width, c.height, c.min_leaf_size,
                                                 c.sample_spacing)
        self.hazard_grid = RegularGrid(c.width, c.height, c.hazard_cells, c.sample_spacing)
        m_t, m_h = self.target_grid.n_cells, self.hazard_grid.n_cells
        self._p = np.full(m_t, prior_mean(c.max_targets, m_t, c.prior) / m_t)
        self._hp = binary_entropy(self._p, floor=1e-300)  # per-cell entropy, kept up to date
        self._r = np.full(m_h, prior_mean(c.max_hazards, m_h, c.prior) / m_h)
        self.log: list[Measurement] = []
        self.keys: set[tuple[int, int, int]] = set()
        self._sensor = c.sensor_model
        self._hazard = c.failure_model
        self._memo = RowMemo() if memo is None else memo
        self._version = new_stamp()
        self._cache: dict[object, tuple[object, object]] = {}

    # ---- state ------------------------------------------------------------------------------
    @property
    def version(self) -> object:
        """Renewed by every change of the occupancies."""
        return self._version

    def _changed(self) -> None:
        self._version = new_stamp()

    def _cached(self, name, fn):
        hit = self._cache.get(name)
        if hit is not None and hit[0] == self._version:
            return hit[1]
        value = fn()
        self._cache[name] = (self._version, value)
        return value

    @property
    def p(self) -> np.ndarray:
        """``P(j in X)`` per target cell (read-only view)."""
        return _frozen(self._p)

    @property
    def r(self) -> np.ndarray:
        """``P(k in H)`` per hazard cell (read-only view)."""
        return _frozen(self._r)

    def set_occupancy(self, p=None, r=None) -> None:
        """Replace the target and/or hazard occupancies (values in ``[0, 1]``)."""
        for name, value, size in (("p", p, self.target_grid.n_cells),
                                  ("r", r, self.hazard_grid.n_cells)):
            if value is None:
                continue
            v = np.array(value, dtype=np.float64)
            if v.shape != (size,):
                raise ValueError(f"{name} must have shape ({size},), got {v.shape}")
            if not np.all((v >= 0.0) & (v <= 1.0)):
                raise ValueError(f"{name} must lie in [0, 1]")
            setattr(self, "_" + name, v)
        self._hp = binary_entropy(self._p, floor=1e-300)
        self._changed()

    # ---- cells ------------------------------------------------------------------------------
    @property
    def cells_key(self) -> tuple:
        return (self.target_grid.key, self.hazard_grid.key)

    @property
    def target_bounds(self) -> np.ndarray:
        return self.target_grid.bounds

    @property
    def target_centers(self) -> np.ndarray:
        return self.target_grid.centers

    @property
    def n_target_cells(self) -> int:
        return self.target_grid.n_cells

    @property
    def hazard_bounds(self) -> np.ndarray:
        return self.hazard_grid.bounds

    # ---- models on the grids (eqs. 7-8) ----------------------------------------------------
    def target_rows(self, q, gradient: bool = False) -> LocalRows:
        """``mu`` (eq. 8) of robots at ``q (n, 2)`` on their windows of the target grid."""
        return self._memo.rows(self.target_grid, self._sensor, _points(q), gradient)

    def hazard_rows(self, q, gradient: bool = False) -> LocalRows:
        """``alpha`` (eq. 7) of robots at ``q (n, 2)`` on their windows of the hazard grid."""
        return self._memo.rows(self.hazard_grid, self._hazard, _points(q), gradient)

    def mu(self, q) -> np.ndarray:
        return self.target_rows(q).dense(self.target_grid.n_cells)

    def alpha(self, q) -> np.ndarray:
        return self.hazard_rows(q).dense(self.hazard_grid.n_cells)

    def mu_and_gradient(self, q) -> tuple[np.ndarray, np.ndarray]:
        rows = self.target_rows(q, gradient=True)
        m = self.target_grid.n_cells
        return rows.dense(m), rows.dense_gradients(m)

    def alpha_and_gradient(self, q) -> tuple[np.ndarray, np.ndarray]:
        rows = self.hazard_rows(q, gradient=True)
        m = self.hazard_grid.n_cells
        return rows.dense(m), rows.dense_gradients(m)

    # ---- filtering ------------------------------------------------------------------------
    def incorporate(self, measurements: Iterable[Measurement], adapt: bool = True
                    ) -> IncorporateResult:
        """Apply every not-yet-seen measurement as one batch (see the module docstring).

        No-event readings first (exact, order-free), then the events jointly, in groups of
        :data:`EVENT_GROUP` in key order; duplicates (seen before, or repeated in the batch)
        are skipped.  ``adapt`` is accepted for the protocol; the grids are fixed.
        """
        new, batch, q, z, f = new_readings(measurements, self.keys)  # checked, nothing changed
        h0 = self.entropy()
        if not new:
            return IncorporateResult(0, h0, h0, h0, 0, 0)
        c = self.config
        r, _ = _binary_update(self._r, self.hazard_rows(q), f, c.p_f)  # new arrays: all or
        working = ~f  # nothing is kept until both are computed
        p, hp = self._p, self._hp
        if working.any():
            p, touched = _binary_update(self._p, self.target_rows(q[working]), z[working],
                                        c.p_fp)
            hp = hp.copy()
            hp[touched] = binary_entropy(p[touched], floor=1e-300)
        self._r, self._p, self._hp = r, p, hp
        self.keys.update(m.key for m in new)
        self.log.extend(new)
        self._changed()
        h1 = self.entropy()
        return IncorporateResult(len(new), h0, h1, h1, 0, 0)

    # ---- summaries ------------------------------------------------------------------------
    def target_occupancy(self) -> np.ndarray:
        return self.p

    def hazard_occupancy(self) -> np.ndarray:
        return self.r

    def expected_targets(self) -> float:
        return self._cached("expected", lambda: float(self._p.sum()))

    def entropy(self) -> float:
        """``sum_j h(p_j)`` in nats: the entropy of the product distribution."""
        return self._cached("entropy", lambda: float(self._hp.sum()))

    def map_positions(self) -> np.ndarray:
        """Local occupancy maxima holding half a target (module docstring), ``(k, 2)``."""
        return self._cached("map", self._peaks)

    def _peaks(self) -> np.ndarray:
        c = self.config
        nx, ny = self.target_grid.shape
        # a window of 9 cells holding half a target has a cell of at least 1/18: only those
        # (few) cells can be peaks, so only their windows are looked at
        cand = np.flatnonzero(self._p >= 0.5 / 9)
        if cand.size == 0:
            return _frozen(np.zeros((0, 2)))
        pad = np.pad(self._p.reshape(nx, ny), 1)
        ix, iy = np.divmod(cand, ny)
        offs = np.array([-1, 0, 1])
        wx = ix[:, None, None] + 1 + offs[None, :, None]  # (k, 3, 1) rows of each window
        wy = iy[:, None, None] + 1 + offs[None, None, :]
        win = pad[wx, wy]  # (k, 3, 3), the centre at [1, 1]
        mass = win.sum(axis=(1, 2))
        peak = (mass >= 0.5) & (win[:, 1, 1] >= win.reshape(len(cand), 9).max(axis=1))
        if not peak.any():
            return _frozen(np.zeros((0, 2)))
        sx, sy = self.target_grid.cell_size
        wxs = (ix[:, None] + offs[None, :] + 0.5) * sx  # window cell centres (k, 3)
        wys = (iy[:, None] + offs[None, :] + 0.5) * sy
        pos = np.column_stack([(win.sum(axis=2) * wxs).sum(axis=1),
                               (win.sum(axis=1) * wys).sum(axis=1)]) / mass[:, None]
        idx = np.flatnonzero(peak)
        order = idx[np.lexsort((cand[idx], -mass[idx]))]  # most massive first, then label
        chosen: list[np.ndarray] = []
        sep2 = c.target_min_separation ** 2
        for k in order:
            if len(chosen) >= c.max_targets:
                break
            if all(((pos[k] - o) ** 2).sum() >= sep2 for o in chosen):
                chosen.append(pos[k])
        return _frozen(np.array(chosen).reshape(-1, 2))

    def coarse_maps(self, grid: PixelGrid) -> tuple[np.ndarray, np.ndarray]:
        return self._cached(("coarse", grid), lambda: self.pixel_maps(grid))

    def pixel_maps(self, grid: PixelGrid) -> tuple[np.ndarray, np.ndarray]:
        """Expected targets and hazards per pixel of ``grid`` (separable overlaps: the cells
        and the pixels are both regular, so no ``(pixels, cells)`` matrix is formed)."""
        return (_spread_regular(self.target_grid, self._p, grid),
                _spread_regular(self.hazard_grid, self._r, grid))

    # ---- information (eqs. 6, 15-22) ----------------------------------------------------------
    def information(self, q) -> float:
        """``I[X; z]`` of one robot's reading at ``q (2,)``, failure marginalized (eq. 6)."""
        return float(reading_informations([self], np.asarray(q, dtype=np.float64)
                                          .reshape(1, 2))[0])

    def information_gradient(self, q, approximation: str | None = None, adjacency=None, *,
                             max_clique_robots: int | None = MAX_CLIQUE, method=None
                             ) -> tuple[np.ndarray, float]:
        """Robot 0's MI gradient under ``approximation`` and ``I[X; z_0]`` (the rules of
        :mod:`~hazard_search_env.beliefs.approximations`; ``method`` is its deprecated name).

        The clique's ``I[X; Z_C]`` comes from :mod:`.information`: exact (to about 1e-10) when
        every group of robots linked by shared hazard cells has at most
        :data:`.information.TC_MAX_ROBOTS` (2) members (the shared hazard's correlation
        ``TC[Z | X]`` by :mod:`.tc`); a larger group's ``TC >= 0`` is omitted and the gradient
        is that of a lower bound of ``I`` (see :mod:`.tc_bound`).  ``"sn"`` and ``"pw"`` are
        exact.  A clique of more than ``max_clique_robots`` robots (default
        :data:`MAX_CLIQUE` = 6; ``H[Z]`` costs ``4^n``) keeps robot 0 and its nearest members
        (:func:`~hazard_search_env.beliefs.approximations.cap_nearest`), a deviation from
        Alg. 2 that never happens with the paper's 4 robots.
        """
        approximation = check_approximation(renamed_method(
            approximation, method, "FactoredBelief.information_gradient"))
        c = self.config
        q = _points(q)
        t_rows = self.target_rows(q, gradient=True)
        h_rows = self.hazard_rows(q, gradient=True)
        tc, mu, dmu = _union(t_rows)
        hc, al, dal = _union(h_rows)
        robots = approximation_robots(approximation, 0, mu > 0.0, adjacency)
        if approximation != "pw":
            robots = np.sort(cap_nearest(q, robots, 0, max_clique_robots))
        terms = FactoredTerms(self._p[tc], self._r[hc], mu, al, dmu, dal, robots,
                              p_fp=c.p_fp, p_f=c.p_f)
        g = combine(approximation, robots, 0, terms)
        return g, terms.here(0)

    # ---- state ----------------------------------------------------------------------------
    def copy(self) -> FactoredBelief:
        new = object.__new__(type(self))
        new.__dict__.update(self.__dict__)
        new._p = self._p.copy()
        new._r = self._r.copy()
        new._hp = self._hp  # replaced, never modified in place
        new.log = list(self.log)
        new.keys = set(self.keys)
        new._cache = dict(self._cache)
        return new

    def __getstate__(self) -> dict:
        state = self.__dict__.copy()
        state["_cache"] = {}
        return state


def reading_informations(beliefs: Sequence[FactoredBelief], q: np.ndarray) -> np.ndarray:
    """``I[X; z_i]`` of robot ``i`` at ``q[i]`` under ``beliefs[i]``, for all robots at once
    (the env's reward): one vectorized call of :func:`.factored_mi.reading_information`."""
    q = _points(q)
    if not beliefs:
        return np.zeros(0)
    b0 = beliefs[0]
    c = b0.config
    t_cells, t_vals = _compact(b0.target_rows(q))
    h_cells, h_vals = _compact(b0.hazard_rows(q))
    p = np.stack([b._p[t_cells[i]] for i, b in enumerate(beliefs)])
    r = np.stack([b._r[h_cells[i]] for i, b in enumerate(beliefs)])
    return factored_mi.reading_information(p, r, t_vals, h_vals, p_fp=c.p_fp, p_f=c.p_f)


def _compact(rows: LocalRows) -> tuple[np.ndarray, np.ndarray]:
    """Each row's cells with a nonzero value first, cut to the longest such row: labels
    ``(n, k)`` (0 where padded) and values ``(n, k)`` (0 where padded, which changes nothing
    in the information)."""
    nz = rows.values > 0.0
    k = max(int(nz.sum(axis=1).max()), 1)
    order = np.argsort(~nz, axis=1, kind="stable")[:, :k]
    vals = np.take_along_axis(rows.values, order, axis=1)
    cells = np.take_along_axis(rows.cells, order, axis=1)
    keep = np.take_along_axis(nz, order, axis=1)
    return np.where(keep, cells, 0), np.where(keep, vals, 0.0)


# ---- helpers ------------------------------------------------------------------------------
def _binary_update(prob: np.ndarray, rows: LocalRows, events: np.ndarray, leak: float
                   ) -> tuple[np.ndarray, np.ndarray]:
    """The batch update of the module docstring on one occupancy vector: the new vector and
    the cells it may have changed."""
    out = prob.copy()
    changed = [np.zeros(0, dtype=np.intp)]
    cells, v = rows.cells, rows.values
    quiet = ~events
    if quiet.any():
        # the product over the no-event readings of (1 - v) per cell: exact, order-free
        qc, qv = cells[quiet], v[quiet]
        ok = (qc >= 0) & (qv > 0.0)
        touched, inverse = np.unique(qc[ok], return_inverse=True)
        logb = np.zeros(len(touched))
        np.add.at(logb, inverse, np.log1p(-qv[ok]))
        b = np.exp(logb)
        pj = out[touched]
        out[touched] = pj * b / (1.0 - pj + pj * b)
        changed.append(touched)
    ev = np.flatnonzero(events)  # in key order
    for lo in range(0, len(ev), EVENT_GROUP):
        _joint_events(out, cells[ev[lo:lo + EVENT_GROUP]], v[ev[lo:lo + EVENT_GROUP]],
                      1.0 - leak, changed)
    return out, np.unique(np.concatenate(changed))


#: Events projected jointly (exact marginals of the group; ``2^g`` terms).
EVENT_GROUP = 6


def _joint_events(out: np.ndarray, cells: np.ndarray, v: np.ndarray, c: float,
                  changed: list) -> None:
    """Replace ``out`` on the cells of ``g`` event readings by the exact marginals of
    ``prod_j Bern(out_j) x prod_i (1 - c prod_j (1 - v_ij)^{x_j})``, in place.

    Expanding the product of events over subsets ``S`` of the readings,
    ``prod_i (1 - c a_i) = sum_S (-c)^{|S|} prod_{i in S} a_i``, makes every term a product
    over cells, so ``Z = sum_S (-c)^{|S|} E_S`` with ``E_S = prod_j (1 - p_j (1 - B_Sj))``,
    ``B_Sj = prod_{i in S} (1 - v_ij)``, and
    ``p_j' = p_j sum_S (-c)^{|S|} E_S B_Sj / (1 - p_j (1 - B_Sj)) / Z``.
    The signed sum loses digits when ``Z`` is far below its terms; then the group is split in
    halves (each half exact, the two projected one after the other).
    """
    ok = (cells >= 0) & (v > 0.0)
    labels = np.unique(cells[ok])
    if labels.size == 0:
        return
    g = cells.shape[0]
    logb = np.zeros((g, labels.size))
    for i in range(g):
        pos = np.searchsorted(labels, cells[i][ok[i]])
        logb[i, pos] = np.log1p(-v[i][ok[i]])
    subsets = _SUBSETS[g]  # (2^g, g) 0/1
    log_big_b = subsets @ logb  # (2^g, U)
    pj = out[labels]
    big_b = np.exp(log_big_b)
    t = np.log1p(-pj * (1.0 - big_b))  # log(1 - p_j (1 - B_Sj))
    coef = _SIGNS[g] * c ** _SIZES[g] * np.exp(t.sum(axis=1))
    z = coef.sum()
    if g > 1 and z < 1e-8 * np.abs(coef).sum():
        half = g // 2
        _joint_events(out, cells[:half], v[:half], c, changed)
        _joint_events(out, cells[half:], v[half:], c, changed)
        return
    num = coef @ np.exp(log_big_b - t)
    out[labels] = np.clip(pj * num / z, 0.0, 1.0)
    changed.append(labels)


_SUBSETS = {g: np.array([[(s >> i) & 1 for i in range(g)] for s in range(1 << g)],
                        dtype=np.float64) for g in range(1, EVENT_GROUP + 1)}
_SIZES = {g: s.sum(axis=1) for g, s in _SUBSETS.items()}
_SIGNS = {g: (-1.0) ** k for g, k in _SIZES.items()}


def _union(rows: LocalRows) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The robots' rows on the union of their windows: labels ``(U,)``, values ``(n, U)``,
    gradients ``(n, U, 2)`` (only cells with a nonzero value in some row are kept)."""
    cells = rows.cells
    nz = (cells >= 0) & (rows.values > 0.0)
    labels = np.unique(cells[nz])
    n = cells.shape[0]
    vals = np.zeros((n, len(labels)))
    grads = np.zeros((n, len(labels), 2))
    for i in range(n):
        sel = nz[i]
        pos = np.searchsorted(labels, cells[i][sel])
        vals[i, pos] = rows.values[i][sel]
        if rows.gradients is not None:
            grads[i, pos] = rows.gradients[i][sel]
    return labels, vals, grads


def _spread_regular(cells: RegularGrid, occ: np.ndarray, grid: PixelGrid) -> np.ndarray:
    """Expected count per pixel of ``grid`` from occupancies on a regular grid (uniform over
    each cell), through the column and row overlaps of the cells the grid covers."""
    key = (cells.key, grid)
    hit = _OVERLAPS.get(key)
    if hit is None:
        gx0, gx1, gy0, gy1 = grid.edges
        sx, sy = cells.cell_size
        nx, ny = cells.shape
        hit = (_axis_overlaps(gx0, gx1, sx, nx), _axis_overlaps(gy0, gy1, sy, ny))
        if grid.origin == (0.0, 0.0):  # a grid over the world (the observation's global one)
            if len(_OVERLAPS) > 64:
                _OVERLAPS.clear()
            _OVERLAPS[key] = hit
    ax, ay = hit
    nx, ny = cells.shape
    if ax is None or ay is None:
        return np.zeros(grid.shape[0] * grid.shape[1])
    (i0, ox), (j0, oy) = ax, ay
    w = occ.reshape(nx, ny)[i0:i0 + ox.shape[1], j0:j0 + oy.shape[1]] / cells.area
    return (ox @ w @ oy.T).ravel()


_OVERLAPS: dict = {}  # overlaps of grids over the whole world, which stay


def _axis_overlaps(e0: np.ndarray, e1: np.ndarray, side: float, n: int):
    """First cell and ``(pixels, cells)`` overlap lengths of pixel edges ``e0, e1`` with the
    cells ``[k side, (k + 1) side)``, ``k < n``, that they touch; ``None`` if none."""
    lo = max(0, int(np.floor(e0.min() / side)))
    hi = min(n, int(np.ceil(e1.max() / side)))
    if hi <= lo:
        return None
    c0 = np.arange(lo, hi) * side
    ov = np.clip(np.minimum(e1[:, None], c0[None] + side) - np.maximum(e0[:, None], c0[None]),
                 0.0, None)
    return lo, ov


def _points(q) -> np.ndarray:
    return as_float_array("q", q, ndim=2, last=2)


def _frozen(a: np.ndarray) -> np.ndarray:
    v = a.view()
    v.flags.writeable = False
    return v
