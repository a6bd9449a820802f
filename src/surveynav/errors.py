"""One exception tree for surveynav.

The core raises; the boundary (``cli.py``, the daemon's supervisor) decides what to do. Nothing
below ``cli.py`` exits the process.
"""

from __future__ import annotations


class SurveynavError(Exception):
    """Base of every error surveynav raises on purpose."""


class ConfigError(SurveynavError):
    """A configuration or data-set description is invalid.

    The message always names the file, the key and the offending value, so that a crew can fix
    it without reading code.
    """

    def __init__(self, file: str, key: str, value: object, reason: str) -> None:
        self.file = str(file)
        self.key = key
        self.value = value
        self.reason = reason
        if key == FILE_KEY:  # the file as a whole (missing, not TOML...): no key to name
            super().__init__(f"{self.file}: {reason}")
        elif value is MISSING:  # no value to show
            super().__init__(f"{self.file}: key '{key}': {reason}")
        else:
            super().__init__(f"{self.file}: key '{key}' = {value!r}: {reason}")


#: The ``key`` of a ConfigError about a file as a whole (it cannot be read or parsed)
FILE_KEY = "<file>"
#: The ``value`` of a ConfigError about a key that is not there
MISSING = type("Missing", (), {"__repr__": lambda self: "(missing)"})()


class DatasetError(SurveynavError):
    """A data set folder or log is missing a file or holds unreadable content."""


class FrameError(SurveynavError):
    """A protocol frame could not be decoded (bad checksum, truncated, unknown layout)."""


class DriverError(SurveynavError):
    """A device could not be opened, read or written."""


class SyncError(SurveynavError):
    """Time synchronization failed (no lock, inconsistent PPS labelling)."""


class FilterError(SurveynavError):
    """The navigation filter was given inputs it cannot use (e.g. out of time order)."""
