"""TanhNormalPPOLoss: ClipPPOLoss's losses and gradients for a TanhNormal policy, bit for bit, from plain tensors."""

import pytest
import torch
from tensordict import TensorDict
from tensordict.nn import AddStateIndependentNormalScale, TensorDictModule
from torchrl.modules import MLP, ProbabilisticActor, TanhNormal, ValueOperator
from torchrl.objectives import ClipPPOLoss

from dcg.modules import FixedNormalScale
from dcg.objectives import TanhNormalPPOLoss

OBS, ACT = 5, 2


def nets(scale):
    """A policy net (MLP + learned or fixed scale) and a value net, as recipes/goalgan.py builds them."""
    torch.manual_seed(0)
    head = AddStateIndependentNormalScale(ACT) if scale == "learned" else FixedNormalScale(scale)
    policy_net = torch.nn.Sequential(MLP(in_features=OBS, out_features=ACT, num_cells=[16, 16]), head)
    value_net = MLP(in_features=OBS, out_features=1, num_cells=[16, 16], activation_class=torch.nn.Tanh)
    return policy_net, value_net


def losses(scale, clip_epsilon=0.2, entropy_coeff=0.0, critic_coeff=0.5):
    policy_net, value_net = nets(scale)
    actor = ProbabilisticActor(
        TensorDictModule(policy_net, ["observation"], ["loc", "scale"]),
        in_keys=["loc", "scale"],
        distribution_class=TanhNormal,
        distribution_kwargs={"low": -1.0, "high": 1.0},
        return_log_prob=True,
    )
    ref = ClipPPOLoss(
        actor,
        ValueOperator(value_net, in_keys=["observation"]),
        clip_epsilon=clip_epsilon,
        entropy_bonus=entropy_coeff > 0,
        entropy_coeff=entropy_coeff,
        critic_coeff=critic_coeff,
        loss_critic_type="l2",
        normalize_advantage=True,
    )
    ours = TanhNormalPPOLoss(
        policy_net, value_net, clip_epsilon=clip_epsilon, entropy_coeff=entropy_coeff, critic_coeff=critic_coeff
    )
    with torch.no_grad():  # away from the initial parameters, so that the ratios are not all 1
        for i, p in enumerate(ref.parameters()):
            p.add_(0.3 * torch.sin(torch.arange(p.numel()) + i).view_as(p))
    return ref, ours


