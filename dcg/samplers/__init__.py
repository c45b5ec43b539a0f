"""Goal proposers (which goal an episode starts with) and replay-buffer samplers."""

from dcg.samplers.directed import DirectedHERProposer, best_per_trajectory
from dcg.samplers.fixed import FixedGoalProposer, check_goals
from dcg.samplers.hindsight import HindsightSampler
from dcg.samplers.nearest import NearestAchievedGoalProposer
from dcg.samplers.proposer import GoalProposer, check_count
from dcg.samplers.targets import TargetGoalProposer
from dcg.samplers.uniform import UniformGoalProposer

__all__ = [
    "DirectedHERProposer",
    "FixedGoalProposer",
    "GoalProposer",
    "HindsightSampler",
    "NearestAchievedGoalProposer",
    "TargetGoalProposer",
    "UniformGoalProposer",
    "best_per_trajectory",
    "check_count",
    "check_goals",
]
