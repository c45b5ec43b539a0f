"""The Shadow Hand tasks of the thesis (section 4.2.2 and 4.2.3) on gymnasium-robotics' MuJoCo hand envs.

Two envs, both subclasses of gymnasium-robotics' ``mujoco`` (not ``mujoco-py``) hand envs, fixed to work on the
pinned ``gymnasium-robotics==1.4.2`` and ``mujoco==3.11.0`` (``pip install 'dcg[robotics]'``):

* :class:`HandReachThumbsUpEnv` (id ``"dcg/HandReachThumbsUp-v0"``, 50 steps): HandReach with relative control and
  5 substeps, as the thesis modified it; the targets are thumbs-up poses (:mod:`dcg.envs.hand_targets`).
* :class:`HandBlockRotateXEnv` (id ``"dcg/HandBlockRotateX-v0"``, 75 steps): in-hand block manipulation whose goal is
  the block's start orientation turned 90 degrees about the world x axis.

What they fix in gymnasium-robotics 1.4.2 (file and line references are to that release's
``gymnasium_robotics/envs/`` package; ``tests/envs/test_hand.py`` tests the fixed behaviour):

* ``relative_control=True`` crashed on the first step: ``MujocoHandEnv._set_action``
  (``shadow_dexterous_hand/hand_env.py``, lines 42-62) calls the old mujoco-py API ``data.get_joint_qpos`` (line 50).
  :meth:`_set_action` here uses the mujoco API and follows each actuator's transmission
  (:func:`actuator_position_matrix`); upstream's extra ``+ J0`` for the finger J1 actuators (lines 53-57) is *not*
  kept: in this model those actuators drive the joint J1 alone (``assets/hand/shared.xml``: ``robot0:A_FFJ1`` is a
  ``position`` actuator with ``joint="robot0:FFJ1"``, line 237, and likewise for MF, RF and LF, so
  ``actuator_trntype`` is ``mjTRN_JOINT`` for all 20 actuators; J0 follows J1 through the limited fixed tendon
  ``robot0:T_FFJ1c``, line 78, and its MF, RF, LF twins), so adding J0 about doubled the J1 target: ported as it is
  to the mujoco API, a zero action curls FFJ0 by 0.86 rad in 50 steps (here: 0.013 rad,
  ``test_zero_relative_action_holds_the_fingers``; the wrist still sags 0.35 rad under gravity, as position
  actuators with finite gains do when each step re-centres on the sagged pose).
* ``n_substeps != 20`` failed in the constructor on ``assert int(np.round(1.0 / self.dt)) ==
  self.metadata["render_fps"]`` (``robot_env.py``, lines 83-85; the class's ``render_fps`` is 25, line 39): each
  instance sets its own ``metadata["render_fps"] = round(1/dt)``.
* The block's rotation distance ``2 * np.arccos(np.clip(quat_diff[..., 0], -1.0, 1.0))``
  (``shadow_dexterous_hand/manipulate.py``, line 112) lacks ``abs``, so a goal given as ``-q`` (the same rotation)
  never counted as reached; :meth:`HandBlockRotateXEnv._goal_distance` uses ``2*arccos(|<q_a, q_b>|)``.
* ``_sample_goal`` with ``target_rotation='ignore'/'fixed'`` (``manipulate.py``, line 269) and ``_env_setup`` with an
  ``initial_qpos`` (``manipulate.py``, line 151) call the mujoco-py API ``data.get_joint_qpos`` /
  ``data.set_joint_qpos``; both are replaced.
* ``reset(options=...)`` was ignored (``MujocoRobotEnv.reset``, ``robot_env.py``, lines 154-186, draws the goal with
  ``_sample_goal`` whatever the options): ``options={"goal": g}`` sets the goal here. Setting ``env.unwrapped.goal``
  after a reset works as upstream (``step`` reads it), which is what :class:`dcg.transforms.ResetGoal` does on a
  ``torchrl.envs.GymEnv``.

The observation builders are vectorised (index arrays instead of a Python loop over joint names) and return what
upstream's do (``test_observation_matches_upstream``); for the envs' stepping throughput see ``docs/benchmarks.md``,
section "Shadow Hand stepping".

The gymnasium-robotics hook methods these classes override (``_set_action``, ``_get_obs``, ``_sample_goal``, ...)
are private names of gymnasium-robotics: :data:`dcg._compat.OVERRIDDEN_HOOKS` lists them and
``tests/test_compat.py`` checks that gymnasium-robotics still calls them.
"""

from __future__ import annotations

import logging
from collections.abc import Mapping
from typing import Any

import gymnasium
import numpy as np

from dcg.envs.gym import HAND_ENV_IDS

