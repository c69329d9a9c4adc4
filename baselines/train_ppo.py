"""Train a parameter-shared PPO policy (stable-baselines3) on ``hazard_search_v0``.

Example::

    OMP_NUM_THREADS=1 python -m baselines.train_ppo --total-timesteps 200000 --seed 0 \\
        --out out/ppo

Every robot is one slot of a vectorized env (:class:`agents.ppo.ParallelEnvVecEnv`), so one
actor-critic acts for all robots from their own observations.  The script reads top to bottom:
arguments, seeding, the envs (training env with ``VecMonitor`` + ``VecNormalize``), the model,
callbacks (periodic checkpoints and task evaluation, the learning curve), ``learn``, save.

It writes into ``--out``:

- ``policy.json``, ``policy.pt``, ``normalization.npz``, ``config.json`` (the config the model
  was trained on), ``meta.json`` (arguments, steps, wall time): data files, load with
  ``agents.ppo.PPOPolicy.load(DIR)`` or evaluate with ``python -m baselines.evaluate
  --policies ppo:DIR``;
- ``model.zip``, ``vecnormalize.pkl``: SB3's own files (pickles, trusted: only ``--init-from``
  reads them);
- ``best/``: the same files for the checkpoint with the lowest periodic-evaluation final OSPA;
- ``progress.csv`` (one row per rollout), ``evals.csv`` (one row per evaluation) and
  ``learning_curve.png``;
- ``checkpoints/`` (``ppo_<steps>_steps.zip`` with its ``VecNormalize`` statistics) and, with
  ``--tensorboard``, ``tb/``.

Steps are agent-steps: one env step of ``n`` robots is ``n`` timesteps.
"""

from __future__ import annotations

import argparse
import ast
import csv
import dataclasses
import inspect
import json
import random
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import torch
from stable_baselines3 import PPO
from stable_baselines3.common.callbacks import BaseCallback, CallbackList, CheckpointCallback
from stable_baselines3.common.vec_env import VecMonitor, VecNormalize

from agents.ppo import (
    MODEL_FILE,
    POLICY_FILE,
    VECNORM_FILE,
    WEIGHTS_FILE,
    ParallelEnvVecEnv,
    PPOPolicy,
    RasterFeaturesExtractor,
    layout_spec,
    save_policy_dir,
)
from hazard_search_env.core.config import HazardSearchConfig
from hazard_search_env.env.parallel import HazardSearchParallelEnv

from .common import parse_overrides, run_episode, scenario_name
from .progress import progress

#: Training worlds are drawn from seeds ``seed + TRAIN_SEED_OFFSET + k`` so that they never
#: coincide with the evaluation harness's seeds ``0..N-1``.
TRAIN_SEED_OFFSET = 1_000_000


