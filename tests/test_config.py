"""Config loading: unknown keys, wrong types, missing files, overrides, line numbers."""

import pytest

from bttamp.config import ConfigError, apply_overrides, load_config, to_yaml
from bttamp.experiments.push_demo import Config as PushConfig


def write(tmp_path, text, name="c.yaml"):
    path = tmp_path / name
    path.write_text(text)
    return path


def test_defaults_and_overrides(tmp_path):
    path = write(tmp_path, "experiment: push_demo\nmagnitudes: [0.1]\n")
    cfg = load_config(
        path, ["seed=3", "sim.iterations=6", "directions_deg=[0, 45]", "kind=impulse"]
    )
    assert cfg.seed == 3 and cfg.sim.iterations == 6
    assert cfg.directions_deg == [0.0, 45.0] and cfg.magnitudes == [0.1]
    assert cfg.kind == "impulse"
    assert cfg.sim.ls_iterations == PushConfig().sim.ls_iterations  # default kept


def test_unknown_key_names_key_file_and_line(tmp_path):
    path = write(tmp_path, "experiment: push_demo\nseed: 1\nsim:\n  iterationz: 4\n")
    with pytest.raises(ConfigError) as e:
        load_config(path)
    assert f"{path}:4" in str(e.value) and "sim.iterationz" in str(e.value)
    assert "unknown key" in str(e.value)


def test_wrong_type_names_key_file_and_line(tmp_path):
    path = write(tmp_path, "experiment: push_demo\nchunk_size: many\n")
    with pytest.raises(ConfigError, match=rf"{path}:2: key 'chunk_size'"):
        load_config(path)


def test_bound_violation_is_an_error(tmp_path):
    path = write(tmp_path, "experiment: push_demo\nsim:\n  iterations: 0\n")
    with pytest.raises(ConfigError, match=r":3: key 'sim.iterations'"):
        load_config(path)


def test_missing_file(tmp_path):
    with pytest.raises(ConfigError, match="no such config file"):
        load_config(tmp_path / "nope.yaml")


def test_missing_experiment_and_unknown_experiment(tmp_path):
    with pytest.raises(ConfigError, match="'experiment' is missing"):
        load_config(write(tmp_path, "seed: 1\n"))
    with pytest.raises(ConfigError, match="unknown experiment 'pushdemo'.*push_demo"):
        load_config(write(tmp_path, "experiment: pushdemo\n"))


def test_invalid_yaml(tmp_path):
    with pytest.raises(ConfigError, match="invalid YAML"):
        load_config(write(tmp_path, "experiment: [push_demo\n"))


@pytest.mark.parametrize(
    "override, message",
    [
        ("seed", "not of the form key=value"),
        ("sed=3", "unknown key 'sed'"),
        ("sim.iterationz=3", "unknown key 'sim.iterationz'"),
        ("=3", "empty key"),
        ("seed.x=3", "not a section|unknown key"),
    ],
)
def test_bad_overrides(tmp_path, override, message):
    path = write(tmp_path, "experiment: push_demo\n")
    with pytest.raises(ConfigError, match=message):
        load_config(path, [override])


def test_override_with_wrong_type_says_command_line(tmp_path):
    path = write(tmp_path, "experiment: push_demo\n")
    with pytest.raises(ConfigError, match="command-line override sim.iterations"):
        load_config(path, ["sim.iterations=lots"])


def test_override_values_are_yaml():
    data, touched = apply_overrides({}, ["a=1", "b=[1, 2]", "c=true", "d=x"], cls=None)
    assert data == {"a": 1, "b": [1, 2], "c": True, "d": "x"}
    assert touched == {("a",), ("b",), ("c",), ("d",)}


def test_resolved_yaml_round_trips(tmp_path):
    cfg = load_config(write(tmp_path, "experiment: push_demo\nseed: 7\n"))
    again = load_config(write(tmp_path, to_yaml(cfg), "resolved.yaml"))
    assert again == cfg