try:
    import mujoco
    from gymnasium.utils.ezpickle import EzPickle
    from gymnasium_robotics.envs.shadow_dexterous_hand.manipulate_block import MujocoHandBlockEnv as _BlockBase
    from gymnasium_robotics.envs.shadow_dexterous_hand.reach import DEFAULT_INITIAL_QPOS, FINGERTIP_SITE_NAMES
    from gymnasium_robotics.envs.shadow_dexterous_hand.reach import MujocoHandReachEnv as _ReachBase
    from gymnasium_robotics.utils import mujoco_utils
except ImportError as _error:  # the robotics extra is not installed: the classes exist, constructing them raises
    _IMPORT_ERROR: ImportError | None = _error

    class _RoboticsMissing(gymnasium.Env):
        """Stand-in base class while gymnasium-robotics or mujoco is missing (construction raises first)."""

    _BlockBase = _ReachBase = _RoboticsMissing  # type: ignore[misc,assignment]
    EzPickle = object  # type: ignore[misc,assignment]
    DEFAULT_INITIAL_QPOS: dict[str, float] = {}
    FINGERTIP_SITE_NAMES = ["robot0:S_fftip", "robot0:S_mftip", "robot0:S_rftip", "robot0:S_lftip", "robot0:S_thtip"]
else:
    _IMPORT_ERROR = None

__all__ = [
    "BLOCK_ROTATE_X_STEPS",
    "FINGERTIP_SITE_NAMES",
    "HandBlockRotateXEnv",
    "HandReachThumbsUpEnv",
    "REACH_THUMBS_UP_STEPS",
    "ROT_X_90",
    "actuator_position_matrix",
    "quat_mul",
    "rotation_distance",
]

logger = logging.getLogger(__name__)

REACH_THUMBS_UP_STEPS: int = HAND_ENV_IDS["dcg/HandReachThumbsUp-v0"][1]
"""Steps per episode of ``dcg/HandReachThumbsUp-v0`` (thesis Table 4.2)."""
BLOCK_ROTATE_X_STEPS: int = HAND_ENV_IDS["dcg/HandBlockRotateX-v0"][1]
"""Steps per episode of ``dcg/HandBlockRotateX-v0`` (thesis Table 4.4)."""
ROT_X_90 = np.array([np.sqrt(0.5), np.sqrt(0.5), 0.0, 0.0])
"""A 90 degree turn about the x axis as a (w, x, y, z) quaternion."""


def _require_robotics() -> None:
    if _IMPORT_ERROR is not None:
        raise ImportError(
            "dcg's Shadow Hand envs need gymnasium-robotics and mujoco: pip install 'dcg[robotics]' "
            f"(gymnasium-robotics==1.4.2, mujoco==3.11.0). The import failed with: {_IMPORT_ERROR}"
        ) from _IMPORT_ERROR


def _check_n_substeps(n_substeps: Any) -> int:
    if isinstance(n_substeps, bool) or not isinstance(n_substeps, (int, np.integer)) or n_substeps < 1:
        raise ValueError(f"n_substeps must be an int >= 1, got {n_substeps!r}.")
    return int(n_substeps)


def _check_positive(name: str, value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float, np.number)) or not 0 < value < np.inf:
        raise ValueError(f"{name} must be a positive finite number, got {value!r}.")
    return float(value)


def _check_choice(name: str, value: Any, choices: tuple[str, ...]) -> str:
    if value not in choices:
        raise ValueError(f"{name} must be one of {choices}, got {value!r}.")
    return value


def quat_mul(q0: np.ndarray, q1: np.ndarray) -> np.ndarray:
    """The Hamilton product ``q0 * q1`` of (w, x, y, z) quaternions, broadcast over leading dimensions.

    ``quat_mul(r, q)`` turns the orientation ``q`` by ``r`` about world axes.

    Args:
        q0 (array [..., 4]): left factors.
        q1 (array [..., 4]): right factors.

    Returns:
        an array of the broadcast shape ``[..., 4]``.

    Examples:
        >>> import numpy as np
        >>> from dcg.envs.hand import ROT_X_90, quat_mul
        >>> np.round(quat_mul(ROT_X_90, ROT_X_90), 6)  # two quarter turns about x: a half turn
        array([0., 1., 0., 0.])
    """
    q0, q1 = np.asarray(q0, dtype=np.float64), np.asarray(q1, dtype=np.float64)
    if q0.shape[-1:] != (4,) or q1.shape[-1:] != (4,):
        raise ValueError(f"q0 and q1 must have a last dimension of 4, got shapes {q0.shape} and {q1.shape}.")
    w0, x0, y0, z0 = np.moveaxis(q0, -1, 0)
    w1, x1, y1, z1 = np.moveaxis(q1, -1, 0)
    return np.stack(
        [
            w0 * w1 - x0 * x1 - y0 * y1 - z0 * z1,
            w0 * x1 + x0 * w1 + y0 * z1 - z0 * y1,
            w0 * y1 + y0 * w1 + z0 * x1 - x0 * z1,
            w0 * z1 + z0 * w1 + x0 * y1 - y0 * x1,
        ],
        axis=-1,
    )


