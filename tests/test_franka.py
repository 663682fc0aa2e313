"""Tests of the Franka Panda model: kinematics, IK, collision model, planning."""

from __future__ import annotations

import math

import numpy as np
import pytest
import trimesh

from chairprep.errors import InputError, PlanningError
from chairprep.robots import franka
from chairprep.robots.franka import (
    HOME, JOINT_LOWER, JOINT_UPPER, T_FLANGE_TCP, T_TCP_CAMERA, Attachment, CollisionScene,
    JointPath, Panda, cartesian_path, path_is_valid, plan,
)

S2 = math.sqrt(0.5)


def down(x, y, z):
    """TCP pose at (x, y, z) with the approach axis pointing down (-world z)."""
    T = np.eye(4)
    T[:3, :3] = np.diag([1.0, -1.0, -1.0])
    T[:3, 3] = [x, y, z]
    return T


def rotation_angle(R):
    return math.acos(np.clip((np.trace(R) - 1) / 2, -1, 1))


def random_q(rng, n, inset=0.05):
    return rng.uniform(JOINT_LOWER + inset, JOINT_UPPER - inset, (n, 7))


@pytest.fixture(scope="module")
def panda():
    return Panda()


@pytest.fixture(scope="module")
def table(panda):
    return CollisionScene(panda)


# A 10 x 6 x 35 cm box standing on the table in front of the arm, between two down-pointing
# TCP poses 60 cm apart.
@pytest.fixture(scope="module")
def box_world(panda):
    box = trimesh.creation.box((0.1, 0.06, 0.35))
    box.apply_translation((0.5, 0.0, 0.175))
    scene = CollisionScene(panda, obstacles=[box])
    q_start = panda.ik(down(0.5, -0.3, 0.15))
    q_goal = panda.ik(down(0.5, 0.3, 0.15))
    assert q_start is not None and q_goal is not None
    return scene, box, q_start, q_goal


# ---------------------------------------------------------------------------------------------
# Constants and forward kinematics
# ---------------------------------------------------------------------------------------------

def test_constants():
    assert JOINT_LOWER.shape == JOINT_UPPER.shape == HOME.shape == (7,)
    assert np.all(JOINT_LOWER < HOME) and np.all(HOME < JOINT_UPPER)
    assert JOINT_UPPER[3] == pytest.approx(-0.0698) and JOINT_LOWER[5] == pytest.approx(-0.0175)
    assert franka.PAYLOAD == 3.0 and franka.REACH == 0.855 and franka.GRIPPER_MAX_OPENING == 0.08
    # The hand: -pi/4 about the flange's z, TCP 0.1034 m out along it.
    np.testing.assert_allclose(T_FLANGE_TCP[:3, 3], [0, 0, 0.1034])
    np.testing.assert_allclose(T_FLANGE_TCP[:3, 0], [S2, -S2, 0], atol=1e-12)
    # The camera looks along the approach axis, from behind the fingertips and off the axis.
    np.testing.assert_allclose(T_TCP_CAMERA[:3, 2], [0, 0, 1], atol=1e-12)
    assert T_TCP_CAMERA[2, 3] < -0.02
    assert 0.02 < np.linalg.norm(T_TCP_CAMERA[:2, 3]) < 0.12
    for T in (T_FLANGE_TCP, T_TCP_CAMERA):
        np.testing.assert_allclose(T[:3, :3] @ T[:3, :3].T, np.eye(3), atol=1e-12)
        assert np.linalg.det(T[:3, :3]) == pytest.approx(1.0)
    with pytest.raises(ValueError):
        HOME[0] = 1.0  # read-only


