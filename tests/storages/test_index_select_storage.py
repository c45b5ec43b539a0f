"""IndexSelectStorage: LazyTensorStorage's get, through index_select for batches of rows."""

import pytest
import torch
from tensordict import NonTensorData, TensorDict
from torchrl.data import LazyTensorStorage, TensorDictReplayBuffer

from dcg import GoalReward
from dcg.buffers import HindsightReplayBuffer
from dcg.storages import IndexSelectStorage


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
        return HindsightReplayBuffer(
            IndexSelectStorage(100),
            GoalReward(0.1),
            strategy="future",
            k=4,
            goal_keys=["desired_goal"],
            check_data=False,  # random rewards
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


def blocks(storage):
    """The distinct memory blocks under a storage's entries, by dtype."""
    out = {}
    for t in storage._storage.values(True, True):
        out.setdefault(t.dtype, set()).add(t.untyped_storage().data_ptr())
    return out


def test_entries_of_one_dtype_are_packed_row_by_row():
    fast, plain = pair(50, 30)
    assert all(len(ptrs) == 1 for ptrs in blocks(fast).values())
    # float entries: observation 5, action 2, next obs 5, achieved goal 2, reward 1
    assert fast._storage["observation"].stride() == (15, 1)
    assert fast._storage["image"].shape == plain._storage["image"].shape == (50, 3, 4, 4)
    rows = torch.arange(30)
    same(fast.get(rows), plain.get(rows))
    same(fast.get(rows), data(30))
    assert all(t.is_contiguous() for t in fast.get(torch.tensor([3, 1])).values(True, True))


def test_packed_false_keeps_lazy_tensor_storage_layout():
    fast = IndexSelectStorage(50, packed=False)
    fast.set(torch.arange(30), data(30))
    assert len(blocks(fast)[torch.float32]) == 5
    same(fast.get(torch.arange(30)), data(30))
    with pytest.raises(TypeError, match="packed must be a bool"):
        IndexSelectStorage(50, packed="yes")


def test_writes_land_in_the_right_columns_across_wrap_around():
    fast, plain = pair(50, 50)
    newer = data(20, seed=1)
    for s in (fast, plain):
        s.set(torch.arange(40, 60) % 50, newer)
    same(fast.get(torch.arange(50)), plain.get(torch.arange(50)))


def test_state_dict_into_a_fresh_storage_is_packed_again():
    fast, plain = pair(50, 30)
    for target in (IndexSelectStorage(50), pair(50, 30)[0]):  # fresh, and already initialised (copied in place)
        target.load_state_dict(fast.state_dict())
        assert all(len(ptrs) == 1 for ptrs in blocks(target).values())
        assert len(target) == 30
        same(target.get(torch.arange(30)), plain.get(torch.arange(30)))


def test_dumps_loads_into_a_fresh_storage_is_packed_again(tmp_path):
    fast, plain = pair(50, 30)
    fast.dumps(tmp_path / "s")
    other = IndexSelectStorage(50)
    other.loads(tmp_path / "s")
    assert all(len(ptrs) == 1 for ptrs in blocks(other).values())
    same(other.get(torch.arange(30)), plain.get(torch.arange(30)))


def test_multi_dimensional_storage():
    fast, plain = IndexSelectStorage(40, ndim=2), LazyTensorStorage(40, ndim=2)
    d = data(20).reshape(2, 10)
    for s in (fast, plain):
        TensorDictReplayBuffer(storage=s, batch_size=4).extend(d)
    assert fast._storage.batch_size == plain._storage.batch_size == (20, 2)  # [time, env]
    assert all(len(ptrs) == 1 for ptrs in blocks(fast).values())
    index = (torch.tensor([0, 1, 9]), torch.tensor([1, 0, 1]))
    same(fast.get(index), plain.get(index))
    same(fast.get(torch.tensor([9, 0])), plain.get(torch.tensor([9, 0])))


def test_consolidated_storage_keeps_its_layout():
    fast, plain = IndexSelectStorage(50, consolidated=True), LazyTensorStorage(50, consolidated=True)
    for s in (fast, plain):
        s.set(torch.arange(30), data(30))
    assert fast._storage.is_consolidated()
    same(fast.get(torch.arange(30)), plain.get(torch.arange(30)))
