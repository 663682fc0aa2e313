"""Type stubs of the compiled engine (Rust, rapier). Use the public API in ``chairprep`` instead."""

import numpy as np
import numpy.typing as npt

__version__: str
build_profile: str

def decompose(
    vertices: npt.NDArray[np.float64],
    faces: npt.NDArray[np.int64],
    *,
    resolution: int = 64,
    concavity: float = 0.01,
    max_hulls: int = 64,
) -> list[tuple[npt.NDArray[np.float64], npt.NDArray[np.int64]]]: ...
def imagine_stable_poses(
    pieces: list[tuple[npt.NDArray[np.float64], npt.NDArray[np.int64]]],
    mass: float,
    center_of_mass: npt.NDArray[np.float64],
    inertia: npt.NDArray[np.float64],
    *,
    n_pitch: int = 15,
    n_roll: int = 15,
    seed: int = 0,
    dt: float = ...,
    substeps: int = 4,
    friction: float = 0.8,
    restitution: float = 0.0,
    drop_clearance: float = 0.02,
    perturbation: float = 0.05,
    perturbation_time: float = 0.3,
    angular_damping: float = 0.0,
    settle_speed: float = 0.05,
    settle_displacement: float = 0.002,
    settle_window: float = 0.25,
    max_time: float = 10.0,
    max_angle: float = 0.05,
    max_height: float = 0.01,
    threads: int = 0,
) -> dict[str, np.ndarray]: ...
def perceptible_difference(r1: npt.NDArray[np.float64], r2: npt.NDArray[np.float64]) -> float: ...
def zyx_angles(r: npt.NDArray[np.float64]) -> tuple[float, float, float]: ...
def simulate_body(
    primitives: list[tuple[str, list[float], npt.NDArray[np.float64], npt.NDArray[np.float64]]],
    mass: float,
    start_rotation: npt.NDArray[np.float64],
    start_position: npt.NDArray[np.float64],
    pieces: list[tuple[npt.NDArray[np.float64], npt.NDArray[np.int64]]],
    object_rotation: npt.NDArray[np.float64],
    object_position: npt.NDArray[np.float64],
    *,
    center_of_mass: npt.NDArray[np.float64] | None = None,
    inertia: npt.NDArray[np.float64] | None = None,
    duration: float = 3.0,
    dt: float = ...,
    substeps: int = 4,
    sample_every: int = 6,
    friction: float = 0.8,
    restitution: float = 0.0,
    linear_damping: float = 0.0,
    angular_damping: float = 0.0,
    contact_distance: float = 0.005,
) -> dict[str, object]:
    """One rigid compound body of primitives dropped onto a fixed object of convex pieces (empty:
    the bare ground z = 0). Primitives ``(kind, dims, R (3,3), t (3,))`` in the body frame:
    ``"ball"`` (radius,), ``"capsule"`` (half_length, radius) along local z, ``"cuboid"`` (hx, hy, hz).
    Returns ``steps``, ``times`` (n,), ``positions`` (n,3), ``rotations`` (n,3,3), ``final_rotation``,
    ``final_position``, ``linear_velocity``, ``angular_velocity``, ``linear_speed``, ``angular_speed``,
    ``mass``, ``center_of_mass``, ``inertia``, per primitive ``object_contacts`` / ``ground_contacts``
    (counts), and every contact point flattened: ``contact_primitive``, ``contact_with`` (0 object,
    1 ground), ``contact_position`` (c,3, on the chair's or the ground's surface), ``contact_normal`` (c,3, out of the other surface into
    the body), ``contact_distance``."""
    ...
