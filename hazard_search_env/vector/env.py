"""The batched simulator: ``num_envs`` independent episodes of the hazard search, stepped
together in tensor operations (``belief="factored"`` only).

One step is the single env's (:class:`.HazardSearchParallelEnv`, "One step" in
``docs/design.md``), for every environment at once:

1. move: ``q += k a / max(1, |a|)`` (:func:`.control.displacement`), clipped to the world;
2. reward: ``I[X; z_i]`` at the new position under robot ``i``'s belief before this step's
   readings (eqs. 6, 15; :mod:`.information`);
3. sense: two uniform draws per robot, failure ``f_i`` (eq. 2 on the true hazards), then
   detection ``z_i`` (eq. 3 on the true targets, 0 if failed);
4. communicate: Alg. 1 (:mod:`.comms`), failure notices to the working robots within ``R_c``
   and to the base station; with ``comm_multihop`` every node also relays what it received
   (:func:`.comms.route_multihop`);
5. incorporate: one batch per node, no-event readings first, then the events in groups of 6
   in key order (:mod:`.update`);
6. replace: a failed robot restarts at the base with a copy of the base station's belief;
7. observe: rasters (:mod:`.observe`), rewards (penalty, team mean), infos.

Environments that end are reset in place (their last observation kept in
``infos["final_observation"]`` with the mask ``infos["_final_observation"]``, as Gymnasium's
vector envs do).
"""

from __future__ import annotations

from typing import Any

import numpy as np
import torch

from hazard_search_env.beliefs.factored.belief import (  # noqa: F401  (EVENT_GROUP: documented)
    EVENT_GROUP,
    prior_mean,
)
from hazard_search_env.core.config import HazardSearchConfig
from hazard_search_env.vector.comms import disk, replace, route, route_multihop
from hazard_search_env.vector.information import InformationRule, reading_information
from hazard_search_env.vector.metrics import episode_metrics
from hazard_search_env.vector.observe import GlobalRaster, block_shape, observe
from hazard_search_env.vector.random import PURPOSE, uniform
from hazard_search_env.vector.rows import Rows, local_rows
from hazard_search_env.vector.spec import VecSpec
from hazard_search_env.vector.truth import draw_truth, sense, starts
from hazard_search_env.vector.update import (
    event_update,
    quiet_update,
    quiet_update_by_readings,
    quiet_update_in_rounds,
)

__all__ = ["VecHazardSearchEnv", "make_vec"]

_METRICS = ("end", "every", "never")

#: Grids of more than this many windows' cells take the quiet update in rounds
#: (:func:`.update.quiet_update_in_rounds`): a choice by the config alone, so an environment's
#: bits do not depend on the batch beside it.
ROUNDS_RATIO = 8


def _in_rounds(grid) -> bool:
    """Whether ``grid``'s quiet update is :func:`.update.quiet_update_in_rounds`."""
    return grid.n_cells > ROUNDS_RATIO * grid.n_window


def make_vec(num_envs: int, scenario: str = "paper", *, device: str | torch.device = "cpu",
             seed: int | None = None, dtype: torch.dtype = torch.float64,
             **overrides: Any) -> VecHazardSearchEnv:
    """A batched env of ``num_envs`` episodes of ``scenario`` with ``overrides`` applied.

    ``belief`` is forced to ``"factored"`` (the ``paper`` preset defaults to the exact belief);
    an explicit ``belief="exact"`` raises ``ValueError``.  Env options (``metrics``,
    ``obs_dtype``, ``full_infos``) may be passed among the overrides.
    """
    opts = {k: overrides.pop(k) for k in ("metrics", "obs_dtype", "full_infos", "autoreset")
            if k in overrides}
    if "belief" in overrides and overrides["belief"] != "factored":
        raise ValueError(f"belief must be 'factored' in the batched simulator, got "
                         f"{overrides['belief']!r}: the exact belief enumerates sets of cells on "
                         "an adaptive quadtree, whose size changes per environment and step, "
                         "which does not batch into fixed-shape tensors")
    overrides["belief"] = "factored"
    config = HazardSearchConfig.from_scenario(scenario, **overrides)
    env = VecHazardSearchEnv(config, num_envs, device=device, dtype=dtype, **opts)
    env.reset(seed=seed)
    return env


