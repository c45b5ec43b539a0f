"""Replay buffers: :class:`HindsightReplayBuffer`, HER in one TorchRL buffer."""

from dcg.buffers.hindsight import HindsightReplayBuffer

__all__ = ["HindsightReplayBuffer"]
