"""HERActor and HERCritic: the composed TorchRL modules' arithmetic in one call, keys configurable."""

import pytest
import torch
from tensordict import TensorDict
from tensordict.nn import TensorDictModule, TensorDictSequential
from torchrl.collectors import Collector
from torchrl.data import Bounded
from torchrl.envs import TransformedEnv
from torchrl.modules import MLP, TanhModule, ValueOperator

from dcg.envs import get_layout, make_grid_env
from dcg.modules import HERActor, HERCritic, RunningNormalizer, normalized_input
from dcg.proposers import UniformGoalProposer
from dcg.transforms import ResetGoal


@pytest.fixture
def norms():
    torch.manual_seed(0)
    out = [RunningNormalizer(4, clip=2.0), RunningNormalizer(2)]
    out[0].update(3 * torch.randn(100, 4) + 1)
    out[1].update(torch.randn(100, 2))
    return out


def data(n=16):
    g = torch.Generator().manual_seed(3)
    return TensorDict(
        {
            "observation": 3 * torch.randn(n, 4, generator=g),
            "desired_goal": torch.randn(n, 2, generator=g),
            "action": torch.rand(n, 2, generator=g),
        },
        [n],
    )


@pytest.mark.parametrize("low,high", [(-1.0, 1.0), (torch.tensor([0.0, -2.0]), torch.tensor([1.0, 3.0]))])
def test_actor_matches_the_composed_modules(norms, low, high):
    mlp = MLP(in_features=6, out_features=2, num_cells=[8])
    composed = TensorDictSequential(
        normalized_input(norms),
        TensorDictModule(mlp, ["policy_input"], ["param"]),
        TanhModule(in_keys=["param"], out_keys=["action"], spec=Bounded(low, high, (2,))),
    )
    actor = HERActor(mlp, norms, low=low, high=high)
    torch.testing.assert_close(actor(data())["action"], composed(data())["action"])
    action = actor(data())["action"]
    assert (action >= torch.as_tensor(low)).all() and (action <= torch.as_tensor(high)).all()


def test_critic_matches_the_composed_modules(norms):
    mlp = MLP(in_features=8, out_features=1, num_cells=[8])
    composed = TensorDictSequential(normalized_input(norms), ValueOperator(mlp, in_keys=["policy_input", "action"]))
    critic = HERCritic(mlp, norms)
    assert critic.in_keys == ["observation", "desired_goal", "action"] and critic.out_keys == ["state_action_value"]
    torch.testing.assert_close(critic(data())["state_action_value"], composed(data())["state_action_value"])


def test_keys_are_configurable(norms):
    td = TensorDict({("agent", "obs"): torch.randn(3, 4), "goal": torch.randn(3, 2), "act": torch.rand(3, 2)}, [3])
    actor = HERActor(MLP(in_features=6, out_features=2), norms, in_keys=[("agent", "obs"), "goal"], out_key="pi")
    critic = HERCritic(
        MLP(in_features=8, out_features=1), norms, in_keys=[("agent", "obs"), "goal"], action_key="pi", out_key="q"
    )
    out = critic(actor(td))
    assert out["pi"].shape == (3, 2) and out["q"].shape == (3, 1)


def test_normalisation_uses_the_current_statistics(norms):
    actor = HERActor(MLP(in_features=6, out_features=2), norms)
    before = actor(data())["action"]
    norms[1].update(torch.full((1000, 2), 5.0))  # shared statistics change: the next call sees them
    assert not torch.allclose(actor(data())["action"], before)


def test_actor_in_a_collector(norms):
    layout = get_layout("crossgrid")
    base = make_grid_env(layout, batch_size=3, seed=0)
    env = TransformedEnv(base, ResetGoal(UniformGoalProposer(layout.low, layout.high, goal_dim=2, seed=0)))
    spec = env.action_spec_unbatched
    norms = [RunningNormalizer(env.observation_spec["observation"].shape[-1]), RunningNormalizer(2)]
    actor = HERActor(MLP(in_features=norms[0].size + 2, out_features=2), norms, low=spec.low, high=spec.high)
    collector = Collector(env, actor, frames_per_batch=30, total_frames=30, auto_register_policy_transforms=False)
    batch = next(iter(collector))
    collector.shutdown()
    assert batch["action"].shape == (3, 10, 2) and spec.is_in(batch["action"])


def test_bad_arguments(norms):
    with pytest.raises(ValueError, match="normalizers and in_keys"):
        HERActor(MLP(in_features=6, out_features=2), norms[:1])
    with pytest.raises(ValueError, match="normalizers and in_keys"):
        HERCritic(MLP(in_features=8, out_features=1), norms, in_keys=["observation"])
    with pytest.raises(TypeError, match="RunningNormalizer"):
        HERActor(MLP(in_features=6, out_features=2), [None, None])
    with pytest.raises(ValueError, match="low must be below high"):
        HERActor(MLP(in_features=6, out_features=2), norms, low=1.0, high=-1.0)
