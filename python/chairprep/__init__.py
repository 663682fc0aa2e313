"""chairprep: robot imagination of sitting affordance.

A robot meets an object it has never seen, imagines in physics simulation how it can rest on a
table and how a person could sit on it, decides whether it is a chair, and prepares it upright.

Units are SI (metres, kilograms, seconds, radians); world z is up and the table is z = 0. Poses
map the frame of the mesh as the user gave it to the world.
"""

from __future__ import annotations

from . import _engine
from .errors import ChairprepError, InputError, MeshError, SimulationError
from .imagination import StablePose, StablePoseResult, imagine_stable_poses
from .mesh import MassProperties, Mesh, load_mesh, mass_properties
from .poses import equivalent, functional_pose_correct, perceptible_difference, rzyx, yaw_free, zyx_angles
from .sitting import Imagination, SittingPose, imagine

from . import baselines, datasets, evaluation, objects  # noqa: E402  (they build on the above)
from .evaluation import evaluate  # noqa: E402

__version__ = _engine.__version__

__all__ = [
    "__version__",
    "ChairprepError",
    "InputError",
    "MeshError",
    "SimulationError",
    "Mesh",
    "MassProperties",
    "load_mesh",
    "mass_properties",
    "StablePose",
    "StablePoseResult",
    "imagine_stable_poses",
    "imagine",
    "Imagination",
    "SittingPose",
    "perceptible_difference",
    "equivalent",
    "functional_pose_correct",
    "rzyx",
    "zyx_angles",
    "yaw_free",
    "evaluate",
    "baselines",
    "datasets",
    "evaluation",
    "objects",
]
