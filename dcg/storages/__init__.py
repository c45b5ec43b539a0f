"""Replay-buffer storages: TorchRL's, with a faster gather of sampled rows."""

from dcg.storages.index_select_storage import IndexSelectStorage

__all__ = ["IndexSelectStorage"]
