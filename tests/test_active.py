"""Tests of active scanning: next best pose, simulated tag detection, ICP, and the whole pipeline.

Expectations come from geometry (a flip is d_pcp = pi; a tag seen head-on is visible, one behind
the table is not), from the documented noise model of the tag detector (Gaussian errors of given
standard deviations), from known rigid transforms, and from the ground truth of the scene (the
true motion of the object between the scans, the true surface the models should cover).
"""

from __future__ import annotations

import functools
import math
import warnings

import numpy as np
import pytest
import trimesh
from scipy.spatial import cKDTree
from scipy.spatial.transform import Rotation

import chairprep
from chairprep.errors import InputError
from chairprep.imagination import StablePose
from chairprep.objects.generate import generate
from chairprep.perception import (
    ActiveReconstruction,
    CameraIntrinsics,
    TagDetection,
    active_reconstruction,
    chamfer_distance,
    coverage,
    detect_tags,
    exterior_surface_samples,
    fuse_scans,
    global_estimate,
    look_at,
    next_best_pose,
    place_on_table,
    register,
    scan,
    scan_viewpoints,
    transform_error,
)
from chairprep.perception.active import tag_transform
from chairprep.perception.camera import _inverse
from chairprep.perception.tags import tag_pose_in_object
from chairprep.poses import functional_pose_correct, perceptible_difference, rzyx

SMALL = CameraIntrinsics(width=160, height=120, fx=150.0, fy=150.0, cx=80.0, cy=60.0)
FLIP = rzyx(0.0, math.pi, 0.0)


@functools.lru_cache(maxsize=None)
def _chair():
    return generate("four_leg_chair", 0)


def _pose(R, probability):
    """A hand-made stable pose with rotation R (object frame -> world)."""
    R = np.asarray(R, dtype=np.float64)
    return StablePose(rotation=R, position=np.zeros(3), representative_rotation=R, pitch=0.0, roll=0.0,
                      height=0.0, com_height=0.1, count=1, probability=probability, uniform_probability=probability)


# --------------------------------------------------------------------------------------------
# Next best pose
# --------------------------------------------------------------------------------------------


def test_next_best_pose_picks_the_flip():
    poses = [_pose(np.eye(3), 0.5), _pose(rzyx(0.0, math.pi / 2, 0.0), 0.3), _pose(FLIP, 0.2)]
    index, d = next_best_pose(poses, np.eye(3))
    assert index == 2 and d == pytest.approx(math.pi, abs=1e-6)
    # From upside down, the upright pose is the flip; a yaw of the current pose changes nothing.
    index, d = next_best_pose(poses, rzyx(0.7, math.pi, 0.0))
    assert index == 0 and d == pytest.approx(math.pi, abs=1e-6)
    # Ties (d_pcp within the coset tolerance) go to the more probable pose.
    tied = [_pose(rzyx(0.0, math.pi - 0.01, 0.0), 0.1), _pose(rzyx(0.3, 0.0, math.pi), 0.4), _pose(np.eye(3), 0.5)]
    index, d = next_best_pose(tied)
    assert index == 1 and d == pytest.approx(math.pi, abs=1e-6)
    assert next_best_pose(tied, tolerance=0.0)[0] == 1  # the larger d_pcp anyway
    assert next_best_pose([_pose(rzyx(0.0, math.pi - 0.2, 0.0), 0.9), _pose(FLIP, 0.1)])[0] == 1  # not a tie


def test_next_best_pose_refuses_bad_input():
    with pytest.raises(InputError, match="empty"):
        next_best_pose([])
    with pytest.raises(InputError):
        next_best_pose([_pose(np.eye(3), 1.0)], np.ones((3, 3)))
    with pytest.raises(InputError):
        next_best_pose([object()])
    with pytest.raises(InputError):
        next_best_pose(42)


# --------------------------------------------------------------------------------------------
# Tags
# --------------------------------------------------------------------------------------------


