"""Tests of chairprep.perception: the simulated wrist depth camera, the scene and the reconstruction.

Expectations come from pinhole geometry (where a point must project, what depth a plane at a known
distance has, at which pixels the incidence angle passes a limit), from the documented noise model
(its standard deviation at a depth), from physics facts (a box rests on a face) and from the
ground-truth meshes (the reconstruction is compared with points sampled on the part of the true
surface the cameras could see, found here by casting rays independently of the renderer).
"""

from __future__ import annotations

import functools
import math
import subprocess
import sys

import numpy as np
import pytest
import trimesh
from scipy.spatial import cKDTree

import chairprep
from chairprep.errors import InputError
from chairprep.objects.generate import generate
from chairprep.perception import (
    CameraIntrinsics,
    DepthFrame,
    DepthNoise,
    Reconstruction,
    Scene,
    chamfer_distance,
    look_at,
    place_on_table,
    reconstruct,
    render_depth,
    scan,
    scan_viewpoints,
)
from chairprep.poses import rzyx

import open3d as o3d  # noqa: E402  (a dependency of chairprep)

# A small camera for the unit tests: 160 x 120 pixels, a 56 x 44 degree view.
SMALL = CameraIntrinsics(width=160, height=120, fx=150.0, fy=150.0, cx=80.0, cy=60.0)
EXACT = DepthNoise.none()


def _box(extents, z0=0.0):
    """An axis-aligned box centred at x = y = 0 with its bottom at z0."""
    extents = np.asarray(extents, dtype=np.float64)
    return trimesh.creation.box(extents=extents, transform=trimesh.transformations.translation_matrix(
        [0.0, 0.0, z0 + extents[2] / 2.0]))


def _table(x=1.2, y=0.8, thickness=0.05):
    return _box([x, y, thickness], z0=-thickness)


def _pixel_rays_world(intrinsics, T):
    """(h, w, 3) world directions with unit camera z, computed here from the pinhole model."""
    u, v = np.meshgrid(np.arange(intrinsics.width, dtype=float), np.arange(intrinsics.height, dtype=float))
    d = np.stack([(u - intrinsics.cx) / intrinsics.fx, (v - intrinsics.cy) / intrinsics.fy, np.ones_like(u)], -1)
    return d @ T[:3, :3].T


# --------------------------------------------------------------------------------------------
# Camera geometry
# --------------------------------------------------------------------------------------------


def test_default_intrinsics_are_a_realsense_d435():
    K = CameraIntrinsics().K
    assert CameraIntrinsics.realsense_d435() == CameraIntrinsics()
    assert (CameraIntrinsics().width, CameraIntrinsics().height) == (640, 480)
    assert K[0, 0] == pytest.approx(615, abs=10) and K[1, 1] == pytest.approx(615, abs=10)
    assert K[0, 2] == pytest.approx(320, abs=5) and K[1, 2] == pytest.approx(240, abs=5)
    assert np.array_equal(K[2], [0, 0, 1]) and K[0, 1] == 0 and K[1, 0] == 0


def test_projection_follows_the_pinhole_model():
    cam = CameraIntrinsics(width=640, height=480, fx=600.0, fy=610.0, cx=315.0, cy=245.0)
    u, v, d = cam.project([0.0, 0.0, 0.7])
    assert (u, v, d) == pytest.approx((315.0, 245.0, 0.7))
    points = np.array([[0.1, -0.2, 1.0], [-0.3, 0.05, 2.5], [0.0, 0.4, 0.5]])
    u, v, d = cam.project(points)
    X, Y, Z = points.T
    np.testing.assert_allclose(u, 600.0 * X / Z + 315.0)
    np.testing.assert_allclose(v, 610.0 * Y / Z + 245.0)
    np.testing.assert_allclose(d, Z)
    u, v, d = cam.project([[0.1, 0.1, -1.0]])  # behind the camera
    assert np.isnan(u[0]) and np.isnan(v[0]) and d[0] == -1.0


