"""Headless PNG pictures of the Shadow Hand tasks (the thesis's Figures 4.12, 4.13, 4.15, 4.16, Tables 4.3 and 4.5).

Renders :class:`dcg.envs.hand.HandReachThumbsUpEnv` and :class:`dcg.envs.hand.HandBlockRotateXEnv` offscreen
(``render_mode="rgb_array"``) from a fixed free camera per task (:data:`CAMERAS`):

* :func:`render_start`: the hand (and the block) as an episode starts, goal markers hidden;
* :func:`render_goal`: a goal drawn as gymnasium-robotics' render callback draws it: HandReach's five small
  target spheres (fingertips ff, mf, rf, lf, th in red, green, blue, yellow, magenta; the large transparent spheres
  are the achieved fingertips) at the goal; the block task's transparent target cube in the goal orientation (drawn
  0.15 m to the side in +x, since the goal position is ignored). A thumbs-up goal that is one of the shipped targets
  (:func:`dcg.envs.hand_targets.load_hand_targets`) can also pose the hand in the settled joint configuration that
  produced it (:func:`thumbs_up_target_pose`: the targets are rebuilt from their seed and checked against the
  shipped fingertips); any other fingertip goal is drawn as target spheres around the start hand only (recovering
  joint angles from fingertips would need inverse kinematics);
* :func:`image_grid`: several renders as one labelled matplotlib figure.

Two commands::

    python -m dcg.analysis.hand_render --out docs/hand   # reach_start, reach_targets, block_start, block_targets
    python -m dcg.analysis.hand_render --run results/her/<run> --out <dir> [--cycles-per-epoch K]

The second reads a ``recipes/her.py`` run folder (:func:`dcg.analysis.runs.load_her_run`) and draws, per epoch of ``K``
cycles, its best initial goal (:func:`render_run`).

Rendering needs an OpenGL backend. Before the first rendering context is made (:func:`check_rendering`, which every
render here calls first), ``MUJOCO_GL`` is set to ``egl`` unless the user has set it (``MUJOCO_GL=osmesa`` or
``glfw`` is kept), and unset again if no EGL context can be made, so that a failed attempt leaves the process (and
its child processes) as they were. It is set then and not at import because ``import dcg`` has imported mujoco
already (through torchrl): mujoco fixes the backend of ``mujoco.Renderer`` at its import, but gymnasium's
``MujocoRenderer``, which the hand envs render with, reads ``MUJOCO_GL`` when it makes its context, so setting it
here is in time for it. When no context can be made, :class:`RenderError` says what to install: EGL
(``apt-get install libegl1``, ``MUJOCO_GL=egl``) or OSMesa (``apt-get install libosmesa6``, ``MUJOCO_GL=osmesa``).
"""

from __future__ import annotations

import argparse
import importlib
import logging
import os
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import torch
from matplotlib.figure import Figure

from dcg.analysis.runs import load_her_run, select_epoch_goals

__all__ = [
    "BLOCK_ID",
    "CAMERAS",
    "DEFAULT_GL",
    "DEFAULT_SIZE",
    "REACH_ID",
    "check_rendering",
    "image_grid",
    "make_render_env",
    "render_goal",
    "render_run",
    "render_start",
    "RenderError",
    "rendering_available",
    "thumbs_up_target_pose",
    "write_hand_pictures",
]

logger = logging.getLogger(__name__)

REACH_ID, BLOCK_ID = "dcg/HandReachThumbsUp-v0", "dcg/HandBlockRotateX-v0"
DEFAULT_SIZE = 480
"""Width and height in pixels of a render."""

CAMERAS: dict[str, dict[str, Any]] = {
    REACH_ID: {"lookat": (0.98, 0.91, 0.16), "distance": 0.38, "azimuth": 110.0, "elevation": -35.0},
    BLOCK_ID: {"lookat": (1.05, 0.89, 0.20), "distance": 0.37, "azimuth": 95.0, "elevation": -45.0},
}
"""The free camera of each task (MuJoCo ``mjvCamera`` fields: lookat xyz in metres, distance in metres, azimuth and
elevation in degrees). Both look from in front of the fingertips and a little to the thumb's side (``+x`` is to the
right), down at the palm: the reach camera frames the palm, the fingers and the thumb (a thumbs-up's thumb points
left); the block camera also frames the target cube, which the render callback draws 0.15 m to the right."""

