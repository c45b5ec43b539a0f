"""The bookkeeping of :class:`dcg.samplers.HindsightSampler`: which trajectory and step every stored row holds.

Every stored row knows its trajectory *slot* and its step within the trajectory, and every slot keeps a small table
from step to storage row plus the window of its steps still in the buffer. Recording a write costs O(rows written);
no work scales with the buffer size, except a rare re-layout when a trajectory outgrows the table (amortised: the
table doubles).
"""

from __future__ import annotations

import logging
from collections.abc import Callable
from dataclasses import dataclass, field, fields
from typing import Any

import torch

from dcg.trajectories import split_at_done

__all__ = ["TrajectoryIndex"]

logger = logging.getLogger(__name__)


def _clone(tensor: torch.Tensor) -> torch.Tensor:
    return tensor.clone()


def _clone_all(tensors: list[torch.Tensor]) -> list[torch.Tensor]:
    return [t.clone() for t in tensors]


def _int_map(mapping: dict[Any, Any]) -> dict[int, int]:
    return {int(k): int(v) for k, v in mapping.items()}


def _int_list(values: list[Any]) -> list[int]:
    return [int(v) for v in values]


def _saved(default: Any = None, *, factory: Callable[[], Any] | None = None, copy: Callable[[Any], Any]) -> Any:
    """A field saved by :meth:`TrajectoryIndex.state_dict`, copied (and type-normalised) with ``copy``."""
    if factory is not None:
        return field(default_factory=factory, metadata={"copy": copy})
    return field(default=default, metadata={"copy": copy})


def _longs(fill: int, *shape: int) -> Callable[[], torch.Tensor]:
    return lambda: torch.full(shape, fill, dtype=torch.long)


