"""IndexSelectStorage: LazyTensorStorage's get, through index_select for batches of rows."""

import pytest
import torch
from tensordict import NonTensorData, TensorDict
from torchrl.data import LazyTensorStorage, TensorDictReplayBuffer

from dcg import GoalReward
from dcg.samplers import HindsightSampler
from dcg.storages import IndexSelectStorage
from dcg.transforms import HindsightRelabel


def data(n, seed=0):
    g = torch.Generator().manual_seed(seed)
    return TensorDict(
        {
            "observation": torch.randn(n, 5, generator=g),
            "action": torch.randn(n, 2, generator=g),
            "collector": {"traj_ids": torch.arange(n) // 10},
            "next": {
                "observation": torch.randn(n, 5, generator=g),
                "achieved_goal": torch.randn(n, 2, generator=g),
                "reward": torch.randn(n, 1, generator=g),
                "done": torch.arange(n)[:, None] % 10 == 9,
            },
            "image": torch.randint(0, 255, (n, 3, 4, 4), generator=g, dtype=torch.uint8),
        },
        [n],
    )


def pair(capacity, n):
    fast, plain = IndexSelectStorage(capacity), LazyTensorStorage(capacity)
    for s in (fast, plain):
        s.set(torch.arange(n), data(n))
    return fast, plain


def same(a, b):
    assert a.batch_size == b.batch_size
    assert set(a.keys(True, True)) == set(b.keys(True, True))
    for key in a.keys(True, True):
        assert a[key].dtype == b[key].dtype
        torch.testing.assert_close(a[key], b[key], rtol=0, atol=0)


@pytest.mark.parametrize("n", [30, 50])  # partly filled and full
def test_rows_match_lazy_tensor_storage(n):
    fast, plain = pair(50, n)
    for seed in range(5):
        rows = torch.randint(n, (64,), generator=torch.Generator().manual_seed(seed))
        same(fast.get(rows), plain.get(rows))


@pytest.mark.parametrize(
    "index", [torch.tensor([-1, 3]), slice(2, 9), 4, [1, 2, 2], torch.tensor([], dtype=torch.long)]
)
def test_other_indices_fall_back(index):
    fast, plain = pair(50, 30)
    same(fast.get(index), plain.get(index))


def test_rows_beyond_the_stored_length_raise_like_lazy_tensor_storage():
    fast, plain = pair(50, 30)
    for storage in (fast, plain):
        with pytest.raises(IndexError):
            storage.get(torch.tensor([0, 30]))


def test_the_result_is_a_copy():
    fast, _ = pair(50, 30)
    out = fast.get(torch.tensor([0, 1]))
    out["observation"].zero_()
    assert fast.get(torch.tensor([0]))["observation"].abs().sum() > 0


def test_non_tensor_content_falls_back():
    fast, plain = IndexSelectStorage(10), LazyTensorStorage(10)
    td = TensorDict({"x": torch.arange(4.0), "tag": NonTensorData("a", batch_size=[4])}, [4])
    for s in (fast, plain):
        s.set(torch.arange(4), td)
    rows = torch.tensor([3, 1])
    assert fast.get(rows)["x"].tolist() == plain.get(rows)["x"].tolist() == [3.0, 1.0]


def test_in_a_hindsight_buffer_with_a_round_trip(tmp_path):
    torch.manual_seed(0)

    def buffer():
        sampler = HindsightSampler(strategy="future", k=4)
        return TensorDictReplayBuffer(
            storage=IndexSelectStorage(100),
            sampler=sampler,
            transform=HindsightRelabel(sampler, GoalReward(0.1), goal_keys=["desired_goal"]),
            batch_size=32,
        )

    rb = buffer()
    d = data(130)
    d["desired_goal"] = torch.zeros(130, 2)
    d["next", "success"] = torch.zeros(130, 1, dtype=torch.bool)
    rb.extend(d)  # wraps: rows 0-29 hold the last 30 transitions
    batch = rb.sample()
    stored = rb.storage._storage
    relabelled = ("desired_goal", ("next", "reward"), ("next", "success"), "relabelled", "index")
    same(batch.exclude(*relabelled), stored[batch["index"]].exclude(*relabelled))
    rb.dumps(tmp_path / "rb")
    other = buffer()
    other.loads(tmp_path / "rb")
    rows = torch.arange(100)
    same(other.storage.get(rows), rb.storage.get(rows))
