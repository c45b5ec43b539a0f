"""Tests of the goal-proposer interface and the uniform and target proposers."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from tensordict import TensorDict

from dcg.envs import CROSSGRID
from dcg.proposers import GoalProposer, ObserveRecord, TargetGoalProposer, UniformGoalProposer, check_count

TARGETS = torch.tensor([[0.9, 0.0], [0.95, 0.1], [1.0, -0.2], [0.92, 0.24], [0.97, -0.05]])


def make(kind: str, seed: int | None = 0) -> GoalProposer:
    if kind == "uniform":
        return UniformGoalProposer(-1, 1, goal_dim=2, seed=seed)
    if kind == "feasible":
        return UniformGoalProposer(-1, 1, goal_dim=2, feasible=CROSSGRID.is_feasible, seed=seed)
    return TargetGoalProposer(TARGETS, seed=seed)


KINDS = ["uniform", "feasible", "targets"]


class Zeros(GoalProposer):
    def _propose(self, n: int) -> torch.Tensor:
        return torch.zeros(n, self.goal_dim)


# -- the interface --------------------------------------------------------------------------------------------------
def test_interface_is_abstract() -> None:
    with pytest.raises(TypeError):
        GoalProposer(2)  # type: ignore[abstract]


def test_interface_defaults() -> None:
    proposer = Zeros(3, seed=1)
    assert proposer.goal_dim == 3
    assert proposer.propose(4).shape == (4, 3)
    assert proposer.propose(0).shape == (0, 3)
    batch = TensorDict({"desired_goal": torch.zeros(2, 5, 3), ("next", "success"): torch.ones(2, 5, 1)}, [2, 5])
    assert proposer.observe(batch) == ObserveRecord()  # a proposer that does not learn: an empty record
    assert "rng_state" in proposer.state_dict()


@pytest.mark.parametrize("kind", KINDS)
def test_propose_at_reset_without_reset_keys_is_propose(kind: str) -> None:
    a, b = make(kind, seed=3), make(kind, seed=3)
    assert a.reset_keys == () and a.needs_agent == ()
    rows = TensorDict({"observation": torch.randn(6, 8)}, batch_size=[6])
    assert torch.equal(a.propose_at_reset(rows), b.propose(6))  # the rows are not read
    assert torch.equal(a.propose(9), b.propose(9))  # and the same random numbers were drawn
    assert a.propose_at_reset(TensorDict({}, batch_size=[0])).shape == (0, 2)


class AboveStart(GoalProposer):
    """Each goal 0.1 above the row's achieved goal, plus a seeded jitter of 0 (draws one number per row)."""

    reset_keys = ("achieved_goal", ("nested", "observation"))

    def _propose(self, n: int) -> torch.Tensor:
        raise RuntimeError("AboveStart needs the reset data")

    def _propose_at_reset(self, reset_data) -> torch.Tensor:
        jitter = 0 * torch.rand(reset_data.batch_size[0], 1, generator=self.generator)
        return reset_data["achieved_goal"] + torch.tensor([0.0, 0.1]) + jitter


def test_propose_at_reset_reads_the_reset_keys() -> None:
    proposer = AboveStart(2, seed=0)
    start = torch.tensor([[0.0, 0.0], [0.5, -0.5]])
    rows = TensorDict({"achieved_goal": start, ("nested", "observation"): torch.zeros(2, 3)}, batch_size=[2])
    assert torch.allclose(proposer.propose_at_reset(rows), start + torch.tensor([0.0, 0.1]))
    assert proposer.propose_at_reset(rows[:0]).shape == (0, 2)
    with pytest.raises(KeyError, match=r"AboveStart reads \[\('nested', 'observation'\)\] at reset"):
        proposer.propose_at_reset(TensorDict({"achieved_goal": start}, batch_size=[2]))
    with pytest.raises(TypeError, match=r"reset_data must be a TensorDict of \[k\] rows, got batch_size \[2, 1\]"):
        proposer.propose_at_reset(rows.unsqueeze(-1))
    with pytest.raises(TypeError, match="reset_data must be a TensorDict"):
        proposer.propose_at_reset(start)
    with pytest.raises(RuntimeError, match="needs the reset data"):
        proposer.propose(2)

    class Wrong(AboveStart):
        def _propose_at_reset(self, reset_data) -> torch.Tensor:
            return torch.zeros(1, 3)

    with pytest.raises(RuntimeError, match=r"_propose_at_reset\(<2 rows>\) must return a tensor of shape \(2, 2\)"):
        Wrong(2).propose_at_reset(rows)


