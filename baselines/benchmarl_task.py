"""A BenchMARL task for the hazard search: one task per shipped scenario, on the batched
simulator (``backend="vector"``, ``vector.torchrl_env.HazardSearchTorchRLEnv``, ``num_envs``
episodes in one env) or on the PettingZoo ``ParallelEnv`` (``backend="parallel"``,
through TorchRL's ``PettingZooWrapper``; BenchMARL stacks ``num_envs`` of them in a
``SerialEnv``).

One agent group ``"agents"`` of every robot (shared parameters by default), continuous actions
in ``[-1, 1]^2``, the per-robot rewards of the env; no global state (MAPPO's critic sees every
robot's observation).  The task's config is ``backend`` plus any field of
:class:`~hazard_search_env.core.config.HazardSearchConfig` (``max_cycles``, ``n_robots``,
``comm_multihop``, ...); the vector backend forces ``belief="factored"``.

Needs BenchMARL 1.5 (torchrl < 0.12, its own venv: ``make venv-benchmarl``)::

    from benchmarl.algorithms import MappoConfig
    from benchmarl.experiment import Experiment, ExperimentConfig
    from benchmarl.models.mlp import MlpConfig
    from baselines.benchmarl_task import HazardSearchTask

    task = HazardSearchTask.PAPER.get_task({"backend": "vector", "max_cycles": 100})
    Experiment(task=task, algorithm_config=MappoConfig.get_from_yaml(),
               model_config=MlpConfig.get_from_yaml(), seed=0,
               config=ExperimentConfig.get_from_yaml()).run()

or ``hazard-search train-benchmarl --algorithm mappo --scenario paper --iterations 10``
(:mod:`baselines.train_benchmarl`).
"""

from __future__ import annotations

import copy
import enum
from collections.abc import Callable
from typing import TYPE_CHECKING, Any

from hazard_search_env.core.config import HazardSearchConfig

if TYPE_CHECKING:
    from torchrl.data import Composite
    from torchrl.envs import EnvBase

__all__ = ["ALGORITHMS", "BACKENDS", "HAVE_BENCHMARL", "NEEDS", "HazardSearchClass",
           "HazardSearchTask", "experiment"]

BACKENDS = ("vector", "parallel")
ALGORITHMS = ("mappo", "ippo")
NEEDS = ("BenchMARL 1.5 (torchrl < 0.12) is not installed here: make venv-benchmarl builds "
         ".venv-benchmarl (docs/integrations.md, BenchMARL)")

try:
    from benchmarl.environments.common import Task, TaskClass

    HAVE_BENCHMARL = True
except ImportError:  # the module still imports (and names what to install) without BenchMARL
    HAVE_BENCHMARL = False

    class TaskClass:  # type: ignore[no-redef]
        """Stands in for BenchMARL's ``TaskClass``: constructing a task raises."""

        def __init__(self, name: str, config: dict | None) -> None:
            raise ImportError(NEEDS)

    class Task(enum.Enum):  # type: ignore[no-redef]
        """Stands in for BenchMARL's ``Task`` enum (members numbered as it numbers them)."""

        def __new__(cls, *args):
            obj = object.__new__(cls)
            obj._value_ = len(cls.__members__) + 1
            return obj

        @staticmethod
        def associated_class():
            raise NotImplementedError

        def get_task(self, config: dict | None = None):
            if config is None:
                return self.get_from_yaml()
            return self.associated_class()(name=self.name, config=config)



