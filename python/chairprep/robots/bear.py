"""The teddy bear of the digital twin, and the physics judge of its seating.

At the end of the task a humanoid puts a teddy bear on the chair the robot has turned upright.
The paper's annotators judged that seating by eye: the bear stays on the seat, its back is
supported by the chair's back, and it does not fall within a few seconds. This module makes the
same judgement in physics:

- :class:`TeddyBear` -- a bear in a sitting configuration built from primitives (balls and
  capsules), with its size rule for child-size chairs (:meth:`TeddyBear.for_seat`);
- :func:`bear_release_pose` -- where the humanoid lets go of it, from the imagined sitting
  position and direction;
- :func:`simulate_seating` -- the bear released there onto the chair (its convex pieces, the
  collision model of imagination) standing on the ground z = 0, simulated for a few seconds in
  the Rust engine (:func:`chairprep._engine.simulate_body`);
- :func:`judge_seating` -- seated or not, with the reasons.

**The bear is one rigid body.** A real plush bear is soft and its limbs flop; its sitting pose,
though, is what a child (or a humanoid) sets it in, and what decides whether it stays on a seat is
where its mass sits relative to its contacts with the seat and the back. So the bear is one rigid
compound of its parts in that sitting pose (no joints), with zero restitution and some angular
damping standing in for the plush's dead, non-bouncing contacts (:data:`DEFAULT_SIMULATION`).
The mass is spread at a uniform density over the parts; where parts overlap (the head sinks into
the body) the overlap counts twice, a few per cent of the volume, within the uncertainty of the
stuffing.

Frames: world z up, metres, radians. The *bear frame* has its origin at the bottom centre of its
bounding box, which is the plane of its seat (the lowest points of its buttocks and legs are at
z = 0); x is the way it faces (its legs point +x), z is up. Its bounding box spans
``x ∈ [-depth/2, depth/2]``, ``y ∈ [-width/2, width/2]``, ``z ∈ [0, height]``
(:attr:`TeddyBear.size`); the buttocks, under the body's axis, are at
``x = TeddyBear.seat_point[0]``, a few centimetres behind the origin because the legs stretch
forward.
"""

from __future__ import annotations

import os
import time
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import trimesh

from .. import _engine
from ..collision import DecompositionMethod, convex_pieces
from ..errors import InputError
from ..mesh import Mesh, load_mesh
from ..perception.camera import _rigid  # the package's one check of rigid transforms

__all__ = [
    "BearPart",
    "TeddyBear",
    "PartContacts",
    "SeatingOutcome",
    "SeatingJudgement",
    "JUDGE_THRESHOLDS",
    "DEFAULT_SIMULATION",
    "simulate_seating",
    "judge_seating",
    "bear_release_pose",
]

#: Height (m) and mass (kg) of the reference bear; other heights scale lengths linearly and the
#: mass with height³ (same stuffing density).
REFERENCE_HEIGHT = 0.25
REFERENCE_MASS = 0.35

# The parts of the reference bear (height 0.25 m) before centring the bounding box, in a frame
# with x forward, z up and z = 0 at the seat: (name, kind, dims, a, b) where a ball is centred
# at a, and a capsule runs between cap centres a and b. Body: a vertical capsule from the seat to
# the neck (its lowest point, the buttocks, on z = 0); head with a snout and two ears; legs
# stretched forward, lying on the seat (their undersides on z = 0); arms hanging forward along
# the body.
_REFERENCE_PARTS: tuple[tuple[str, str, float, tuple[float, float, float], tuple[float, float, float] | None], ...] = (
    ("body", "capsule", 0.056, (0.0, 0.0, 0.056), (0.0, 0.0, 0.114)),
    ("head", "ball", 0.050, (0.005, 0.0, 0.200), None),
    ("snout", "ball", 0.020, (0.048, 0.0, 0.190), None),
    ("left_ear", "ball", 0.017, (0.0, 0.037, 0.228), None),
    ("right_ear", "ball", 0.017, (0.0, -0.037, 0.228), None),
    ("left_leg", "capsule", 0.026, (0.015, 0.030, 0.026), (0.110, 0.034, 0.026)),
    ("right_leg", "capsule", 0.026, (0.015, -0.030, 0.026), (0.110, -0.034, 0.026)),
    ("left_arm", "capsule", 0.020, (0.0, 0.054, 0.135), (0.035, 0.066, 0.080)),
    ("right_arm", "capsule", 0.020, (0.0, -0.054, 0.135), (0.035, -0.066, 0.080)),
)

#: Parts the bear sits on (their contacts with a seat carry it).
SEAT_PARTS = ("body", "left_leg", "right_leg")

#: Simulation defaults of :func:`simulate_seating`. Friction 0.8 (plush on wood or plastic; the
#: stable-pose default), restitution 0 and angular damping 1 /s (a plush toy does not bounce or
#: rock), 3 s at 60 Hz with 4 solver iterations like every drop of the engine, contact points
#: within 5 mm, and the release jitter of the hand (seeded): up to 1 mm horizontally and 1° of
#: rotation about a random axis.
DEFAULT_SIMULATION: Mapping[str, float] = {
    "friction": 0.8,
    "restitution": 0.0,
    "linear_damping": 0.0,
    "angular_damping": 1.0,
    "dt": 1.0 / 60.0,
    "substeps": 4,
    "sample_every": 3,
    "contact_distance": 0.005,
    "jitter_position": 0.001,
    "jitter_angle": np.radians(1.0),
}

