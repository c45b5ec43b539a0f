"""Coverage evaluation: the fraction of a fixed set of evaluation goals that the current policy reaches.

The thesis (section 4.1) measures progress as *coverage*: 100 uniform feasible goals of the whole space and 50 of
the target region, each tried once by the deterministic policy from the start state; a goal counts as covered when
the policy reaches it at any step of the episode. :func:`coverage` runs all goals in one batched env,
:func:`grid_goal_sets` draws the two evaluation sets of a grid layout, fixed by a seed.
"""

from __future__ import annotations

import logging
from collections.abc import Callable

import torch
from tensordict import TensorDictBase
from tensordict.utils import NestedKey, unravel_key
from torchrl.envs import Compose, EnvBase, Transform, TransformedEnv
from torchrl.envs.utils import ExplorationType, set_exploration_type

from dcg.envs.layout import EVAL_SEED, Layout, get_layout
from dcg.proposers.checks import check_count, check_goals
from dcg.proposers.fixed import FixedGoalProposer
from dcg.proposers.proposer import GoalProposer
from dcg.transforms.reset_goal import ResetGoal

__all__ = ["coverage", "grid_goal_sets", "MakeEnv"]

logger = logging.getLogger(__name__)

MakeEnv = Callable[[int, GoalProposer], EnvBase]
"""``make_env(batch_size, proposer) -> env``: a batched env whose goals come from ``ResetGoal(proposer)``."""

Policy = Callable[[TensorDictBase], TensorDictBase]


def _reset_goal_transforms(env: EnvBase) -> list[ResetGoal]:
    found: list[ResetGoal] = []
    while isinstance(env, TransformedEnv):
        stack: list[Transform] = [env.transform]
        while stack:
            transform = stack.pop()
            if isinstance(transform, ResetGoal):
                found.append(transform)
            elif isinstance(transform, Compose):
                stack.extend(transform.transforms)
        env = env.base_env
    return found


def _horizon(env: EnvBase, max_steps: int | None) -> int:
    if max_steps is not None:
        max_steps = check_count(max_steps, "max_steps")
        if max_steps < 1:
            raise ValueError(f"max_steps must be an int >= 1, got {max_steps}.")
        return max_steps
    base = env.base_env if isinstance(env, TransformedEnv) else env
    horizon = getattr(base, "horizon", None)
    if horizon is None:
        raise ValueError(f"the env {type(base).__name__} has no horizon attribute; pass max_steps.")
    return int(horizon)


