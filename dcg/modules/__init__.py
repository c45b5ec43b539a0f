"""Neural-network modules of dcg: the target discriminator, GoalGAN's LSGAN and the pieces of HER's actor and critic."""

from dcg.modules.discriminator import TargetDiscriminator
from dcg.modules.exploration import HERExploration
from dcg.modules.fixed_scale import FixedNormalScale
from dcg.modules.her_networks import HERActor, HERCritic
from dcg.modules.lsgan import LSGAN, discriminator_loss, generator_loss
from dcg.modules.normalizer import NormalizedInput, RunningNormalizer, normalized_input

__all__ = [
    "LSGAN",
    "FixedNormalScale",
    "HERActor",
    "HERCritic",
    "HERExploration",
    "NormalizedInput",
    "RunningNormalizer",
    "TargetDiscriminator",
    "discriminator_loss",
    "generator_loss",
    "normalized_input",
]
