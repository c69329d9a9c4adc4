"""The mutual-information engine: ``I[V, Z]`` of a clique and its analytic gradient (Sec. IV).

Model (eqs. 2, 3, 6).  For robots ``i = 1..n`` of a clique, a target set ``V`` and a hazard set
``W`` (both already projected onto the clique's footprint),

.. math::

    a_i(V) = \\prod_{j \\in V} (1 - \\mu_{ij}), \\qquad
    b_i(W) = \\prod_{k \\in W} (1 - \\alpha_{ik}),

    P(z_i = 0 \\mid f_i = 0, V) = (1 - p_{fp})\\, a_i(V), \\qquad
    P(f_i = 0 \\mid W) = (1 - p_f)\\, b_i(W),

the noisy-OR models of :class:`~hazard_search_env.core.likelihood.BinaryModel` (``quiet`` gives
these
two, ``event`` their complements), and a failed robot reads ``z_i = 0``
(``P(z_i = 1 | f_i = 1) = 0``).  Eq. (6) then factorizes over
robots, and the hazards enter only through the probabilities of the ``2^n`` failure patterns
``F``:

.. math::

    P(Z, V) = \\varphi(V) \\sum_F P(F) \\prod_i P(z_i \\mid f_i, V), \\qquad
    P(F) = \\sum_W \\psi(W) \\prod_i P(f_i \\mid W).

So ``W`` never enters the big ``2^n x |V|`` tensor.  ``P(Z | V)`` is built by ``n`` sweeps that
each turn one robot's failure axis ``f_i`` into its measurement axis ``z_i``; the mutual
information (eq. 15, with ``X`` replaced by ``V`` as eq. 18 allows)

.. math::

    I[\\mathcal V, \\mathcal Z] = \\sum_{Z, V} P(Z, V) \\log \\frac{P(Z \\mid V)}{P(Z)}

is one contraction of that tensor, and its gradient (eqs. 16, 21) is one backward sweep over the
same intermediates (reverse-mode chain rule through ``a_i(V)``, ``P(F)`` and ``b_i(W)``), then
the product rule through ``a_i`` and ``b_i`` (leave-one-out products, no division by
``1 - mu``).  Eq. (16) drops the term ``sum_{Z,X} P(X, Z) d/dq log(P(X, Z) / (P(X) P(Z)))``,
which is ``sum dP(X, Z) - sum dP(Z) = 0`` because both distributions sum to one for every ``q``.

Eq. (22) read correctly: the per-robot derivative is

.. math::

    \\frac{\\partial P(z_i = 0 \\mid V, W)}{\\partial q_i}
      = -P(f_i = 0 \\mid W) P(z_i = 0 \\mid f_i = 0, V) \\sum_{j \\in V}
            \\frac{\\partial_{q_i} \\mu_{ij}}{1 - \\mu_{ij}}
        + P(f_i = 0 \\mid W) P(z_i = 1 \\mid f_i = 0, V) \\sum_{k \\in W}
            \\frac{\\partial_{q_i} \\alpha_{ik}}{1 - \\alpha_{ik}},

with the *working-sensor* likelihoods of eq. (3) on the right, not the eq. (6) marginals.  The
code never forms it: the same quantity comes out of the backward sweep in product-rule form.

All functions take plain arrays: sets are ``(S, k)`` integer arrays of cell labels padded with
``-1``, probabilities ``(S,)``; ``mu (n, m_T)``, ``alpha (n, m_H)`` and their gradients with
respect to each robot's own position, ``dmu (n, m_T, 2)`` and ``dalpha (n, m_H, 2)``.  The
distributions may be whole-world ones: every function projects them onto the labels where some
robot's ``mu`` (resp. ``alpha``) is nonzero (Theorem 1, eq. 13,
:mod:`~hazard_search_env.beliefs.exact.footprint`)
before doing any work.  Alg. 2 and the approximations of Sec. VI, built on this engine, are in
:mod:`~hazard_search_env.beliefs.exact.cliques`.

References
----------
P. Dames, M. Schwager, V. Kumar, D. Rus, "A Decentralized Control Policy for Adaptive Information
Gathering in Hazardous Environments", IEEE CDC 2012, eqs. (2)-(6), (15)-(22).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from hazard_search_env.beliefs.exact.footprint import (
    ProjectedSets,
    check_probs,
    check_sets,
    project_sets,
    reproject,
)
from hazard_search_env.core._validation import as_float_array, check_probability_array, check_scalar
from hazard_search_env.core.likelihood import BinaryModel, leak_model
from hazard_search_env.core.numerics import binary_entropy, log_or_zero
from hazard_search_env.core.sets import canonical_entry, project_entry

if TYPE_CHECKING:
    from hazard_search_env.beliefs.exact.rfs import RFSDistribution

__all__ = [
    "mutual_information",
    "mutual_information_gradient",
    "mutual_information_and_gradient",
    "measurement_information",
    "measurement_information_and_gradient",
    "single_robot_information",
    "reading_information",
    "distribution_reading_information",
]

_MAX_ROBOTS = 20  # 2^n joint measurements are enumerated exactly
_CHUNK_ELEMENTS = 1 << 22  # elements per working tensor before V is processed in chunks


# ----------------------------------------------------------------------------------------------
# the problem of one clique
# ----------------------------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class _Problem:
    """Validated, projected inputs of one clique, with its two measurement models (eqs. 2, 3)."""

    targets: ProjectedSets
    hazards: ProjectedSets
    mu: np.ndarray  # (n, L_T) columns of the target footprint
    alpha: np.ndarray  # (n, L_H)
    dmu: np.ndarray | None  # (n, L_T, 2)
    dalpha: np.ndarray | None  # (n, L_H, 2)
    detection: BinaryModel  # leak p_fp: P(z_i = 0 | f_i = 0, V) = (1 - p_fp) a_i(V), eq. (3)
    failure: BinaryModel  # leak p_f: P(f_i = 0 | W) = (1 - p_f) b_i(W), eq. (2)

    @property
    def n(self) -> int:
        return self.mu.shape[0]


def check_clique_inputs(
    target_sets, target_probs, hazard_sets, hazard_probs, mu, alpha, dmu, dalpha, p_fp, p_f
):
    """Validate the array API's arguments (``target_sets, target_probs, hazard_sets,
    hazard_probs, mu, alpha, dmu, dalpha, p_fp, p_f``); return them checked (gradients may be
    ``None``)."""
    mu = as_float_array("mu", mu, ndim=2)
    alpha = as_float_array("alpha", alpha, ndim=2)
    check_probability_array("mu", mu)
    check_probability_array("alpha", alpha)
    n = mu.shape[0]
    if alpha.shape[0] != n:
        raise ValueError(f"alpha must have one row per robot ({n}), got shape {alpha.shape}")
    if n > _MAX_ROBOTS:
        raise ValueError(f"at most {_MAX_ROBOTS} robots per clique (2^n patterns), got {n}")
    if dmu is not None:
        dmu = as_float_array("dmu", dmu, ndim=3)
        if dmu.shape != (*mu.shape, 2):
            raise ValueError(f"dmu must have shape {(*mu.shape, 2)}, got {dmu.shape}")
    if dalpha is not None:
        dalpha = as_float_array("dalpha", dalpha, ndim=3)
        if dalpha.shape != (*alpha.shape, 2):
            raise ValueError(f"dalpha must have shape {(*alpha.shape, 2)}, got {dalpha.shape}")
    t_sets = check_sets("target_sets", target_sets, mu.shape[1])
    h_sets = check_sets("hazard_sets", hazard_sets, alpha.shape[1])
    t_probs = check_probs("target_probs", target_probs, t_sets.shape[0])
    h_probs = check_probs("hazard_probs", hazard_probs, h_sets.shape[0])
    p_fp = check_scalar("p_fp", p_fp, low=0.0, high=1.0)
    p_f = check_scalar("p_f", p_f, low=0.0, high=1.0)
    return t_sets, t_probs, h_sets, h_probs, mu, alpha, dmu, dalpha, p_fp, p_f


def _build(t_sets, t_probs, h_sets, h_probs, mu, alpha, dmu, dalpha, p_fp, p_f) -> _Problem:
    """Project checked inputs onto the clique footprint (labels with some nonzero mu / alpha)."""
    tp = project_sets("target_sets", t_sets, t_probs, np.any(mu > 0.0, axis=0))
    hp = project_sets("hazard_sets", h_sets, h_probs, np.any(alpha > 0.0, axis=0))
    return _Problem(
        targets=tp,
        hazards=hp,
        mu=mu[:, tp.labels],
        alpha=alpha[:, hp.labels],
        dmu=None if dmu is None else dmu[:, tp.labels],
        dalpha=None if dalpha is None else dalpha[:, hp.labels],
        detection=leak_model(p_fp),
        failure=leak_model(p_f),
    )


def _subproblem(prob: _Problem, robots) -> _Problem:
    """The problem of a subset of robots, re-projected onto their (smaller) footprint."""
    robots = np.asarray(robots, dtype=np.intp)
    mu = prob.mu[robots]
    alpha = prob.alpha[robots]
    tp = reproject(prob.targets, np.any(mu > 0.0, axis=0))
    hp = reproject(prob.hazards, np.any(alpha > 0.0, axis=0))
    return _Problem(
        targets=tp,
        hazards=hp,
        mu=mu[:, tp.labels],
        alpha=alpha[:, hp.labels],
        dmu=None if prob.dmu is None else prob.dmu[robots][:, tp.labels],
        dalpha=None if prob.dalpha is None else prob.dalpha[robots][:, hp.labels],
        detection=prob.detection,
        failure=prob.failure,
    )


# ----------------------------------------------------------------------------------------------
# the factorized computation
# ----------------------------------------------------------------------------------------------


def _one_minus_padded(x: np.ndarray) -> np.ndarray:
    """``1 - x`` with an extra last column of ones, so that label ``-1`` contributes 1."""
    out = np.ones((x.shape[0], x.shape[1] + 1))
    np.subtract(1.0, x, out=out[:, :-1])
    return out


def _failure_forward(psi: np.ndarray, w: np.ndarray, keep: bool):
    """Failure-pattern probabilities ``P(F) (2^n,)`` from ``psi (G,)`` and ``w = P(f_i=0|W)``.

    The pattern index is ``sum_i f_i 2^(n-1-i)`` (robot 0 most significant), matching a C-order
    ``(2,) * n`` tensor.  With ``keep`` the prefix products are returned for the backward sweep.
    """
    n, g = w.shape
    acc = psi[None, :]
    stored = [acc]
    for i in range(n):
        u = np.stack([w[i], 1.0 - w[i]])  # (2, G): P(f_i = 0 | W), P(f_i = 1 | W)
        acc = (acc[:, None, :] * u[None, :, :]).reshape(-1, g)
        if keep:
            stored.append(acc)
    return acc.sum(axis=1), stored


def _failure_backward(pf_bar: np.ndarray, stored, w: np.ndarray) -> np.ndarray:
    """Adjoint of :func:`_failure_forward`: ``d obj / d w_i(W)`` as ``(n, G)``."""
    n, g = w.shape
    bbar = pf_bar[:, None]  # (2^n, 1), broadcasts over W
    w_bar = np.empty((n, g))
    for i in range(n - 1, -1, -1):
        bv = bbar.reshape(1 << i, 2, bbar.shape[-1])
        prev = stored[i]  # (2^i, G) prefix products of robots < i, times psi
        u_bar = np.einsum("lfg,lg->fg", np.broadcast_to(bv, (1 << i, 2, g)), prev)
        w_bar[i] = u_bar[0] - u_bar[1]
        bbar = bv[:, 0, :] * w[i] + bv[:, 1, :] * (1.0 - w[i])
    return w_bar


def _target_forward(pf: np.ndarray, s0: np.ndarray, c1: np.ndarray, keep: bool):
    """``P(Z | V)`` as ``(2^n, v)`` from ``P(F)``, ``s0 = P(z_i=0|f_i=0,V)`` and ``c1 = 1 - s0``.

    Sweep ``i`` turns axis ``f_i`` into ``z_i``:
    ``T'[z_i=0] = T[f_i=0] s0_i + T[f_i=1]`` and ``T'[z_i=1] = T[f_i=0] c1_i``.
    With ``keep`` the slices ``T[f_i=0]`` are returned for the backward sweep.
    """
    n, v = s0.shape
    t = np.empty((1 << n, v))
    t[:] = pf[:, None]
    stored = []
    for i in range(n):
        tv = t.reshape(1 << i, 2, 1 << (n - 1 - i), v)
        f0 = tv[:, 0].copy()
        tmp = f0 * s0[i]
        np.add(tmp, tv[:, 1], out=tv[:, 0])
        np.multiply(f0, c1[i], out=tv[:, 1])
        if keep:
            stored.append(f0)
    return t, stored


def _target_backward(gbar: np.ndarray, stored, s0: np.ndarray):
    """Adjoint of :func:`_target_forward` (overwrites ``gbar``).

    Returns ``d obj / d s0_i(V)`` as ``(n, v)`` and ``d obj / d P(F)`` as ``(2^n,)``.
    """
    n, v = s0.shape
    s0_bar = np.empty((n, v))
    for i in range(n - 1, -1, -1):
        gv = gbar.reshape(1 << i, 2, 1 << (n - 1 - i), v)
        g0 = gv[:, 0]
        g1 = gv[:, 1]
        diff = g0 - g1
        s0_bar[i] = np.einsum("lrv,lrv->v", diff, stored[i])
        # f0_bar = g0 s0 + g1 c1 = g1 + s0 (g0 - g1);  f1_bar = g0
        diff *= s0[i]
        diff += g1
        g1[...] = g0
        g0[...] = diff
    return s0_bar, gbar.sum(axis=1)


def _set_products(sets: np.ndarray, values: np.ndarray) -> np.ndarray:
    """``prod_{j in V} values[j]`` for every row ``V`` of ``sets`` (``-1`` pads), ``(S,)``."""
    padded = np.append(values, 1.0)
    return np.prod(padded[sets], axis=1)


def _marginal_logs(pz: np.ndarray, n: int) -> np.ndarray:
    """``sum_i log P(z_i)`` for every joint ``Z`` as ``(2^n,)``."""
    t = pz.reshape((2,) * n) if n else pz
    total = np.zeros((2,) * n)
    for i in range(n):
        axes = tuple(j for j in range(n) if j != i)
        marg = t.sum(axis=axes)
        shape = [1] * n
        shape[i] = 2
        total = total + log_or_zero(marg).reshape(shape)
    return total.reshape(-1)


def _evaluate(prob: _Problem, objective: str, want_grad: bool):
    """Value (nats) and optionally the ``(n, 2)`` gradient of one clique objective.

    ``objective`` is ``"mi"`` for ``I[V, Z]`` or ``"tc"`` for the measurements' total
    correlation ``sum_Z P(Z) log(P(Z) / prod_i P(z_i))`` (``I[z_1; z_2]`` for two robots).
    """
    n = prob.n
    if n == 0:
        return 0.0, np.zeros((0, 2))
    tp, hp = prob.targets, prob.hazards
    phi, psi = tp.probs, hp.probs
    v = phi.shape[0]
    t_fac = _one_minus_padded(prob.mu)[:, tp.sets.T]  # (n, k, v): 1 - mu_ij for j in V
    h_fac = _one_minus_padded(prob.alpha)[:, hp.sets.T]  # (n, k', g)
    a = _column_product(t_fac)
    s0 = prob.detection.quiet(a)  # P(z_i = 0 | f_i = 0, V), eq. (3)
    c1 = prob.detection.event(a)  # P(z_i = 1 | f_i = 0, V), no cancellation
    w = prob.failure.quiet(_column_product(h_fac))  # P(f_i = 0 | W), eq. (2)
    pf, f_stored = _failure_forward(psi, w, keep=want_grad)

    n_z = 1 << n
    per_v = n_z * (n // 2 + 4)
    chunk = max(1, _CHUNK_ELEMENTS // per_v)
    starts = list(range(0, v, chunk))
    single = len(starts) == 1

    # pass 1: P(Z) (and the value when no gradient is wanted)
    pz = np.zeros(n_z)
    neg_cond_entropy = 0.0
    first = None
    for s in starts:
        sl = slice(s, s + chunk)
        t, stored = _target_forward(pf, s0[:, sl], c1[:, sl], keep=want_grad and single)
        pz += t @ phi[sl]
        if objective == "mi" and not want_grad:
            neg_cond_entropy += float(np.einsum("zv,zv,v->", t, log_or_zero(t), phi[sl]))
        if single:
            first = (t, stored)
    log_pz = log_or_zero(pz)
    if objective == "tc":
        lz = log_pz - _marginal_logs(pz, n)
    if not want_grad:
        if objective == "mi":
            return max(neg_cond_entropy - float(pz @ log_pz), 0.0), None
        return max(float(pz @ lz), 0.0), None

    # pass 2: value and adjoints (recomputes the forward per chunk when V is chunked)
    value = 0.0
    s0_bar = np.empty((n, v))
    pf_bar = np.zeros(n_z)
    for s in starts:
        sl = slice(s, s + chunk)
        if single:
            t, stored = first
        else:
            t, stored = _target_forward(pf, s0[:, sl], c1[:, sl], keep=True)
        if objective == "mi":
            gbar = log_or_zero(t)
            gbar -= log_pz[:, None]
            gbar[t <= 0.0] = 0.0
        else:
            gbar = np.repeat(lz[:, None], t.shape[1], axis=1)
        gbar *= phi[sl]
        value += float(np.einsum("zv,zv->", gbar, t))
        sb, pb = _target_backward(gbar, stored, s0[:, sl])
        s0_bar[:, sl] = sb
        pf_bar += pb

    # chain rule: s0 = quiet(a) = (1 - p_fp) a is linear, so its adjoint is quiet(s0_bar);
    # a = prod (1 - mu)  ->  d/dmu by leave-one-out products
    mu_bar = _leave_one_out_scatter(t_fac, tp.sets, prob.detection.quiet(s0_bar),
                                    prob.mu.shape[1])
    w_bar = _failure_backward(pf_bar, f_stored, w)
    alpha_bar = _leave_one_out_scatter(
        h_fac, hp.sets, prob.failure.quiet(w_bar), prob.alpha.shape[1]
    )
    grad = np.einsum("ij,ijc->ic", mu_bar, prob.dmu) + np.einsum(
        "ik,ikc->ic", alpha_bar, prob.dalpha
    )
    return value, grad


def _column_product(fac: np.ndarray) -> np.ndarray:
    """``prod_t fac[:, t, :]`` for ``fac (n, k, v)``, by a loop over the (few) columns."""
    out = np.ones((fac.shape[0], fac.shape[2]))
    for t in range(fac.shape[1]):
        out *= fac[:, t]
    return out


def _leave_one_out_scatter(fac: np.ndarray, sets: np.ndarray, coef: np.ndarray, n_labels: int):
    """``d/dx_ij sum_v coef[i, v] prod_{l in set v} (1 - x_il)`` as ``(n, n_labels)``.

    ``fac[i, t, v] = 1 - x[i, sets[v, t]]`` (1 for padding).  The derivative of the product
    with respect to one factor is the product of the others (prefix times suffix products), so
    nothing is divided by ``1 - x``.
    """
    n, k, v = fac.shape
    if k == 0 or v == 0 or n_labels == 0:
        return np.zeros((n, n_labels))
    contrib = np.empty((n, k, v))
    acc = -coef  # prefix products times -coef
    for t in range(k):
        contrib[:, t] = acc
        if t + 1 < k:
            acc = acc * fac[:, t]
    acc = fac[:, k - 1].copy()  # suffix products
    for t in range(k - 2, -1, -1):
        contrib[:, t] *= acc
        if t > 0:
            acc *= fac[:, t]
    idx = np.where(sets.T >= 0, sets.T, n_labels).ravel()  # padding goes to a dropped column
    out = np.empty((n, n_labels))
    for i in range(n):
        out[i] = np.bincount(idx, weights=contrib[i].ravel(), minlength=n_labels + 1)[:-1]
    return out


# ----------------------------------------------------------------------------------------------
# public array API
# ----------------------------------------------------------------------------------------------


def _run(objective: str, *raw) -> tuple[float, np.ndarray | None]:
    """Validate, project and evaluate ``objective`` ("mi" or "tc"); the gradient is computed
    when ``dmu`` and ``dalpha`` (``raw[6:8]``) are given."""
    args = check_clique_inputs(*raw)
    return _evaluate(_build(*args), objective, want_grad=raw[6] is not None)


class CliqueProblem:
    """One set of robots' inputs, validated and projected once onto their union footprint:
    the exact belief's :class:`~hazard_search_env.beliefs.approximations.CliqueTerms`.

    Built from the array API's arguments (see :func:`mutual_information_and_gradient`); its
    sub-problems re-project onto the smaller footprints (Theorem 1, eq. 13), so a clique's,
    a robot's and a pair's terms come from the one projection.
    """

    def __init__(self, checked: tuple, robots=None) -> None:
        """``checked``: the output of :func:`check_clique_inputs`; ``robots``: the rows to keep
        (default all)."""
        if robots is not None:
            checked = (*checked[:4], *(None if a is None else a[robots] for a in checked[4:8]),
                       *checked[8:])
        self._prob = _build(*checked)

    @property
    def n(self) -> int:
        """The robots of the problem."""
        return self._prob.n

    def clique_gradient(self, k: int) -> np.ndarray:
        """``d/dq_k I[V_C; Z_C]`` over all the problem's robots (eqs. 16, 18-22)."""
        return _evaluate(self._prob, "mi", want_grad=True)[1][k]

    def own_gradient(self, k: int) -> np.ndarray:
        """``d/dq_k I[X; z_k]``, robot ``k`` alone, re-projected onto its footprint."""
        return _evaluate(_subproblem(self._prob, [k]), "mi", want_grad=True)[1][0]

    def pair_gradient(self, k: int, j: int) -> np.ndarray:
        """``d/dq_k I[z_k; z_j]``: the total correlation of the pair's readings."""
        return _evaluate(_subproblem(self._prob, [k, j]), "tc", want_grad=True)[1][0]


