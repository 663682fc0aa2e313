"""Grasps on handles, resting poses, handle poses from tags, regrasp plans and pick-and-place on the twin."""

import math

import numpy as np
import pytest
import trimesh

from chairprep.errors import InputError, PlanningError
from chairprep.objects.generate import generate
from chairprep.robots import franka, manipulation as M
from chairprep.robots.workcell import DEFAULT_WORKCELL as WC

UPSIDE_DOWN = np.diag([1.0, -1.0, -1.0])


def _rz(a):
    return np.array([[math.cos(a), -math.sin(a), 0.0], [math.sin(a), math.cos(a), 0.0], [0.0, 0.0, 1.0]])


@pytest.fixture(scope="module")
def chair():
    return generate("four_leg_chair", 0)


def test_grasps_close_across_the_bar_at_its_centre(chair):
    handles = {h.tag_id: np.asarray(h.pose) for h in chair.handles}
    grasps = M.handle_grasps(handles)
    assert len(grasps) == 4 * len(M._TILTS) * 2
    tilts = set()
    for g in grasps:
        H = handles[g.handle_id]
        T = g.T_object_tcp
        np.testing.assert_allclose(T[:3, 3], H[:3, 3], atol=1e-12)  # the TCP at the bar's centre
        assert abs(T[:3, 1] @ H[:3, 0]) < 1e-12  # fingers close perpendicular to the bar...
        assert abs(abs(T[:3, 1] @ H[:3, 1]) - 1.0) < 1e-12  # ...along its across-axis
        # The approach runs against the tag normal, tilted in the plane of bar and normal.
        tilts.add(round(math.degrees(math.acos(np.clip(T[:3, 2] @ -H[:3, 2], -1, 1)))))
        assert abs(T[:3, 2] @ H[:3, 1]) < 1e-12
        np.testing.assert_allclose(T[:3, :3].T @ T[:3, :3], np.eye(3), atol=1e-12)
        assert g.width == pytest.approx(M.HANDLE_SIZE[1])
    assert tilts == {0, 30, 45, 60, 75}


def test_resting_pose_puts_the_lowest_point_on_the_table_at_the_footprint_centre(chair):
    v = np.asarray(chair.mesh.vertices)
    T = M.resting_pose(v, UPSIDE_DOWN, (0.1, -0.05), math.pi / 3)
    w = v @ T[:3, :3].T + T[:3, 3]
    assert w[:, 2].min() == pytest.approx(0.0, abs=1e-12)
    np.testing.assert_allclose((w.min(axis=0)[:2] + w.max(axis=0)[:2]) / 2, [0.1, -0.05], atol=1e-12)
    np.testing.assert_allclose(T[:3, :3], _rz(math.pi / 3) @ UPSIDE_DOWN, atol=1e-12)


def test_handles_from_tags_recover_the_handle_frames(chair):
    from chairprep.perception.tags import TagDetection, tag_pose_in_object

    T_world = np.eye(4)
    T_world[:3, :3], T_world[:3, 3] = _rz(0.4) @ UPSIDE_DOWN, [0.05, 0.02, 0.4]
    dets = [TagDetection(tag_id=h.tag_id, T_world_tag=T_world @ tag_pose_in_object(h), frame_index=0)
            for h in chair.handles]
    got = M.handles_from_tags([dets], [np.linalg.inv(T_world)])
    assert sorted(got) == [0, 1, 2, 3]
    for h in chair.handles:
        np.testing.assert_allclose(got[h.tag_id], h.pose, atol=1e-9)


def test_no_handle_no_plan(chair):
    panda = franka.Panda(WC.arm_base)
    with pytest.raises(PlanningError, match="no handle"):
        M.plan_regrasp(panda, chair.mesh, np.eye(4), [np.eye(4)], [np.eye(3)], [])
    with pytest.raises(InputError):
        M.handle_grasps({0: np.full((4, 4), np.nan)})


def _upside_down(chair):
    """The chair upside down at the home, to be turned upright: mesh, arm, grasps, poses."""
    mesh = chair.mesh
    v = np.asarray(mesh.vertices)
    grasps = M.handle_grasps({h.tag_id: np.asarray(h.pose) for h in chair.handles})
    return (mesh, franka.Panda(WC.arm_base), grasps, M.resting_pose(v, UPSIDE_DOWN, WC.object_home, 0.0),
            M.resting_pose(v, np.eye(3), WC.object_home, 0.0))


