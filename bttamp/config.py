"""Typed experiment configs: YAML files validated by pydantic, with ``key=value`` overrides.

Every experiment module defines ``Config(ExperimentConfig)``. Unknown keys and wrong types
are errors that name the key, the file and the line (or the command-line override).
"""

from __future__ import annotations

import importlib
import pathlib
from typing import Any

import pydantic
import yaml

__all__ = [
    "ConfigError",
    "ExperimentConfig",
    "Section",
    "apply_overrides",
    "config_class",
    "load_config",
    "parse_override",
    "to_yaml",
]


class ConfigError(ValueError):
    """A config file or override is wrong; the message names file, line and key."""


class Section(pydantic.BaseModel):
    """A nested config block: unknown keys are errors, assignments are validated."""

    model_config = pydantic.ConfigDict(extra="forbid", validate_assignment=True, frozen=False)


class ExperimentConfig(Section):
    """Fields every experiment has."""

    experiment: str
    run: str = "default"  # results/<experiment>/<run>/
    seed: int = 0
    results_dir: str = "results"
    record_rerun: bool = False  # also write a rerun .rrd recording


def config_class(experiment: str) -> type[ExperimentConfig]:
    """The Config class registered for an experiment name."""
    from bttamp.experiments import EXPERIMENTS

    if experiment not in EXPERIMENTS:
        known = ", ".join(sorted(EXPERIMENTS))
        raise ConfigError(f"unknown experiment {experiment!r}; known experiments: {known}")
    return importlib.import_module(EXPERIMENTS[experiment]).Config


def _key_lines(text: str) -> dict[tuple[str, ...], int]:
    """Line number (1-based) of every mapping key in a YAML document, by dotted path."""
    lines: dict[tuple[str, ...], int] = {}

    def walk(node, prefix):
        if isinstance(node, yaml.MappingNode):
            for key, value in node.value:
                path = (*prefix, str(key.value))
                lines[path] = key.start_mark.line + 1
                walk(value, path)
        elif isinstance(node, yaml.SequenceNode):
            for i, item in enumerate(node.value):
                walk(item, (*prefix, str(i)))

    root = yaml.compose(text)
    if root is not None:
        walk(root, ())
    return lines


def parse_override(item: str) -> tuple[list[str], Any]:
    """Splits a ``key=value`` override into its dotted key path and YAML-parsed value.

    ``"walking.step_period=0.3"`` gives ``(["walking", "step_period"], 0.3)``; ``[1, 2]`` is a
    list, ``true`` a bool, an empty value the empty string.

    Raises:
      ConfigError: no ``=``, an empty key part, or a value that is not valid YAML.
    """
    if "=" not in item:
        raise ConfigError(f"override {item!r} is not of the form key=value (e.g. seed=3)")
    key, raw = item.split("=", 1)
    if not key or any(not part for part in key.split(".")):
        raise ConfigError(f"override {item!r} has an empty key")
    try:
        value = yaml.safe_load(raw) if raw != "" else ""
    except yaml.YAMLError as e:
        raise ConfigError(f"override {item!r}: value is not valid YAML: {e}") from None
    return key.split("."), value


_parse_override = parse_override  # the session-1 name, kept for its callers


def apply_overrides(
    data: dict, overrides: list[str], cls: type[pydantic.BaseModel]
) -> tuple[dict, set[tuple[str, ...]]]:
    """Returns ``data`` with dotted ``key=value`` overrides set, and the overridden paths.

    Values are parsed as YAML (``3`` is an int, ``[1, 2]`` a list, ``true`` a bool). A key
    that the config class does not have is an error listing the keys it does have.
    """
    data = yaml.safe_load(yaml.safe_dump(data))  # deep copy of plain data
    touched = set()
    for item in overrides:
        path, value = parse_override(item)
        model, node = cls, data
        for depth, part in enumerate(path):
            fields = model.model_fields if model is not None else None
            if fields is not None and part not in fields:
                where = ".".join(path[:depth]) or "the top level"
                raise ConfigError(
                    f"override {item!r}: unknown key {'.'.join(path[: depth + 1])!r}; "
                    f"keys at {where}: {', '.join(fields)}"
                )
            if depth == len(path) - 1:
                node[part] = value
            else:
                ann = fields[part].annotation if fields is not None else None
                is_section = isinstance(ann, type) and issubclass(ann, pydantic.BaseModel)
                node = node.setdefault(part, {})
                if (fields is not None and not is_section) or not isinstance(node, dict):
                    raise ConfigError(
                        f"override {item!r}: {'.'.join(path[: depth + 1])!r} is not a section"
                    )
                model = ann if is_section else None
        touched.add(tuple(path))
    return data, touched


def _format_errors(err: pydantic.ValidationError, source: str, lines: dict, touched: set) -> str:
    out = []
    for e in err.errors():
        loc = tuple(str(p) for p in e["loc"])
        key = ".".join(loc)
        if loc in touched:
            where = f"{source} (command-line override {key}=...)"
        else:
            line = next((lines[loc[:n]] for n in range(len(loc), 0, -1) if loc[:n] in lines), None)
            where = f"{source}:{line}" if line else source
        if e["type"] == "extra_forbidden":
            msg = "unknown key"
        elif e["type"] == "missing":
            msg = "required key is missing"
        else:
            msg = f"{e['msg']} (got {e.get('input')!r})"
        out.append(f"{where}: key {key!r}: {msg}")
    return "\n".join(out)


def load_config(path: str | pathlib.Path, overrides: list[str] = ()) -> ExperimentConfig:
    """Loads, overrides and validates an experiment config.

    Raises:
      ConfigError: missing file, bad YAML, unknown experiment, unknown key or wrong type;
        the message names the file and line or the override.
    """
    path = pathlib.Path(path)
    if not path.is_file():
        raise ConfigError(f"{path}: no such config file")
    text = path.read_text()
    try:
        data = yaml.safe_load(text) or {}
        lines = _key_lines(text)
    except yaml.YAMLError as e:
        raise ConfigError(f"{path}: invalid YAML: {e}") from None
    if not isinstance(data, dict):
        raise ConfigError(f"{path}: a config must be a mapping of keys to values")
    name = data.get("experiment")
    if name is None:
        raise ConfigError(f"{path}: key 'experiment' is missing (say which experiment to run)")
    cls = config_class(name)
    data, touched = apply_overrides(data, list(overrides), cls)
    try:
        return cls.model_validate(data)
    except pydantic.ValidationError as e:
        raise ConfigError(_format_errors(e, str(path), lines, touched)) from None


def to_yaml(config: pydantic.BaseModel) -> str:
    """The resolved config as YAML (every default filled in)."""
    return yaml.safe_dump(config.model_dump(mode="json"), sort_keys=False)
