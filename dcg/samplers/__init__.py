"""Replay-buffer samplers: which stored rows a batch is made of (:class:`HindsightSampler`), and HER's strategies."""

from dcg.samplers.hindsight import HindsightSampler, info_keys
from dcg.samplers.strategies import STRATEGIES, HindsightStrategy
from dcg.samplers.trajectory_index import TrajectoryIndex

__all__ = ["STRATEGIES", "HindsightSampler", "HindsightStrategy", "TrajectoryIndex", "info_keys"]
