"""Small file helpers: reading text, TOML and JSON with one-line errors that name the
file and the problem, and atomic writes (nothing half-written if a job is killed)."""

from __future__ import annotations

import json
import os
import tomllib
from pathlib import Path

from .errors import SceneError, WarpquadError


def read_text(path) -> str:
    """A text file's contents; SceneError "file: -: <problem>" when it is missing, not a
    file, unreadable, not text, or empty."""
    file = str(path)
    p = Path(path)
    try:
        if p.is_dir():
            raise SceneError(file, "-", "is a folder, not a file")
        data = p.read_bytes()
    except OSError as e:
        raise SceneError(file, "-", f"cannot read: {e.strerror or e}") from None
    if not data.strip():
        raise SceneError(file, "-", "empty file")
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as e:
        raise SceneError(file, "-", f"not a text file (byte {e.start} is not UTF-8)") from None


def read_toml(path) -> dict:
    """Parse a TOML file; SceneError "file: -: cannot read / empty / not valid TOML" otherwise."""
    text = read_text(path)
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as e:
        raise SceneError(str(path), "-", f"not valid TOML: {str(e).splitlines()[0]}") from None


def read_json(path, what: str = "JSON file") -> dict:
    """Parse a JSON object from a file; SceneError naming the file otherwise (missing,
    empty, truncated, not JSON, not an object)."""
    text = read_text(path)
    try:
        data = json.loads(text)
    except json.JSONDecodeError as e:
        raise SceneError(
            str(path), "-", f"not a valid {what} (truncated or corrupt: {e.msg} at line {e.lineno})"
        ) from None
    if not isinstance(data, dict):
        raise SceneError(str(path), "-", f"not a {what} (expected a JSON object, got {type(data).__name__})")
    return data


def number(file, key, value, *, positive: bool = False, nonnegative: bool = False) -> float:
    """A finite float from a parsed file's value; SceneError naming file and key otherwise."""
    import math

    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise SceneError(file, key, f"must be a number, got {value!r}")
    v = float(value)
    if not math.isfinite(v):
        raise SceneError(file, key, f"must be finite, got {value!r}")
    if positive and v <= 0:
        raise SceneError(file, key, f"must be > 0, got {value!r}")
    if nonnegative and v < 0:
        raise SceneError(file, key, f"must be >= 0, got {value!r}")
    return v


def table(file, key, value) -> dict:
    """value if it is a TOML table; SceneError naming file and key otherwise."""
    if not isinstance(value, dict):
        raise SceneError(file, key, f"must be a table, got {value!r}")
    return value


def atomic_write_text(path, text: str) -> Path:
    """Write text to path via a temporary file and rename (atomic on POSIX)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    tmp.write_text(text)
    os.replace(tmp, path)
    return path


def check_writable(path, option: str = "output") -> Path:
    """path, if a file or folder could be made there: WarpquadError naming the option and
    the path when one of its existing parents is a file (so a run fails before its work,
    not at the end with half its outputs written)."""
    path = Path(path)
    for parent in path.absolute().parents:
        if parent.exists():
            if not parent.is_dir():
                raise WarpquadError(f"{option} {path}: cannot write there, {parent} is a file")
            break
    return path
