"""Tests of the GoalGAN proposer, its labels and its goal buffer."""

from __future__ import annotations

import io
from collections.abc import Iterator, Sequence

import pytest
import torch
from tensordict import TensorDict

from dcg.proposers import INTERMEDIATE, MASTERED, TOO_HARD, GoalBuffer, GoalGANProposer, goal_success_rates, label_goals


@pytest.fixture(autouse=True)
def one_thread() -> Iterator[None]:
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(threads)


def make(**kwargs) -> GoalGANProposer:
    kwargs.setdefault("goal_dim", 2)
    kwargs.setdefault("goals_per_iteration", 20)
    kwargs.setdefault("gan_iterations", 2)
    kwargs.setdefault("seed", 0)
    low, high = kwargs.pop("low", -1.0), kwargs.pop("high", 1.0)
    return GoalGANProposer(low, high, **kwargs)


def episodes(goals: torch.Tensor, outcomes: Sequence[Sequence[bool]], steps: int = 4) -> TensorDict:
    """A batch ``[E, steps]``: goal ``i`` tried in ``len(outcomes[i])`` episodes; a success shows at step 1 only."""
    rows, success = [], []
    for i, tries in enumerate(outcomes):
        for ok in tries:
            rows.append(goals[i])
            success.append(ok)
    e = len(rows)
    goal = torch.stack(rows)[:, None].expand(e, steps, goals.shape[1])
    succ = torch.zeros(e, steps, 1, dtype=torch.bool)
    succ[:, 1, 0] = torch.tensor(success)
    done = torch.zeros(e, steps, 1, dtype=torch.bool)
    done[:, -1] = True
    ids = torch.arange(e)[:, None].expand(e, steps)
    return TensorDict(
        {"desired_goal": goal, ("next", "success"): succ, ("next", "done"): done, ("collector", "traj_ids"): ids},
        batch_size=[e, steps],
    )


class Recorder:
    """Wraps ``gan.train`` to record the goals and labels it is given."""

    def __init__(self, proposer: GoalGANProposer) -> None:
        self.calls: list[tuple[torch.Tensor, torch.Tensor, dict]] = []
        train = proposer.gan.train

        def record(goals, labels, **kwargs):
            self.calls.append((goals.clone(), labels.clone(), kwargs))
            return train(goals, labels, **kwargs)

        proposer.gan.train = record  # type: ignore[method-assign]


# -- labels ----------------------------------------------------------------------------------------------------------
def test_labels_at_the_boundaries() -> None:
    rates = torch.tensor([0.0, 0.1, 0.1 + 1e-6, 0.5, 0.9 - 1e-6, 0.9, 1.0])
    assert label_goals(rates).tolist() == [TOO_HARD, TOO_HARD, INTERMEDIATE, INTERMEDIATE, INTERMEDIATE, MASTERED, 2]
    assert label_goals(torch.tensor([0.25, 0.26, 0.74, 0.75]), 0.25, 0.75).tolist() == [0, 1, 1, 2]
    assert label_goals(torch.tensor([0.0, 0.5, 1.0]), 0.0, 1.0).tolist() == [0, 1, 2]
    with pytest.raises(ValueError, match="r_min must be < r_max"):
        label_goals(rates, 0.5, 0.5)
    with pytest.raises(ValueError, match="r_max"):
        label_goals(rates, 0.1, 1.5)


def test_success_rates_average_episodes_of_a_goal() -> None:
    goals = torch.tensor([[0.2, 0.0], [0.1, 0.0], [0.2, 0.0], [0.2, 0.0], [0.1, 0.0]])
    unique, rates, counts = goal_success_rates(goals, torch.tensor([1, 0, 1, 0, 0]))
    assert torch.allclose(unique, torch.tensor([[0.1, 0.0], [0.2, 0.0]]))  # sorted
    assert torch.allclose(rates, torch.tensor([0.0, 2 / 3])) and counts.tolist() == [2, 3]


