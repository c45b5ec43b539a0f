"""The target sets of the Shadow Hand tasks: 100 thumbs-up fingertip goals and 100 cube orientations, split 75 / 25.

The thesis hand-collected 100 example states per task (sections 4.2.2 and 4.2.3) and split them into 75 training
targets (the discriminator's examples, HER Targets' goals) and 25 validation targets (coverage). dcg builds them
instead, reproducibly, and ships the result in ``dcg/envs/data``:

* ``"hand_reach_thumbs_up"`` (goals ``[15]`` of :class:`dcg.envs.hand.HandReachThumbsUpEnv`): a fist with the thumb
  out (:data:`THUMBS_UP_POSE`), each of the 20 actuated joints jittered by ``U(-0.1, 0.1)`` rad (a finger's J0
  follows its J1 through the coupling tendon's ratio, about 1.142), clipped to the joint ranges, then *settled under
  control*: the actuators hold the jittered pose for :data:`SETTLE_STEPS` MuJoCo steps (2 s), so the wrist and
  fingers sag under gravity as a held pose does, and the fingertip sites are read. Forward kinematics alone is about
  0.011 away from the settled fingertips (more than the 0.01 threshold); after 1000 steps they move less than 0.5 mm
  in the next 14 s. The targets lie about 0.2 from the start fingertips.
* ``"hand_block_rotate_x"`` (goals ``[7]`` of :class:`dcg.envs.hand.HandBlockRotateXEnv`): the block's default
  pose turned 90 degrees about the world x axis, each turned further by an angle ``U(0, 5)`` degrees about a
  uniformly random axis (world frame), so every target is within 5 degrees (0.087 rad, under the 0.1 threshold) of
  the env's default goal; position = the env's default target position ``(1, 0.87, 0.2)``; quaternions normalised
  with ``w >= 0``.

Both are split into ``{"train": [75, d], "validation": [25, d]}`` float32 tensors by a seeded permutation. Building
needs the robotics extra (``pip install 'dcg[robotics]'``); :func:`load_hand_targets` needs only torch. Regenerate the
shipped files with::

    python -m dcg.envs.hand_targets --out dcg/envs/data
"""

from __future__ import annotations

import argparse
import logging
from collections.abc import Sequence
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np
import torch

__all__ = [
    "ENV_TARGET_SETS",
    "SETTLE_STEPS",
    "TARGET_SETS",
    "THUMBS_UP_POSE",
    "build_hand_targets",
    "load_hand_targets",
    "rotate_x_targets",
    "settled_fingertips",
    "split_targets",
    "thumbs_up_poses",
    "thumbs_up_targets",
    "write_hand_targets",
]

logger = logging.getLogger(__name__)

TARGET_SETS: dict[str, str] = {
    "hand_reach_thumbs_up": "dcg/HandReachThumbsUp-v0",
    "hand_block_rotate_x": "dcg/HandBlockRotateX-v0",
}
"""Each target set's name (its file is ``dcg/envs/data/<name>.pt``) and the env id whose goals it holds."""
ENV_TARGET_SETS: dict[str, str] = {env_id: name for name, env_id in TARGET_SETS.items()}
"""Env id -> target set name."""

N_TARGETS, N_TRAIN = 100, 75
SETTLE_STEPS = 1000
"""MuJoCo steps (0.002 s each) the actuators hold a thumbs-up pose before its fingertips are read."""
JITTER = 0.1
"""Half-width in radians of the uniform jitter of each actuated joint of the thumbs-up pose."""
MAX_ROTATION_JITTER = float(np.radians(5.0))
"""Largest extra rotation in radians of a rotate-x target away from the exact 90 degree turn."""