def rotation_distance(quat_a: np.ndarray, quat_b: np.ndarray) -> np.ndarray:
    """The angle in radians, in ``[0, pi]``, of the rotation between two orientations given as quaternions.

    ``2 * arccos(|<q_a, q_b>|)`` on normalised quaternions: ``q`` and ``-q`` are the same orientation (distance 0).
    This is upstream's ``2 * arccos(w)`` of ``q_a * conj(q_b)`` with the missing ``abs``.

    Args:
        quat_a (array [..., 4]): (w, x, y, z) quaternions.
        quat_b (array [..., 4]): (w, x, y, z) quaternions, broadcastable against ``quat_a``.

    Returns:
        the angles, of the broadcast leading shape.

    Examples:
        >>> import numpy as np
        >>> from dcg.envs.hand import ROT_X_90, rotation_distance
        >>> float(np.round(rotation_distance(ROT_X_90, [1.0, 0.0, 0.0, 0.0]), 6))  # pi / 2
        1.570796
        >>> float(rotation_distance(ROT_X_90, -ROT_X_90))
        0.0
    """
    quat_a, quat_b = np.asarray(quat_a, dtype=np.float64), np.asarray(quat_b, dtype=np.float64)
    if quat_a.shape[-1:] != (4,) or quat_b.shape[-1:] != (4,):
        raise ValueError(f"quaternions must have a last dimension of 4, got shapes {quat_a.shape} and {quat_b.shape}.")
    norm_a = np.maximum(np.linalg.norm(quat_a, axis=-1), 1e-12)
    norm_b = np.maximum(np.linalg.norm(quat_b, axis=-1), 1e-12)
    cos_half = np.abs((quat_a * quat_b).sum(-1)) / (norm_a * norm_b)
    return 2.0 * np.arccos(np.clip(cos_half, 0.0, 1.0))


def actuator_position_matrix(model: Any) -> np.ndarray:
    """The matrix ``M`` with ``M @ qpos`` = each actuator's current position in control units (its length).

    For a joint transmission (``mjTRN_JOINT`` on a hinge or slide joint) the position is ``gear * q_joint``; for a
    fixed tendon (``mjTRN_TENDON`` whose wraps are all joints) it is ``gear * sum_i coef_i * q_i``, the tendon length.
    This is what MuJoCo calls ``actuator_length`` and what a position actuator compares its control with, so
    ``ctrl = M @ qpos`` asks each actuator to hold where it is. Unlike ``data.actuator_length`` it is exact right
    after ``mj_step`` (which leaves ``actuator_length`` one substep stale).

    Args:
        model (mujoco.MjModel): the model.

    Returns:
        a float64 array ``[model.nu, model.nq]``.

    Raises:
        NotImplementedError: for other transmissions (site, slider-crank, ball joints, spatial tendons).

    Examples:
        >>> import mujoco
        >>> from dcg.envs.hand import actuator_position_matrix
        >>> xml = '''<mujoco><worldbody><body><joint name="a" type="hinge"/><geom size="0.1"/>
        ...   <body><joint name="b" type="hinge"/><geom size="0.1"/></body></body></worldbody>
        ...   <tendon><fixed name="t"><joint joint="a" coef="1"/><joint joint="b" coef="0.5"/></fixed></tendon>
        ...   <actuator><position joint="a" gear="2"/><position tendon="t"/></actuator></mujoco>'''
        >>> actuator_position_matrix(mujoco.MjModel.from_xml_string(xml)).tolist()
        [[2.0, 0.0], [1.0, 0.5]]
    """
    matrix = np.zeros((model.nu, model.nq))
    for i in range(model.nu):
        trntype, target = int(model.actuator_trntype[i]), int(model.actuator_trnid[i, 0])
        gear = float(model.actuator_gear[i, 0])
        name = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_ACTUATOR, i) or f"actuator {i}"
        if trntype == int(mujoco.mjtTrn.mjTRN_JOINT):
            if int(model.jnt_type[target]) not in (int(mujoco.mjtJoint.mjJNT_HINGE), int(mujoco.mjtJoint.mjJNT_SLIDE)):
                raise NotImplementedError(f"{name}: relative control of a free or ball joint is not supported.")
            matrix[i, model.jnt_qposadr[target]] += gear
        elif trntype == int(mujoco.mjtTrn.mjTRN_TENDON):
            start, count = int(model.tendon_adr[target]), int(model.tendon_num[target])
            for k in range(start, start + count):
                if int(model.wrap_type[k]) != int(mujoco.mjtWrap.mjWRAP_JOINT):
                    raise NotImplementedError(f"{name}: relative control through a spatial tendon is not supported.")
                matrix[i, model.jnt_qposadr[model.wrap_objid[k]]] += gear * float(model.wrap_prm[k])
        else:
            raise NotImplementedError(f"{name}: relative control of transmission type {trntype} is not supported.")
    return matrix


