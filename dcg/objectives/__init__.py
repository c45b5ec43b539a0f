"""Losses dcg's recipes train with, built on TorchRL's objectives."""

from dcg.objectives.foreach_soft_update import ForeachSoftUpdate
from dcg.objectives.her_ddpg import HERDDPGLoss

__all__ = ["ForeachSoftUpdate", "HERDDPGLoss"]
