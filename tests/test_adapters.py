"""The real-hardware adapters against fake drivers: no hardware, no network.

Fake ``franky``, ``qi``, ``pyrealsense2`` and ``pupil_apriltags`` modules are put into
``sys.modules`` (the adapters import their driver inside the constructor), record the calls and
simulate just enough (odometry, a contact force, frames) to check the numbers.
"""

from __future__ import annotations

import math
import subprocess
import sys
import types

import numpy as np
import pytest

from chairprep.errors import InputError, RobotError
from chairprep.perception.camera import CameraIntrinsics, DepthFrame
from chairprep.robots.adapters import AprilTagTracker, FrankyArm, NaoHumanoid, RealRobots, RealSenseCamera
from chairprep.robots.interfaces import Arm, Humanoid, ObjectTracker, WristCamera


def _rot_z(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def _pose(R=np.eye(3), t=(0.0, 0.0, 0.0)):
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = R, t
    return T


# ------------------------------------------------------------------------------------------------
# A fake franky
# ------------------------------------------------------------------------------------------------


def _fake_franky():
    m = types.ModuleType("franky")

    class Exception_(Exception):
        pass

    class ControlException(Exception):
        pass

    class NetworkException(Exception):
        pass

    class GripperException(Exception):
        pass

    m.Exception, m.ControlException, m.NetworkException, m.GripperException = (
        Exception_, ControlException, NetworkException, GripperException)

    class Measure:
        """A value of the robot state (here: of the external force); arithmetic builds expressions."""

        def __init__(self, fn):
            self.fn = fn

        @staticmethod
        def _of(x):
            return x.fn if isinstance(x, Measure) else (lambda f, x=float(x): x)

        def __add__(self, o):
            a, b = self.fn, Measure._of(o)
            return Measure(lambda f: a(f) + b(f))

        def __sub__(self, o):
            a, b = self.fn, Measure._of(o)
            return Measure(lambda f: a(f) - b(f))

        def __mul__(self, o):
            a, b = self.fn, Measure._of(o)
            return Measure(lambda f: a(f) * b(f))

        def __gt__(self, o):
            a, b = self.fn, Measure._of(o)
            return Condition(lambda f: a(f) > b(f))

    class Condition:
        def __init__(self, fn):
            self.fn = fn

    Measure.FORCE_X = Measure(lambda f: f[0])
    Measure.FORCE_Y = Measure(lambda f: f[1])
    Measure.FORCE_Z = Measure(lambda f: f[2])
    m.Measure, m.Condition = Measure, Condition

    class Affine:
        def __init__(self, matrix=None):
            self.matrix = np.eye(4) if matrix is None else np.array(matrix, dtype=float)

    m.Affine = Affine
    m.ReferenceType = types.SimpleNamespace(Relative="Relative", Absolute="Absolute")

    class JointWaypoint:
        def __init__(self, target):
            self.target = np.array(target, dtype=float)

    class JointWaypointMotion:
        def __init__(self, waypoints, relative_dynamics_factor=1.0):
            self.waypoints, self.relative_dynamics_factor = list(waypoints), relative_dynamics_factor

    class CartesianMotion:
        def __init__(self, target, reference_type="Absolute", relative_dynamics_factor=1.0):
            self.target, self.reference_type = target, reference_type
            self.relative_dynamics_factor = relative_dynamics_factor
            self.reactions = []

        def add_reaction(self, reaction):
            self.reactions.append(reaction)

    class CartesianStopMotion:
        pass

    class Reaction:
        def __init__(self, condition, motion):
            self.condition, self.motion = condition, motion

    m.JointWaypoint, m.JointWaypointMotion, m.CartesianMotion = JointWaypoint, JointWaypointMotion, CartesianMotion
    m.CartesianStopMotion, m.Reaction = CartesianStopMotion, Reaction

    class Robot:
        """Joint state, a TCP pose (O_T_EE), an external force with a contact plane ahead."""

        instances = []

        def __init__(self, host):
            if host == "unreachable":
                raise NetworkException("libfranka: Connection timeout")
            self.host = host
            self.q = np.array([0.0, -0.5, 0.0, -2.0, 0.0, 1.5, 0.8])
            self.O_T_EE = _pose(np.diag([1.0, -1.0, -1.0]), (0.5, 0.0, 0.3))  # pointing down
            self.F_T_EE = _pose(t=(0.0, 0.0, 0.1034))
            self.f0 = np.zeros(3)  # external force before contact
            self.contact_at = None  # metres along the motion; None: no contact
            self.stiffness = 1000.0  # N/m once in contact
            self.relative_dynamics_factor = 1.0
            self.moves, self.recoveries, self.fail_next = [], 0, None
            Robot.instances.append(self)

        @property
        def current_joint_state(self):
            return types.SimpleNamespace(position=self.q.copy())

        @property
        def current_cartesian_state(self):
            return types.SimpleNamespace(pose=types.SimpleNamespace(end_effector_pose=Affine(self.O_T_EE)))

        @property
        def state(self):
            return types.SimpleNamespace(O_F_ext_hat_K=np.concatenate([self.f0, np.zeros(3)]),
                                         F_T_EE=Affine(self.F_T_EE))

        def recover_from_errors(self):
            self.recoveries += 1
            return True

        def move(self, motion):
            self.moves.append(motion)
            if self.fail_next is not None:
                exc, self.fail_next = self.fail_next, None
                raise exc
            if isinstance(motion, JointWaypointMotion):
                self.q = motion.waypoints[-1].target.copy()
                return
            assert motion.reference_type == "Relative"
            # The relative target is in the end effector frame.
            goal = self.O_T_EE[:3, :3] @ motion.target.matrix[:3, 3]
            length = float(np.linalg.norm(goal))
            u = goal / length
            s = 0.0
            for s in np.arange(0.0, length + 1e-12, 0.0005):
                push = 0.0 if self.contact_at is None or s < self.contact_at else self.stiffness * (s - self.contact_at)
                force = self.f0 - push * u  # the surface pushes back against the motion
                if any(r.condition.fn(force) for r in motion.reactions):
                    break
            self.O_T_EE = self.O_T_EE.copy()
            self.O_T_EE[:3, 3] += s * u

    class Gripper:
        def __init__(self, host):
            self.host = host
            self.object_width = 0.04  # what is between the fingers (0: nothing)
            self.grasps, self.opens, self.open_result, self.fail_next = [], [], True, None

        def grasp(self, width, speed, force, epsilon_inner=0.005, epsilon_outer=0.005):
            self.grasps.append(dict(width=width, speed=speed, force=force, epsilon_inner=epsilon_inner,
                                    epsilon_outer=epsilon_outer))
            if self.fail_next is not None:
                exc, self.fail_next = self.fail_next, None
                raise exc
            return width - epsilon_inner < self.object_width < width + epsilon_outer

        def open(self, speed):
            self.opens.append(speed)
            return self.open_result

    m.Robot, m.Gripper = Robot, Gripper
    return m


@pytest.fixture
def franky(monkeypatch):
    m = _fake_franky()
    monkeypatch.setitem(sys.modules, "franky", m)
    return m


def _arm(franky, **kw):
    arm = FrankyArm("172.16.0.2", **kw)
    return arm, franky.Robot.instances[-1], arm._d.gripper


class TestFrankyArm:
    def test_protocol_and_state(self, franky):
        arm, robot, _ = _arm(franky)
        assert isinstance(arm, Arm)
        assert robot.host == "172.16.0.2" and robot.relative_dynamics_factor == 0.2
        np.testing.assert_allclose(arm.joint_positions(), robot.q)
        assert arm.joint_positions().shape == (7,)

    def test_poses(self, franky):
        T_wb = _pose(_rot_z(math.pi / 2), (1.0, 2.0, 0.0))
        arm, robot, _ = _arm(franky, T_world_base=T_wb)
        np.testing.assert_allclose(arm.ee_pose(), T_wb @ robot.O_T_EE)
        np.testing.assert_allclose(arm.flange_pose(), T_wb @ robot.O_T_EE @ np.linalg.inv(robot.F_T_EE))

    def test_follow_decimates_a_dense_straight_path(self, franky):
        arm, robot, _ = _arm(franky)
        q0 = robot.q.copy()
        path = q0 + np.linspace(0.0, 0.6, 61)[:, None] * np.eye(7)[0]
        arm.follow(path)
        motion = robot.moves[-1]
        targets = np.array([w.target for w in motion.waypoints])
        # A straight 0.6 rad line in segments of at most 0.25 rad: three equal segments.
        np.testing.assert_allclose(targets[:, 0] - q0[0], [0.2, 0.4, 0.6], atol=1e-12)
        np.testing.assert_allclose(targets[:, 1:], np.tile(q0[1:], (3, 1)))
        assert motion.relative_dynamics_factor == 1.0
        np.testing.assert_allclose(arm.joint_positions(), path[-1])

    def test_follow_keeps_corners_and_slows_when_holding(self, franky):
        arm, robot, _ = _arm(franky)
        q0 = robot.q.copy()
        e0, e1 = np.eye(7)[0], np.eye(7)[1]
        leg1 = q0 + np.linspace(0.0, 0.1, 11)[:, None] * e0
        leg2 = leg1[-1] + np.linspace(0.0, 0.1, 11)[1:, None] * e1
        arm.follow(np.vstack([leg1, leg2]), holding=True)
        motion = robot.moves[-1]
        targets = np.array([w.target for w in motion.waypoints])
        np.testing.assert_allclose(targets, [q0 + 0.1 * e0, q0 + 0.1 * e0 + 0.1 * e1], atol=1e-12)
        assert motion.relative_dynamics_factor == 0.5

    def test_follow_refuses_a_path_elsewhere_and_bad_shapes(self, franky):
        arm, robot, _ = _arm(franky)
        with pytest.raises(RobotError, match="does not start"):
            arm.follow(robot.q[None] + 0.2)
        with pytest.raises(InputError):
            arm.follow(np.zeros((3, 6)))
        assert robot.moves == []

    def test_reflex_maps_to_robot_error_and_recovers(self, franky):
        arm, robot, _ = _arm(franky)
        robot.fail_next = franky.ControlException("cartesian_reflex")
        with pytest.raises(RobotError, match="cartesian_reflex"):
            arm.follow(robot.q[None] + 0.01)
        assert robot.recoveries == 1

    def test_move_until_contact_down(self, franky):
        arm, robot, _ = _arm(franky, T_world_base=_pose(_rot_z(math.pi / 2), (1.0, 2.0, 0.0)))
        robot.f0 = np.array([0.0, 0.0, -4.9])  # a held 0.5 kg object's weight: not a contact
        robot.contact_at = 0.03
        moved = arm.move_until_contact(np.array([0.0, 0.0, -1.0]), 0.1, 5.0)
        motion = robot.moves[-1]
        # World down is base down; the hand points down, so that is +z of the end effector frame.
        np.testing.assert_allclose(motion.target.matrix[:3, 3], [0.0, 0.0, 0.1], atol=1e-12)
        assert motion.reference_type == "Relative" and motion.relative_dynamics_factor == 0.25
        assert isinstance(motion.reactions[0].motion, franky.CartesianStopMotion)
        # Contact at 3 cm, then 5 N at 1000 N/m: 5 mm further (the fake steps 0.5 mm).
        assert moved == pytest.approx(0.035, abs=0.001)

    def test_move_until_contact_sideways_without_contact(self, franky):
        arm, robot, _ = _arm(franky, T_world_base=_pose(_rot_z(math.pi / 2)))
        moved = arm.move_until_contact(np.array([1.0, 0.0, 0.0]), 0.1, 5.0)
        # World +x is base -y (base turned 90 deg about z); the hand's y is base -y.
        np.testing.assert_allclose(robot.moves[-1].target.matrix[:3, 3], [0.0, 0.1, 0.0], atol=1e-12)
        assert moved == pytest.approx(0.1, abs=1e-9)

    def test_move_until_contact_rejects_bad_direction(self, franky):
        arm, _, _ = _arm(franky)
        with pytest.raises(InputError):
            arm.move_until_contact(np.array([0.0, 0.0, -2.0]), 0.1, 5.0)

    def test_gripper(self, franky):
        arm, _, gripper = _arm(franky)
        assert arm.close_gripper(0.04, force=30.0) is True
        assert gripper.grasps[-1] == dict(width=0.04, speed=0.05, force=30.0, epsilon_inner=0.01,
                                          epsilon_outer=0.01)
        assert arm.close_gripper(0.07) is False  # nothing 7 cm wide there
        gripper.fail_next = franky.GripperException("grasp failed")
        with pytest.raises(RobotError, match="grasp failed"):
            arm.close_gripper(0.04)
        with pytest.raises(InputError):
            arm.close_gripper(0.2)
        arm.open_gripper()
        assert gripper.opens == [0.05]
        gripper.open_result = False
        with pytest.raises(RobotError, match="did not open"):
            arm.open_gripper()

    def test_connection_failure(self, franky):
        with pytest.raises(RobotError, match="cannot connect.*Connection timeout"):
            FrankyArm("unreachable")

    def test_missing_driver(self, monkeypatch):
        monkeypatch.setitem(sys.modules, "franky", None)
        with pytest.raises(RobotError, match=r"pip install 'chairprep\[franka\]'") as info:
            FrankyArm("172.16.0.2")
        assert "real-time" in str(info.value)


# ------------------------------------------------------------------------------------------------
# A fake qi with ALMotion
# ------------------------------------------------------------------------------------------------


class _FakeMotion:
    def __init__(self):
        self.odom = np.array([0.2, 0.1, 0.0])
        self.slip = 1.0  # fraction of each commanded translation actually walked
        self.move_result = True
        self.awake = False
        self.calls = []

    def getRobotPosition(self, use_sensors):
        self.calls.append(("getRobotPosition", use_sensors))
        return self.odom.tolist()

    def robotIsWakeUp(self):
        return self.awake

    def wakeUp(self):
        self.calls.append(("wakeUp",))
        self.awake = True

    def moveInit(self):
        self.calls.append(("moveInit",))

    def moveTo(self, x, y, theta):
        self.calls.append(("moveTo", x, y, theta))
        c, s = math.cos(self.odom[2]), math.sin(self.odom[2])
        x, y = self.slip * x, self.slip * y
        self.odom = np.array([self.odom[0] + c * x - s * y, self.odom[1] + s * x + c * y, self.odom[2] + theta])
        return self.move_result

    def getAngles(self, names, use_sensors):
        self.calls.append(("getAngles", list(names), use_sensors))
        return [0.0] * len(names)

    def angleInterpolation(self, names, angles, times, absolute):
        self.calls.append(("angleInterpolation", names, angles, times, absolute))

    def openHand(self, name):
        self.calls.append(("openHand", name))

    def moves(self):
        return [c[1:] for c in self.calls if c[0] == "moveTo"]


@pytest.fixture
def almotion(monkeypatch):
    motion = _FakeMotion()
    qi = types.ModuleType("qi")

    class Session:
        def connect(self, url):
            if "unreachable" in url:
                raise RuntimeError(f"Connection refused: {url}")
            self.url = url

        def service(self, name):
            if name != "ALMotion":
                raise RuntimeError(f"service {name} not found")
            return motion

    qi.Session = Session
    monkeypatch.setitem(sys.modules, "qi", qi)
    return motion


# NAO's odometry frame is at (1.0, 0.5) in the world, turned 90 degrees; NAO's odometry reads
# (0.2, 0.1, 0): in the world it stands at (1.0 - 0.1, 0.5 + 0.2) = (0.9, 0.7), facing +y.
_T_WORLD_ODOM = (1.0, 0.5, math.pi / 2)


class TestNaoHumanoid:
    def test_protocol_and_se2(self, almotion):
        nao = NaoHumanoid("tcp://nao.test:9559", T_world_odom=_T_WORLD_ODOM)
        assert isinstance(nao, Humanoid)
        np.testing.assert_allclose(nao.se2(), [0.9, 0.7, math.pi / 2], atol=1e-12)
        assert ("getRobotPosition", True) in almotion.calls

    def test_se2_matrix_and_calibration(self, almotion):
        c, s = math.cos(math.pi / 2), math.sin(math.pi / 2)
        nao = NaoHumanoid(T_world_odom=[[c, -s, 1.0], [s, c, 0.5], [0.0, 0.0, 1.0]])
        np.testing.assert_allclose(nao.se2(), [0.9, 0.7, math.pi / 2], atol=1e-12)
        nao.calibrate((2.0, -1.0, 0.3))
        np.testing.assert_allclose(nao.se2(), [2.0, -1.0, 0.3], atol=1e-12)

    def test_localisation_replaces_odometry(self, almotion):
        nao = NaoHumanoid(localisation=lambda: (3.0, 2.0, 0.1))
        np.testing.assert_allclose(nao.se2(), [3.0, 2.0, 0.1])

    def test_walk_sends_robot_frame_targets(self, almotion):
        nao = NaoHumanoid(T_world_odom=_T_WORLD_ODOM)
        nao.walk(np.array([[0.9, 0.7, math.pi / 2], [0.9, 1.0, math.pi]]))
        # Facing +y, a target 0.3 m further in +y is 0.3 m straight ahead, then a quarter turn left.
        (step,) = almotion.moves()
        np.testing.assert_allclose(step, [0.3, 0.0, math.pi / 2], atol=1e-12)
        assert ("wakeUp",) in almotion.calls and ("moveInit",) in almotion.calls
        x, y, yaw = nao.se2()
        np.testing.assert_allclose([x, y, math.cos(yaw), math.sin(yaw)], [0.9, 1.0, -1.0, 0.0], atol=1e-12)

    def test_walk_corrects_odometry_each_step(self, almotion):
        almotion.slip = 0.9  # NAO walks only 90 % of each step
        nao = NaoHumanoid(T_world_odom=_T_WORLD_ODOM)
        nao.walk(np.array([[0.9, 0.7, math.pi / 2], [0.9, 0.9, math.pi / 2], [0.9, 1.1, math.pi / 2]]))
        # Step 1: 0.2 m ahead, of which 0.18 m walked (NAO at y = 0.88); step 2: the 0.22 m left.
        np.testing.assert_allclose(almotion.moves(), [[0.2, 0.0, 0.0], [0.22, 0.0, 0.0]], atol=1e-12)

    def test_walk_decimates_a_dense_path(self, almotion):
        nao = NaoHumanoid(T_world_odom=_T_WORLD_ODOM)
        y = np.linspace(0.7, 1.0, 31)
        nao.walk(np.column_stack([np.full_like(y, 0.9), y, np.full_like(y, math.pi / 2)]))
        assert 3 <= len(almotion.moves()) <= 4
        np.testing.assert_allclose(nao.se2(), [0.9, 1.0, math.pi / 2], atol=1e-9)

    def test_walk_failures(self, almotion):
        nao = NaoHumanoid(T_world_odom=_T_WORLD_ODOM)
        with pytest.raises(RobotError, match="calibrated"):
            nao.walk(np.array([[3.0, 3.0, 0.0], [3.5, 3.0, 0.0]]))
        almotion.move_result = False
        with pytest.raises(RobotError, match="walk was stopped"):
            nao.walk(np.array([[0.9, 0.7, math.pi / 2], [0.9, 1.0, math.pi / 2]]))
        with pytest.raises(InputError):
            nao.walk(np.zeros((4, 2)))

    def test_place_bear(self, almotion):
        nao = NaoHumanoid(T_world_odom=_T_WORLD_ODOM)
        names = ["HipPitch", "LShoulderRoll", "HeadYaw", "HipRoll"]
        trajectory = np.array([[-0.5, 0.2, 0.1, 0.1], [-1.0, 0.2, 0.1, 0.1]])
        nao.place_bear(trajectory, names, _pose(t=(0.9, 0.9, 0.3)))
        (call,) = [c for c in almotion.calls if c[0] == "angleInterpolation"]
        _, joints, angles, times, absolute = call
        assert joints == ["LHipPitch", "RHipPitch", "LShoulderRoll", "HeadYaw", "LHipRoll", "RHipRoll"]
        # Pitch pairs share the angle, roll pairs mirror it.
        np.testing.assert_allclose(angles, [[-0.5, -1.0], [-0.5, -1.0], [0.2, 0.2], [0.1, 0.1], [0.1, 0.1],
                                            [-0.1, -0.1]])
        # From the current (zero) angles 0.5 rad, then 0.5 rad more, at 0.5 rad/s: 1 s each.
        np.testing.assert_allclose(times, [[1.0, 2.0]] * 6)
        assert absolute is True
        hands = [c[1] for c in almotion.calls if c[0] == "openHand"]
        assert hands == ["LHand", "RHand"]
        np.testing.assert_allclose(almotion.moves()[-1], [-0.1, 0.0, 0.0])
        order = [c[0] for c in almotion.calls if c[0] in ("angleInterpolation", "openHand", "moveTo")]
        assert order == ["angleInterpolation", "openHand", "openHand", "moveTo"]

    def test_place_bear_refusals(self, almotion):
        nao = NaoHumanoid(T_world_odom=_T_WORLD_ODOM)
        with pytest.raises(RobotError, match="reach"):
            nao.place_bear(np.zeros((2, 1)), ["HipPitch"], _pose(t=(3.0, 3.0, 0.3)))
        with pytest.raises(InputError, match="unknown NAO joint"):
            nao.place_bear(np.zeros((2, 1)), ["Tail"], _pose(t=(0.9, 0.9, 0.3)))
        with pytest.raises(InputError, match="more than once"):
            nao.place_bear(np.zeros((2, 2)), ["HipPitch", "LHipPitch"], _pose(t=(0.9, 0.9, 0.3)))
        with pytest.raises(InputError):
            nao.place_bear(np.zeros((2, 3)), ["HipPitch"], _pose(t=(0.9, 0.9, 0.3)))
        assert not [c for c in almotion.calls if c[0] == "angleInterpolation"]

    def test_connection_failure(self, almotion):
        with pytest.raises(RobotError, match="Connection refused"):
            NaoHumanoid("tcp://unreachable:9559")

    def test_missing_driver(self, monkeypatch):
        monkeypatch.setitem(sys.modules, "qi", None)
        with pytest.raises(RobotError, match=r"pip install 'chairprep\[nao\]'"):
            NaoHumanoid()


# ------------------------------------------------------------------------------------------------
# A fake pyrealsense2 and a fake pupil_apriltags
# ------------------------------------------------------------------------------------------------

_W, _H = 8, 6


def _fake_pyrealsense2():
    rs = types.ModuleType("pyrealsense2")

    class error(RuntimeError):
        pass

    rs.error = error
    rs.stream = types.SimpleNamespace(depth="depth", color="color")
    rs.format = types.SimpleNamespace(z16="z16", rgb8="rgb8")
    intr = types.SimpleNamespace(width=_W, height=_H, fx=6.0, fy=6.5, ppx=3.6, ppy=2.4)
    rs.state = types.SimpleNamespace(waits=0, started=None, stopped=False, fail=False, devices=[])

    class Frame:
        def __init__(self, data):
            self.data = data

        def get_data(self):
            return self.data

        def __bool__(self):
            return True

    class FrameSet:
        def get_depth_frame(self):
            return Frame(np.full((_H, _W), 1234, dtype=np.uint16))

        def get_color_frame(self):
            rgb = np.zeros((_H, _W, 3), dtype=np.uint8)
            rgb[..., 0] = 200
            return Frame(rgb)

    class config:
        def __init__(self):
            self.streams = []

        def enable_device(self, serial):
            rs.state.devices.append(serial)

        def enable_stream(self, *args):
            self.streams.append(args)

    class pipeline:
        def start(self, cfg):
            rs.state.started = cfg.streams
            sensor = types.SimpleNamespace(get_depth_scale=lambda: 0.001)
            device = types.SimpleNamespace(first_depth_sensor=lambda: sensor)
            stream = types.SimpleNamespace(
                as_video_stream_profile=lambda: types.SimpleNamespace(get_intrinsics=lambda: intr))
            return types.SimpleNamespace(get_device=lambda: device, get_stream=lambda s: stream)

        def wait_for_frames(self, timeout_ms):
            rs.state.waits += 1
            if rs.state.fail:
                raise error("Frame didn't arrive within 5000")
            return FrameSet()

        def stop(self):
            rs.state.stopped = True

    class align:
        def __init__(self, to):
            assert to == "color"

        def process(self, frames):
            return frames

    rs.config, rs.pipeline, rs.align = config, pipeline, align
    return rs


@pytest.fixture
def rs(monkeypatch):
    m = _fake_pyrealsense2()
    monkeypatch.setitem(sys.modules, "pyrealsense2", m)
    return m


_T_FLANGE_CAMERA = _pose(_rot_z(math.pi / 2), (0.05, 0.0, 0.02))


class TestRealSenseCamera:
    def test_capture(self, rs):
        T_wf = _pose(_rot_z(0.3), (0.4, -0.1, 0.6))
        camera = RealSenseCamera(lambda: T_wf, _T_FLANGE_CAMERA, serial="123", width=_W, height=_H, warmup_frames=3)
        assert isinstance(camera, WristCamera)
        assert rs.state.devices == ["123"] and rs.state.waits == 3
        assert ("depth", _W, _H, "z16", 30) in rs.state.started and ("color", _W, _H, "rgb8", 30) in rs.state.started
        frame = camera.capture()
        assert isinstance(frame, DepthFrame)
        assert frame.depth.dtype == np.float32
        np.testing.assert_allclose(frame.depth, 1.234, rtol=1e-6)
        assert frame.intrinsics == CameraIntrinsics(width=_W, height=_H, fx=6.0, fy=6.5, cx=3.6, cy=2.4)
        np.testing.assert_allclose(frame.T_world_camera, T_wf @ _T_FLANGE_CAMERA)
        assert frame.rgb.shape == (_H, _W, 3) and frame.rgb[0, 0, 0] == 200
        camera.close()
        assert rs.state.stopped
        with pytest.raises(RobotError, match="closed"):
            camera.capture()

    def test_driver_failure(self, rs):
        camera = RealSenseCamera(lambda: np.eye(4), np.eye(4), warmup_frames=0)
        rs.state.fail = True
        with pytest.raises(RobotError, match="didn't arrive"):
            camera.capture()

    def test_bad_mount(self, rs):
        with pytest.raises(InputError):
            RealSenseCamera(lambda: np.eye(4), np.ones((4, 4)))

    def test_missing_driver(self, monkeypatch):
        monkeypatch.setitem(sys.modules, "pyrealsense2", None)
        with pytest.raises(RobotError, match="pip install pyrealsense2"):
            RealSenseCamera(lambda: np.eye(4), np.eye(4))


@pytest.fixture
def apriltags(monkeypatch):
    m = types.ModuleType("pupil_apriltags")
    m.calls, m.detections = [], []

    class Detector:
        def __init__(self, families="tag36h11", nthreads=1, quad_decimate=2.0):
            m.params = dict(families=families, nthreads=nthreads, quad_decimate=quad_decimate)

        def detect(self, img, estimate_tag_pose=False, camera_params=None, tag_size=None):
            m.calls.append(dict(img=img, estimate_tag_pose=estimate_tag_pose, camera_params=camera_params,
                                tag_size=tag_size))
            return list(m.detections)

    m.Detector = Detector
    monkeypatch.setitem(sys.modules, "pupil_apriltags", m)
    return m


def _det(tag_id, t, hamming=0):
    return types.SimpleNamespace(tag_id=tag_id, hamming=hamming, decision_margin=50.0, pose_R=np.eye(3),
                                 pose_t=np.array(t, dtype=float).reshape(3, 1))


def _frame(T, rgb=True):
    K = CameraIntrinsics(width=_W, height=_H, fx=6.0, fy=6.5, cx=3.6, cy=2.4)
    return DepthFrame(depth=np.ones((_H, _W), np.float32), intrinsics=K, T_world_camera=T,
                      rgb=np.full((_H, _W, 3), 128, np.uint8) if rgb else None)


class TestAprilTagTracker:
    def test_detect(self, apriltags):
        tracker = AprilTagTracker(0.03, tag_ids=[3, 5])
        assert isinstance(tracker, ObjectTracker)
        assert apriltags.params == dict(families="tag36h11", nthreads=1, quad_decimate=1.0)
        apriltags.detections = [_det(5, (0.1, 0.0, 0.4)), _det(3, (0.0, 0.0, 0.5)), _det(9, (0.0, 0.1, 0.5)),
                                _det(3, (0.0, 0.0, 0.6), hamming=1)]
        T_wc0 = _pose(_rot_z(0.4), (0.2, 0.3, 0.5))
        T_wc1 = _pose(np.diag([1.0, -1.0, -1.0]), (0.0, 0.0, 1.0))  # looking straight down
        found = tracker.detect([_frame(T_wc0), _frame(T_wc1)])
        assert [(d.frame_index, d.tag_id) for d in found] == [(0, 3), (0, 5), (1, 3), (1, 5)]
        call = apriltags.calls[0]
        assert call["estimate_tag_pose"] and call["tag_size"] == 0.03
        assert call["camera_params"] == (6.0, 6.5, 3.6, 2.4)
        assert call["img"].dtype == np.uint8 and call["img"].shape == (_H, _W) and call["img"][0, 0] == 128
        # Tag 3, 0.5 m ahead of the camera down the optical axis, facing it (AprilTag's z into the tag).
        d = found[2]
        np.testing.assert_allclose(d.position, [0.0, 0.0, 0.5], atol=1e-12)
        np.testing.assert_allclose(d.normal, [0.0, 0.0, 1.0], atol=1e-12)  # up, towards the camera
        np.testing.assert_allclose(d.T_world_tag[:3, 0], T_wc1[:3, 0], atol=1e-12)
        np.testing.assert_allclose(found[0].position, T_wc0[:3, :3] @ [0.0, 0.0, 0.5] + T_wc0[:3, 3])
        np.testing.assert_allclose(found[0].normal, -T_wc0[:3, 2], atol=1e-12)

    def test_needs_colour(self, apriltags):
        with pytest.raises(InputError, match="colour"):
            AprilTagTracker(0.03).detect([_frame(np.eye(4), rgb=False)])

    def test_missing_driver(self, monkeypatch):
        monkeypatch.setitem(sys.modules, "pupil_apriltags", None)
        with pytest.raises(RobotError, match="pip install pupil-apriltags"):
            AprilTagTracker(0.03)


# ------------------------------------------------------------------------------------------------
# The package
# ------------------------------------------------------------------------------------------------


def test_real_robots(franky, almotion, rs, apriltags):
    arm = FrankyArm("172.16.0.2")
    robots = RealRobots(arm=arm, camera=RealSenseCamera(arm.flange_pose, np.eye(4), warmup_frames=0),
                        tracker=AprilTagTracker(0.03), humanoid=NaoHumanoid())
    robots.close()
    assert rs.state.stopped
    with pytest.raises(InputError, match="arm must implement"):
        RealRobots(arm=object(), camera=robots.camera, tracker=robots.tracker, humanoid=robots.humanoid)


def test_import_loads_no_driver():
    code = (
        "import sys\n"
        "import chairprep.robots.adapters as a\n"
        "a.FrankyArm, a.NaoHumanoid, a.RealSenseCamera, a.AprilTagTracker, a.RealRobots\n"
        "drivers = {'franky', 'qi', 'pyrealsense2', 'pupil_apriltags'} & set(sys.modules)\n"
        "assert not drivers, drivers\n"
    )
    subprocess.run([sys.executable, "-c", code], check=True, timeout=60)