def _flat(rows: Rows) -> Rows:
    """``rows`` of ``(E, N)`` readings as ``(E * N)`` rows."""
    w = rows.cells.shape[-1]
    return Rows(rows.ix0.reshape(-1), rows.iy0.reshape(-1), rows.cells.reshape(-1, w),
                rows.values.reshape(-1, w))


def _cat(tables: list[Rows]) -> Rows:
    """The rows of ``tables`` one after the other."""
    return Rows(*(torch.cat([getattr(r, f) for r in tables]) for f in
                  ("ix0", "iy0", "cells", "values")))


def _take(tables: list[Rows], idx: torch.Tensor) -> Rows:
    """Rows ``idx`` of the tables stacked one after the other."""
    if len(tables) > 1:
        t = Rows(*(torch.cat([getattr(r, f) for r in tables]) for f in
                   ("ix0", "iy0", "cells", "values")))
    else:
        t = tables[0]
    return Rows(t.ix0[idx], t.iy0[idx], t.cells[idx], t.values[idx])


class VecHazardSearchEnv:
    """``num_envs`` hazard-search episodes with factored beliefs, stepped together.

    Parameters
    ----------
    config : HazardSearchConfig
        Must have ``belief="factored"`` and no faults (:func:`.spec.check_config`).
    num_envs : int
        At least 1.
    device, dtype
        Where and in which float type (``torch.float64`` default, or ``torch.float32``).
    metrics : {"end", "every", "never"}
        When OSPA/GOSPA and the estimate's size are computed into the infos (on the host).
    obs_dtype : torch.dtype
        Observations' dtype (``torch.float32``, the single env's; ``float64`` skips the cast).
    full_infos : bool
        Also report every robot's entropy and expected number of targets each step.
    autoreset : bool
        Reset environments that end inside ``step`` (default); ``False`` leaves that to the
        caller (``reset_at``), as TorchRL's collectors do.

    Attributes (tensors, environment index first)
    ----------
    q : (E, N, 2) positions (float64 in every dtype, as are ``targets``, ``hazards``,
        ``log_q``); t : (E,) step; birth, incarnation, failures : (E, N)
    P : (E, N + 1, m_t) target occupancies of the robots and (last) the base station
    R : (E, N + 1, m_h) hazard occupancies
    held : (E, N, N + 1) Alg. 1's bookkeeping (:mod:`.comms`; one hop: multi-hop reads
        ``arrived``)
    log_q, log_z, log_f : (E, N, max_cycles, 2), (E, N, max_cycles) every robot's own
        readings (position, detection, failure), one slot per step
    arrived : (E, N + 1, N, max_cycles) int32, when (``2 t + phase``) node ``j`` got robot
        ``i``'s reading of step ``s`` (-1: not held), for :mod:`.bridge`'s belief logs and,
        under ``comm_multihop``, the held bitmap that multi-hop relays from
    """

    def __init__(self, config: HazardSearchConfig, num_envs: int, *,
                 device: str | torch.device = "cpu", dtype: torch.dtype = torch.float64,
                 metrics: str = "end", obs_dtype: torch.dtype = torch.float32,
                 full_infos: bool = False, autoreset: bool = True) -> None:
        if isinstance(num_envs, bool) or not isinstance(num_envs, (int, np.integer)) \
                or num_envs < 1:
            raise ValueError(f"num_envs must be an integer >= 1, got {num_envs!r}")
        if metrics not in _METRICS:
            raise ValueError(f"metrics must be one of {_METRICS}, got {metrics!r}")
        if obs_dtype not in (torch.float32, torch.float64):
            raise ValueError(f"obs_dtype must be torch.float32 or torch.float64, got {obs_dtype}")
        self.spec = spec = VecSpec(config, device, dtype)
        self.config = config
        self.num_envs = E = int(num_envs)
        self.n_robots = N = config.n_robots
        self.device, self.dtype = spec.device, dtype
        self.metrics, self.obs_dtype, self.full_infos = metrics, obs_dtype, bool(full_infos)
        self.autoreset = bool(autoreset)
        self.observation_layout = spec.layout
        self.obs_dim = spec.layout.size
        self.rule = InformationRule(config.p_fp, config.p_f, spec.device, dtype)
        # positions, the truth and the model rows are float64 in every dtype (the motion and
        # the sensing comparisons then match the float64 env's: no detection draw flips);
        # the beliefs, rewards and rasters are in ``dtype``
        f64 = torch.float64
        self._tpat = spec.tensor(spec.target.pattern, f64)
        self._hpat = spec.tensor(spec.hazard.pattern, f64)
        mt, mh = spec.target.n_cells, spec.hazard.n_cells
        self._p0 = prior_mean(config.max_targets, mt, config.prior) / mt
        self._r0 = prior_mean(config.max_hazards, mh, config.prior) / mh
        dev = spec.device
        L = spec.max_cycles
        z64 = dict(dtype=torch.int64, device=dev)
        self.q = torch.zeros((E, N, 2), dtype=f64, device=dev)
        self.t = torch.zeros(E, **z64)
        self.birth = torch.zeros((E, N), **z64)
        self.incarnation = torch.zeros((E, N), **z64)
        self.failures = torch.zeros((E, N), **z64)
        self.episode = torch.zeros(E, **z64)
        self.P = torch.full((E, N + 1, mt), self._p0, dtype=dtype, device=dev)
        self.R = torch.full((E, N + 1, mh), self._r0, dtype=dtype, device=dev)
        self.held = torch.full((E, N, N + 1), -1, **z64)
        self.log_q = torch.zeros((E, N, L, 2), dtype=f64, device=dev)
        self.log_z = torch.zeros((E, N, L), dtype=torch.bool, device=dev)
        self.log_f = torch.zeros((E, N, L), dtype=torch.bool, device=dev)
        # arrival of robot i's reading of step s at node j: 2 t + phase (phase 0: the node's
        # own reading or a failure notice, 1: Alg. 1's exchange), -1 never (the bridge's logs)
        self.arrived = torch.full((E, N + 1, N, L), -1, dtype=torch.int32, device=dev)
        # the per-delivery quiet update's sums (not used by grids updated in rounds)
        self._scratch_t, self._scratch_h = (
            torch.zeros(1 if _in_rounds(g) else E * (N + 1) * g.n_cells + 1, dtype=dtype,
                        device=dev) for g in (spec.target, spec.hazard))
        # the global rasters of the grids updated in rounds, kept where beliefs changed
        self._rasters = tuple(
            GlobalRaster(g, spec.global_shape, E, N + 1, dev)
            if _in_rounds(g) and block_shape(g, spec.global_shape) else None
            for g in (spec.target, spec.hazard))
        self._start = starts(spec)
        self.targets = torch.zeros((E, config.max_targets, 2), dtype=f64, device=dev)
        self.target_mask = torch.zeros((E, config.max_targets), dtype=torch.bool, device=dev)
        self.hazards = torch.zeros((E, config.max_hazards, 2), dtype=f64, device=dev)
        self.hazard_mask = torch.zeros((E, config.max_hazards), dtype=torch.bool, device=dev)
        self.seed = 0
        self.last_uniforms = torch.zeros((E, 2, N), dtype=torch.float64, device=dev)
        self.last_failed = torch.zeros((E, N), dtype=torch.bool, device=dev)
        self.last_adjacency = torch.zeros((E, N, N), dtype=torch.bool, device=dev)
        self._envs = torch.arange(E, device=dev)

    # ---- reset ---------------------------------------------------------------------------
    def reset(self, seed: int | None = None, options: dict | None = None
              ) -> tuple[torch.Tensor, dict]:
        """Start every environment's first episode (of ``seed``: env ``b``'s episode ``k``
        depends only on ``(seed, b, k)``); ``options`` may fix ``targets``/``hazards``/
        ``robots`` for every environment (arrays ``(E, k, 2)`` or ``(k, 2)``)."""
        if seed is None:
            seed = int(np.random.SeedSequence().generate_state(1, dtype=np.uint32)[0])
        if isinstance(seed, (bool, np.bool_)) or not isinstance(seed, (int, np.integer)) \
                or seed < 0:
            raise ValueError(f"seed must be a non-negative integer or None, got {seed!r}")
        self.seed = int(seed)
        self.episode.zero_()
        self._reset_envs(self._envs, options)
        return self._observe(), self._infos(torch.zeros(self.num_envs, dtype=torch.bool,
                                                        device=self.device))

    def reset_at(self, indices) -> torch.Tensor:
        """Start a new episode in the environments ``indices``; returns all observations."""
        idx = torch.as_tensor(indices, device=self.device).reshape(-1)
        if idx.dtype == torch.bool:
            idx = torch.nonzero(idx).reshape(-1)
        idx = idx.to(torch.int64)
        if idx.numel() and (int(idx.min()) < 0 or int(idx.max()) >= self.num_envs):
            raise ValueError(f"indices must lie in [0, {self.num_envs - 1}]")
        self.episode[idx] += 1
        self._reset_envs(idx, None)
        return self._observe()

    def _reset_envs(self, idx: torch.Tensor, options: dict | None) -> None:
        if idx.numel() == 0:
            return
        spec = self.spec
        tg, tm, hz, hm = draw_truth(spec, self.seed, idx, self.episode[idx])
        if options:
            unknown = set(options) - {"targets", "hazards", "robots"}
            if unknown:
                raise ValueError(f"unknown reset options {sorted(unknown)}")
            for name, pts, mask in (("targets", tg, tm), ("hazards", hz, hm)):
                if name in options:
                    v = spec.tensor(options[name], torch.float64).expand(len(idx), -1, 2)
                    if v.shape[1] > pts.shape[1]:
                        raise ValueError(f"{name} may hold at most {pts.shape[1]} points")
                    pts.zero_()
                    mask.zero_()
                    pts[:, :v.shape[1]] = v
                    mask[:, :v.shape[1]] = True
        self.targets[idx], self.target_mask[idx] = tg, tm
        self.hazards[idx], self.hazard_mask[idx] = hz, hm
        start = self._start
        if options and "robots" in options:
            start = spec.tensor(options["robots"], torch.float64).reshape(self.n_robots, 2)
        self.q[idx] = start
        for name in ("t",):
            getattr(self, name)[idx] = 0
        for a in (self.birth, self.incarnation, self.failures):
            a[idx] = 0
        self.P[idx] = self._p0
        self.R[idx] = self._r0
        for raster, belief in zip(self._rasters, (self.P, self.R), strict=True):
            if raster is not None:
                raster.full(belief, idx)
        self.held[idx] = -1
        self.log_z[idx] = False
        self.log_f[idx] = False
        self.arrived[idx] = -1
        self.log_q[idx] = 0.0
        self.last_failed[idx] = False
        self.last_adjacency[idx] = False

    # ---- step ----------------------------------------------------------------------------
    def _actions(self, actions) -> torch.Tensor:
        a = torch.as_tensor(actions, device=self.device).to(torch.float64)
        shape = (self.num_envs, self.n_robots, 2)
        if tuple(a.shape) != shape:
            raise ValueError(f"actions must have shape {shape}, got {tuple(a.shape)}")
        if bool(torch.isnan(a).any()):
            raise ValueError("actions must not be NaN")
        return torch.clamp(a, -1.0, 1.0)

    def step(self, actions) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor,
                                     dict]:
        """One step of every environment (module docstring); returns ``obs (E, N, obs_dim)``,
        ``rewards (E, N)``, ``terminated (E,)``, ``truncated (E,)`` and ``infos``."""
        a = self._actions(actions)
        spec, c = self.spec, self.config
        E, N = self.num_envs, self.n_robots
        dt = self.dtype
        if bool((self.t >= spec.max_cycles).any()):  # a reading without a slot in the logs
            raise RuntimeError(f"an environment is at step max_cycles={spec.max_cycles}: reset "
                               "it (reset_at) before stepping it again")
        self.t += 1
        t = self.t
        # move
        norm = torch.clamp(torch.sqrt((a * a).sum(-1, keepdim=True)), min=1.0)
        q = self.q + c.step_size * a / norm
        q = torch.stack([q[..., 0].clamp(0.0, c.width), q[..., 1].clamp(0.0, c.height)], -1)
        self.q = q
        # reward: the information of the coming readings under the pre-step beliefs
        trow = self._rows(spec.target, q, self._tpat)
        hrow = self._rows(spec.hazard, q, self._hpat)
        if c.reward_mode == "mi":
            gain = self._gains(trow, hrow)
        else:
            gain = torch.zeros((E, N), dtype=dt, device=self.device)
            h_before = self.entropy()[:, :N]
        # sense
        u = uniform(self.seed, self._envs, self.episode, t, PURPOSE["sense"], (2, N))
        self.last_uniforms = u
        failed, z = sense(spec, q, self.targets, self.target_mask, self.hazards,
                          self.hazard_mask, u)
        slot = (t - 1).clamp(max=spec.max_cycles - 1)
        self.log_q[self._envs, :, slot] = q
        self.log_z[self._envs, :, slot] = z
        self.log_f[self._envs, :, slot] = failed
        # communicate (Alg. 1)
        base = spec.tensor(spec.base, torch.float64).expand(E, 1, 2)
        near = disk(torch.cat([q, base], dim=1), c.comm_radius)
        if c.comm_multihop:
            T = int(t.max())
            adj, d = route_multihop(self.arrived[..., :T] >= 0, self.log_f[..., :T], t, near,
                                    failed)
        else:
            adj, d = route(self.held, self.birth, t, near, failed)
        self.last_adjacency = adj
        self._record_arrivals(d, t)
        # incorporate
        self._incorporate(d, trow, hrow)
        if c.reward_mode == "mi":
            r = gain.clone()
        else:
            h_after = self.entropy()[:, :N]
            r = torch.where(failed, torch.zeros_like(gain), h_before - h_after)
        r = r - c.failure_penalty * failed.to(dt)
        if c.team_reward:
            r = r.mean(dim=1, keepdim=True).expand(E, N).clone()
        # replace
        self._replace(failed)
        self.last_failed = failed
        truncated = t >= c.max_cycles
        if c.terminate_on_confidence:
            terminated = (self.entropy()[:, :N] < c.confidence_entropy).all(dim=1)
        else:
            terminated = torch.zeros(E, dtype=torch.bool, device=self.device)
        obs = self._observe()
        done = truncated | terminated
        infos = self._infos(done)
        if self.autoreset and bool(done.any()):
            infos["final_observation"] = obs.clone()
            infos["_final_observation"] = done.clone()
            obs = self.reset_at(done)
        return obs, r, terminated, truncated, infos

    def _rows(self, grid, q: torch.Tensor, pattern: torch.Tensor) -> Rows:
        """Model rows at float64 positions, their values in the env's dtype."""
        rows = local_rows(grid, q, pattern)
        if rows.values.dtype != self.dtype:
            rows.values = rows.values.to(self.dtype)
        return rows

    def _gains(self, trow, hrow) -> torch.Tensor:
        N = self.n_robots
        p = self._window(self.P[:, :N], trow)
        r = self._window(self.R[:, :N], hrow)
        mu = torch.where(trow.cells >= 0, trow.values, torch.zeros_like(trow.values))
        p = torch.where(mu > 0, p, torch.zeros_like(p))
        return reading_information(self.rule, p, mu, r, hrow.values)

    @staticmethod
    def _window(belief: torch.Tensor, rows) -> torch.Tensor:
        return torch.gather(belief, 2, rows.cells.clamp(min=0))

    def _delivered_rows(self, d, trow: Rows, hrow: Rows):
        """Model rows of every delivered reading, as tables of distinct readings and the
        table row of each delivery: a reading of this step from the rows of the reward (the
        same position, computed once), an older one (a backlog) from one evaluation per
        distinct reading, however many nodes it reaches.

        Returns the target and hazard tables (:class:`Rows`), ``src (K,)`` the table row of
        each delivery, ``local`` each table row's index among its environment's readings
        (this step's: the sender; backlogs after them), ``env_r`` each table row's
        environment and ``R_e`` the most readings of an environment."""
        E, N, L = self.num_envs, self.n_robots, self.spec.max_cycles
        src = d.env * N + d.sender
        back = d.step != self.t[d.env]
        tab_t, tab_h = _flat(trow), _flat(hrow)
        rows = torch.arange(E * N, device=self.device)
        local = rows % N
        env_r = torch.div(rows, N, rounding_mode="floor")
        n_local = N
        if bool(back.any()):
            key = src[back] * L + (d.step[back] - 1)
            uk, inv = torch.unique(key, return_inverse=True)
            pos = self.log_q.view(E * N * L, 2)[uk]
            tab_t = _cat([tab_t, self._rows(self.spec.target, pos, self._tpat)])
            tab_h = _cat([tab_h, self._rows(self.spec.hazard, pos, self._hpat)])
            src = src.clone()
            src[back] = E * N + inv
            # backlog readings sorted by (env, sender, step): their rank within the env
            env_k = torch.div(uk, N * L, rounding_mode="floor")
            new_env = torch.ones_like(env_k, dtype=torch.bool)
            new_env[1:] = env_k[1:] != env_k[:-1]
            ar = torch.arange(uk.numel(), device=self.device)
            first = torch.cummax(torch.where(new_env, ar, torch.zeros_like(ar)), 0).values
            rank = ar - first
            local = torch.cat([local, N + rank])
            env_r = torch.cat([env_r, env_k])
            n_local = N + int(rank.max()) + 1
        return tab_t, tab_h, src, env_r, local, n_local

    def _reading_rows(self, env: torch.Tensor, sender: torch.Tensor, step: torch.Tensor,
                      grids: list) -> list[Rows]:
        """Rows on each ``(grid, pattern, this step's rows)`` of ``grids`` of the readings
        ``(env, sender, step)``: this step's from the given rows, older ones from ``log_q``."""
        E, N, L = self.num_envs, self.n_robots, self.spec.max_cycles
        src = env * N + sender
        back = step != self.t[env]
        tabs = [[_flat(rows)] for _, _, rows in grids]
        if bool(back.any()):
            key = src[back] * L + (step[back] - 1)
            uk, inv = torch.unique(key, return_inverse=True)
            pos = self.log_q.view(E * N * L, 2)[uk]
            for (grid, pattern, _), tab in zip(grids, tabs, strict=True):
                tab.append(self._rows(grid, pos, pattern))
            src = src.clone()
            src[back] = E * N + inv
        return [_take(tab, src) for tab in tabs]

    def _record_arrivals(self, d, t: torch.Tensor) -> None:
        """``arrived`` of this step's deliveries and notices (in the single env's batch order:
        own reading and notices by sender, then the exchange by sender and step)."""
        N = self.n_robots
        j = d.node - d.env * (N + 1)
        own = (j == d.sender) & (d.step == t[d.env])  # (a successor may get its predecessor's)
        self.arrived[d.env, j, d.sender, d.step - 1] = (2 * t[d.env] + (~own).to(t.dtype)
                                                       ).to(torch.int32)
        if d.notice_env.numel():
            nj = d.notice_node - d.notice_env * (N + 1)
            tn = t[d.notice_env]
            relayed = (d.notice_step != tn).to(t.dtype)  # multi-hop: in the exchange
            self.arrived[d.notice_env, nj, d.notice_sender, d.notice_step - 1] = (
                2 * tn + relayed).to(torch.int32)

    def _incorporate(self, d, trow: Rows, hrow: Rows) -> None:
        spec, c = self.spec, self.config
        zz = self.log_z[d.env, d.sender, d.step - 1]
        Pf = self.P.view(-1, spec.target.n_cells)
        Rf = self.R.view(-1, spec.hazard.n_cells)
        tabs = self._delivered_rows(d, trow, hrow)
        tab_t, tab_h, src = tabs[:3]
        readings = tabs[2:]
        # the kept global rasters follow every write of the updates
        rt, rh = (None if r is None else r.add for r in self._rasters)
        # hazards: every delivered reading is a no-event (f = 0); notices are events (the
        # failure site is this step's position: the reward's rows)
        self._quiet(Rf, self._scratch_h, spec.hazard, d, tab_h, readings, None, rh)
        if d.notice_env.numel():
            (nr,) = self._reading_rows(d.notice_env, d.notice_sender, d.notice_step,
                                       [(spec.hazard, self._hpat, hrow)])
            event_update(Rf, spec.hazard, d.notice_node, nr.ix0, nr.iy0, nr.cells, nr.values,
                         1.0 - c.p_f, on_change=rh)
        # the detections masked out rather than compacted (no copy of the quiet rows)
        self._quiet(Pf, self._scratch_t, spec.target, d, tab_t, readings, ~zz, rt)
        tr = _take([tab_t], src[zz])
        event_update(Pf, spec.target, d.node[zz], tr.ix0, tr.iy0, tr.cells, tr.values,
                     1.0 - c.p_fp, on_change=rt)

    def _quiet(self, belief, scratch, grid, d, tab: Rows, readings, mask,
               on_change=None) -> None:
        """The no-event update of ``belief`` (flat ``(nodes, m)``) by the deliveries ``d``
        (those of ``mask``): by readings (:func:`.update.quiet_update_by_readings`, one
        ``log1p`` per reading and a batched product with the deliveries) where the
        environments' reading-by-cell tables are no larger than the deliveries' windows and
        the model stays below 1 (finite logs), else per delivery; on grids of more than
        :data:`ROUNDS_RATIO` windows' cells in rounds (:func:`.update.quiet_update_in_rounds`;
        ``on_change``, the kept raster's ``add``, gets its writes: only grids in rounds keep
        one)."""
        src, env_r, local, n_local = readings
        E, M = self.num_envs, self.n_robots + 1
        K, w = src.numel(), tab.cells.shape[-1]
        if K == 0:
            return
        if _in_rounds(grid):
            k = src if mask is None else src[mask]
            tr = _take([tab], k)
            quiet_update_in_rounds(belief, d.node if mask is None else d.node[mask], tr.cells,
                                   tr.values, on_change)
            return
        if grid.peak < 1.0 and E * n_local * grid.n_cells <= K * w:
            quiet_update_by_readings(belief.view(E, M, grid.n_cells), env_r, local, n_local,
                                     tab.cells, tab.values, d.env, d.node - d.env * M,
                                     src, mask)
            return
        logs = torch.log1p(-tab.values)[src]
        tr = _take([tab], src)
        quiet_update(belief, scratch, d.node, tr.cells, tr.values, mask=mask, logs=logs)

    def _replace(self, failed: torch.Tensor) -> None:
        N = self.n_robots
        fm = failed[:, :, None]
        # copy the base's belief into the failed robots only (not a rewrite of every belief)
        fe, fi = torch.nonzero(failed, as_tuple=True)
        if fe.numel():
            self.P[fe, fi] = self.P[fe, N]
            self.R[fe, fi] = self.R[fe, N]
            self.arrived[fe, fi] = self.arrived[fe, N]
            for raster in self._rasters:
                if raster is not None:
                    raster.copy_nodes(fe, fi, N)
        base = self.spec.tensor(self.spec.base, torch.float64)
        self.q = torch.where(fm, base, self.q)
        self.incarnation += failed.to(torch.int64)
        self.failures += failed.to(torch.int64)
        self.birth = torch.where(failed, self.t[:, None], self.birth)
        replace(self.held, failed)

    # ---- observations and infos -----------------------------------------------------------
    def _observe(self) -> torch.Tensor:
        N = self.n_robots
        del N
        return observe(self.spec, self.P, self.R, self.q.to(self.dtype), self.t, self.birth,
                       self.obs_dtype,
                       tuple(None if r is None else r.value for r in self._rasters))

    def entropy(self) -> torch.Tensor:
        """``sum_j h(p_j)`` per node (robots, then the base), ``(E, N + 1)`` nats."""
        p = self.P
        lp = torch.log(p.clamp(min=1e-300, max=1.0))
        l1 = torch.log((1.0 - p).clamp(min=1e-300, max=1.0))
        return -(p * lp + (1.0 - p) * l1).sum(-1)

    def _infos(self, done: torch.Tensor) -> dict:
        N = self.n_robots
        infos = {"failed": self.last_failed.clone(), "failures": self.failures.clone(),
                 "n_true_targets": self.target_mask.sum(dim=1),
                 "comm_graph": self.last_adjacency.clone(), "position": self.q.clone()}
        if self.full_infos:
            infos["entropy"] = self.entropy()[:, :N]
            infos["expected_targets"] = self.P[:, :N].sum(-1)
        if self.metrics != "never":
            sel = done if self.metrics == "end" else torch.ones_like(done)
            ospa = torch.full((self.num_envs, N), float("nan"), dtype=torch.float64)
            gospa = ospa.clone()
            n_est = torch.full((self.num_envs, N), -1, dtype=torch.int64)
            if bool(sel.any()):
                idx = torch.nonzero(sel).reshape(-1)
                o, g, k = episode_metrics(self.config, self.P[idx, :N], self.targets[idx],
                                          self.target_mask[idx])
                ospa[idx.cpu()] = torch.as_tensor(o)
                gospa[idx.cpu()] = torch.as_tensor(g)
                n_est[idx.cpu()] = torch.as_tensor(k)
            infos["ospa"] = ospa.to(self.device)
            infos["gospa"] = gospa.to(self.device)
            infos["n_map_targets"] = n_est.to(self.device)
            infos["metrics_mask"] = sel.clone()
        return infos
