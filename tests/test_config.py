"""dcg.config: YAML base chains and key=value overrides."""

import pytest
import yaml

from dcg.config import load_config, read_config


@pytest.fixture
def configs(tmp_path):
    (tmp_path / "base.yaml").write_text("lr: 0.1\nseed: 0\nnet: {hidden: [64], act: relu}\nout: null\n")
    (tmp_path / "child.yaml").write_text("base: base.yaml\nlr: 0.2\n")
    return tmp_path


def test_base_chain_and_overrides(configs):
    assert read_config(configs / "child.yaml") == {
        "lr": 0.2,
        "seed": 0,
        "net": {"hidden": [64], "act": "relu"},
        "out": None,
    }
    cfg = load_config(["seed=3", "net.act=tanh", "net.hidden=[8,8]"], configs / "base.yaml")
    assert cfg == {"lr": 0.1, "seed": 3, "net": {"hidden": [8, 8], "act": "tanh"}, "out": None, "resume": None}
    assert load_config([f"config={configs / 'child.yaml'}"], configs / "base.yaml")["lr"] == 0.2


def test_resume_reloads_the_run_config(configs):
    run = configs / "run"
    run.mkdir()
    (run / "config.yaml").write_text(yaml.safe_dump({"lr": 0.5, "cycles": 10}))
    cfg = load_config([f"resume={run}", "cycles=20"], configs / "base.yaml")
    assert cfg == {"lr": 0.5, "cycles": 20, "resume": str(run)}


@pytest.mark.parametrize(
    "argv, match",
    [
        (["seed"], "key=value"),
        (["nope=1"], "unknown config entry 'nope'"),
        (["net.nope=1"], "unknown config entry 'net.nope'"),
        (["seed.x=1"], "unknown config entry 'seed.x'"),
        (["net.hidden.x=1"], "unknown config entry 'net.hidden.x'"),
    ],
)
def test_bad_arguments_name_the_key(configs, argv, match):
    with pytest.raises(SystemExit, match=match):
        load_config(argv, configs / "base.yaml")


def test_child_with_unknown_entries(configs):
    (configs / "bad.yaml").write_text("base: base.yaml\nlearning_rate: 0.2\n")
    with pytest.raises(SystemExit, match=r"unknown config entries \['learning_rate'\]"):
        read_config(configs / "bad.yaml")
