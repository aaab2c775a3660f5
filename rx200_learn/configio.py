"""Reading YAML configuration files with errors that name the file, the key and what was expected."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from rx200_learn.errors import ConfigError

#: The run-time configuration shipped inside the package (the arm, the simulator, the scene, the detector):
#: rx200_learn/configs/{robot,sim,scene,vision}/*.yaml. User presets (configs/train, configs/eval) stay in the
#: checkout, where users edit them.
CONFIG_DIR = Path(str(resources.files("rx200_learn") / "configs"))


def config_path(relative: str) -> Path:
    """Absolute path of a packaged configuration file, e.g. ``config_path("robot/rx200.yaml")``."""
    path = CONFIG_DIR / relative
    if not path.is_file():
        raise ConfigError(f"{path}: configuration file not found: the rx200_learn package is incomplete "
                          f"(reinstall it; the files ship as package data under rx200_learn/configs/).")
    return path


def yaml_problem(exc: Exception) -> str:
    """A YAML parse error on one line: where (line, column) and what."""
    mark = getattr(exc, "problem_mark", None)
    where = f"line {mark.line + 1}, column {mark.column + 1}: " if mark is not None else ""
    return where + " ".join(str(getattr(exc, "problem", None) or exc).split())


def load_yaml_mapping(path: str | Path) -> dict[str, Any]:
    """Parse a YAML file whose top level is a mapping."""
    path = Path(path)
    try:
        text = path.read_text()
    except OSError as exc:
        raise ConfigError(f"{path}: cannot read configuration file ({exc.strerror or exc}).") from exc
    except UnicodeDecodeError as exc:
        raise ConfigError(f"{path}: not a text (UTF-8) file; expected YAML.") from exc
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        raise ConfigError(f"{path}: not valid YAML: {yaml_problem(exc)}") from exc
    if not isinstance(data, Mapping):
        raise ConfigError(f"{path}: expected a mapping of keys at the top level, got {type(data).__name__}.")
    return dict(data)


class ConfigReader:
    """Typed access to one parsed YAML mapping; every failure names the file and the dotted key."""

    def __init__(self, path: str | Path, data: Mapping[str, Any], prefix: str = ""):
        self.path = Path(path)
        self.data = data
        self.prefix = prefix

    def error(self, key: str, expected: str, got: Any = None) -> ConfigError:
        shown = "" if got is None else f", got {got!r}"
        return ConfigError(f"{self.path}: key '{self.prefix}{key}': expected {expected}{shown}.")

    def raw(self, key: str) -> Any:
        if key not in self.data:
            raise ConfigError(f"{self.path}: missing key '{self.prefix}{key}'.")
        return self.data[key]

    def section(self, key: str) -> ConfigReader:
        value = self.raw(key)
        if not isinstance(value, Mapping):
            raise self.error(key, "a mapping", value)
        return ConfigReader(self.path, value, f"{self.prefix}{key}.")

    def number(self, key: str, positive: bool = False) -> float:
        value = self.raw(key)
        if isinstance(value, bool) or not isinstance(value, int | float) or not np.isfinite(value):
            raise self.error(key, "a finite number", value)
        if positive and value <= 0:
            raise self.error(key, "a positive number", value)
        return float(value)

    def string(self, key: str) -> str:
        value = self.raw(key)
        if not isinstance(value, str) or not value:
            raise self.error(key, "a non-empty string", value)
        return value

    def array(self, key: str, shape: tuple[int, ...]) -> np.ndarray:
        value = self.raw(key)
        try:
            arr = np.asarray(value, dtype=float)
        except (TypeError, ValueError):
            raise self.error(key, f"numbers in an array of shape {shape}", value) from None
        if arr.shape != shape:
            raise self.error(key, f"an array of shape {shape}", f"shape {arr.shape}")
        if not np.all(np.isfinite(arr)):
            raise self.error(key, "finite numbers", value)
        return arr

    def string_list(self, key: str, length: int) -> tuple[str, ...]:
        value = self.raw(key)
        if (
            not isinstance(value, Sequence)
            or isinstance(value, str)
            or len(value) != length
            or not all(isinstance(v, str) and v for v in value)
        ):
            raise self.error(key, f"a list of {length} names", value)
        return tuple(value)

    def keys_exactly(self, names: Sequence[str]) -> None:
        """Fail on keys that are missing or unknown (catches typos such as 'sholder')."""
        missing = [n for n in names if n not in self.data]
        unknown = [k for k in self.data if k not in names]
        if missing or unknown:
            what = []
            if missing:
                what.append(f"missing {missing}")
            if unknown:
                what.append(f"unknown {unknown}")
            where = self.prefix.rstrip(".") or "top level"
            raise ConfigError(f"{self.path}: '{where}': {'; '.join(what)}; expected exactly {list(names)}.")
