"""The factored belief against the exact filter on the paper's world, on the same readings.

For each seed, an episode of the paper scenario runs with the exact belief and a policy
(``--policy``, default ``random``); every step's readings (all robots', as a team belief would
get them) go to an exact belief and to a factored belief of the same config.  After every step
the two are compared on what they share:

* hazard marginals ``P(k in H)`` on the common 8 x 8 hazard grid (max and mean absolute
  difference);
* target maps: expected targets per cell of the 8 x 8 observation grid (max absolute
  difference) and ``E|X|``;
* the information ``I[X; z]`` of a reading at every robot's position (eq. 6, failures
  marginalized), relative difference where the exact value is above 1e-3 nats;
* the joint information ``I[X; z_i, z_j]`` of every pair of robots whose footprints overlap
  (eq. 18), relative difference likewise;
* for pairs that share a hazard cell: the shared hazard's correlation ``TC[Z | X]`` (which
  :func:`~hazard_search_env.factored_mi.clique_information` now computes for pairs) and its
  cheap upper bound ``TC[W]``, each relative to ``I_fact = I - TC`` (the value without it);
* every step, all robots as one clique: where a group of 3 or more robots shares hazard cells
  (its ``TC[Z | X]`` is omitted), the certificate ``B`` of
  :func:`~hazard_search_env.factored_mi.clique_information_with_bound` relative to the value;
* the final OSPA of each belief's estimate.

Prints a table (means over seeds of the per-episode mean / final values) and writes it to
``--out``.  Seeds 9000-9999 are reserved for acceptance runs and refused.

Run: ``python -m baselines.validate_factored --seeds 20``.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from hazard_search_env.beliefs.exact import information
from hazard_search_env.beliefs.exact.belief import ExactBelief
from hazard_search_env.beliefs.factored import information as factored_mi
from hazard_search_env.beliefs.factored.belief import FactoredBelief
from hazard_search_env.core.config import HazardSearchConfig
from hazard_search_env.core.metrics import ospa_and_gospa
from hazard_search_env.env.observation import GLOBAL_SHAPE, PixelGrid
from hazard_search_env.env.parallel import HazardSearchParallelEnv

from .common import add_env_options, check_policy_spec, env_config, make_policy

RESERVED = range(9000, 10000)


def compare_episode(config: HazardSearchConfig, spec: str, seed: int) -> dict:
    """One episode's comparison (see the module docstring)."""
    env = HazardSearchParallelEnv(config)
    obs, _ = env.reset(seed=seed)
    policy = make_policy(spec)
    policy.reset(seed)
    exact = ExactBelief(config)
    fact = FactoredBelief(config.replace(belief="factored"))
    grid = PixelGrid((0.0, 0.0), (config.width / GLOBAL_SHAPE[0],
                                  config.height / GLOBAL_SHAPE[1]), GLOBAL_SHAPE)
    haz_max, haz_mean, map_max, card, mi_rel, mi_abs = [], [], [], [], [], []
    pair_rel, tc_share, tc_exact, cert = [], [], [], []
    while env.agents:
        acts = policy.act({a: env.view(a) for a in obs}, obs)
        obs, *_ = env.step(acts)
        exact.incorporate(env.last_readings)
        fact.incorporate(env.last_readings)
        dh = np.abs(exact.hazard_occupancy() - fact.hazard_occupancy())
        haz_max.append(dh.max())
        haz_mean.append(dh.mean())
        map_max.append(np.abs(exact.coarse_maps(grid)[0] - fact.coarse_maps(grid)[0]).max())
        card.append(fact.expected_targets() - exact.expected_targets())
        q_next = env.world.positions
        for q in q_next:
            ie, i_f = exact.information(q), fact.information(q)
            mi_abs.append(abs(i_f - ie))
            if ie > 1e-3:
                mi_rel.append(abs(i_f - ie) / ie)
        mu_e, al_e = exact.mu(q_next), exact.alpha(q_next)
        t, h = exact.targets, exact.hazards
        for i in range(len(q_next)):
            for j in range(i + 1, len(q_next)):
                if not np.any((mu_e[i] > 0) & (mu_e[j] > 0)):
                    continue
                pe = information.mutual_information(
                    t.sets, t.probs, h.sets, h.probs, mu_e[[i, j]], al_e[[i, j]],
                    p_fp=config.p_fp, p_f=config.p_f)
                pf, tcw, tcz = _factored_pair(fact, q_next[[i, j]])
                if pe > 1e-3:
                    pair_rel.append(abs(pf - pe) / pe)
                i_fact = pf - tcz
                if tcw > 0.0 and i_fact > 1e-3:
                    tc_share.append(tcw / i_fact)
                    tc_exact.append(tcz / i_fact)
        low, bound = _factored_clique(fact, q_next)
        if bound > 0.0 and low > 1e-3:  # a group of 3+ robots shares hazards: TC omitted
            cert.append(bound / low)
    truth = env.world.targets
    return {
        "seed": seed,
        "hazard_max": float(np.mean(haz_max)), "hazard_mean": float(np.mean(haz_mean)),
        "map_max": float(np.mean(map_max)), "card_diff": float(np.mean(card)),
        "mi_rel": float(np.median(mi_rel)) if mi_rel else float("nan"),
        "mi_abs": float(np.mean(mi_abs)),
        "pair_rel": float(np.median(pair_rel)) if pair_rel else float("nan"),
        "tc_share": float(np.median(tc_share)) if tc_share else float("nan"),
        "tc_exact": float(np.median(tc_exact)) if tc_exact else float("nan"),
        "tc_exact_max": float(np.max(tc_exact)) if tc_exact else float("nan"),
        "tc_pairs": len(tc_share),
        "cert_n": len(cert),
        "cert_med": float(np.median(cert)) if cert else float("nan"),
        "cert_ok": float(np.mean(np.array(cert) <= 1e-6)) if cert else float("nan"),
        "cert_max": float(np.max(cert)) if cert else float("nan"),
        "ospa_exact": float(ospa_and_gospa(exact.map_positions(), truth)[0]),
        "ospa_factored": float(ospa_and_gospa(fact.map_positions(), truth)[0]),
    }