def test_fk_at_zero_by_hand(panda):
    # Modified DH, T_i = RotX(alpha_{i-1}) TransX(a_{i-1}) RotZ(q_i) TransZ(d_i), at q = 0:
    #   frame 1: world axes, origin z = 0.333
    #   frame 2: RotX(-pi/2): x = X, y = -Z, z = +Y               origin (0, 0, 0.333)
    #   frame 3: RotX(+pi/2) undoes it, then 0.316 up:             origin (0, 0, 0.649)
    #   frame 4: a = 0.0825 along X, RotX(+pi/2): y = Z, z = -Y     origin (0.0825, 0, 0.649)
    #   frame 5: a = -0.0825 back along X, RotX(-pi/2) -> world axes, d = 0.384 up:
    #                                                              origin (0, 0, 1.033)
    #   frame 6: RotX(+pi/2): y = Z, z = -Y                         origin (0, 0, 1.033)
    #   frame 7: a = 0.088 along X, RotX(+pi/2): y = -Y, z = -Z     origin (0.088, 0, 1.033)
    #   flange: 0.107 along z7 = -Z                                 origin (0.088, 0, 0.926)
    #           axes x = X, y = -Y, z = -Z
    #   TCP: 0.1034 further down: (0.088, 0, 0.8226); RotZ(-pi/4) in the flange frame:
    #        x = cos45 X - sin45 (-Y) = (s, s, 0), y = sin45 X + cos45 (-Y) = (s, -s, 0), z = -Z
    frames = panda.link_frames(np.zeros(7))
    assert frames.shape == (8, 4, 4)
    np.testing.assert_allclose(frames[4, :3, 3], [0, 0, 1.033], atol=1e-12)   # link5
    np.testing.assert_allclose(frames[6, :3, 3], [0.088, 0, 1.033], atol=1e-12)  # link7
    np.testing.assert_allclose(frames[7, :3, 3], [0.088, 0, 0.926], atol=1e-12)  # flange
    np.testing.assert_allclose(frames[7, :3, :3], np.diag([1, -1, -1]), atol=1e-12)
    T = panda.fk(np.zeros(7))
    np.testing.assert_allclose(T[:3, 3], [0.088, 0, 0.8226], atol=1e-12)
    np.testing.assert_allclose(T[:3, :3], [[S2, S2, 0], [S2, -S2, 0], [0, 0, -1]], atol=1e-12)


def _rot_x(a):
    T = np.eye(4)
    T[1:3, 1:3] = [[math.cos(a), -math.sin(a)], [math.sin(a), math.cos(a)]]
    return T


def _rot_z(a):
    T = np.eye(4)
    T[:2, :2] = [[math.cos(a), -math.sin(a)], [math.sin(a), math.cos(a)]]
    return T


def _trans(x, y, z):
    T = np.eye(4)
    T[:3, 3] = [x, y, z]
    return T


def _fk_reference(base, q):
    """Product of elementary DH matrices, from Franka's published table."""
    a = [0, 0, 0, 0.0825, -0.0825, 0, 0.088]
    d = [0.333, 0, 0.316, 0, 0.384, 0, 0]
    alpha = [0, -math.pi / 2, math.pi / 2, math.pi / 2, -math.pi / 2, math.pi / 2, math.pi / 2]
    T = np.array(base, dtype=float)
    for i in range(7):
        T = T @ _rot_x(alpha[i]) @ _trans(a[i], 0, 0) @ _rot_z(q[i]) @ _trans(0, 0, d[i])
    T = T @ _trans(0, 0, 0.107)                      # flange
    return T @ _rot_z(-math.pi / 4) @ _trans(0, 0, 0.1034)  # hand, TCP


def test_fk_matches_dh_product():
    base = _rot_z(0.3) @ _trans(-0.55, 0.1, 0.0)
    arm = Panda(base)
    rng = np.random.default_rng(1)
    for q in random_q(rng, 10, 0.0):
        np.testing.assert_allclose(arm.fk(q), _fk_reference(base, q), atol=1e-12)
        np.testing.assert_allclose(arm.camera_pose(q), _fk_reference(base, q) @ T_TCP_CAMERA, atol=1e-12)


def test_fk_home_points_down(panda):
    T = panda.fk(HOME)
    np.testing.assert_allclose(T[:3, 2], [0, 0, -1], atol=1e-9)
    assert 0.2 < T[0, 3] < 0.5 and abs(T[1, 3]) < 1e-9 and 0.3 < T[2, 3] < 0.7