def mutual_information(
    target_sets, target_probs, hazard_sets, hazard_probs, mu, alpha, *, p_fp, p_f
) -> float:
    """Mutual information ``I[X, Z] = I[V_C, Z_C]`` of the targets and a clique's measurements.

    Eqs. (6), (15) and (18): the measurements ``Z`` of the ``n`` robots (rows of ``mu``) with
    failures marginalized through the hazard belief; in nats.

    Parameters
    ----------
    target_sets : array_like of int, shape (S_T, k_T)
        Target sets as cell labels (columns of ``mu``) padded with ``-1``; whole-world or already
        projected onto the footprint.
    target_probs : array_like, shape (S_T,)
        ``phi``: their probabilities, nonnegative, summing to 1.
    hazard_sets : array_like of int, shape (S_H, k_H)
        Hazard sets as labels of the columns of ``alpha``, padded with ``-1``.
    hazard_probs : array_like, shape (S_H,)
        ``psi``: their probabilities.
    mu : array_like, shape (n, m_T)
        ``mu[i, j] = P(z_i = 1 | f_i = 0, j in X)`` (eq. 8), in ``[0, 1]``.
    alpha : array_like, shape (n, m_H)
        ``alpha[i, k] = P(f_i = 1 | k in H)`` (eq. 7), in ``[0, 1]``.
    p_fp, p_f : float
        False-positive probability (eq. 3) and failure probability from other causes (eq. 2).

    Returns
    -------
    float
        ``sum_{Z, V} P(Z, V) log(P(Z | V) / P(Z))``, ``>= 0``.

    Raises
    ------
    ValueError
        On bad shapes, NaN/inf, probabilities outside ``[0, 1]``, labels out of range, a set
        repeating a label inside the footprint, or distributions not summing to 1.
    """
    return _run("mi", target_sets, target_probs, hazard_sets, hazard_probs, mu, alpha, None, None,
                p_fp, p_f)[0]