class HazardSearchClass(TaskClass):
    """The hazard search as a BenchMARL ``TaskClass`` (module docstring); ``name`` is the
    scenario's, upper case with ``_`` (``SPARSE_COMMS`` is ``sparse-comms``)."""

    def _split(self) -> tuple[str, dict[str, Any]]:
        config = copy.deepcopy(self.config or {})
        backend = config.pop("backend", "vector")
        if backend not in BACKENDS:
            raise ValueError(f"backend must be one of {BACKENDS}, got {backend!r}")
        if backend == "vector":
            config["belief"] = "factored"
        return backend, config

    @property
    def scenario(self) -> str:
        return self.name.lower().replace("_", "-")

    def hazard_config(self) -> HazardSearchConfig:
        """The env's validated config."""
        _, fields = self._split()
        return HazardSearchConfig.from_scenario(self.scenario, **fields)

    def get_env_fun(self, num_envs: int, continuous_actions: bool, seed: int | None,
                    device) -> Callable[[], EnvBase]:
        backend, fields = self._split()
        scenario = self.scenario
        self.hazard_config()  # refuse a bad field now, not in a collector
        if backend == "vector":
            from hazard_search_env.vector.torchrl_env import HazardSearchTorchRLEnv

            return lambda: HazardSearchTorchRLEnv(num_envs, scenario, device=device, seed=seed,
                                                  **fields)

        def parallel() -> EnvBase:
            from torchrl.envs.libs.pettingzoo import PettingZooWrapper

            from hazard_search_env.env.parallel import HazardSearchParallelEnv

            env = HazardSearchParallelEnv(scenario=scenario, **fields)
            return PettingZooWrapper(env=env, group_map={"agents": list(env.possible_agents)},
                                     use_mask=False, categorical_actions=False, seed=seed,
                                     device=device)

        return parallel

    def supports_continuous_actions(self) -> bool:
        return True

    def supports_discrete_actions(self) -> bool:
        return False

    def has_render(self, env: EnvBase) -> bool:
        return False

    def max_steps(self, env: EnvBase) -> int:
        return self.hazard_config().max_cycles

    def group_map(self, env: EnvBase) -> dict[str, list[str]]:
        return {"agents": list(self.hazard_config().agents)}

    def _only(self, env: EnvBase, key: str) -> Composite | None:
        """The (unbatched) observation spec with only ``("agents", key)`` (``None`` if
        absent)."""
        spec = env.full_observation_spec_unbatched.clone()
        group = spec["agents"]
        for k in list(group.keys()):
            if k != key:
                del group[k]
        for k in list(spec.keys()):
            if k != "agents":
                del spec[k]
        return None if group.is_empty() else spec

    def observation_spec(self, env: EnvBase) -> Composite:
        return self._only(env, "observation")

    def info_spec(self, env: EnvBase) -> Composite | None:
        return self._only(env, "info")

    def state_spec(self, env: EnvBase) -> Composite | None:
        return None

    def action_spec(self, env: EnvBase) -> Composite:
        return env.full_action_spec_unbatched

    def action_mask_spec(self, env: EnvBase) -> Composite | None:
        return None

    @staticmethod
    def env_name() -> str:
        return "hazard_search"


class HazardSearchTask(Task):
    """The shipped scenarios (``docs/scenarios.md``) as BenchMARL tasks."""

    PAPER = None
    LARGE = None
    DENSE_HAZARDS = None
    MANY_TARGETS = None
    SPARSE_COMMS = None
    HUGE = None

    @staticmethod
    def associated_class():
        return HazardSearchClass

    def get_from_yaml(self, path: str | None = None) -> TaskClass:
        """The default config (the vector backend, the scenario's fields) unless ``path``
        names a YAML file (BenchMARL ships none for this task)."""
        if path is not None:
            return super().get_from_yaml(path)
        return self.associated_class()(name=self.name, config={"backend": "vector"})



def experiment(algorithm: str, task: TaskClass, *, seed: int = 0, iterations: int = 2,
               frames_per_batch: int = 6000, n_envs: int = 10, minibatch_size: int = 400,
               minibatch_iters: int = 45, evaluation: bool = False, save_folder=None,
               loggers: list[str] | None = None, callbacks: list | None = None):
    """A BenchMARL ``Experiment`` of ``algorithm`` (``mappo`` or ``ippo``) on ``task`` with an
    MLP, BenchMARL's default hyperparameters but the sizes given."""
    if not HAVE_BENCHMARL:
        raise ImportError(NEEDS)
    from benchmarl.algorithms import IppoConfig, MappoConfig
    from benchmarl.experiment import Experiment, ExperimentConfig
    from benchmarl.models.mlp import MlpConfig

    algos = {"mappo": MappoConfig, "ippo": IppoConfig}
    if algorithm not in algos:
        raise ValueError(f"algorithm must be one of {ALGORITHMS}, got {algorithm!r}")
    config = ExperimentConfig.get_from_yaml()
    config.max_n_iters = iterations
    config.max_n_frames = None
    config.on_policy_collected_frames_per_batch = frames_per_batch
    config.on_policy_n_envs_per_worker = n_envs
    config.on_policy_minibatch_size = minibatch_size
    config.on_policy_n_minibatch_iters = minibatch_iters
    config.evaluation = evaluation
    config.evaluation_interval = frames_per_batch
    config.evaluation_episodes = 2
    config.render = False
    config.loggers = ["csv"] if loggers is None else loggers
    config.create_json = False
    config.checkpoint_at_end = False
    config.save_folder = None if save_folder is None else str(save_folder)
    return Experiment(task=task, algorithm_config=algos[algorithm].get_from_yaml(),
                      model_config=MlpConfig.get_from_yaml(), seed=seed, config=config,
                      callbacks=callbacks)
