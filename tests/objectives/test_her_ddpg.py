"""HERDDPGLoss: DDPGLoss's losses and gradients, plus HER's target clipping and action penalty."""

import copy

import pytest
import torch
from tensordict import TensorDict
from torchrl.modules import MLP
from torchrl.objectives import DDPGLoss

from dcg.modules import HERActor, HERCritic, RunningNormalizer
from dcg.objectives import HERDDPGLoss


def nets(seed=0):
    torch.manual_seed(seed)
    norms = [RunningNormalizer(4), RunningNormalizer(2)]
    norms[0].update(torch.randn(50, 4))
    norms[1].update(torch.randn(50, 2))
    actor = HERActor(MLP(in_features=6, out_features=2, num_cells=[16, 16]), norms)
    critic = HERCritic(MLP(in_features=8, out_features=1, num_cells=[16, 16]), norms)
    return actor, critic


def batch(n=32, seed=1):
    g = torch.Generator().manual_seed(seed)
    return TensorDict(
        {
            "observation": torch.randn(n, 4, generator=g),
            "desired_goal": torch.randn(n, 2, generator=g),
            "action": torch.rand(n, 2, generator=g) * 2 - 1,
            "next": {
                "observation": torch.randn(n, 4, generator=g),
                "desired_goal": torch.randn(n, 2, generator=g),
                "reward": -(torch.rand(n, 1, generator=g) < 0.5).float(),
                "done": torch.zeros(n, 1, dtype=torch.bool),
                "terminated": torch.rand(n, 1, generator=g) < 0.3,
            },
        },
        [n],
    )


def losses(kind, **kwargs):
    actor, critic = nets()
    cls = HERDDPGLoss if kind == "her" else DDPGLoss
    loss = cls(copy.deepcopy(actor), copy.deepcopy(critic), delay_actor=True, delay_value=True, **kwargs)
    loss.make_value_estimator(gamma=0.9)
    with torch.no_grad():  # distinct target parameters, so that a swap that did not happen would show
        loss.target_actor_network_params.apply(lambda p: p.mul_(0.5))
        loss.target_value_network_params.apply(lambda p: p.add_(0.1))
    return loss


def grads(loss):
    return {k: p.grad.clone() for k, p in loss.named_parameters() if p.grad is not None}


def test_same_losses_and_gradients_as_ddpg_loss():
    new, ref = losses("her", target_clip=None, action_l2=0.0), losses("ddpg")
    out_new, out_ref = new(batch()), ref(batch())
    for key in ("loss_actor", "loss_value", "target_value", "pred_value", "td_error"):
        torch.testing.assert_close(out_new[key], out_ref[key], rtol=0, atol=0)
    (out_new["loss_actor"] + out_new["loss_value"]).backward()
    (out_ref["loss_actor"] + out_ref["loss_value"]).backward()
    g_new, g_ref = grads(new), grads(ref)
    assert g_new.keys() == g_ref.keys() and len(g_new) == 12  # actor and critic weights and biases, no targets
    for key in g_new:
        torch.testing.assert_close(g_new[key], g_ref[key], rtol=0, atol=0)


def test_the_networks_keep_their_own_parameters_after_a_call():
    loss = losses("her")
    before = [p for p in loss.actor_network.parameters()] + [p for p in loss.value_network.parameters()]
    loss(batch())
    after = [p for p in loss.actor_network.parameters()] + [p for p in loss.value_network.parameters()]
    assert all(a is b for a, b in zip(before, after, strict=True))


def test_actor_loss_does_not_train_the_critic():
    loss = losses("her")
    loss(batch())["loss_actor"].backward()
    assert all(p.grad is None for p in loss.value_network_params.values(True, True))
    assert any(p.grad is not None and p.grad.abs().sum() > 0 for p in loss.actor_network_params.values(True, True))


def test_target_values_are_clipped():
    low, high = -0.5, -0.1
    out = losses("her", target_clip=(low, high))(batch())
    assert out["target_value"].min() >= low and out["target_value"].max() <= high
    unclipped = losses("her", target_clip=None)(batch())["target_value"]
    assert unclipped.min() < low or unclipped.max() > high  # the clip did something


def test_action_penalty_adds_to_the_actor_loss():
    plain = losses("her", action_l2=0.0)(batch())
    penalised = losses("her", action_l2=2.0)(batch())
    torch.testing.assert_close(penalised["loss_actor"] - plain["loss_actor"], 2.0 * penalised["action_l2"])


def test_target_updates_reach_the_loss():
    loss = losses("her")
    first = loss(batch())["target_value"]
    with torch.no_grad():
        loss.target_value_network_params.apply(lambda p: p.add_(1.0))
    assert not torch.equal(loss(batch())["target_value"], first)


def test_moving_the_loss_finds_the_slots_again():
    loss = losses("her")
    expected = loss(batch())["loss_value"]
    loss.to(torch.float64)  # replaces every parameter and buffer
    out = loss(batch().apply(lambda t: t.double() if t.is_floating_point() else t))
    assert out["loss_value"].dtype == torch.float64
    torch.testing.assert_close(out["loss_value"].float(), expected, rtol=1e-5, atol=1e-6)


@pytest.mark.parametrize("kwargs", [{"target_clip": (0.0, 0.0)}, {"target_clip": (1.0, -1.0)}, {"action_l2": -1.0}])
def test_bad_arguments(kwargs):
    actor, critic = nets()
    with pytest.raises(ValueError, match=next(iter(kwargs))):
        HERDDPGLoss(actor, critic, **kwargs)