def test_jacobian_matches_finite_differences():
    arm = Panda(_rot_z(-0.7) @ _trans(0.2, -0.1, 0.0))
    rng = np.random.default_rng(2)
    h = 1e-6
    for q in random_q(rng, 5):
        J = arm.jacobian(q)
        assert J.shape == (6, 7)
        for i in range(7):
            dq = np.zeros(7)
            dq[i] = h
            Tp, Tm = arm.fk(q + dq), arm.fk(q - dq)
            np.testing.assert_allclose(J[:3, i], (Tp[:3, 3] - Tm[:3, 3]) / (2 * h), atol=1e-6)
            # Angular velocity: the skew part of dR/dq R^T.
            W = (Tp[:3, :3] - Tm[:3, :3]) / (2 * h) @ arm.fk(q)[:3, :3].T
            np.testing.assert_allclose(J[3:, i], [W[2, 1], W[0, 2], W[1, 0]], atol=1e-6)


# ---------------------------------------------------------------------------------------------
# Inverse kinematics
# ---------------------------------------------------------------------------------------------

def test_ik_round_trips():
    arm = Panda(_trans(-0.55, 0.0, 0.0))
    rng = np.random.default_rng(3)
    for q in random_q(rng, 20):
        T = arm.fk(q)
        sol = arm.ik(T)
        assert sol is not None, f"no IK solution for fk({q})"
        assert np.all(sol > JOINT_LOWER) and np.all(sol < JOINT_UPPER)
        T2 = arm.fk(sol)
        assert np.linalg.norm(T2[:3, 3] - T[:3, 3]) < 1e-4
        assert rotation_angle(T2[:3, :3].T @ T[:3, :3]) < 1e-3


def test_ik_prefers_the_seed_and_is_deterministic(panda):
    rng = np.random.default_rng(4)
    for q in random_q(rng, 5, 0.2):
        T = panda.fk(q)
        sol = panda.ik(T, q + 0.05)
        assert sol is not None and np.max(np.abs(sol - q)) < 0.2
    T = down(0.4, 0.2, 0.1)
    a, b = panda.ik(T, seed=7), panda.ik(T, seed=7)
    np.testing.assert_array_equal(a, b)
    # Far from the seed, so the restarts are used: still repeatable.
    far = np.array([2.5, 1.5, -2.5, -0.2, 2.5, 0.1, -2.5])
    a, b = panda.ik(T, far, seed=3), panda.ik(T, far, seed=3)
    assert a is not None
    np.testing.assert_array_equal(a, b)


def test_ik_unreachable(panda):
    T = down(2.0, 0.0, 0.3)
    assert panda.ik(T) is None
    T = down(0.0, 0.0, 1.4)  # straight above the base, beyond the stretched arm
    assert panda.ik(T) is None


def test_ik_camera(panda):
    q = np.array([0.3, -0.2, 0.1, -2.0, 0.1, 1.9, 0.5])
    T_cam = panda.camera_pose(q)
    sol = panda.ik_camera(T_cam, q + 0.1)
    assert sol is not None
    np.testing.assert_allclose(panda.camera_pose(sol)[:3, 3], T_cam[:3, 3], atol=2e-4)


# ---------------------------------------------------------------------------------------------
# Collision model
# ---------------------------------------------------------------------------------------------

def test_spheres_are_rigid_on_their_links(panda):
    rng = np.random.default_rng(5)
    q1, q2 = random_q(rng, 2)
    S1, S2_ = panda.spheres(q1), panda.spheres(q2)
    links = panda.link_of_sphere
    assert S1.shape == (len(links), 4) and 15 <= len(links) <= 40
    assert set(links.tolist()) == set(range(10))
    assert np.all((S1[:, 3] > 0.01) & (S1[:, 3] < 0.1))
    # Big links are 6-9 cm thick.
    assert np.all(S1[np.isin(links, [1, 2, 3, 4]), 3] >= 0.06)
    # Each sphere keeps its position in its link's frame.
    F1 = np.concatenate([np.eye(4)[None], panda.link_frames(q1)])
    F2 = np.concatenate([np.eye(4)[None], panda.link_frames(q2)])
    for k in range(len(links)):
        frame = min(links[k], 8)  # hand and fingers ride on the flange
        local1 = np.linalg.inv(F1[frame]) @ np.append(S1[k, :3], 1)
        local2 = np.linalg.inv(F2[frame]) @ np.append(S2_[k, :3], 1)
        np.testing.assert_allclose(local1, local2, atol=1e-9)


