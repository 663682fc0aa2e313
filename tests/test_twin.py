"""The simulated digital twin: physics placement, the gripper, collisions, payload, pick-and-place."""

import math

import numpy as np
import pytest
import trimesh

from chairprep.errors import InputError, RobotError
from chairprep.objects.generate import generate
from chairprep.robots import franka, manipulation as M
from chairprep.robots.interfaces import Arm, Humanoid, ObjectTracker, WristCamera
from chairprep.robots.twin import SimulatedTwin
from chairprep.robots.workcell import DEFAULT_WORKCELL as WC

ON_ITS_SIDE = np.array([[1.0, 0, 0], [0, 0, -1.0], [0, 1.0, 0]])
UPSIDE_DOWN = np.diag([1.0, -1.0, -1.0])


@pytest.fixture(scope="module")
def chair():
    return generate("four_leg_chair", 0)


def _up_in_object(R):
    return np.asarray(R).T @ [0.0, 0.0, 1.0]


def test_the_twin_puts_the_object_down_by_physics_at_its_home(chair):
    twin = SimulatedTwin(chair.mesh, handles=chair.handles, rotation=ON_ITS_SIDE, seed=0)
    world = twin.scene.object_world()
    assert world.bounds[0, 2] == pytest.approx(0.0, abs=2e-3)  # resting on the table
    np.testing.assert_allclose(world.bounds[:, :2].mean(axis=0), WC.object_home, atol=1e-9)
    # Released on its side it stays on its side: the chair's x axis (front) stays horizontal
    # and its seat normal (mesh +z) horizontal too.
    R = twin.T_world_object[:3, :3]
    assert abs(R[2, 2]) < 0.1
    robots = twin.robots()
    assert isinstance(robots.arm, Arm) and isinstance(robots.camera, WristCamera)
    assert isinstance(robots.tracker, ObjectTracker) and isinstance(robots.humanoid, Humanoid)
    # Same seed, same world.
    again = SimulatedTwin(chair.mesh, handles=chair.handles, rotation=ON_ITS_SIDE, seed=0)
    np.testing.assert_array_equal(again.T_world_object, twin.T_world_object)


def test_the_camera_is_where_the_arm_holds_it(chair):
    twin = SimulatedTwin(chair.mesh, handles=chair.handles, seed=0)
    frame = twin.robots().camera.capture()
    np.testing.assert_allclose(frame.T_world_camera, twin.panda.camera_pose(WC.arm_park), atol=1e-12)


def test_the_gripper_holds_only_at_a_handle_and_collisions_stop_the_arm(chair):
    twin = SimulatedTwin(chair.mesh, handles=chair.handles, rotation=UPSIDE_DOWN, seed=0)
    arm = twin.robots().arm
    assert arm.close_gripper(0.02) is False  # at the parking pose, nowhere near a handle
    arm.open_gripper()
    # Leaning forward from the parking pose until the hand is under the table top: stopped, and
    # the arm did not move.
    q = arm.joint_positions()
    q_low = q.copy()
    q_low[1] = 1.5
    spheres = twin.panda.spheres(q_low)
    assert np.min(spheres[:, 2] - spheres[:, 3]) < -0.05  # really below the table
    with pytest.raises(RobotError, match="collided"):
        arm.follow(np.linspace(q, q_low, 30))
    np.testing.assert_array_equal(arm.joint_positions(), q)
    with pytest.raises(InputError):
        arm.follow(np.zeros((3, 6)))
    with pytest.raises(RobotError, match="current configuration"):
        arm.follow(np.array([q_low]))


def _one_move(twin, chair, target_rotation):
    panda = twin.panda
    handles = {h.tag_id: np.asarray(h.pose) for h in chair.handles}
    grasps = M.handle_grasps(handles)
    v = np.asarray(chair.mesh.vertices)
    targets = [M.resting_pose(v, target_rotation, WC.object_home, 2 * math.pi * k / 8) for k in range(8)]
    move = M.find_pick_place(panda, chair.mesh, twin.T_world_object, targets, grasps)
    assert move is not None
    return move


