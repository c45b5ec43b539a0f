"""Transforms that dcg composes into envs and replay buffers."""

from dcg.transforms.hindsight_relabel import HindsightRelabel
from dcg.transforms.reset_goal import ResetGoal

__all__ = ["HindsightRelabel", "ResetGoal"]
