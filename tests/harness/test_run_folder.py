"""dcg.harness.run_folder: a recipe run's config, metrics, history files, checkpoints and resume."""

import csv
import logging
import os

import pytest
import torch
import yaml
from tensordict import TensorDict
from torchrl.data import LazyTensorStorage, TensorDictReplayBuffer

from dcg.harness.checkpoint import CheckpointError
from dcg.harness.config import ConfigError
from dcg.harness.run_folder import RunFolder, seed_process

COLUMNS = ["cycle", "env_steps", "loss"]


def _rows(run: RunFolder) -> list[dict]:
    with (run.path / "metrics.csv").open() as f:
        return list(csv.DictReader(f))


def _cfg(tmp_path, **extra) -> dict:
    return {"out": str(tmp_path / "run"), "resume": None, "seed": 3, "lr": 0.1} | extra


def test_a_new_run_writes_its_config_and_the_metrics_header(tmp_path):
    run = RunFolder.start(_cfg(tmp_path), COLUMNS, step="cycle")
    assert not run.resumed and run.done == 0 and run.state is None
    assert yaml.safe_load((run.path / "config.yaml").read_text()) == {"out": str(run.path), "seed": 3, "lr": 0.1}
    assert (run.path / "metrics.csv").read_text().splitlines() == ["cycle,env_steps,loss"]
    assert torch.get_num_threads() == 1
    a = torch.rand(3)
    seed_process(3)
    assert torch.equal(torch.rand(3), a)  # start seeded torch with cfg["seed"]


def test_log_appends_rows_in_column_order(tmp_path):
    run = RunFolder.start(_cfg(tmp_path), COLUMNS, step="cycle")
    run.log({"loss": 0.5, "cycle": 1, "env_steps": 10})
    run.log({"cycle": 2, "env_steps": 20, "loss": ""})
    assert (run.path / "metrics.csv").read_text().splitlines() == ["cycle,env_steps,loss", "1,10,0.5", "2,20,"]


def test_resume_restores_state_rng_buffer_and_cuts_the_metrics_back(tmp_path):
    cfg = _cfg(tmp_path)
    run = RunFolder.start(cfg, COLUMNS, step="cycle")
    net = torch.nn.Linear(3, 2)
    optim = torch.optim.Adam(net.parameters())
    net(torch.randn(4, 3)).sum().backward()
    optim.step()
    buffer = TensorDictReplayBuffer(storage=LazyTensorStorage(10), batch_size=2)
    buffer.extend(TensorDict({"x": torch.arange(4.0)}, batch_size=[4]))
    history = [torch.zeros(2), torch.ones(2)]
    for cycle in (1, 2):
        run.log({"cycle": cycle, "env_steps": 10 * cycle, "loss": 1.0 / cycle})
    run.save_checkpoint(
        {"net": net.state_dict(), "optim": optim.state_dict(), "cycle": 2, "env_steps": 20},
        buffer=buffer,
        files={"history.pt": history},
    )
    expected = torch.rand(5)  # what a run going on would draw next
    history.append(torch.full((2,), 2.0))
    run.log({"cycle": 3, "env_steps": 30, "loss": 0.3})  # after the checkpoint: lost in a crash

    again = RunFolder.start(cfg | {"resume": cfg["out"]}, COLUMNS, step="cycle")
    assert again.resumed and again.done == 2 and again.state["env_steps"] == 20
    assert [r["cycle"] for r in _rows(again)] == ["1", "2"]
    assert [h.tolist() for h in again.load("history.pt")] == [[0.0, 0.0], [1.0, 1.0]]
    net2 = torch.nn.Linear(3, 2)
    optim2 = torch.optim.Adam(net2.parameters())
    buffer2 = TensorDictReplayBuffer(storage=LazyTensorStorage(10), batch_size=2)
    torch.rand(7)  # building the run's pieces draws random numbers: restore sets the checkpoint's state again
    again.restore(buffer=buffer2, net=net2, optim=optim2)
    assert torch.equal(net2.weight, net.weight) and optim2.state_dict()["state"][0]["step"] == 1
    assert len(buffer2) == 4 and torch.equal(buffer2[:]["x"], torch.arange(4.0))
    assert torch.equal(torch.rand(5), expected)


def test_restore_after_building_a_collector_reloads_only_what_is_named(tmp_path):
    cfg = _cfg(tmp_path)
    run = RunFolder.start(cfg, COLUMNS, step="cycle")
    a, b = torch.nn.Linear(2, 2), torch.nn.Linear(2, 2)
    run.save_checkpoint({"a": a.state_dict(), "b": b.state_dict(), "cycle": 1})
    expected = torch.rand(3)
    again = RunFolder.start(cfg | {"resume": cfg["out"]}, COLUMNS, step="cycle")
    a2, b2 = torch.nn.Linear(2, 2), torch.nn.Linear(2, 2)
    again.restore(a=a2)
    with torch.no_grad():
        a2.weight.zero_()
    torch.rand(10)
    again.restore(b=b2)  # a2 is left as it is; torch's random state is the checkpoint's again
    assert torch.equal(a2.weight, torch.zeros(2, 2)) and torch.equal(b2.weight, b.weight)
    assert torch.equal(torch.rand(3), expected)