def coverage(
    env: EnvBase | MakeEnv,
    policy: Policy | None,
    goals: torch.Tensor,
    *,
    goal_key: NestedKey = "desired_goal",
    success_key: NestedKey = "success",
    max_steps: int | None = None,
) -> tuple[float, torch.Tensor]:
    """The fraction of ``goals`` that the deterministic ``policy`` reaches within the horizon.

    Every goal gets one episode from the env's start state; it is *reached* when ``("next", success_key)`` is
    ``True`` at any step (the reset output's success is not used: it may refer to the base env's own goal). The
    episodes run batched, under :func:`torch.no_grad` and ``set_exploration_type(ExplorationType.DETERMINISTIC)``,
    through ``env.rollout(max_steps or horizon, policy, break_when_any_done=False, auto_reset=True)``.

    The goals reach the env through its :class:`~dcg.transforms.ResetGoal` transform, whose proposer is replaced,
    for the evaluation, by a :class:`~dcg.proposers.FixedGoalProposer` so that a full reset assigns goal ``i`` to env
    ``i``. ``env`` is either

    - a factory ``make_env(batch_size, proposer) -> EnvBase`` (:data:`MakeEnv`): called once with
      ``batch_size = len(goals)`` and the fixed proposer; it returns a ``TransformedEnv`` that ends with
      ``ResetGoal(proposer)`` plus whatever observation transforms the policy needs. All goals run in one batch.
    - or an already-built env containing exactly one ``ResetGoal`` (e.g. the training env, or a cached evaluation
      env): its proposer is swapped for the fixed one during the call and restored afterwards. An env of batch
      ``B`` evaluates the goals ``B`` at a time (``ceil(m / B)`` rollouts); the env is reset and stepped, so do
      not call this in the middle of a collection with the same env object.

    Args:
        env (EnvBase or callable): the env or the env factory, see above.
        policy (callable or None): the policy, ``policy(tensordict) -> tensordict`` writing ``"action"`` (a
            TorchRL actor); ``None`` takes random actions.
        goals (tensor [m, goal_dim]): the evaluation goals, ``m >= 1``, finite, inside the env's goal space.

    Keyword Args:
        goal_key (NestedKey): the goal entry (checked to hold the evaluated goals). Default ``"desired_goal"``.
        success_key (NestedKey): the success flag under ``"next"``. Default ``"success"``.
        max_steps (int, optional): steps per episode. Default: the base env's ``horizon`` attribute.

    Returns:
        ``(fraction, reached)``: the covered fraction (a float in ``[0, 1]``) and a CPU bool tensor ``[m]``.

    Raises:
        TypeError / ValueError: for bad goals, a bad ``max_steps``, an env without a horizon, or an env with no or
            several ``ResetGoal`` transforms.
        RuntimeError: if the episodes did not start with the evaluated goals (the env ignores its ``ResetGoal``).

    Examples:
        >>> import torch
        >>> from torchrl.envs import TransformedEnv
        >>> from dcg.envs import CrossGrid
        >>> from dcg.evaluation import coverage
        >>> from dcg.proposers import UniformGoalProposer
        >>> from dcg.transforms import ResetGoal
        >>> def make_env(batch_size, proposer):
        ...     return TransformedEnv(CrossGrid(batch_size=batch_size), ResetGoal(proposer))
        >>> def go_right(td):  # a scripted policy: full acceleration along +x
        ...     return td.set("action", torch.tensor([1.0, 0.0]).expand(*td.batch_size, 2))
        >>> goals = torch.tensor([[0.5, 0.0], [0.95, 0.05], [-0.5, 0.0], [0.0, 0.8]])
        >>> fraction, reached = coverage(make_env, go_right, goals)
        >>> fraction, reached.tolist()
        (0.5, [True, True, False, False])
        >>> env = make_env(3, UniformGoalProposer(-1, 1, goal_dim=2))  # an already-built env, of any batch size
        >>> coverage(env, go_right, goals)[1].tolist()  # its proposer is swapped for the call, then restored
        [True, True, False, False]
        >>> type(env.transform.proposer).__name__
        'UniformGoalProposer'
    """
    goals = check_goals(goals, "goals").cpu()
    m = goals.shape[0]
    proposer = FixedGoalProposer(goals)
    if not isinstance(env, EnvBase):
        if not callable(env):
            raise TypeError(f"env must be an EnvBase or a callable make_env(batch_size, proposer), got {env!r}.")
        env = env(m, proposer)
        if not isinstance(env, EnvBase):
            raise TypeError(f"make_env(batch_size, proposer) must return an EnvBase, got {type(env).__name__}.")
    transforms = _reset_goal_transforms(env)
    if len(transforms) != 1:
        raise ValueError(
            f"env must contain exactly one ResetGoal transform (which assigns the evaluated goals), found "
            f"{len(transforms)}."
        )
    (reset_goal,) = transforms
    steps = _horizon(env, max_steps)
    goal_key, next_success_key = unravel_key(goal_key), unravel_key(("next", success_key))
    batch = env.batch_size.numel()
    reached = torch.zeros(m, dtype=torch.bool)
    previous = reset_goal.proposer
    reset_goal.proposer = proposer
    try:
        with torch.no_grad(), set_exploration_type(ExplorationType.DETERMINISTIC):
            for first in range(0, m, batch):
                proposer.position = first % m
                rollout = env.rollout(steps, policy, break_when_any_done=False, auto_reset=True)
                index = (first + torch.arange(batch)) % m
                started = rollout.get(goal_key, None)
                if started is None:
                    raise KeyError(f"the rollout has no {goal_key!r} entry (goal_key).")
                started = started[..., 0, :].reshape(batch, -1).cpu()
                if started.shape != goals[index].shape or not torch.allclose(started.float(), goals[index]):
                    raise RuntimeError(
                        f"the episodes did not start with the evaluated goals in {goal_key!r}: does the env's "
                        "ResetGoal set the goal the env uses?"
                    )
                success = rollout.get(next_success_key, None)
                if success is None:
                    raise KeyError(f"the rollout has no {next_success_key!r} entry (success_key={success_key!r}).")
                success = success.reshape(batch, rollout.shape[-1], -1)
                success = success.bool().any(-1).any(-1).cpu()
                valid = first + torch.arange(batch) < m
                reached[index[valid]] = success[valid]
    finally:
        reset_goal.proposer = previous
    fraction = float(reached.float().mean())
    logger.debug("coverage: %d of %d goals reached in %d steps.", int(reached.sum()), m, steps)
    return fraction, reached


def grid_goal_sets(
    layout: Layout | str, *, n_space: int = 100, n_target: int = 50, seed: int = EVAL_SEED
) -> dict[str, torch.Tensor]:
    """The evaluation goals of a grid layout: uniform feasible goals and goals of the target region.

    The thesis evaluates on 100 uniform feasible goals of the whole space and 50 of the target region. The two sets
    come from two generators seeded from ``seed``, so each depends only on ``seed`` and its own size.

    Args:
        layout (Layout or str): the layout, or ``"crossgrid"`` / ``"mazegrid"``.

    Keyword Args:
        n_space (int): the number of uniform feasible goals. Default ``100``.
        n_target (int): the number of target-region goals. Default ``50``.
        seed (int): fixes both sets. Default :data:`dcg.envs.layout.EVAL_SEED` (``1234``), the recipes' and the
            results' evaluation seed (:meth:`Layout.eval_goals <dcg.envs.layout.Layout.eval_goals>` gives the same).

    Returns:
        ``{"space": tensor [n_space, 2], "target": tensor [n_target, 2]}`` (CPU, float32).

    Examples:
        >>> from dcg.envs import CROSSGRID
        >>> from dcg.evaluation import grid_goal_sets
        >>> sets = grid_goal_sets("crossgrid")
        >>> sets["space"].shape, sets["target"].shape
        (torch.Size([100, 2]), torch.Size([50, 2]))
        >>> bool(CROSSGRID.is_feasible(sets["space"]).all()) and bool((sets["target"][:, 0] >= 0.9).all())
        True
        >>> bool((grid_goal_sets("crossgrid")["space"] == sets["space"]).all())  # fixed by the seed
        True
    """
    layout = get_layout(layout)
    n_space = check_count(n_space, "n_space")
    n_target = check_count(n_target, "n_target")
    return layout.eval_goals(n_space, n_target, seed=seed)
