"""The inputs of the learned policy, computed from one robot's own view and observation.

The egocentric rasters are centred on the robot, so the kernels over their pixels (and their
gradients with respect to the robot's position) are fixed per config: every vector feature below
is a few dot products, with no query of the belief's model rows (which cost more than the whole
network).  Everything here is *local*: a robot's features come from its own
:class:`~hazard_search_env.env.views.RobotView` (its belief, position and the positions of the
robots it knows of within ``R_c``) and its own flat observation.  Nothing depends on the world's
size, the number of cells or the team size, so one model runs in every scenario and with any
number of robots.

Per robot there are two parts:

``self`` features, a flat vector of :func:`self_size` floats, in this order:

=====================  =====  ==================================================================
block                  size   content
=====================  =====  ==================================================================
``obs``                O      the env's flat observation (egocentric rasters, 8 x 8 global maps,
                              state; ``hazard_search_env.env.observation``)
``ego_entropy``        P*P    binary entropy ``h(phi_j)`` of each target leaf, spread over the
                              egocentric 1 m pixels like ``ego_targets`` (nats per pixel): where
                              the belief is uncertain, which the expected counts do not show
``mf_info``            4      a single-node information proxy on the egocentric pixels:
                              ``I = sum_p h(rho_p k_p) - rho_p h(k_p)`` with ``rho_p`` the
                              ``ego_targets`` pixel (clipped to [0, 1]) and ``k_p`` the sensor
                              kernel ``g_s`` averaged over pixel ``p`` (a pixel seen through the
                              noise-free channel ``k_p``): ``log(1e-6 + I)``, the unit direction
                              of ``grad_q I`` (2) and ``log(1e-6 + |grad I|)``
``seen_entropy``       4      ``E = sum_p e_p k_p`` (``e`` the ``ego_entropy`` raster: entropy
                              under the footprint), the unit direction of ``grad_q E`` and
                              ``log(1e-6 + |grad E|)``
``risk``               4      ``rho = -log(1 - p_f) + sum_p psi_p c_p`` (``psi`` the
                              ``ego_hazards`` raster, ``c_p`` the failure kernel ``g_h`` averaged
                              over the pixel: the first-order expected log-failure of a step
                              here), the unit direction of ``grad_q rho`` and ``log(1e-9 +
                              |grad rho|)``
``goal``               6      the planner's goal without the risk term: the leaf maximizing
                              ``h(phi_j) / (d_j + R)``, ``d_j = |c_j - q|``: unit direction to
                              it (2), ``log`` of that score, ``d / R``; then the unit direction
                              of ``sum_j score_j (c_j - q) / d_j`` (2)
``summary``            3      ``max_j h(phi_j)``, ``sum_j h(phi_j) / 10``, ``E|X| / max_targets``
=====================  =====  ==================================================================

``neighbour`` features, one row of :data:`NEIGHBOUR_DIM` floats per robot the view knows of:
the offset to it over ``R_c`` (2), its distance over ``R_c``, and the distance over the sensor
footprint's diameter ``2 R`` (footprints overlap below 1).  The model pools these rows with a
permutation-invariant set encoder, so their order does not matter.
"""

from __future__ import annotations

import math

import numpy as np

from hazard_search_env.core.config import HazardSearchConfig
from hazard_search_env.core.numerics import binary_entropy, clip_open_unit
from hazard_search_env.env.observation import ObservationLayout
from hazard_search_env.env.views import RobotView

__all__ = ["NEIGHBOUR_DIM", "BLOCKS", "FeatureExtractor", "self_size", "block_slices"]

NEIGHBOUR_DIM = 4

#: The named blocks after ``obs`` and ``ego_entropy`` and their sizes.
BLOCKS = (("mf_info", 4), ("seen_entropy", 4), ("risk", 4), ("goal", 6), ("summary", 3))


def _clip01(p: np.ndarray) -> np.ndarray:
    return clip_open_unit(p, 1e-12)


def _h(p: np.ndarray) -> np.ndarray:
    """Binary entropy in nats, safe at 0 and 1."""
    return binary_entropy(p, clip=1e-12)


def _dh(p: np.ndarray) -> np.ndarray:
    """``d h / d p = log((1 - p) / p)``."""
    p = _clip01(p)
    return np.log1p(-p) - np.log(p)


