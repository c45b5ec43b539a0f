"""Replay-buffer samplers: which stored rows a batch is made of (:class:`HindsightSampler`)."""

from dcg.samplers.hindsight import HindsightSampler

__all__ = ["HindsightSampler"]