def test_observe_labels_exactly_at_r_min_and_r_max() -> None:
    proposer = make()
    recorder = Recorder(proposer)
    goals = torch.tensor([[0.1, 0.1], [0.5, 0.5], [-0.5, 0.5], [0.0, -0.5], [-0.3, -0.3]])
    outcomes = [
        [True] + [False] * 9,  # rate 0.1 = r_min: too hard
        [True] * 9 + [False],  # rate 0.9 = r_max: mastered
        [True] * 2 + [False] * 8,  # 0.2: intermediate
        [True] * 8 + [False] * 2,  # 0.8: intermediate
        [False] * 3,  # 0: too hard
    ]
    proposer.observe(episodes(goals, outcomes))
    order = [int((proposer.last_goals == g).all(-1).nonzero()) for g in goals]
    assert proposer.last_labels[order].tolist() == [TOO_HARD, MASTERED, INTERMEDIATE, INTERMEDIATE, TOO_HARD]
    assert torch.allclose(proposer.last_rates[order], torch.tensor([0.1, 0.9, 0.2, 0.8, 0.0]))
    assert proposer.last_counts[order].tolist() == [10, 10, 10, 10, 3]
    # the GAN learns intermediate goals as good, the others as bad
    (trained, labels, kwargs) = recorder.calls[-1]
    assert torch.equal(trained, proposer.last_goals)
    assert labels.tolist() == (proposer.last_labels == INTERMEDIATE).float().tolist()
    assert kwargs["iterations"] == 2 and kwargs["batch_size"] == 32
    # only the mastered goal enters the buffer (normalised: here the box is [-1, 1], so unchanged)
    assert torch.allclose(proposer.buffer.goals, goals[1:2])


def test_store_intermediate_as_in_the_published_code() -> None:
    proposer = make(store="intermediate")
    goals = torch.tensor([[0.1, 0.1], [0.5, 0.5], [-0.5, 0.5]])
    proposer.observe(episodes(goals, [[True, True], [True, False], [False, False]]))
    assert torch.allclose(proposer.buffer.goals, goals[1:2])


def test_an_episode_succeeds_if_any_step_succeeds() -> None:
    proposer = make()
    batch = episodes(torch.tensor([[0.3, 0.3]]), [[True]], steps=6)  # success at step 1 only, then drifts off
    proposer.observe(batch)
    assert proposer.last_rates.tolist() == [1.0] and proposer.last_labels.tolist() == [MASTERED]


def test_split_episodes_are_carried_to_the_next_batch() -> None:
    proposer = make()
    goals = torch.tensor([[0.3, 0.3], [-0.3, -0.3], [0.6, -0.6]])
    batch = episodes(goals, [[True], [False], [False]], steps=6)
    first, second = batch[:, :3], batch[:, 3:]  # only the second halves hold the done flags
    proposer.observe(first)
    assert proposer.last_goals.shape == (0, 2)  # no episode ended: nothing labelled
    proposer.observe(second[:2])  # episode 2 is gone (its env disappeared): dropped
    order = [int((proposer.last_goals == g).all(-1).nonzero()) for g in goals[:2]]
    # episode 0 reached its goal in the first half: it counts once, as a success
    assert proposer.last_rates[order].tolist() == [1.0, 0.0]
    assert proposer.last_counts[order].tolist() == [1, 1]
    assert proposer.state_dict()["pending_ids"].numel() == 0


def test_without_trajectory_ids_the_batch_is_split_at_done() -> None:
    proposer = make()
    goal = torch.tensor([[0.3, 0.3]])
    batch = episodes(goal, [[True, False]], steps=4)
    two = torch.cat([batch[0], batch[1]]).unsqueeze(0)  # one env: two episodes back to back
    del two["collector"]
    proposer.observe(two)
    assert proposer.last_rates.tolist() == [0.5] and proposer.last_counts.tolist() == [2]
    del two["next", "done"]
    with pytest.raises(KeyError, match="neither trajectory ids"):
        proposer.observe(two)


@pytest.mark.parametrize("mask_key", [("collector", "mask"), "valid"])
def test_masked_rows_are_ignored(mask_key) -> None:
    goals = torch.tensor([[0.3, 0.3], [-0.3, -0.3]])
    batch = episodes(goals, [[True], [False, False]])
    mask = torch.ones(3, 4, dtype=torch.bool)
    mask[2] = False  # the second try of goal 1 is padding
    batch.set(mask_key, mask)
    kwargs = {} if mask_key == ("collector", "mask") else {"mask_key": mask_key}
    proposer = make(**kwargs)
    proposer.observe(batch)
    assert proposer.last_counts.tolist() == [1, 1]
    unmasked = make()
    unmasked.observe(batch.exclude(mask_key))
    assert sorted(unmasked.last_counts.tolist()) == [1, 2]


def test_min_episodes() -> None:
    proposer = make(min_episodes=2)
    goals = torch.tensor([[0.1, 0.1], [0.5, 0.5]])
    proposer.observe(episodes(goals, [[True, False], [True]]))
    assert torch.equal(proposer.last_goals, goals[:1]) and proposer.last_rates.tolist() == [0.5]


