"""Neural-network modules and models of dcg: the target discriminator, GoalGAN's LSGAN, the pieces of HER's actor and
critic, and the density, value and performance models of the curricula (a goal KDE, VDS's value ensemble, CURROT's
Nadaraya-Watson regression)."""

from dcg.modules.discriminator import TargetDiscriminator
from dcg.modules.exploration import HERExploration
from dcg.modules.fixed_scale import FixedNormalScale
from dcg.modules.her_networks import HERActor, HERCritic
from dcg.modules.kde import GaussianKDE
from dcg.modules.lsgan import LSGAN, discriminator_loss, generator_loss
from dcg.modules.nadaraya_watson import NadarayaWatson
from dcg.modules.normalizer import NormalizedInput, RunningNormalizer, normalized_input
from dcg.modules.value_ensemble import ValueEnsemble

__all__ = [
    "LSGAN",
    "FixedNormalScale",
    "GaussianKDE",
    "HERActor",
    "HERCritic",
    "HERExploration",
    "NadarayaWatson",
    "NormalizedInput",
    "RunningNormalizer",
    "TargetDiscriminator",
    "ValueEnsemble",
    "discriminator_loss",
    "generator_loss",
    "normalized_input",
]
