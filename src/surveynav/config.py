"""TOML -> validated values, with errors that name the file, the key and the value.

:class:`TomlSection` is the one mechanism every TOML file of surveynav is read through (the daemon
config, a data set's ``dataset.toml``, a simulator scenario). Each typed getter records the key it
read; :meth:`TomlSection.finish` then rejects any key that nobody asked for, so that a misspelled
option stops start-up instead of being silently ignored.
"""

from __future__ import annotations

import math
import tomllib
from pathlib import Path
from typing import Any

from .errors import MISSING, ConfigError

_MISSING = object()


def load_toml(path: str | Path) -> "TomlSection":
    """Read a TOML file and return its root section; a missing or malformed file is a ConfigError."""
    path = Path(path)
    try:
        raw = path.read_bytes()
    except FileNotFoundError:
        raise ConfigError(str(path), "<file>", str(path), "file not found") from None
    except IsADirectoryError:
        raise ConfigError(str(path), "<file>", str(path), "is a folder, not a TOML file") from None
    except OSError as exc:
        raise ConfigError(str(path), "<file>", str(path),
                          f"cannot read: {exc.strerror or exc}") from None
    try:  # a byte-order mark (an editor on Windows) is taken off, not reported as bad TOML
        text = raw.decode("utf-8").removeprefix("\ufeff")
    except UnicodeDecodeError as exc:
        line = raw[:exc.start].count(b"\n") + 1
        raise ConfigError(str(path), "<file>", str(path),
                          f"not UTF-8 (byte 0x{raw[exc.start]:02x} on line {line}): TOML files "
                          f"are UTF-8; save it as UTF-8") from None
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(str(path), "<file>", str(path), f"not valid TOML: {exc}") from None
    return TomlSection(str(path), "", data)


class TomlSection:
    """A table of a TOML file, read through typed getters that validate and record each key."""

    def __init__(self, file: str, prefix: str, data: dict[str, Any]) -> None:
        self.file = file
        self.prefix = prefix
        self.data = data
        self._used: set[str] = set()

    # -- helpers ---------------------------------------------------------------------------
    def _name(self, key: str) -> str:
        return f"{self.prefix}.{key}" if self.prefix else key

    def error(self, key: str, value: object, reason: str) -> ConfigError:
        return ConfigError(self.file, self._name(key), value, reason)

    def _get(self, key: str, default: Any) -> Any:
        self._used.add(key)
        if key in self.data:
            return self.data[key]
        if default is _MISSING:
            raise self.error(key, MISSING, "required key is missing")
        return default

    def has(self, key: str) -> bool:
        return key in self.data

    # -- typed getters ---------------------------------------------------------------------
    def section(self, key: str, required: bool = False) -> "TomlSection":
        value = self._get(key, _MISSING if required else {})
        if not isinstance(value, dict):
            raise self.error(key, value, "expected a table")
        return TomlSection(self.file, self._name(key), value)

    def float(self, key: str, default: Any = _MISSING, *, min: float | None = None,
              max: float | None = None, positive: bool = False) -> float:
        value = self._get(key, default)
        if value is None and default is None:
            return None  # type: ignore[return-value]
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise self.error(key, value, "expected a number")
        value = float(value)
        if not math.isfinite(value):
            raise self.error(key, value, "must be finite")
        if positive and value <= 0.0:
            raise self.error(key, value, "must be > 0")
        if min is not None and value < min:
            raise self.error(key, value, f"must be >= {min}")
        if max is not None and value > max:
            raise self.error(key, value, f"must be <= {max}")
        return value

    def int(self, key: str, default: Any = _MISSING, *, min: int | None = None,
            max: int | None = None) -> int:
        value = self._get(key, default)
        if value is None and default is None:
            return None  # type: ignore[return-value]
        if isinstance(value, bool) or not isinstance(value, int):
            raise self.error(key, value, "expected an integer")
        if min is not None and value < min:
            raise self.error(key, value, f"must be >= {min}")
        if max is not None and value > max:
            raise self.error(key, value, f"must be <= {max}")
        return value

    def bool(self, key: str, default: Any = _MISSING) -> bool:
        value = self._get(key, default)
        if not isinstance(value, bool):
            raise self.error(key, value, "expected true or false")
        return value

    def str(self, key: str, default: Any = _MISSING, *, choices: tuple[str, ...] | None = None) -> str:
        value = self._get(key, default)
        if value is None and default is None:
            return None  # type: ignore[return-value]
        if not isinstance(value, str):
            raise self.error(key, value, "expected a string")
        if choices is not None and value not in choices:
            raise self.error(key, value, f"must be one of {', '.join(choices)}")
        return value

    def vec3(self, key: str, default: Any = _MISSING) -> tuple[float, float, float]:
        value = self._get(key, default)
        if (not isinstance(value, (list, tuple)) or len(value) != 3
                or any(isinstance(v, bool) or not isinstance(v, (int, float)) for v in value)):
            raise self.error(key, value, "expected a list of 3 numbers")
        return (float(value[0]), float(value[1]), float(value[2]))

    def list(self, key: str, default: Any = _MISSING) -> list[Any]:
        value = self._get(key, default)
        if not isinstance(value, list):
            raise self.error(key, value, "expected a list")
        return value

    def finish(self) -> None:
        """Raise for the first key present in the file that no getter asked for."""
        for key in self.data:
            if key not in self._used:
                raise self.error(key, self.data[key], "unknown key")
