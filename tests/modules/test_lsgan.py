"""Tests of GoalGAN's least-squares GAN."""

from __future__ import annotations

import io
from collections.abc import Iterator

import pytest
import torch

from dcg.modules import LSGAN, discriminator_loss, generator_loss


@pytest.fixture(autouse=True)
def one_thread() -> Iterator[None]:
    """Small nets on a busy 2-core machine: one thread is much faster than two."""
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(threads)


def make(seed: int = 0, **kwargs) -> LSGAN:
    torch.manual_seed(seed)
    kwargs.setdefault("low", -1.0)
    kwargs.setdefault("high", 1.0)
    return LSGAN(2, **kwargs)


def test_discriminator_loss_hand_computed() -> None:
    real, labels, fake = torch.tensor([0.5, -0.5]), torch.tensor([1.0, 0.0]), torch.tensor([0.0, 2.0])
    # GoalGAN's targets 2y - 1: (0.5 - 1)^2 + (-0.5 + 1)^2 + (0 + 1)^2 + (2 + 1)^2 = 10.5, over 4 rows
    assert discriminator_loss(real, labels, fake).item() == pytest.approx(2.625)
    assert discriminator_loss(real, labels.bool(), fake).item() == pytest.approx(2.625)
    # the 0-1 coding a = 0, b = 1: 0.25 + 0.25 + 0 + 4 = 4.5
    assert discriminator_loss(real, labels, fake, a=0.0, b=1.0).item() == pytest.approx(1.125)
    # it is the published mean((2y - 1 - D(x))^2) over labelled goals and generated goals appended with y = 0
    y = torch.cat([labels, torch.zeros(2)])
    published = (2 * y - 1 - torch.cat([real, fake])).square().mean()
    assert torch.allclose(discriminator_loss(real, labels, fake), published)
    with pytest.raises(ValueError, match="labels"):
        discriminator_loss(real, torch.ones(3), fake)


def test_generator_loss_hand_computed() -> None:
    scores = torch.tensor([1.0, -1.0, 0.0])
    assert generator_loss(scores).item() == pytest.approx(5 / 3)  # (0 + 4 + 1) / 3
    assert generator_loss(scores, c=0.0).item() == pytest.approx(2 / 3)
    assert generator_loss(torch.ones(4)).item() == 0.0


def test_architecture_and_optimizers() -> None:
    gan = make()
    linear = [m for m in gan.generator if isinstance(m, torch.nn.Linear)]
    assert [(m.in_features, m.out_features) for m in linear] == [(4, 256), (256, 256), (256, 2)]
    assert isinstance(gan.generator[-1], torch.nn.Tanh)
    linear = [m for m in gan.discriminator if isinstance(m, torch.nn.Linear)]
    assert [(m.in_features, m.out_features) for m in linear] == [(2, 128), (128, 128), (128, 1)]
    assert any(isinstance(m, torch.nn.LeakyReLU) for m in gan.discriminator)
    for optimizer in (gan.generator_optimizer, gan.discriminator_optimizer):
        assert isinstance(optimizer, torch.optim.RMSprop) and optimizer.defaults["lr"] == 1e-3
    assert (gan.a, gan.b, gan.c) == (-1.0, 1.0, 1.0)


def test_samples_inside_the_bounds() -> None:
    gan = make(low=torch.tensor([-1.0, 0.0]), high=torch.tensor([1.0, 5.0]))
    goals = gan.sample(2000, generator=torch.Generator().manual_seed(0))
    assert goals.shape == (2000, 2)
    assert bool(((goals >= gan.low) & (goals <= gan.high)).all())
    assert float(goals[:, 1].max() - goals[:, 1].min()) > 0.5  # the second axis spans its wider box
    # a saturated tanh (exactly +-1) still maps into the box
    with torch.no_grad():
        gan.generator[-2].bias.fill_(100.0)
    saturated = gan.sample(10)
    assert torch.equal(saturated, gan.high.expand(10, 2))
    assert gan.sample(0).shape == (0, 2)


def test_training_moves_samples_towards_a_point_cloud() -> None:
    gan = make()
    g = torch.Generator().manual_seed(0)
    centre = torch.tensor([0.5, -0.5])
    cloud = centre + 0.05 * torch.randn(256, 2, generator=g)
    before = (gan.sample(500, generator=g) - centre).norm(dim=-1).mean()
    stats = gan.train(cloud, torch.ones(256), iterations=150, generator=g)
    after = (gan.sample(500, generator=g) - centre).norm(dim=-1).mean()
    assert stats["iterations"] == 150 and set(stats) == {"discriminator_loss", "generator_loss", "iterations"}
    assert after < 0.5 * before and after < 0.3, (float(before), float(after))


def test_bad_goals_are_avoided() -> None:
    """Labels matter: the generator moves to the good cloud, not to the bad one."""
    gan = make(seed=1)
    g = torch.Generator().manual_seed(1)
    good = torch.tensor([0.5, 0.5]) + 0.05 * torch.randn(128, 2, generator=g)
    bad = torch.tensor([-0.5, -0.5]) + 0.05 * torch.randn(128, 2, generator=g)
    labels = torch.cat([torch.ones(128), torch.zeros(128)])
    gan.train(torch.cat([good, bad]), labels, iterations=150, generator=g)
    samples = gan.sample(500, generator=g)
    nearer_good = (samples - good.mean(0)).norm(dim=-1) < (samples - bad.mean(0)).norm(dim=-1)
    assert nearer_good.float().mean() > 0.9
    assert gan.score(good).mean() > gan.score(bad).mean()