@functools.lru_cache(maxsize=None)
def _chair_scene(flipped: bool):
    return place_on_table(_chair().mesh, FLIP if flipped else None)


def _true_tags(scene, handles):
    return {h.tag_id: scene.T_world_object @ tag_pose_in_object(h) for h in handles}


def test_tag_pose_is_the_centre_of_the_bars_outer_end_face():
    scene = _chair_scene(False)
    centre = scene.object_bounds().mean(axis=0)
    for h in _chair().handles:
        T = scene.T_world_object @ tag_pose_in_object(h)
        np.testing.assert_allclose(T[:3, 3], scene.rotation @ h.tag_center + scene.position, atol=1e-12)
        np.testing.assert_allclose(T[:3, 2], scene.rotation @ h.pose[:3, 0], atol=1e-12)  # normal along the bar
        np.testing.assert_allclose(T[:3, :3] @ T[:3, :3].T, np.eye(3), atol=1e-12)
        # Upright, the tag faces sideways, away from the seat's centre.
        assert abs(T[2, 2]) < 1e-3 and T[:2, 2] @ (T[:2, 3] - centre[:2]) > 0  # (physics settles it within 1e-5 rad)


def test_a_tag_facing_the_camera_is_detected_within_the_noise():
    scene = _chair_scene(True)  # upside down, tilted by the back: the tags face out to the sides
    handles = _chair().handles
    truth = _true_tags(scene, handles)
    # Cameras 0.5 m out along each tag's normal, and 25 and 45 degrees off it on four sides,
    # all looking at the tag (those that would be under the table top left out).
    views, targets, head_on = [], [], []
    for tag_id, T in truth.items():
        c, n = T[:3, 3], T[:3, 2]
        u = np.cross(n, [0.0, 0.0, 1.0]) if abs(n[2]) < 0.9 else np.cross(n, [0.0, 1.0, 0.0])
        u /= np.linalg.norm(u)
        v = np.cross(n, u)
        for tilt, azimuth in [(0.0, 0.0)] + [(t, a) for t in (25.0, 45.0) for a in (0.0, 90.0, 180.0, 270.0)]:
            t, a = math.radians(tilt), math.radians(azimuth)
            direction = math.cos(t) * n + math.sin(t) * (math.cos(a) * u + math.sin(a) * v)
            eye = c + 0.5 * direction
            if eye[2] < 0.05:
                continue
            if tilt == 0.0:
                head_on.append(len(views))
            views.append(look_at(eye, c))
            targets.append(tag_id)
    frames = scan(scene, views, intrinsics=SMALL)
    exact = detect_tags(scene, frames, handles, position_noise=0.0, angle_noise=0.0)
    assert {d.tag_id for d in exact} == set(truth)
    seen = {(d.frame_index, d.tag_id) for d in exact}
    assert len(head_on) >= 3  # a tag of the tilted chair faces the table: no head-on view of it
    assert all((i, targets[i]) in seen for i in head_on)  # every tag seen head-on
    for d in exact:
        np.testing.assert_allclose(d.T_world_tag, truth[d.tag_id], atol=1e-12)
    noisy = detect_tags(scene, frames, handles, seed=3)
    assert [(d.frame_index, d.tag_id) for d in noisy] == [(d.frame_index, d.tag_id) for d in exact]
    assert len(noisy) >= 20 and all(isinstance(d, TagDetection) for d in noisy)
    dp = np.array([np.linalg.norm(d.position - truth[d.tag_id][:3, 3]) for d in noisy])
    da = np.array([Rotation.from_matrix(d.T_world_tag[:3, :3] @ truth[d.tag_id][:3, :3].T).magnitude()
                   for d in noisy])
    # 3-D Gaussian errors of sigma per axis: |error| has mean sqrt(8/pi) sigma = 1.6 sigma and
    # essentially never exceeds 5 sigma.
    sigma_p, sigma_a = 0.002, math.radians(1.0)
    assert dp.max() < 5 * sigma_p and 1.2 * sigma_p < dp.mean() < 2.0 * sigma_p
    assert da.max() < 5 * sigma_a and 1.2 * sigma_a < da.mean() < 2.0 * sigma_a
    # Seeded.
    again = detect_tags(scene, frames, handles, seed=3)
    other = detect_tags(scene, frames, handles, seed=4)
    assert all(np.array_equal(a.T_world_tag, b.T_world_tag) for a, b in zip(noisy, again))
    assert not all(np.array_equal(a.T_world_tag, b.T_world_tag) for a, b in zip(noisy, other))


