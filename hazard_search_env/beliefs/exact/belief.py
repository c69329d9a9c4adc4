"""The exact belief: target quadtree + target RFS, hazard grid + hazard RFS, measurement log.

:class:`ExactBelief` implements the :class:`~hazard_search_env.beliefs.protocol.Belief` protocol
with the
paper's filters (it is the yardstick any other belief is checked against; ``Estimator`` is its
older name).

The two filters are independent given the measurements (Theorem 1 of [12], Sec. III), so each is
updated on its own: the hazard RFS by every measurement's failure status with ``P(f_i | H)``
(eqs. 2, 10), the target RFS by the working robots' detections with ``P(z_i | f_i = 0, X)``
(eqs. 3, 9); a failed robot gives no target information.  A batch of measurements is applied as
one product of likelihoods, which equals applying them one by one in any order (eq. 11).  After
each batch the target grid adapts (Sec. V): merge first, then refine.

Every measurement has a unique key ``(robot, incarnation, step)``; a key is incorporated at most
once, whichever way it arrives (own reading, Alg. 1 exchange, failure notice).
"""

from __future__ import annotations

from collections import deque
from collections.abc import Iterable

import numpy as np

from hazard_search_env.beliefs.approximations import check_approximation, renamed_method
from hazard_search_env.beliefs.exact import information, rfs
from hazard_search_env.beliefs.exact.exact_sums import EpochPosterior
from hazard_search_env.beliefs.exact.quadtree import Quadtree, cells_to_refine
from hazard_search_env.beliefs.protocol import IncorporateResult
from hazard_search_env.core._validation import as_float_array
from hazard_search_env.core.config import HazardSearchConfig
from hazard_search_env.core.likelihood import BinaryModel
from hazard_search_env.core.pixels import PixelGrid
from hazard_search_env.core.world import Measurement, new_readings

__all__ = ["ExactBelief", "IncorporateResult", "ModelMemo"]


