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
  clustering) into a :class:`Reconstruction`, :func:`fuse_scans` (several scans of the object in
  different poses, given their relative motion), and :func:`chamfer_distance`;
- :mod:`~chairprep.perception.tags`: :func:`detect_tags`, simulated fiducial-tag detection on the
  handles, into :class:`TagDetection`;
- :mod:`~chairprep.perception.registration`: :func:`register`, coarse-to-fine point-to-plane ICP,
  into a :class:`Registration`, and :func:`global_estimate` (FPFH + RANSAC) when nothing tells
  how the object moved;
- :mod:`~chairprep.perception.active`: :func:`active_reconstruction` (scan, imagine the stable
  poses of the incomplete model, turn the object into the most different one, scan again,
  register and fuse) into an :class:`ActiveReconstruction`, :func:`next_best_pose`.

Requires the ``open3d`` package (``open3d-cpu`` wheel, 0.20); it is imported only when a function
that needs it runs, so ``import chairprep.perception`` stays fast.
"""

from __future__ import annotations

from .active import ActiveReconstruction, active_reconstruction, coverage, exterior_surface_samples, next_best_pose
from .camera import CameraIntrinsics, DepthFrame, DepthNoise, look_at, render_depth, scan_viewpoints
from .reconstruction import Reconstruction, ReconstructionError, chamfer_distance, fuse_scans, reconstruct
from .registration import Registration, global_estimate, register, transform_error
from .scene import Scene, place_on_table, scan
from .tags import TagDetection, detect_tags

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
    "fuse_scans",
    "chamfer_distance",
    "TagDetection",
    "detect_tags",
    "Registration",
    "register",
    "global_estimate",
    "transform_error",
    "ActiveReconstruction",
    "active_reconstruction",
    "next_best_pose",
    "exterior_surface_samples",
    "coverage",
]