# -- the goal buffer -------------------------------------------------------------------------------------------------
def test_buffer_keeps_goals_min_distance_apart() -> None:
    buffer = GoalBuffer(2, min_distance=0.5)
    # greedy, in order: (0.4, 0) is too close to (0, 0); (0.5, 0) is exactly 0.5 away: kept
    assert buffer.add(torch.tensor([[0.0, 0.0], [0.4, 0.0], [0.5, 0.0], [0.5, 0.3]])) == 2
    assert buffer.goals.tolist() == [[0.0, 0.0], [0.5, 0.0]]
    # against the stored goals too
    assert buffer.add(torch.tensor([[0.2, 0.2], [1.0, 0.0], [-0.5, 0.0]])) == 2
    assert buffer.goals.tolist() == [[0.0, 0.0], [0.5, 0.0], [1.0, 0.0], [-0.5, 0.0]]
    stored = buffer.goals
    distances = torch.cdist(stored, stored) + torch.eye(len(buffer)) * 10
    assert bool((distances >= 0.5).all())
    assert buffer.add(torch.empty(0, 2)) == 0
    # random goals: every pair stored stays apart, and every rejected goal is near a stored one
    candidates = torch.rand(300, 2, generator=torch.Generator().manual_seed(0)) * 4 - 2
    buffer.add(candidates)
    stored = buffer.goals
    assert bool((torch.pdist(stored) >= 0.5).all())
    assert bool((torch.cdist(candidates, stored).amin(-1) < 0.5 + 1e-6).all())


def test_buffer_capacity_sample_and_state() -> None:
    buffer = GoalBuffer(1, min_distance=0.0, capacity=3)
    buffer.add(torch.tensor([[1.0], [2.0], [2.0]]))  # distance 0 keeps duplicates
    buffer.add(torch.tensor([[3.0], [4.0]]))
    assert buffer.goals.squeeze(-1).tolist() == [2.0, 3.0, 4.0]  # the oldest evicted first
    g = torch.Generator().manual_seed(0)
    assert sorted(buffer.sample(3, g).squeeze(-1).tolist()) == [2.0, 3.0, 4.0]  # without replacement
    assert set(buffer.sample(7, g).squeeze(-1).tolist()) == {2.0, 3.0, 4.0}
    assert buffer.sample(0, g).shape == (0, 1)
    other = GoalBuffer(1, min_distance=0.0, capacity=3)
    other.load_state_dict(buffer.state_dict())
    assert torch.equal(other.goals, buffer.goals) and len(other) == 3
    with pytest.raises(ValueError, match="empty"):
        GoalBuffer(1, min_distance=0.1).sample(1)
    with pytest.raises(ValueError, match="min_distance"):
        GoalBuffer(1, min_distance=-0.1)
    with pytest.raises(ValueError, match="capacity"):
        GoalBuffer(1, min_distance=0.1, capacity=0)
    with pytest.raises(ValueError, match="goal_dim"):
        buffer.add(torch.zeros(2, 2))


# -- proposing -------------------------------------------------------------------------------------------------------
def test_goal_set_mixes_new_and_replayed_goals_70_30() -> None:
    proposer = make(goals_per_iteration=150)
    assert bool(proposer.goal_set_is_new.all())  # empty buffer: all from the GAN
    grid = torch.linspace(-0.9, 0.9, 8)
    replayed = torch.cartesian_prod(grid, grid[:5])  # 40 goals 0.26 apart
    assert proposer.buffer.add(replayed) == 40
    proposer.refresh()
    assert int(proposer.goal_set_is_new.sum()) == 105
    stored = proposer.denormalize(proposer.buffer.goals)
    in_set = (proposer.goal_set[:, None] == stored).all(-1).any(-1)
    assert torch.equal(in_set, ~proposer.goal_set_is_new)
    goals = proposer.propose(150)
    from_buffer = (goals[:, None] == stored).all(-1).any(-1)
    assert int(from_buffer.sum()) == 45  # 40 distinct stored goals, 5 of them twice
    assert torch.unique(goals[from_buffer], dim=0).shape[0] == 40
    # the set is handed out once per pass, in a new random order each pass
    assert torch.equal(torch.unique(goals, dim=0), torch.unique(proposer.goal_set, dim=0))
    again = proposer.propose(150)
    assert not torch.equal(again, goals)
    assert torch.equal(torch.unique(again, dim=0), torch.unique(goals, dim=0))


def test_other_mixes() -> None:
    proposer = make(goals_per_iteration=10, new_fraction=0.25)
    proposer.buffer.add(torch.tensor([[0.0, 0.0], [0.5, 0.5]]))
    proposer.refresh()
    assert int(proposer.goal_set_is_new.sum()) == 3  # round(2.5) half up
    proposer = make(goals_per_iteration=10, new_fraction=0.0)
    assert bool(proposer.goal_set_is_new.all())  # nothing to replay yet: still all new