def _thumbs_up_pose() -> dict[str, float]:
    pose = {"robot0:WRJ1": 0.0, "robot0:WRJ0": 0.0}
    for finger in ("FF", "MF", "RF", "LF"):
        if finger == "LF":
            pose["robot0:LFJ4"] = 0.0
        pose.update({f"robot0:{finger}J3": 0.0, f"robot0:{finger}J2": 1.45, f"robot0:{finger}J1": 1.35})
        pose[f"robot0:{finger}J0"] = 1.54
    pose.update(dict(zip([f"robot0:THJ{i}" for i in (4, 3, 2, 1, 0)], (0.0, 0.0, 0.0, 0.5, 0.0), strict=True)))
    return pose


THUMBS_UP_POSE: dict[str, float] = _thumbs_up_pose()
"""Joint angles (rad) of a fist with the thumb out: fingers J3 0, J2 1.45, J1 1.35, J0 1.54, LFJ4 0; thumb THJ4..THJ0
``(0, 0, 0, 0.5, 0)``; wrist 0. dcg's choice, within the joint ranges of the HandReach model (gymnasium-robotics
1.4.2, ``gymnasium_robotics/envs/assets/hand/robot.xml``: ``range="0 1.571"`` for the finger J2, J1 and J0,
``"-0.524 0.524"`` for THJ1); the hand held in it is pictured in ``docs/hand/reach_targets.png``
(``make hand-pictures``)."""


def _hand_env(env_id: str) -> Any:
    from dcg.envs.hand import HandBlockRotateXEnv, HandReachThumbsUpEnv  # raises the robotics ImportError if missing

    return HandReachThumbsUpEnv() if env_id == TARGET_SETS["hand_reach_thumbs_up"] else HandBlockRotateXEnv()


def _check_count(name: str, value: Any, low: int = 1) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < low:
        raise ValueError(f"{name} must be an int >= {low}, got {value!r}.")
    return int(value)


def thumbs_up_poses(model: Any, n: int = N_TARGETS, *, jitter: float = JITTER, seed: int = 0) -> np.ndarray:
    """``n`` jittered thumbs-up poses as full ``qpos`` vectors of the HandReach model.

    Each actuated joint of :data:`THUMBS_UP_POSE` gets ``U(-jitter, jitter)``; each finger's J0 is set from its J1 by
    the ratio of the coupling tendon ``robot0:T_<F>J1c`` (``-coef(J1) / coef(J0)``); all are clipped to the joint
    ranges.

    Args:
        model (mujoco.MjModel): the HandReach model (``HandReachThumbsUpEnv().model``).
        n (int): the number of poses. Default ``100``.

    Keyword Args:
        jitter (float): the half-width of the uniform jitter in radians. Default ``0.1``.
        seed (int): the seed of the jitter. Default ``0``.

    Returns:
        a float64 array ``[n, model.nq]``.

    Examples:
        >>> import pytest
        >>> _ = pytest.importorskip("gymnasium_robotics")  # the robotics extra: pip install 'dcg[robotics]'
        >>> from dcg.envs.hand import HandReachThumbsUpEnv
        >>> from dcg.envs.hand_targets import thumbs_up_poses
        >>> poses = thumbs_up_poses(HandReachThumbsUpEnv().model, 3, jitter=0.0)
        >>> poses.shape, poses[0, 3:6].round(3).tolist()  # FFJ2, FFJ1, FFJ0
        ((3, 24), [1.45, 1.35, 1.541])
    """
    import mujoco

    n = _check_count("n", n)
    if not 0 <= float(jitter) < np.inf:
        raise ValueError(f"jitter must be a finite number >= 0, got {jitter!r}.")

    def joint(name: str) -> int:
        j = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, name)
        if j < 0:
            raise ValueError(f"model has no joint {name!r}: pass the HandReach model.")
        return j

    actuated = {int(model.actuator_trnid[i, 0]) for i in range(model.nu)}
    rng = np.random.default_rng(seed)
    poses = np.tile(np.copy(model.qpos0), (n, 1))
    for name, value in THUMBS_UP_POSE.items():
        j = joint(name)
        noise = rng.uniform(-jitter, jitter, size=n) if j in actuated else np.zeros(n)
        poses[:, model.jnt_qposadr[j]] = value + noise
    for finger in ("FF", "MF", "RF", "LF"):
        tendon = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_TENDON, f"robot0:T_{finger}J1c")
        start, count = int(model.tendon_adr[tendon]), int(model.tendon_num[tendon])
        coef = {int(model.wrap_objid[k]): float(model.wrap_prm[k]) for k in range(start, start + count)}
        j0, j1 = joint(f"robot0:{finger}J0"), joint(f"robot0:{finger}J1")
        poses[:, model.jnt_qposadr[j0]] = -coef[j1] / coef[j0] * poses[:, model.jnt_qposadr[j1]]
    for j in range(model.njnt):
        if model.jnt_limited[j]:
            adr = model.jnt_qposadr[j]
            poses[:, adr] = np.clip(poses[:, adr], model.jnt_range[j, 0], model.jnt_range[j, 1])
    return poses