class ModelMemo:
    """Model evaluations shared by an env's beliefs: cell-average rows and batch likelihoods.

    A measurement's ``mu`` and ``alpha`` rows (eqs. 7-8) are needed by the reward, by the
    robot's own update and by every belief the measurement reaches, and robots within ``R_c``
    of each other receive the same batch in the same step.  Both depend only on the model, the
    grid's :attr:`Quadtree.structure` and the measurements, not on the belief, so beliefs that
    share a grid structure (always the hazard grid, usually the target tree) share them:

    * a row is remembered per ``(model, structure, point)``; :func:`models.cell_average` computes
      each row independently of the others, so a remembered row is the recomputed one bit for bit;
    * a batch likelihood is remembered per ``(filter, model, k_max, structure, measurement
      keys)`` (the :class:`~.likelihood.BinaryModel` holds its kernel and its leak), computed
      from the batch in key order, so any two beliefs given the same measurements, in any
      order, apply the same likelihood bit for bit (eq. 11's order independence, exactly).
      A measurement key ``(robot, incarnation, step)`` identifies the reading, so one memo may
      serve beliefs of different configs, never two different readings under one key.

    The oldest entries are dropped beyond ``max_rows`` and ``max_likelihoods`` (both >= 1);
    pickling drops them all.
    """

    def __init__(self, max_rows: int = 4096, max_likelihoods: int = 32) -> None:
        for name, v in (("max_rows", max_rows), ("max_likelihoods", max_likelihoods)):
            if isinstance(v, bool) or int(v) != v or v < 1:
                raise ValueError(f"{name} must be an integer >= 1, got {v!r}")
        self.max_rows = int(max_rows)
        self.max_likelihoods = int(max_likelihoods)
        self._clear()

    def _clear(self) -> None:
        self._grids: dict[tuple, dict[bytes, np.ndarray]] = {}  # (model, structure) -> rows
        self._order: deque = deque()  # (grid key, point key) in insertion order
        self._n_rows = 0
        self._likelihoods: dict[tuple, np.ndarray] = {}
        #: lookups that found a remembered likelihood, per filter ("targets", "hazards"), and
        #: those that computed one
        self.hits: dict[str, int] = {"targets": 0, "hazards": 0}
        self.misses: dict[str, int] = {"targets": 0, "hazards": 0}

    def cell_average(self, model: BinaryModel, q: np.ndarray, tree: Quadtree) -> np.ndarray:
        """``model.cell_average(q, tree.samples)``, ``(n, m)``, a fresh array."""
        grid_key = (model, tree.structure)
        rows = self._grids.get(grid_key)
        if rows is None:
            rows = self._grids[grid_key] = {}
        out = np.empty((q.shape[0], tree.n_leaves))
        missing = []
        for i, point in enumerate(q):
            row = rows.get(point.tobytes())
            if row is None:
                missing.append(i)
            else:
                out[i] = row
        if missing:
            new = model.cell_average(q[missing], tree.samples)
            new.flags.writeable = False
            out[missing] = new
            for i, row in zip(missing, new, strict=True):
                key = q[i].tobytes()
                if key not in rows:  # a point may repeat within q
                    rows[key] = row
                    self._order.append((grid_key, key))
                    self._n_rows += 1
            while self._n_rows > self.max_rows:
                old_grid, old_key = self._order.popleft()
                grid = self._grids[old_grid]
                del grid[old_key]
                if not grid:
                    del self._grids[old_grid]
                self._n_rows -= 1
        return out

    def likelihood(self, key: tuple, compute) -> np.ndarray:
        """The remembered ``compute()`` for ``key`` (computed on a miss), read-only.

        ``key[0]`` names the filter; :attr:`hits` and :attr:`misses` count per name.
        """
        lik = self._likelihoods.get(key)
        counts = self.misses if lik is None else self.hits
        counts[key[0]] = counts.get(key[0], 0) + 1
        if lik is None:
            lik = compute()
            if lik.base is not None:  # a view would keep the whole work buffer alive
                lik = lik.copy()
            lik.flags.writeable = False
            self._likelihoods[key] = lik
            if len(self._likelihoods) > self.max_likelihoods:
                del self._likelihoods[next(iter(self._likelihoods))]
        return lik

    def __len__(self) -> int:
        """Number of remembered rows."""
        return self._n_rows

    def __getstate__(self) -> dict:
        return {"max_rows": self.max_rows, "max_likelihoods": self.max_likelihoods}

    def __setstate__(self, state: dict) -> None:
        self.__dict__.update(state)
        self._clear()