def mutual_information_and_gradient(
    target_sets, target_probs, hazard_sets, hazard_probs, mu, alpha, dmu, dalpha, *, p_fp, p_f
) -> tuple[float, np.ndarray]:
    """``I[V_C, Z_C]`` (nats) and its gradient with respect to every robot position, ``(n, 2)``.

    Eqs. (16), (21), (22): ``dI/dq = sum_{Z, V} phi(V) dP(Z | V)/dq log(P(Z | V) / P(Z))``,
    computed by one backward sweep over the forward tensors.  ``dmu (n, m_T, 2)`` and
    ``dalpha (n, m_H, 2)`` are the gradients of ``mu[i, :]`` and ``alpha[i, :]`` with respect
    to ``q_i``.  Other arguments as in :func:`mutual_information`.
    """
    return _run("mi", target_sets, target_probs, hazard_sets, hazard_probs, mu, alpha, dmu, dalpha,
                p_fp, p_f)


def mutual_information_gradient(
    target_sets, target_probs, hazard_sets, hazard_probs, mu, alpha, dmu, dalpha, *, p_fp, p_f
) -> np.ndarray:
    """Gradient ``dI[V_C, Z_C]/dq_i`` for every robot ``i`` of the clique, ``(n, 2)``.

    See :func:`mutual_information_and_gradient` (this returns its second output).
    """
    return _run("mi", target_sets, target_probs, hazard_sets, hazard_probs, mu, alpha, dmu, dalpha,
                p_fp, p_f)[1]