def test_spheres_cover_the_joint_housings_and_the_fingers(panda):
    q = np.array([0.4, 0.3, -0.2, -1.8, 0.3, 2.0, 0.1])
    S = panda.spheres(q)
    frames = panda.link_frames(q)
    for link in (2, 4, 6, 7):  # shoulder, elbow, wrist and link7 housings sit on these origins
        p = frames[link - 1, :3, 3]
        own = S[panda.link_of_sphere == link]
        assert np.any(np.linalg.norm(own[:, :3] - p, axis=1) < own[:, 3])
    # The fingers' spheres fill the space between them; the hand's body leaves room above the
    # TCP for a 2 cm handle plus a 1 cm margin.
    tcp = panda.fk(q)[:3, 3]
    fingers = S[panda.link_of_sphere == 9]
    assert np.any(np.linalg.norm(fingers[:, :3] - tcp, axis=1) < fingers[:, 3])
    hand = S[panda.link_of_sphere == 8]
    assert np.min(np.linalg.norm(hand[:, :3] - tcp, axis=1) - hand[:, 3]) > 0.02


def test_self_collision(panda):
    assert not panda.self_collision(HOME)
    rng = np.random.default_rng(6)
    near_home = np.clip(HOME + rng.normal(0.0, 0.15, (50, 7)), JOINT_LOWER, JOINT_UPPER)
    assert not any(panda.self_collision(q) for q in near_home)
    # Shoulder tipped forward, elbow folded shut: the forearm lies on the base.
    folded = np.array([0.0, 1.7, 0.0, -3.0, 0.0, 1.5, 0.785])
    assert np.linalg.norm(panda.link_frames(folded)[4, :2, 3]) < 0.15  # wrist over the base
    assert panda.self_collision(folded)
    # Wrist bent fully back (joint 6 at 0 with the hand across the forearm).
    assert panda.self_collision(np.array([0.0, 0.0, 0.0, -1.5, 0.0, 0.0, 0.0]))


def test_table(panda, table):
    assert table.is_valid(HOME)  # link0 reaches into the table top: it is bolted to it
    above = panda.ik(down(0.45, 0.1, 0.05))
    assert table.is_valid(above)
    below = panda.ik(down(0.45, 0.1, -0.05))
    assert below is not None
    assert not table.is_valid(below)
    assert "table" in table.invalid_reason(below)
    # The same arm beside a table that ends before the hand is free.
    small = CollisionScene(panda, table_size=(0.5, 0.5, 0.05))
    assert small.is_valid(below)
    # The fingertips reach about 1 cm beyond the TCP: with the TCP 5 mm above the table they
    # are in it, and ignoring links for obstacles does not excuse the table.
    touching = panda.ik(down(0.45, 0.1, 0.005))
    assert not table.is_valid(touching, ignore_links_for_obstacles=range(10))


def test_obstacles_and_ignored_links(panda):
    q = panda.ik(down(0.45, 0.1, 0.2))
    T = panda.fk(q)
    # A 7 x 2 x 2 cm handle at the TCP, along the TCP's x (the fingers close along y).
    handle = trimesh.creation.box((0.07, 0.02, 0.02))
    handle.apply_transform(T)
    scene = CollisionScene(panda, obstacles=[handle])
    assert not scene.is_valid(q)
    assert "fingers" in scene.invalid_reason(q) and "obstacle 0" in scene.invalid_reason(q)
    assert scene.is_valid(q, ignore_links_for_obstacles=(9,))
    # A block around the whole hand is not excused by ignoring the fingers.
    block = trimesh.creation.box((0.3, 0.3, 0.2))
    block.apply_translation(T[:3, 3])
    scene = CollisionScene(panda, obstacles=[block])
    assert not scene.is_valid(q, ignore_links_for_obstacles=(9,))
    assert scene.is_valid(q, ignore_links_for_obstacles=(5, 6, 7, 8, 9))


