"""Goal proposers: which goal each new episode starts with (:class:`GoalProposer` and its curricula)."""

from dcg.proposers.directed import DirectedHERProposer, best_per_trajectory
from dcg.proposers.directed_goalgan import DirectedGoalGANProposer, select_by_rating
from dcg.proposers.env_goals import EnvGoalProposer
from dcg.proposers.fixed import FixedGoalProposer, check_goals
from dcg.proposers.goal_buffer import GoalBuffer
from dcg.proposers.goalgan import (
    INTERMEDIATE,
    LABEL_NAMES,
    MASTERED,
    TOO_HARD,
    GoalGANProposer,
    goal_success_rates,
    label_goals,
)
from dcg.proposers.nearest import NearestAchievedGoalProposer
from dcg.proposers.proposer import GoalProposer, check_count
from dcg.proposers.targets import TargetGoalProposer
from dcg.proposers.uniform import UniformGoalProposer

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
