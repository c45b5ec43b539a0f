"""dcg.harness.config: YAML base chains, key=value overrides, resume, and the schemas that check every entry."""

from pathlib import Path

import pytest
import yaml

from dcg.harness.config import (
    AnyOf,
    Bool,
    Choice,
    ConfigError,
    EnvName,
    File,
    Float,
    Folder,
    Int,
    Ints,
    Kwargs,
    Schema,
    load_config,
    read_config,
)

CONFIGS = Path(__file__).resolve().parents[1] / "recipes" / "configs"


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
    (run / "checkpoint").mkdir(parents=True)
    (run / "config.yaml").write_text(yaml.safe_dump({"lr": 0.5, "cycles": 10, "out": "somewhere/else"}))
    cfg = load_config([f"resume={run}", "cycles=20"], configs / "base.yaml")
    assert cfg == {"lr": 0.5, "cycles": 20, "out": str(run), "resume": str(run)}  # out: where the run is now
    with pytest.raises(SystemExit, match="unknown config entry 'nope'"):
        load_config([f"resume={run}", "nope=1"], configs / "base.yaml")
    with pytest.raises(ConfigError, match=r"resume=.* goes on in .*: drop out=elsewhere"):
        load_config([f"resume={run}", "out=elsewhere"], configs / "base.yaml")


def test_resume_adds_the_entries_a_run_predates(configs):
    run = configs / "run"
    (run / "checkpoint").mkdir(parents=True)
    (run / "config.yaml").write_text(yaml.safe_dump({"lr": 0.5, "net": {"hidden": [8]}}))
    (configs / "new.yaml").write_text("lr: 0.1\nseed: 7\nkeep: 2\nnet: {hidden: [64], act: tanh}\n")
    cfg = load_config([f"resume={run}"], configs / "new.yaml")
    assert cfg["lr"] == 0.5 and "seed" not in cfg  # without a schema: nothing added
    schema = Schema(
        {
            "lr": Float(),
            "seed": Int(),
            "keep": Int(low=1, legacy=1),
            "net": {"hidden": Ints(), "act": Choice(("tanh",))},
        }
    )
    cfg = load_config([f"resume={run}"], configs / "new.yaml", schema)
    assert (cfg["lr"], cfg["seed"], cfg["keep"], cfg["net"]) == (0.5, 7, 1, {"hidden": [8], "act": "tanh"})


@pytest.mark.parametrize(
    "make, match",
    [
        (lambda run: None, r"resume=.*run: expected the folder of a run to resume \(no such folder\)"),
        (lambda run: run.mkdir(), r"resume=.*run: expected the folder of a run to resume \(it has no config.yaml\)"),
        (
            lambda run: run.mkdir() or (run / "config.yaml").write_text("lr: 0.1\n"),
            r"resume=.*run: the run has no checkpoint .*start it again with out=",
        ),
    ],
)
def test_resume_of_a_folder_without_a_run_to_resume(configs, make, match):
    make(configs / "run")
    with pytest.raises(ConfigError, match=match):
        load_config([f"resume={configs / 'run'}"], configs / "base.yaml")


def test_missing_config_file_and_bad_yaml_values(configs):
    with pytest.raises(ConfigError, match=r"config=.*nothing.yaml: expected the path of an existing YAML file"):
        load_config([f"config={configs / 'nothing.yaml'}"], configs / "base.yaml")
    with pytest.raises(ConfigError, match=r"net.hidden=\[64,: not a YAML value"):
        load_config(["net.hidden=[64,"], configs / "base.yaml")


@pytest.mark.parametrize(
    "entry, good, bad, message",
    [
        (Int(low=1), [1, 10**9], [0, -1, 1.5, "3", True, None], "an int >= 1"),
        (Int(low=0, high=5), [0, 5], [-1, 6], "an int in [0, 5]"),
        (Int(low=1, optional=True), [None, 2], [0], "an int >= 1 or null"),
        (Float(low=0, high=1), [0, 1, 0.5], [-0.1, 1.5, float("nan"), "0.5", False], "a number in [0, 1]"),
        (Float(low=0, high=1, high_open=True), [0, 0.99], [1, 1.0], "a number in [0, 1)"),
        (Float(low=0, low_open=True), [1e-9, 3], [0, -1, float("inf")], "a number > 0"),
        (Float(), [-3.5, 2], [float("nan"), float("-inf"), "x"], "a finite number"),
        (Bool(), [True, False], ["yes", 1, None], "true or false"),
        (Choice(("relu", "tanh")), ["relu"], ["sigmoid", 1, None, ["relu"]], "one of ('relu', 'tanh')"),
        (Ints(), [[64, 64], [], (8,)], [[0], [64, "a"], "64", 64, [True]], "a list of ints >= 1"),
        (Kwargs(optional=True), [None, {}, {"a": 1}], [3, [1], {1: 2}], "a mapping of names to values or null"),
        (
            AnyOf((Choice(("learned",)), Float(low=0, low_open=True))),
            ["learned", 0.5],
            ["fixed", 0, -1],
            "or a number > 0",
        ),
    ],
)
def test_entry_kinds(entry, good, bad, message):
    assert all(entry.problem(v) is None for v in good)
    assert all(entry.problem(v) is not None for v in bad)
    assert message in entry.expected()


def test_file_folder_and_env_entries(tmp_path):
    (tmp_path / "targets.pt").write_bytes(b"")
    assert File().problem(str(tmp_path / "targets.pt")) is None and File(optional=True).problem(None) is None
    assert File().problem(str(tmp_path / "nothing.pt")) == "no such file"
    assert File().problem(str(tmp_path)) == "a folder, not a file" and File().problem(3) == ""
    assert Folder().problem(str(tmp_path / "new")) is None and Folder().problem(str(tmp_path / "targets.pt"))
    assert EnvName().problem("crossgrid") is None and EnvName().problem("dcg/HandReachThumbsUp-v0") is None
    assert "no gymnasium id 'nowhere' is registered" in EnvName().problem("nowhere")
    assert "cannot be imported" in EnvName().problem("no_such_module:Env-v0")


def test_schema_checks_nested_entries_and_rules():
    def rule(cfg):
        return "lo must be < hi" if cfg["lo"] >= cfg["hi"] else None

    schema = Schema({"lo": Int(), "hi": Int(), "net": {"lr": Float(low=0, low_open=True)}}, rules=[rule])
    schema.check({"lo": 1, "hi": 2, "net": {"lr": 0.1}, "resume": None})  # entries it has no say on: fine
    for cfg, match in [
        ({"lo": 1, "hi": 2, "net": {"lr": 0}}, r"net.lr=0: expected a number > 0"),
        ({"lo": 1, "hi": 2, "net": 3}, r"net=3: expected a mapping with \['lr'\]"),
        ({"lo": 1, "hi": 2, "net": {"lr": 1, "x": 2}}, r"unknown: \['x'\]"),
        ({"lo": 1, "hi": 2, "net": {}}, r"missing: \['lr'\]"),
        ({"lo": 1, "net": {"lr": 1}}, r"config entry 'hi' is missing"),
        ({"lo": "a", "hi": 2, "net": {"lr": 1}}, r"lo='a': expected an int"),
        ({"lo": 3, "hi": 2, "net": {"lr": 1}}, r"lo must be < hi"),
    ]:
        with pytest.raises(ConfigError, match=match):
            schema.check(cfg)
    assert sorted(schema.flat()) == ["hi", "lo", "net.lr"]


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