def test_attach_agent() -> None:
    class Critical(Zeros):
        needs_agent = ("value_fn", "policy_fn")

    proposer = Critical(2)
    for name in ("value_fn", "policy_fn"):
        with pytest.raises(RuntimeError, match=f"Critical needs the agent's {name}: call attach_agent"):
            proposer.agent_fn(name)
    with pytest.raises(ValueError, match="name must be one of"):
        proposer.agent_fn("critic")
    with pytest.raises(TypeError, match="value_fn must be a callable"):
        proposer.attach_agent(value_fn=3)

    def value(observation: torch.Tensor, goal: torch.Tensor) -> torch.Tensor:
        return -goal.norm(dim=-1)

    def policy(observation: torch.Tensor, goal: torch.Tensor) -> torch.Tensor:
        return goal - observation[:, :2]

    assert proposer.attach_agent(value_fn=value) is proposer
    assert proposer.agent_fn("value_fn") is value
    with pytest.raises(RuntimeError, match="policy_fn"):
        proposer.agent_fn("policy_fn")
    proposer.attach_agent(policy_fn=policy)  # value_fn=None keeps the one attached
    assert proposer.agent_fn("value_fn") is value and proposer.agent_fn("policy_fn") is policy
    assert "value_fn" not in str(proposer.state_dict())  # the agent is not the proposer's state


def test_interface_checks_the_subclass_output() -> None:
    class Wrong(GoalProposer):
        def _propose(self, n: int) -> torch.Tensor:
            return torch.zeros(n, self.goal_dim + 1)

    with pytest.raises(RuntimeError, match="must return a tensor of shape"):
        Wrong(2).propose(3)


@pytest.mark.parametrize("goal_dim", [0, -1, 1.5, True, "2"])
def test_interface_rejects_bad_goal_dim(goal_dim) -> None:
    with pytest.raises(ValueError, match="goal_dim"):
        Zeros(goal_dim)


@pytest.mark.parametrize("kind", KINDS)
@pytest.mark.parametrize("n", [-1, 1.5, True, "3", None, torch.tensor(2.0)])
def test_propose_rejects_bad_n(kind: str, n) -> None:
    with pytest.raises((TypeError, ValueError), match="n must be an int >= 0"):
        make(kind).propose(n)


def test_check_count_accepts_integer_scalars() -> None:
    assert check_count(3) == 3
    assert check_count(torch.tensor(4)) == 4
    assert check_count(np.int64(5)) == 5
    assert check_count(0) == 0


@pytest.mark.parametrize("kind", KINDS)
def test_propose_zero_and_dtype(kind: str) -> None:
    proposer = make(kind)
    assert proposer.propose(0).shape == (0, 2)
    goals = proposer.propose(7)
    assert goals.shape == (7, 2) and goals.dtype == torch.float32 and goals.device.type == "cpu"


@pytest.mark.parametrize("kind", KINDS)
def test_seeds_reproduce(kind: str) -> None:
    a, b, c = make(kind, seed=3), make(kind, seed=3), make(kind, seed=4)
    first = a.propose(50)
    assert torch.equal(first, b.propose(50))
    assert not torch.equal(first, c.propose(50))


@pytest.mark.parametrize("kind", KINDS)
def test_unseeded_proposers_follow_torch_manual_seed(kind: str) -> None:
    torch.manual_seed(11)
    a = make(kind, seed=None).propose(20)
    torch.manual_seed(11)
    b = make(kind, seed=None).propose(20)
    assert torch.equal(a, b)