_INSTALL_HINT = (
    "Headless rendering needs an OpenGL backend for MuJoCo: EGL (Debian/Ubuntu: apt-get install libegl1, then "
    "MUJOCO_GL=egl, the default here) or OSMesa (apt-get install libosmesa6, then MUJOCO_GL=osmesa). With a display, "
    "MUJOCO_GL=glfw works too."
)


class RenderError(RuntimeError):
    """Rendering failed, usually because no OpenGL backend could be loaded (the message says what to install)."""


_GL_MODULES = {"egl": "mujoco.egl", "osmesa": "mujoco.osmesa", "glfw": "mujoco.glfw"}
DEFAULT_GL = "egl"
"""The backend used when ``MUJOCO_GL`` is unset (Mesa's or the GPU driver's libEGL)."""
_gl_checked: dict[str, str | None] = {}  # MUJOCO_GL -> None (a context was made) or why it failed


def check_rendering() -> None:
    """Make (and free) a 16 x 16 OpenGL context with the backend ``MUJOCO_GL`` names, as gymnasium's renderer will.

    If ``MUJOCO_GL`` is unset it is set to :data:`DEFAULT_GL` (``"egl"``) first, and unset again when that fails.
    The result is cached per backend.

    Raises:
        RenderError: if the backend cannot be loaded; the message says what to install.

    Examples:
        >>> from dcg.analysis.hand_render import RenderError, check_rendering
        >>> try:
        ...     check_rendering()
        ... except RenderError as error:  # no EGL / OSMesa here: the message says what to install
        ...     assert "apt-get install" in str(error)
    """
    set_here = not os.environ.get("MUJOCO_GL")
    if set_here:
        os.environ["MUJOCO_GL"] = DEFAULT_GL
    backend = os.environ["MUJOCO_GL"].lower().strip()
    if backend not in _gl_checked:
        problem = None
        if backend not in _GL_MODULES:
            problem = f"MUJOCO_GL={backend!r} is not one of {sorted(_GL_MODULES)}"
        else:
            try:
                context = importlib.import_module(_GL_MODULES[backend]).GLContext(16, 16)
                context.make_current()
                context.free()
            except Exception as error:  # ImportError, AttributeError, RuntimeError, OpenGL errors, ...
                problem = f"{type(error).__name__}: {error}"
        _gl_checked[backend] = problem
    if _gl_checked[backend] is not None:
        if set_here:
            del os.environ["MUJOCO_GL"]
        raise RenderError(f"no OpenGL context with MUJOCO_GL={backend}: {_gl_checked[backend]}. {_INSTALL_HINT}")


def rendering_available() -> bool:
    """Whether :func:`check_rendering` succeeds (for skipping examples and tests on machines without GL).

    Examples:
        >>> from dcg.analysis.hand_render import rendering_available
        >>> isinstance(rendering_available(), bool)
        True
    """
    try:
        check_rendering()
    except RenderError:
        return False
    return True


def _env_class(env_id: str) -> type:
    from dcg.envs.hand import HandBlockRotateXEnv, HandReachThumbsUpEnv  # raises the robotics ImportError if missing

    classes = {REACH_ID: HandReachThumbsUpEnv, BLOCK_ID: HandBlockRotateXEnv}
    if env_id not in classes:
        raise ValueError(f"env_id must be one of {sorted(classes)}, got {env_id!r}.")
    return classes[env_id]


def _check_size(name: str, value: Any) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 16:
        raise ValueError(f"{name} must be an int >= 16 (pixels), got {value!r}.")
    return int(value)


