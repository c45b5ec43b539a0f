"""Neural-network modules of dcg: the target discriminator and the pieces of HER's actor and critic."""

from dcg.modules.discriminator import TargetDiscriminator
from dcg.modules.exploration import HERExploration
from dcg.modules.normalizer import NormalizedInput, RunningNormalizer, normalized_input

__all__ = ["HERExploration", "NormalizedInput", "RunningNormalizer", "TargetDiscriminator", "normalized_input"]
