"""Argument checks shared by the commands, made before any work starts.

Output paths: a run of minutes must not end in a traceback because ``--out`` names a file where a
folder is needed, a folder where a file is, or a place the user cannot write. Numbers: a duration
or an interval must be finite and not negative. Used as argparse ``type=`` (the error then names
the flag, exit 2) and, for paths, directly on the default paths a command derives from its input.
"""

from __future__ import annotations

import argparse
import math
import os
from pathlib import Path

from ..errors import SurveynavError


class OutputPathError(SurveynavError):
    """An output file or folder cannot be written where it was asked for."""


def _nearest_existing(path: Path) -> Path:
    p = path
    while not p.exists():
        if p.parent == p:
            break
        p = p.parent
    return p


def _check_ancestor(path: Path, folder: Path) -> None:
    """``folder`` will hold ``path`` (created as needed): its nearest existing part must be a
    folder we can write in."""
    base = _nearest_existing(folder)
    if not base.is_dir():
        raise OutputPathError(f"{path}: {base} is a file, not a folder")
    if not os.access(base, os.W_OK | os.X_OK):
        raise OutputPathError(f"{path}: cannot write in {base} (permission denied)")


def check_output_file(path: str | Path) -> Path:
    """A file to be written (replaced if it exists; its folders created)."""
    p = Path(path)
    if p.is_dir():
        raise OutputPathError(f"{p}: is a folder, a file name is needed")
    if p.exists() and not os.access(p, os.W_OK):
        raise OutputPathError(f"{p}: cannot replace it (permission denied)")
    _check_ancestor(p, p.parent)
    return p


def check_output_dir(path: str | Path) -> Path:
    """A folder to be written into (created with its parents if needed)."""
    p = Path(path)
    if p.exists() and not p.is_dir():
        raise OutputPathError(f"{p}: is a file, a folder is needed")
    _check_ancestor(p, p)
    return p


def _as_type(check):
    def convert(value: str) -> str:
        try:
            check(value)
        except OutputPathError as exc:
            raise argparse.ArgumentTypeError(str(exc)) from None
        return value
    convert.__name__ = check.__name__.removeprefix("check_")  # argparse names it in errors
    return convert


output_file = _as_type(check_output_file)
output_dir = _as_type(check_output_dir)


def _number(value: str, *, positive: bool) -> float:
    try:
        x = float(value)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{value!r} is not a number") from None
    if not math.isfinite(x) or x < 0.0 or (positive and x == 0.0):
        raise argparse.ArgumentTypeError(
            f"{value!r}: must be a finite number {'above' if positive else 'at or above'} 0")
    return x


def positive_seconds(value: str) -> float:
    """A duration in s, > 0."""
    return _number(value, positive=True)


def non_negative_seconds(value: str) -> float:
    """An interval in s, >= 0 (0: the command's "all" or "off")."""
    return _number(value, positive=False)


def non_negative_int(value: str) -> int:
    try:
        n = int(value)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{value!r} is not a whole number") from None
    if n < 0:
        raise argparse.ArgumentTypeError(f"{value!r}: must be 0 or more")
    return n


def lever_arm(value: str) -> tuple[float, float, float]:
    """``X,Y,Z`` in m, body frame: three finite numbers, each within 100 m."""
    from ..outputs.reference_point import check_lever_arm

    parts = value.split(",")
    try:
        if len(parts) != 3:
            raise ValueError
        arm = (float(parts[0]), float(parts[1]), float(parts[2]))
    except ValueError:
        raise argparse.ArgumentTypeError(f"{value!r}: expected X,Y,Z in m, e.g. 1.2,0,-1.5") from None
    problem = check_lever_arm(arm)
    if problem:
        raise argparse.ArgumentTypeError(f"{value!r}: {problem}")
    return arm