def test_pick_and_place_on_the_twin_turns_the_chair_upright(chair):
    twin = SimulatedTwin(chair.mesh, handles=chair.handles, rotation=UPSIDE_DOWN, seed=0)
    move = _one_move(twin, chair, np.eye(3))
    info = M.execute_pick_place(twin.robots().arm, twin.panda, chair.mesh, move)
    assert info["handle"] == move.grasp.handle_id
    assert 0.0 <= info["descent"] <= M._PLACE_CLEARANCE + 1e-3  # IK tracks the TCP within a millimetre
    # The true chair now stands upright (its seat normal is world up) where it was put down.
    up = _up_in_object(twin.T_world_object[:3, :3])
    assert math.degrees(math.acos(np.clip(up @ [0.0, 0.0, 1.0], -1, 1))) < 3.0
    placed = twin.scene.object_world()
    np.testing.assert_allclose(placed.bounds[:, :2].mean(axis=0), WC.object_home, atol=0.02)
    assert twin.held is None
    np.testing.assert_allclose(twin.q, WC.arm_park, atol=1e-9)  # back at the parking pose


def test_the_weight_is_a_moulding_of_the_wall_thickness_or_a_solid():
    box = trimesh.creation.box(extents=(0.4, 0.3, 0.2))
    # A moulding: area 2(0.12 + 0.08 + 0.06) m^2 = 0.52 m^2 of 1.5 mm walls at 950 kg/m^3.
    assert SimulatedTwin(box, seed=0).object_mass == pytest.approx(0.52 * 0.0015 * 950.0, rel=1e-6)
    assert SimulatedTwin(box, wall=None, density=500.0, seed=0).object_mass == pytest.approx(0.024 * 500.0, rel=1e-3)
    # Walls thicker than half the smallest side: the solid is lighter, and wins.
    assert SimulatedTwin(box, wall=0.1, density=500.0, seed=0).object_mass == pytest.approx(0.024 * 500.0, rel=1e-3)
    with pytest.raises(InputError, match="wall"):
        SimulatedTwin(box, wall=-1.0)


def test_an_object_too_heavy_for_the_arm_trips_the_payload(chair):
    twin = SimulatedTwin(chair.mesh, handles=chair.handles, rotation=UPSIDE_DOWN, density=3000.0, wall=None, seed=0)
    assert twin.object_mass > franka.PAYLOAD
    move = _one_move(twin, chair, np.eye(3))
    with pytest.raises(RobotError, match="payload"):
        M.execute_pick_place(twin.robots().arm, twin.panda, chair.mesh, move)


def test_leaving_from_under_an_object_that_settled_onto_the_hand_is_not_a_collision():
    # The twin's settling does not see the hand. Let go with the fingers 3 cm deep in a box (as
    # when a released object tips onto the hand), the box settles where it was, around them:
    # the arm may withdraw from there, but coming back in is a collision again.
    box = trimesh.creation.box(extents=(0.2, 0.2, 0.2))
    twin = SimulatedTwin(box, seed=0)
    arm = twin.robots().arm
    top = twin.scene.object_world().bounds[1, 2]
    T = np.eye(4)
    T[:3, :3] = np.diag([1.0, -1.0, -1.0])          # approaching straight down
    T[:3, 3] = [WC.object_home[0], WC.object_home[1], top - 0.03]
    q_in = twin.panda.ik(T, franka.HOME)
    T_up = T.copy()
    T_up[2, 3] += 0.15
    q_out = twin.panda.ik(T_up, q_in)
    assert q_in is not None and q_out is not None
    path = np.linspace(q_in, q_out, 30)
    twin.q = q_in.copy()
    twin.held = np.linalg.inv(twin.panda.fk(q_in)) @ twin.T_world_object
    before = twin.T_world_object.copy()
    arm.open_gripper()
    np.testing.assert_allclose(twin.T_world_object[:3, 3], before[:3, 3], atol=5e-3)   # it stayed
    assert twin.resting_on_hand is not None and 9 in twin.resting_on_hand[1]          # on the fingers
    arm.follow(path)
    np.testing.assert_array_equal(arm.joint_positions(), q_out)
    with pytest.raises(RobotError, match="collided"):
        arm.follow(path[::-1])
