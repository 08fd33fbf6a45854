"""warpquad: the quadruped of Coros et al. 2011 ("Locomotion Skills for Simulated
Quadrupeds"), simulated in batches of hundreds of worlds with NVIDIA Warp.

Public API:
    load_dog(path=None) -> Morphology        the 30-link dog from scenes/dog.toml
    export_mjcf(dog) -> str                  the same model as MJCF, for MuJoCo
    Simulator(dog, worlds=N, dt=1e-3, device="cpu")
    rollout(dog, gait, seconds, params=None, worlds=1, ...) -> Trajectory
    load_gait(name) -> Gait (target speed, ParamSpace)
"""

from .control.gait import GAITS, Gait, load_gait
from .control.params import ParamSpace
from .errors import SceneError, ShapeError, WarpquadError
from .morphology import Morphology, export_mjcf, load_dog
from .rollout import Rollout, rollout
from .sim.simulator import Simulator
from .trajectory import Trajectory

__version__ = "0.1.0"

__all__ = [
    "GAITS",
    "Gait",
    "Morphology",
    "ParamSpace",
    "Rollout",
    "SceneError",
    "ShapeError",
    "Simulator",
    "Trajectory",
    "WarpquadError",
    "export_mjcf",
    "load_dog",
    "load_gait",
    "rollout",
]