@dataclass(eq=False)
class TrajectoryIndex:
    """Where each trajectory's steps are stored, for a 1-D ring-buffer storage written round robin.

    The fields saved by :meth:`state_dict` (and restored by :meth:`from_state_dict`) are all but ``row_code``, which
    is derived from ``row_slot`` and ``row_step``.

    Attributes:
        pending (list of tensors): storage rows written since the last :meth:`record` (processed lazily).
        row_slot (tensor [capacity]): storage row -> trajectory slot (``-1``: none).
        row_step (tensor [capacity]): storage row -> step within its trajectory.
        slot_count (tensor [slots]): slot -> steps seen (the next step index).
        slot_first (tensor [slots]): slot -> oldest step still stored.
        table (tensor [slots, width]): slot, ``step % width`` -> storage row (``width``: a power of 2).
        slot_of (dict): trajectory id -> slot.
        id_of_slot (dict): slot -> trajectory id.
        free_slots (list): slots to reuse.
        next_synthetic_id (int): the next trajectory id made from done flags (data without trajectory ids).
        open_synthetic (bool): whether the last synthetic trajectory is still running.
        row_code (tensor [capacity]): slot and step packed, ``slot << 32 | step`` (``-1``: none), for sampling.

    Examples:
        >>> import torch
        >>> from dcg.samplers.trajectory_index import TrajectoryIndex
        >>> index = TrajectoryIndex()
        >>> index.ensure_rows(8)
        >>> index.record(torch.arange(5), torch.tensor([7, 7, 9, 7, 9]))  # two interleaved trajectories
        >>> index.trajectory_of(torch.arange(5))
        (tensor([7, 7, 9, 7, 9]), tensor([0, 1, 0, 2, 1]))
        >>> TrajectoryIndex.from_state_dict(index.state_dict()).trajectory_of(torch.tensor([3]))
        (tensor([7]), tensor([2]))
    """

    pending: list[torch.Tensor] = _saved(factory=list, copy=_clone_all)
    row_slot: torch.Tensor = _saved(factory=_longs(-1, 0), copy=_clone)
    row_step: torch.Tensor = _saved(factory=_longs(0, 0), copy=_clone)
    slot_count: torch.Tensor = _saved(factory=_longs(0, 0), copy=_clone)
    slot_first: torch.Tensor = _saved(factory=_longs(0, 0), copy=_clone)
    table: torch.Tensor = _saved(factory=_longs(0, 0, 1), copy=_clone)
    slot_of: dict[int, int] = _saved(factory=dict, copy=_int_map)
    id_of_slot: dict[int, int] = _saved(factory=dict, copy=_int_map)
    free_slots: list[int] = _saved(factory=list, copy=_int_list)
    next_synthetic_id: int = _saved(0, copy=int)
    open_synthetic: bool = _saved(False, copy=bool)
    row_code: torch.Tensor = field(init=False, repr=False)

    def __post_init__(self) -> None:
        self.row_code = torch.where(self.row_slot >= 0, (self.row_slot << 32) | self.row_step, -1)

    # -- checkpointing ------------------------------------------------------------------------------------------
    def state_dict(self) -> dict[str, Any]:
        """A copy of the saved fields, by name."""
        return {f.name: f.metadata["copy"](getattr(self, f.name)) for f in fields(self) if "copy" in f.metadata}

    @classmethod
    def from_state_dict(cls, state_dict: dict[str, Any]) -> TrajectoryIndex:
        """The index of a :meth:`state_dict` (other keys are ignored)."""
        return cls(**{f.name: f.metadata["copy"](state_dict[f.name]) for f in fields(cls) if "copy" in f.metadata})

    # -- writes -------------------------------------------------------------------------------------------------
    def take_pending(self) -> torch.Tensor:
        """The rows written since the last call, in write order (duplicates kept), and forget them."""
        written = torch.cat(self.pending)
        self.pending = []
        return written

    def ensure_rows(self, capacity: int) -> None:
        """Make room for storage rows ``[0, capacity)``."""
        if len(self.row_slot) < capacity:
            extra = capacity - len(self.row_slot)
            self.row_slot = torch.cat([self.row_slot, torch.full((extra,), -1, dtype=torch.long)])
            self.row_step = torch.cat([self.row_step, torch.zeros(extra, dtype=torch.long)])
            self.row_code = torch.cat([self.row_code, torch.full((extra,), -1, dtype=torch.long)])

    def alloc_slot(self, traj_id: int) -> int:
        """A slot for a new trajectory (a freed one if any, else a new one; the slot arrays double as needed)."""
        if self.free_slots:
            slot = self.free_slots.pop()
        else:
            slot = len(self.id_of_slot) + len(self.free_slots)
            if slot >= len(self.slot_count):
                n = max(16, 2 * len(self.slot_count))
                grow = n - len(self.slot_count)
                self.slot_count = torch.cat([self.slot_count, torch.zeros(grow, dtype=torch.long)])
                self.slot_first = torch.cat([self.slot_first, torch.zeros(grow, dtype=torch.long)])
                self.table = torch.cat([self.table, torch.zeros(grow, self.table.shape[1], dtype=torch.long)])
        self.slot_count[slot] = 0
        self.slot_first[slot] = 0
        self.slot_of[traj_id] = slot
        self.id_of_slot[slot] = traj_id
        return slot

    def free_slot(self, slot: int) -> None:
        """Release the slot of a trajectory no longer stored."""
        traj_id = self.id_of_slot.pop(slot)
        if self.slot_of.get(traj_id) == slot:
            del self.slot_of[traj_id]
        self.free_slots.append(slot)

    def synthetic_ids(self, done: torch.Tensor) -> torch.Tensor:
        """Trajectory ids for rows of one env in time order, split at their ``done`` flags ``[N]`` (``N >= 1``).

        A new trajectory starts at the first row unless the previous call's last trajectory is still open, and after
        every done row (:func:`dcg.trajectories.split_at_done`).
        """
        ids = (self.next_synthetic_id - int(self.open_synthetic)) + split_at_done(done)
        self.next_synthetic_id = int(ids[-1]) + 1
        self.open_synthetic = not bool(done[-1])
        return ids

    def record(self, rows: torch.Tensor, ids: torch.Tensor) -> None:
        """Record that storage ``rows`` (distinct, in write order) now hold the next steps of trajectories ``ids``."""
        # 1. rows overwritten: their old trajectories lose a prefix (round-robin writes overwrite oldest first)
        old_slot = self.row_slot[rows]
        had = old_slot >= 0
        if bool(had.any()):
            s, st = old_slot[had], self.row_step[rows][had]
            self.slot_first.scatter_reduce_(0, s, st + 1, reduce="amax")
            for slot in torch.unique(s).tolist():
                if self.slot_first[slot] >= self.slot_count[slot]:
                    self.free_slot(slot)
            self.row_slot[rows] = -1
            self.row_code[rows] = -1

        # 2. map trajectory ids to slots, allocating new ones
        uniq, inverse = torch.unique(ids, return_inverse=True)
        slot_of_uniq = torch.tensor(
            [self.slot_of[i] if i in self.slot_of else self.alloc_slot(i) for i in uniq.tolist()],
            dtype=torch.long,
        )
        slots = slot_of_uniq[inverse]

        # 3. steps: each slot's count plus the row's rank among this write's rows of that slot (write order)
        by_slot, perm = torch.sort(slots, stable=True)
        group_start = torch.ones(len(by_slot), dtype=torch.bool)
        group_start[1:] = by_slot[1:] != by_slot[:-1]
        pos = torch.arange(len(by_slot))
        start_pos = torch.where(group_start, pos, torch.zeros_like(pos)).cummax(0).values
        rank = torch.empty_like(pos)
        rank[perm] = pos - start_pos
        steps = self.slot_count[slots] + rank
        counts = torch.bincount(inverse, minlength=len(uniq))
        self.slot_count[slot_of_uniq] += counts

        # 4. grow the table if a trajectory's window outgrew it, then write
        window = int((self.slot_count[slot_of_uniq] - self.slot_first[slot_of_uniq]).max())
        if window > self.table.shape[1]:
            self.relayout(max(window, 2 * self.table.shape[1]))
        self.row_slot[rows] = slots
        self.row_step[rows] = steps
        self.row_code[rows] = (slots << 32) | steps
        self.table[slots, steps % self.table.shape[1]] = rows

    def relayout(self, width: int) -> None:
        """Widen the step table to at least ``width`` steps per trajectory (rounded up to a power of 2)."""
        width = 1 << (width - 1).bit_length()
        table = torch.zeros(self.table.shape[0], width, dtype=torch.long)
        rows = (self.row_slot >= 0).nonzero().squeeze(-1)
        slots, steps = self.row_slot[rows], self.row_step[rows]
        live = steps >= self.slot_first[slots]
        table[slots[live], steps[live] % width] = rows[live]
        self.table = table
        logger.debug("hindsight sampler table widened to %d steps", width)

    # -- queries ------------------------------------------------------------------------------------------------
    def trajectory_of(self, rows: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """The ``(trajectory id, step)`` of storage rows (recorded writes only; id ``-1``: none)."""
        rows = torch.as_tensor(rows, dtype=torch.long)
        slots = self.row_slot[rows]
        ids = torch.tensor([self.id_of_slot.get(int(s), -1) for s in slots.tolist()], dtype=torch.long)
        return ids.reshape(rows.shape), self.row_step[rows]
