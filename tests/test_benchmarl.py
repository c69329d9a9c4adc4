"""BenchMARL smoke test: MAPPO and IPPO train for 2 iterations on the hazard-search task, on the
batched simulator (one-hop and multi-hop) and on the ParallelEnv through TorchRL's
PettingZooWrapper, each batch crossing episode ends, with an evaluation pass.

BenchMARL 1.5 needs torchrl < 0.12 (the main venv has 0.15), so it runs in its own venv: ``make
test-benchmarl`` builds ``.venv-benchmarl`` from ``constraints-benchmarl.txt`` and runs this
file there; in the main venv it is skipped.
"""

import math

import pytest

pytest.importorskip("benchmarl")
torch = pytest.importorskip("torch")

from benchmarl.experiment.callback import Callback  # noqa: E402

from baselines.benchmarl_task import HazardSearchTask, experiment  # noqa: E402

torch.set_num_threads(1)

MAX_CYCLES = 10  # 2 envs x 20 steps a batch: every batch crosses an episode end in each env
SMALL = {"max_cycles": MAX_CYCLES, "n_robots": 3, "belief": "factored"}


class Batches(Callback):
    """Keeps what each collected batch says: episode ends, rewards, agents."""

    def __init__(self):
        super().__init__()
        self.seen = []
        self.evaluations = 0

    def on_batch_collected(self, batch):
        done = batch["next", "done"]
        self.seen.append({"frames": batch.numel(), "ends": int(done.sum()),
                          "reward": batch["next", "agents", "reward"].clone()})

    def on_evaluation_end(self, rollouts):
        self.evaluations += len(rollouts)


@pytest.mark.parametrize("algorithm", ["mappo", "ippo"])
@pytest.mark.parametrize("backend,extra", [("vector", {}), ("vector", {"comm_multihop": True}),
                                           ("parallel", {})],
                         ids=["vector", "vector-multihop", "parallel"])
def test_two_iterations_on_the_task(tmp_path, algorithm, backend, extra):
    task = HazardSearchTask.PAPER.get_task({"backend": backend, **SMALL, **extra})
    seen = Batches()
    exp = experiment(algorithm, task, iterations=2, frames_per_batch=40, n_envs=2,
                     minibatch_size=20, minibatch_iters=2, evaluation=True,
                     save_folder=tmp_path, loggers=["csv"], callbacks=[seen])
    policy = exp.policy
    before = [p.detach().clone() for p in policy.parameters()]
    exp.run()
    assert exp.n_iters_performed == 2 and exp.total_frames == 80
    assert [s["frames"] for s in seen.seen] == [40, 40]
    assert all(s["ends"] >= 2 for s in seen.seen), seen.seen  # episode ends in both envs
    for s in seen.seen:
        assert s["reward"].shape[-2:] == (3, 1) and torch.isfinite(s["reward"]).all()
    assert seen.evaluations >= 1
    after = list(policy.parameters())
    assert any(not torch.equal(a, b) for a, b in zip(before, after, strict=True))  # trained
    assert math.isfinite(float(s["reward"].mean()))


def test_the_tasks_and_their_defaults():
    names = {t.name for t in HazardSearchTask}
    assert {"PAPER", "LARGE", "SPARSE_COMMS", "HUGE"} <= names
    task = HazardSearchTask.SPARSE_COMMS.get_task()
    assert task.config == {"backend": "vector"}
    assert task.scenario == "sparse-comms" and task.hazard_config().belief == "factored"
    assert task.max_steps(None) == task.hazard_config().max_cycles
    with pytest.raises(ValueError, match="backend"):
        HazardSearchTask.PAPER.get_task({"backend": "gpu"}).get_env_fun(1, True, 0, "cpu")
