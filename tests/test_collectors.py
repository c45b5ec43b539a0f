"""dcg.collectors: the driver's goals, policy weights and normaliser statistics reach the worker processes."""

import pytest
import torch
from tensordict.nn import TensorDictSequential
from torchrl.envs import TransformedEnv
from torchrl.modules import MLP

from dcg.collectors import DriverGoalCollector, SharedGoals, WorkerSeed, worker_seed
from dcg.envs import GoalEnvBatch
from dcg.modules import HERActor, HERExploration, RunningNormalizer
from dcg.proposers import MEGAProposer, TargetGoalProposer

TARGETS = torch.tensor([[0.9, 0.0], [0.0, 0.9], [0.5, 0.5], [-0.5, 0.5]])


def make_base(n, seed):
    return GoalEnvBatch("dcg/CrossGrid-v0", n, seed=seed, max_episode_steps=20)


class Recording(TargetGoalProposer):
    """The targets proposer, remembering what it proposed."""

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self.proposed = []

    def _propose(self, n):
        goals = super()._propose(n)
        self.proposed.append(goals.clone())
        return goals


def _actor():
    norms = [RunningNormalizer(8), RunningNormalizer(2)]
    return HERActor(MLP(in_features=10, out_features=2, num_cells=[16]), norms, low=-1.0, high=1.0), norms


def test_goals_weights_and_normalisers_reach_the_workers():
    torch.manual_seed(0)
    actor, norms = _actor()
    policy = TensorDictSequential(actor, HERExploration(noise_std=0.0, random_prob=0.0))  # actions: the actor's
    proposer = Recording(TARGETS, seed=0)
    collector = DriverGoalCollector(
        make_base, 4, 2, proposer, policy, frames_per_env=20, batches=3, seed=0, shared=norms
    )
    ids = []
    try:
        for i, batch in enumerate(collector):
            assert batch.shape == (4, 20)
            assert torch.equal(batch["desired_goal"], proposer.proposed[-1][:, None].expand(4, 20, 2))
            with torch.no_grad():
                expected = actor(batch.clone())["action"]
            torch.testing.assert_close(batch["action"], expected, atol=1e-5, rtol=0)  # the driver's actor, now
            ids.append(batch["collector", "traj_ids"])
            with torch.no_grad():  # what training does between batches: new weights, new statistics
                if i == 0:
                    for p in actor.parameters():
                        p.add_(0.3)
                else:
                    norms[0].update(batch["observation"] * (i + 1))
    finally:
        collector.shutdown()
    assert len(proposer.proposed) == 3
    ids = torch.stack(ids)
    assert (ids == ids[..., :1]).all() and len(torch.unique(ids)) == 12  # an episode per env per batch, new ids


def test_each_worker_draws_its_own_exploration_noise():
    torch.manual_seed(0)
    actor, norms = _actor()
    policy = TensorDictSequential(actor, HERExploration(noise_std=0.5, random_prob=0.0))
    collector = DriverGoalCollector(
        make_base, 4, 2, TargetGoalProposer(TARGETS, seed=0), policy, frames_per_env=20, batches=1, seed=0, shared=norms
    )
    try:
        batch = next(iter(collector))
    finally:
        collector.shutdown()
    with torch.no_grad():
        noise = batch["action"] - actor(batch.clone())["action"]
    # same start state and policy in every env; the workers' noise streams differ (seeds of (seed, batch, worker))
    assert not torch.allclose(noise[:2, 0], noise[2:, 0])


def test_worker_pieces():
    goals = torch.arange(8.0).reshape(4, 2).share_memory_()
    shared = SharedGoals(goals, 2, 4)
    assert shared.propose(2).tolist() == [[4.0, 5.0], [6.0, 7.0]]
    with pytest.raises(RuntimeError, match="an episode ended before the batch did"):
        shared.propose(1)
    with pytest.raises(ValueError, match="start < stop"):
        SharedGoals(goals, 3, 3)
    seeds = torch.tensor([worker_seed(0, 1, w) for w in range(2)])
    env = TransformedEnv(make_base(2, 0), WorkerSeed(seeds, 1))
    env.reset()
    first = torch.rand(3)
    env.reset()
    assert torch.equal(torch.rand(3), first)  # every reset seeds torch with the worker's seed
    assert len({worker_seed(s, b, w) for s in range(2) for b in range(3) for w in range(3)}) == 18


def test_refuses_what_it_cannot_run():
    policy, _ = _actor()
    with pytest.raises(ValueError, match="must be a multiple of workers"):
        DriverGoalCollector(make_base, 3, 2, None, policy, frames_per_env=20, batches=1, seed=0)
    mega = MEGAProposer(TARGETS, gamma=0.9, horizon=20, seed=0)
    with pytest.raises(ValueError, match="reads the start states at reset"):
        DriverGoalCollector(make_base, 4, 2, mega, policy, frames_per_env=20, batches=1, seed=0)