#: Thresholds of :func:`judge_seating` (metres, degrees, m/s, rad/s); see its docstring.
JUDGE_THRESHOLDS: Mapping[str, float] = {
    "min_height_fraction": 0.5,
    "min_seat_height": 0.05,
    "max_seat_gap": 0.03,
    "support_normal_z": 0.7,
    "back_normal_x": 0.5,
    "back_min_height_fraction": 0.25,
    "max_back_gap": 0.03,
    "max_facing_deg": 60.0,
    "max_tilt_deg": 35.0,
    "max_move": 0.05,
    "max_turn_deg": 30.0,
    "rest_window": 0.5,
    "max_rest_move": 0.005,
    "max_rest_turn_deg": 3.0,
    "max_linear_speed": 0.05,
    "max_angular_speed": 0.5,
}


# --------------------------------------------------------------------------------------------
# Small helpers
# --------------------------------------------------------------------------------------------


def _number(name: str, value: Any, lo: float, hi: float) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise InputError(f"{name} must be a number, got {type(value).__name__}")
    value = float(value)
    if not (np.isfinite(value) and lo <= value <= hi):
        raise InputError(f"{name} must be in [{lo:g}, {hi:g}], got {value!r}")
    return value


def _pose(R: np.ndarray, p: np.ndarray) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3] = R
    T[:3, 3] = p
    return T


def _rot_z(a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def _axis_angle(axis: np.ndarray, angle: float) -> np.ndarray:
    axis = np.asarray(axis, np.float64)
    axis = axis / np.linalg.norm(axis)
    K = np.array([[0.0, -axis[2], axis[1]], [axis[2], 0.0, -axis[0]], [-axis[1], axis[0], 0.0]])
    return np.eye(3) + np.sin(angle) * K + (1.0 - np.cos(angle)) * K @ K


def _z_onto(d: np.ndarray) -> np.ndarray:
    """A rotation taking local z onto the unit vector ``d``."""
    z = np.array([0.0, 0.0, 1.0])
    d = np.asarray(d, np.float64) / np.linalg.norm(d)
    c = float(z @ d)
    axis = np.cross(z, d)
    s = float(np.linalg.norm(axis))
    if s < 1e-12:
        return np.eye(3) if c > 0 else np.diag([1.0, -1.0, -1.0])
    return _axis_angle(axis, np.arctan2(s, c))


def _angle_between(Ra: np.ndarray, Rb: np.ndarray) -> float:
    """Rotation angle of ``Rb Raᵀ``, radians."""
    c = (np.trace(Rb @ Ra.T) - 1.0) / 2.0
    return float(np.arccos(np.clip(c, -1.0, 1.0)))


def _ray_hits(vertices: np.ndarray, faces: np.ndarray, origin, direction) -> tuple[np.ndarray, np.ndarray]:
    """Every crossing of the ray ``origin + t·direction`` (t > 0) with the triangles:
    ``(t, unit face normals)`` sorted by t (Möller–Trumbore, vectorised; both sides count)."""
    o = np.asarray(origin, np.float64)
    d = np.asarray(direction, np.float64)
    d = d / np.linalg.norm(d)
    a = vertices[faces[:, 0]]
    e1 = vertices[faces[:, 1]] - a
    e2 = vertices[faces[:, 2]] - a
    pv = np.cross(d, e2)
    det = np.einsum("ij,ij->i", e1, pv)
    ok = np.abs(det) > 1e-15
    inv = np.zeros_like(det)
    inv[ok] = 1.0 / det[ok]
    tv = o - a
    u = np.einsum("ij,ij->i", tv, pv) * inv
    qv = np.cross(tv, e1)
    v = (qv @ d) * inv
    t = np.einsum("ij,ij->i", e2, qv) * inv
    hit = ok & (u >= -1e-9) & (v >= -1e-9) & (u + v <= 1 + 1e-9) & (t > 1e-9)
    idx = np.nonzero(hit)[0]
    order = np.argsort(t[idx], kind="stable")
    idx = idx[order]
    n = np.cross(e1[idx], e2[idx])
    n /= np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-300)
    return t[idx], n


def _world_arrays(mesh: Any, what: str) -> tuple[np.ndarray, np.ndarray]:
    """Vertices and faces of a mesh-like object (trimesh.Trimesh, chairprep Mesh in its file frame
    or a (vertices, faces) pair)."""
    if isinstance(mesh, Mesh):
        T = mesh.T_file_from_canonical
        return mesh.vertices @ T[:3, :3].T + T[:3, 3], np.asarray(mesh.faces, np.int64)
    if isinstance(mesh, trimesh.Trimesh):
        return np.asarray(mesh.vertices, np.float64), np.asarray(mesh.faces, np.int64)
    if isinstance(mesh, (tuple, list)) and len(mesh) == 2:
        v = np.asarray(mesh[0], np.float64)
        f = np.asarray(mesh[1])
        if v.ndim != 2 or v.shape[1] != 3 or f.ndim != 2 or f.shape[1] != 3 or not np.isfinite(v).all():
            raise InputError(f"{what} must be (vertices (n, 3), faces (m, 3)) with finite vertices")
        if len(f) and (f.min() < 0 or f.max() >= len(v)):
            raise InputError(f"{what} faces index past the vertices")
        return v, f.astype(np.int64)
    raise InputError(f"{what} must be a trimesh.Trimesh, a chairprep Mesh or (vertices, faces), "
                     f"got {type(mesh).__name__}")