def test_a_tag_occluded_turned_away_or_out_of_view_is_not_detected():
    handles = _chair().handles
    upright = _chair_scene(False)
    tag = _true_tags(upright, handles)[0]
    c = tag[:3, 3]
    # Head-on from below, but the table top is between the camera and the tag.
    below = look_at(c - np.array([0.0, 0.0, 0.5]), c)
    # From above the seat: the tag faces the other way (and the seat hides it).
    above = look_at(c + np.array([0.1, 0.0, 0.6]), c)
    frames = scan(upright, [below, above], intrinsics=SMALL)
    assert detect_tags(upright, frames, handles, position_noise=0.0, angle_noise=0.0) == ()
    # Upside down, a camera 45 degrees off a tag's normal sees it, unless max_view_angle is smaller.
    flipped = _chair_scene(True)
    tag = _true_tags(flipped, handles)[1]
    c, n = tag[:3, 3], tag[:3, 2]
    side = np.cross(n, [0.0, 0.0, 1.0])
    side /= np.linalg.norm(side)
    oblique = look_at(c + 0.5 * (n + side) / math.sqrt(2.0), c)
    away = look_at([0.55, -0.3, 0.4], [0.45, -0.35, 0.0])  # at a corner of the table
    u, v, _ = SMALL.project(away[:3, :3].T @ (c - away[:3, 3]))
    assert not (0 <= u < SMALL.width and 0 <= v < SMALL.height)  # the tag is out of its view
    frames = scan(flipped, [oblique, away], intrinsics=SMALL)
    seen = detect_tags(flipped, frames, handles)
    assert 1 in {d.tag_id for d in seen if d.frame_index == 0}
    assert not any(d.frame_index == 1 for d in seen)
    narrow = detect_tags(flipped, frames, handles, max_view_angle=math.radians(40))
    assert 1 not in {d.tag_id for d in narrow if d.frame_index == 0}
    # No handles, no detections; bad input is refused.
    assert detect_tags(flipped, frames, ()) == ()
    with pytest.raises(InputError):
        detect_tags(flipped, frames, [handles[0], handles[0]])  # one tag id twice
    with pytest.raises(InputError):
        detect_tags("scene", frames, handles)
    with pytest.raises(InputError):
        detect_tags(flipped, frames, handles, max_view_angle=0.0)


def test_tag_transform_recovers_the_motion_between_two_scenes():
    handles = _chair().handles
    a = place_on_table(_chair().mesh, rzyx(0.3, 0.0, math.pi / 2))
    b = place_on_table(_chair().mesh, rzyx(0.3, 0.0, -math.pi / 2))
    views = scan_viewpoints((0.0, 0.0, 0.15), 0.9)
    da = detect_tags(a, scan(a, views, intrinsics=SMALL), handles, position_noise=0.0, angle_noise=0.0)
    db = detect_tags(b, scan(b, views, intrinsics=SMALL), handles, position_noise=0.0, angle_noise=0.0)
    assert {d.tag_id for d in da} & {d.tag_id for d in db}  # the side-lying chair shows its tags in both
    T_true = b.T_world_object @ _inverse(a.T_world_object)
    np.testing.assert_allclose(tag_transform(da, db), T_true, atol=1e-9)
    assert tag_transform(da, ()) is None


# --------------------------------------------------------------------------------------------
# Registration
# --------------------------------------------------------------------------------------------