def _check_goal(goal: Any, size: int, name: str) -> np.ndarray:
    goal = np.asarray(goal, dtype=np.float64)
    if goal.shape != (size,):
        raise ValueError(f"{name} must have shape ({size},), got {goal.shape}.")
    if not np.isfinite(goal).all():
        raise ValueError(f"{name} must be finite, got {goal}.")
    return goal.copy()


class _HandFixes:
    """The fixes both hand envs share: working relative control, any ``n_substeps``, vectorised observations.

    Mixed in before a gymnasium-robotics ``MujocoHandEnv`` subclass (``relative_control``, ``model``, ``data`` and
    ``dt`` come from there).
    """

    relative_control: bool
    goal_size: int

    # -- construction ---------------------------------------------------------------------------------------------
    def _initialize_simulation(self) -> None:
        super()._initialize_simulation()  # type: ignore[misc]
        # the constructor asserts round(1 / dt) == metadata["render_fps"]: make it true for this instance's dt
        self.metadata = {**type(self).metadata, "render_fps": int(np.round(1.0 / self.dt))}

    def _index_model(self) -> None:
        """Index arrays for the observation and the control (called once the model is loaded)."""
        model = self.model
        names = [mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_JOINT, j) or "" for j in range(model.njnt)]
        robot = [j for j, name in enumerate(names) if name.startswith("robot")]  # upstream's robot_get_obs order
        for j in robot:  # robot joints are hinges: one qpos and one qvel each (as upstream's robot_get_obs assumes)
            if int(model.jnt_type[j]) != int(mujoco.mjtJoint.mjJNT_HINGE):
                raise NotImplementedError(f"joint {j} of the hand is not a hinge.")
        self._robot_qpos_idx = np.asarray([model.jnt_qposadr[j] for j in robot], dtype=np.intp)
        self._robot_qvel_idx = np.asarray([model.jnt_dofadr[j] for j in robot], dtype=np.intp)
        low, high = model.actuator_ctrlrange[:, 0].copy(), model.actuator_ctrlrange[:, 1].copy()
        self._ctrl_low, self._ctrl_high = low, high
        self._ctrl_center, self._ctrl_half = (high + low) / 2.0, (high - low) / 2.0
        self._ctrl_from_qpos = actuator_position_matrix(model)

    # -- control --------------------------------------------------------------------------------------------------
    def actuator_positions(self) -> np.ndarray:
        """Each actuator's current position in control units (joint angle, or tendon length), ``[nu]``."""
        return self._ctrl_from_qpos @ self.data.qpos

    def _set_action(self, action: np.ndarray) -> None:
        """``ctrl = clip(center + action * half_range, ctrlrange)``.

        ``center`` is :meth:`actuator_positions` under relative control, else the middle of the control range.
        """
        action = np.asarray(action, dtype=np.float64)
        if action.shape != (self.model.nu,):
            raise ValueError(f"action must have shape ({self.model.nu},), got {action.shape}.")
        center = self.actuator_positions() if self.relative_control else self._ctrl_center
        np.clip(center + action * self._ctrl_half, self._ctrl_low, self._ctrl_high, out=self.data.ctrl)

    # -- observation ----------------------------------------------------------------------------------------------
    def _robot_obs(self) -> tuple[np.ndarray, np.ndarray]:
        return self.data.qpos[self._robot_qpos_idx], self.data.qvel[self._robot_qvel_idx]

    # -- goals ----------------------------------------------------------------------------------------------------
    def reset(
        self, *, seed: int | None = None, options: Mapping[str, Any] | None = None
    ) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
        """Reset the simulation and the goal.

        Keyword Args:
            seed (int, optional): reseeds ``np_random``.
            options (dict, optional): ``{"goal": array}`` sets the goal instead of the env's own default.

        Returns:
            the first observation and ``{"is_success": 0.0 or 1.0}`` (as float32, like ``step``'s).
        """
        obs, _ = super().reset(seed=seed)  # type: ignore[misc]
        if options is not None and options.get("goal") is not None:
            self.goal = _check_goal(options["goal"], self.goal_size, "options['goal']")
            obs = self._get_obs()
        return obs, {"is_success": self._is_success(obs["achieved_goal"], self.goal)}


