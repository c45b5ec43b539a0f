"""Goal proposers: which goal each new episode starts with (:class:`GoalProposer` and its curricula)."""

from dcg.proposers.checks import (
    Bound,
    achieved_goals,
    as_bound,
    check_count,
    check_fraction,
    check_goals,
    check_nonnegative,
    goal_box,
)
from dcg.proposers.currot import CURROTProposer, sample_ball
from dcg.proposers.currot_buffer import SuccessBuffer
from dcg.proposers.cutoff import AdaptiveCutoff, cutoff_floor
from dcg.proposers.directed import DirectedHERProposer, best_per_trajectory
from dcg.proposers.directed_goalgan import DirectedGoalGANProposer
from dcg.proposers.env_goals import EnvGoalProposer, EnvOwnGoals
from dcg.proposers.fixed import FixedGoalProposer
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
from dcg.proposers.mega import MEGAProposer, mega_choice
from dcg.proposers.nearest import NearestAchievedGoalProposer
from dcg.proposers.omega import OMEGAProposer, omega_alpha
from dcg.proposers.proposer import GoalProposer, ObserveRecord
from dcg.proposers.ring_buffer import RingBuffer
from dcg.proposers.sliced_wasserstein import sliced_wasserstein
from dcg.proposers.target_rating import TargetRating, TargetRatingMixin, select_by_rating
from dcg.proposers.targets import TargetGoalProposer
from dcg.proposers.uniform import UniformGoalProposer
from dcg.proposers.vds import VDSProposer, disagreement_choice

__all__ = [
    "INTERMEDIATE",
    "LABEL_NAMES",
    "MASTERED",
    "TOO_HARD",
    "AdaptiveCutoff",
    "Bound",
    "CURROTProposer",
    "DirectedGoalGANProposer",
    "DirectedHERProposer",
    "EnvGoalProposer",
    "EnvOwnGoals",
    "FixedGoalProposer",
    "GoalBuffer",
    "GoalGANProposer",
    "GoalProposer",
    "ObserveRecord",
    "MEGAProposer",
    "NearestAchievedGoalProposer",
    "OMEGAProposer",
    "RingBuffer",
    "SuccessBuffer",
    "TargetGoalProposer",
    "TargetRating",
    "TargetRatingMixin",
    "UniformGoalProposer",
    "VDSProposer",
    "achieved_goals",
    "as_bound",
    "best_per_trajectory",
    "check_count",
    "check_fraction",
    "check_goals",
    "check_nonnegative",
    "cutoff_floor",
    "disagreement_choice",
    "goal_box",
    "goal_success_rates",
    "label_goals",
    "mega_choice",
    "omega_alpha",
    "sample_ball",
    "select_by_rating",
    "sliced_wasserstein",
]
