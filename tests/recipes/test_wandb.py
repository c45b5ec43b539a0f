"""recipes/her.py with wandb=true in offline mode: the run's wandb file holds every metric it wrote to metrics.csv."""

import os

import pytest

from tests.recipes.recipe_files import load, metrics
from tests.recipes.test_her_recipe import TINY

wandb = pytest.importorskip("wandb")


def test_her_logs_its_metrics_to_wandb_offline(tmp_path, monkeypatch):
    monkeypatch.setenv("WANDB_SILENT", "true")
    monkeypatch.setenv("WANDB_DIR", str(tmp_path))  # wandb's own settings and caches stay in the test folder
    out = tmp_path / "run"
    load("her").main(["cycles=2", f"out={out}", "wandb=true", "wandb_mode=offline", *TINY])
    # The run is finished, but wandb's service process writes the record log on its own time: once, on a loaded
    # machine (CI beside two experiments), the file held only its 7-byte header when read. teardown sends the service
    # its teardown message and waits for the process to exit (wandb/sdk/lib/service/service_connection.py).
    wandb.teardown()
    files = list(out.glob("wandb/offline-run-*/run-*.wandb"))
    assert len(files) == 1, os.listdir(out)
    logged = files[0].read_bytes()  # wandb's record log: metric names and JSON values are stored as they are
    rows = metrics(out)
    assert len(rows) == 2
    for name in ("coverage_space", "coverage_target", "loss_actor", "loss_critic", "relabelled"):
        assert name.encode() in logged, name
        for row in rows:
            assert row[name].encode() in logged, (name, row[name])