@pytest.mark.parametrize("with_normals", [False, True])
def test_icp_recovers_a_known_transform(with_normals):
    mesh = _chair().mesh
    source, source_faces = trimesh.sample.sample_surface(mesh, 20_000, seed=0)
    target, target_faces = trimesh.sample.sample_surface(mesh, 20_000, seed=1)  # other samples
    T = np.eye(4)
    T[:3, :3] = Rotation.from_rotvec(math.radians(8.0) * np.array([1.0, -2.0, 0.5]) / math.sqrt(5.25)).as_matrix()
    T[:3, 3] = [0.024, -0.02, 0.026]  # 4 cm
    rng = np.random.default_rng(0)
    target = target @ T[:3, :3].T + T[:3, 3] + rng.normal(0.0, 0.001, target.shape)
    kwargs = {}
    if with_normals:
        kwargs = dict(source_normals=mesh.face_normals[source_faces],
                      target_normals=mesh.face_normals[target_faces] @ T[:3, :3].T)
    before = source.copy()
    result = register(source, target, **kwargs)
    np.testing.assert_array_equal(source, before)
    t_err, r_err = transform_error(result.transform, T, source)
    assert t_err < 0.005 and math.degrees(r_err) < 1.0, (t_err, math.degrees(r_err))
    assert result.fitness > 0.9 and result.inlier_rmse < 0.004
    assert not result.transform.flags.writeable
    # Repeatable to the bit: the physics downstream would turn the last bits into other sittings.
    np.testing.assert_array_equal(register(source, target, **kwargs).transform, result.transform)
    # From this far guess with only a fine level, plain ICP cannot get there: the levels matter.
    # (With normals, the fine level alone sometimes does: pairs facing away are rejected.)
    if not with_normals:
        try:
            coarse_free = register(source, target, voxel_sizes=[0.004])
        except InputError:  # no point pairs within reach at all
            pass
        else:
            assert transform_error(coarse_free.transform, T, source)[0] > 0.005


def test_global_estimate_finds_a_large_motion_with_no_guess():
    # A chair turned 150 degrees about a tilted axis and moved 30 cm: far outside what ICP from
    # the identity can pull in; the global estimate gets close enough for ICP to finish, within
    # the same 5 mm / 1 degree as from a good guess.
    mesh = _chair().mesh
    source, source_faces = trimesh.sample.sample_surface(mesh, 20_000, seed=0)
    target, target_faces = trimesh.sample.sample_surface(mesh, 20_000, seed=1)
    T = np.eye(4)
    T[:3, :3] = Rotation.from_rotvec(math.radians(150.0) * np.array([0.3, 1.0, 0.2]) / math.sqrt(1.13)).as_matrix()
    T[:3, 3] = [0.3, -0.1, 0.05]
    rng = np.random.default_rng(0)
    target = target @ T[:3, :3].T + T[:3, 3] + rng.normal(0.0, 0.001, target.shape)
    normals = dict(source_normals=mesh.face_normals[source_faces],
                   target_normals=mesh.face_normals[target_faces] @ T[:3, :3].T)
    before = source.copy()
    estimate, fitness = global_estimate(source, target, seed=0, **normals)
    np.testing.assert_array_equal(source, before)
    t_err, r_err = transform_error(estimate, T, source)
    assert t_err < 0.03 and math.degrees(r_err) < 5.0, (t_err, math.degrees(r_err))
    assert 0.5 < fitness <= 1.0
    refined = register(source, target, estimate, **normals)
    t_err, r_err = transform_error(refined.transform, T, source)
    assert t_err < 0.005 and math.degrees(r_err) < 1.0, (t_err, math.degrees(r_err))
    # Seeded: the same clouds and seed give the same estimate.
    again, _ = global_estimate(source, target, seed=0, **normals)
    np.testing.assert_array_equal(again, estimate)
    with pytest.raises(InputError, match="both"):
        global_estimate(source, target, source_normals=normals["source_normals"])
    with pytest.raises(InputError, match="voxel_size"):
        global_estimate(source, target, voxel_size=-1.0)
    with pytest.raises(InputError, match="seed"):
        global_estimate(source, target, seed=-3)