class HandReachThumbsUpEnv(_HandFixes, _ReachBase):
    """HandReach as the thesis ran it (section 4.2.2): relative control, 5 substeps, 50 steps, threshold 0.01.

    The Shadow Hand (24 joints, 20 position actuators) starts in gymnasium-robotics' relaxed pose and must bring its
    five fingertips to a goal: observation ``[63]`` (24 joint angles, 24 joint velocities, 15 fingertip coordinates),
    ``achieved_goal`` and ``desired_goal`` ``[15]`` (xyz of the sites ``robot0:S_{ff,mf,rf,lf,th}tip``, in that
    order), action ``[20]`` in ``[-1, 1]``. The reward is ``0`` when the Euclidean distance between the achieved and the
    desired fingertips is below ``distance_threshold``, else ``-1`` (``info["is_success"]`` 1.0 / 0.0).

    Relative control: each actuator's control target is its current position (joint angle, or tendon length, as its
    transmission dictates; :func:`actuator_position_matrix`) plus ``action * half its control range``, clipped to
    the control range. A zero action asks every joint to stay where it is; position actuators with finite gains
    still give under gravity, and since each step re-centres on the pose reached, 50 zero actions let the wrist
    (WRJ0) sag about 0.35 rad and the finger J2s about 0.07 rad (the J1 / J0 pairs move about 0.013 rad).
    ``relative_control=False`` gives upstream's absolute control
    (``action`` maps the control range onto ``[-1, 1]``).

    The goal is the attribute :attr:`goal` (float64 ``[15]``); ``step`` rewards with respect to its current value, so
    a goal set after :meth:`reset` (``env.unwrapped.goal = g``, as :class:`dcg.transforms.ResetGoal` does) or through
    ``reset(options={"goal": g})`` is the one rewarded and observed. Left alone, reset draws upstream's random
    pinch goal. The thumbs-up targets of the thesis are :func:`dcg.envs.hand_targets.load_hand_targets`
    ``("hand_reach_thumbs_up")``. The env does not truncate: the id ``"dcg/HandReachThumbsUp-v0"`` adds a
    :class:`~gymnasium.wrappers.TimeLimit` of :data:`REACH_THUMBS_UP_STEPS` (50) steps.

    Keyword Args:
        n_substeps (int): MuJoCo steps of 0.002 s per env step. Default ``5`` (the thesis; upstream's 20), so ``dt``
            is 0.01 s and ``metadata["render_fps"]`` 100.
        relative_control (bool): relative (default) or absolute control.
        distance_threshold (float): the success threshold on the fingertip distance. Default ``0.01``.
        reward_type (str): ``"sparse"`` (default) or ``"dense"`` (minus the distance).
        initial_qpos (dict, optional): joint name -> start angle. Default: upstream's relaxed hand.
        render_mode (str, optional): ``None``, ``"rgb_array"`` or ``"human"`` (needs an OpenGL backend, e.g.
            ``MUJOCO_GL=egl``).
        **kwargs: passed to gymnasium-robotics' ``MujocoHandReachEnv`` (``width``, ``height``,
            ``default_camera_config``).

    Raises:
        ImportError: if gymnasium-robotics or mujoco is not installed (``pip install 'dcg[robotics]'``).

    Examples:
        >>> import pytest
        >>> _ = pytest.importorskip("gymnasium_robotics")  # the robotics extra: pip install 'dcg[robotics]'
        >>> import gymnasium, numpy as np
        >>> import dcg  # registers the ids
        >>> env = gymnasium.make("dcg/HandReachThumbsUp-v0")
        >>> obs, info = env.reset(seed=0)
        >>> obs["observation"].shape, obs["desired_goal"].shape, env.unwrapped.dt
        ((63,), (15,), 0.01)
        >>> env.unwrapped.goal = obs["achieved_goal"].copy()  # a goal set from outside is the one rewarded
        >>> obs, reward, terminated, truncated, info = env.step(np.zeros(20, dtype=np.float32))
        >>> float(reward), float(info["is_success"])
        (0.0, 1.0)
        >>> bool((obs["desired_goal"] == env.unwrapped.goal).all())
        True
    """

    goal_size = 15
    fingertip_sites: tuple[str, ...] = tuple(FINGERTIP_SITE_NAMES)

    def __init__(
        self,
        *,
        n_substeps: int = 5,
        relative_control: bool = True,
        distance_threshold: float = 0.01,
        reward_type: str = "sparse",
        initial_qpos: Mapping[str, float] | None = None,
        render_mode: str | None = None,
        **kwargs: Any,
    ) -> None:
        _require_robotics()
        n_substeps = _check_n_substeps(n_substeps)
        distance_threshold = _check_positive("distance_threshold", distance_threshold)
        reward_type = _check_choice("reward_type", reward_type, ("sparse", "dense"))
        initial_qpos = dict(DEFAULT_INITIAL_QPOS if initial_qpos is None else initial_qpos)
        super().__init__(
            distance_threshold=distance_threshold,
            n_substeps=n_substeps,
            relative_control=bool(relative_control),
            initial_qpos=initial_qpos,
            reward_type=reward_type,
            render_mode=render_mode,
            **kwargs,
        )
        # upstream pickles its own positional signature: record ours
        EzPickle.__init__(
            self,
            n_substeps=n_substeps,
            relative_control=bool(relative_control),
            distance_threshold=distance_threshold,
            reward_type=reward_type,
            initial_qpos=initial_qpos,
            render_mode=render_mode,
            **kwargs,
        )
        logger.debug(
            "HandReachThumbsUpEnv: n_substeps=%d, dt=%.4f s, relative=%s", n_substeps, self.dt, bool(relative_control)
        )

    def _env_setup(self, initial_qpos: Mapping[str, float]) -> None:
        model = self.model
        self._site_idx = np.asarray(
            [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, name) for name in self.fingertip_sites], dtype=np.intp
        )
        self._index_model()
        super()._env_setup(initial_qpos)

    def _get_achieved_goal(self) -> np.ndarray:
        """The five fingertip positions, flattened to ``[15]``."""
        return self.data.site_xpos[self._site_idx].ravel()

    def _get_obs(self) -> dict[str, np.ndarray]:
        qpos, qvel = self._robot_obs()
        achieved_goal = self._get_achieved_goal()
        return {
            "observation": np.concatenate([qpos, qvel, achieved_goal]),
            "achieved_goal": achieved_goal.copy(),
            "desired_goal": np.array(self.goal, dtype=np.float64),
        }

    def compute_reward(self, achieved_goal: np.ndarray, goal: np.ndarray, info: Any = None) -> np.ndarray:
        """The reward for fingertip goals of any leading batch shape (vectorised, for HER).

        Sparse: ``0.0`` where ``||achieved - goal|| < distance_threshold`` (the success test of ``step``), else
        ``-1.0``, as float32. Dense: minus the distance. (Upstream's sparse reward tests ``d > threshold`` and so
        returns ``-0.0`` on success.)

        Args:
            achieved_goal (array [..., 15]): achieved fingertips.
            goal (array [..., 15]): desired fingertips, broadcastable against ``achieved_goal``.
            info (Any): ignored.
        """
        achieved_goal, goal = np.asarray(achieved_goal), np.asarray(goal)
        if achieved_goal.shape[-1:] != (15,) or goal.shape[-1:] != (15,):
            raise ValueError(
                f"achieved_goal and goal must have a last dimension of 15, got {achieved_goal.shape} and {goal.shape}."
            )
        d = np.linalg.norm(achieved_goal - goal, axis=-1)
        if self.reward_type == "sparse":
            return (d < self.distance_threshold).astype(np.float32) - np.float32(1.0)
        return -d

    def _is_success(self, achieved_goal: np.ndarray, desired_goal: np.ndarray) -> np.ndarray:
        d = np.linalg.norm(np.asarray(achieved_goal) - np.asarray(desired_goal), axis=-1)
        return (d < self.distance_threshold).astype(np.float32)


