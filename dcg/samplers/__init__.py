"""Goal proposers (which goal an episode starts with) and replay-buffer samplers."""

from dcg.samplers.hindsight import HindsightSampler
from dcg.samplers.proposer import GoalProposer, check_count
from dcg.samplers.targets import TargetGoalProposer
from dcg.samplers.uniform import UniformGoalProposer

__all__ = ["GoalProposer", "HindsightSampler", "TargetGoalProposer", "UniformGoalProposer", "check_count"]