def test_inside_a_closed_obstacle(panda):
    q = panda.ik(down(0.45, 0.0, 0.3))
    big = trimesh.creation.box((1.2, 1.2, 0.3))  # the hand sits deep inside it
    big.apply_translation((0.45, 0.0, 0.3))
    assert not CollisionScene(panda, obstacles=[big]).is_valid(q, ignore_links_for_obstacles=(0, 1, 2, 3))



def test_inside_test_of_a_mesh_of_touching_bodies():
    # A generated chair is ten closed bodies, its handle bars against the seat's underside.
    # Ray parity over the whole mesh called 182 of 189k points outside its bounding box inside
    # (and the twin stopped an arm for a collision with nothing); per body, none.
    from chairprep.objects import example
    from chairprep.robots.franka import _MeshQuery

    chair = example("kiddie_chair")
    assert chair.is_watertight and len(chair.split(only_watertight=False)) > 5
    query = _MeshQuery([chair])
    lo, hi = chair.bounds
    rng = np.random.default_rng(0)
    P = rng.uniform(lo - 0.3, hi + 0.3, (200_000, 3))
    outside = ~np.all((P > lo) & (P < hi), axis=1)
    assert outside.sum() > 150_000
    assert not query.hits(P[outside], np.zeros(outside.sum())).any()
    # Inside the box: hit exactly where a point is inside one of the bodies.
    Q = rng.uniform(lo, hi, (20_000, 3))
    inside = np.zeros(len(Q), dtype=bool)
    for body in chair.split(only_watertight=False):
        inside |= body.contains(Q)
    assert 0 < inside.sum() < len(Q)
    np.testing.assert_array_equal(query.hits(Q, np.zeros(len(Q))), inside)

def test_attachment(panda, table):
    box = trimesh.creation.box((0.1, 0.1, 0.1))
    box.apply_translation((0.45, 0.1, 0.05))  # resting on the table
    T_grasp = down(0.45, 0.1, 0.08)
    held = Attachment.from_mesh(box, T_grasp, n_points=200, seed=1)
    assert held.points.shape[1] == 3 and len(held.points) >= 200
    # The points are on the object's surface, in the TCP frame.
    world = held.points @ T_grasp[:3, :3].T + T_grasp[:3, 3]
    _, dist, _ = trimesh.proximity.closest_point(box, world)
    assert np.max(dist) < 1e-9
    assert np.min(world[:, 2]) == pytest.approx(0.0, abs=1e-12)  # hull corners included
    q_grasp = panda.ik(T_grasp)
    assert table.is_valid(q_grasp)
    assert "held object" in table.invalid_reason(q_grasp, attached=held)  # still on the table
    q_up = panda.ik(down(0.45, 0.1, 0.2), q_grasp)
    assert table.is_valid(q_up, attached=held)
    # Another obstacle under the lifted object.
    post = trimesh.creation.box((0.05, 0.05, 0.14))  # its top 2 cm into the lifted object
    post.apply_translation((0.47, 0.1, 0.07))
    scene = CollisionScene(panda, obstacles=[post])
    assert scene.is_valid(q_up)
    assert not scene.is_valid(q_up, attached=held)
    # A wide plate held low near the base hits link0; the hand itself may touch it.
    T = down(0.3, 0.0, 0.3)
    q = panda.ik(T)
    plate = trimesh.creation.box((0.5, 0.5, 0.02))
    plate.apply_translation((0.3, 0.0, 0.15))
    assert "held object collides with link" in table.invalid_reason(q, attached=Attachment.from_mesh(plate, T))
    snug = trimesh.creation.box((0.05, 0.05, 0.05))
    snug.apply_translation(T[:3, 3])
    assert table.is_valid(q, attached=Attachment.from_mesh(snug, T))