def make_render_env(
    env_id: str,
    *,
    width: int = DEFAULT_SIZE,
    height: int = DEFAULT_SIZE,
    camera: Mapping[str, Any] | None = None,
    **kwargs: Any,
) -> Any:
    """A hand env that renders ``rgb_array`` frames from the task's fixed camera.

    Args:
        env_id (str): ``"dcg/HandReachThumbsUp-v0"`` or ``"dcg/HandBlockRotateX-v0"``.

    Keyword Args:
        width (int): image width in pixels. Default :data:`DEFAULT_SIZE` (480).
        height (int): image height in pixels. Default 480.
        camera (dict, optional): ``mjvCamera`` fields (``lookat``, ``distance``, ``azimuth``, ``elevation``).
            Default: :data:`CAMERAS` ``[env_id]``.
        **kwargs: passed to the env class (e.g. ``n_substeps``).

    Returns:
        the (unwrapped) :class:`~dcg.envs.hand.HandReachThumbsUpEnv` or :class:`~dcg.envs.hand.HandBlockRotateXEnv`;
        close it when done.

    Raises:
        ImportError: if gymnasium-robotics or mujoco is missing (``pip install 'dcg[robotics]'``).

    Examples:
        >>> import pytest
        >>> _ = pytest.importorskip("gymnasium_robotics")  # the robotics extra: pip install 'dcg[robotics]'
        >>> from dcg.analysis.hand_render import make_render_env
        >>> env = make_render_env("dcg/HandBlockRotateX-v0", width=64, height=48)
        >>> env.render_mode, env.width, env.height
        ('rgb_array', 64, 48)
        >>> env.close()
    """
    cls = _env_class(env_id)
    width, height = _check_size("width", width), _check_size("height", height)
    config = dict(CAMERAS[env_id] if camera is None else camera)
    unknown = set(config) - {"lookat", "distance", "azimuth", "elevation", "type", "fixedcamid", "trackbodyid"}
    if unknown:
        raise ValueError(f"camera has unknown fields {sorted(unknown)} (mjvCamera: lookat, distance, ...).")
    if "lookat" in config:  # gymnasium's renderer copies arrays into cam.lookat and setattr()s the rest
        config["lookat"] = np.asarray(config["lookat"], dtype=np.float64)
    return cls(render_mode="rgb_array", width=width, height=height, default_camera_config=config, **kwargs)


# -- rendering ------------------------------------------------------------------------------------------------------
def _goal_markers(env: Any) -> tuple[str, list[int]]:
    """The model array (``"site"`` or ``"geom"``) and the ids whose rgba draw the goal."""
    import mujoco

    model = env.model
    if env.goal_size == 15:
        ids = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, f"target{i}") for i in range(5)]
        return "site", [i for i in ids if i >= 0]
    geom = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, "target")
    return "geom", [geom] if geom >= 0 else []


def _render(env: Any, *, show_goal: bool = True) -> np.ndarray:
    """``env.render()`` with the goal markers hidden unless ``show_goal``; GL failures become :class:`RenderError`."""
    env = getattr(env, "unwrapped", env)
    if getattr(env, "render_mode", None) != "rgb_array":
        raise ValueError("env must render rgb_array frames: make it with make_render_env(env_id).")
    kind, ids = _goal_markers(env)
    rgba = env.model.site_rgba if kind == "site" else env.model.geom_rgba
    saved = rgba[ids].copy()
    # the block's target geom takes its colour from its material unless geom_rgba differs from the default: with
    # alpha 0 in both the cube disappears whichever MuJoCo uses
    mat_ids = [int(env.model.geom_matid[i]) for i in ids] if kind == "geom" else []
    mat_ids = [m for m in mat_ids if m >= 0]
    saved_mat = env.model.mat_rgba[mat_ids].copy() if mat_ids else None
    if not show_goal:
        rgba[ids, 3] = 0.0
        if mat_ids:
            env.model.mat_rgba[mat_ids, 3] = 0.0
    try:
        check_rendering()
        image = env.render()
    except RenderError:
        raise
    except Exception as error:  # the GL backend's failures come as ImportError, AttributeError, RuntimeError, ...
        backend = os.environ.get("MUJOCO_GL", "<unset>")
        raise RenderError(
            f"rendering the hand failed (MUJOCO_GL={backend}): {type(error).__name__}: {error}. If OpenGL is the "
            f"problem: {_INSTALL_HINT}"
        ) from error
    finally:
        rgba[ids] = saved
        if mat_ids:
            env.model.mat_rgba[mat_ids] = saved_mat
    if not isinstance(image, np.ndarray) or image.ndim != 3:
        raise RenderError(f"env.render() returned {type(image).__name__}, not an image. {_INSTALL_HINT}")
    return np.ascontiguousarray(image)


