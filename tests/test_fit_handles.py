"""Tests of chairprep.objects.fit_handles: child-size chairs with tagged handles from any chair mesh.

Expectations are independent of the fitting code: on the generated chairs, where the generator
puts its handles; on the reference chairs (``../shared/data/calibration``, skipped when absent),
geometric facts checked with their own ray casts against the *bare* scaled chair -- the bar tops
touch the seat from below, the tags look out into free space, the bars are inside the convex
hull, the height is the documented 0.55 m -- and the simulated tag tracker seeing the tags of a
chair lying on its side.
"""

from __future__ import annotations

import functools
import math
import warnings
from pathlib import Path

import numpy as np
import open3d as o3d
import pytest
import trimesh
from scipy.spatial import Delaunay

from chairprep import datasets
from chairprep.errors import InputError
from chairprep.objects import CHILD_HEIGHT, fit_handles
from chairprep.objects.generate import Handle, generate

CALIBRATION = Path(__file__).resolve().parents[1].parent / "shared" / "data" / "calibration"
CHAIRS = sorted(p.name for p in CALIBRATION.glob("chair_*") if p.is_dir())
# Chairs with a seat whose underside takes the bars; chair_0892 is a pod lounge chair whose
# seat's underside curves down into a closed shell around a bolster, with nowhere for a
# horizontal bar with finger room (see test_unfittable_chair_says_why).
FITTABLE = [c for c in CHAIRS if c in ("chair_0890", "chair_0891")]
needs_data = pytest.mark.skipif(not CHAIRS, reason=f"reference chairs not found in {CALIBRATION}")


def _rays(mesh: trimesh.Trimesh):
    scene = o3d.t.geometry.RaycastingScene()
    scene.add_triangles(o3d.core.Tensor(np.asarray(mesh.vertices, dtype=np.float32)),
                        o3d.core.Tensor(np.asarray(mesh.faces, dtype=np.uint32)))
    return scene


def _cast(scene, origins, directions) -> np.ndarray:
    rays = np.hstack([np.atleast_2d(origins), np.atleast_2d(directions)]).astype(np.float32)
    return scene.cast_rays(o3d.core.Tensor(rays))["t_hit"].numpy()


# --------------------------------------------------------------------------------------------
# Generated chairs: the fitted handles are where the generator puts them
# --------------------------------------------------------------------------------------------


@pytest.mark.parametrize("kind,seed", [("four_leg_chair", 0), ("four_leg_chair", 1), ("four_leg_chair", 2),
                                       ("armchair", 0), ("round_seat_chair", 1)])
def test_handles_of_a_generated_chair_are_found_where_the_generator_puts_them(kind, seed):
    bare, truth = generate(kind, seed, handles=False), generate(kind, seed)
    mesh, handles = fit_handles(bare.mesh, np.eye(3), scale=1.0)
    # Already upright, facing +x, centred, in metres: the chair frame is the generator's frame
    # (a round seat has no sides to snap the front to: it comes out within a fraction of a degree).
    n = len(bare.mesh.faces)
    np.testing.assert_allclose(mesh.vertices[mesh.faces[:n]], bare.mesh.vertices[bare.mesh.faces], atol=1e-3)
    assert len(mesh.faces) > n  # the bars were added
    assert [h.tag_id for h in handles] == [0, 1, 2, 3]
    for h, t in zip(handles, truth.handles):
        assert isinstance(h, Handle)
        np.testing.assert_allclose(h.size, t.size)
        assert h.tag_size == pytest.approx(t.tag_size)
        np.testing.assert_allclose(h.pose[:3, :3], t.pose[:3, :3], atol=1e-2)
        assert np.linalg.norm(h.pose[:3, 3] - t.pose[:3, 3]) < 0.01, (h.tag_id, h.pose[:3, 3], t.pose[:3, 3])
        assert h.pose[2, 3] == pytest.approx(t.pose[2, 3], abs=1e-3)  # hangs from the same underside