def test_a_held_object_keeps_its_own_margin_from_the_links(panda):
    # A 2 cm cube held (by the planner's belief) 1.5 cm from the nearest sphere of links 0-5:
    # clear at the scene's 1 cm margin, not at a 2 cm held margin (a reconstruction's error).
    from chairprep.robots.franka import _HELD_VS_LINKS

    q = panda.ik(down(0.45, 0.0, 0.3))
    S = panda.spheres(q)[_HELD_VS_LINKS]
    k = int(np.argmax(S[:, 2]))                 # the highest arm sphere: away from the table
    centre = S[k, :3] + np.array([0.0, S[k, 3] + 0.015 + 0.01, 0.0])
    cube = trimesh.creation.box((0.02, 0.02, 0.02))
    cube.apply_translation(centre)
    gap = np.linalg.norm(S[:, :3] - np.clip(S[:, :3], centre - 0.01, centre + 0.01), axis=1) - S[:, 3]
    assert gap.min() == pytest.approx(0.015, abs=1e-9)
    held = Attachment.from_mesh(cube, panda.fk(q))
    assert CollisionScene(panda, margin=0.01).is_valid(q, attached=held)
    tight = CollisionScene(panda, margin=0.01, held_margin=0.02)
    assert "held object collides with link" in tight.invalid_reason(q, attached=held)
    assert tight.is_valid(q)   # the links alone are clear of the table at 1 cm

# ---------------------------------------------------------------------------------------------
# Paths and planning
# ---------------------------------------------------------------------------------------------

def test_joint_path():
    w = np.array([np.zeros(7), np.full(7, 0.1), np.full(7, 0.1) + [0.05, 0, 0, 0, 0, 0, 0]])
    path = JointPath(w, 0.5, "test")
    assert path.length() == pytest.approx(0.1 * math.sqrt(7) + 0.05)
    dense = path.interpolate(0.02)
    assert np.max(np.abs(np.diff(dense, axis=0))) <= 0.02 + 1e-12
    for q in w:
        assert np.any(np.all(dense == q, axis=1))
    with pytest.raises(ValueError):
        path.waypoints[0, 0] = 1.0
    w[0, 0] = 5.0
    assert path.waypoints[0, 0] == 0.0  # a copy


def test_plan_around_a_box(box_world):
    scene, _, q_start, q_goal = box_world
    assert scene.is_valid(q_start) and scene.is_valid(q_goal)
    assert not path_is_valid(scene, [q_start, q_goal], max_step=0.005)  # straight is blocked
    path = plan(scene, q_start, q_goal, seed=0)
    assert path.planner == "RRTConnect" and path.planning_time > 0
    np.testing.assert_array_equal(path.waypoints[0], q_start)
    np.testing.assert_array_equal(path.waypoints[-1], q_goal)
    assert len(path.waypoints) >= 3
    assert path_is_valid(scene, path, max_step=0.005)
    assert path_is_valid(scene, path.interpolate(0.02), max_step=0.005)
    assert path.length() > np.linalg.norm(q_goal - q_start)
    # Same seed, same path.
    again = plan(scene, q_start, q_goal, seed=0)
    np.testing.assert_array_equal(again.waypoints, path.waypoints)


def test_plan_straight_when_free(panda, table):
    q_a = panda.ik(down(0.45, -0.2, 0.2))
    q_b = panda.ik(down(0.45, 0.2, 0.2), q_a)
    path = plan(table, q_a, q_b)
    assert path.planner == "straight"
    np.testing.assert_array_equal(path.waypoints, [q_a, q_b])


def test_plan_invalid_endpoints(panda, box_world):
    scene, box, q_start, _ = box_world
    in_box = panda.ik(down(0.5, 0.0, 0.25))
    with pytest.raises(PlanningError, match="goal.*obstacle"):
        plan(scene, q_start, in_box)
    with pytest.raises(PlanningError, match="start.*obstacle"):
        plan(scene, in_box, q_start)
    beyond = HOME.copy()
    beyond[3] = 0.0
    with pytest.raises(PlanningError, match="goal.*joint limits.*joint 4"):
        plan(scene, q_start, beyond)
    with pytest.raises(PlanningError, match="goal.*self-collision"):
        plan(scene, q_start, np.array([0.0, 1.7, 0.0, -3.0, 0.0, 1.5, 0.785]))
    with pytest.raises(PlanningError, match="goal.*table"):
        plan(scene, q_start, panda.ik(down(0.3, -0.3, -0.05)))


