"""Goal proposers (which goal an episode starts with) and replay-buffer samplers."""

from dcg.samplers.directed import DirectedHERProposer, best_per_trajectory
from dcg.samplers.directed_goalgan import DirectedGoalGANProposer, select_by_rating
from dcg.samplers.env_goals import EnvGoalProposer
from dcg.samplers.fixed import FixedGoalProposer, check_goals
from dcg.samplers.goal_buffer import GoalBuffer
from dcg.samplers.goalgan import (
    INTERMEDIATE,
    LABEL_NAMES,
    MASTERED,
    TOO_HARD,
    GoalGANProposer,
    goal_success_rates,
    label_goals,
)
from dcg.samplers.hindsight import HindsightSampler
from dcg.samplers.nearest import NearestAchievedGoalProposer
from dcg.samplers.proposer import GoalProposer, check_count
from dcg.samplers.targets import TargetGoalProposer
from dcg.samplers.uniform import UniformGoalProposer

__all__ = [
    "INTERMEDIATE",
    "LABEL_NAMES",
    "MASTERED",
    "TOO_HARD",
    "DirectedGoalGANProposer",
    "DirectedHERProposer",
    "EnvGoalProposer",
    "FixedGoalProposer",
    "GoalBuffer",
    "GoalGANProposer",
    "GoalProposer",
    "HindsightSampler",
    "NearestAchievedGoalProposer",
    "TargetGoalProposer",
    "UniformGoalProposer",
    "best_per_trajectory",
    "check_count",
    "check_goals",
    "goal_success_rates",
    "label_goals",
    "select_by_rating",
]
