"""dcg: directed curriculum generation for goal-conditioned reinforcement learning on TorchRL."""

from dcg.envs import gym as _gym  # noqa: F401  (registers the gymnasium ids dcg/CrossGrid-v0 and dcg/MazeGrid-v0)
from dcg.reward import GoalReward

__version__ = "0.1.0"
__all__ = ["GoalReward", "__version__"]
