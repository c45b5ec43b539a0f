"""``import dcg`` registers the gymnasium ids and imports nothing heavy (no torch, TorchRL, MuJoCo or Ray)."""

import os
import subprocess
import sys

CHECK = """
import sys, gymnasium, dcg
assert "dcg/CrossGrid-v0" in gymnasium.registry and "dcg/HandReachThumbsUp-v0" in gymnasium.registry
heavy = [m for m in ("mujoco", "torch", "torchrl", "gymnasium_robotics", "matplotlib", "ray") if m in sys.modules]
assert not heavy, heavy
import dcg.envs  # the package too: its names are imported on first use
assert "torchrl" not in sys.modules and "mujoco" not in sys.modules
assert dcg.GoalReward(0.02).threshold == 0.02  # imports dcg.reward (torch) now
assert "torch" in sys.modules and "mujoco" not in sys.modules
print("ok")
"""


def test_import_dcg_imports_no_mujoco_torchrl_or_torch():
    # MUJOCO_GL=osmesa without libosmesa makes `import mujoco` fail: import dcg must not get there
    env = dict(os.environ, MUJOCO_GL="osmesa")
    done = subprocess.run([sys.executable, "-c", CHECK], capture_output=True, text=True, timeout=120, env=env)
    assert done.returncode == 0 and done.stdout.strip() == "ok", done.stderr


def test_lazy_names_resolve():
    import dcg.envs

    assert dcg.envs.CrossGrid.__name__ == "CrossGrid" and "GoalEnvBatch" in dir(dcg.envs)
    try:
        dcg.envs.NoSuchName  # noqa: B018
    except AttributeError as error:
        assert "NoSuchName" in str(error)
    else:
        raise AssertionError("dcg.envs.NoSuchName should not exist")