def test_register_refuses_bad_input():
    p = np.random.default_rng(0).uniform(size=(100, 3))
    with pytest.raises(InputError):
        register(p[:5], p)
    with pytest.raises(InputError):
        register(p, p, np.ones((4, 4)))
    with pytest.raises(InputError, match="both"):
        register(p, p, source_normals=p)
    with pytest.raises(InputError):
        register(p, p, source_normals=p[:10], target_normals=p)
    with pytest.raises(InputError):
        register(p, p, voxel_sizes=[])
    with pytest.raises(InputError):
        register(p, p, voxel_sizes=[0.1, 0.05], max_iterations=[10])
    with pytest.raises(InputError):
        register(p, np.full((100, 3), np.nan))


# --------------------------------------------------------------------------------------------
# The pipeline: an overturned chair
# --------------------------------------------------------------------------------------------


@functools.lru_cache(maxsize=None)
def _overturned():
    obj = _chair()
    result = active_reconstruction(obj.mesh, FLIP, handles=obj.handles, seed=0)
    truth = exterior_surface_samples(result.scenes[0].object_world(), 40_000)
    return obj, result, truth


def _to_mesh_frame(scene, points):
    T = _inverse(scene.T_world_object)
    return np.asarray(points) @ T[:3, :3].T + T[:3, 3]


def test_an_overturned_chair_rests_on_its_seat_front_and_back_top():
    obj, result, _ = _overturned()
    scene = result.scenes[0]
    # Upside down, tilted by the backrest: the seat's normal (mesh +z) points down, 25-45 deg off vertical.
    tilt = math.degrees(math.acos(-scene.rotation[2, 2]))
    assert 25.0 < tilt < 45.0
    world = scene.object_world().vertices
    low = _to_mesh_frame(scene, world[world[:, 2] < 0.003])
    h = obj.seat_height
    assert np.any((np.abs(low[:, 2] - h) < 0.002) & (low[:, 0] > 0))  # the seat's top front edge
    assert np.any(low[:, 2] > obj.mesh.bounds[1, 2] - 0.002)  # the top of the backrest
    assert not np.any(np.abs(low[:, 2]) < 0.01)  # and not its legs


def test_active_scan_turns_the_chair_upright_and_registers_the_scans():
    obj, result, _ = _overturned()
    assert isinstance(result, ActiveReconstruction)
    assert result.d_pcp > 2.5  # nearly a flip: the incomplete model's upright pose
    pose = result.stable_poses[result.next_pose_index]
    assert result.d_pcp == pytest.approx(perceptible_difference(np.eye(3), pose.rotation))
    assert result.scenes[1].rotation[2, 2] > 0.99  # the true chair settled upright
    np.testing.assert_allclose(result.drop_rotation, pose.rotation @ result.scenes[0].rotation, atol=1e-12)
    # The tags on the bars' outer ends are seen in both scans, upside down and upright: they
    # give the first estimate, within the detector's noise.
    assert len(result.detections[0]) > 0 and len(result.detections[1]) > 0
    assert result.tag_estimate is not None and result.guess_source == "tags"
    t_tag, r_tag = result.tag_error()
    assert t_tag < 0.005 and math.degrees(r_tag) < 2.0
    T_true = result.scenes[1].T_world_object @ _inverse(result.scenes[0].T_world_object)
    np.testing.assert_allclose(result.T_true, T_true, atol=1e-12)
    t_err, r_err = result.registration_error()
    assert t_err < 0.005 and math.degrees(r_err) < 1.0, (t_err * 1000, math.degrees(r_err))
    assert set(result.timings) >= {"scan_1", "reconstruct_1", "stable_poses", "scan_2", "registration", "fusion",
                                   "total"}
    assert len(result.frames) == 2 and all(len(f) == 10 for f in result.frames)