def measurement_information(
    target_sets, target_probs, hazard_sets, hazard_probs, mu, alpha, *, p_fp, p_f
) -> float:
    """Total correlation of the measurements, ``sum_Z P(Z) log(P(Z) / prod_i P(z_i))`` (nats).

    For two robots this is ``I[z_1; z_2]``, the pairwise term of Hoffmann and Tomlin's PW
    approximation.  Arguments as in :func:`mutual_information`.
    """
    return _run("tc", target_sets, target_probs, hazard_sets, hazard_probs, mu, alpha, None, None,
                p_fp, p_f)[0]


def measurement_information_and_gradient(
    target_sets, target_probs, hazard_sets, hazard_probs, mu, alpha, dmu, dalpha, *, p_fp, p_f
) -> tuple[float, np.ndarray]:
    """:func:`measurement_information` and its gradient with respect to every ``q_i``, ``(n, 2)``.

    ``d/dq sum_Z P(Z) log(P(Z) / prod P(z_i)) = sum_Z dP(Z)/dq log(P(Z) / prod P(z_i))`` (the
    other terms are derivatives of sums of probabilities and vanish).
    """
    return _run("tc", target_sets, target_probs, hazard_sets, hazard_probs, mu, alpha, dmu, dalpha,
                p_fp, p_f)