def test_regrasp_plan_turns_an_upside_down_chair_upright(chair):
    mesh, panda, grasps, T_now, target = _upside_down(chair)
    side = np.array([[1.0, 0, 0], [0, 0, -1.0], [0, 1.0, 0]])
    moves = M.plan_regrasp(panda, mesh, T_now, [target], [np.eye(3), UPSIDE_DOWN, side, side.T], grasps)
    assert 1 <= len(moves) <= 3
    np.testing.assert_allclose(moves[0].T_from, T_now, atol=1e-12)
    np.testing.assert_allclose(moves[-1].T_to, target, atol=1e-12)
    for a, b in zip(moves, moves[1:]):
        np.testing.assert_allclose(a.T_to, b.T_from, atol=1e-12)  # each move starts where the last ended
    for m in moves:
        # The arm really holds the handle at the grasp, and is above the target when placing.
        np.testing.assert_allclose(panda.fk(m.q_grasp)[:3, 3], (m.T_from @ m.grasp.T_object_tcp)[:3, 3], atol=1e-3)
        above = m.T_to.copy()
        above[2, 3] += M._PLACE_CLEARANCE
        np.testing.assert_allclose(panda.fk(m.q_preplace)[:3, 3], (above @ m.grasp.T_object_tcp)[:3, 3], atol=1e-3)
        for q in (m.q_pregrasp, m.q_grasp, m.q_lift, m.q_preplace):
            assert np.all(q >= franka.JOINT_LOWER) and np.all(q <= franka.JOINT_UPPER)
        placed = mesh.copy()
        placed.apply_transform(m.T_from)
        scene = franka.CollisionScene(panda, table_size=tuple(WC.table_size), obstacles=[placed])
        assert scene.is_valid(m.q_pregrasp)


def test_picks_keep_clear_of_an_envelope_around_the_model(chair):
    # What no camera saw may be object: given a closed envelope (here a box around the first
    # plan's pre-grasp hand), the arm does not approach through it (test_unseen checks a held
    # object's envelope against the links).
    mesh, panda, grasps, T_now, target = _upside_down(chair)
    first = M.find_pick_place(panda, mesh, T_now, [target], grasps)
    assert first is not None
    hand = panda.fk(first.q_pregrasp)[:3, 3]
    box_world = trimesh.creation.box(bounds=(hand - 0.04, hand + 0.04))
    envelope = box_world.copy()
    envelope.apply_transform(np.linalg.inv(T_now))   # the envelope lives in the model's frame
    move = M.find_pick_place(panda, mesh, T_now, [target], grasps, envelope=envelope)
    assert move is not None and move.grasp is not first.grasp
    scene = franka.CollisionScene(panda, table_size=tuple(WC.table_size), obstacles=[box_world])
    assert not scene.is_valid(first.q_pregrasp)
    for q in (move.q_pregrasp, move.q_grasp):
        assert scene.is_valid(q, ignore_links_for_obstacles=M._FINGER_LINKS)


def test_backing_out_near_a_joint_limit_takes_a_shorter_straight_line():
    # The elbow (joint 4) 0.16 rad from its limit: the full 8 cm back along the approach needs
    # more than the joint has, 6 cm does not. The hand backs out 6 cm, straight and unturned.
    panda = franka.Panda()
    scene = franka.CollisionScene(panda, table_center=(5.0, 5.0), margin=0.0)   # nothing near
    q = np.array([0.019, 0.804, 2.158, -2.911, 1.897, 2.551, -1.075])
    T = panda.fk(q)
    with pytest.raises(PlanningError):
        franka.cartesian_path(panda, scene, q, T @ M._translation([0, 0, -M._PREGRASP]), steps=20)
    path = M._back_out(panda, scene, q, handle_id=0)
    T_end = panda.fk(path.waypoints[-1])
    np.testing.assert_allclose(T_end[:3, 3], T[:3, 3] - 0.75 * M._PREGRASP * T[:3, 2], atol=2e-3)
    np.testing.assert_allclose(T_end[:3, :3], T[:3, :3], atol=1e-2)
    assert np.all(path.waypoints >= franka.JOINT_LOWER) and np.all(path.waypoints <= franka.JOINT_UPPER)


def test_backing_out_goes_up_where_the_straight_line_out_stays_near_the_object():
    # The same elbow near its limit allows 6 cm straight back, and a block 8 cm under the hand's
    # end point keeps the hand within the scene's 2 cm margin there (as a chair's leg beside a
    # handle does). The way out then goes on straight up (7.5 cm) from the end of the 6 cm line,
    # the hand's orientation unchanged, and ends clear of the block.
    panda = franka.Panda()
    q = np.array([0.019, 0.804, 2.158, -2.911, 1.897, 2.551, -1.075])
    T = panda.fk(q)
    T6 = T @ M._translation([0, 0, -0.75 * M._PREGRASP])
    block = trimesh.creation.box(extents=(0.04, 0.04, 0.02))
    block.apply_translation(T6[:3, 3] - [0.0, 0.0, 0.08])
    scene = franka.CollisionScene(panda, table_center=(5.0, 5.0), margin=0.02, obstacles=[block])
    assert scene.is_valid(q, ignore_links_for_obstacles=M._FINGER_LINKS)
    straight = franka.cartesian_path(panda, scene, q, T6, steps=15, ignore_links_for_obstacles=M._FINGER_LINKS)
    assert not scene.is_valid(straight.waypoints[-1])
    path = M._back_out(panda, scene, q, handle_id=0)
    assert scene.is_valid(path.waypoints[-1])
    T_end = panda.fk(path.waypoints[-1])
    expected = T6[:3, 3] + [0.0, 0.0, M._SECOND_LEG / 2]
    np.testing.assert_allclose(T_end[:3, 3], expected, atol=3e-3)
    np.testing.assert_allclose(T_end[:3, :3], T[:3, :3], atol=1e-2)
    # Every configuration on the way is valid but for the hand and fingers, which start at the bar.
    for w in path.interpolate():
        assert scene.is_valid(w, ignore_links_for_obstacles=M._FINGER_LINKS)