def render_start(env: Any, *, seed: int = 0, show_goal: bool = False) -> np.ndarray:
    """The hand as an episode starts: ``env.reset(seed=seed)``, then one frame.

    HandReach starts in gymnasium-robotics' relaxed pose (the large transparent spheres mark the fingertips); the
    block task with the block dropped onto the palm.

    Args:
        env: an env of :func:`make_render_env` (or a gymnasium wrapper of one).

    Keyword Args:
        seed (int): the reset seed. Default ``0``.
        show_goal (bool): also draw the env's own reset goal (upstream's random pinch goal for HandReach, the default
            90 degree goal cube for the block). Default ``False``: goal markers hidden.

    Returns:
        a uint8 array ``[height, width, 3]``.

    Raises:
        RenderError: if no OpenGL context could be made (the message says what to install).

    Examples:
        >>> import pytest
        >>> _ = pytest.importorskip("gymnasium_robotics")  # the robotics extra: pip install 'dcg[robotics]'
        >>> from dcg.analysis.hand_render import make_render_env, render_start, rendering_available
        >>> if not rendering_available():
        ...     pytest.skip("no OpenGL backend: apt-get install libegl1 (MUJOCO_GL=egl) or libosmesa6 (osmesa)")
        >>> env = make_render_env("dcg/HandReachThumbsUp-v0", width=96, height=64)
        >>> image = render_start(env)
        >>> image.shape, image.dtype, bool(image.std() > 10)  # not a blank frame
        ((64, 96, 3), dtype('uint8'), True)
        >>> env.close()
    """
    hand = getattr(env, "unwrapped", env)
    hand.reset(seed=seed)
    return _render(hand, show_goal=show_goal)


def thumbs_up_target_pose(env: Any, goal: Any, *, atol: float = 1e-5) -> np.ndarray | None:
    """The settled joint configuration that produced a shipped thumbs-up target, or ``None`` for any other goal.

    The shipped set (:func:`~dcg.envs.hand_targets.load_hand_targets` ``("hand_reach_thumbs_up")``) is 100 jittered
    thumbs-up poses (:func:`~dcg.envs.hand_targets.thumbs_up_poses`, seed 0) split by the permutation of seed 1
    (:func:`~dcg.envs.hand_targets.build_hand_targets`). If ``goal`` is within ``atol`` (max abs) of one of its
    training or validation targets, that pose is rebuilt, held by the actuators for
    :data:`~dcg.envs.hand_targets.SETTLE_STEPS` MuJoCo steps (as the targets were made, on a fresh ``MjData``) and
    returned, once its fingertips are checked to be ``goal`` again (within ``atol``).

    Args:
        env: a HandReach env (:class:`~dcg.envs.hand.HandReachThumbsUpEnv`); its state is not touched.
        goal (array [15]): fingertip goal.

    Keyword Args:
        atol (float): the tolerance of both matches in metres. Default ``1e-5`` (the float32 rounding of the shipped
            targets is below 1e-7).

    Returns:
        the settled ``qpos`` (float64 ``[nq]``), or ``None`` if ``goal`` is not a shipped target or its pose could not
        be reproduced (logged: e.g. the target files were regenerated with other parameters).

    Examples:
        >>> import pytest
        >>> _ = pytest.importorskip("gymnasium_robotics")  # the robotics extra: pip install 'dcg[robotics]'
        >>> from dcg.envs.hand import HandReachThumbsUpEnv
        >>> from dcg.analysis.hand_render import thumbs_up_target_pose
        >>> from dcg.envs.hand_targets import load_hand_targets
        >>> env = HandReachThumbsUpEnv()
        >>> qpos = thumbs_up_target_pose(env, load_hand_targets("hand_reach_thumbs_up")["train"][0])
        >>> qpos.shape, round(float(qpos[4]), 1)  # FFJ1 of a curled index finger
        ((24,), 1.3)
        >>> _ = env.reset(seed=0)
        >>> thumbs_up_target_pose(env, env.goal) is None  # upstream's random pinch goal: no known pose
        True
    """
    import mujoco

    from dcg.envs import hand_targets

    hand = getattr(env, "unwrapped", env)
    goal = np.asarray(goal, dtype=np.float64).reshape(-1)
    if goal.shape != (15,):
        raise ValueError(f"goal must have 15 entries (five fingertips xyz), got shape {goal.shape}.")
    shipped = hand_targets.load_hand_targets("hand_reach_thumbs_up")
    ordered = torch.cat([shipped["train"], shipped["validation"]]).double().numpy()  # rows in split order
    error = np.abs(ordered - goal).max(axis=1)
    row = int(error.argmin())
    if error[row] > atol:
        return None
    n = len(ordered)
    order = hand_targets.split_targets(torch.arange(n)[:, None], len(shipped["train"]), seed=1)
    index = int(torch.cat([order["train"], order["validation"]])[row, 0])  # row -> index of the pose built
    model = hand.model
    pose = hand_targets.thumbs_up_poses(model, n, jitter=hand_targets.JITTER, seed=0)[index]
    data = mujoco.MjData(model)
    data.qpos[:] = pose
    data.ctrl[:] = np.clip(hand._ctrl_from_qpos @ pose, hand._ctrl_low, hand._ctrl_high)
    mujoco.mj_step(model, data, nstep=hand_targets.SETTLE_STEPS)
    mujoco.mj_forward(model, data)
    tips = data.site_xpos[hand._site_idx].ravel()
    if np.abs(tips - goal).max() > atol:
        logger.warning(
            "thumbs_up_target_pose: target %d matches the shipped set but its rebuilt pose reaches fingertips %.2g "
            "away (the target files were built with other parameters?); drawing the goal sites only.",
            row,
            float(np.abs(tips - goal).max()),
        )
        return None
    return data.qpos.copy()