def single_robot_information(
    target_sets, target_probs, hazard_sets, hazard_probs, mu_i, alpha_i, *, p_fp, p_f,
    check: bool = True,
) -> float:
    """``I[X; z_i]`` of one robot's reading (eqs. 6, 15), linear in the number of sets.

    For one robot the hazards enter only through ``P(f_i = 0) = sum_W psi(W) (1 - p_f) b_i(W)``
    and, with ``a_i(X) = prod_{j in X} (1 - mu_ij)``,

    .. math::

        P(z_i = 1 \\mid X) = P(f_i = 0) \\big(1 - (1 - p_{fp})\\, a_i(X)\\big), \\qquad
        I[X; z_i] = h\\big(\\textstyle\\sum_X \\varphi(X) P(z_i = 1 \\mid X)\\big)
                   - \\sum_X \\varphi(X)\\, h\\big(P(z_i = 1 \\mid X)\\big),

    ``h`` the binary entropy.  Equal to :func:`mutual_information` for one robot (tested).  On
    canonical sets (a distribution's ``.sets`` or an equal array, for ``len(mu_i)`` and
    ``len(alpha_i)`` cells; see :func:`~hazard_search_env.sets.is_canonical`) the sums run over
    the marginals on the footprints (eq. 13, :func:`~hazard_search_env.sets.project_probs`, whose
    row maps are cached on the enumeration, so a repeated footprint costs one ``bincount``); on
    any other sets they run over every set, with no projection.  The env's reward and the
    controller's critical-point test use it.  ``mu_i (m_T,)`` and ``alpha_i (m_H,)`` are robot
    ``i``'s rows.  ``check=False`` skips validation, for callers passing a distribution's own
    sets and probabilities with rows from :func:`~hazard_search_env.models.cell_average` (the
    result is the same up to rounding).
    """
    if check:
        mu_i = as_float_array("mu_i", mu_i, ndim=1)
        alpha_i = as_float_array("alpha_i", alpha_i, ndim=1)
        ts, phi, hs, psi, mu, alpha, _, _, p_fp, p_f = check_clique_inputs(
            target_sets, target_probs, hazard_sets, hazard_probs, mu_i[None], alpha_i[None],
            None, None, p_fp, p_f)
        mu_i, alpha_i = mu[0], alpha[0]
    else:
        ts, hs, phi, psi = target_sets, hazard_sets, target_probs, hazard_probs
    return _reading_information(ts, phi, hs, psi, mu_i, alpha_i, leak_model(p_fp),
                                leak_model(p_f))


