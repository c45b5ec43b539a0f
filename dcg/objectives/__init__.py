"""Losses dcg's recipes train with, built on TorchRL's objectives."""

from dcg.objectives.her_ddpg import HERDDPGLoss

__all__ = ["HERDDPGLoss"]