@pytest.mark.parametrize("kind", KINDS)
def test_state_dict_round_trip_reproduces_the_next_proposals(kind: str) -> None:
    proposer = make(kind, seed=5)
    proposer.propose(13)
    state = proposer.state_dict()
    expected = proposer.propose(40)
    other = make(kind, seed=99)
    other.load_state_dict(state)
    assert torch.equal(other.propose(40), expected)
    # the saved state is a snapshot: proposing more does not change it
    proposer.load_state_dict(state)
    assert torch.equal(proposer.propose(40), expected)


def test_load_state_dict_rejects_mismatches() -> None:
    with pytest.raises(ValueError, match="goal_dim"):
        UniformGoalProposer(0, 1, goal_dim=3).load_state_dict(make("uniform").state_dict())
    with pytest.raises(ValueError, match="targets"):
        TargetGoalProposer(TARGETS[:2]).load_state_dict(make("targets").state_dict())
    with pytest.raises(ValueError, match="rng_state"):
        make("uniform").load_state_dict({})


@pytest.mark.parametrize("kind", KINDS)
def test_to_moves_the_proposals(kind: str) -> None:
    proposer, reference = make(kind), make(kind)
    assert proposer.to("meta") is proposer
    assert proposer.propose(5).device.type == "meta"
    reference.propose(5)
    # the RNG stays on the CPU: moving does not change which goals come next
    assert torch.equal(proposer.to("cpu").propose(5), reference.propose(5))


# -- uniform --------------------------------------------------------------------------------------------------------
def test_uniform_in_box_scalar_bounds() -> None:
    goals = UniformGoalProposer(-0.5, 2.0, goal_dim=3, seed=0).propose(5000)
    assert goals.shape == (5000, 3)
    assert bool((goals >= -0.5).all() and (goals <= 2.0).all())
    # roughly uniform: mean near the centre, and the corners of the box are reached
    assert torch.allclose(goals.mean(0), torch.full((3,), 0.75), atol=0.05)
    assert bool((goals.amin(0) < -0.45).all() and (goals.amax(0) > 1.95).all())


def test_uniform_in_box_tensor_bounds() -> None:
    low, high = torch.tensor([-1.0, 0.0]), torch.tensor([0.0, 2.0])
    proposer = UniformGoalProposer(low, high, seed=0)
    assert proposer.goal_dim == 2
    goals = proposer.propose(2000)
    assert bool(((goals >= low) & (goals <= high)).all())
    assert torch.allclose(goals.mean(0), torch.tensor([-0.5, 1.0]), atol=0.05)
    # mixing a scalar and a tensor bound broadcasts the scalar
    mixed = UniformGoalProposer(0.0, [1.0, 3.0], seed=0).propose(100)
    assert bool((mixed >= 0).all() and (mixed[:, 1] <= 3).all())
    # a degenerate box (low == high) is allowed
    assert torch.equal(UniformGoalProposer(0.5, 0.5, goal_dim=2).propose(3), torch.full((3, 2), 0.5))


def test_uniform_feasibility_rejection() -> None:
    goals = make("feasible").propose(4000)
    assert goals.shape == (4000, 2)
    assert bool(CROSSGRID.is_feasible(goals).all())
    unfiltered = make("uniform").propose(4000)
    assert not bool(CROSSGRID.is_feasible(unfiltered).all())
    # every part of the plus is reached: the centre and the four arms
    x, y = goals[:, 0], goals[:, 1]
    centre = (x.abs() < 0.25) & (y.abs() < 0.25)
    for arm in (x > 0.25, x < -0.25, y > 0.25, y < -0.25):
        assert int(arm.sum()) > 400
    assert int(centre.sum()) > 200