def distribution_reading_information(targets: RFSDistribution, hazards: RFSDistribution,
                                     mu_i: np.ndarray, alpha_i: np.ndarray,
                                     detection: BinaryModel, failure: BinaryModel) -> float:
    """:func:`single_robot_information` of two distributions, for a belief's own queries (the
    array form, like the factored kind's ``reading_information``, is
    :func:`single_robot_information`).

    The distributions are valid by construction (canonical sets, normalized probabilities), so
    only the rows' shapes are checked; ``mu_i (m_T,)`` and ``alpha_i (m_H,)`` are the cell
    averages of ``detection`` and ``failure`` (eqs. 7-8) at the robot's position, whose leaks
    ``p_fp`` and ``p_f`` enter eqs. 2-3.  The same arithmetic as
    ``single_robot_information(..., check=False)``, bit for bit.
    """
    if mu_i.shape != (targets.n_cells,) or alpha_i.shape != (hazards.n_cells,):
        raise ValueError(f"mu_i must have shape ({targets.n_cells},) and alpha_i "
                         f"({hazards.n_cells},), got {mu_i.shape} and {alpha_i.shape}")
    return _reading_information(targets.sets, targets.probs, hazards.sets, hazards.probs, mu_i,
                                alpha_i, detection, failure)


def reading_information(*args, **kwargs) -> float:
    """Deprecated name of :func:`distribution_reading_information` (it takes distributions,
    where the factored kind's ``reading_information`` takes arrays)."""
    import warnings

    warnings.warn("mi.reading_information is deprecated: use distribution_reading_information",
                  DeprecationWarning, stacklevel=2)
    return distribution_reading_information(*args, **kwargs)


