"""Every path of dcg that takes a ``device``, run with it given explicitly: ``"cpu"`` everywhere, ``"cuda"`` where
CUDA is available (``benchmarks/gpu_check.sh`` runs this file on a GPU machine)."""

import pytest
import torch
from tensordict import TensorDict
from torchrl.envs import TransformedEnv

from dcg import GoalReward
from dcg.buffers import HindsightReplayBuffer
from dcg.envs import CrossGrid, GoalEnvBatch, MazeGrid
from dcg.envs.gym import GridGoalVectorEnv
from dcg.harness.tasks import make_task
from dcg.modules import LSGAN, RunningNormalizer, TargetDiscriminator
from dcg.proposers import TargetGoalProposer, UniformGoalProposer
from dcg.storages import IndexSelectStorage
from dcg.transforms import ResetGoal
from tests.recipes.recipe_files import load, metrics
from tests.recipes.test_her_recipe import TINY

DEVICES = ["cpu", pytest.param("cuda", marks=pytest.mark.skipif(not torch.cuda.is_available(), reason="needs CUDA"))]


def on(tensor, device):
    return tensor.device.type == torch.device(device).type


@pytest.mark.parametrize("device", DEVICES)
@pytest.mark.parametrize("env_cls", [CrossGrid, MazeGrid])
def test_grid_env_with_goals_on_the_device(device, env_cls):
    env = TransformedEnv(
        env_cls(batch_size=8, seed=0, device=device), ResetGoal(UniformGoalProposer(-1, 1, goal_dim=2))
    )
    rollout = env.rollout(5)
    assert all(on(rollout[key], device) for key in [("next", "observation"), "desired_goal", ("next", "reward")])


@pytest.mark.parametrize("device", DEVICES)
def test_goal_env_batch_returns_tensors_on_the_device(device):
    proposer = TargetGoalProposer(torch.tensor([[0.5, 0.0]]), seed=0)
    env = TransformedEnv(GoalEnvBatch("dcg/CrossGrid-v0", 2, seed=0, device=device), ResetGoal(proposer))
    rollout = env.rollout(3)
    assert on(rollout["next", "achieved_goal"], device) and on(rollout["desired_goal"], device)
    assert (rollout["desired_goal"].cpu() == torch.tensor([0.5, 0.0])).all()


@pytest.mark.parametrize("device", DEVICES)
def test_gym_vector_env_on_the_device(device):
    env = GridGoalVectorEnv(4, layout="crossgrid", device=device)
    obs, _ = env.reset(seed=0)
    assert obs["observation"].shape == (4, 8)


@pytest.mark.parametrize("device", DEVICES)
@pytest.mark.parametrize("name", ["crossgrid", "dcg/CrossGrid-v0"])
def test_task_envs_on_the_device(device, name):
    task = make_task(name, n_targets=4, n_eval_target=3, targets_from_env=True, device=device)
    assert task.device.type == torch.device(device).type and task.targets.device.type == "cpu"
    rollout = task.make_base(3, 0).rollout(2)
    assert on(rollout["next", "observation"], device)


@pytest.mark.parametrize("device", DEVICES)
def test_proposers_return_goals_on_the_device(device):
    for proposer in (
        UniformGoalProposer(-1, 1, goal_dim=2, seed=0, device=device),
        TargetGoalProposer(torch.zeros(3, 2), seed=0, device=device),
    ):
        goals = proposer.propose(5)
        assert on(goals, device) and proposer.generator.device.type == "cpu"  # the RNG stays on the CPU


@pytest.mark.parametrize("device", DEVICES)
def test_hindsight_buffer_on_a_device_storage(device):
    n = 40
    data = TensorDict(
        {
            "observation": torch.randn(n, 4),
            "desired_goal": torch.randn(n, 2),
            "collector": {"traj_ids": torch.arange(n) // 10},
            "next": {
                "achieved_goal": torch.randn(n, 2),
                "reward": -torch.ones(n, 1),
                "done": torch.arange(n)[:, None] % 10 == 9,
            },
        },
        [n],
    )
    data["next", "reward"] = GoalReward(0.02)(data["next", "achieved_goal"], data["desired_goal"])
    data = data.to(device)
    buffer = HindsightReplayBuffer(
        IndexSelectStorage(100, device=device), GoalReward(0.02), strategy="future", k=4, batch_size=16
    )
    buffer.extend(data)
    batch = buffer.sample()
    assert on(batch["desired_goal"], device) and on(batch["next", "reward"], device)
    assert batch["relabelled"].any()


@pytest.mark.parametrize("device", DEVICES)
def test_modules_on_the_device(device):
    norm = RunningNormalizer(3, device=device)
    norm.update(torch.randn(10, 3, device=device))
    assert on(norm.mean, device) and on(norm.normalize(torch.randn(2, 3, device=device)), device)
    assert on(next(TargetDiscriminator(2, device=device).parameters()), device)
    assert on(next(LSGAN(2, low=-1.0, high=1.0, noise_dim=2, device=device).parameters()), device)


@pytest.mark.parametrize("device", DEVICES)
def test_her_recipe_runs_on_the_device(tmp_path, device):
    her = load("her")
    out = tmp_path / device
    her.main(["goals=directed", "cycles=2", f"device={device}", f"out={out}", *TINY])
    rows = metrics(out)
    assert [int(r["env_steps"]) for r in rows] == [450, 900] and 0.0 <= float(rows[-1]["coverage_space"]) <= 1.0
    assert torch.load(out / "initial_goals.pt")[0].device.type == "cpu"
    her.main([f"resume={out}", "cycles=3"])  # the checkpoint (and on CUDA its random state) loads back
    assert [int(r["cycle"]) for r in metrics(out)] == [1, 2, 3]


@pytest.mark.parametrize("device", DEVICES)
def test_goalgan_recipe_runs_on_the_device(tmp_path, device):
    from tests.recipes.test_goalgan_recipe import TINY as GOALGAN_TINY

    goalgan = load("goalgan")
    out = tmp_path / device
    goalgan.main(["method=directed_goalgan", "iterations=2", f"device={device}", f"out={out}", *GOALGAN_TINY])
    assert [int(r["iteration"]) for r in metrics(out)] == [1, 2]
    history = torch.load(out / "goals.pt")
    assert history[0]["goals"].device.type == "cpu" and history[0]["policy_scale"].device.type == "cpu"
    goalgan.main([f"resume={out}", "iterations=3"])  # the checkpoint (and on CUDA its random state) loads back
    assert [int(r["iteration"]) for r in metrics(out)] == [1, 2, 3]


@pytest.mark.skipif(torch.cuda.is_available(), reason="CUDA is available here")
def test_goalgan_recipe_refuses_cuda_without_it(tmp_path):
    with pytest.raises(SystemExit, match="device='cuda'.*CUDA is not available here"):
        load("goalgan").main(["device=cuda", f"out={tmp_path / 'run'}"])
    assert not (tmp_path / "run").exists()