def test_uniform_feasible_must_return_a_bool_mask() -> None:
    with pytest.raises(TypeError, match="bool tensor of shape"):
        UniformGoalProposer(-1, 1, goal_dim=2, feasible=lambda p: p[:, 0]).propose(3)
    with pytest.raises(TypeError, match="bool tensor of shape"):
        UniformGoalProposer(-1, 1, goal_dim=2, feasible=lambda p: (p > 0).all()).propose(3)
    with pytest.raises(TypeError, match="feasible"):
        UniformGoalProposer(-1, 1, goal_dim=2, feasible=3)


def test_uniform_gives_up_on_an_empty_feasible_set(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(UniformGoalProposer, "MAX_ROUNDS", 5)
    proposer = UniformGoalProposer(-1, 1, goal_dim=2, feasible=lambda p: torch.zeros(len(p), dtype=torch.bool))
    with pytest.raises(RuntimeError, match="feasible points"):
        proposer.propose(2)


@pytest.mark.parametrize(
    ("args", "kwargs", "match"),
    [
        ((-1, 1), {}, "goal_dim is required"),
        ((torch.zeros(2), torch.ones(3)), {}, "same size"),
        ((torch.zeros(2), 1), {"goal_dim": 3}, "does not match"),
        ((1, -1), {"goal_dim": 2}, "high must be >= low"),
        ((float("nan"), 1), {"goal_dim": 2}, "low must be finite"),
        ((0, float("inf")), {"goal_dim": 2}, "high must be finite"),
        ((torch.zeros(2, 2), 1), {}, "scalar or a 1-D"),
        ((0, 1), {"goal_dim": 0}, "goal_dim"),
    ],
)
def test_uniform_bad_args(args, kwargs, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        UniformGoalProposer(*args, **kwargs)


def test_uniform_bad_bound_type() -> None:
    with pytest.raises(TypeError, match="low"):
        UniformGoalProposer("a", 1, goal_dim=2)
    with pytest.raises(TypeError, match="seed"):
        UniformGoalProposer(0, 1, goal_dim=2, seed=1.5)


# -- targets --------------------------------------------------------------------------------------------------------
def test_targets_are_only_rows_of_targets() -> None:
    proposer = make("targets")
    assert proposer.num_targets == 5 and proposer.goal_dim == 2
    goals = proposer.propose(500)
    matches = (goals[:, None, :] == TARGETS[None]).all(-1)
    assert bool(matches.any(-1).all())


def test_targets_are_roughly_uniform_over_rows() -> None:
    n, m = 20000, len(TARGETS)
    goals = make("targets", seed=1).propose(n)
    counts = (goals[:, None, :] == TARGETS[None]).all(-1).sum(0).double()
    expected = n / m
    chi2 = float(((counts - expected) ** 2 / expected).sum())
    # chi-square with 4 degrees of freedom: P(chi2 > 25) is about 5e-5
    assert chi2 < 25.0, counts.tolist()


def test_targets_are_copied_and_integers_converted() -> None:
    targets = TARGETS.clone()
    proposer = TargetGoalProposer(targets, seed=0)
    targets.fill_(7.0)
    assert bool((proposer.propose(10) < 2).all())
    ints = TargetGoalProposer(torch.tensor([[1, 2], [3, 4]]))
    assert ints.propose(3).dtype == torch.float32


def test_single_target() -> None:
    assert torch.equal(TargetGoalProposer(TARGETS[:1]).propose(4), TARGETS[:1].expand(4, 2))


@pytest.mark.parametrize(
    ("targets", "error"),
    [
        (torch.zeros(0, 2), ValueError),
        (torch.zeros(3, 0), ValueError),
        (torch.zeros(4), ValueError),
        (torch.zeros(2, 2, 2), ValueError),
        (torch.tensor([[0.0, float("nan")], [1.0, 1.0]]), ValueError),
        (torch.tensor([[0.0, float("inf")]]), ValueError),
        ([[0.0, 1.0]], TypeError),
        (torch.ones(2, 2, dtype=torch.bool), TypeError),
    ],
)
def test_targets_bad_args(targets, error: type[Exception]) -> None:
    with pytest.raises(error, match="targets"):
        TargetGoalProposer(targets)
