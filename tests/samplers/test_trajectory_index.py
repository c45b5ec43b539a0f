"""Tests of :class:`dcg.samplers.trajectory_index.TrajectoryIndex`, the hindsight sampler's bookkeeping."""

from __future__ import annotations

import dataclasses

import torch

from dcg.samplers.trajectory_index import TrajectoryIndex

SAVED = [
    "pending",
    "row_slot",
    "row_step",
    "slot_count",
    "slot_first",
    "table",
    "slot_of",
    "id_of_slot",
    "free_slots",
    "next_synthetic_id",
    "open_synthetic",
]


def filled() -> TrajectoryIndex:
    index = TrajectoryIndex()
    index.ensure_rows(6)
    index.record(torch.arange(6), torch.tensor([1, 1, 2, 1, 2, 3]))
    index.record(torch.tensor([0, 1]), torch.tensor([3, 4]))  # overwrites the first two steps of trajectory 1
    index.synthetic_ids(torch.tensor([False, True, False]))
    index.pending.append(torch.tensor([2, 3]))
    return index


def test_state_dict_holds_every_field_but_the_derived_code() -> None:
    names = [f.name for f in dataclasses.fields(TrajectoryIndex)]
    assert names == [*SAVED, "row_code"]
    state = filled().state_dict()
    assert list(state) == SAVED
    assert state["slot_of"] == {1: 0, 2: 1, 3: 2, 4: 3} and state["next_synthetic_id"] == 2
    assert state["open_synthetic"] is True


def test_record_and_trajectory_of() -> None:
    index = filled()
    ids, steps = index.trajectory_of(torch.arange(6))
    assert ids.tolist() == [3, 4, 2, 1, 2, 3] and steps.tolist() == [1, 0, 0, 2, 1, 0]
    slot = index.slot_of[1]
    assert int(index.slot_first[slot]) == 2 and int(index.slot_count[slot]) == 3  # steps 2..2 of trajectory 1 left
    assert index.row_code[3] == (slot << 32) | 2


def test_round_trip_is_a_deep_copy_and_recomputes_the_code() -> None:
    index = filled()
    state = index.state_dict()
    restored = TrajectoryIndex.from_state_dict({**state, "strategy": "future"})  # other keys are ignored
    for name in SAVED:
        a, b = getattr(index, name), getattr(restored, name)
        if isinstance(a, torch.Tensor):
            assert torch.equal(a, b) and a.data_ptr() != b.data_ptr()
        elif name == "pending":
            assert all(torch.equal(x, y) for x, y in zip(a, b, strict=True))
        else:
            assert a == b and (not isinstance(a, (dict, list)) or a is not b)
    assert torch.equal(restored.row_code, index.row_code)
    # later writes change neither the saved state nor the restored copy
    index.record(torch.tensor([2]), torch.tensor([9]))
    assert state["row_slot"][2] == restored.row_slot[2] != index.row_slot[2]


def test_a_fresh_index_is_empty() -> None:
    index = TrajectoryIndex()
    assert index.row_code.shape == (0,) and index.row_code.dtype == torch.long
    assert index.table.shape == (0, 1) and index.pending == [] and index.slot_of == {}