def test_unproject_and_backproject_invert_project():
    cam = CameraIntrinsics()
    rng = np.random.default_rng(3)
    points = rng.uniform([-0.5, -0.4, 0.3], [0.5, 0.4, 2.5], size=(200, 3))
    np.testing.assert_allclose(cam.unproject(*cam.project(points)), points, atol=1e-12)
    # A depth image with a few known pixels: backproject gives their points, row-major.
    depth = np.zeros(cam.shape)
    pixels = [(10, 20, 0.8), (10, 600, 1.2), (470, 5, 2.0)]  # (row, column, depth)
    for r, c, z in pixels:
        depth[r, c] = z
    expected = [[(c - cam.cx) * z / cam.fx, (r - cam.cy) * z / cam.fy, z] for r, c, z in pixels]
    np.testing.assert_allclose(cam.backproject(depth), expected)
    u, v, d = cam.project(cam.backproject(depth))
    np.testing.assert_allclose(np.stack([v, u, d], 1), pixels, atol=1e-9)


def test_look_at_gives_a_rotation_pointing_its_z_axis_at_the_target():
    eye, target = np.array([0.8, -0.3, 0.9]), np.array([0.1, 0.2, 0.15])
    T = look_at(eye, target)
    R = T[:3, :3]
    np.testing.assert_allclose(R.T @ R, np.eye(3), atol=1e-12)
    assert np.linalg.det(R) == pytest.approx(1.0)
    np.testing.assert_allclose(T[:3, 3], eye)
    np.testing.assert_allclose(R[:, 2], (target - eye) / np.linalg.norm(target - eye), atol=1e-12)
    assert R[:, 1] @ [0, 0, 1] < 0  # image y (down) points down in the world
    assert abs(R[:, 0] @ [0, 0, 1]) < 1e-12  # no roll: image x is horizontal
    # The target projects to the principal point.
    p_cam = R.T @ (target - eye)
    u, v, _ = CameraIntrinsics().project(p_cam)
    assert (u, v) == pytest.approx((320.0, 240.0))
    # Straight down is well defined too.
    T = look_at([0, 0, 1], [0, 0, 0])
    np.testing.assert_allclose(T[:3, 2], [0, 0, -1], atol=1e-12)
    assert np.linalg.det(T[:3, :3]) == pytest.approx(1.0)


def test_scan_viewpoints_surround_the_object_from_above():
    center = np.array([0.1, -0.05, 0.2])
    poses = scan_viewpoints(center, 0.9)
    assert 6 <= len(poses) <= 12
    for T in poses:
        eye = T[:3, 3]
        assert np.linalg.norm(eye - center) == pytest.approx(0.9)
        assert eye[2] > center[2]  # above the object's centre
        np.testing.assert_allclose(T[:3, 2], (center - eye) / 0.9, atol=1e-12)
    azimuths = np.sort([math.atan2(*(T[:3, 3] - center)[[1, 0]]) for T in poses])
    assert np.max(np.diff(np.r_[azimuths, azimuths[0] + 2 * math.pi])) < math.radians(61)  # all around
    with pytest.raises(InputError):
        scan_viewpoints(center, -1.0)
    with pytest.raises(InputError):
        scan_viewpoints(center, 1.0, elevations=[math.pi / 2])
    with pytest.raises(InputError):
        scan_viewpoints(center, 1.0, n_azimuth=0, top=False)


def test_camera_input_is_validated():
    with pytest.raises(InputError):
        CameraIntrinsics(fx=-1.0)
    with pytest.raises(InputError):
        CameraIntrinsics(width=0)
    with pytest.raises(InputError):
        CameraIntrinsics().project(np.zeros((4, 2)))
    with pytest.raises(InputError):
        CameraIntrinsics().backproject(np.zeros((10, 10)))
    with pytest.raises(InputError):
        look_at([0, 0, 1], [0, 0, 1])
    with pytest.raises(InputError):
        DepthNoise(max_incidence=2.0)
    with pytest.raises(InputError):
        DepthNoise(min_depth=3.0, max_depth=1.0)
    with pytest.raises(InputError):
        DepthFrame(depth=np.zeros((10, 10)), intrinsics=SMALL, T_world_camera=np.eye(4))  # wrong shape
    bad = np.eye(4)
    bad[0, 3] = np.nan
    with pytest.raises(InputError):
        DepthFrame(depth=np.zeros(SMALL.shape), intrinsics=SMALL, T_world_camera=bad)  # non-finite pose
    with pytest.raises(InputError):
        render_depth([], SMALL, look_at([0, 0, 1], [0, 0, 0]))