def test_the_complete_model_has_the_seat_the_table_hid():
    obj, result, truth = _overturned()
    scene = result.scenes[0]
    h, d, w = obj.seat_height, obj.params["seat_depth"], obj.params["seat_width"]

    def on_seat_top(points_world, tolerance):
        m = _to_mesh_frame(scene, points_world)
        return ((np.abs(m[:, 2] - h) < tolerance) & (m[:, 0] > -d / 2 + 0.03) & (m[:, 0] < d / 2 - 0.02)
                & (np.abs(m[:, 1]) < w / 2 - 0.02))

    seat = truth[on_seat_top(truth, 1e-4)]
    assert len(seat) > 1000
    # The first scan saw nothing of the seat's top, which faced the table; the second did.
    assert on_seat_top(result.initial.points, 0.003).sum() == 0
    assert coverage(result.complete.points, seat) > 0.9
    # Over the whole surface (measured 0.68 and 0.99):
    before, after = coverage(result.initial.points, truth), coverage(result.complete.points, truth)
    assert after > 0.9 and after - before > 0.2, (before, after)
    # The complete model is in the first scan's world frame, on the true surface.
    mean, p95 = chamfer_distance(result.complete.points, truth)
    assert mean < 0.003 and p95 < 0.006, (mean, p95)
    dense = trimesh.sample.sample_surface(scene.object_world(), 200_000, seed=2)[0]
    assert cKDTree(dense).query(result.complete.points)[0].max() < 0.02
    np.testing.assert_array_equal(result.complete.table_plane, result.initial.table_plane)


def test_imagination_on_the_complete_model_finds_the_true_functional_pose():
    """Imagination on the complete model and on the true mesh, both in the first scan's world
    frame, give the same functional pose, and it is the chair's true upright pose."""
    obj, result, _ = _overturned()
    scene = result.scenes[0]
    with pytest.warns(UserWarning, match="not watertight"):  # the complete model is still open in places
        mine = chairprep.imagine(result.complete.mesh, seed=0)
    true = chairprep.imagine(scene.object_world(), seed=0)
    assert mine.is_chair and true.is_chair
    a, b = mine.functional_pose, true.functional_pose
    # The same pose: the same up direction in the object and the same height. (Not the authors'
    # test between the two predictions: its "rotation about the vertical" axis test is
    # ill-conditioned for two nearly equal poses; measured, a 1.2 deg yaw with a 0.25 deg tilt
    # between them fails it.)
    up_a, up_b = a.rotation.T @ [0.0, 0.0, 1.0], b.rotation.T @ [0.0, 0.0, 1.0]
    assert np.degrees(np.arccos(np.clip(up_a @ up_b, -1.0, 1.0))) < 1.0
    assert abs(a.height - b.height) < 0.01
    # The annotation: upright is the identity of the mesh frame, so world-1 coordinates go upright
    # by the inverse of the first pose; the world-1 origin is then at height (-R^T p)_z.
    R_ann, z_ann = scene.rotation.T, float((-scene.rotation.T @ scene.position)[2])
    assert functional_pose_correct(b.rotation, b.height, R_ann, z_ann)
    assert functional_pose_correct(a.rotation, a.height, R_ann, z_ann)


# --------------------------------------------------------------------------------------------
# The pipeline: a box turned over, no tags
# --------------------------------------------------------------------------------------------


