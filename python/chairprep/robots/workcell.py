"""The workcell of the task: one table top on which the arm, the object and the humanoid stand.

World frame: z up, the table top is the plane z = 0, centred at x = y = 0; metres, radians. The
Franka Panda is bolted at the table's -x end facing +x; the object is put down around the
origin, within the arm's reach; NAO (0.57 m tall) walks on the same table top, as in the paper,
from its start at the +x end. The table is 1.6 m x 0.8 m: a child-size chair fits with room for
NAO in front of it only along +x, so a chair facing the arm (-x) or a long edge (+-y) is not
accessible and must be turned -- the situation the paper's accessibility search handles.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..errors import InputError

__all__ = ["Workcell", "DEFAULT_WORKCELL"]


def _ro(a) -> np.ndarray:
    a = np.array(a, dtype=np.float64)
    a.setflags(write=False)
    return a


@dataclass(frozen=True)
class Workcell:
    """Where everything stands.

    Attributes
    ----------
    table_size : (3,) float64
        Table top extents along x and y, and its thickness, metres; top face z = 0, centred at
        the origin.
    arm_base : (4, 4) float64
        Pose of the Panda's base (link 0) in the world.
    arm_footprint_radius : float
        Radius of the disc around the arm's base that NAO must keep out of, metres (the base and
        the links of the arm's parking pose over it).
    nao_start : (3,) float64
        NAO's start, SE(2) ``(x, y, yaw)``.
    object_home : (2,) float64
        Where the object is first put down, xy metres.
    arm_park : (7,) float64
        The arm's parking configuration, radians: folded back over its base (the hand behind
        it, every link more than 0.36 m behind the object's home), out of the way of the
        objects, of the scan and of NAO. The arm
        starts there and returns there after each task.
    """

    table_size: np.ndarray = field(default_factory=lambda: _ro((1.6, 0.8, 0.05)))
    arm_base: np.ndarray = field(default_factory=lambda: _ro(
        [[1, 0, 0, -0.45], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]]))
    arm_footprint_radius: float = 0.18
    nao_start: np.ndarray = field(default_factory=lambda: _ro((0.62, 0.0, math.pi)))
    object_home: np.ndarray = field(default_factory=lambda: _ro((0.0, 0.0)))
    arm_park: np.ndarray = field(default_factory=lambda: _ro((0.0, -1.65, 0.0, -2.5, 0.0, 0.8, math.pi / 4)))

    def __post_init__(self) -> None:
        size = np.array(self.table_size, dtype=np.float64)
        if size.shape != (3,) or not np.all(np.isfinite(size)) or np.any(size <= 0):
            raise InputError(f"table_size must be 3 positive metres, got {self.table_size!r}")
        base = np.array(self.arm_base, dtype=np.float64)
        if base.shape != (4, 4) or not np.all(np.isfinite(base)):
            raise InputError("arm_base must be a finite (4, 4) pose")
        start = np.array(self.nao_start, dtype=np.float64)
        if start.shape != (3,) or not np.all(np.isfinite(start)):
            raise InputError("nao_start must be (x, y, yaw)")
        home = np.array(self.object_home, dtype=np.float64)
        if home.shape != (2,) or not np.all(np.isfinite(home)):
            raise InputError("object_home must be (x, y)")
        if not (math.isfinite(self.arm_footprint_radius) and self.arm_footprint_radius > 0):
            raise InputError("arm_footprint_radius must be positive metres")
        park = np.array(self.arm_park, dtype=np.float64)
        if park.shape != (7,) or not np.all(np.isfinite(park)):
            raise InputError("arm_park must be 7 joint angles (radians)")
        for name, value in (("table_size", size), ("arm_base", base), ("nao_start", start), ("object_home", home),
                            ("arm_park", park)):
            object.__setattr__(self, name, _ro(value))

    @property
    def walk_bounds(self) -> tuple[tuple[float, float], tuple[float, float]]:
        """``((xmin, ymin), (xmax, ymax))`` of the table top, where NAO walks."""
        hx, hy = self.table_size[0] / 2, self.table_size[1] / 2
        return ((-hx, -hy), (hx, hy))

    def arm_footprint(self, n: int = 16) -> np.ndarray:
        """(n, 2) polygon around the arm's base that NAO keeps out of (world xy)."""
        a = np.linspace(0.0, 2 * math.pi, n, endpoint=False)
        r = self.arm_footprint_radius / math.cos(math.pi / n)  # circumscribed: encloses the disc
        return self.arm_base[:2, 3] + r * np.column_stack([np.cos(a), np.sin(a)])


DEFAULT_WORKCELL = Workcell()