def render_goal(env: Any, goal: Any, *, pose: Any = "auto", seed: int = 0) -> np.ndarray:
    """One frame showing ``goal``: ``env.reset(seed=seed)``, ``env.goal = goal``, optionally a hand pose, render.

    HandReach: the five target spheres sit at the goal's fingertips (gymnasium-robotics' render callback moves the
    sites ``target0..4`` to ``env.goal``). Block: the transparent target cube in the goal orientation, 0.15 m to the
    side of the block (the callback's offset when the goal position is ignored).

    Args:
        env: an env of :func:`make_render_env`.
        goal (array [goal_size]): the goal (15 fingertip coordinates, or the block's 7-d pose).

    Keyword Args:
        pose: ``"auto"`` (default): for HandReach, the hand in the settled thumbs-up configuration that produced
            ``goal`` when it is a shipped target (:func:`thumbs_up_target_pose`), else the start pose; the block
            stays as it started. ``None``: the start pose. An array ``[nq]``: these joint positions (velocities
            zeroed; for the block task ``qpos`` includes the block's and the target's free joints).
        seed (int): the reset seed. Default ``0``.

    Returns:
        a uint8 array ``[height, width, 3]``.

    Raises:
        RenderError: if no OpenGL context could be made.

    Examples:
        >>> import pytest
        >>> _ = pytest.importorskip("gymnasium_robotics")  # the robotics extra: pip install 'dcg[robotics]'
        >>> from dcg.analysis.hand_render import make_render_env, render_goal, rendering_available
        >>> from dcg.envs.hand_targets import load_hand_targets
        >>> if not rendering_available():
        ...     pytest.skip("no OpenGL backend: apt-get install libegl1 (MUJOCO_GL=egl) or libosmesa6 (osmesa)")
        >>> env = make_render_env("dcg/HandBlockRotateX-v0", width=64, height=64)
        >>> goal = load_hand_targets("dcg/HandBlockRotateX-v0")["train"][0]
        >>> render_goal(env, goal).shape
        (64, 64, 3)
        >>> env.close()
    """
    import mujoco

    hand = getattr(env, "unwrapped", env)
    goal = np.asarray(goal.detach().cpu() if isinstance(goal, torch.Tensor) else goal, dtype=np.float64).reshape(-1)
    if goal.shape != (hand.goal_size,):
        raise ValueError(f"goal must have {hand.goal_size} entries for this env, got shape {goal.shape}.")
    if not np.isfinite(goal).all():
        raise ValueError("goal must be finite.")
    hand.reset(seed=seed)
    hand.goal = goal.copy()
    if isinstance(pose, str):
        if pose != "auto":
            raise ValueError(f"pose must be 'auto', None or a qpos array, got {pose!r}.")
        pose = thumbs_up_target_pose(hand, goal) if hand.goal_size == 15 else None
    if pose is not None:
        pose = np.asarray(pose, dtype=np.float64)
        if pose.shape != (hand.model.nq,):
            raise ValueError(f"pose must have shape ({hand.model.nq},) (the model's qpos), got {pose.shape}.")
        hand.data.qpos[:] = pose
        hand.data.qvel[:] = 0.0
        mujoco.mj_forward(hand.model, hand.data)
    return _render(hand, show_goal=True)