def test_restore_does_nothing_for_a_new_run(tmp_path):
    run = RunFolder.start(_cfg(tmp_path), COLUMNS, step="cycle")
    net = torch.nn.Linear(2, 2)
    weight = net.weight.detach().clone()
    state = torch.get_rng_state()
    run.restore(net=net)
    assert torch.equal(net.weight, weight) and torch.equal(torch.get_rng_state(), state)


def test_an_interrupted_checkpoint_keeps_the_previous_one(tmp_path):
    run = RunFolder.start(_cfg(tmp_path), COLUMNS, step="cycle")
    run.save_checkpoint({"cycle": 1}, files={"history.pt": [1]})

    class Broken:
        def dumps(self, path):
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        run.save_checkpoint({"cycle": 2}, buffer=Broken(), files={"history.pt": [1, 2]})
    assert torch.load(run.checkpoint_dir / "state.pt", weights_only=False)["cycle"] == 1
    assert run.load("history.pt") == [1, 2]  # written first: at least as long as the checkpoint needs
    run.save_checkpoint({"cycle": 2}, files={"history.pt": [1, 2]})  # the next one clears the leftover
    run.close()  # its lock released
    assert sorted(p.name for p in run.path.iterdir()) == ["checkpoint", "config.yaml", "history.pt", "metrics.csv"]


def test_bad_arguments(tmp_path):
    with pytest.raises(ValueError, match="step 'iteration' must be one of the columns"):
        RunFolder(tmp_path, COLUMNS, step="iteration")
    run = RunFolder.start(_cfg(tmp_path), COLUMNS, step="cycle")
    with pytest.raises(KeyError, match="'cycle'"):
        run.save_checkpoint({"env_steps": 1})
    with pytest.raises(FileNotFoundError, match="no checkpoint"):
        RunFolder(run.path, COLUMNS, step="cycle").resume()


# -- several checkpoints, falling back on an older one, refusing what cannot or must not be read -------------------
def _save(run: RunFolder, cycle: int, buffer=None) -> None:
    run.log({"cycle": cycle, "env_steps": 10 * cycle, "loss": 1.0 / cycle})
    run.save_checkpoint({"cycle": cycle, "env_steps": 10 * cycle}, buffer=buffer, files={"history.pt": [cycle]})


def _checkpoints(run: RunFolder) -> list[str]:
    return sorted(p.name for p in run.path.iterdir() if p.name.startswith("checkpoint"))


def test_keep_checkpoints_keeps_the_newest_ones(tmp_path):
    run = RunFolder.start(_cfg(tmp_path, keep_checkpoints=3), COLUMNS, step="cycle")
    for cycle in range(1, 6):
        _save(run, cycle)
    assert _checkpoints(run) == ["checkpoint", "checkpoint.cycle3", "checkpoint.cycle4"]
    assert torch.load(run.path / "checkpoint.cycle4" / "state.pt")["cycle"] == 4
    with pytest.raises(ValueError, match="keep_checkpoints must be an int >= 1"):
        RunFolder(tmp_path, COLUMNS, step="cycle", keep_checkpoints=0)