class HandBlockRotateXEnv(_HandFixes, _BlockBase):
    """In-hand block rotation as the thesis ran it (section 4.2.3): turn the block 90 degrees about the world x axis.

    The block starts above the palm in the model's default pose (position ``(1, 0.87, 0.2)``, orientation ``(1, 0,
    0, 0)``, :attr:`start_pose`; no random initial rotation, and with ``randomize_initial_position`` a N(0, 5 mm)
    offset of its position, as upstream) and the simulation runs ``settle_substeps`` MuJoCo steps of zero action, in
    which the block drops onto the palm: it then lies about 9 degrees (0.155 rad, mostly about z) from its default
    orientation and about 1.66 rad (``pi/2 + 0.09``) from the default goal. Observation ``[61]`` (24 joint
    angles, 24 joint velocities, the block's 6 velocities, its 7-d pose), ``achieved_goal`` and ``desired_goal``
    ``[7]`` (position and (w, x, y, z) quaternion), action ``[20]`` in ``[-1, 1]``.

    The default goal (:attr:`default_goal`) is the start pose turned by :data:`ROT_X_90`: position ``(1, 0.87,
    0.2)``, quaternion ``(0.7071, 0.7071, 0, 0)``. With ``target_position="ignore"`` (default) the position is not
    rewarded; a goal is reached when the rotation distance (:func:`rotation_distance`, which counts ``-q`` as ``q``)
    is below ``rotation_threshold`` (and, with ``target_position="fixed"``, the position distance below
    ``distance_threshold``). Reward ``0`` on success, else ``-1``. As for :class:`HandReachThumbsUpEnv` the goal is the
    attribute :attr:`goal` (float64 ``[7]``), settable after reset or through ``reset(options={"goal": g})``. The
    id ``"dcg/HandBlockRotateX-v0"`` truncates after :data:`BLOCK_ROTATE_X_STEPS` (75) steps.

    Control is absolute by default, as in gymnasium-robotics and in Plappert et al. (2018), whose spaces the thesis
    says it kept for this task: ``action`` maps each actuator's control range onto ``[-1, 1]``, so a policy commands
    poses directly and a zero action is the middle of every range (the pose the hand is driven to at reset).
    ``relative_control=True`` gives the control of :class:`HandReachThumbsUpEnv`.

    Keyword Args:
        n_substeps (int): MuJoCo steps of 0.002 s per env step. Default ``5`` (``dt`` 0.01 s; upstream's 20). Note
            that 75 steps at 5 substeps are 0.75 s of simulated time (3 s at 20). The thesis ran the cube with
            upstream's 20 and the position counted (``target_position="fixed"``), as
            ``recipes/configs/her_hand_block.yaml`` does: at 5 no HER run turned the cube to a validation goal in
            40 cycles (docs/studies/cube-time-step.md).
        relative_control (bool): absolute (default ``False``) or relative control.
        target_position (str): ``"ignore"`` (default) or ``"fixed"`` (the goal position counts too).
        distance_threshold (float): position threshold in metres. Default ``0.05`` (thesis Table 4.4).
        rotation_threshold (float): rotation threshold in radians. Default ``0.1``.
        randomize_initial_position (bool): jitter the block's start position by N(0, 5 mm). Default ``True``.
        settle_substeps (int): MuJoCo steps of zero action at reset. Default ``200`` (0.4 s, upstream's 10 steps of
            20 substeps), whatever ``n_substeps`` is, so the start state does not depend on ``n_substeps``.
        reward_type (str): ``"sparse"`` (default) or ``"dense"`` (``-(10 * d_pos + d_rot)``).
        goal_distribution (str): the goals the env draws itself: ``"rotate_x"`` (default: the start orientation
            turned 90 degrees about x) or ``"uniform"`` (a uniformly random orientation at the start position; what
            HER Uniform trains on, through :class:`dcg.proposers.EnvGoalProposer`).
        render_mode (str, optional): ``None``, ``"rgb_array"`` or ``"human"``.
        **kwargs: passed to gymnasium-robotics' ``MujocoHandBlockEnv`` (``width``, ``height``, ...).

    Raises:
        ImportError: if gymnasium-robotics or mujoco is not installed (``pip install 'dcg[robotics]'``).

    Examples:
        >>> import pytest
        >>> _ = pytest.importorskip("gymnasium_robotics")  # the robotics extra: pip install 'dcg[robotics]'
        >>> import gymnasium, numpy as np
        >>> import dcg  # registers the ids
        >>> env = gymnasium.make("dcg/HandBlockRotateX-v0")
        >>> obs, info = env.reset(seed=0)
        >>> obs["observation"].shape, np.round(obs["desired_goal"], 4).tolist()
        ((61,), [1.0, 0.87, 0.2, 0.7071, 0.7071, 0.0, 0.0])
        >>> goal, start = env.unwrapped.goal, env.unwrapped.start_pose
        >>> float(env.unwrapped.compute_reward(goal, goal, {})), float(env.unwrapped.compute_reward(start, goal, {}))
        (0.0, -1.0)
        >>> flipped = np.concatenate([goal[:3], -goal[3:]])  # -q is the same orientation
        >>> float(env.unwrapped.compute_reward(flipped, goal, {}))
        0.0
    """

    goal_size = 7

    def __init__(
        self,
        *,
        n_substeps: int = 5,
        relative_control: bool = False,
        target_position: str = "ignore",
        distance_threshold: float = 0.05,
        rotation_threshold: float = 0.1,
        randomize_initial_position: bool = True,
        settle_substeps: int = 200,
        reward_type: str = "sparse",
        goal_distribution: str = "rotate_x",
        render_mode: str | None = None,
        **kwargs: Any,
    ) -> None:
        _require_robotics()
        n_substeps = _check_n_substeps(n_substeps)
        self.goal_distribution = _check_choice("goal_distribution", goal_distribution, ("rotate_x", "uniform"))
        target_position = _check_choice("target_position", target_position, ("ignore", "fixed"))
        distance_threshold = _check_positive("distance_threshold", distance_threshold)
        rotation_threshold = _check_positive("rotation_threshold", rotation_threshold)
        reward_type = _check_choice("reward_type", reward_type, ("sparse", "dense"))
        if isinstance(settle_substeps, bool) or not isinstance(settle_substeps, (int, np.integer)):
            raise ValueError(f"settle_substeps must be an int >= 0, got {settle_substeps!r}.")
        if settle_substeps < 0:
            raise ValueError(f"settle_substeps must be an int >= 0, got {settle_substeps!r}.")
        for key in ("target_rotation", "randomize_initial_rotation", "ignore_z_target_rotation"):
            if key in kwargs:
                raise TypeError(f"HandBlockRotateXEnv fixes {key}; it is not an argument.")
        self.settle_substeps = int(settle_substeps)
        super().__init__(
            target_position=target_position,
            target_rotation="fixed",  # for upstream's checks only: _sample_goal and _goal_distance are dcg's
            reward_type=reward_type,
            randomize_initial_position=bool(randomize_initial_position),
            randomize_initial_rotation=False,
            distance_threshold=distance_threshold,
            rotation_threshold=rotation_threshold,
            n_substeps=n_substeps,
            relative_control=bool(relative_control),
            render_mode=render_mode,
            **kwargs,
        )
        self.target_rotation = "rotate_x"
        EzPickle.__init__(
            self,
            n_substeps=n_substeps,
            relative_control=bool(relative_control),
            target_position=target_position,
            distance_threshold=distance_threshold,
            rotation_threshold=rotation_threshold,
            randomize_initial_position=bool(randomize_initial_position),
            settle_substeps=self.settle_substeps,
            reward_type=reward_type,
            goal_distribution=goal_distribution,
            render_mode=render_mode,
            **kwargs,
        )
        logger.debug(
            "HandBlockRotateXEnv: n_substeps=%d, dt=%.4f s, relative=%s", n_substeps, self.dt, relative_control
        )

    # -- setup ----------------------------------------------------------------------------------------------------
    def _env_setup(self, initial_qpos: Mapping[str, float]) -> None:
        model, data = self.model, self.data
        self._index_model()
        self._object_joint = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, "object:joint")
        self._object_qpos = slice(model.jnt_qposadr[self._object_joint], model.jnt_qposadr[self._object_joint] + 7)
        self._object_qvel = slice(model.jnt_dofadr[self._object_joint], model.jnt_dofadr[self._object_joint] + 6)
        self._object_center_site = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, "object:center")
        for name, value in initial_qpos.items():  # upstream calls the mujoco-py API data.set_joint_qpos here
            mujoco_utils.set_joint_qpos(model, data, name, value)
        mujoco.mj_forward(model, data)
        self.start_pose = data.qpos[self._object_qpos].copy()
        self.default_goal = np.concatenate([self.start_pose[:3], quat_mul(ROT_X_90, self.start_pose[3:])])

    def _reset_sim(self) -> bool:
        model, data = self.model, self.data
        mujoco.mj_resetData(model, data)
        data.time = self.initial_time
        data.qpos[:] = self.initial_qpos
        data.qvel[:] = self.initial_qvel
        pose = self.start_pose.copy()
        if self.randomize_initial_position and self.target_position != "fixed":
            pose[:3] += self.np_random.normal(size=3, scale=0.005)
        pose[3:] /= np.linalg.norm(pose[3:])
        data.qpos[self._object_qpos] = pose
        self._set_action(np.zeros(model.nu))  # relative: hold the start pose; absolute: the middle of every range
        try:
            if self.settle_substeps:
                mujoco.mj_step(model, data, nstep=self.settle_substeps)
        except Exception:  # an unstable start (upstream's guard): reset tries again
            logger.warning("HandBlockRotateXEnv: the simulation failed while settling; resetting again.")
            return False
        mujoco.mj_forward(model, data)
        return bool(data.site_xpos[self._object_center_site][2] > 0.04)  # the block is on the palm

    # -- goals ----------------------------------------------------------------------------------------------------
    def _sample_goal(self) -> np.ndarray:
        if self.goal_distribution == "uniform":  # a uniform random unit quaternion, w >= 0
            quat = self.np_random.normal(size=4)
            quat = quat / np.linalg.norm(quat) * (1.0 if quat[0] >= 0 else -1.0)
            return np.concatenate([self.start_pose[:3], quat])
        return self.default_goal.copy()

    def _get_achieved_goal(self) -> np.ndarray:
        return self.data.qpos[self._object_qpos].copy()

    def _get_obs(self) -> dict[str, np.ndarray]:
        qpos, qvel = self._robot_obs()
        achieved_goal = self._get_achieved_goal()
        return {
            "observation": np.concatenate([qpos, qvel, self.data.qvel[self._object_qvel], achieved_goal]),
            "achieved_goal": achieved_goal,
            "desired_goal": np.array(self.goal, dtype=np.float64).ravel(),
        }

    def _goal_distance(self, goal_a: np.ndarray, goal_b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Position distance (0 with ``target_position="ignore"``) and rotation distance, broadcast, ``[...]``."""
        goal_a, goal_b = np.asarray(goal_a, dtype=np.float64), np.asarray(goal_b, dtype=np.float64)
        if goal_a.shape[-1:] != (7,) or goal_b.shape[-1:] != (7,):
            raise ValueError(f"goals must have a last dimension of 7, got shapes {goal_a.shape} and {goal_b.shape}.")
        d_rot = rotation_distance(goal_a[..., 3:], goal_b[..., 3:])
        if self.target_position == "ignore":
            return np.zeros_like(d_rot), d_rot
        return np.linalg.norm(goal_a[..., :3] - goal_b[..., :3], axis=-1), d_rot