def test_a_box_without_tags_is_turned_over_and_completed():
    box = trimesh.creation.box(extents=[0.3, 0.2, 0.15])
    before = box.vertices.copy()
    views = scan_viewpoints((0.0, 0.0, 0.1), 0.7, n_azimuth=(4, 3))
    result = active_reconstruction(box, rzyx(0.0, 0.1, 0.05), handles=(), seed=3, viewpoints=views,
                                   stable_pose_kwargs={"n_pitch": 8, "n_roll": 8})
    np.testing.assert_array_equal(box.vertices, before)
    assert result.stable_poses.n_drops == 64 and len(result.frames[0]) == len(result.frames[1]) == 7
    assert result.d_pcp == pytest.approx(math.pi, abs=0.05)
    assert result.detections == ((), ()) and result.guess_source == "commanded"
    # Only the sides are seen in both scans, so nothing the scans share fixes the box's height:
    # it comes from the commanded pose, with whatever the reconstructions' edges add (measured
    # 0.1 mm here, 1-4 mm in other runs).
    t_err, r_err = result.registration_error()
    assert t_err < 0.005 and math.degrees(r_err) < 0.5, (t_err * 1000, math.degrees(r_err))
    truth = exterior_surface_samples(result.scenes[0].object_world(), 20_000)
    bottom = truth[truth[:, 2] < 1e-4]  # the face on the table in the first scan
    top = truth[truth[:, 2] > 0.15 - 1e-4]  # on the table in the second
    assert coverage(result.initial.points, bottom) == 0.0
    assert coverage(result.complete.points, bottom) > 0.9
    assert coverage(result.complete.points, top) > 0.9  # not cut with the second scan's table
    assert coverage(result.complete.points, truth) > 0.95


def test_active_reconstruction_refuses_bad_input():
    box = trimesh.creation.box(extents=[0.3, 0.2, 0.15])
    with pytest.raises(InputError):
        active_reconstruction(box, np.diag([1.0, 1.0, 2.0]))
    with pytest.raises(InputError):
        active_reconstruction(box, np.eye(4))
    with pytest.raises(InputError):
        active_reconstruction(box, -np.eye(3))  # a reflection
    with pytest.raises(InputError):
        active_reconstruction(box, seed=-1)
    with pytest.raises(InputError):
        active_reconstruction(box, handles=[_chair().handles[0]] * 2)
    with pytest.raises(InputError):
        active_reconstruction(box, handles=[object()])
    with pytest.raises(InputError):
        active_reconstruction(box, stable_pose_kwargs={"drop_rotations": [np.eye(3)]})
    with pytest.raises(InputError):
        active_reconstruction(box, noise="loud")


def test_fuse_scans_refuses_bad_input():
    with pytest.raises(InputError):
        fuse_scans([], [])
    frame = scan(place_on_table(trimesh.creation.box(extents=[0.3, 0.2, 0.15])),
                 [look_at([0.5, 0.0, 0.5], [0.0, 0.0, 0.07])], intrinsics=SMALL)[0]
    with pytest.raises(InputError, match="one per scan"):
        fuse_scans([[frame]], [np.eye(4), np.eye(4)])
    with pytest.raises(InputError):
        fuse_scans([frame], [np.eye(4)])
    with pytest.raises(InputError):
        fuse_scans([[frame]], [np.ones((4, 4))])
    with pytest.raises(InputError):
        fuse_scans([[frame]], [np.eye(4)], reference=1)
    with pytest.raises(InputError):
        exterior_surface_samples("mesh")
    with pytest.raises(InputError):
        coverage(np.zeros((3, 3)), np.zeros((3, 3)), tolerance=0.0)


# --------------------------------------------------------------------------------------------
# The pipeline: a chair on its side, tracked by its tags
# --------------------------------------------------------------------------------------------


def test_a_chair_on_its_side_is_tracked_by_its_tags():
    obj = _chair()
    result = active_reconstruction(obj.mesh, rzyx(0.3, 0.0, math.pi / 2), handles=obj.handles, seed=0)
    assert result.d_pcp == pytest.approx(math.pi, abs=0.05)  # onto its other side
    assert result.guess_source == "tags"
    common = {d.tag_id for d in result.detections[0]} & {d.tag_id for d in result.detections[1]}
    assert common
    # Tags alone: millimetres and about a degree (2 mm, 1 degree detector noise); ICP refines.
    t_tag, r_tag = result.tag_error()
    assert t_tag < 0.005 and math.degrees(r_tag) < 2.0, (t_tag * 1000, math.degrees(r_tag))
    t_err, r_err = result.registration_error()
    assert t_err < 0.005 and math.degrees(r_err) < 1.0, (t_err * 1000, math.degrees(r_err))
    truth = exterior_surface_samples(result.scenes[0].object_world(), 20_000)
    before, after = coverage(result.initial.points, truth), coverage(result.complete.points, truth)
    # The second scan fills most of what the first one missed (the side that lay on the table).
    assert after > 0.95 and (after - before) / (1.0 - before) > 0.8, (before, after)