# -- grids ----------------------------------------------------------------------------------------------------------
def image_grid(
    images: Sequence[np.ndarray],
    titles: Sequence[str],
    *,
    ncols: int | None = None,
    captions: Sequence[str] | None = None,
    suptitle: str | None = None,
    panel_inches: float = 3.2,
) -> Figure:
    """Images side by side in a grid of titled panels (a matplotlib figure; save it with ``fig.savefig``).

    Args:
        images (sequence of array [h, w, 3]): the images (uint8 or floats in ``[0, 1]``).
        titles (sequence of str): one title per image.

    Keyword Args:
        ncols (int, optional): panels per row. Default ``min(len(images), 5)``.
        captions (sequence of str, optional): a line under each image.
        suptitle (str, optional): the figure's title.
        panel_inches (float): the width of a panel in inches. Default ``3.2`` (480 px at ``dpi=150``).

    Returns:
        the figure.

    Examples:
        >>> import numpy as np
        >>> from dcg.analysis.hand_render import image_grid
        >>> images = [np.zeros((8, 8, 3), np.uint8), np.full((8, 8, 3), 255, np.uint8), np.zeros((8, 8, 3), np.uint8)]
        >>> fig = image_grid(images, ["a", "b", "c"], ncols=2, captions=["x", "y", "z"])
        >>> [ax.get_title() for ax in fig.axes]
        ['a', 'b', 'c', '']
    """
    if len(images) == 0 or len(titles) != len(images):
        raise ValueError(f"need one title per image and at least one image, got {len(images)} and {len(titles)}.")
    if captions is not None and len(captions) != len(images):
        raise ValueError(f"need one caption per image, got {len(captions)} for {len(images)} images.")
    ncols = min(len(images), 5) if ncols is None else int(ncols)
    if ncols < 1:
        raise ValueError(f"ncols must be >= 1, got {ncols}.")
    nrows = -(-len(images) // ncols)
    height, width = np.asarray(images[0]).shape[:2]
    panel_h = panel_inches * height / width + (0.55 if captions is not None else 0.35)
    fig = Figure(figsize=(panel_inches * ncols, panel_h * nrows + (0.4 if suptitle else 0.0)))
    axes = fig.subplots(nrows, ncols, squeeze=False).reshape(-1)
    for i, ax in enumerate(axes):
        ax.set_axis_off()
        if i >= len(images):
            continue
        ax.imshow(np.asarray(images[i]))
        ax.set_title(titles[i], fontsize=10)
        if captions is not None and captions[i]:
            ax.text(0.5, -0.02, captions[i], transform=ax.transAxes, ha="center", va="top", fontsize=8)
    if suptitle:
        fig.suptitle(suptitle)
    fig.tight_layout()
    return fig


def _save_figure(fig: Figure, path: Path, *, dpi: int = 150) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=dpi)
    logger.info("wrote %s", path)
    return path


def _save_image(image: np.ndarray, path: Path) -> Path:
    from matplotlib.image import imsave

    path.parent.mkdir(parents=True, exist_ok=True)
    imsave(path, image)
    logger.info("wrote %s", path)
    return path


