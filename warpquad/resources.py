"""Where the bundled files live: the dog, gaits, references and courses (scenes/) and the
shipped motion clips (data/mocap/).

In the repository they are the top-level scenes/ and data/ folders; pyproject.toml maps
them into the package as warpquad.scenes and warpquad.data, so a wheel (or an editable
install) carries them and they are found from any working directory. A user's own files
are passed by path instead (--dog, --params, --clip, ...).
"""

from __future__ import annotations

import importlib.util
from functools import cache
from pathlib import Path

_REPO = Path(__file__).resolve().parents[1]


@cache
def _package_dir(package: str, repo_folder: str) -> Path:
    try:
        spec = importlib.util.find_spec(package)
    except ModuleNotFoundError:
        spec = None
    if spec is not None and spec.submodule_search_locations:
        for loc in spec.submodule_search_locations:
            p = Path(loc)
            if p.is_dir():
                return p
    return _REPO / repo_folder  # a source checkout that is not installed


def scenes_dir() -> Path:
    """The bundled scenes folder: dog.toml, gaits/, gaits/optimized/, reference/, courses/."""
    return _package_dir("warpquad.scenes", "scenes")


def data_dir() -> Path:
    """The bundled data folder: mocap/ (the shipped clips, CC BY-NC 4.0)."""
    return _package_dir("warpquad.data", "data")


def shown_path(path) -> str:
    """How results and reports name a file: a bundled one by its place in the repository
    layout ("scenes/gaits/trot.toml", "data/mocap/dog_walk03_joint_pos.txt"), the same
    wherever the package or the checkout lives, so committed results do not carry this
    machine's paths; any other file as given."""
    p = Path(path).resolve()
    for folder, name in ((scenes_dir(), "scenes"), (data_dir(), "data")):
        try:
            return (Path(name) / p.relative_to(folder.resolve())).as_posix()
        except ValueError:
            continue
    return str(path)
