"""The annotated upright pose of every reference chair is among its imagined stable poses.

Data: ``../shared/data/calibration`` (see its README); skipped when absent. The criterion is the
authors': a predicted pose (R_pred, z_pred) matches the annotation (R_ann, z_ann) iff
|z_pred - z_ann| < 0.01 m and R_ann R_predᵀ is a rotation about the vertical only (axis
|z-component| > 0.99, or angle < 0.01 rad). Heights are of the mesh's own origin, from the
lowest-vertex rule.
"""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np
import pytest
import trimesh
from scipy.spatial.transform import Rotation

import chairprep

CALIBRATION = Path(__file__).resolve().parents[1].parent / "shared" / "data" / "calibration"
CHAIRS = sorted(p.name for p in CALIBRATION.glob("chair_*") if p.is_dir())


authors_correct = chairprep.poses.functional_pose_correct


def annotation(folder: Path, vertices: np.ndarray) -> tuple[np.ndarray, float]:
    rows = np.loadtxt(folder / f"{folder.name}_annotation.csv", delimiter=",")
    R = rows[1:4]
    return R, float(-(vertices @ R.T)[:, 2].min())


def test_criterion_is_independent_of_yaw():
    R = chairprep.rzyx(0.0, 0.3, 1.0)
    assert authors_correct(chairprep.rzyx(2.0, 0, 0) @ R, 0.5, R, 0.505)
    assert not authors_correct(chairprep.rzyx(0, 0.1, 0) @ R, 0.5, R, 0.5)
    assert not authors_correct(R, 0.5, R, 0.52)


def _rotated(chair: str, seed: int):
    """The chair's mesh as a user might hand it over, rotated by a seeded random Q (identity for
    seed 0), and its annotation in that new file frame: R_ann Qᵀ, same height."""
    folder = CALIBRATION / chair
    original = trimesh.load(folder / f"{chair}.obj", force="mesh")
    Q = Rotation.random(random_state=seed).as_matrix() if seed else np.eye(3)
    mesh = trimesh.Trimesh(original.vertices @ Q.T, original.faces, process=False)
    R_ann, z_ann = annotation(folder, original.vertices)
    return mesh, R_ann @ Q.T, z_ann


@pytest.mark.skipif(not CHAIRS, reason=f"reference chairs not found in {CALIBRATION}")
@pytest.mark.parametrize("chair", CHAIRS)
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_annotated_upright_pose_is_found_from_random_initial_orientations(chair, seed):
    mesh, R_ann, z_ann = _rotated(chair, seed)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)  # not watertight: voxel mass, by design
        result = chairprep.imagine_stable_poses(mesh)
    hits = [p for p in result if authors_correct(p.rotation, p.height, R_ann, z_ann)]
    assert hits, (
        f"{chair}: annotated pose not among {len(result)} stable poses "
        f"(heights {[round(p.height, 3) for p in result]}, annotated {z_ann:.3f})"
    )


@pytest.mark.skipif(not CHAIRS, reason=f"reference chairs not found in {CALIBRATION}")
@pytest.mark.parametrize("chair", CHAIRS)
@pytest.mark.parametrize("seed", [0, 1, 2, 3, 4])
def test_reference_chair_is_a_chair_with_the_annotated_functional_pose(chair, seed):
    mesh, R_ann, z_ann = _rotated(chair, seed)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)
        im = chairprep.imagine(mesh)
    assert im.is_chair, f"{chair}: N_s {list(im.correct_sittings)}"
    f = im.functional_pose
    assert authors_correct(f.rotation, f.height, R_ann, z_ann), (
        f"{chair}: functional pose {im.functional_index}, N_s {list(im.correct_sittings)}")