def settled_fingertips(env: Any, poses: np.ndarray, *, settle_steps: int = SETTLE_STEPS) -> np.ndarray:
    """The fingertips of each pose once the actuators have held it for ``settle_steps`` MuJoCo steps.

    For each pose: the state is reset, ``qpos`` set to the pose with zero velocity, each actuator's control set to
    the pose's position of its transmission (clipped to the control range: the actuators hold the pose), and the
    simulation stepped. Runs on a fresh ``MjData``; the env's own state is not touched.

    Args:
        env (HandReachThumbsUpEnv): the env whose model and fingertip sites are used.
        poses (array [n, nq]): the poses (:func:`thumbs_up_poses`).

    Keyword Args:
        settle_steps (int): MuJoCo steps to hold each pose. Default :data:`SETTLE_STEPS` (1000).

    Returns:
        a float64 array ``[n, 15]``: the fingertip sites ``robot0:S_{ff,mf,rf,lf,th}tip`` (xyz each).
    """
    import mujoco

    model = env.unwrapped.model
    poses = np.asarray(poses, dtype=np.float64)
    if poses.ndim != 2 or poses.shape[1] != model.nq:
        raise ValueError(f"poses must have shape [n, {model.nq}], got {poses.shape}.")
    settle_steps = _check_count("settle_steps", settle_steps, low=0)
    hand = env.unwrapped
    data = mujoco.MjData(model)
    tips = np.empty((len(poses), 3 * len(hand.fingertip_sites)))
    for k, pose in enumerate(poses):
        mujoco.mj_resetData(model, data)
        data.qpos[:] = pose
        data.ctrl[:] = np.clip(hand._ctrl_from_qpos @ pose, hand._ctrl_low, hand._ctrl_high)
        if settle_steps:
            mujoco.mj_step(model, data, nstep=settle_steps)
        mujoco.mj_forward(model, data)
        tips[k] = data.site_xpos[hand._site_idx].ravel()
    return tips


def thumbs_up_targets(
    n: int = N_TARGETS, *, jitter: float = JITTER, seed: int = 0, settle_steps: int = SETTLE_STEPS
) -> torch.Tensor:
    """``n`` thumbs-up fingertip goals of ``dcg/HandReachThumbsUp-v0``: jittered poses, settled, fingertips read.

    Keyword Args:
        jitter (float): see :func:`thumbs_up_poses`. Default ``0.1``.
        seed (int): the jitter's seed. Default ``0``.
        settle_steps (int): see :func:`settled_fingertips`. Default ``1000``.

    Returns:
        a float32 tensor ``[n, 15]``.
    """
    env = _hand_env(TARGET_SETS["hand_reach_thumbs_up"])
    try:
        poses = thumbs_up_poses(env.model, n, jitter=jitter, seed=seed)
        return torch.from_numpy(settled_fingertips(env, poses, settle_steps=settle_steps)).float()
    finally:
        env.close()