@dataclass
class Args:
    """Arguments of ``python -m baselines.train_ppo`` (each field is a ``--flag``)."""

    total_timesteps: int = 200_000
    """total agent-steps to train for (one env step of n robots is n agent-steps)"""
    seed: int = 0
    """seed of PPO, torch, numpy and the training envs"""
    out: str = "out/ppo"
    """output directory for the model, its statistics, config, curves and checkpoints"""
    scenario: str = "paper"
    """the preset the env config starts from (paper, large, or a registered scenario); --config
    overrides apply on top"""
    config: list[str] = field(default_factory=list)
    """env config overrides KEY=VALUE (as in baselines.evaluate); the periodic evaluation and
    the saved config use them too"""
    quick: bool = False
    """use the evaluation harness's tiny --quick world (for tests)"""
    train_shared_belief: bool = False
    """train on the centralized shared-belief variant (faster steps); evaluation still runs the
    config as given"""
    init_from: str = ""
    """continue from a saved training directory (its model.zip and vecnormalize.pkl, which are
    unpickled: a directory you trust); the network arguments below are then taken from it"""
    policy: str = "mlp"
    """network: 'mlp' (MLP over the flat observation) or 'cnn' (agents.ppo.RasterFeaturesExtractor
    over the named rasters, then an MLP)"""
    net_arch: list[int] = field(default_factory=lambda: [128, 128])
    """hidden layer sizes of the policy and value MLPs (not shared)"""
    n_envs: int = 1
    """env copies; each contributes n_robots slots to the vectorized env"""
    n_steps: int = 256
    """steps per slot per rollout (rollout size = n_steps * n_envs * n_robots)"""
    batch_size: int = 256
    """minibatch size of the PPO update"""
    n_epochs: int = 10
    """epochs over each rollout"""
    learning_rate: float = 3e-4
    """Adam learning rate (constant)"""
    gamma: float = 0.99
    """discount factor (also used by VecNormalize's return estimate)"""
    gae_lambda: float = 0.95
    """GAE lambda"""
    clip_range: float = 0.2
    """PPO clipping parameter"""
    ent_coef: float = 0.0
    """entropy bonus coefficient"""
    vf_coef: float = 0.5
    """value loss coefficient"""
    max_grad_norm: float = 0.5
    """gradient clipping norm"""
    log_std_init: float = -0.5
    """initial log standard deviation of the Gaussian policy (actions are clipped to [-1, 1])"""
    norm_obs: bool = True
    """normalize observations with running statistics (VecNormalize); saved next to the model"""
    norm_reward: bool = True
    """scale rewards by a running estimate of the discounted return's standard deviation"""
    clip_obs: float = 10.0
    """clip normalized observations to +-clip_obs"""
    eval_freq: int = 25_000
    """evaluate every this many agent-steps (0: never); on the config as given, deterministic"""
    eval_episodes: int = 2
    """episodes per periodic evaluation"""
    eval_seed: int = 10_000
    """seed of the first evaluation episode (the harness uses 0..N-1)"""
    checkpoint_freq: int = 50_000
    """save a checkpoint every this many agent-steps (0: never)"""
    torch_threads: int = 1
    """torch.set_num_threads (one thread: deterministic and fastest for this small network)"""
    tensorboard: bool = False
    """also log to TensorBoard under OUT/tb (needs the tensorboard package)"""
    progress_bar: bool = True
    """show progress (a rich bar in a terminal, plain lines under a pipe or in a log)"""
    verbose: int = 0
    """SB3 verbosity (0: quiet, 1: rollout/train tables)"""


# ---- command line -------------------------------------------------------------------------------
def _field_docs(cls) -> dict[str, str]:
    """The docstring under each field of a dataclass (cleanrl/tyro style), read from its source."""
    docs: dict[str, str] = {}
    body = ast.parse(inspect.getsource(cls)).body[0].body
    for node, nxt in zip(body, body[1:], strict=False):
        if (isinstance(node, ast.AnnAssign) and isinstance(node.target, ast.Name)
                and isinstance(nxt, ast.Expr) and isinstance(nxt.value, ast.Constant)):
            docs[node.target.id] = " ".join(str(nxt.value.value).split())
    return docs


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        description="Train a parameter-shared PPO policy (stable-baselines3).",
        epilog="writes OUT/policy.json, OUT/policy.pt, OUT/normalization.npz, OUT/config.json, "
               "OUT/meta.json, OUT/model.zip and OUT/vecnormalize.pkl (for --init-from), "
               "OUT/best/, OUT/progress.csv, OUT/evals.csv, OUT/learning_curve.png and "
               "OUT/checkpoints/ (OUT/tb/ with --tensorboard); evaluate with: hazard-search "
               "evaluate --policies ppo:OUT",
        formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    docs = _field_docs(Args)
    defaults = Args()
    for f in dataclasses.fields(Args):
        flag = "--" + f.name.replace("_", "-")
        default = getattr(defaults, f.name)
        help_ = docs.get(f.name, "")
        if isinstance(default, bool):
            p.add_argument(flag, action=argparse.BooleanOptionalAction, default=default,
                           help=help_)
        elif isinstance(default, list):
            kind = int if f.name == "net_arch" else str
            metavar = "N" if kind is int else "KEY=VALUE"
            p.add_argument(flag, nargs="*", type=kind, default=default, metavar=metavar,
                           help=help_)
        elif f.name == "scenario":
            p.add_argument(flag, type=scenario_name, default=default, metavar="NAME", help=help_)
        else:
            p.add_argument(flag, type=type(default), default=default, help=help_)
    return p


