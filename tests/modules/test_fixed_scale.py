"""FixedNormalScale: a constant scale, nothing to train, as a policy head in a TorchRL actor."""

import pytest
import torch
from tensordict import TensorDict
from tensordict.nn import TensorDictModule
from torchrl.modules import MLP, ProbabilisticActor, TanhNormal

from dcg.modules import FixedNormalScale


def test_constant_scale_and_no_parameters():
    loc = torch.randn(4, 3, requires_grad=True)
    out_loc, scale = FixedNormalScale(0.7)(loc)
    assert out_loc is loc and torch.equal(scale, torch.full((4, 3), 0.7)) and not scale.requires_grad
    assert list(FixedNormalScale(1).parameters()) == []


@pytest.mark.parametrize("bad", [0.0, -1.0, float("inf"), "1", True])
def test_bad_scale(bad):
    with pytest.raises(ValueError, match="scale"):
        FixedNormalScale(bad)


def test_in_a_tanh_normal_actor():
    net = torch.nn.Sequential(MLP(in_features=2, out_features=2, num_cells=[8]), FixedNormalScale(1.0))
    actor = ProbabilisticActor(
        TensorDictModule(net, ["observation"], ["loc", "scale"]),
        in_keys=["loc", "scale"],
        distribution_class=TanhNormal,
        return_log_prob=True,
    )
    td = actor(TensorDict(observation=torch.randn(5, 2), batch_size=[5]))
    assert td["action"].shape == (5, 2) and bool((td["scale"] == 1.0).all())
    assert bool((td["action"].abs() <= 1).all())