def _chair_world(chair_mesh: Any, T_world_chair: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    v, f = _world_arrays(chair_mesh, "chair_mesh")
    if len(f) == 0:
        raise InputError("chair_mesh has no triangles")
    return v @ T_world_chair[:3, :3].T + T_world_chair[:3, 3], f


# --------------------------------------------------------------------------------------------
# The bear
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class BearPart:
    """One primitive of the bear.

    Attributes
    ----------
    name : str
        ``"body"``, ``"head"``, ``"snout"``, ``"left_ear"``, ``"right_ear"``, ``"left_leg"``,
        ``"right_leg"``, ``"left_arm"``, ``"right_arm"``.
    kind : str
        ``"ball"`` or ``"capsule"`` (the engine also takes ``"cuboid"``).
    dims : tuple of float
        Ball ``(radius,)``; capsule ``(half_length, radius)``, the segment between its cap
        centres along the part's local z; cuboid ``(hx, hy, hz)`` half extents. Metres.
    pose : (4, 4) float64
        Part frame → bear frame. Read-only.
    """

    name: str
    kind: str
    dims: tuple[float, ...]
    pose: np.ndarray

    def __post_init__(self) -> None:
        p = np.array(self.pose, dtype=np.float64)
        p.setflags(write=False)
        object.__setattr__(self, "pose", p)
        object.__setattr__(self, "dims", tuple(float(x) for x in self.dims))

    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """Axis-aligned bounds (min, max) of the part in the bear frame."""
        c = self.pose[:3, 3]
        if self.kind == "ball":
            r = self.dims[0]
            return c - r, c + r
        if self.kind == "capsule":
            h, r = self.dims
            axis = self.pose[:3, 2] * h
            ends = np.array([c - axis, c + axis])
            return ends.min(axis=0) - r, ends.max(axis=0) + r
        half = np.abs(self.pose[:3, :3]) @ np.asarray(self.dims)
        return c - half, c + half

    def to_trimesh(self) -> trimesh.Trimesh:
        """A closed mesh of the part in the bear frame."""
        if self.kind == "ball":
            m = trimesh.creation.icosphere(subdivisions=2, radius=self.dims[0])
        elif self.kind == "capsule":
            m = trimesh.creation.capsule(height=2.0 * self.dims[0], radius=self.dims[1], count=[16, 16])
        else:
            m = trimesh.creation.box(extents=2.0 * np.asarray(self.dims))
        m.apply_transform(self.pose)
        return m


@dataclass(frozen=True)
class TeddyBear:
    """A teddy bear sitting with its legs stretched forward, as one rigid body of primitives.

    Parameters
    ----------
    height : float, default 0.25
        Height of the sitting bear (seat to the top of its head), metres, in [0.05, 1].
    mass : float, optional
        Mass, kg; default ``0.35 (height / 0.25)³`` (a 0.25 m plush bear weighs about 350 g).

    Notes
    -----
    Proportions at 0.25 m (all scale with ``height``): body a vertical capsule of radius 5.6 cm
    from the seat to 17 cm; head a 5 cm ball centred at 20 cm with a 2 cm snout in front and two
    1.7 cm ears; legs capsules of radius 2.6 cm lying forward on the seat, 12 cm long to the toes;
    arms capsules of radius 2 cm from the shoulders forward and down along the body. Bounding box
    (depth, width, height) = (0.192, 0.172, 0.25) m; the centre of mass (uniform density) is
    10 cm above the seat and 1.6 cm in front of the body's axis, inside the triangle of the
    buttocks and the two legs, so the bear sits on a flat seat by itself (a real one does).
    """

    height: float = REFERENCE_HEIGHT
    mass: float | None = None

    def __post_init__(self) -> None:
        h = _number("height", self.height, 0.05, 1.0)
        object.__setattr__(self, "height", h)
        if self.mass is None:
            m = REFERENCE_MASS * (h / REFERENCE_HEIGHT) ** 3
        else:
            m = _number("mass", self.mass, 1e-4, 100.0)
        object.__setattr__(self, "mass", float(m))

    @classmethod
    def for_seat(cls, seat_height: float, seat_depth: float | None = None) -> TeddyBear:
        """The bear the humanoid brings to a chair whose seat top is ``seat_height`` above the floor.

        Size rule: child-size chairs have seats 0.22–0.32 m high, and a bear sits on them well
        when it is about as tall as the seat is high, so ``height = seat_height − 0.02`` clipped to
        [0.20, 0.30] m (a 0.2 m bear for a 0.22 m seat, 0.3 m for 0.32 m); if ``seat_depth`` (m,
        front edge to the back) is given, the bear is also made small enough that its depth is at
        most 85 % of it (so the legs do not overhang the front), but never below 0.1 m.
        """
        s = _number("seat_height", seat_height, 0.05, 2.0)
        h = float(np.clip(s - 0.02, 0.20, 0.30))
        if seat_depth is not None:
            d = _number("seat_depth", seat_depth, 0.02, 5.0)
            depth_per_height = cls().size[0] / REFERENCE_HEIGHT
            h = max(min(h, 0.85 * d / depth_per_height), 0.10)
        return cls(height=h)

    @property
    def scale(self) -> float:
        """``height / 0.25``: the factor on every length of the reference bear."""
        return self.height / REFERENCE_HEIGHT

    def _raw_parts(self) -> list[BearPart]:
        s = self.scale
        parts = []
        for name, kind, r, a, b in _REFERENCE_PARTS:
            a = np.asarray(a) * s
            if kind == "ball":
                parts.append(BearPart(name, "ball", (r * s,), _pose(np.eye(3), a)))
            else:
                b = np.asarray(b) * s
                d = b - a
                parts.append(BearPart(name, "capsule", (np.linalg.norm(d) / 2.0, r * s),
                                      _pose(_z_onto(d), (a + b) / 2.0)))
        return parts

    def _shift(self) -> np.ndarray:
        """Translation that centres the raw parts' bounding box in x and y (z already starts at 0)."""
        lo, hi = _bounds(self._raw_parts())
        return np.array([-(lo[0] + hi[0]) / 2.0, -(lo[1] + hi[1]) / 2.0, -lo[2]])

    def primitives(self) -> tuple[BearPart, ...]:
        """The parts in the bear frame (bounding box centred in x and y, seat at z = 0)."""
        shift = self._shift()
        out = []
        for p in self._raw_parts():
            T = np.array(p.pose)
            T[:3, 3] += shift
            out.append(BearPart(p.name, p.kind, p.dims, T))
        return tuple(out)

    def part_names(self) -> tuple[str, ...]:
        """Names of the parts, in the order of :meth:`primitives`."""
        return tuple(p[0] for p in _REFERENCE_PARTS)

    @property
    def size(self) -> tuple[float, float, float]:
        """(depth, width, height) of the bounding box, metres: it spans x ∈ [−depth/2, depth/2],
        y ∈ [−width/2, width/2], z ∈ [0, height] in the bear frame."""
        lo, hi = _bounds(self._raw_parts())
        d = hi - lo
        return float(d[0]), float(d[1]), float(d[2])

    @property
    def seat_point(self) -> np.ndarray:
        """The lowest point of the buttocks (under the body's axis), bear frame, metres."""
        body = self.primitives()[0]
        c = body.pose[:3, 3]
        return np.array([c[0], c[1], 0.0])

    def grips(self) -> tuple[tuple[float, float, float], ...]:
        """Where a humanoid may hold the bear between its palms, preferred first: hand points
        ``(x, ±y, z)``, bear frame, metres (``grips`` of :func:`chairprep.robots.nao.plan_seating`).

        Each hand point is 1.5 cm outside the bear's surface, so that a hand 5 cm thick (NAO's,
        palm to back: a capsule of radius 2.5 cm about the hand point) presses 1 cm into the
        plush: at its sides at 45 % and 55 % of its height (its arms and shoulders, x = 0), and
        at its head. The head is 3-4 cm narrower on each side than the arms and higher: hands
        there pass over armrests that hands at its sides would meet."""
        d, w, h = self.size
        parts = self.primitives()
        out = []
        for frac in (0.45, 0.55):
            out.append((0.0, _half_width(parts, frac * h, 0.0, 0.02 * self.scale) + 0.015, frac * h))
        head = next(p for p in parts if p.name == "head")
        c, r = head.pose[:3, 3], head.dims[0]
        out.append((float(c[0]), float(r + 0.015), float(c[2])))
        return tuple(out)

    def to_trimesh(self) -> trimesh.Trimesh:
        """A closed mesh of the bear in the bear frame, for figures and collision checks: the
        concatenation of the closed part meshes (they overlap; no boolean union is taken, so
        every edge has two faces but the surface passes through the other parts)."""
        return trimesh.util.concatenate([p.to_trimesh() for p in self.primitives()])

    def engine_primitives(self) -> list[tuple[str, list[float], np.ndarray, np.ndarray]]:
        """The parts as :func:`chairprep._engine.simulate_body` takes them."""
        return [(p.kind, list(p.dims), np.ascontiguousarray(p.pose[:3, :3]), np.ascontiguousarray(p.pose[:3, 3]))
                for p in self.primitives()]


def _lowest_z(bear: TeddyBear, T: np.ndarray) -> float:
    """World height of the bear's lowest point with the bear frame at ``T``."""
    low = np.inf
    for b in bear.primitives():
        c = T[:3, :3] @ b.pose[:3, 3] + T[:3, 3]
        if b.kind == "ball":
            low = min(low, c[2] - b.dims[0])
        elif b.kind == "capsule":
            a = (T[:3, :3] @ b.pose[:3, 2])[2] * b.dims[0]
            low = min(low, c[2] - abs(a) - b.dims[1])
        else:
            half = np.abs(T[:3, :3] @ b.pose[:3, :3]) @ np.asarray(b.dims)
            low = min(low, c[2] - half[2])
    return float(low)


def _half_width(parts, z: float, x: float, dx: float) -> float:
    """How far the bear reaches sideways (largest |y|, metres) at height ``z`` within
    ``[x - dx, x + dx]``, bear frame: from the balls and capsules exactly, their axes sampled
    every ~0.5 mm."""
    best = 0.0
    for p in parts:
        c = p.pose[:3, 3]
        if p.kind == "ball":
            axis, r = c[None], p.dims[0]
        elif p.kind == "capsule":
            half, r = p.dims
            axis = c + np.linspace(-half, half, max(2, int(2 * half / 5e-4) + 1))[:, None] * p.pose[:3, 2]
        else:
            continue
        # The section of a ball of radius r about each axis point at the height z, limited in x.
        dz = np.abs(axis[:, 2] - z)
        ok = dz < r
        if not ok.any():
            continue
        a = axis[ok]
        rr = np.sqrt(r ** 2 - dz[ok] ** 2)
        gx = np.maximum(0.0, np.abs(a[:, 0] - x) - dx)
        ok2 = gx < rr
        if ok2.any():
            best = max(best, float((np.abs(a[ok2, 1]) + np.sqrt(rr[ok2] ** 2 - gx[ok2] ** 2)).max()))
    return best


def _bounds(parts) -> tuple[np.ndarray, np.ndarray]:
    b = [p.bounds() for p in parts]
    return np.min([x[0] for x in b], axis=0), np.max([x[1] for x in b], axis=0)


# --------------------------------------------------------------------------------------------
# Release pose
# --------------------------------------------------------------------------------------------


def _seat_top(vertices, faces, x: float, y: float, z_from: float) -> float | None:
    """Height of the first upward-facing surface under (x, y) from ``z_from`` down, or None."""
    t, n = _ray_hits(vertices, faces, [x, y, z_from], [0.0, 0.0, -1.0])
    for ti, ni in zip(t, n):
        if abs(ni[2]) > 0.5:  # a seat-like face (either winding); a vertical wall is skipped
            return float(z_from - ti)
    return None


def bear_release_pose(chair_mesh_world: Any, sitting_position: Any, sitting_yaw: float,
                      bear: TeddyBear, *, clearance: float = 0.01, back_margin: float = 0.01,
                      snug: bool = True, reach: float = 0.2) -> np.ndarray:
    """Where the humanoid lets go of the bear: ``T_world_bear`` (bear frame → world).

    Parameters
    ----------
    chair_mesh_world : trimesh.Trimesh or (vertices, faces)
        The chair in the world, standing on z = 0.
    sitting_position : (3,) array_like
        The imagined sitting position (``SittingPose.position``: a point above the seat), world.
    sitting_yaw : float
        The sitting direction, radians about world z (the bear faces it).
    bear : TeddyBear
    clearance : float
        Gap between the seat top and the bear's lowest point at release, metres (1 cm).
    back_margin : float
        Smallest gap left between the bear's back and the chair's back, metres (5 mm).
    snug : bool
        Also slide the bear *back* against the chair's back (to ``back_margin`` from it) when the
        back is farther than that but within ``reach`` (m) behind the bear's back, as a person
        seating a toy does. Default True: sitting imagination reports the pelvis of a sitting
        human, which sits 15–20 cm in front of the back on child-size chairs (the agent's
        thighs and pelvis sphere are bigger than the bear), so a bear released there would sit
        upright in the middle of the seat, clear of the back, and not be judged seated.
        ``snug=False`` only ever moves it forward.

    The seat top is found by a downward ray at the sitting position's xy from 2 cm above it
    (the first face that is not a vertical wall); the bear's origin goes ``clearance`` above it,
    facing ``sitting_yaw``. Then rays backwards (along the reverse of the sitting direction) from
    the bear's centre line at half its height -- and, for a back that leans or a collision model
    that is fuller at the bottom, at a sixth and five sixths of it -- find the chair's back; if it
    is closer than ``depth/2 + back_margin``, the bear is shifted forward to leave
    ``back_margin`` (with ``snug``, also backwards when the back is farther, within ``reach``).
    Rays forwards at the height of its legs and of its arms check that the shift does not push
    its toes into something in front (a bear turned to face the back, an armchair's front
    post); the seat top is looked up again where the bear ends up.

    Raises
    ------
    InputError
        Bad arguments; no seat under the point (before or after the shift); or no room for the
        bear's depth between what is behind it and what is in front of it.
    """
    v, f = _world_arrays(chair_mesh_world, "chair_mesh_world")
    if len(f) == 0:
        raise InputError("chair_mesh_world has no triangles")
    if not isinstance(bear, TeddyBear):
        raise InputError(f"bear must be a TeddyBear, got {type(bear).__name__}")
    try:
        p = np.array(sitting_position, dtype=np.float64)
    except (TypeError, ValueError):
        p = None
    if p is None or p.shape != (3,) or not np.isfinite(p).all():
        raise InputError(f"sitting_position must be 3 finite numbers (metres), got {sitting_position!r}")
    yaw = _number("sitting_yaw", sitting_yaw, -1e3, 1e3)
    clearance = _number("clearance", clearance, 0.0, 0.2)
    back_margin = _number("back_margin", back_margin, 0.0, 0.2)
    reach = _number("reach", reach, 0.0, 2.0)
    if not isinstance(snug, (bool, np.bool_)):
        raise InputError(f"snug must be True or False, got {snug!r}")
    depth, _, height = bear.size
    forward = np.array([np.cos(yaw), np.sin(yaw), 0.0])
    z_from = p[2] + 0.02
    top = _seat_top(v, f, p[0], p[1], z_from)
    if top is None:
        raise InputError(f"no seat under the sitting position ({p[0]:.3f}, {p[1]:.3f}) m: the downward ray "
                         "meets nothing of the chair")
    base = np.array([p[0], p[1], top + clearance])

    def nearest(direction, fractions) -> float:
        d = np.inf
        for k in fractions:
            t, _ = _ray_hits(v, f, base + [0.0, 0.0, k * height], direction)
            if len(t):
                d = min(d, float(t[0]))
        return d

    need = depth / 2.0 + back_margin
    # From just above the bear's bottom up: a back slanted backwards is closest at the seat.
    behind = nearest(-forward, (0.01, 1.0 / 6.0, 0.5, 5.0 / 6.0))
    ahead = nearest(forward, (0.1, 0.4))
    shift = max(0.0, need - behind)
    if snug and need < behind <= need + reach:
        shift = need - behind  # negative: backwards
    if shift > 0.0 and ahead - shift < need:
        raise InputError(f"no room for the bear ({depth:.3f} m deep) between the chair's back "
                         f"{behind:.3f} m behind the sitting position and what is {ahead:.3f} m in front")
    if shift <= 0.0 and ahead - shift < need:
        # Something in front (the bear faces the back): step back from it, if there is room.
        shift = -(need - ahead)
        if behind + shift < need - 1e-9:
            raise InputError(f"no room for the bear ({depth:.3f} m deep) between what is "
                             f"{ahead:.3f} m in front of the sitting position and {behind:.3f} m behind")
    xy = p[:2] + shift * forward[:2]
    if shift != 0.0:
        top = _seat_top(v, f, xy[0], xy[1], max(z_from, top + 0.02))
        if top is None:
            raise InputError("no seat under the bear once it is moved clear of the chair's back")
    return _pose(_rot_z(yaw), [xy[0], xy[1], top + clearance])


# --------------------------------------------------------------------------------------------
# Simulation
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class PartContacts:
    """Contacts of one bear part at the end of a seating simulation (world frame).

    ``chair_points`` / ``ground_points`` (k, 3) are contact positions, ``chair_normals`` /
    ``ground_normals`` (k, 3) unit normals pointing out of the chair (the ground) into the bear.
    """

    chair_points: np.ndarray
    chair_normals: np.ndarray
    ground_points: np.ndarray
    ground_normals: np.ndarray

    @property
    def chair(self) -> int:
        """Number of contact points with the chair."""
        return len(self.chair_points)

    @property
    def ground(self) -> int:
        """Number of contact points with the ground."""
        return len(self.ground_points)


@dataclass(frozen=True, eq=False)
class SeatingOutcome:
    """The result of :func:`simulate_seating`.

    Attributes
    ----------
    bear : TeddyBear
    times : (n,) float64
        Sample times, seconds (0 = release, the last one = ``duration``).
    positions : (n, 3) float64, rotations : (n, 3, 3) float64
        The bear frame's pose in the world at each sample.
    T_world_bear_release : (4, 4) float64
        Where it was let go (the requested pose with the seeded jitter of the hand).
    T_world_bear : (4, 4) float64
        Where it is at the end.
    linear_speed, angular_speed : float
        Speed of its centre of mass (m/s) and angular speed (rad/s) at the end.
    contacts : dict of str to PartContacts
        Per part (:meth:`TeddyBear.part_names`), at the end.
    seconds : float
        Wall-clock time of the simulation (the decomposition of the chair excluded; it is cached).
    params : dict
        Every parameter of the run.
    """

    bear: TeddyBear
    times: np.ndarray
    positions: np.ndarray
    rotations: np.ndarray
    T_world_bear_release: np.ndarray
    T_world_bear: np.ndarray
    linear_speed: float
    angular_speed: float
    contacts: dict = field(repr=False)
    seconds: float = 0.0
    params: dict = field(default_factory=dict, repr=False)


def simulate_seating(chair_mesh: Any, T_world_chair: Any, bear: TeddyBear, T_world_bear: Any, *,
                     duration: float = 3.0, seed: int = 0, friction: float | None = None,
                     angular_damping: float | None = None, jitter_position: float | None = None,
                     jitter_angle: float | None = None, decomposition: DecompositionMethod = "auto",
                     chair_pieces: Any = None) -> SeatingOutcome:
    """Release the bear at ``T_world_bear`` onto the chair and simulate ``duration`` seconds.

    Parameters
    ----------
    chair_mesh : trimesh.Trimesh, chairprep Mesh, path or (vertices, faces) or None
        The chair in its file frame (for a :class:`~chairprep.Mesh`, the frame its
        ``T_file_from_canonical`` leads to). ``None``: the bare ground (no chair).
    T_world_chair : (4, 4) array_like
        The chair's pose, file frame → world, resting on z = 0.
    bear : TeddyBear
    T_world_bear : (4, 4) array_like
        Where the humanoid lets go of it (e.g. :func:`bear_release_pose`), bear frame → world.
    duration : float
        Simulated seconds, in (0, 60].
    seed : int
        Seed of the hand's release jitter (same seed, same outcome: the engine is deterministic).
    friction, angular_damping, jitter_position, jitter_angle : float, optional
        Override :data:`DEFAULT_SIMULATION` (jitter: metres, radians; 0 disables it).
    decomposition : str
        Convex decomposition of the chair (:func:`chairprep.collision.convex_pieces`).
    chair_pieces : ConvexPieces, optional
        The chair's convex pieces in its canonical frame, if already computed (skips the cache).

    Returns
    -------
    SeatingOutcome
    """
    if not isinstance(bear, TeddyBear):
        raise InputError(f"bear must be a TeddyBear, got {type(bear).__name__}")
    T_wc = _rigid(T_world_chair, "T_world_chair")
    T_wb = _rigid(T_world_bear, "T_world_bear")
    duration = _number("duration", duration, 1e-3, 60.0)
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise InputError(f"seed must be a non-negative integer, got {seed!r}")
    p = dict(DEFAULT_SIMULATION)
    for name, value, lo, hi in (("friction", friction, 0.0, 10.0), ("angular_damping", angular_damping, 0.0, 100.0),
                                ("jitter_position", jitter_position, 0.0, 0.05),
                                ("jitter_angle", jitter_angle, 0.0, 0.5)):
        if value is not None:
            p[name] = _number(name, value, lo, hi)

    if chair_mesh is None:
        pieces, T_engine = [], np.eye(4)
    else:
        mesh = chair_mesh if isinstance(chair_mesh, Mesh) else load_mesh(chair_mesh)
        if chair_pieces is None:
            chair_pieces = convex_pieces(mesh.vertices, mesh.faces, mesh.digest, method=decomposition)
        pieces = list(chair_pieces.pieces)
        # The engine's object frame is the mesh's canonical frame: world ← file ← canonical.
        T_engine = T_wc @ mesh.T_file_from_canonical

    # The hand's imprecision: a horizontal offset and a small rotation about a random axis.
    rng = np.random.default_rng([int(seed), 0xBEA2])
    phi = rng.uniform(0.0, 2.0 * np.pi)
    offset = p["jitter_position"] * np.sqrt(rng.uniform()) * np.array([np.cos(phi), np.sin(phi), 0.0])
    axis = rng.normal(size=3)
    dR = _axis_angle(axis, p["jitter_angle"] * rng.uniform(-1.0, 1.0))
    T_release = _pose(dR @ T_wb[:3, :3], T_wb[:3, 3] + offset)
    # Tilting about the bear's origin would sink part of its seat below where it was meant to be
    # let go: lift it back to the requested height of its lowest point.
    T_release[2, 3] += max(0.0, _lowest_z(bear, T_wb) - _lowest_z(bear, T_release))

    t0 = time.perf_counter()
    out = _engine.simulate_body(
        bear.engine_primitives(), float(bear.mass), np.ascontiguousarray(T_release[:3, :3]),
        np.ascontiguousarray(T_release[:3, 3]), pieces, np.ascontiguousarray(T_engine[:3, :3]),
        np.ascontiguousarray(T_engine[:3, 3]), duration=duration, dt=p["dt"], substeps=int(p["substeps"]),
        sample_every=int(p["sample_every"]), friction=p["friction"], restitution=p["restitution"],
        linear_damping=p["linear_damping"], angular_damping=p["angular_damping"],
        contact_distance=p["contact_distance"],
    )
    seconds = time.perf_counter() - t0

    names = bear.part_names()
    prim = np.asarray(out["contact_primitive"])
    with_ = np.asarray(out["contact_with"])
    pos = np.asarray(out["contact_position"]).reshape(-1, 3)
    nrm = np.asarray(out["contact_normal"]).reshape(-1, 3)
    contacts = {}
    for i, name in enumerate(names):
        c = (prim == i) & (with_ == 0)
        g = (prim == i) & (with_ == 1)
        contacts[name] = PartContacts(pos[c], nrm[c], pos[g], nrm[g])
    final = _pose(np.asarray(out["final_rotation"]), np.asarray(out["final_position"]))
    return SeatingOutcome(
        bear=bear, times=np.asarray(out["times"]), positions=np.asarray(out["positions"]),
        rotations=np.asarray(out["rotations"]), T_world_bear_release=T_release, T_world_bear=final,
        linear_speed=float(out["linear_speed"]), angular_speed=float(out["angular_speed"]),
        contacts=contacts, seconds=seconds,
        params={**p, "duration": duration, "seed": int(seed), "decomposition": decomposition,
                "chair": chair_mesh is not None, "n_pieces": len(pieces)},
    )


# --------------------------------------------------------------------------------------------
# Judge
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class SeatingJudgement:
    """The verdict of :func:`judge_seating`: ``seated`` iff all four criteria hold.

    ``reasons`` says, in words, every criterion that failed (empty when seated); ``metrics`` holds
    the measured numbers behind them.
    """

    seated: bool
    on_seat: bool
    back_supported: bool
    upright: bool
    stayed: bool
    reasons: tuple[str, ...]
    metrics: dict = field(compare=False)


def judge_seating(outcome: SeatingOutcome, chair_mesh: Any, T_world_chair: Any, sitting_yaw: float,
                  *, thresholds: Mapping[str, float] | None = None) -> SeatingJudgement:
    """Judge a seating as the paper's annotators did: on the seat, back supported, upright, stayed.

    Criteria (thresholds by name in :data:`JUDGE_THRESHOLDS`, overridable with ``thresholds``):

    on_seat
        The chair carries the bear: at least one contact of its body or legs with the chair whose
        normal points up (``n_z ≥ support_normal_z`` = 0.7, within 45° of vertical), no part
        touching the ground, and its origin (the seat of its bounding box) at least
        ``min_height_fraction`` = ½ of the height of the chair surface under it (a downward ray
        from 5 cm above the origin; that surface must be at least ``min_seat_height`` = 5 cm
        above the floor, and the bear at most ``max_seat_gap`` = 3 cm above it).
    back_supported
        The chair holds its back: a contact with the chair on the bear's back side (behind its
        body's axis, above ``back_min_height_fraction`` = ¼ of its height, normal pushing it
        forward, ``n·x_bear ≥ back_normal_x`` = 0.5), or a ray from its back straight back along
        −x of the bear, at a quarter, half or three quarters of its height, meets the chair
        within ``max_back_gap`` = 3 cm (a bear sitting upright against a back slanted by 15°
        touches it low and is 2–4 cm from it at half its height). And the bear faces the sitting direction within
        ``max_facing_deg`` = 60° -- what is behind a bear facing elsewhere is an armrest or the
        side of the seat, not the chair's back.
    upright
        Its z axis within ``max_tilt_deg`` = 35° of world z (a sitting bear leaning back on a
        slanted back of up to 15°, plus margin; one that toppled sideways or backwards over the
        back is far past it).
    stayed
        Between release and the end it moved less than ``max_move`` = 5 cm and turned less than
        ``max_turn_deg`` = 30° (it was let go 1 cm above the seat: settling costs a centimetre and
        a few degrees, sliding off the seat or toppling costs more); and it is at rest: over the
        last ``rest_window`` = 0.5 s it moved less than ``max_rest_move`` = 5 mm and turned less
        than ``max_rest_turn_deg`` = 3°, and its final speeds are below ``max_linear_speed`` =
        5 cm/s and ``max_angular_speed`` = 0.5 rad/s.

    Parameters
    ----------
    outcome : SeatingOutcome
    chair_mesh, T_world_chair
        The chair as given to :func:`simulate_seating` (``None`` for the bare ground).
    sitting_yaw : float
        The sitting direction the bear was meant to face, radians about world z.

    Returns
    -------
    SeatingJudgement
    """
    if not isinstance(outcome, SeatingOutcome):
        raise InputError(f"outcome must be a SeatingOutcome, got {type(outcome).__name__}")
    th = dict(JUDGE_THRESHOLDS)
    if thresholds is not None:
        if not isinstance(thresholds, Mapping):
            raise InputError("thresholds must be a mapping of names to numbers")
        unknown = sorted(set(thresholds) - set(th))
        if unknown:
            raise InputError(f"unknown judge thresholds {unknown}; known: {sorted(th)}")
        th.update({k: _number(k, v, -1e6, 1e6) for k, v in thresholds.items()})
    yaw = _number("sitting_yaw", sitting_yaw, -1e3, 1e3)
    T_wc = _rigid(T_world_chair, "T_world_chair")
    if chair_mesh is None:
        v = np.zeros((0, 3))
        f = np.zeros((0, 3), np.int64)
    else:
        if isinstance(chair_mesh, (str, os.PathLike)):
            chair_mesh = load_mesh(chair_mesh)
        v, f = _chair_world(chair_mesh, T_wc)

    bear = outcome.bear
    depth, _, height = bear.size
    T = outcome.T_world_bear
    R, o = T[:3, :3], T[:3, 3]
    x_bear = R[:, 0]
    reasons: list[str] = []
    m: dict[str, Any] = {}

    # ---- on the seat
    chair_total = sum(c.chair for c in outcome.contacts.values())
    ground_parts = [n for n, c in outcome.contacts.items() if c.ground > 0]
    support = 0
    for name in SEAT_PARTS:
        c = outcome.contacts[name]
        support += int(np.sum(c.chair_normals[:, 2] >= th["support_normal_z"])) if c.chair else 0
    surface = _seat_top(v, f, o[0], o[1], o[2] + 0.05) if len(f) else None
    m.update(chair_contacts=int(chair_total), ground_contacts=int(sum(c.ground for c in outcome.contacts.values())),
             seat_contacts=support, ground_parts=tuple(ground_parts), origin_height=float(o[2]),
             surface_height=None if surface is None else float(surface))
    on_seat = True
    if support == 0:
        on_seat = False
        reasons.append("no contact of its body or legs with the chair carries it from below")
    if ground_parts:
        on_seat = False
        reasons.append(f"touches the ground ({', '.join(ground_parts)})")
    if surface is None or surface < th["min_seat_height"]:
        on_seat = False
        reasons.append("no chair surface under it" if surface is None
                       else f"the surface under it is {surface:.3f} m high, not a seat")
    else:
        if o[2] < th["min_height_fraction"] * surface:
            on_seat = False
            reasons.append(f"its seat is at {o[2]:.3f} m, below {th['min_height_fraction']:g} of the "
                           f"chair's height there ({surface:.3f} m)")
        elif o[2] - surface > th["max_seat_gap"]:
            on_seat = False
            reasons.append(f"it is {o[2] - surface:.3f} m above the chair surface under it")

    # ---- back supported
    torso = bear.primitives()[0]
    axis_x = float(torso.pose[0, 3])
    back_contacts = 0
    for c in outcome.contacts.values():
        if not c.chair:
            continue
        local = (c.chair_points - o) @ R  # bear frame
        push = c.chair_normals @ x_bear
        back_contacts += int(np.sum((local[:, 0] < axis_x) & (local[:, 2] > th["back_min_height_fraction"] * height)
                                    & (push >= th["back_normal_x"])))
    back_gap = None
    if len(f):
        for k in (0.25, 0.5, 0.75):
            start = T @ np.array([-depth / 2.0 + 0.01, 0.0, k * height, 1.0])
            t, _ = _ray_hits(v, f, start[:3], -x_bear)
            if len(t) and (back_gap is None or t[0] - 0.01 < back_gap):
                back_gap = float(t[0] - 0.01)
    heading = np.array([x_bear[0], x_bear[1]])
    facing = None
    if np.linalg.norm(heading) > 1e-6:
        facing = float(np.degrees(abs(np.angle(np.exp(1j * (np.arctan2(heading[1], heading[0]) - yaw))))))
    m.update(back_contacts=back_contacts, back_gap=back_gap, facing_error_deg=facing)
    behind = back_contacts > 0 or (back_gap is not None and back_gap <= th["max_back_gap"])
    faces_ok = facing is not None and facing <= th["max_facing_deg"]
    back_supported = behind and faces_ok
    if not behind:
        reasons.append("nothing of the chair supports its back" if back_gap is None
                       else f"the chair is {back_gap:.3f} m behind its back, not touching it")
    if not faces_ok:
        reasons.append("it faces away from the sitting direction" if facing is None
                       else f"it faces {facing:.0f} deg away from the sitting direction")

    # ---- upright
    tilt = float(np.degrees(np.arccos(np.clip(R[2, 2], -1.0, 1.0))))
    m["tilt_deg"] = tilt
    upright = tilt <= th["max_tilt_deg"]
    if not upright:
        reasons.append(f"it is tilted {tilt:.0f} deg from upright")

    # ---- stayed
    R0, p0 = outcome.T_world_bear_release[:3, :3], outcome.T_world_bear_release[:3, 3]
    moved = float(np.linalg.norm(o - p0))
    turned = float(np.degrees(_angle_between(R0, R)))
    times = outcome.times
    k = int(np.searchsorted(times, times[-1] - th["rest_window"] - 1e-9))
    k = min(max(k, 0), len(times) - 1)
    rest_move = float(np.max(np.linalg.norm(outcome.positions[k:] - o, axis=1)))
    rest_turn = float(max(np.degrees(_angle_between(Rk, R)) for Rk in outcome.rotations[k:]))
    m.update(moved=moved, turned_deg=turned, rest_move=rest_move, rest_turn_deg=rest_turn,
             linear_speed=outcome.linear_speed, angular_speed=outcome.angular_speed)
    stayed = True
    if moved > th["max_move"]:
        stayed = False
        reasons.append(f"it moved {moved:.3f} m from where it was let go")
    if turned > th["max_turn_deg"]:
        stayed = False
        reasons.append(f"it turned {turned:.0f} deg from how it was let go")
    if (rest_move > th["max_rest_move"] or rest_turn > th["max_rest_turn_deg"]
            or outcome.linear_speed > th["max_linear_speed"] or outcome.angular_speed > th["max_angular_speed"]):
        stayed = False
        reasons.append(f"it is still moving at the end ({outcome.linear_speed:.3f} m/s, "
                       f"{outcome.angular_speed:.2f} rad/s; {rest_move * 1000:.1f} mm in the last "
                       f"{th['rest_window']:g} s)")

    seated = on_seat and back_supported and upright and stayed
    return SeatingJudgement(seated=seated, on_seat=on_seat, back_supported=back_supported, upright=upright,
                            stayed=stayed, reasons=tuple(reasons), metrics=m)