def _h_dh(p: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """:func:`_h` and :func:`_dh` of the same ``p`` from one pair of logarithms."""
    p = _clip01(p)
    lp, l1p = np.log(p), np.log1p(-p)
    return -(p * lp + (1.0 - p) * l1p), l1p - lp


def _unit_log(g: np.ndarray, floor: float) -> tuple[tuple[float, float], float]:
    """The unit direction of a 2-vector (zero for zero) and ``log(floor + |g|)``."""
    x, y = float(g[0]), float(g[1])
    n = math.hypot(x, y)
    return ((x / n, y / n) if n > 0 else (0.0, 0.0)), math.log(floor + n)


def self_size(config: HazardSearchConfig) -> int:
    """Length of the ``self`` feature vector for ``config`` (the observation's size plus the
    egocentric entropy raster plus the :data:`BLOCKS`)."""
    lay = ObservationLayout(config)
    return lay.size + lay.ego_pixels ** 2 + sum(n for _, n in BLOCKS)


def block_slices(config: HazardSearchConfig) -> dict[str, slice]:
    """Where each block lies in the ``self`` vector."""
    lay = ObservationLayout(config)
    out = {"obs": slice(0, lay.size)}
    off = lay.size
    out["ego_entropy"] = slice(off, off + lay.ego_pixels ** 2)
    off += lay.ego_pixels ** 2
    for name, n in BLOCKS:
        out[name] = slice(off, off + n)
        off += n
    return out


class FeatureExtractor:
    """Turns ``(view, observation)`` into ``(self_features, neighbour_features)``.

    The observation layout is cached per config.
    """

    def __init__(self) -> None:
        self._layouts: dict[HazardSearchConfig, ObservationLayout] = {}
        self._kernels: dict[tuple, tuple] = {}
        self._edges: dict[int, np.ndarray] = {}

    def layout(self, config: HazardSearchConfig) -> ObservationLayout:
        lay = self._layouts.get(config)
        if lay is None:
            lay = self._layouts[config] = ObservationLayout(config)
        return lay

    def kernels(self, config: HazardSearchConfig) -> tuple[np.ndarray, ...]:
        """Sensor and failure kernels over the egocentric pixels, averaged over 5 x 5 points of
        each pixel, and their gradients with respect to the robot's position: ``(k_s (P*P,),
        grad k_s (P*P, 2), k_h, grad k_h, h(k_s), h'(k_s))`` (cached per model parameters)."""
        key = (config.sensor_p_fn, config.sensor_sigma, config.sensor_radius, config.hazard_p_s,
               config.hazard_sigma, config.hazard_radius)
        got = self._kernels.get(key)
        if got is not None:
            return got
        lay = self.layout(config)
        p, res = lay.ego_pixels, lay.resolution
        sub = (np.arange(5) + 0.5) / 5.0
        ox, oy = np.meshgrid(sub, sub, indexing="ij")
        off = np.column_stack([ox.ravel(), oy.ravel()]) * res  # (25, 2) inside a pixel
        ix, iy = np.meshgrid(np.arange(p), np.arange(p), indexing="ij")
        corner = np.column_stack([ix.ravel(), iy.ravel()]) * res - lay.ego_extent
        pts = corner[:, None, :] + off[None]  # (P*P, 25, 2) relative to the robot
        out = []
        for model in (config.sensor_model, config.failure_model):
            g = model(np.zeros((1, 2)), pts.reshape(-1, 2))[0].reshape(p * p, -1)
            grad = (g[..., None] * 2.0 * pts / model.sigma ** 2).mean(axis=1)  # d/dq, q at 0
            out += [g.mean(axis=1), grad]
        ks, dks, kh, dkh = out
        got = self._kernels[key] = (ks, dks, kh, dkh, _h(ks), _dh(ks))
        return got

    def neighbours(self, view: RobotView) -> np.ndarray:
        """``(k, NEIGHBOUR_DIM)`` rows, one per robot the view knows of."""
        cfg = view.config
        off = np.asarray(view.neighbor_positions, dtype=np.float64).reshape(-1, 2) - view.position
        out = np.empty((off.shape[0], NEIGHBOUR_DIM), dtype=np.float32)
        d = np.hypot(off[:, 0], off[:, 1])
        out[:, :2] = off / cfg.comm_radius
        out[:, 2] = d / cfg.comm_radius
        out[:, 3] = d / (2.0 * cfg.sensor_radius)
        return out

    def ego_spread(self, lay: ObservationLayout, q: np.ndarray, bounds: np.ndarray,
                   values: np.ndarray) -> np.ndarray:
        """``values`` per leaf spread over the egocentric pixels around ``q`` (per unit area,
        times the pixel's overlap), equal to ``lay.ego_grid(q).spread(bounds, values)`` up to
        rounding, without building the grid."""
        res = lay.resolution
        lo = self._ego_edges(lay)
        x0, y0 = lo + q[0], lo + q[1]
        ox = np.minimum(x0[:, None] + res, bounds[None, :, 2]) - np.maximum(x0[:, None],
                                                                           bounds[None, :, 0])
        oy = np.minimum(y0[:, None] + res, bounds[None, :, 3]) - np.maximum(y0[:, None],
                                                                           bounds[None, :, 1])
        np.maximum(ox, 0.0, out=ox)
        np.maximum(oy, 0.0, out=oy)
        area = (bounds[:, 2] - bounds[:, 0]) * (bounds[:, 3] - bounds[:, 1])
        return ((ox * (values / area)) @ oy.T).ravel()

    def _ego_edges(self, lay: ObservationLayout) -> np.ndarray:
        got = self._edges.get(id(lay))
        if got is None:
            got = self._edges[id(lay)] = (np.arange(lay.ego_pixels) * lay.resolution
                                          - lay.ego_extent)
        return got

    def self_features(self, view: RobotView, obs: np.ndarray) -> np.ndarray:
        """The ``self`` vector of the module docstring, ``float32``."""
        cfg = view.config
        b = view.belief
        obs = np.asarray(obs, dtype=np.float32).ravel()
        q = np.asarray(view.position, dtype=np.float64)
        lay = self.layout(cfg)
        phi = np.asarray(b.target_occupancy(), dtype=np.float64)
        h, _ = _h_dh(phi)
        ego_h = self.ego_spread(lay, q, b.target_bounds, h)

        sl = lay.channels
        rho_t = np.minimum(np.maximum(obs[sl["ego_targets"].slice].astype(np.float64), 0.0),
                           1.0)
        psi = obs[sl["ego_hazards"].slice].astype(np.float64)
        ks, dks, kh, dkh, h_ks, dh_ks = self.kernels(cfg)
        h_pm, dh_pm = _h_dh(rho_t * ks)
        info = float(h_pm.sum() - rho_t @ h_ks)
        u_info, l_info = _unit_log((rho_t * (dh_pm - dh_ks)) @ dks, 1e-6)
        seen = float(ego_h @ ks)
        u_seen, l_seen = _unit_log(ego_h @ dks, 1e-6)
        rho = float(-math.log1p(-cfg.p_f) + psi @ kh)
        u_risk, l_risk = _unit_log(psi @ dkh, 1e-9)

        c = b.target_centers - q
        d = np.hypot(c[:, 0], c[:, 1])
        score = h / (d + cfg.sensor_radius)
        j = int(np.argmax(score))
        dj = float(d[j])
        to_best = (float(c[j, 0]) / dj, float(c[j, 1]) / dj) if dj > 1e-9 else (0.0, 0.0)
        u_pull, _ = _unit_log((score / np.maximum(d, 1e-9)) @ c, 1e-9)

        extra = [
            math.log(1e-6 + info), *u_info, l_info,
            math.log(1e-6 + seen), *u_seen, l_seen,
            math.log(1e-9 + rho), *u_risk, l_risk,
            *to_best, math.log(1e-9 + float(score[j])), dj / cfg.sensor_radius, *u_pull,
            float(h.max()), float(h.sum()) / 10.0, float(phi.sum()) / cfg.max_targets,
        ]
        out = np.empty(obs.size + ego_h.size + len(extra), dtype=np.float32)
        out[:obs.size] = obs
        out[obs.size:obs.size + ego_h.size] = ego_h
        out[obs.size + ego_h.size:] = extra
        return out

    def __call__(self, view: RobotView, obs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return self.self_features(view, obs), self.neighbours(view)