# -- the docs pictures ------------------------------------------------------------------------------------------------
def write_hand_pictures(out: str | Path, *, size: int = DEFAULT_SIZE, n_targets: int = 3) -> dict[str, Path]:
    """The pictures of ``docs/hand`` (what ``python -m dcg.analysis.hand_render --out DIR`` writes).

    * ``reach_start.png``: HandReach's start pose (goal spheres hidden), ``size x size``.
    * ``reach_targets.png``: the first ``n_targets`` training thumbs-up targets; top row the target spheres around
      the start hand (the goal as the agent sees it), bottom row the hand in the pose that produced each target
      (when :func:`thumbs_up_target_pose` reproduces it, else the row is left out and a warning logged).
    * ``block_start.png``: the block on the palm as an episode starts (target cube hidden).
    * ``block_targets.png``: the first ``n_targets`` training block targets, each titled with its angle to the exact
      90 degree turn about x.

    Args:
        out (str or Path): the folder (created if missing).

    Keyword Args:
        size (int): width and height of each render in pixels. Default 480.
        n_targets (int): targets per grid. Default 3.

    Returns:
        file name -> path.
    """
    from dcg.envs.hand import rotation_distance
    from dcg.envs.hand_targets import load_hand_targets

    out = Path(out)
    if isinstance(n_targets, bool) or not isinstance(n_targets, int) or n_targets < 1:
        raise ValueError(f"n_targets must be an int >= 1, got {n_targets!r}.")
    written: dict[str, Path] = {}

    env = make_render_env(REACH_ID, width=size, height=size)
    try:
        written["reach_start.png"] = _save_image(render_start(env), out / "reach_start.png")
        targets = load_hand_targets(REACH_ID)["train"][:n_targets]
        start_tips = env.unwrapped._get_achieved_goal().copy()
        images, titles, captions = [], [], []
        for i, goal in enumerate(targets):
            images.append(render_goal(env, goal, pose=None))
            titles.append(f"train target {i}: goal sites")
            captions.append(f"{np.linalg.norm(goal.double().numpy() - start_tips):.3f} from the start fingertips")
        posed = [thumbs_up_target_pose(env, goal) for goal in targets]
        if all(q is not None for q in posed):
            for i, (goal, qpos) in enumerate(zip(targets, posed, strict=True)):
                images.append(render_goal(env, goal, pose=qpos))
                titles.append(f"train target {i}: its pose")
                captions.append("hand held in the thumbs-up pose")
        else:
            logger.warning("write_hand_pictures: the thumbs-up poses could not be reproduced; goal sites only.")
        fig = image_grid(images, titles, ncols=len(targets), captions=captions)
        written["reach_targets.png"] = _save_figure(fig, out / "reach_targets.png")
    finally:
        env.close()

    env = make_render_env(BLOCK_ID, width=size, height=size)
    try:
        written["block_start.png"] = _save_image(render_start(env), out / "block_start.png")
        targets = load_hand_targets(BLOCK_ID)["train"][:n_targets]
        exact = env.unwrapped.default_goal[3:]  # the start orientation turned by 90 degrees about x
        images, titles, captions = [], [], []
        for i, goal in enumerate(targets):
            images.append(render_goal(env, goal))
            titles.append(f"train target {i}")
            angle = np.degrees(float(rotation_distance(goal[3:].double().numpy(), exact)))
            captions.append(f"{angle:.1f} deg from the 90 deg turn about x")
        fig = image_grid(images, titles, ncols=len(targets), captions=captions)
        written["block_targets.png"] = _save_figure(fig, out / "block_targets.png")
    finally:
        env.close()
    return written


