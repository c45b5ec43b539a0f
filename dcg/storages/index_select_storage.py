"""A ``LazyTensorStorage`` that gathers sampled rows fast on CPU: rows packed together, read with ``index_select``."""

from __future__ import annotations

import math
from typing import Any

import torch
from tensordict import TensorDictBase, is_tensor_collection
from torchrl.data import LazyTensorStorage

from dcg._compat import apply_unchecked, set_storage_tensors, storage_tensors

__all__ = ["IndexSelectStorage"]


class IndexSelectStorage(LazyTensorStorage):
    """:class:`torchrl.data.LazyTensorStorage` that packs the entries of a row together and gathers by ``index_select``.

    A replay buffer's sample is mostly a gather of a few hundred random rows from a large storage, and on CPU two
    things make ``LazyTensorStorage``'s gather slow:

    * ``LazyTensorStorage.get(index)`` indexes its TensorDict, ``tensor[index]`` per entry, and on CPU advanced
      indexing with a long tensor is slower than ``index_select`` for rows of more than a few values (see
      ``docs/benchmarks.md``, section "HER sampling"). This storage takes the ``index_select`` path for what samplers
      hand it, a 1-D long tensor of rows within the stored length, when every entry is a tensor; any other index
      (slices, negative or out-of-range rows, masks) or non-tensor content goes through ``LazyTensorStorage.get``
      unchanged, with its errors.
    * ``LazyTensorStorage`` allocates one tensor per entry, so a row of ``observation``, ``action``,
      ``("next", "observation")``, ... lies in as many places in memory, and each is a cache miss in a storage far
      larger than the cache. With ``packed=True`` (the default) the entries of one dtype are column blocks of one
      ``[*batch, features]`` tensor, so a row's floats are contiguous and a sampled row is fetched from memory once
      (see ``docs/benchmarks.md``, section "HER sampling", for the gather times). The entries are views of those
      tensors: writing, ``state_dict`` / ``load_state_dict`` and ``dumps`` / ``loads`` are ``LazyTensorStorage``'s,
      and a storage filled from a state dict or a dump is packed again.

    The result of :meth:`get` is the same TensorDict as ``LazyTensorStorage``'s, freshly allocated and contiguous.

    Args:
        max_size (int): the capacity, as for ``LazyTensorStorage``.

    Keyword Args:
        packed (bool): lay the entries of one dtype out row by row in one tensor (see above). Defaults to ``True``;
            ignored with ``consolidated=True`` (tensordict's own layout, kept as ``LazyTensorStorage`` makes it).
        **kwargs: passed to ``LazyTensorStorage`` (``device``, ``ndim``, ...).

    Examples:
        >>> import torch
        >>> from tensordict import TensorDict
        >>> from torchrl.data import LazyTensorStorage, TensorDictReplayBuffer
        >>> from dcg.storages import IndexSelectStorage
        >>> data = TensorDict({"obs": torch.randn(100, 3), "next": {"obs": torch.randn(100, 3)}}, [100])
        >>> fast, plain = IndexSelectStorage(1000), LazyTensorStorage(1000)
        >>> _ = fast.set(torch.arange(100), data), plain.set(torch.arange(100), data)
        >>> rows = torch.tensor([5, 0, 99, 5])
        >>> bool((fast.get(rows) == plain.get(rows)).all())
        True
        >>> from dcg._compat import storage_tensors
        >>> storage_tensors(fast)["obs"].stride()  # a column block of one [1000, 6] tensor
        (6, 1)
        >>> buffer = TensorDictReplayBuffer(storage=IndexSelectStorage(1000), batch_size=8)
        >>> _ = buffer.extend(data)
        >>> buffer.sample()["next", "obs"].shape
        torch.Size([8, 3])
    """

    def __init__(self, max_size: int, *, packed: bool = True, **kwargs: Any) -> None:
        if not isinstance(packed, bool):
            raise TypeError(f"packed must be a bool, got {packed!r}")
        super().__init__(max_size, **kwargs)
        self.packed = packed
        self._tensor_only: tuple[TensorDictBase, bool] | None = None  # (the storage TensorDict, all entries tensors)

    def _all_tensors(self, storage: TensorDictBase) -> bool:
        cached = self._tensor_only
        if cached is None or cached[0] is not storage:  # the object, not its id: an id can be reused after loads()
            ok = all(isinstance(v, torch.Tensor) and not is_tensor_collection(v) for v in storage.values(True, True))
            cached = self._tensor_only = (storage, ok)
        return cached[1]

    def _pack(self, copy: bool) -> None:
        """Replace the storage's entries by column blocks of one tensor per dtype (with their content if ``copy``)."""
        storage = storage_tensors(self)
        if self.consolidated or not (self.packed and is_tensor_collection(storage) and self._all_tensors(storage)):
            return  # consolidated=True asked for tensordict's own single-storage layout: keep it
        batch = storage.batch_size
        leaves = list(storage.items(True, True))
        widths: dict[tuple[torch.dtype, torch.device], int] = {}
        for _, t in leaves:
            group = (t.dtype, t.device)
            widths[group] = widths.get(group, 0) + math.prod(t.shape[len(batch) :])
        blocks = {
            (dtype, device): torch.empty(*batch, w, dtype=dtype, device=device) for (dtype, device), w in widths.items()
        }
        offsets = dict.fromkeys(widths, 0)
        out = storage.empty(recurse=True)
        for key, t in leaves:
            group = (t.dtype, t.device)
            start, features = offsets[group], t.shape[len(batch) :]
            offsets[group] = start + math.prod(features)
            view = (
                blocks[group][..., start : offsets[group]].unflatten(-1, features)
                if features
                else blocks[group][..., start]
            )
            if copy:
                view.copy_(t)
            out.set(key, view)
        set_storage_tensors(self, out)

    def _init_standard(self, data: Any) -> None:
        # upstream's hook (dcg._compat.OVERRIDDEN_HOOKS): it allocates the storage at the first write
        super()._init_standard(data)
        self._pack(copy=False)

    def load_state_dict(self, state_dict: dict[str, Any]) -> None:
        was_initialized = self.initialized
        super().load_state_dict(state_dict)
        if not was_initialized:  # LazyTensorStorage cloned the state dict's entries: pack them
            self._pack(copy=True)

    def get(self, index: Any) -> Any:
        storage = storage_tensors(self)
        if (
            isinstance(index, torch.Tensor)
            and index.ndim == 1
            and index.dtype == torch.long
            and self.initialized
            and is_tensor_collection(storage)
            and index.device == storage.device
            and self._all_tensors(storage)
        ):
            if index.numel() == 0:
                return super().get(index)
            low, high = torch.aminmax(index)
            stored = len(self) if self.ndim == 1 else self.shape[0]  # the rows written, along the first dimension
            if int(low) >= 0 and int(high) < stored:
                return apply_unchecked(
                    storage, lambda t: t.index_select(0, index), [len(index), *storage.batch_size[1:]]
                )
        return super().get(index)
