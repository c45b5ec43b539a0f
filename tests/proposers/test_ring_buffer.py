"""Tests of RingBuffer: first in first out, uniform draws from the proposer's generator, checkpointing."""

from __future__ import annotations

import pytest
import torch

from dcg.proposers import RingBuffer


def arrivals(buffer: RingBuffer) -> list[float]:
    return sorted(buffer.rows()["x"][:, 0].tolist())


def test_keeps_the_newest_rows() -> None:
    buffer = RingBuffer(5)
    for start in range(0, 12, 3):  # 0..11 in chunks of 3
        buffer.extend({"x": torch.arange(start, start + 3.0).unsqueeze(-1), "i": torch.arange(start, start + 3)})
    assert len(buffer) == 5 and arrivals(buffer) == [7.0, 8.0, 9.0, 10.0, 11.0]
    rows = buffer.rows()
    assert torch.equal(rows["x"][:, 0].long(), rows["i"])  # rows stay together
    buffer.extend({"x": torch.arange(100.0, 107.0).unsqueeze(-1), "i": torch.arange(100, 107)})  # more than capacity
    assert arrivals(buffer) == [102.0, 103.0, 104.0, 105.0, 106.0]
    buffer.extend({"x": torch.zeros(0, 1), "i": torch.zeros(0, dtype=torch.long)})
    assert len(buffer) == 5


def test_grows_with_the_data() -> None:
    buffer = RingBuffer(1000)
    buffer.extend({"x": torch.zeros(3, 2)})
    assert buffer._data["x"].shape[0] == 3  # only what is needed, doubled as it fills
    buffer.extend({"x": torch.ones(2, 2)})
    assert buffer._data["x"].shape[0] == 6 and len(buffer) == 5


def test_draws_are_uniform_and_seeded() -> None:
    buffer = RingBuffer(4)
    buffer.extend({"x": torch.arange(4.0).unsqueeze(-1)})
    draws = buffer.sample(8000, generator=torch.Generator().manual_seed(0))["x"][:, 0].long()
    counts = draws.bincount(minlength=4).float()
    assert float(((counts - 2000) ** 2 / 2000).sum()) < 16.27  # chi-square, 3 dof, 0.999
    again = buffer.sample(8000, generator=torch.Generator().manual_seed(0))["x"][:, 0].long()
    assert torch.equal(draws, again)
    assert buffer.sample((2, 3))["x"].shape == (2, 3, 1)


def test_state_round_trip_continues_identically() -> None:
    a = RingBuffer(4)
    a.extend({"x": torch.arange(6.0).unsqueeze(-1)})
    a.extend({"x": torch.tensor([[10.0]])})
    b = RingBuffer(4)
    b.load_state_dict(a.state_dict())
    for buffer in (a, b):
        buffer.extend({"x": torch.tensor([[20.0], [21.0]])})
    assert torch.equal(a.rows()["x"], b.rows()["x"])
    g1, g2 = torch.Generator().manual_seed(3), torch.Generator().manual_seed(3)
    assert torch.equal(a.sample(10, generator=g1)["x"], b.sample(10, generator=g2)["x"])


def test_errors() -> None:
    with pytest.raises(ValueError, match="capacity"):
        RingBuffer(0)
    buffer = RingBuffer(3)
    with pytest.raises(RuntimeError, match="empty"):
        buffer.sample(1)
    with pytest.raises(ValueError, match="at least one"):
        buffer.extend({})
    with pytest.raises(ValueError, match="same number of rows"):
        buffer.extend({"x": torch.zeros(2, 1), "y": torch.zeros(3, 1)})
    buffer.extend({"x": torch.zeros(2, 1)})
    with pytest.raises(ValueError, match=r"names \['x'\]"):
        buffer.extend({"y": torch.zeros(2, 1)})
    with pytest.raises(ValueError, match=r"rows of shape \(1,\)"):
        buffer.extend({"x": torch.zeros(2, 2)})
    with pytest.raises(ValueError, match="more than the capacity"):
        RingBuffer(1).load_state_dict(buffer.state_dict())
    with pytest.raises(ValueError, match="expects a dict"):
        buffer.load_state_dict({"size": 1})
