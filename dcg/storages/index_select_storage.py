"""A ``LazyTensorStorage`` that gathers sampled rows with ``index_select``, 1.7x to 2.4x faster on CPU."""

from __future__ import annotations

from typing import Any

import torch
from tensordict import TensorDictBase, is_tensor_collection
from torchrl.data import LazyTensorStorage

__all__ = ["IndexSelectStorage"]


class IndexSelectStorage(LazyTensorStorage):
    """:class:`torchrl.data.LazyTensorStorage` whose :meth:`get` reads a batch of rows with ``Tensor.index_select``.

    ``LazyTensorStorage.get(index)`` indexes its TensorDict, ``tensor[index]`` per entry: on CPU, advanced
    indexing with a long tensor is several times slower than ``index_select`` for rows of more than a few values (a
    256-row gather from a 1M-row ``[N, 63]`` tensor: about 88 against 19 us), and a replay buffer's sample is mostly
    that gather. This storage takes the fast path for what samplers hand it, a 1-D long tensor of rows within the
    stored length, when every entry is a tensor; any other index (slices, negative or out-of-range rows, masks) or
    non-tensor content goes through ``LazyTensorStorage.get`` unchanged, with its errors. The result is the same
    TensorDict, freshly allocated. Everything else (writing, ``dumps`` / ``loads``, ``state_dict``) is
    ``LazyTensorStorage``'s.

    Args:
        max_size (int): the capacity, as for ``LazyTensorStorage``.

    Keyword Args:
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
        >>> buffer = TensorDictReplayBuffer(storage=IndexSelectStorage(1000), batch_size=8)
        >>> _ = buffer.extend(data)
        >>> buffer.sample()["next", "obs"].shape
        torch.Size([8, 3])
    """

    def __init__(self, max_size: int, **kwargs: Any) -> None:
        super().__init__(max_size, **kwargs)
        self._tensor_only: tuple[TensorDictBase, bool] | None = None  # (the storage TensorDict, all entries tensors)

    def _all_tensors(self, storage: TensorDictBase) -> bool:
        cached = self._tensor_only
        if cached is None or cached[0] is not storage:  # the object, not its id: an id can be reused after loads()
            ok = all(isinstance(v, torch.Tensor) and not is_tensor_collection(v) for v in storage.values(True, True))
            cached = self._tensor_only = (storage, ok)
        return cached[1]

    def get(self, index: Any) -> Any:
        storage = self._storage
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
            if int(low) >= 0 and int(high) < self._len_along_dim0:
                return storage._fast_apply(
                    lambda t: t.index_select(0, index),
                    batch_size=[len(index), *storage.batch_size[1:]],
                    propagate_lock=False,
                )
        return super().get(index)
