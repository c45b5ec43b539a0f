"""dcg: directed curriculum generation for goal-conditioned reinforcement learning on TorchRL."""

from dcg.reward import GoalReward

__version__ = "0.1.0"
__all__ = ["GoalReward", "__version__"]
