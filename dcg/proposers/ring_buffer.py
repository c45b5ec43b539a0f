"""RingBuffer: what a proposer remembers of the batches it observed (achieved goals, transitions), first in first out.

MEGA samples its candidate goals from all the achieved goals seen so far (the reference keeps them in its replay
buffer), and VDS trains its value ensemble on its own buffer of transitions. Both keep them here: a fixed capacity of
rows of named tensors, the oldest overwritten first, drawn with the proposer's own generator (so a seed and a
checkpoint reproduce the draws), and a :meth:`RingBuffer.state_dict` of plain tensors (checkpoints load with
``weights_only=True``).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import torch

from dcg.proposers.checks import check_count

__all__ = ["RingBuffer"]


class RingBuffer:
    """A first-in-first-out store of up to ``capacity`` rows of named tensors, sampled uniformly with replacement.

    Storage grows with the data (doubling, up to ``capacity``), so a large capacity costs memory only once it fills.
    Every :meth:`extend` must give the same names with the same row shapes and dtypes as the first.

    Args:
        capacity (int): the most rows kept, ``>= 1``.

    Examples:
        >>> import torch
        >>> from dcg.proposers.ring_buffer import RingBuffer
        >>> buffer = RingBuffer(3)
        >>> buffer.extend({"goal": torch.tensor([[0.0], [1.0]])})
        >>> buffer.extend({"goal": torch.tensor([[2.0], [3.0]])})  # the oldest row is overwritten
        >>> len(buffer), sorted(buffer.rows()["goal"][:, 0].tolist())
        (3, [1.0, 2.0, 3.0])
        >>> buffer.sample(5, generator=torch.Generator().manual_seed(0))["goal"].shape
        torch.Size([5, 1])
    """

    def __init__(self, capacity: int) -> None:
        self.capacity = check_count(capacity, "capacity", minimum=1)
        self._data: dict[str, torch.Tensor] = {}
        self._size = 0
        self._cursor = 0  # where the next row goes, once the buffer is full

    def __len__(self) -> int:
        return self._size

    @property
    def names(self) -> tuple[str, ...]:
        """The names of the stored tensors (``()`` before the first :meth:`extend`)."""
        return tuple(self._data)

    def extend(self, rows: Mapping[str, torch.Tensor]) -> None:
        """Append the rows of ``rows`` (name -> ``[n, ...]``, the same ``n`` for all), overwriting the oldest.

        Raises:
            ValueError: if the names, row shapes or lengths do not match, or there are no tensors.
        """
        if not rows:
            raise ValueError("rows must hold at least one named tensor.")
        lengths = {name: value.shape[0] if value.ndim else -1 for name, value in rows.items()}
        if len(set(lengths.values())) != 1 or -1 in lengths.values():
            raise ValueError(f"rows must all have the same number of rows [n, ...], got {lengths}.")
        if self._data:
            if set(rows) != set(self._data):
                raise ValueError(f"rows must have the names {sorted(self._data)}, got {sorted(rows)}.")
            for name, value in rows.items():
                if value.shape[1:] != self._data[name].shape[1:]:
                    raise ValueError(
                        f"rows[{name!r}] must have rows of shape {tuple(self._data[name].shape[1:])}, got "
                        f"{tuple(value.shape[1:])}."
                    )
        n = next(iter(lengths.values()))
        if n == 0:
            return
        rows = {name: value.detach().cpu() for name, value in rows.items()}
        if n >= self.capacity:  # only the newest capacity rows stay
            self._data = {name: value[-self.capacity :].clone() for name, value in rows.items()}
            self._size, self._cursor = self.capacity, 0
            return
        self._reserve(min(self.capacity, self._size + n), rows)
        if self._size < self.capacity:  # not full: append (the cursor is at the end)
            fit = min(n, self.capacity - self._size)
            for name, value in rows.items():
                self._data[name][self._size : self._size + fit] = value[:fit]
            self._size += fit
            rows, n = {name: value[fit:] for name, value in rows.items()}, n - fit
            self._cursor = 0
        if n:
            index = (self._cursor + torch.arange(n)) % self.capacity
            for name, value in rows.items():
                self._data[name][index] = value.to(self._data[name].dtype)
            self._cursor = int((self._cursor + n) % self.capacity)

    def _reserve(self, rows_needed: int, like: Mapping[str, torch.Tensor]) -> None:
        allocated = next(iter(self._data.values())).shape[0] if self._data else 0
        if rows_needed <= allocated:
            return
        size = min(self.capacity, max(rows_needed, 2 * allocated))
        grown = {}
        for name, value in like.items():
            new = torch.zeros(size, *value.shape[1:], dtype=value.dtype)
            if name in self._data:
                new[: self._size] = self._data[name][: self._size]
            grown[name] = new
        self._data = grown

    def rows(self) -> dict[str, torch.Tensor]:
        """Every stored row, a copy (in storage order, not in the order of arrival once full)."""
        return {name: value[: self._size].clone() for name, value in self._data.items()}

    def sample(self, n: int | tuple[int, ...], *, generator: torch.Generator | None = None) -> dict[str, torch.Tensor]:
        """``n`` rows (or a ``[*n]`` grid of rows) drawn uniformly with replacement.

        Raises:
            RuntimeError: if the buffer is empty.
        """
        if self._size == 0:
            raise RuntimeError("RingBuffer.sample: the buffer is empty.")
        shape = (n,) if isinstance(n, int) else tuple(n)
        index = torch.randint(self._size, shape, generator=generator)
        return {name: value[index] for name, value in self._data.items()}

    # -- checkpointing ------------------------------------------------------------------------------------------
    def state_dict(self) -> dict[str, Any]:
        """The stored rows (plain tensors), the size and the write position."""
        return {"capacity": self.capacity, "size": self._size, "cursor": self._cursor, "data": self.rows()}

    def load_state_dict(self, state_dict: dict[str, Any]) -> None:
        """Restore a :meth:`state_dict`: the same rows in the same places, so draws repeat.

        Raises:
            ValueError: if the state is not a buffer's, holds more rows than the capacity, or is inconsistent.
        """
        if not isinstance(state_dict, dict) or not {"size", "cursor", "data"} <= set(state_dict):
            raise ValueError(f"RingBuffer.load_state_dict expects a dict from state_dict(), got {state_dict!r}.")
        size, cursor, data = int(state_dict["size"]), int(state_dict["cursor"]), dict(state_dict["data"])
        if size > self.capacity:
            raise ValueError(f"state_dict holds {size} rows, more than the capacity {self.capacity}.")
        if any(value.shape[0] != size for value in data.values()) or not 0 <= cursor < max(self.capacity, 1):
            raise ValueError(f"state_dict is inconsistent: size {size}, cursor {cursor}.")
        self._data = {name: torch.as_tensor(value).clone() for name, value in data.items()}
        self._size, self._cursor = size, cursor

    def __repr__(self) -> str:
        return f"{type(self).__name__}(capacity={self.capacity}, size={self._size}, names={list(self._data)})"
