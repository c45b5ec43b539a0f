"""Tests of :mod:`dcg.trajectories` against slow, obvious references (Python loops)."""

from __future__ import annotations

import pytest
import torch
from tensordict import TensorDict

from dcg.samplers.trajectory_index import TrajectoryIndex
from dcg.trajectories import collector_mask, split_at_done, trajectory_ids


def reference_split(done: torch.Tensor) -> list[int]:
    """Ids of the steps of ``done [..., T]``, row by row: a new trajectory at each row's start and after a done."""
    steps = done.shape[-1]
    ids, next_id = [], 0
    for r, row in enumerate(done.reshape(done.shape[:-1].numel(), steps).tolist()):
        next_id = r * (steps + 1)  # rows never share ids
        for flag in row:
            ids.append(next_id)
            if flag:
                next_id += 1
    return ids


def same_partition(a: list[int], b: list[int]) -> bool:
    """Whether two id lists group the steps alike (ids themselves may differ)."""
    return all((a[i] == a[j]) == (b[i] == b[j]) for i in range(len(a)) for j in range(len(a)))


@pytest.mark.parametrize("shape", [(1,), (7,), (3, 6), (2, 3, 5), (4, 1), (2, 0)])
def test_split_at_done_matches_a_loop(shape: tuple[int, ...]) -> None:
    g = torch.Generator().manual_seed(sum(shape))
    for p in (0.0, 0.3, 1.0):
        done = torch.rand(shape, generator=g) < p
        got = split_at_done(done)
        assert got.dtype == torch.long and got.shape == (done.numel(),)
        assert got.tolist() == reference_split(done)
        assert torch.equal(split_at_done(done.long()), got)  # {0, 1} flags work as well


def test_split_at_done_ids_increase_in_row_and_time_order() -> None:
    done = torch.tensor([[False, True, False], [True, True, False]])
    ids = split_at_done(done).tolist()
    assert ids == sorted(ids) and ids == [0, 0, 1, 4, 5, 6]
    with pytest.raises(ValueError, match="time dimension"):
        split_at_done(torch.tensor(True))


def test_trajectory_ids() -> None:
    traj = torch.tensor([[3, 3, 5], [4, 4, 4]])
    done = torch.tensor([[False, True, False], [False, False, True]]).unsqueeze(-1)
    with_ids = TensorDict({("collector", "traj_ids"): traj, ("next", "done"): done}, batch_size=[2, 3])
    assert trajectory_ids(with_ids).tolist() == [3, 3, 5, 4, 4, 4]  # the ids win over the done flags
    without = TensorDict({("next", "done"): done}, batch_size=[2, 3])
    assert trajectory_ids(without).tolist() == reference_split(done.squeeze(-1))
    assert same_partition(trajectory_ids(without).tolist(), traj.reshape(-1).tolist())
    other_keys = TensorDict({"ids": traj, "end": done}, batch_size=[2, 3])
    assert trajectory_ids(other_keys, traj_key="ids", done_key="end").tolist() == [3, 3, 5, 4, 4, 4]
    assert trajectory_ids(other_keys, traj_key="none", done_key="end").tolist() == reference_split(done.squeeze(-1))
    with pytest.raises(ValueError, match="one trajectory id per row"):
        trajectory_ids(with_ids, 5)
    with pytest.raises(KeyError, match="Who.observe: the batch has neither trajectory ids"):
        trajectory_ids(TensorDict({}, batch_size=[2, 3]), who="Who.observe")
    with pytest.raises(KeyError, match="neither"):
        trajectory_ids(TensorDict({("next", "done"): torch.tensor([True])}, batch_size=[]))


def test_collector_mask() -> None:
    mask = torch.tensor([[True, False, True], [False, True, True]])
    batch = TensorDict({("collector", "mask"): mask}, batch_size=[2, 3])
    assert collector_mask(batch).tolist() == mask.reshape(-1).tolist()
    assert collector_mask(batch, 6).dtype == torch.bool
    assert collector_mask(batch, 5) is None  # not one flag per row: ignored
    assert (
        collector_mask(TensorDict({"valid": mask.long()}, [2, 3]), mask_key="valid").tolist()
        == mask.reshape(-1).tolist()
    )
    assert collector_mask(TensorDict({}, batch_size=[3])) is None


def reference_stream(chunks: list[list[bool]]) -> list[list[int]]:
    """Ids of rows written chunk by chunk, one env in time order: a trajectory runs on until its done row."""
    out, current, open_ = [], -1, False
    for chunk in chunks:
        ids = []
        for flag in chunk:
            if not open_:
                current += 1
            ids.append(current)
            open_ = not flag
        out.append(ids)
    return out


def test_synthetic_ids_continue_across_writes() -> None:
    g = torch.Generator().manual_seed(0)
    chunks = [(torch.rand(int(n), generator=g) < 0.3).tolist() for n in torch.randint(1, 9, (30,), generator=g)]
    chunks[3][-1] = True  # a write that ends with a done row
    chunks[4][-1] = False
    index = TrajectoryIndex()
    got = [index.synthetic_ids(torch.tensor(chunk)).tolist() for chunk in chunks]
    assert got == reference_stream(chunks)