def parse_args(argv: list[str] | None = None) -> Args:
    ns = build_parser().parse_args(argv)
    return Args(**vars(ns))


# ---- configs ------------------------------------------------------------------------------------
def make_configs(args: Args) -> tuple[HazardSearchConfig, HazardSearchConfig]:
    """``(train_config, eval_config)``: the config as given (evaluation), and the training env's
    (with ``shared_belief`` if asked, OSPA only at the episode's last step)."""
    from .common import QUICK

    overrides = parse_overrides(args.config, scenario=args.scenario)
    if args.quick:
        overrides = {**QUICK, "max_cycles": 25, **overrides}
    eval_config = HazardSearchConfig.from_scenario(args.scenario, **overrides)
    train_config = eval_config.replace(metrics_every=eval_config.max_cycles)
    if args.train_shared_belief:
        train_config = train_config.replace(shared_belief=True)
    return train_config, eval_config


# ---- callbacks ----------------------------------------------------------------------------------
class CurveCallback(BaseCallback):
    """Per rollout: steps, wall time, mean return and final OSPA of the training episodes that
    ended in it; per ``eval_freq`` agent-steps: deterministic episodes on ``eval_config`` with
    the current network and normalization (mean final OSPA, failures, return), keeping the best
    model (lowest final OSPA) in ``OUT/best``.  Writes ``progress.csv`` and ``evals.csv``."""

    def __init__(self, args: Args, eval_config: HazardSearchConfig,
                 train_config: HazardSearchConfig, out: Path) -> None:
        super().__init__()
        self.args = args
        self.eval_config = eval_config
        self.train_config = train_config
        self.out = out
        self.rows: list[dict] = []
        self.evals: list[dict] = []
        self._returns: list[float] = []
        self._ospa: list[float] = []
        self._next_eval = args.eval_freq if args.eval_freq > 0 else None
        self._best = np.inf
        self._t0 = time.perf_counter()

    def _on_step(self) -> bool:
        for done, info in zip(self.locals["dones"], self.locals["infos"], strict=True):
            if done:
                if "episode" in info:
                    self._returns.append(float(info["episode"]["r"]))
                if "ospa" in info:
                    self._ospa.append(float(info["ospa"]))
        if self._next_eval is not None and self.num_timesteps >= self._next_eval:
            self._next_eval += self.args.eval_freq
            self.evaluate()
        return True

    def _on_rollout_end(self) -> None:
        self.rows.append({
            "timesteps": self.num_timesteps,
            "wall_s": round(time.perf_counter() - self._t0, 2),
            "episodes": len(self._returns) // max(self.train_config.n_robots, 1),
            "train_return": float(np.mean(self._returns)) if self._returns else "",
            "train_final_ospa": float(np.mean(self._ospa)) if self._ospa else "",
        })
        if self._returns:
            self.logger.record("hazard/train_final_ospa", float(np.mean(self._ospa)))
        self._returns, self._ospa = [], []
        self.write()

    def evaluate(self) -> dict:
        venv = self.model.get_env()
        vecnorm = venv if isinstance(venv, VecNormalize) else None
        policy = PPOPolicy.from_vecnormalize(self.model, vecnorm, config=self.train_config)
        ospa, fails = [], []
        for i in range(self.args.eval_episodes):
            res, _ = run_episode(self.eval_config, policy, self.args.eval_seed + i)
            ospa.append(float(res.ospa[-1].mean()))
            fails.append(res.failures)
        row = {"timesteps": self.num_timesteps,
               "wall_s": round(time.perf_counter() - self._t0, 2),
               "eval_final_ospa": float(np.mean(ospa)), "eval_failures": float(np.mean(fails))}
        self.evals.append(row)
        self.logger.record("hazard/eval_final_ospa", row["eval_final_ospa"])
        self.logger.record("hazard/eval_failures", row["eval_failures"])
        if row["eval_final_ospa"] < self._best:
            self._best = row["eval_final_ospa"]
            save_policy_dir(self.out / "best", self.model, vecnorm, self.train_config,
                            meta={"timesteps": self.num_timesteps, **row})
        self.write()
        return row

    def write(self) -> None:
        for name, rows in (("progress.csv", self.rows), ("evals.csv", self.evals)):
            if rows:
                with open(self.out / name, "w", newline="") as fh:
                    w = csv.DictWriter(fh, fieldnames=list(rows[0]))
                    w.writeheader()
                    w.writerows(rows)


