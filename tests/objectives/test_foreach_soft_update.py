"""ForeachSoftUpdate: the same target parameters as TorchRL's SoftUpdate, step after step."""

import copy

import pytest
import torch
from torchrl.modules import MLP, Actor, ValueOperator
from torchrl.objectives import DDPGLoss, SoftUpdate

from dcg.objectives import ForeachSoftUpdate


def loss():
    torch.manual_seed(0)
    actor = Actor(MLP(in_features=3, out_features=2, num_cells=[8, 8]))
    critic = ValueOperator(MLP(in_features=5, out_features=1, num_cells=[8]), in_keys=["observation", "action"])
    return DDPGLoss(actor, critic, delay_actor=True, delay_value=True)


def perturb(loss, step):
    with torch.no_grad():
        for i, p in enumerate(loss.parameters()):
            if p.requires_grad:
                p.add_(torch.sin(torch.arange(p.numel(), dtype=p.dtype) + step + i).view_as(p))


@pytest.mark.parametrize("kwargs", [{"eps": 0.9}, {"tau": 0.3}])
def test_matches_soft_update(kwargs):
    ours, ref = loss(), loss()
    u_ours, u_ref = ForeachSoftUpdate(ours, **kwargs), SoftUpdate(ref, **kwargs)
    for step in range(5):
        perturb(ours, step)
        perturb(ref, step)
        u_ours.step()
        u_ref.step()
    for name in ("target_actor_network_params", "target_value_network_params"):
        a, b = getattr(ours, name), getattr(ref, name)
        for key in a.keys(True, True):
            torch.testing.assert_close(a[key], b[key], rtol=0, atol=1e-7)
    # the targets moved: the check above is not between two untouched copies
    assert not torch.equal(
        ours.target_actor_network_params["module", "0", "weight"],
        loss().actor_network_params["module", "0", "weight"].detach(),
    )


def test_checkpoint_round_trip_keeps_updating_the_loaded_targets():
    a = loss()
    update = ForeachSoftUpdate(a, eps=0.5)
    state = copy.deepcopy(a.state_dict())
    b = loss()
    b.load_state_dict(state)  # in place: the update built for b still points at b's tensors
    update_b = ForeachSoftUpdate(b, eps=0.5)
    perturb(a, 0)
    perturb(b, 0)
    update.step()
    update_b.step()
    torch.testing.assert_close(a.target_actor_network_params.to_dict(), b.target_actor_network_params.to_dict())


def test_eps_out_of_range():
    with pytest.raises(ValueError, match="eps"):
        ForeachSoftUpdate(loss(), eps=1.5)
