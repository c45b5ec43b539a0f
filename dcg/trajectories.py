"""Trajectories in collected data: ids from done flags, the trajectory ids of a batch, the rows a collector kept.

TorchRL collectors write a trajectory id per step (``("collector", "traj_ids")``) and, with ``split_trajs=True``, a
mask of the rows that hold data (``("collector", "mask")``). Data without ids (an :meth:`~torchrl.envs.EnvBase.rollout`
of shape ``[n_envs, T]``, a stream of transitions from one env) is split into trajectories at its done flags. These
helpers are shared by the proposers that learn from trajectories and by :class:`dcg.samplers.HindsightSampler`.
"""

from __future__ import annotations

import torch
from tensordict import NestedKey, TensorDictBase

__all__ = ["collector_mask", "finished_episodes", "split_at_done", "trajectory_ids"]


def split_at_done(done: torch.Tensor) -> torch.Tensor:
    """Trajectory ids of the steps of ``done`` ``[..., T]``, split at the done flags along the last (time) dimension.

    A trajectory ends at its done step; the next step starts a new one. Every row of the leading dimensions (an env)
    starts a new trajectory. Ids are ``row * (T + 1) + k`` for the ``k``-th trajectory of row ``row``, so they
    increase in (row, time) order; for a 1-D ``done`` they are ``0, 1, 2, ...`` (add an offset to continue a
    numbering across calls).

    Args:
        done (tensor [..., T]): done flags (bool or ``{0, 1}``), time last; at least 1-D.

    Returns:
        the int64 ids of the steps, flattened to ``[done.numel()]`` (on ``done``'s device).

    Raises:
        ValueError: if ``done`` is 0-d.

    Examples:
        >>> import torch
        >>> from dcg.trajectories import split_at_done
        >>> split_at_done(torch.tensor([False, True, False, False, True, False])).tolist()
        [0, 0, 1, 1, 1, 2]
        >>> split_at_done(torch.tensor([[True, False], [False, False]])).tolist()  # a row starts a new trajectory
        [0, 1, 3, 3]
    """
    if not isinstance(done, torch.Tensor) or done.ndim == 0:
        got = tuple(done.shape) if isinstance(done, torch.Tensor) else type(done).__name__
        raise ValueError(f"done must be a tensor [..., T] with a time dimension, got {got}.")
    done = done.long()
    steps = done.shape[-1]
    segment = done.cumsum(-1) - done  # the number of trajectories that ended before each step
    row = torch.arange(done.shape[:-1].numel(), device=done.device).reshape(*done.shape[:-1], 1)
    return (row * (steps + 1) + segment).reshape(-1)


def trajectory_ids(
    batch: TensorDictBase,
    n: int | None = None,
    *,
    traj_key: NestedKey = ("collector", "traj_ids"),
    done_key: NestedKey = ("next", "done"),
    who: str = "observe",
) -> torch.Tensor:
    """The trajectory id of every row of a collected ``batch``, flat ``[N]`` int64 on the CPU.

    The ids are the ``traj_key`` entry when present; otherwise the batch (``[..., T]``, time last) is split at its
    ``done_key`` flags with :func:`split_at_done`.

    Args:
        batch (TensorDictBase): collected data, ``[n_envs, T]`` or flat ``[N]``.
        n (int, optional): the number of rows ``N`` the ids must match. Default ``batch.numel()``.

    Keyword Args:
        traj_key (NestedKey): the trajectory ids. Default ``("collector", "traj_ids")``.
        done_key (NestedKey): the done flags used without ``traj_key``. Default ``("next", "done")``.
        who (str): the caller, named in the errors. Default ``"observe"``.

    Raises:
        ValueError: if the ids do not hold one value per row.
        KeyError: if the batch has neither ids nor done flags with a time dimension.

    Examples:
        >>> import torch
        >>> from tensordict import TensorDict
        >>> from dcg.trajectories import trajectory_ids
        >>> done = torch.tensor([[False, True, False], [False, False, True]]).unsqueeze(-1)
        >>> trajectory_ids(TensorDict({("next", "done"): done}, batch_size=[2, 3])).tolist()
        [0, 0, 1, 4, 4, 4]
    """
    n = batch.numel() if n is None else n
    ids = batch.get(traj_key, None)
    if ids is not None:
        if ids.numel() != n:
            raise ValueError(
                f"batch[{traj_key!r}] must hold one trajectory id per row ({n}), got shape {tuple(ids.shape)}."
            )
        return ids.reshape(-1).cpu().long()
    done = batch.get(done_key, None)
    if done is None or batch.batch_dims == 0:
        raise KeyError(
            f"{who}: the batch has neither trajectory ids {traj_key!r} nor done flags {done_key!r} (with a time "
            "dimension) to split it into trajectories."
        )
    return split_at_done(done.reshape(*batch.batch_size).cpu())