def test_plan_with_a_held_object(panda, box_world):
    scene, _, q_start, q_goal = box_world
    small = trimesh.creation.box((0.04, 0.04, 0.04))
    T = panda.fk(q_start)
    small.apply_translation(T[:3, 3] + T[:3, 2] * 0.03)  # just below the fingertips
    held = Attachment.from_mesh(small, T)
    path = plan(scene, q_start, q_goal, attached=held, seed=1)
    assert path_is_valid(scene, path, attached=held, max_step=0.005)


def test_plan_gives_up(panda):
    # A sealed hollow box (outer box plus an inverted inner one) around the goal's hand. Only
    # the hand and fingers are checked against it, so the goal inside the cavity is valid,
    # but the hand cannot get in.
    T_goal = down(0.45, 0.0, 0.3)
    q_goal = panda.ik(T_goal)
    centre = T_goal[:3, 3] + [0.0, 0.0, 0.05]
    outer, inner = trimesh.creation.box((0.44, 0.44, 0.34)), trimesh.creation.box((0.4, 0.4, 0.3))
    inner.invert()
    shell = trimesh.util.concatenate([outer, inner])
    shell.apply_translation(centre)
    assert shell.is_watertight
    scene = CollisionScene(panda, obstacles=[shell])
    checked = dict(ignore_links_for_obstacles=range(8))
    q_start = panda.ik(down(0.45, -0.5, 0.3), q_goal)
    assert scene.is_valid(q_goal, **checked) and scene.is_valid(q_start, **checked)
    with pytest.raises(PlanningError, match="no collision-free path.*0.3 s"):
        plan(scene, q_start, q_goal, time_limit=0.3, **checked)


def test_cartesian_straight_down(panda, table):
    q0 = panda.ik(down(0.45, 0.1, 0.25))
    T0 = panda.fk(q0)
    T1 = T0.copy()
    T1[2, 3] -= 0.10
    path = cartesian_path(panda, table, q0, T1, steps=20)
    assert path.planner == "cartesian" and path.waypoints.shape == (21, 7)
    np.testing.assert_array_equal(path.waypoints[0], q0)
    a, b = T0[:3, 3], T1[:3, 3]
    u = (b - a) / np.linalg.norm(b - a)
    for q in path.interpolate(0.005):
        T = panda.fk(q)
        off = (T[:3, 3] - a) - ((T[:3, 3] - a) @ u) * u
        assert np.linalg.norm(off) < 0.002
        assert -0.002 < (T[:3, 3] - a) @ u < 0.102
        assert rotation_angle(T[:3, :3].T @ T0[:3, :3]) < 0.01
    assert np.linalg.norm(panda.fk(path.waypoints[-1])[:3, 3] - b) < 1e-4
    assert np.max(np.abs(np.diff(path.waypoints, axis=0))) < 0.3
    assert path_is_valid(table, path)


def test_cartesian_lift_and_put_down(panda, table):
    box = trimesh.creation.box((0.1, 0.1, 0.1))
    box.apply_translation((0.45, 0.1, 0.05))
    T_grasp = down(0.45, 0.1, 0.08)
    q_grasp = panda.ik(T_grasp)
    held = Attachment.from_mesh(box, T_grasp)
    # Resting on the table, the object is within the margin: it may be lifted straight up ...
    lift = cartesian_path(panda, table, q_grasp, down(0.45, 0.1, 0.2), attached=held)
    assert table.is_valid(lift.waypoints[-1], attached=held)
    # ... but not pushed into the table or dragged down along it.
    with pytest.raises(PlanningError, match="held object collides with the table"):
        cartesian_path(panda, table, q_grasp, down(0.45, 0.1, 0.07), attached=held, steps=2)
    # Lowering it from above stops at the margin.
    with pytest.raises(PlanningError, match="held object collides with the table"):
        cartesian_path(panda, table, lift.waypoints[-1], T_grasp, attached=held)
    # Without a grasp the start itself is refused with its reason.
    with pytest.raises(PlanningError, match="start.*table"):
        cartesian_path(panda, table, panda.ik(down(0.45, 0.1, -0.05)), T_grasp)