def rotate_x_targets(n: int = N_TARGETS, *, max_angle: float = MAX_ROTATION_JITTER, seed: int = 0) -> torch.Tensor:
    """``n`` block goals of ``dcg/HandBlockRotateX-v0``: the default goal turned by at most ``max_angle`` more.

    The default goal is the block's default pose turned 90 degrees about the world x axis
    (:attr:`dcg.envs.hand.HandBlockRotateXEnv.default_goal`). Each target's quaternion is ``r * q_goal`` with ``r``
    a rotation by ``U(0, max_angle)`` about a uniformly random axis, normalised with ``w >= 0``; its position is the
    default goal's.

    Keyword Args:
        max_angle (float): the largest extra rotation in radians. Default 5 degrees.
        seed (int): the seed. Default ``0``.

    Returns:
        a float32 tensor ``[n, 7]``: position and (w, x, y, z) quaternion.

    Examples:
        >>> import pytest
        >>> _ = pytest.importorskip("gymnasium_robotics")  # the robotics extra: pip install 'dcg[robotics]'
        >>> from dcg.envs.hand_targets import rotate_x_targets
        >>> targets = rotate_x_targets(2, max_angle=0.0)
        >>> targets.shape, [round(v, 4) for v in targets[0].tolist()]
        (torch.Size([2, 7]), [1.0, 0.87, 0.2, 0.7071, 0.7071, 0.0, 0.0])
    """
    from dcg.envs.hand import quat_mul

    n = _check_count("n", n)
    if not 0 <= float(max_angle) <= np.pi:
        raise ValueError(f"max_angle must be in [0, pi] radians, got {max_angle!r}.")
    env = _hand_env(TARGET_SETS["hand_block_rotate_x"])
    try:
        goal = env.default_goal.copy()
    finally:
        env.close()
    rng = np.random.default_rng(seed)
    axes = rng.normal(size=(n, 3))
    axes /= np.linalg.norm(axes, axis=1, keepdims=True)
    angles = rng.uniform(0.0, max_angle, size=n)
    jitter = np.concatenate([np.cos(angles / 2)[:, None], np.sin(angles / 2)[:, None] * axes], axis=1)
    quats = quat_mul(jitter, goal[3:])
    quats /= np.linalg.norm(quats, axis=1, keepdims=True)
    quats *= np.where(quats[:, :1] < 0, -1.0, 1.0)
    targets = np.concatenate([np.tile(goal[:3], (n, 1)), quats], axis=1)
    return torch.from_numpy(targets).float()


def split_targets(targets: torch.Tensor, n_train: int = N_TRAIN, *, seed: int = 0) -> dict[str, torch.Tensor]:
    """A seeded random split into ``{"train": [n_train, d], "validation": [m - n_train, d]}``.

    Args:
        targets (tensor [m, d]): the targets.
        n_train (int): the training targets. Default ``75``.

    Keyword Args:
        seed (int): the permutation's seed. Default ``0``.

    Examples:
        >>> import torch
        >>> from dcg.envs.hand_targets import split_targets
        >>> split = split_targets(torch.arange(10.0)[:, None], 7)
        >>> split["train"].shape, split["validation"].shape
        (torch.Size([7, 1]), torch.Size([3, 1]))
        >>> sorted(torch.cat([split["train"], split["validation"]]).squeeze(1).tolist()) == list(range(10))
        True
    """
    if not isinstance(targets, torch.Tensor) or targets.ndim != 2:
        raise ValueError(f"targets must be a 2-D tensor [m, d], got {getattr(targets, 'shape', type(targets))}.")
    n_train = _check_count("n_train", n_train)
    if n_train >= len(targets):
        raise ValueError(f"n_train must be smaller than the {len(targets)} targets, got {n_train}.")
    order = torch.from_numpy(np.random.default_rng(seed).permutation(len(targets)))
    return {"train": targets[order[:n_train]].clone(), "validation": targets[order[n_train:]].clone()}