# --------------------------------------------------------------------------------------------
# Rendering and noise
# --------------------------------------------------------------------------------------------


def test_table_seen_from_above_has_its_distance_as_depth_and_misses_are_zero():
    h = 1.5  # the view (1.6 m x 1.2 m at the table) is larger than the 1.2 m x 0.8 m table
    table = _table()
    before = table.vertices.copy()
    T = look_at([0, 0, h], [0, 0, 0])
    frame = render_depth([table], SMALL, T, EXACT)
    np.testing.assert_array_equal(table.vertices, before)  # the caller's mesh is untouched
    assert frame.depth.dtype == np.float32 and frame.depth.shape == SMALL.shape
    # Where each pixel's ray meets the plane z = 0, from the pinhole model and the pose.
    d = _pixel_rays_world(SMALL, T)
    X, Y = h * d[..., 0] / -d[..., 2], h * d[..., 1] / -d[..., 2]
    pixel = h / SMALL.fx  # footprint of a pixel on the table
    inside = (np.abs(X) < 0.6 - pixel) & (np.abs(Y) < 0.4 - pixel)
    outside = (np.abs(X) > 0.6 + pixel) | (np.abs(Y) > 0.4 + pixel)
    assert inside.sum() > 1000 and outside.sum() > 1000
    np.testing.assert_allclose(frame.depth[inside], h, atol=1e-5)
    assert np.all(frame.depth[outside] == 0)
    assert np.all(frame.truth_geometry_id[inside] == 0) and np.all(frame.truth_geometry_id[outside] == -1)
    assert np.all(frame.rgb[outside] == 0) and np.all(frame.rgb[inside].sum(axis=-1) > 0)
    assert not frame.depth.flags.writeable


def test_box_on_table_is_closer_by_its_height():
    h, size = 1.0, np.array([0.3, 0.2, 0.15])
    T = look_at([0, 0, h], [0, 0, 0])
    frame = render_depth([_table(), _box(size)], SMALL, T, EXACT)
    d = _pixel_rays_world(SMALL, T)
    top = h - size[2]
    X, Y = top * d[..., 0] / -d[..., 2], top * d[..., 1] / -d[..., 2]
    pixel = top / SMALL.fx
    on_top = (np.abs(X) < size[0] / 2 - pixel) & (np.abs(Y) < size[1] / 2 - pixel)
    assert on_top.sum() > 500
    np.testing.assert_allclose(frame.depth[on_top], h - size[2], atol=1e-5)
    assert np.all(frame.truth_geometry_id[on_top] == 1)
    table = frame.truth_geometry_id == 0
    np.testing.assert_allclose(frame.depth[table], h, atol=1e-5)
    # Table and object have different colours.
    assert not np.array_equal(frame.rgb[on_top][0], frame.rgb[table][0])


def test_grazing_pixels_are_invalid_past_the_incidence_limit():
    # A low camera looking far across a large plane: incidence grows from ~60 deg at the
    # bottom of the image to 90 deg at the horizon.
    plane = _box([8.0, 8.0, 0.05], z0=-0.05)
    T = look_at([0, 0, 0.3], [0, 2.0, 0])
    noise = DepthNoise(sigma_a=0.0, sigma_b=0.0, edge_dropout=0.0, min_depth=0.0, max_depth=math.inf)
    assert noise.max_incidence == pytest.approx(math.radians(75))
    frame = render_depth([plane], SMALL, T, noise)
    d = _pixel_rays_world(SMALL, T)
    incidence = np.degrees(np.arccos(np.abs(d[..., 2]) / np.linalg.norm(d, axis=-1)))
    hit = frame.truth_geometry_id == 0
    assert np.any(hit & (incidence < 74)) and np.any(hit & (incidence > 76))
    assert np.all(frame.depth[hit & (incidence < 74.5)] > 0)
    assert np.all(frame.depth[hit & (incidence > 75.5)] == 0)
    # Exact depth keeps every hit.
    exact = render_depth([plane], SMALL, T, EXACT)
    assert np.all(exact.depth[hit] > 0)