def _reading_information(ts, phi, hs, psi, mu_i, alpha_i, detection: BinaryModel,
                         failure: BinaryModel) -> float:
    """The computation of :func:`single_robot_information` on checked (or trusted) inputs."""
    entry_t = canonical_entry(ts, mu_i.shape[0])
    entry_h = None if entry_t is None else canonical_entry(hs, alpha_i.shape[0])
    if entry_h is not None:
        fp_t = np.flatnonzero(mu_i > 0.0)
        fp_h = np.flatnonzero(alpha_i > 0.0)
        total_t, total_h = phi.sum(), psi.sum()  # normalized as check_probs does
        ts, phi = project_entry(entry_t, phi, fp_t)
        hs, psi = project_entry(entry_h, psi, fp_h)
        phi /= total_t
        psi /= total_h
        # few sets of few cells: the products directly, (1 - p) prod_{j in V} (1 - p_j)
        survive = failure.quiet(float(psi @ _set_products(hs, 1.0 - alpha_i[fp_h])))
        miss = detection.quiet(_set_products(ts, 1.0 - mu_i[fp_t]))
    else:
        phi, psi = phi / phi.sum(), psi / psi.sum()
        no = np.zeros(1, dtype=bool)
        survive = float(psi @ failure.joint_likelihood(hs, alpha_i[None], no, check=False))
        miss = detection.joint_likelihood(ts, mu_i[None], no, check=False)
    p1 = survive * (1.0 - miss)
    pz = float(phi @ p1)
    h_z = float(binary_entropy(np.array([pz]))[0])
    h_z_given_x = float(phi @ binary_entropy(p1))
    return max(h_z - h_z_given_x, 0.0)