def test_a_turned_and_oversized_generated_chair_comes_back_facing_front_at_child_height():
    from scipy.spatial.transform import Rotation

    g = generate("four_leg_chair", 3, handles=False)
    Q = Rotation.from_euler("xyz", [70, -20, 130], degrees=True).as_matrix()
    file_mesh = trimesh.Trimesh(2.0 * g.mesh.vertices @ Q.T, g.mesh.faces, process=False)  # upright is Qᵀ
    mesh, handles = fit_handles(file_mesh, Q.T)
    assert mesh.bounds[1, 2] == pytest.approx(CHILD_HEIGHT, abs=1e-9)
    assert mesh.bounds[0, 2] == pytest.approx(0.0, abs=1e-9)
    # The chair's back is the tallest part: behind (-x of) the handles' centre.
    top = mesh.vertices[mesh.vertices[:, 2] > 0.9 * CHILD_HEIGHT]
    centre = np.mean([h.pose[:3, 3] for h in handles], axis=0)
    assert top[:, 0].max() < centre[0]
    assert handles[0].pose[0, 3] > centre[0] and handles[1].pose[1, 3] > centre[1]


# --------------------------------------------------------------------------------------------
# Reference chairs
# --------------------------------------------------------------------------------------------


@functools.lru_cache(maxsize=None)
def _fitted(name: str):
    obj = datasets.load(CALIBRATION)[name]
    original = obj.load_mesh()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        mesh, handles = fit_handles(original, obj.upright_rotation)
    return obj, original, mesh, handles


def _bare(mesh: trimesh.Trimesh) -> trimesh.Trimesh:
    n = mesh.metadata["fit_handles"]["bare_faces"]
    return trimesh.Trimesh(mesh.vertices, mesh.faces[:n], process=False)


@needs_data
@pytest.mark.parametrize("name", FITTABLE)
def test_reference_chair_is_scaled_upright_to_child_height(name):
    obj, original, mesh, handles = _fitted(name)
    fit = mesh.metadata["fit_handles"]
    lo, hi = mesh.bounds
    assert hi[2] == pytest.approx(CHILD_HEIGHT, abs=1e-9) and lo[2] == pytest.approx(0.0, abs=1e-9)
    np.testing.assert_allclose((lo + hi)[:2] / 2, 0.0, atol=1e-9)
    # One uniform scale (the upright height ratio), and the chair frame's z is the annotated up.
    up = original.vertices @ obj.upright_rotation[2]
    assert fit["scale"] == pytest.approx(CHILD_HEIGHT / np.ptp(up), rel=1e-9)
    T = np.asarray(fit["T_chair_from_file"])
    np.testing.assert_allclose(T[:3, :3] @ T[:3, :3].T, fit["scale"] ** 2 * np.eye(3), atol=1e-12)
    np.testing.assert_allclose(T[2, :3] / fit["scale"], obj.upright_rotation[2], atol=1e-9)
    bare = _bare(mesh)
    np.testing.assert_allclose(bare.vertices[bare.faces], (original.vertices @ T[:3, :3].T + T[:3, 3])[original.faces],
                               atol=1e-9)
    assert 0.22 <= fit["seat_height"] <= 0.40


@needs_data
@pytest.mark.parametrize("name", FITTABLE)
def test_reference_chair_bars_hang_from_the_seat_underside_inside_the_hull(name):
    _, _, mesh, handles = _fitted(name)
    bare = _bare(mesh)
    rays = _rays(bare)
    hull = Delaunay(bare.convex_hull.vertices)
    assert [h.tag_id for h in handles] == [0, 1, 2, 3]
    seat_top = mesh.metadata["fit_handles"]["seat_height"]
    for h in handles:
        R = h.pose[:3, :3]
        np.testing.assert_allclose(R[:, 2], [0, 0, -1], atol=1e-12)  # z down, away from the seat
        np.testing.assert_allclose(h.size, (0.07, 0.02, 0.02))
        assert abs(R[2, 0]) < 1e-12  # horizontal bar
        # Rays up from points of the bar's top face: the bare chair is right there (touch, to
        # within the fitting's 2.5 mm ray grid on a sloped shell) at one of them, and within
        # the 4 cm a mount may fill at all of them.
        u, v = np.meshgrid(np.linspace(-0.49, 0.49, 9), np.linspace(-0.45, 0.45, 3))
        top = (np.column_stack([u.ravel() * h.size[0], v.ravel() * h.size[1], np.full(u.size, -h.size[2] / 2)])
               @ R.T + h.pose[:3, 3])
        t = _cast(rays, top - [0, 0, 0.0005], np.tile([0.0, 0.0, 1.0], (len(top), 1))) - 0.0005
        assert t.min() < 0.0015, (h.tag_id, t.min())
        assert t.max() < 0.041, (h.tag_id, t.max())
        assert (top[:, 2] + t < seat_top + 0.05).all()  # what it touches is the seat, not the back
        # The whole bar inside the bare chair's convex hull.
        assert (hull.find_simplex(h.corners) >= 0).all()
        # The fingers' room beside the bar, at its mid-height: at least 5 mm from any surface.
        side = np.array([[0, s * (h.size[1] / 2 + 0.01), 0] for s in (-1, 1)]) @ R.T + h.pose[:3, 3]
        d = rays.compute_distance(o3d.core.Tensor(side.astype(np.float32))).numpy()
        assert d.min() > 0.005, (h.tag_id, d)