def test_noise_is_seeded_and_has_the_documented_spread():
    T = look_at([0, 0, 1.0], [0, 0, 0])
    noise = DepthNoise()
    a = render_depth([_table()], SMALL, T, noise, seed=5)
    b = render_depth([_table()], SMALL, T, noise, seed=5)
    c = render_depth([_table()], SMALL, T, noise, seed=6)
    np.testing.assert_array_equal(a.depth, b.depth)
    assert not np.array_equal(a.depth, c.depth)
    only_axial = DepthNoise(edge_dropout=0.0, max_incidence=math.pi / 2)
    for h in (0.6, 1.5):
        frame = render_depth([_table(4.0, 4.0)], CameraIntrinsics(), look_at([0, 0, h], [0, 0, 0]), only_axial, seed=1)
        residual = frame.depth[frame.truth_geometry_id == 0].astype(np.float64) - h
        expected = 0.001 + 0.0025 * h**2  # sigma(z) = a + b z^2 of the documented defaults
        assert residual.std() == pytest.approx(expected, rel=0.10)
        assert abs(residual.mean()) < 5 * expected / math.sqrt(residual.size)


def test_depth_discontinuities_drop_out_with_the_given_probability():
    T = look_at([0, 0, 1.0], [0, 0, 0])
    meshes = [_table(), _box([0.3, 0.2, 0.15])]
    noise = DepthNoise(sigma_a=0.0, sigma_b=0.0, max_incidence=math.pi / 2, edge_dropout=0.5)
    frame = render_depth(meshes, SMALL, T, noise, seed=2)
    ids = render_depth(meshes, SMALL, T, EXACT).truth_geometry_id
    # Pixels whose 3 x 3 neighbourhood sees both the box top and the table (0.15 m apart).
    from scipy import ndimage

    near_box = ndimage.binary_dilation(ids == 1, np.ones((3, 3), bool))
    near_table = ndimage.binary_dilation(ids == 0, np.ones((3, 3), bool))
    edge = near_box & near_table
    invalid = frame.depth == 0
    assert edge.sum() > 200
    assert not np.any(invalid & ~edge)
    assert invalid[edge].mean() == pytest.approx(0.5, abs=0.1)


def test_range_limits_invalidate_too_close_and_too_far():
    close = render_depth([_table()], SMALL, look_at([0, 0, 0.1], [0, 0, 0]), DepthNoise(), seed=0)
    assert np.all(close.depth == 0)  # nearer than 0.15 m
    far = render_depth([_table(8.0, 8.0)], SMALL, look_at([0, 0, 3.5], [0, 0, 0]), DepthNoise(), seed=0)
    assert np.all(far.depth == 0)  # beyond 3 m


# --------------------------------------------------------------------------------------------
# Scene and scan
# --------------------------------------------------------------------------------------------


def test_place_on_table_lets_a_tilted_box_settle_on_a_face():
    size = np.array([0.4, 0.3, 0.2])
    box = _box(size, z0=0.1)
    before = box.vertices.copy()
    scene = place_on_table(box, rotation=rzyx(0.3, 0.5, 0.2), seed=0)
    np.testing.assert_array_equal(box.vertices, before)
    assert isinstance(scene, Scene)
    world = scene.object_world()
    low, high = world.bounds
    assert low[2] == pytest.approx(0.0, abs=0.002)  # on the table, not in or above it
    assert (low[:2] + high[:2]) / 2 == pytest.approx([0.0, 0.0], abs=1e-9)  # centred
    # Resting on a face: one of the box's axes is vertical and its centre is half an extent up.
    axis = int(np.argmax(np.abs(scene.rotation[2])))
    assert abs(scene.rotation[2, axis]) > 0.999
    centre_height = (scene.rotation @ box.bounds.mean(axis=0) + scene.position)[2]
    assert centre_height == pytest.approx(size[axis] / 2, abs=0.003)
    assert high[2] == pytest.approx(size[axis], abs=0.003)
    np.testing.assert_allclose(scene.rotation.T @ scene.rotation, np.eye(3), atol=1e-9)