class ExactBelief:
    """A robot's (or the base station's, or the team's) exact belief about targets and hazards.

    Implements :class:`~hazard_search_env.beliefs.protocol.Belief`.

    Parameters
    ----------
    config : HazardSearchConfig
        Grid, model and filter parameters.
    memo : ModelMemo, optional
        Where model rows and batch likelihoods are remembered; the env gives all its beliefs
        one, so each is computed once however many beliefs use it.  Default: a new one.

    Attributes
    ----------
    tree : Quadtree
        The adaptive target decomposition; its leaf order is the target label order.
    targets : rfs.RFSDistribution
        ``phi``, the distribution over sets of target cells (at most ``max_targets``).
        Assigning a new distribution is allowed (it changes :attr:`version`).
    hazard_grid : Quadtree
        The fixed hazard grid (``hazard_cells``); never adapted.
    hazards : rfs.RFSDistribution
        ``psi``, the distribution over sets of hazard cells (at most ``max_hazards``).
    log : list of Measurement
        Everything incorporated, in the order it arrived.

    Notes
    -----
    Summaries (occupancies, entropy, estimate, coarse maps) are cached under :attr:`version`,
    which every state change renews: incorporating, adapting, assigning ``targets`` or
    ``hazards``, or updating either distribution in place through its methods.
    """

    def __init__(self, config: HazardSearchConfig, memo: ModelMemo | None = None) -> None:
        c = config
        self.config = c
        self.tree = Quadtree(c.width, c.height, c.root_cells, c.min_leaf_size, c.max_leaves,
                             c.sample_spacing)
        hx, hy = c.hazard_cells
        self.hazard_grid = Quadtree(c.width, c.height, c.hazard_cells, min(c.hazard_cell_size),
                                    hx * hy, c.sample_spacing)
        self._targets = rfs.RFSDistribution.uniform_prior(self.tree.n_leaves, c.max_targets,
                                                          kind=c.prior)
        self._hazards = rfs.RFSDistribution.uniform_prior(self.hazard_grid.n_leaves,
                                                          c.max_hazards, kind=c.prior)
        self.log: list[Measurement] = []
        self.keys: set[tuple[int, int, int]] = set()
        self._detection = c.detection  # eq. 3 with mu (eq. 8)
        self._failure = c.failure  # eq. 2 with alpha (eq. 7)
        self._cache: dict[object, tuple[object, object]] = {}
        self._memo = ModelMemo() if memo is None else memo
        #: under ``batch_invariant``, each filter's current epoch (:mod:`.exact_sums`) and the
        #: version of the distribution it made (the epoch holds while they match)
        self._epochs: dict[str, tuple[EpochPosterior, object]] = {}

    # ---- state and version ------------------------------------------------------------------
    @property
    def targets(self) -> rfs.RFSDistribution:
        """``phi``, the target-set distribution over the leaves of :attr:`tree`."""
        return self._targets

    @targets.setter
    def targets(self, value: rfs.RFSDistribution) -> None:
        self._targets = _matching("targets", value, self.tree.n_leaves, self.config.max_targets)

    @property
    def hazards(self) -> rfs.RFSDistribution:
        """``psi``, the hazard-set distribution over the cells of :attr:`hazard_grid`."""
        return self._hazards

    @hazards.setter
    def hazards(self, value: rfs.RFSDistribution) -> None:
        self._hazards = _matching("hazards", value, self.hazard_grid.n_leaves,
                                  self.config.max_hazards)

    @property
    def version(self) -> tuple:
        """Changes whenever the state does (see the class notes); equal for a copy.

        The versions of the tree and of both distributions: each is renewed by every change of
        its object, and a newly assigned distribution brings a fresh one.
        """
        return (self.tree.version, self._targets.version, self._hazards.version)

    def _cached(self, name, fn):
        """``fn()``, remembered under ``name`` until the next change of :attr:`version`."""
        version = (self.tree.version, self._targets.version, self._hazards.version)  # inlined
        hit = self._cache.get(name)
        if hit is not None and hit[0] == version:
            return hit[1]
        value = fn()
        self._cache[name] = (version, value)
        return value

    # ---- cells ------------------------------------------------------------------------------
    @property
    def cells_key(self) -> tuple:
        """The tree's :attr:`Quadtree.structure`: equal keys, equal cells (and model rows)."""
        return self.tree.structure

    @property
    def target_bounds(self) -> np.ndarray:
        """``(m_T, 4)`` leaf bounds in label order (read-only)."""
        return self.tree.bounds

    @property
    def target_centers(self) -> np.ndarray:
        """``(m_T, 2)`` leaf centres."""
        return self.tree.centers

    @property
    def n_target_cells(self) -> int:
        """Number of target leaves."""
        return self.tree.n_leaves

    @property
    def hazard_bounds(self) -> np.ndarray:
        """``(m_H, 4)`` hazard cells in label order (read-only)."""
        return self.hazard_grid.bounds

    # ---- cell-averaged models on this belief's grids (eqs. 7-8) ---------------------------
    def mu(self, q) -> np.ndarray:
        """``mu (n, m_T)`` on the current target leaves (eq. 8)."""
        return self._memo.cell_average(self._detection, _points(q), self.tree)

    def alpha(self, q) -> np.ndarray:
        """``alpha (n, m_H)`` on the hazard grid (eq. 7)."""
        return self._memo.cell_average(self._failure, _points(q), self.hazard_grid)

    def mu_and_gradient(self, q) -> tuple[np.ndarray, np.ndarray]:
        """``mu (n, m_T)`` and ``dmu (n, m_T, 2)``."""
        return self._detection.cell_average_and_gradient(q, self.tree.samples)

    def alpha_and_gradient(self, q) -> tuple[np.ndarray, np.ndarray]:
        """``alpha (n, m_H)`` and ``dalpha (n, m_H, 2)``."""
        return self._failure.cell_average_and_gradient(q, self.hazard_grid.samples)

    # ---- information (eqs. 6, 15-22) ------------------------------------------------------
    def information(self, q) -> float:
        """``I[X; z]`` of one robot's reading at ``q (2,)`` under this belief (eqs. 6, 15).

        Failure is marginalized through the hazard belief, so risk lowers it.  This is the
        env's reward (:func:`information.distribution_reading_information` on the memo's rows).
        """
        q = np.asarray(q, dtype=np.float64).reshape(1, 2)
        return information.distribution_reading_information(
            self._targets, self._hazards, self.mu(q)[0], self.alpha(q)[0], self._detection,
            self._failure)

    def information_gradient(self, q, approximation: str | None = None, adjacency=None, *,
                             method=None) -> tuple[np.ndarray, float]:
        """Robot 0's MI gradient under ``method`` and ``I[X; z_0]`` at ``q[0]``.

        ``q (n, 2)`` holds the robot (row 0) and the robots it knows of, ``adjacency (n, n)``
        their communication graph (``None``: unlimited); ``approximation`` one of Sec. VI's
        (:mod:`~hazard_search_env.beliefs.approximations`; ``method`` is its deprecated name).
        The gradient is
        :func:`information.approximate_gradient` (eqs. 16-22, Alg. 2 for ``"ff"``) on the
        analytic model gradients; the information is :func:`information.single_robot_information`
        on the same rows (equal to :meth:`information` up to rounding).
        """
        approximation = check_approximation(renamed_method(
            approximation, method, "ExactBelief.information_gradient"))
        c = self.config
        mu, dmu = self.mu_and_gradient(q)
        alpha, dalpha = self.alpha_and_gradient(q)
        t, h = self._targets, self._hazards
        args = (t.sets, t.probs, h.sets, h.probs)
        g = information.approximate_gradient(approximation, 0, *args, mu, alpha, dmu, dalpha,
                                             adjacency=adjacency, p_fp=c.p_fp, p_f=c.p_f)
        here = information.single_robot_information(*args, mu[0], alpha[0], p_fp=c.p_fp,
                                                    p_f=c.p_f)
        return g, here

    # ---- filtering (eqs. 9-11) ------------------------------------------------------------
    def incorporate(self, measurements: Iterable[Measurement], adapt: bool = True
                    ) -> IncorporateResult:
        """Apply every not-yet-seen measurement in one batch, then adapt the grid.

        Order does not matter (eq. 11), not even in the last bit: the likelihood is computed
        from the batch in key order.  Duplicate keys (already incorporated, or repeated in the
        batch) are skipped.  How the readings are grouped into batches changes the posterior
        by rounding (about ``1e-13``) unless the config's ``batch_invariant`` is set: then each
        filter's posterior is a function of its epoch's prior and the set of readings, bit for
        bit (:mod:`.exact_sums`; an epoch ends when adaptation changes the cells, and the
        hazard grid never adapts).
        """
        new, batch, q, z, f = new_readings(measurements, self.keys)  # checked, nothing changed
        h0 = self.entropy()
        if not new:
            return IncorporateResult(0, h0, h0, h0, 0, 0)
        keys = tuple(m.key for m in batch)
        c = self.config
        working = ~f
        if c.batch_invariant:  # both posteriors are computed before either is kept
            hazards = self._epoch_update(
                "hazards", self._hazards, self._failure, c.max_hazards, self.hazard_grid,
                keys, self.alpha(q), f)
            targets = None
            if working.any():
                targets = self._epoch_update(
                    "targets", self._targets, self._detection, c.max_targets, self.tree,
                    [k for k, w in zip(keys, working, strict=True) if w], self.mu(q[working]),
                    z[working])
            self._hazards, self._epochs["hazards"] = hazards[0], (hazards[1], hazards[0].version)
            if targets is not None:
                self._targets = targets[0]
                self._epochs["targets"] = (targets[1], targets[0].version)
        else:
            self._batch_update(keys, q, z, f, working)
        self.keys.update(keys)  # the update is applied: the readings count as incorporated
        self.log.extend(new)
        h1 = self.entropy()
        splits = merges = 0
        if adapt:
            splits, merges = self.adapt()
        h2 = self.entropy()
        return IncorporateResult(len(new), h0, h1, h2, splits, merges)

    def _batch_update(self, keys, q, z, f, working) -> None:
        """The default update: one product of the batch's likelihoods per filter (eq. 11)."""
        c = self.config
        # the keys name everything the likelihoods depend on (the model holds its leak)
        lik_h = self._memo.likelihood(
            ("hazards", self._failure, c.max_hazards, self.hazard_grid.structure, keys),
            lambda: self._failure.joint_likelihood(self._hazards.sets, self.alpha(q), f))
        lik_t = None
        if working.any():
            lik_t = self._memo.likelihood(
                ("targets", self._detection, c.max_targets, self.tree.structure, keys),
                lambda: self._detection.joint_likelihood(self._targets.sets,
                                                         self.mu(q[working]), z[working]))
        before = self._hazards.copy()  # small (the hazard grid): all or nothing
        self._hazards.update(lik_h)
        if lik_t is not None:
            try:
                self._targets.update(lik_t)  # leaves the targets unchanged when it raises
            except ValueError:
                self._hazards = before
                raise

    def _epoch_update(self, name: str, dist: rfs.RFSDistribution, model, k_max: int,
                      grid: Quadtree, keys, probs, outcomes) -> rfs.RFSDistribution:
        """``batch_invariant``'s update: add each reading's own log-likelihood to the epoch's
        exact integer sums (:class:`.exact_sums.EpochPosterior`), a chunk of readings at a
        time, so a delivery of any size fits.  Returns the new distribution and its epoch
        (the caller keeps both).  An epoch lasts while the distribution is the one this
        method last returned; any other change (adaptation, an assignment, an in-place
        update) starts a new epoch from the distribution as it is."""
        epoch, made = self._epochs.get(name, (None, None))
        if epoch is None or made != dist.version:
            epoch = EpochPosterior(dist.probs)
        chunk = 2 * self.config.n_robots + 2  # rows held at once (the memory estimate's)
        for lo in range(0, len(keys), chunk):  # the sums are exact: chunking changes no bit
            ll = np.stack([self._memo.likelihood(  # one reading's row, shared by the beliefs
                (name, model, k_max, grid.structure, (key,), "log"),
                lambda i=i: model.joint_likelihood(dist.sets, probs[i:i + 1],
                                                   outcomes[i:i + 1], log=True))
                for i, key in enumerate(keys[lo:lo + chunk], start=lo)])
            epoch = epoch.add(ll)
        new = rfs.RFSDistribution._from_canonical(dist.n_cells, dist.max_size,
                                                  epoch.probabilities())
        return new, epoch

    # ---- grid adaptation (Sec. V-A, Fig. 3) -------------------------------------------------
    def adapt(self) -> tuple[int, int]:
        """Merge sibling quadruples all below ``tau_e``, then refine leaves above ``tau_o``.

        Refinement repeats until no splittable leaf exceeds ``tau_o``; the most occupied leaf
        goes first, so at the ``max_leaves`` cap the most occupied leaves are the ones refined.
        Returns the numbers of splits and merges.
        """
        c = self.config
        merges = 0
        while True:
            occ = self.target_occupancy()
            group = next((g for g in self.tree.sibling_groups() if np.all(occ[g] < c.tau_e)), None)
            if group is None:
                break
            self._targets = self._targets.merge_cells(group)  # the tree follows at once
            self.tree.merge(group)
            merges += 1
        splits = 0
        while True:
            occ = self.target_occupancy()
            label = next((int(j) for j in cells_to_refine(occ, c.tau_o)
                          if self.tree.can_split(int(j))), None)
            if label is None:
                break
            self._targets = self._targets.split_cell(
                label, 4, rule=c.refine_rule, multi_share=c.conserving_multi_share
            )
            self.tree.split(label)
            splits += 1
        return splits, merges

    # ---- summaries ----------------------------------------------------------------------------
    def target_occupancy(self) -> np.ndarray:
        """``phi(j in X)`` for every target leaf (eq. 14), cached (read-only)."""
        return self._cached("occ_t", lambda: _frozen(self._targets.occupancy()))

    def hazard_occupancy(self) -> np.ndarray:
        """``psi(k in H)`` for every hazard cell (eq. 14), cached (read-only)."""
        return self._cached("occ_h", lambda: _frozen(self._hazards.occupancy()))

    def entropy(self) -> float:
        """Entropy of the target-set distribution ``phi`` in nats."""
        return self._cached("entropy", lambda: float(self._targets.entropy()))

    def expected_targets(self) -> float:
        """``E|X|`` under ``phi``."""
        return self._cached("expected", lambda: float(self._targets.expected_cardinality()))

    def map_positions(self) -> np.ndarray:
        """The target-set estimate as the centres of its cells, ``(|X|, 2)``.

        The estimate is Mahler's marginal MAP (:meth:`rfs.RFSDistribution.marginal_map_set`):
        the most probable set of the most probable cardinality.
        """
        def compute():
            labels = np.asarray(self._targets.marginal_map_set(), dtype=np.intp)
            return _frozen(self.tree.centers[labels] if labels.size else np.zeros((0, 2)))
        return self._cached("map", compute)

    def coarse_maps(self, grid: PixelGrid) -> tuple[np.ndarray, np.ndarray]:
        """Expected targets and hazards per pixel of ``grid`` (cached; the linear maps from
        cells to pixels are kept by each grid while its structure stands)."""
        def compute():
            return (self.tree.spreader(grid)(self.target_occupancy()),
                    self.hazard_grid.spreader(grid)(self.hazard_occupancy()))
        return self._cached(("coarse", grid), compute)

    def pixel_maps(self, grid: PixelGrid) -> tuple[np.ndarray, np.ndarray]:
        """Expected targets and hazards per pixel of a passing ``grid`` (the separable overlaps
        of :meth:`PixelGrid.spread_many`; not cached)."""
        tgt, haz = grid.spread_many([self.target_bounds, self.hazard_bounds],
                                    [self.target_occupancy(), self.hazard_occupancy()])
        return tgt, haz

    # ---- copies and pickling ------------------------------------------------------------
    def copy(self) -> ExactBelief:
        """An exact, independent copy (arrays copied, immutable records shared)."""
        new = object.__new__(type(self))
        new.__dict__.update(self.__dict__)
        new.tree = self.tree.copy()
        new.hazard_grid = self.hazard_grid  # never mutated
        new._targets = self._targets.copy()
        new._hazards = self._hazards.copy()
        new.log = list(self.log)
        new.keys = set(self.keys)
        new._cache = dict(self._cache)  # same state, same version: cached values stay valid
        new._epochs = dict(self._epochs)  # epochs are immutable; the copy keeps the versions
        return new

    def __getstate__(self) -> dict:
        state = self.__dict__.copy()
        state["_cache"] = {}  # versions are process-local stamps
        # an epoch survives pickling when it still belongs to its distribution
        state["_epochs"] = {k: e for k, (e, made) in self._epochs.items()
                            if made == getattr(self, "_" + k).version}
        return state

    def __setstate__(self, state: dict) -> None:
        state.setdefault("_epochs", {})
        self.__dict__.update(state)
        # the distributions were unpickled with new versions: pair each epoch with its own
        self._epochs = {k: (e, getattr(self, "_" + k).version) for k, e in self._epochs.items()}


#: The exact belief's earlier name.

def __getattr__(name: str):
    if name == "Estimator":  # the older name of ExactBelief
        import warnings

        warnings.warn("Estimator is deprecated: use ExactBelief", DeprecationWarning,
                      stacklevel=2)
        return ExactBelief
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def _matching(name: str, dist, n_cells: int, max_size: int) -> rfs.RFSDistribution:
    """``dist`` if it is a distribution over this belief's cells, else a ``ValueError``."""
    if not isinstance(dist, rfs.RFSDistribution):
        raise ValueError(f"{name} must be an RFSDistribution, got {type(dist).__name__}")
    if (dist.n_cells, dist.max_size) != (n_cells, max_size):
        raise ValueError(f"{name} must have n_cells={n_cells} and max_size={max_size} (the "
                         f"belief's cells), got {dist.n_cells} and {dist.max_size}")
    return dist


def _points(q) -> np.ndarray:
    return as_float_array("q", q, ndim=2, last=2)


def _frozen(a: np.ndarray) -> np.ndarray:
    a = np.asarray(a)
    a.flags.writeable = False
    return a