def _smooth(y: list[float], window: int = 15) -> np.ndarray:
    """Trailing moving average (shorter at the start)."""
    y = np.asarray(y, dtype=float)
    c = np.cumsum(np.insert(y, 0, 0.0))
    n = np.minimum(np.arange(1, y.size + 1), window)
    return (c[1:] - c[np.arange(1, y.size + 1) - n]) / n


def plot_learning_curve(rows: list[dict], evals: list[dict], path: Path, title: str,
                        window: int = 15) -> None:
    """Training return and final OSPA (training episodes, raw and a ``window``-rollout moving
    average, and the periodic deterministic evaluations) over agent-steps."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (ax0, ax1) = plt.subplots(1, 2, figsize=(10, 3.8), dpi=110)
    for ax, key, label in ((ax0, "train_return", "episode return per robot (raw reward)"),
                           (ax1, "train_final_ospa", "final OSPA (m), mean over robots")):
        pts = [r for r in rows if r[key] != ""]
        if pts:
            x = [r["timesteps"] for r in pts]
            y = [float(r[key]) for r in pts]
            ax.plot(x, y, lw=0.6, alpha=0.35, color="C0")
            ax.plot(x, _smooth(y, window), lw=1.8, color="C0",
                    label=f"training episodes ({window}-rollout mean)")
        ax.set_xlabel("agent-steps")
        ax.set_ylabel(label)
    if evals:
        ax1.plot([r["timesteps"] for r in evals], [r["eval_final_ospa"] for r in evals], "o-",
                 color="C1", label="periodic evaluation (deterministic)")
    ax0.set_title("training return")
    ax1.set_title("final OSPA")
    for ax in (ax0, ax1):
        if ax.get_legend_handles_labels()[0]:
            ax.legend(fontsize=8)
    fig.suptitle(title, fontsize=9)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


class ProgressCallback(BaseCallback):
    """The agent-steps done, through :func:`baselines.progress.progress` (instead of SB3's
    tqdm bar): a rich bar in a terminal, plain lines elsewhere."""

    def __init__(self, total: int) -> None:
        super().__init__()
        self.total = int(total)
        self._ctx = None
        self._tracker = None
        self._last = 0

    def _on_training_start(self) -> None:
        self._ctx = progress("PPO", self.total, "agent-steps")
        self._tracker = self._ctx.__enter__()
        self._last = self.model.num_timesteps

    def _on_step(self) -> bool:
        done = self.model.num_timesteps
        self._tracker.advance(done - self._last)
        self._last = done
        return True

    def _on_training_end(self) -> None:
        if self._ctx is not None:
            self._ctx.__exit__(None, None, None)
            self._ctx = None


# ---- training -----------------------------------------------------------------------------------
def train(args: Args) -> PPO:
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    train_config, eval_config = make_configs(args)

    # seeding: python, numpy and torch here; PPO(seed=) seeds them again, the action space and
    # the envs (through ParallelEnvVecEnv.seed); one thread keeps the run deterministic
    random.seed(args.seed)
    np.random.seed(args.seed)  # noqa: NPY002 (SB3 draws from the legacy global generator)
    torch.manual_seed(args.seed)
    torch.set_num_threads(args.torch_threads)

    venv = ParallelEnvVecEnv(
        [lambda: HazardSearchParallelEnv(train_config) for _ in range(args.n_envs)],
        seed_offset=TRAIN_SEED_OFFSET,
    )
    venv = VecMonitor(venv)
    venv = VecNormalize(venv, norm_obs=args.norm_obs, norm_reward=args.norm_reward,
                        clip_obs=args.clip_obs, gamma=args.gamma)

    policy_kwargs: dict = {"net_arch": {"pi": list(args.net_arch), "vf": list(args.net_arch)},
                           "log_std_init": args.log_std_init}
    if args.policy == "cnn":
        policy_kwargs["features_extractor_class"] = RasterFeaturesExtractor
        policy_kwargs["features_extractor_kwargs"] = {"layout": layout_spec(train_config)}
    elif args.policy != "mlp":
        raise ValueError(f"policy must be 'mlp' or 'cnn', got {args.policy!r}")
    tb = None
    if args.tensorboard:
        try:
            import tensorboard  # noqa: F401
        except ImportError as err:
            raise SystemExit("--tensorboard needs the tensorboard package "
                             "(pip install tensorboard)") from err
        tb = str(out / "tb")
    hyper = dict(learning_rate=args.learning_rate, n_steps=args.n_steps,
                 batch_size=args.batch_size, n_epochs=args.n_epochs, gamma=args.gamma,
                 gae_lambda=args.gae_lambda, clip_range=args.clip_range, ent_coef=args.ent_coef,
                 vf_coef=args.vf_coef, max_grad_norm=args.max_grad_norm, tensorboard_log=tb,
                 seed=args.seed, device="cpu", verbose=args.verbose)
    if args.init_from:  # continue training: saved weights and normalization, new hyper-parameters
        init = Path(args.init_from)
        venv = VecNormalize.load(str(init / VECNORM_FILE), venv.venv)
        venv.training, venv.norm_reward = True, args.norm_reward
        model = PPO.load(init / MODEL_FILE, env=venv, **hyper)  # _setup_model re-seeds
    else:
        model = PPO("MlpPolicy", venv, policy_kwargs=policy_kwargs, **hyper)

    curve = CurveCallback(args, eval_config, train_config, out)
    callbacks = [curve]
    if args.progress_bar:
        callbacks.append(ProgressCallback(args.total_timesteps))
    if args.checkpoint_freq > 0:
        callbacks.append(CheckpointCallback(
            save_freq=max(args.checkpoint_freq // venv.num_envs, 1),
            save_path=str(out / "checkpoints"), name_prefix="ppo", save_vecnormalize=True))
    t0 = time.perf_counter()
    model.learn(total_timesteps=args.total_timesteps, callback=CallbackList(callbacks),
                progress_bar=False)  # ProgressCallback: the scripts' one progress display
    wall = time.perf_counter() - t0
    if args.eval_freq > 0 and (not curve.evals or curve.evals[-1]["timesteps"]
                               != model.num_timesteps):
        curve.evaluate()
    curve.write()

    meta = {"args": dataclasses.asdict(args), "timesteps": model.num_timesteps,
            "wall_time_s": round(wall, 1), "eval_config": eval_config.to_dict(),
            "command": "python -m baselines.train_ppo " + " ".join(sys.argv[1:]),
            "versions": {"stable_baselines3": _version("stable_baselines3"),
                         "torch": torch.__version__, "numpy": np.__version__}}
    save_policy_dir(out, model, venv, train_config, meta=meta)
    title = (f"PPO ({args.policy}), seed {args.seed}, {model.num_timesteps} agent-steps, "
             f"{wall / 60:.1f} min")
    plot_learning_curve(curve.rows, curve.evals, out / "learning_curve.png", title)
    venv.close()
    return model


def _version(module: str) -> str:
    from importlib.metadata import version

    return version(module.replace("_", "-"))


def main(argv: list[str] | None = None) -> PPO:
    args = parse_args(argv)
    model = train(args)
    print(json.dumps({"out": args.out, "timesteps": model.num_timesteps}))
    out = Path(args.out)
    print(f"wrote {out / POLICY_FILE}, {out / WEIGHTS_FILE}, {out / MODEL_FILE}, "
          f"{out / VECNORM_FILE}, {out / 'config.json'}, "
          f"{out / 'meta.json'}, {out / 'learning_curve.png'}, {out / 'progress.csv'} (and "
          f"best/, checkpoints/); evaluate with: hazard-search evaluate --policies ppo:{out}")
    return model


if __name__ == "__main__":
    from .cli import script_main

    raise SystemExit(script_main(main, "baselines.train_ppo"))