def test_an_object_larger_than_the_table_is_refused():
    with pytest.raises(InputError, match="does not fit"):
        place_on_table(_box([2.0, 1.5, 0.3]))
    with pytest.raises(InputError):
        place_on_table(_box([0.3, 0.3, 0.3]), table_size=(1.0, -1.0, 0.05))


def test_scan_refuses_a_camera_that_sees_nothing():
    scene = place_on_table(_box([0.3, 0.2, 0.15]))
    up = look_at([0, 0, 1.0], [0, 0, 2.0])  # looking at the sky
    with pytest.raises(InputError, match="sees nothing"):
        scan(scene, viewpoints=[look_at([0.5, 0, 0.5], [0, 0, 0.07]), up], intrinsics=SMALL)
    with pytest.raises(InputError):
        scan(scene, viewpoints=[])
    with pytest.raises(InputError):
        scan(scene, viewpoints=[np.eye(3)])


def test_scan_is_seeded_per_view():
    scene = place_on_table(_box([0.3, 0.2, 0.15]))
    pose = look_at([0.6, 0.2, 0.5], [0, 0, 0.07])
    a = scan(scene, viewpoints=[pose, pose], intrinsics=SMALL, seed=4)
    b = scan(scene, viewpoints=[pose, pose], intrinsics=SMALL, seed=4)
    c = scan(scene, viewpoints=[pose], intrinsics=SMALL, seed=5)
    np.testing.assert_array_equal(a[0].depth, b[0].depth)
    assert not np.array_equal(a[0].depth, a[1].depth)  # views get their own noise
    assert not np.array_equal(a[0].depth, c[0].depth)
    assert np.any(a[0].truth_geometry_id == 0) and np.any(a[0].truth_geometry_id == 1)  # table and object


# --------------------------------------------------------------------------------------------
# Reconstruction
# --------------------------------------------------------------------------------------------


def _visible_surface(scene, frames, n=60_000, seed=0):
    """Points sampled on the object's true surface that some camera sees: in its image, in range,
    not hidden (the first hit of the ray towards the point is the point) and at an incidence
    below the noise model's 75 degrees; and higher than the table margin (6 mm) the
    reconstruction cuts with the table. The bottom face, on the table, is never seen."""
    mesh = scene.object_world()
    points, faces = trimesh.sample.sample_surface(mesh, n, seed=seed)
    normals = mesh.face_normals[faces]
    rays = o3d.t.geometry.RaycastingScene()
    for m in scene.meshes_world():
        rays.add_triangles(o3d.core.Tensor(m.vertices.astype(np.float32)), o3d.core.Tensor(m.faces.astype(np.uint32)))
    seen = np.zeros(len(points), dtype=bool)
    for f in frames:
        T = f.T_world_camera
        offset = points - T[:3, 3]
        distance = np.linalg.norm(offset, axis=1)
        direction = offset / distance[:, None]
        u, v, z = f.intrinsics.project(offset @ T[:3, :3])
        ok = (z > 0.15) & (z < 3.0) & (u >= 0) & (v >= 0)
        ok &= (u <= f.intrinsics.width - 1) & (v <= f.intrinsics.height - 1)
        ok &= np.abs(np.einsum("ij,ij->i", normals, direction)) > math.cos(math.radians(75))
        cast = np.concatenate([np.broadcast_to(T[:3, 3], offset.shape), direction], axis=1).astype(np.float32)
        t_hit = rays.cast_rays(o3d.core.Tensor(cast))["t_hit"].numpy()
        seen |= ok & (np.abs(t_hit - distance) < 1e-3)
    return points[seen & (points[:, 2] > 0.006)], mesh