def batch(n, seed=1):
    g = torch.Generator().manual_seed(seed)
    action = torch.rand(n, ACT, generator=g) * 2 - 1
    action[: n // 8] = torch.sign(action[: n // 8])  # saturated actions: safe atanh's clamp
    return TensorDict(
        {
            "observation": torch.randn(n, OBS, generator=g),
            "action": action,
            "action_log_prob": torch.randn(n, generator=g) - 1.0,
            "advantage": torch.randn(n, 1, generator=g) * 3 + 1,
            "value_target": torch.randn(n, 1, generator=g),
        },
        [n],
    )


def total(losses):
    return losses["loss_objective"] + losses.get("loss_critic", 0.0) + losses.get("loss_entropy", 0.0)


def grads(loss, params):
    for p in params:
        p.grad = None
    total(loss).backward()
    return [None if p.grad is None else p.grad.clone() for p in params]  # None: not in the loss


def compare(ref, ours, td, seed=7):
    params = list(ref.parameters())
    torch.manual_seed(seed)
    expected = ref(td)
    expected_grads = grads(expected, params)
    expected_rng = torch.get_rng_state()
    torch.manual_seed(seed)
    got = ours(td["observation"], td["action"], td["action_log_prob"], td["advantage"], td["value_target"])
    got_grads = grads(got, params)
    # tolerance zero: the same operations in the same order give the same bits
    assert sorted(got) == sorted(k for k in expected.keys() if k.startswith("loss_"))
    for key in got:
        assert torch.equal(got[key], expected[key]), key
    assert [g is None for g in got_grads] == [g is None for g in expected_grads]
    assert all(a is None or torch.equal(a, b) for a, b in zip(got_grads, expected_grads, strict=True))
    assert torch.equal(torch.get_rng_state(), expected_rng)  # the entropy estimate's draw, and nothing else
    return expected


@pytest.mark.parametrize("scale", ["learned", 1.0, 0.3])
@pytest.mark.parametrize("entropy_coeff", [0.0, 0.01])
@pytest.mark.parametrize("n", [256, 5, 1])
def test_same_losses_and_gradients_as_clip_ppo_loss(scale, entropy_coeff, n):
    ref, ours = losses(scale, entropy_coeff=entropy_coeff)
    expected = compare(ref, ours, batch(n))
    if n == 256:  # the clipping is exercised: some ratios are clipped, others not
        assert 0 < expected["clip_fraction"] < 1


def test_learned_scale_gets_its_gradient():
    ref, ours = losses("learned")
    td = batch(64)
    got = ours(td["observation"], td["action"], td["action_log_prob"], td["advantage"], td["value_target"])
    total(got).backward()
    scale_param = ours.policy_net[1].state_independent_scale
    assert scale_param.grad is not None and scale_param.grad.abs().sum() > 0


@pytest.mark.parametrize("kwargs", [{"clip_epsilon": 0.05, "critic_coeff": 1.7}, {"critic_coeff": 0.0}])
def test_other_coefficients(kwargs):
    ref, ours = losses("learned", **kwargs)
    compare(ref, ours, batch(128))


def test_several_steps_of_adam_stay_equal():
    ref, ours = losses(1.0, entropy_coeff=0.01)
    twin_ref, twin_ours = losses(1.0, entropy_coeff=0.01)  # the same start, trained apart
    opt = torch.optim.Adam(ref.parameters(), lr=1e-2, foreach=True)
    twin_opt = torch.optim.Adam(twin_ref.parameters(), lr=1e-2, foreach=True)
    td = batch(512)
    for step in range(5):
        index = torch.randperm(512, generator=torch.Generator().manual_seed(step))[:100]
        mb = td[index]
        torch.manual_seed(step)
        opt.zero_grad()
        total(ref(mb)).backward()
        opt.step()
        torch.manual_seed(step)
        twin_opt.zero_grad()
        twin = twin_ours(mb["observation"], mb["action"], mb["action_log_prob"], mb["advantage"], mb["value_target"])
        total(twin).backward()
        twin_opt.step()
    assert all(torch.equal(a, b) for a, b in zip(ref.parameters(), twin_ref.parameters(), strict=True))
    assert not torch.equal(next(iter(ref.parameters())), next(iter(losses(1.0)[0].parameters())))  # it trained


def test_log_prob_is_tanh_normals():
    g = torch.Generator().manual_seed(3)
    loc, scale = torch.randn(50, 3, generator=g), torch.rand(50, 3, generator=g) + 0.1
    action = torch.rand(50, 3, generator=g) * 2 - 1
    action[:5] = 1.0
    ours = TanhNormalPPOLoss(torch.nn.Identity(), torch.nn.Identity()).log_prob(loc, scale, action)
    assert torch.equal(ours, TanhNormal(loc, scale, low=-1.0, high=1.0).log_prob(action))


def test_bad_arguments():
    policy_net, value_net = nets(1.0)
    with pytest.raises(ValueError, match="clip_epsilon"):
        TanhNormalPPOLoss(policy_net, value_net, clip_epsilon=0.0)
    with pytest.raises(ValueError, match="critic_coeff"):
        TanhNormalPPOLoss(policy_net, value_net, critic_coeff=-1.0)
    loss = TanhNormalPPOLoss(policy_net, value_net)
    td = batch(8)
    with pytest.raises(ValueError, match=r"\[n, 1\]"):
        loss(td["observation"], td["action"], td["action_log_prob"], td["advantage"].squeeze(-1), td["value_target"])