def build_hand_targets(name: str, *, seed: int = 0) -> dict[str, torch.Tensor]:
    """Build one shipped target set from scratch (what ``python -m dcg.envs.hand_targets`` writes).

    Args:
        name (str): ``"hand_reach_thumbs_up"`` or ``"hand_block_rotate_x"`` (or the env id).

    Keyword Args:
        seed (int): seeds the targets (``seed``) and the split (``seed + 1``). Default ``0``: the shipped files.

    Returns:
        ``{"train": float32 [75, d], "validation": float32 [25, d]}``.
    """
    name = _set_name(name)
    if name == "hand_reach_thumbs_up":
        targets = thumbs_up_targets(seed=seed)
    else:
        targets = rotate_x_targets(seed=seed)
    return split_targets(targets, seed=seed + 1)


def _set_name(name: str) -> str:
    name = ENV_TARGET_SETS.get(name, name)
    if name not in TARGET_SETS:
        raise ValueError(f"name must be one of {sorted(TARGET_SETS)} (or their env ids), got {name!r}.")
    return name


def write_hand_targets(out: str | Path, names: Sequence[str] | None = None) -> dict[str, Path]:
    """Build the target sets and ``torch.save`` each to ``out/<name>.pt``.

    Args:
        out (str or Path): the folder (created if missing).
        names (list of str, optional): the sets to build. Default: all of :data:`TARGET_SETS`.

    Returns:
        name -> the written path.
    """
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    written = {}
    for name in [_set_name(n) for n in (names or TARGET_SETS)]:
        split = build_hand_targets(name)
        path = out / f"{name}.pt"
        torch.save(split, path)
        written[name] = path
        shapes = tuple(split["train"].shape), tuple(split["validation"].shape)
        logger.info("wrote %s: train %s, validation %s", path, *shapes)
    return written


def load_hand_targets(name: str) -> dict[str, torch.Tensor]:
    """The shipped target set ``name``: ``{"train": float32 [75, d], "validation": float32 [25, d]}``.

    Needs only torch (not the robotics extra). The files are ``dcg/envs/data/<name>.pt``; pass the same dict to
    ``recipes/her.py`` as ``targets_file``.

    Args:
        name (str): ``"hand_reach_thumbs_up"`` (``d = 15``) or ``"hand_block_rotate_x"`` (``d = 7``), or the env id
            (``"dcg/HandReachThumbsUp-v0"``, ``"dcg/HandBlockRotateX-v0"``).

    Examples:
        >>> from dcg.envs.hand_targets import load_hand_targets
        >>> targets = load_hand_targets("hand_reach_thumbs_up")
        >>> targets["train"].shape, targets["validation"].shape, targets["train"].dtype
        (torch.Size([75, 15]), torch.Size([25, 15]), torch.float32)
        >>> load_hand_targets("dcg/HandBlockRotateX-v0")["validation"].shape
        torch.Size([25, 7])
    """
    name = _set_name(name)
    with resources.as_file(resources.files("dcg.envs") / "data" / f"{name}.pt") as path:
        if not path.is_file():
            raise FileNotFoundError(f"{path} is missing: run python -m dcg.envs.hand_targets --out dcg/envs/data")
        loaded = torch.load(path, weights_only=True)
    return {key: loaded[key] for key in ("train", "validation")}


def main(argv: Sequence[str] | None = None) -> dict[str, Path]:
    """Command line: ``python -m dcg.envs.hand_targets --out DIR [--name NAME ...]``."""
    parser = argparse.ArgumentParser(prog="python -m dcg.envs.hand_targets", description=__doc__.split("\n\n")[0])
    parser.add_argument("--out", required=True, help="folder to write <name>.pt into (the shipped: dcg/envs/data)")
    parser.add_argument("--name", action="append", choices=sorted(TARGET_SETS), help="a set to build (default: all)")
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(message)s")
    return write_hand_targets(args.out, args.name)


if __name__ == "__main__":
    main()