@needs_data
@pytest.mark.parametrize("name", FITTABLE)
def test_reference_chair_tags_look_out_into_free_space(name):
    _, _, mesh, handles = _fitted(name)
    rays = _rays(mesh)  # with the bars: nothing, not even another bar, in front of a tag
    for h in handles:
        n = h.pose[:3, 0]
        origin = h.tag_center + 0.001 * n
        assert _cast(rays, origin, n)[0] > 0.3, h.tag_id
        # The tag is on the bar's outer end, pointing away from the seat's centre.
        assert n @ (h.tag_center - np.mean([k.pose[:3, 3] for k in handles], axis=0)) > 0


@needs_data
@pytest.mark.parametrize("name", FITTABLE)
def test_reference_chair_handles_are_tracked_when_it_is_knocked_over(name):
    from chairprep.perception import CameraIntrinsics, detect_tags, place_on_table, scan
    from chairprep.perception.scene import default_viewpoints

    _, _, mesh, handles = _fitted(name)
    side = trimesh.transformations.rotation_matrix(math.pi / 2, [1, 0, 0])[:3, :3]  # dropped on its left side
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        scene = place_on_table(mesh, side, seed=0)
    up = scene.rotation.T @ [0.0, 0.0, 1.0]
    assert up[2] < 0.9  # it did not roll back onto its legs (it rests on its side or upside down)
    small = CameraIntrinsics(width=160, height=120, fx=150.0, fy=150.0, cx=80.0, cy=60.0)
    frames = scan(scene, default_viewpoints(scene), intrinsics=small)
    seen = {d.tag_id for d in detect_tags(scene, frames, handles, position_noise=0.0, angle_noise=0.0)}
    assert len(seen) >= 2, seen


@needs_data
@pytest.mark.skipif("chair_0892" not in CHAIRS, reason=f"chair_0892 not found in {CALIBRATION}")
def test_unfittable_chair_says_why():
    obj = datasets.load(CALIBRATION)["chair_0892"]
    with pytest.raises(InputError, match=r"cannot fit handle \d \((front|left|back|right)\)"):
        fit_handles(obj.load_mesh(), obj.upright_rotation)


# --------------------------------------------------------------------------------------------
# Bad input
# --------------------------------------------------------------------------------------------


def test_bad_input_raises_input_error():
    chair = generate("four_leg_chair", 0, handles=False).mesh
    with pytest.raises(InputError, match="upright_rotation"):
        fit_handles(chair, np.diag([1.0, 1.0, -1.0]))  # a reflection
    with pytest.raises(InputError, match="upright_rotation"):
        fit_handles(chair, np.eye(2))
    with pytest.raises(InputError, match="scale"):
        fit_handles(chair, np.eye(3), scale=-1.0)
    with pytest.raises(InputError, match="scale"):
        fit_handles(chair, np.eye(3), scale=float("nan"))
    with pytest.raises(InputError, match="mesh"):
        fit_handles("chair.obj", np.eye(3))
    with pytest.raises(InputError, match="NaN"):
        fit_handles((np.full((3, 3), np.nan), [[0, 1, 2]]), np.eye(3))
    with pytest.raises(InputError, match="no seat"):
        fit_handles(trimesh.creation.icosphere(radius=0.2), np.eye(3))
    with pytest.raises(InputError, match="no seat|front"):  # a stool: its seat is its top, no backrest
        fit_handles(generate("stool", 0).mesh, np.eye(3))
    with pytest.raises(InputError, match="no seat|front"):  # upside down: no seat to sit on
        fit_handles(chair, np.diag([1.0, -1.0, -1.0]))