def collector_mask(
    batch: TensorDictBase, n: int | None = None, *, mask_key: NestedKey = ("collector", "mask")
) -> torch.Tensor | None:
    """The rows of ``batch`` that hold data, a flat ``[N]`` bool CPU mask, or ``None`` to keep every row.

    Collectors with ``split_trajs=True`` pad trajectories to a common length and mark the real rows in
    ``("collector", "mask")``. A mask that does not hold one flag per row (``N`` rows) is ignored.

    Args:
        batch (TensorDictBase): collected data.
        n (int, optional): the number of rows ``N``. Default ``batch.numel()``.

    Keyword Args:
        mask_key (NestedKey): the mask entry. Default ``("collector", "mask")``.

    Examples:
        >>> import torch
        >>> from tensordict import TensorDict
        >>> from dcg.trajectories import collector_mask
        >>> batch = TensorDict({("collector", "mask"): torch.tensor([[True, False], [True, True]])}, batch_size=[2, 2])
        >>> collector_mask(batch).tolist()
        [True, False, True, True]
        >>> collector_mask(TensorDict({}, batch_size=[3])) is None
        True
    """
    mask = batch.get(mask_key, None)
    if mask is None or mask.numel() != (batch.numel() if n is None else n):
        return None
    return mask.reshape(-1).cpu().bool()


def finished_episodes(
    batch: TensorDictBase,
    *,
    success_key: NestedKey = ("next", "success"),
    traj_key: NestedKey = ("collector", "traj_ids"),
    done_key: NestedKey = ("next", "done"),
    mask_key: NestedKey = ("collector", "mask"),
    who: str = "observe",
) -> tuple[torch.Tensor, torch.Tensor]:
    """The episodes that end in ``batch``: the flat index of each one's first row and whether it succeeded.

    An episode is a trajectory (:func:`trajectory_ids`) with a ``done_key`` flag among its rows (without done flags,
    every trajectory counts); it succeeded if ``success_key`` is true at any of its rows. Rows outside the
    collector's mask (:func:`collector_mask`) are left out. A trajectory that a batch cuts off is counted in the
    batch where it ends, so that every episode is counted once.

    Args:
        batch (TensorDictBase): collected data, ``[n_envs, T]`` or flat ``[N]``.

    Keyword Args:
        success_key (NestedKey): the success flags. Default ``("next", "success")``.
        traj_key, done_key, mask_key (NestedKey): as for :func:`trajectory_ids` and :func:`collector_mask`.
        who (str): the caller, named in the errors. Default ``"observe"``.

    Returns:
        ``(first_rows, success)``: int64 ``[E]`` indices into the flattened batch and bool ``[E]``, in increasing
        trajectory id.

    Raises:
        KeyError: naming ``who``, if the success flags are missing.
        ValueError: if they do not hold one flag per row.

    Examples:
        >>> import torch
        >>> from tensordict import TensorDict
        >>> from dcg.trajectories import finished_episodes
        >>> done = torch.tensor([[False, True, False], [False, False, True]]).unsqueeze(-1)
        >>> success = torch.tensor([[False, True, True], [False, False, False]]).unsqueeze(-1)
        >>> batch = TensorDict({("next", "done"): done, ("next", "success"): success}, batch_size=[2, 3])
        >>> first, succeeded = finished_episodes(batch)  # env 0's second episode has not ended
        >>> first.tolist(), succeeded.tolist()
        ([0, 3], [True, False])
    """
    n = batch.numel()
    success = batch.get(success_key, None)
    if success is None:
        raise KeyError(f"{who}: the batch has no {success_key!r} entry (the episodes' success).")
    if success.numel() != n:
        raise ValueError(f"batch[{success_key!r}] must hold one flag per row ({n}), got shape {tuple(success.shape)}.")
    ids = trajectory_ids(batch, n, traj_key=traj_key, done_key=done_key, who=who)
    success = success.reshape(-1).cpu().bool()
    done = batch.get(done_key, None)
    done = done.reshape(-1).cpu().bool() if done is not None and done.numel() == n else torch.ones(n, dtype=torch.bool)
    rows = torch.arange(n)
    keep = collector_mask(batch, n, mask_key=mask_key)
    if keep is not None:
        ids, success, done, rows = ids[keep], success[keep], done[keep], rows[keep]
    if rows.numel() == 0:
        return torch.empty(0, dtype=torch.long), torch.empty(0, dtype=torch.bool)
    unique, inverse = torch.unique(ids, return_inverse=True)
    g = unique.shape[0]
    first = torch.full((g,), n, dtype=torch.long).scatter_reduce(0, inverse, rows, reduce="amin")
    succeeded = torch.zeros(g, dtype=torch.long).scatter_reduce(0, inverse, success.long(), reduce="amax")
    ended = torch.zeros(g, dtype=torch.long).scatter_reduce(0, inverse, done.long(), reduce="amax")
    ended = ended.bool()
    return first[ended], succeeded[ended].bool()