# --------------------------------------------------------------------------------------------
# Figure and command line
# --------------------------------------------------------------------------------------------


def test_the_figure_is_written(tmp_path):
    from chairprep.figures_perception import active_scan_figure

    _, result, _ = _overturned()
    path = active_scan_figure(result, tmp_path / "active.png", n_depth=2, max_points=2000)
    assert path.exists() and path.stat().st_size > 10_000
    with pytest.raises(InputError):
        active_scan_figure("result", tmp_path / "x.png")


def test_the_reconstruct_command_refuses_a_bad_rotation(capsys):
    from chairprep.cli import main

    assert main(["reconstruct", "example:kiddie_chair", "--rotation", "1,0,0,0,1,0"]) == 1
    assert "9 numbers" in capsys.readouterr().err
    assert main(["reconstruct", "example:kiddie_chair", "--rotation", "1,0,0,0,1,0,0,0,2"]) == 1
    assert "not a rotation" in capsys.readouterr().err
    assert main(["reconstruct", "example:kiddie_chair", "--rotation", "1,0,0,0,1,0,0,0,1", "--roll", "10"]) == 1
    assert "not both" in capsys.readouterr().err
    assert main(["reconstruct", "no/such/mesh.obj"]) == 1
    assert "no such mesh" in capsys.readouterr().err


def test_active_reconstruction_uses_the_table_it_is_given():
    # A 0.3 m chair does not fit on a 0.2 m table: the first placement refuses it.
    chair = generate("four_leg_chair", 0)
    with pytest.raises(InputError, match="table"):
        active_reconstruction(chair.mesh, table_size=(0.2, 0.2, 0.05))


def test_a_piece_seen_apart_from_the_model_is_dropped_for_imagination():
    from chairprep.mesh import load_mesh
    from chairprep.perception.active import _without_specks

    body = trimesh.creation.box(extents=(0.3, 0.3, 0.3))
    stray = trimesh.creation.box(extents=(0.1, 0.1, 0.1))  # 12 of 24 faces: no speck
    stray.apply_translation([0.3, 0.0, 0.0])  # 10 cm from the body, 2% of 0.5 m is 1 cm
    model, dropped = _without_specks(trimesh.util.concatenate([body, stray]))
    assert dropped == 12 and len(model.faces) == 12
    np.testing.assert_allclose(model.bounds, body.bounds)
    load_mesh(model)  # one object now
    # Parts that touch stay: one object already.
    touching = trimesh.creation.box(extents=(0.1, 0.1, 0.1))
    touching.apply_translation([0.2, 0.0, 0.0])
    model, dropped = _without_specks(trimesh.util.concatenate([body, touching]))
    assert dropped == 0 and len(model.faces) == 24


def test_a_reconstruction_in_many_small_pieces_keeps_its_largest():
    # Forty separate 12-face boxes: none reaches 5 % of the faces, but the largest piece is the
    # object, not a speck; one bigger box among them is what stays.
    from chairprep.perception.active import _without_specks

    pieces = []
    for i in range(40):
        box = trimesh.creation.box(extents=(0.02, 0.02, 0.02))
        box.apply_translation([0.1 * (i % 8), 0.1 * (i // 8), 0.0])
        pieces.append(box)
    big = trimesh.creation.icosphere(subdivisions=1, radius=0.03)  # 80 faces of 560
    big.apply_translation([0.0, 0.0, 0.5])
    model, dropped = _without_specks(trimesh.util.concatenate(pieces + [big]))
    assert dropped == 480 and len(model.faces) == 80
    np.testing.assert_allclose(model.bounds, big.bounds)
