"""dcg.run_folder: a recipe run's config, metrics, history files, checkpoint and resume."""

import csv

import pytest
import torch
import yaml
from tensordict import TensorDict
from torchrl.data import LazyTensorStorage, TensorDictReplayBuffer

from dcg.run_folder import RunFolder, seed_process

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
    assert sorted(p.name for p in run.path.iterdir()) == ["checkpoint", "config.yaml", "history.pt", "metrics.csv"]


def test_bad_arguments(tmp_path):
    with pytest.raises(ValueError, match="step 'iteration' must be one of the columns"):
        RunFolder(tmp_path, COLUMNS, step="iteration")
    run = RunFolder.start(_cfg(tmp_path), COLUMNS, step="cycle")
    with pytest.raises(KeyError, match="'cycle'"):
        run.save_checkpoint({"env_steps": 1})
    with pytest.raises(FileNotFoundError, match="no checkpoint"):
        RunFolder(run.path, COLUMNS, step="cycle").resume()