@functools.lru_cache(maxsize=None)
def _scanned(kind):
    """A generated object of ``kind`` (seed 0) on the table, its default scan and reconstruction."""
    obj = generate(kind, 0)
    scene = place_on_table(obj.mesh)
    frames = scan(scene, seed=0)
    return obj, scene, frames, reconstruct(frames)


@pytest.fixture(params=["box", "four_leg_chair"])
def reconstructed(request):
    return _scanned(request.param)


def test_reconstruction_matches_the_visible_true_surface(reconstructed):
    """Chamfer distance to the visible true surface (symmetric mean, larger directed p95):
    measured 1.90 mm mean (3.48 mm p95) for the box and 1.87 mm (3.42 mm) for the chair, with
    ~5 mm voxels and RealSense-like noise, within 0.25 mm over other object and scan seeds;
    asserted mean < 4 mm and p95 < 8 mm."""
    obj, scene, frames, rec = reconstructed
    assert isinstance(rec, Reconstruction)
    truth, mesh = _visible_surface(scene, frames)
    mean, p95 = chamfer_distance(rec.points, truth)
    assert mean < 0.004, f"{obj.name}: Chamfer mean {mean * 1000:.2f} mm"
    assert p95 < 0.008, f"{obj.name}: Chamfer p95 {p95 * 1000:.2f} mm"
    # Nothing far from the object survives: no table, no noise blobs.
    dense = trimesh.sample.sample_surface(mesh, 200_000, seed=1)[0]
    assert cKDTree(dense).query(rec.points)[0].max() < 0.02
    assert np.allclose(rec.points, rec.mesh.vertices)
    assert set(rec.timings) >= {"filter", "table", "fuse", "extract", "segment", "total"}


def test_reconstruction_removes_the_table(reconstructed):
    obj, scene, frames, rec = reconstructed
    assert rec.points[:, 2].min() > -0.002
    # Only the object's foot is near the table: every reconstructed point within 1 cm of the
    # table lies inside the object's footprint (plus a few mm).
    low, high = scene.object_bounds()
    near = rec.points[rec.points[:, 2] < 0.01]
    assert np.all((near[:, :2] > low[:2] - 0.005) & (near[:, :2] < high[:2] + 0.005))
    # The table plane is estimated, and is the world's z = 0.
    a, b, c, d = rec.table_plane
    assert np.linalg.norm([a, b, c]) == pytest.approx(1.0)
    assert math.degrees(math.acos(c)) < 0.5 and abs(d / c) < 0.001
    # The reconstruction reaches from just above the table to the object's top.
    assert rec.points[:, 2].min() < 0.012
    assert rec.points[:, 2].max() == pytest.approx(high[2], abs=0.006)


def test_stable_pose_imagination_runs_on_a_reconstructed_box():
    obj, scene, frames, rec = _scanned("box")
    with pytest.warns(UserWarning, match="not watertight"):
        mesh = chairprep.load_mesh(rec.mesh)
    # The open bottom is filled in by the voxel fill: the volume is that of the box, less the
    # 6 mm slice cut with the table.
    size = np.sort(obj.mesh.extents)
    assert mesh.mass_properties.volume == pytest.approx(np.prod(size), rel=0.10)
    result = chairprep.imagine_stable_poses(mesh, n_pitch=6, n_roll=6, threads=1)
    assert result.n_settled >= 30
    # Every resting pose is on a face: the centre of mass at half an extent of the true box.
    for pose in result:
        assert np.min(np.abs(pose.com_height - size / 2)) < 0.01, pose.com_height
    assert np.min(np.abs([p.com_height for p in result] - size[0] / 2)) < 0.01  # its largest face down
    assert result[0].probability > 0.25


def test_reconstruction_is_reproducible():
    obj, scene, frames, rec = _scanned("four_leg_chair")
    again = reconstruct(frames)
    np.testing.assert_array_equal(again.mesh.vertices, rec.mesh.vertices)
    np.testing.assert_array_equal(again.mesh.faces, rec.mesh.faces)
    np.testing.assert_array_equal(again.table_plane, rec.table_plane)


