"""Small file helpers: TOML reading with one-line errors, atomic writes (nothing
half-written if a job is killed)."""

from __future__ import annotations

import os
import tomllib
from pathlib import Path

from .errors import SceneError


def read_toml(path) -> dict:
    """Parse a TOML file; SceneError "file: -: cannot read / not valid TOML" otherwise."""
    file = str(path)
    try:
        return tomllib.loads(Path(path).read_text())
    except OSError as e:
        raise SceneError(file, "-", f"cannot read: {e.strerror or e}") from None
    except tomllib.TOMLDecodeError as e:
        raise SceneError(file, "-", f"not valid TOML: {e}") from None


def atomic_write_text(path, text: str) -> Path:
    """Write text to path via a temporary file and rename (atomic on POSIX)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    tmp.write_text(text)
    os.replace(tmp, path)
    return path