def test_a_damaged_newest_checkpoint_falls_back_on_the_previous_one(tmp_path, caplog):
    cfg = _cfg(tmp_path, keep_checkpoints=2)
    run = RunFolder.start(cfg, COLUMNS, step="cycle")
    buffer = TensorDictReplayBuffer(storage=LazyTensorStorage(10), batch_size=2)
    buffer.extend(TensorDict({"x": torch.arange(4.0)}, batch_size=[4]))
    for cycle in (1, 2):
        _save(run, cycle, buffer)
    state = run.checkpoint_dir / "state.pt"
    truncated = state.read_bytes()[: state.stat().st_size // 2]
    state.write_bytes(truncated)  # a truncated copy

    with caplog.at_level(logging.WARNING, logger="dcg.harness.run_folder"):
        again = RunFolder.start(cfg | {"resume": cfg["out"]}, COLUMNS, step="cycle")
    assert again.done == 1 and again.resumed_from.name == "checkpoint.cycle1"
    assert "checkpoint/ cannot be read" in caplog.text and "resuming from checkpoint.cycle1/, cycle 1" in caplog.text
    assert [r["cycle"] for r in _rows(again)] == ["1"]  # the rows after the checkpoint resumed from are dropped
    buffer2 = TensorDictReplayBuffer(storage=LazyTensorStorage(10), batch_size=2)
    again.restore(buffer=buffer2)
    assert torch.equal(buffer2[:]["x"], torch.arange(4.0))
    with caplog.at_level(logging.WARNING, logger="dcg.harness.run_folder"):
        _save(again, 2, buffer2)  # the damaged checkpoint is replaced, and kept aside
    (aside,) = [p for p in again.path.iterdir() if p.name.startswith("checkpoint.unreadable-")]
    assert _checkpoints(again) == ["checkpoint", "checkpoint.cycle1", aside.name]
    assert (aside / "state.pt").read_bytes() == truncated  # moved, not changed
    assert f"moved checkpoint/ aside to {aside.name}/: it could not be read ({state} is truncated" in caplog.text
    assert RunFolder(again.path, COLUMNS, step="cycle").load_checkpoint()["cycle"] == 2


def test_no_readable_checkpoint_is_named_with_what_to_do(tmp_path):
    cfg = _cfg(tmp_path)
    run = RunFolder.start(cfg, COLUMNS, step="cycle")
    _save(run, 1)
    (run.checkpoint_dir / "state.pt").write_bytes(b"PK\x03\x04 cut")
    with pytest.raises(CheckpointError, match=r"no checkpoint that can be read: .*state\.pt is truncated or damaged"):
        RunFolder.start(cfg | {"resume": cfg["out"]}, COLUMNS, step="cycle")
    assert [r["cycle"] for r in _rows(run)] == ["1"]  # nothing changed
    try:
        RunFolder(run.path, COLUMNS, step="cycle").load_checkpoint()
    except CheckpointError as error:
        assert "delete its checkpoint folders" in str(error) and "keep_checkpoints=2" in str(error)


def test_a_checkpoint_whose_pickle_would_run_code_is_refused(tmp_path):
    class RunsCode:
        def __reduce__(self):
            return (os.makedirs, (str(tmp_path / "ran"),))

    cfg = _cfg(tmp_path)
    run = RunFolder.start(cfg, COLUMNS, step="cycle")
    run.save_checkpoint({"cycle": 1, "proposer": {"x": RunsCode()}})
    with pytest.raises(CheckpointError, match=r"state\.pt holds objects other than tensors .*could run code"):
        RunFolder.start(cfg | {"resume": cfg["out"]}, COLUMNS, step="cycle")
    torch.save([RunsCode()], run.path / "history.pt")
    with pytest.raises(CheckpointError, match=r"history\.pt holds objects other than tensors"):
        run.load("history.pt")
    assert not (tmp_path / "ran").exists()


@pytest.mark.parametrize("keep", [1, 2])
def test_an_interruption_between_the_renames_resumes_from_the_previous_checkpoint(tmp_path, keep):
    cfg = _cfg(tmp_path, keep_checkpoints=keep)
    run = RunFolder.start(cfg, COLUMNS, step="cycle")
    _save(run, 1)
    _save(run, 2)
    # what a kill between write_folder_atomically's two renames leaves: the new one still checkpoint.tmp
    previous = run.path / ("checkpoint.old" if keep == 1 else "checkpoint.cycle2")
    run.checkpoint_dir.rename(previous)
    (run.path / "checkpoint.tmp").mkdir()
    again = RunFolder.start(cfg | {"resume": cfg["out"]}, COLUMNS, step="cycle")
    assert again.done == 2 and again.resumed_from == previous
    _save(again, 3)
    expected = ["checkpoint"] if keep == 1 else ["checkpoint", "checkpoint.cycle2"]
    assert _checkpoints(again) == expected


def test_start_refuses_to_write_over_a_run_or_past_its_length(tmp_path):
    cfg = _cfg(tmp_path, cycles=2)
    run = RunFolder.start(cfg, COLUMNS, step="cycle")
    _save(run, 1)
    _save(run, 2)
    before = (run.path / "metrics.csv").read_text(), (run.path / "config.yaml").read_text()
    with pytest.raises(ConfigError, match=r"out=.* holds the checkpoint of an earlier run .*resume="):
        RunFolder.start(cfg | {"lr": 0.5}, COLUMNS, step="cycle")
    with pytest.raises(ConfigError, match=r"cycles=2: the run in .* is at cycle 2 already .*cycles=<more than 2>"):
        RunFolder.start(cfg | {"resume": cfg["out"]}, COLUMNS, step="cycle", length="cycles")
    assert ((run.path / "metrics.csv").read_text(), (run.path / "config.yaml").read_text()) == before


def test_a_damaged_history_file_is_named_before_anything_changes(tmp_path):
    cfg = _cfg(tmp_path)
    run = RunFolder.start(cfg, COLUMNS, step="cycle")
    _save(run, 1)
    run.log({"cycle": 2, "env_steps": 20, "loss": 0.5})
    (run.path / "history.pt").write_bytes(b"")
    with pytest.raises(CheckpointError, match=r"history\.pt is truncated or damaged.*history cannot be read"):
        RunFolder.start(cfg | {"resume": cfg["out"]}, COLUMNS, step="cycle")
    assert [r["cycle"] for r in _rows(run)] == ["1", "2"]  # metrics.csv not cut