# -- runs -----------------------------------------------------------------------------------------------------------
def render_run(
    run_dir: str | Path,
    out: str | Path,
    *,
    cycles_per_epoch: int = 1,
    size: int = DEFAULT_SIZE,
    ncols: int = 5,
) -> Path:
    """A grid of one initial goal per epoch of a ``recipes/her.py`` hand run (Figures 4.13 and 4.16 over time).

    The goal drawn for an epoch is the initial goal of its cycles, training targets left out (Directed HER starts
    an episode at a target with probability eps), that the run's final target discriminator
    (``checkpoint/state.pt``, Directed HER runs) rates highest; for runs without a discriminator (HER, HER Targets,
    uniform) it is the goal nearest (Euclidean distance in goal space) to the mean of the training targets, so the
    grid still shows how close the curriculum came to the targets. Each panel is titled ``"epoch e"`` with the
    rating (or the distance) and the goal's cycle below it. Reach goals are drawn as target spheres around the start
    hand; block goals as the target cube.

    Args:
        run_dir (str or Path): a hand run's folder (:func:`dcg.analysis.runs.load_her_run`); its training targets
            are those of its ``targets_file`` when that file exists, else the shipped set of its env
            (:func:`~dcg.envs.hand_targets.load_hand_targets`).
        out (str or Path): the output folder (created if missing).

    Keyword Args:
        cycles_per_epoch (int): cycles per epoch. Default ``1`` (one panel per cycle).
        size (int): width and height of each render. Default 480.
        ncols (int): panels per row. Default 5.

    Returns:
        the written PNG, ``out/<run folder name>_initial_goals.png``.

    Raises:
        FileNotFoundError: if the run's ``config.yaml`` or ``initial_goals.pt`` is missing.
        ValueError: if the run's env is not a hand env, or its goals are not of that env's size.
    """
    from dcg.envs.hand_targets import load_hand_targets

    run_dir, out = Path(run_dir), Path(out)
    run = load_her_run(run_dir)
    if run["env"] not in (REACH_ID, BLOCK_ID):
        raise ValueError(f"{run_dir} ran env={run['env']!r}; hand pictures need {REACH_ID!r} or {BLOCK_ID!r}.")
    goal_dim = 15 if run["env"] == REACH_ID else 7
    if run["initial_goals"][0].shape[1] != goal_dim:
        raise ValueError(f"{run_dir / 'initial_goals.pt'} must hold [n_envs, {goal_dim}] tensors for {run['env']}.")
    discriminator = run["discriminator"]
    targets = run["targets"] if run["targets"] is not None else load_hand_targets(run["env"])["train"].float()
    if discriminator is not None:

        def score(goals: torch.Tensor) -> torch.Tensor:
            return discriminator.rate(goals)

        label = "D(g) = {:.3f}"
    else:
        mean = targets.mean(0)

        def score(goals: torch.Tensor) -> torch.Tensor:
            return -(goals - mean).norm(dim=-1)

        label = "{:.3f} from the targets' mean"
    # the curriculum's own goals: leave out the training targets that Directed HER mixes in with probability eps
    exact = "donot_use_mm_for_euclid_dist"  # the matmul shortcut is off by ~1e-3 for equal rows
    curriculum = [
        g[torch.cdist(g.float(), targets.float(), compute_mode=exact).amin(-1) > 1e-6] for g in run["initial_goals"]
    ]
    selected = select_epoch_goals(curriculum, cycles_per_epoch, score)
    if not selected:
        raise ValueError(f"{run_dir}: every initial goal is a training target; nothing to draw.")
    env = make_render_env(run["env"], width=size, height=size)
    try:
        images = [render_goal(env, s["goal"]) for s in selected]
    finally:
        env.close()
    titles = [f"epoch {s['epoch']}" for s in selected]
    captions = [
        f"{label.format(s['score'] if discriminator is not None else -s['score'])}, cycle {s['cycle']}"
        for s in selected
    ]
    how = "highest discriminator rating" if discriminator is not None else "nearest the training targets' mean"
    fig = image_grid(
        images,
        titles,
        ncols=min(ncols, len(images)),
        captions=captions,
        suptitle=f"{run_dir.name}: initial goal per epoch of {cycles_per_epoch} cycle(s), {how}",
    )
    return _save_figure(fig, out / f"{run_dir.name}_initial_goals.png")


# -- command line ----------------------------------------------------------------------------------------------------
def main(argv: Sequence[str] | None = None) -> dict[str, Path]:
    """Command line: ``python -m dcg.analysis.hand_render --out DIR [--run RUN_DIR [--cycles-per-epoch K]]``."""
    parser = argparse.ArgumentParser(prog="python -m dcg.analysis.hand_render", description=__doc__.split("\n\n")[0])
    parser.add_argument("--out", required=True, help="output folder (the docs pictures: docs/hand)")
    parser.add_argument("--run", help="a recipes/her.py run folder: draw its best initial goal per epoch")
    parser.add_argument("--cycles-per-epoch", type=int, default=1, help="cycles per epoch with --run (default 1)")
    parser.add_argument("--size", type=int, default=DEFAULT_SIZE, help="render width and height in px (default 480)")
    parser.add_argument("--ncols", type=int, default=5, help="panels per row with --run (default 5)")
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(message)s")
    try:
        if args.run:
            path = render_run(
                args.run, args.out, cycles_per_epoch=args.cycles_per_epoch, size=args.size, ncols=args.ncols
            )
            return {path.name: path}
        return write_hand_pictures(args.out, size=args.size)
    except (RenderError, FileNotFoundError, ValueError) as error:  # say what is wrong, without a traceback
        parser.exit(2, f"{parser.prog}: error: {error}\n")


if __name__ == "__main__":
    main()
