"""Perception: a simulated wrist depth camera scans an object on the table and reconstructs it.

The stage before imagination in the paper (Meng et al., "Prepare the Chair for the Bear!"): the
robot moves a wrist RGB-D camera through predefined poses around and above an unseen object on
the table, fuses the depth images into a TSDF volume, removes the table and keeps the object's
surface, which :func:`chairprep.imagine_stable_poses` and :func:`chairprep.imagine` then simulate.

- :mod:`~chairprep.perception.camera`: :class:`CameraIntrinsics`, :class:`DepthNoise`,
  :class:`DepthFrame`, :func:`look_at`, :func:`scan_viewpoints`, :func:`render_depth`;
- :mod:`~chairprep.perception.scene`: :class:`Scene`, :func:`place_on_table` (the physics engine
  puts the object down), :func:`scan`;
- :mod:`~chairprep.perception.reconstruction`: :func:`reconstruct` (TSDF fusion, table removal,
  clustering) into a :class:`Reconstruction`, and :func:`chamfer_distance`.

Requires the ``open3d`` package (``open3d-cpu`` wheel, 0.20); it is imported only when a function
that needs it runs, so ``import chairprep.perception`` stays fast.
"""

from __future__ import annotations

from .camera import CameraIntrinsics, DepthFrame, DepthNoise, look_at, render_depth, scan_viewpoints
from .reconstruction import Reconstruction, ReconstructionError, chamfer_distance, reconstruct
from .scene import Scene, place_on_table, scan

__all__ = [
    "CameraIntrinsics",
    "DepthNoise",
    "DepthFrame",
    "look_at",
    "scan_viewpoints",
    "render_depth",
    "Scene",
    "place_on_table",
    "scan",
    "Reconstruction",
    "ReconstructionError",
    "reconstruct",
    "chamfer_distance",
]