def test_state_round_trip_including_optimizers() -> None:
    cloud = torch.tensor([0.3, 0.3]) + 0.05 * torch.randn(64, 2, generator=torch.Generator().manual_seed(0))
    gan = make()
    gan.train(cloud, torch.ones(64), iterations=5, generator=torch.Generator().manual_seed(1))
    buffer = io.BytesIO()
    torch.save(gan.state_dict(), buffer)
    buffer.seek(0)
    other = make(seed=7)
    other.load_state_dict(torch.load(buffer, weights_only=False))
    assert other.generator_optimizer.state  # the RMSProp moments came along
    for model in (gan, other):
        model.train(cloud, torch.ones(64), iterations=5, generator=torch.Generator().manual_seed(2))
    for p, q in zip(gan.parameters(), other.parameters(), strict=True):
        assert torch.equal(p, q)
    # without the optimizer state the continuation differs
    fresh = make(seed=7)
    fresh.generator.load_state_dict(gan.generator.state_dict())
    fresh.discriminator.load_state_dict(gan.discriminator.state_dict())
    gan.train(cloud, torch.ones(64), iterations=3, generator=torch.Generator().manual_seed(3))
    fresh.train(cloud, torch.ones(64), iterations=3, generator=torch.Generator().manual_seed(3))
    assert not torch.equal(gan.generator[0].weight, fresh.generator[0].weight)


def test_module_train_and_eval_modes_still_work() -> None:
    gan = make()
    assert gan.eval() is gan and not gan.training and not gan.generator.training
    assert gan.train() is gan and gan.training


def test_bad_arguments() -> None:
    with pytest.raises(ValueError, match="high must be > low"):
        LSGAN(2, low=1.0, high=1.0)
    with pytest.raises(ValueError, match="low"):
        LSGAN(2, low=torch.zeros(3), high=1.0)
    with pytest.raises(ValueError, match="a and b must differ"):
        LSGAN(2, low=-1.0, high=1.0, a=1.0, b=1.0)
    with pytest.raises(ValueError, match="gen_hidden"):
        LSGAN(2, low=-1.0, high=1.0, gen_hidden=(0,))
    gan = make()
    goals = torch.zeros(4, 2)
    with pytest.raises(ValueError, match="labels must be 0"):
        gan.train(goals, torch.full((4,), 0.5), iterations=1)
    with pytest.raises(ValueError, match="labels must have shape"):
        gan.train(goals, torch.ones(3), iterations=1)
    with pytest.raises(ValueError, match="iterations"):
        gan.train(goals, torch.ones(4), iterations=0)
    with pytest.raises(ValueError, match="goals must have shape"):
        gan.train(torch.zeros(4, 3), torch.ones(4), iterations=1)
    with pytest.raises(ValueError, match="finite"):
        gan.train(torch.full((4, 2), float("nan")), torch.ones(4), iterations=1)


def test_discriminator_slope():
    gan = LSGAN(2, low=-1.0, high=1.0, disc_slope=0.1)
    slopes = [m.negative_slope for m in gan.discriminator if isinstance(m, torch.nn.LeakyReLU)]
    assert slopes == [0.1, 0.1]
    assert [m.negative_slope for m in LSGAN(2, low=-1.0, high=1.0).discriminator if hasattr(m, "negative_slope")] == [
        0.2,
        0.2,
    ]
    for bad in (-0.1, 1.0, "x", True):
        with pytest.raises(ValueError, match="disc_slope"):
            LSGAN(2, low=-1.0, high=1.0, disc_slope=bad)


def test_tanh_span_is_the_reference_codes_goal_space() -> None:
    """With ``tanh_span=0.5`` a generated goal is the box's centre plus the tanh output times the box's width (the
    reference's ``StateGAN.sample_states``), clipped to the box, and the discriminator sees ``(goal - centre) / width``
    (its ``train``); the default keeps the box on the whole tanh range."""
    low, high = torch.tensor([-1.0, 0.0]), torch.tensor([3.0, 1.0])
    centre, width = (low + high) / 2, high - low
    _ = torch.manual_seed(0)
    gan = LSGAN(2, low=low, high=high, tanh_span=0.5)
    noise = torch.randn(256, 4)
    with torch.no_grad():
        tanh = gan.generator(noise)
        torch.testing.assert_close(gan(noise), centre + tanh * width)
    goals = torch.stack([torch.linspace(-1.0, 3.0, 7), torch.linspace(0.0, 1.0, 7)], dim=1)
    with torch.no_grad():
        expected = gan.discriminator((goals - centre) / width).squeeze(-1)
    torch.testing.assert_close(gan.score(goals), expected)
    sampled = gan.sample(4096, generator=torch.Generator().manual_seed(1))
    assert bool(((sampled >= low) & (sampled <= high)).all())
    torch.testing.assert_close(gan.denormalize(gan.normalize(goals)), goals)  # the proposer's space is unchanged

    whole = LSGAN(2, low=low, high=high)
    whole.load_state_dict(gan.state_dict())  # the span travels with the nets it was trained with
    assert whole.tanh_span == 0.5
    torch.testing.assert_close(whole.score(goals), expected)
    default = LSGAN(2, low=low, high=high)
    with torch.no_grad():  # the whole range: tanh's -1 and 1 are the box's corners
        torch.testing.assert_close(default(noise), low + 0.5 * (default.generator(noise) + 1) * width)
    for bad in (0.0, -0.5, 1.5, "x", True):
        with pytest.raises(ValueError, match="tanh_span"):
            LSGAN(2, low=low, high=high, tanh_span=bad)