def _clique_rows(belief: FactoredBelief, q: np.ndarray):
    """``p, r, mu, alpha`` of the robots at ``q (n, 2)`` on the cells their footprints touch."""
    t_rows, h_rows = belief.target_rows(q), belief.hazard_rows(q)
    t_lab = np.unique(t_rows.cells[(t_rows.cells >= 0) & (t_rows.values > 0)])
    h_lab = np.unique(h_rows.cells[(h_rows.cells >= 0) & (h_rows.values > 0)])
    return (belief.target_occupancy()[t_lab], belief.hazard_occupancy()[h_lab],
            belief.mu(q)[:, t_lab], belief.alpha(q)[:, h_lab])


def _factored_pair(belief: FactoredBelief, q: np.ndarray) -> tuple[float, float, float]:
    """``I[X; z_i, z_j]`` of two robots at ``q (2, 2)`` under a factored belief (exact: a pair
    is within ``TC_MAX_ROBOTS``), the bound ``TC[W]`` and the shared hazard's ``TC[Z | X]``."""
    c = belief.config
    p, r, mu, alpha = _clique_rows(belief, q)
    kw = {"p_fp": c.p_fp, "p_f": c.p_f}
    pair = factored_mi.clique_information(p, r, mu, alpha, **kw)
    tc, _ = factored_mi.total_correlation(p, r, mu, alpha, **kw)
    return pair, factored_mi.hazard_correlation_bound(r, alpha, p_f=c.p_f), tc


def _factored_clique(belief: FactoredBelief, q: np.ndarray) -> tuple[float, float]:
    """``clique_information_with_bound`` of all robots at ``q (n, 2)`` as one clique: the value
    ``L`` and the certificate ``B`` (``L <= I <= L + B``; ``B > 0`` only when a group of more
    than ``TC_MAX_ROBOTS`` robots shares hazard cells, whose ``TC[Z | X]`` ``L`` omits)."""
    c = belief.config
    return factored_mi.clique_information_with_bound(*_clique_rows(belief, q), p_fp=c.p_fp,
                                                     p_f=c.p_f)


COLUMNS = (("hazard_max", "largest difference of P(k in H)"),
           ("hazard_mean", "mean difference of P(k in H)"),
           ("map_max", "largest difference of targets per 2.5 m pixel"),
           ("card_diff", "E[#X] factored minus exact"),
           ("mi_rel", "median relative difference of I[X; z]"),
           ("mi_abs", "mean difference of I[X; z] (nats)"),
           ("pair_rel", "median relative difference of I[X; z_i, z_j] (overlapping pairs)"),
           ("tc_share", "median TC[W] / I_fact (pairs sharing a hazard cell)"),
           ("tc_exact", "median TC[Z \\| X] / I_fact (same pairs)"),
           ("tc_exact_max", "largest TC[Z \\| X] / I_fact (same pairs)"),
           ("tc_pairs", "pairs sharing a hazard cell (per episode)"),
           ("cert_n", "steps whose all-robot clique has a hazard-sharing group of 3+ (TC omitted)"),
           ("cert_med", "median certificate B / I of those cliques (I <= L + B)"),
           ("cert_ok", "share of those cliques certified to 1e-6 relative"),
           ("cert_max", "largest certificate B / I"),
           ("ospa_exact", "final OSPA exact (m)"), ("ospa_factored", "final OSPA factored (m)"))


def table(rows: list[dict]) -> str:
    lines = ["| quantity (per-step mean, over seeds) | mean | max over seeds |", "|---|---|---|"]
    for key, name in COLUMNS:
        v = np.array([r[key] for r in rows], dtype=float)
        lines.append(f"| {name} | {np.nanmean(v):.4g} | {np.nanmax(v):.4g} |")
    return "\n".join(lines)


def main(argv=None) -> str:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--policy", default="random", help="policy spec driving the episodes")
    p.add_argument("--seeds", type=int, default=20)
    p.add_argument("--seed-offset", type=int, default=0)
    p.add_argument("--steps", type=int, default=None, help="episode length (max_cycles)")
    p.add_argument("--out", default="out/validate_factored")
    add_env_options(p)
    args = p.parse_args(argv)
    check_policy_spec(args.policy)
    seeds = list(range(args.seed_offset, args.seed_offset + args.seeds))
    if any(s in RESERVED for s in seeds):
        raise ValueError("seeds 9000-9999 are reserved for acceptance runs")
    extra = {} if args.steps is None else {"max_cycles": args.steps}
    config = env_config(args, **extra)
    rows = [compare_episode(config, args.policy, s) for s in seeds]
    text = (f"Factored vs exact belief on the same readings: {args.scenario} scenario, policy "
            f"{args.policy}, seeds {seeds[0]}..{seeds[-1]}, {config.max_cycles} steps\n\n"
            + table(rows))
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    (out / "validation.md").write_text(text + "\n")
    print(text)
    return text


if __name__ == "__main__":
    from .cli import script_main

    raise SystemExit(script_main(main, "baselines.validate_factored"))
