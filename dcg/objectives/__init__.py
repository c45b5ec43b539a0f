"""Losses dcg's recipes train with, built on TorchRL's objectives."""

from dcg.objectives.foreach_soft_update import ForeachSoftUpdate
from dcg.objectives.her_ddpg import HERDDPGLoss
from dcg.objectives.tanh_normal_ppo import TanhNormalPPOLoss

__all__ = ["ForeachSoftUpdate", "HERDDPGLoss", "TanhNormalPPOLoss"]