def test_proposals_inside_the_goal_space() -> None:
    low, high = torch.tensor([-1.0, 0.0]), torch.tensor([1.0, 3.0])
    proposer = make(low=low, high=high, noise_std=1.0, goals_per_iteration=500)
    goals = proposer.propose(500)
    assert goals.shape == (500, 2) and bool(((goals >= low) & (goals <= high)).all())
    assert int(((goals == low) | (goals == high)).any(-1).sum()) > 0  # large noise is clipped onto the bounds
    assert float(goals[:, 1].std()) > float(goals[:, 0].std())  # noise scales with each half-width
    proposer.buffer.add(torch.tensor([[1.0, 1.0], [-1.0, -1.0]]))  # normalised corners
    proposer.refresh()
    assert bool(((proposer.goal_set >= low) & (proposer.goal_set <= high)).all())
    assert (proposer.goal_set == high).all(-1).any() and (proposer.goal_set == low).all(-1).any()


def test_pretrain_labels_every_state_good() -> None:
    proposer = make()
    recorder = Recorder(proposer)
    before = proposer.goal_set
    states = 0.05 * torch.randn(40, 2)
    proposer.pretrain(states, iterations=3)
    goals, labels, kwargs = recorder.calls[-1]
    assert torch.equal(goals, states) and bool((labels == 1).all()) and kwargs["iterations"] == 3
    assert not torch.equal(proposer.goal_set, before)  # a new goal set


def test_state_round_trip() -> None:
    proposer = make(goals_per_iteration=12)
    proposer.pretrain(0.1 * torch.randn(30, 2, generator=torch.Generator().manual_seed(0)))
    goals = proposer.propose(12)
    proposer.observe(episodes(goals, [[i % 3 == 0, i % 2 == 0] for i in range(12)]))
    proposer.propose(5)
    buffer = io.BytesIO()
    torch.save(proposer.state_dict(), buffer)
    buffer.seek(0)
    other = make(goals_per_iteration=12, seed=123)
    other.load_state_dict(torch.load(buffer, weights_only=False))
    assert torch.equal(other.propose(20), proposer.propose(20))
    assert torch.equal(other.buffer.goals, proposer.buffer.goals)
    assert torch.equal(other.last_labels, proposer.last_labels)
    batch = episodes(proposer.goal_set, [[i % 2 == 0] for i in range(12)])
    for p in (proposer, other):
        p.observe(batch)
    assert torch.equal(other.propose(12), proposer.propose(12))
    for p, q in zip(proposer.gan.parameters(), other.gan.parameters(), strict=True):
        assert torch.equal(p, q)
    # a seed reproduces everything, the GAN's initialisation included
    assert torch.equal(make(seed=5).propose(20), make(seed=5).propose(20))
    assert not torch.equal(make(seed=5).propose(20), make(seed=6).propose(20))


def test_bad_arguments() -> None:
    with pytest.raises(ValueError, match="r_min must be < r_max"):
        make(r_min=0.9, r_max=0.9)
    with pytest.raises(ValueError, match="r_min must be < r_max"):
        make(r_min=0.8, r_max=0.2)
    with pytest.raises(ValueError, match="r_min"):
        make(r_min=-0.1)
    with pytest.raises(ValueError, match="new_fraction"):
        make(new_fraction=1.5)
    with pytest.raises(ValueError, match="noise_std"):
        make(noise_std=-1.0)
    with pytest.raises(ValueError, match="store"):
        make(store="everything")
    with pytest.raises(ValueError, match="goals_per_iteration"):
        make(goals_per_iteration=0)
    with pytest.raises(ValueError, match="high must be > low"):
        make(low=1.0, high=1.0)
    with pytest.raises(ValueError, match="goal_dim is required"):
        GoalGANProposer(-1.0, 1.0)
    proposer = make()
    with pytest.raises(KeyError, match="desired_goal"):
        proposer.observe(TensorDict({("next", "success"): torch.zeros(3, 1, dtype=torch.bool)}, [3]))
    with pytest.raises(KeyError, match="success"):
        proposer.observe(TensorDict({"desired_goal": torch.zeros(3, 2)}, [3]))


def test_add_visited_keeps_the_buffer_distance_like_a_greedy_loop():
    """On-policy states (the reference's ``add_on_policy``) enter the buffer greedily, min_distance apart (in the
    normalised goal space: half-widths), against a slow obvious reference."""
    proposer = GoalGANProposer(-2.0, 2.0, goal_dim=2, min_distance=0.1, seed=0)
    states = torch.rand(200, 2, generator=torch.Generator().manual_seed(1)) * 4 - 2
    kept: list[torch.Tensor] = []
    for s in states / 2.0:  # the box [-2, 2] maps onto [-1, 1]
        if all(float((s - k).norm()) >= 0.1 for k in kept):
            kept.append(s)
    assert proposer.add_visited(states) == len(kept)
    assert proposer.add_visited(states) == 0  # all already covered
    assert proposer.add_visited(torch.empty(0, 2)) == 0
    with pytest.raises(ValueError, match="states"):
        proposer.add_visited(torch.zeros(3, 3))