def test_cartesian_into_the_table_fails(panda, table):
    q0 = panda.ik(down(0.45, 0.1, 0.1))
    with pytest.raises(PlanningError, match="table"):
        cartesian_path(panda, table, q0, down(0.45, 0.1, -0.1))
    with pytest.raises(PlanningError, match="no IK solution|jump"):
        cartesian_path(panda, table, q0, down(1.5, 0.1, 0.1), steps=5)


# ---------------------------------------------------------------------------------------------
# Input validation
# ---------------------------------------------------------------------------------------------

def test_bad_inputs(panda, table):
    nan_q = HOME.copy()
    nan_q[2] = np.nan
    for call in (
        lambda: panda.fk(np.zeros(6)),
        lambda: panda.fk(nan_q),
        lambda: panda.fk("abc"),
        lambda: panda.jacobian(np.zeros((7, 1))),
        lambda: panda.spheres(nan_q),
        lambda: panda.self_collision([0] * 8),
        lambda: panda.ik(np.eye(3)),
        lambda: panda.ik(np.full((4, 4), np.nan)),
        lambda: panda.ik(np.diag([1.0, 1.0, -1.0, 1.0])),  # a reflection
        lambda: panda.ik(2 * np.eye(4)),
        lambda: panda.ik(np.eye(4), nan_q),
        lambda: panda.ik(np.eye(4), restarts=-1),
        lambda: panda.ik(np.eye(4), tol_position=0.0),
        lambda: Panda(np.zeros((4, 4))),
        lambda: CollisionScene(panda, table_size=(1.0, 0.0, 0.05)),
        lambda: CollisionScene(panda, table_center=(0.0, np.inf)),
        lambda: CollisionScene(panda, obstacles=[np.zeros((3, 3))]),
        lambda: CollisionScene(panda, margin=-0.01),
        lambda: CollisionScene(panda, held_margin=float("nan")),
        lambda: CollisionScene(panda, held_margin=-0.01),
        lambda: CollisionScene("panda"),
        lambda: table.is_valid(nan_q),
        lambda: table.is_valid(HOME, ignore_links_for_obstacles=(10,)),
        lambda: table.is_valid(HOME, attached="box"),
        lambda: JointPath(np.zeros((3, 6))),
        lambda: JointPath(np.zeros((2, 7))).interpolate(0.0),
        lambda: Attachment(trimesh.creation.box(), np.zeros((4, 2))),
        lambda: path_is_valid(table, np.zeros(7)),
        lambda: path_is_valid(table, [HOME, HOME], max_step=-1.0),
        lambda: plan(table, HOME, HOME, planner="Dijkstra"),
        lambda: plan(table, HOME, HOME, time_limit=0.0),
        lambda: plan(table, HOME, nan_q),
        lambda: cartesian_path(panda, table, HOME, np.eye(4), steps=0),
    ):
        with pytest.raises(InputError):
            call()


def test_inputs_are_not_modified(panda, table):
    q = HOME.copy()
    T = down(0.45, 0.1, 0.2)
    T_copy = T.copy()
    panda.fk(q), panda.jacobian(q), panda.spheres(q), panda.ik(T, q), table.is_valid(q)
    cartesian_path(panda, table, panda.ik(T, q), down(0.45, 0.1, 0.15), steps=5)
    np.testing.assert_array_equal(q, HOME)
    np.testing.assert_array_equal(T, T_copy)
    out = panda.fk(q)
    out[0, 0] = 99.0
    assert panda.fk(q)[0, 0] != 99.0
