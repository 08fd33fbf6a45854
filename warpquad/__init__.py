"""warpquad: the quadruped of Coros et al. 2011 ("Locomotion Skills for Simulated
Quadrupeds"), simulated in batches of hundreds of worlds with NVIDIA Warp.

Public API:
    load_dog(path=None) -> Morphology        the 30-link dog from scenes/dog.toml
    export_mjcf(dog) -> str                  the same model as MJCF, for MuJoCo
    Simulator(dog, worlds=N, dt=1e-3, device="cpu")
"""

from .errors import SceneError, ShapeError, WarpquadError
from .morphology import Morphology, export_mjcf, load_dog
from .sim.simulator import Simulator

__version__ = "0.1.0"

__all__ = [
    "Morphology",
    "SceneError",
    "ShapeError",
    "Simulator",
    "WarpquadError",
    "export_mjcf",
    "load_dog",
]