def test_reconstruct_refuses_bad_frames():
    with pytest.raises(InputError, match="empty"):
        reconstruct([])
    blank = DepthFrame(depth=np.zeros(SMALL.shape), intrinsics=SMALL, T_world_camera=look_at([0, 0, 1], [0, 0, 0]))
    with pytest.raises(InputError, match="no valid depth"):
        reconstruct([blank, blank])
    with pytest.raises(InputError):
        reconstruct([np.zeros(SMALL.shape)])
    scene = place_on_table(_box([0.3, 0.2, 0.15]))
    small = scan(scene, viewpoints=[look_at([0.5, 0, 0.5], [0, 0, 0.07])], intrinsics=SMALL)[0]
    other = CameraIntrinsics(width=80, height=60, fx=75.0, fy=75.0, cx=40.0, cy=30.0)
    big = scan(scene, viewpoints=[look_at([-0.5, 0, 0.5], [0, 0, 0.07])], intrinsics=other)[0]
    with pytest.raises(InputError, match="same camera resolution"):
        reconstruct([small, big])
    with pytest.raises(InputError):
        reconstruct([small], min_views=0)
    with pytest.raises(InputError):
        chamfer_distance(np.zeros((0, 3)), np.zeros((4, 3)))
    with pytest.raises(InputError):
        chamfer_distance(np.zeros((4, 2)), np.zeros((4, 3)))


def test_chamfer_distance_of_known_sets():
    a = np.array([[0.0, 0, 0], [1.0, 0, 0]])
    b = np.array([[0.0, 0.1, 0], [1.0, 0, 0], [1.0, 0.3, 0]])
    mean, p95 = chamfer_distance(a, b)
    # a -> b: 0.1, 0 (mean 0.05); b -> a: 0.1, 0, 0.3 (mean 0.1333).
    assert mean == pytest.approx((0.05 + 0.4 / 3) / 2)
    assert p95 == pytest.approx(np.percentile([0.1, 0.0, 0.3], 95))
    assert chamfer_distance(a, a) == (0.0, 0.0)


def test_voxel_block_grid_fuses_a_single_frame():
    """Regression guard on Open3D: one synthetic frame integrated into a VoxelBlockGrid gives a
    surface (open3d 0.20's legacy ScalableTSDFVolume gives none; its VoxelBlockGrid keeps voxels
    whose weight is strictly above the threshold)."""
    scene = place_on_table(_box([0.3, 0.2, 0.15]))
    frame = scan(scene, viewpoints=[look_at([0.5, 0.1, 0.5], [0, 0, 0.07])], noise=EXACT)[0]
    grid = o3d.t.geometry.VoxelBlockGrid(("tsdf", "weight"), (o3d.core.float32, o3d.core.float32), ((1), (1)),
                                         0.005, 8, 20_000)
    depth = o3d.t.geometry.Image(o3d.core.Tensor(np.ascontiguousarray(frame.depth)))
    K = o3d.core.Tensor(frame.intrinsics.K)
    E = o3d.core.Tensor(frame.T_camera_world)
    blocks = grid.compute_unique_block_coordinates(depth, K, E, 1.0, 3.0, 4.0)
    grid.integrate(blocks, depth, K, E, 1.0, 3.0, 4.0)
    mesh = grid.extract_triangle_mesh(weight_threshold=0.5)
    assert mesh.vertex.positions.shape[0] > 1000
    # And through the pipeline: one view, min_views=1, gives the box's seen surface.
    rec = reconstruct([frame], min_views=1)
    assert len(rec.mesh.faces) > 100
    assert rec.points[:, 2].max() == pytest.approx(0.15, abs=0.006)


def test_importing_perception_does_not_import_open3d():
    code = ("import sys, chairprep.perception as p; "
            "assert 'open3d' not in sys.modules, 'open3d imported'; print(sorted(p.__all__))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    for name in ("scan", "place_on_table", "reconstruct", "render_depth", "CameraIntrinsics", "DepthNoise",
                 "DepthFrame", "Scene", "scan_viewpoints", "look_at", "chamfer_distance", "Reconstruction"):
        assert f"'{name}'" in out.stdout
