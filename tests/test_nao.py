"""NAO: kinematics against the published dimensions, SE(2) walking with OMPL, the seating check."""

from __future__ import annotations

import math

import numpy as np
import pytest
import trimesh

from chairprep.errors import InputError, PlanningError
from chairprep.objects.generate import generate
from chairprep.robots import nao
from chairprep.robots.bear import TeddyBear, bear_release_pose
from chairprep.robots.workcell import DEFAULT_WORKCELL

from shapes import box, make_armchair, make_chair

# The documentation's numbers, in millimetres, typed again here rather than read from the module.
SHOULDER = np.array([0.0, 98.0, 100.0]) / 1000
ARM = (105.0 + 55.95 + 57.75) / 1000
ELBOW_Y = 15.0 / 1000
STRAIGHT_TORSO_Z = (45.19 + 102.9 + 100.0 + 85.0) / 1000
TABLE = ((-0.8, -0.4), (0.8, 0.4))
BEAR = (0.12, 0.15, 0.25)


def rz(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def pose(R: np.ndarray, p) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3] = R
    T[:3, 3] = p
    return T


def _segment_box_distance(p0, p1, lo, hi, n: int = 200) -> float:
    """Smallest distance from a segment to an axis-aligned box, by dense sampling (1 mm or finer
    for the capsules here); 0 inside."""
    t = np.linspace(0.0, 1.0, n)[:, None]
    P = np.asarray(p0) + t * (np.asarray(p1) - np.asarray(p0))
    return float(np.linalg.norm(np.maximum(0.0, np.maximum(lo - P, P - hi)), axis=1).min())


@pytest.fixture(scope="module")
def chair() -> trimesh.Trimesh:
    return make_chair()


@pytest.fixture(scope="module")
def normal_plan(chair):
    return nao.plan_seating([0.02, 0.0, 0.30], 0.0, chair, BEAR, bounds=TABLE)


# ------------------------------------------------------------------------------------------------
# Kinematics


def test_constants_match_documentation():
    d = nao.DIMENSIONS
    assert d["UpperArmLength"] == pytest.approx(0.105) and d["LowerArmLength"] == pytest.approx(0.05595)
    assert d["ThighLength"] == pytest.approx(0.100) and d["TibiaLength"] == pytest.approx(0.1029)
    lim = nao.JOINT_LIMITS
    assert np.rad2deg(lim["LShoulderPitch"]) == pytest.approx((-119.5, 119.5), abs=0.05)
    assert np.rad2deg(lim["LShoulderRoll"]) == pytest.approx((-18.0, 76.0), abs=0.05)
    assert np.rad2deg(lim["RShoulderRoll"]) == pytest.approx((-76.0, 18.0), abs=0.05)
    assert np.rad2deg(lim["LElbowRoll"]) == pytest.approx((-88.5, -2.0), abs=0.05)
    assert np.rad2deg(lim["RElbowRoll"]) == pytest.approx((2.0, 88.5), abs=0.05)
    assert np.rad2deg(lim["LWristYaw"]) == pytest.approx((-104.5, 104.5), abs=0.05)
    assert np.rad2deg(lim["HipPitch"]) == pytest.approx((-88.0, 27.7), abs=0.1)
    assert np.rad2deg(lim["KneePitch"]) == pytest.approx((-5.3, 121.0), abs=0.1)
    assert np.rad2deg(lim["AnklePitch"]) == pytest.approx((-68.0, 53.0), abs=0.2)
    assert nao.HEIGHT == 0.574
    assert 0.13 <= nao.FOOTPRINT_RADIUS <= 0.16
    assert len(nao.ARM_JOINTS["L"]) == len(nao.ARM_JOINTS["R"]) == 5 and len(nao.LEG_JOINTS) == 3


@pytest.mark.parametrize("side, sy", [("L", 1.0), ("R", -1.0)])
def test_stretched_arm_fk(side, sy):
    robot = nao.Nao()
    # Elbow roll 0 is 2 deg outside its range, so the limit check is off for this reference pose.
    H = robot.arm_fk(side, np.zeros(5), check_limits=False)
    expected = SHOULDER * [1, sy, 1] + [ARM, sy * ELBOW_Y, 0.0]
    np.testing.assert_allclose(H[:3, 3], expected, atol=1e-9)
    np.testing.assert_allclose(H[:3, :3], np.eye(3), atol=1e-12)
    # Positive shoulder pitch lowers the arm: at +90 deg it hangs straight down.
    H = robot.arm_fk(side, [math.pi / 2, 0, 0, 0, 0], check_limits=False)
    np.testing.assert_allclose(H[:3, 3], SHOULDER * [1, sy, 1] + [0.0, sy * ELBOW_Y, -ARM], atol=1e-9)
    # In the world: the torso transform applies as a rigid motion.
    T = pose(rz(0.8), [0.3, -0.1, 0.33])
    Hw = robot.arm_fk(side, np.zeros(5), T, check_limits=False)
    np.testing.assert_allclose(Hw[:3, 3], rz(0.8) @ expected + [0.3, -0.1, 0.33], atol=1e-9)


def random_arm_q(rng, side):
    lo, hi = np.array([nao.JOINT_LIMITS[n] for n in nao.ARM_JOINTS[side]]).T
    return rng.uniform(lo, hi)


@pytest.mark.parametrize("side", ["L", "R"])
def test_arm_ik_round_trip(side):
    robot = nao.Nao()
    rng = np.random.default_rng(7)
    T = pose(rz(-2.0), [0.2, 0.1, 0.3])
    for _ in range(40):
        q = random_arm_q(rng, side)
        H = robot.arm_fk(side, q, T)
        palm = -H[:3, 2]
        sol = robot.arm_ik(side, H[:3, 3], T, palm_normal=palm)
        assert sol is not None
        assert robot.within_limits(nao.ARM_JOINTS[side], sol)
        H2 = robot.arm_fk(side, sol, T)
        np.testing.assert_allclose(H2[:3, 3], H[:3, 3], atol=1e-6)
        # The swivel grid is 2.5 deg, so the palm comes back within a few degrees.
        assert math.degrees(math.acos(np.clip(-H2[:3, 2] @ palm, -1, 1))) < 6.0


def test_arm_ik_reach_and_tolerance():
    robot = nao.Nao()
    s = SHOULDER
    assert robot.arm_ik("L", s + [0.5, 0.0, 0.0]) is None
    # 5 mm beyond the stretched arm: accepted within the default 1 cm, refused at 1 mm.
    reach = math.hypot(ARM, ELBOW_Y)
    far = s + [reach + 0.005, 0.0, 0.0]
    q = robot.arm_ik("L", far)
    assert q is not None
    assert np.linalg.norm(robot.arm_fk("L", q)[:3, 3] - far) < 0.01
    assert robot.arm_ik("L", far, tol=0.001) is None
    # Right at the shoulder: closer than the elbow can fold (88.5 deg).
    assert robot.arm_ik("R", s * [1, -1, 1] + [0.02, 0.0, 0.0]) is None


def test_joint_limits_enforced():
    robot = nao.Nao()
    with pytest.raises(InputError, match="LShoulderRoll"):
        robot.arm_fk("L", [0.0, -0.5, 0.0, -0.5, 0.0])
    with pytest.raises(InputError, match="RElbowRoll"):
        robot.arm_fk("R", [0.0, 0.0, 0.0, -0.5, 0.0])
    with pytest.raises(InputError, match="KneePitch"):
        robot.torso_pose([0, 0, 0], [0.0, -0.3, 0.3])
    assert not robot.within_limits(nao.LEG_JOINTS, [0.0, 2.2, -1.0])
    # IK never leaves the limits, whatever the target.
    rng = np.random.default_rng(3)
    for _ in range(60):
        target = SHOULDER + rng.uniform(-0.22, 0.22, 3)
        for side in "LR":
            q = robot.arm_ik(side, target * [1, 1 if side == "L" else -1, 1])
            if q is not None:
                assert robot.within_limits(nao.ARM_JOINTS[side], q)


def test_torso_pose_straight_crouched_and_leaning():
    robot = nao.Nao()
    T = robot.torso_pose([0.1, -0.2, 0.7], [0.0, 0.0, 0.0])
    np.testing.assert_allclose(T[:3, 3], [0.1, -0.2, STRAIGHT_TORSO_Z], atol=1e-9)
    np.testing.assert_allclose(T[:3, :3], rz(0.7), atol=1e-12)
    # Crouch: hips 3 cm lower, torso level, soles flat (the three pitches cancel).
    q = robot.leg_posture(0.03, 0.0)
    assert robot.within_limits(nao.LEG_JOINTS, q)
    assert q[0] < 0 < q[1] and q[2] < 0   # hip flexed, knee bent, ankle dorsiflexed (NAO's signs)
    assert q.sum() == pytest.approx(0.0, abs=1e-12)
    T = robot.torso_pose([0, 0, 0], q)
    assert T[2, 3] == pytest.approx(STRAIGHT_TORSO_Z - 0.03, abs=1e-9)
    np.testing.assert_allclose(T[:3, :3], np.eye(3), atol=1e-12)
    # Knee bend from the law of cosines on the published thigh and tibia.
    a, b = 0.100, 0.1029
    L = a + b - 0.03
    assert q[1] == pytest.approx(math.pi - math.acos((a * a + b * b - L * L) / (2 * a * b)), abs=1e-9)
    # Lean 0.3 rad forward with the hips over the ankles: the torso's z axis tips toward +x.
    T = robot.torso_pose([0, 0, 0], robot.leg_posture(0.0, 0.3))
    np.testing.assert_allclose(T[:3, 2], [math.sin(0.3), 0.0, math.cos(0.3)], atol=1e-12)
    np.testing.assert_allclose(T[:3, 3], [0.085 * math.sin(0.3), 0.0, 0.04519 + 0.2029 + 0.085 * math.cos(0.3)],
                               atol=1e-9)


def test_collision_capsules_standing():
    robot = nao.Nao()
    caps = robot.collision_capsules([0.2, 0.1, 0.5], [0, 0, 0], [1.4, 0.2, -1.2, -0.5, 0.0], [1.4, -0.2, 1.2, 0.5, 0.0])
    names = {c.name for c in caps}
    assert {"head", "torso_L", "torso_R", "upper_arm_L", "forearm_R", "hand_L", "thigh_R", "tibia_L",
            "foot_R"} <= names
    top = max(max(c.p0[2], c.p1[2]) + c.radius for c in caps)
    bottom = min(min(c.p0[2], c.p1[2]) - c.radius for c in caps)
    assert top == pytest.approx(nao.HEIGHT, abs=0.01)
    assert bottom == pytest.approx(0.0, abs=1e-9)
    # Everything on the ground lies inside the walking disc.
    for f in robot.feet_polygons([0.2, 0.1, 0.5]):
        assert (np.linalg.norm(f - [0.2, 0.1], axis=1) < nao.FOOTPRINT_RADIUS).all()


# ------------------------------------------------------------------------------------------------
# Walking

RECT = np.array([[-0.1, -0.4], [0.1, -0.4], [0.1, 0.0], [-0.1, 0.0]])   # leaves a corridor at y > 0


def clear_of_rect(xy: np.ndarray, r: float) -> np.ndarray:
    """Independent check: disc at xy clear of RECT and inside TABLE."""
    dx = np.maximum(0.0, np.maximum(-0.1 - xy[:, 0], xy[:, 0] - 0.1))
    dy = np.maximum(0.0, np.maximum(-0.4 - xy[:, 1], xy[:, 1] - 0.0))
    inside = (np.abs(xy[:, 0]) <= 0.8 - r) & (np.abs(xy[:, 1]) <= 0.4 - r)
    return (np.hypot(dx, dy) >= r) & inside


def test_plan_walk_around_rectangle():
    start, goal = np.array([-0.55, 0.0, 0.0]), np.array([0.55, 0.0, math.pi])
    start0, goal0, rect0 = start.copy(), goal.copy(), RECT.copy()
    r = nao.FOOTPRINT_RADIUS
    assert not nao.path_is_valid([start, goal], [RECT], TABLE, r)      # the straight line is blocked
    path = nao.plan_walk(start, goal, [RECT], TABLE, seed=3)
    assert path.planner == "RRTConnect" and path.final_step_start is None and path.final_step_index() is None
    np.testing.assert_array_equal(path.poses[0], start)
    np.testing.assert_array_equal(path.poses[-1], goal)
    assert nao.path_is_valid(path.poses, [RECT], TABLE, r, max_step=0.01)
    dense = path.interpolate(0.01)
    assert (np.linalg.norm(np.diff(dense[:, :2], axis=0), axis=1) <= 0.01 + 1e-12).all()
    assert clear_of_rect(dense[:, :2], r).all()
    assert path.length >= 1.1 and path.length == pytest.approx(
        np.linalg.norm(np.diff(path.poses[:, :2], axis=0), axis=1).sum())
    assert path.planning_time > 0
    with pytest.raises(ValueError):
        path.poses[0, 0] = 1.0
    # Same seed, same path; inputs untouched.
    again = nao.plan_walk(start, goal, [RECT], TABLE, seed=3)
    np.testing.assert_array_equal(again.poses, path.poses)
    np.testing.assert_array_equal(start, start0)
    np.testing.assert_array_equal(goal, goal0)
    np.testing.assert_array_equal(RECT, rect0)


def test_plan_walk_straight_line_when_free():
    path = nao.plan_walk([-0.5, -0.2, 0.0], [0.5, 0.2, 1.0], [], TABLE)
    assert path.planner == "straight" and len(path.poses) == 2
    assert path.length == pytest.approx(math.hypot(1.0, 0.4))
    dense = path.interpolate(0.02)
    np.testing.assert_allclose(dense[-1], [0.5, 0.2, 1.0])
    assert np.abs(np.diff(dense[:, 2])).max() <= 0.1 + 1e-12


def test_plan_walk_invalid_endpoints_and_no_path():
    start = (-0.55, 0.0, 0.0)
    with pytest.raises(PlanningError, match="goal .* obstacle 0"):
        nao.plan_walk(start, (0.0, -0.1, 0.0), [RECT], TABLE)
    with pytest.raises(PlanningError, match="goal .* out of bounds"):
        nao.plan_walk(start, (0.75, 0.0, 0.0), [RECT], TABLE)
    with pytest.raises(PlanningError, match="start .* obstacle 1"):
        nao.plan_walk((0.5, 0.0, 0.0), start, [RECT, np.array([[0.4, -0.1], [0.6, -0.1], [0.5, 0.1]])], TABLE)
    wall = np.array([[-0.05, -0.5], [0.05, -0.5], [0.05, 0.5], [-0.05, 0.5]])
    with pytest.raises(PlanningError, match="no collision-free path"):
        nao.plan_walk(start, (0.55, 0.0, 0.0), [wall], TABLE, time_limit=0.2)


def test_footprint_polygon():
    mesh = box((0.2, 0.4, 0.3), (0.1, 0.0, 0.15))
    poly = nao.footprint_polygon(mesh)
    assert poly.shape == (4, 2)
    np.testing.assert_allclose(np.sort(poly[:, 0]), [0.0, 0.0, 0.2, 0.2], atol=1e-12)
    grown = nao.footprint_polygon(mesh, margin=0.05)
    # Every point 5 cm from the rectangle lies inside the grown polygon; none 7 cm away does.
    a = np.linspace(0, 2 * np.pi, 64, endpoint=False)
    ring = np.array([0.2, 0.2]) + 0.05 * np.stack([np.cos(a), np.sin(a)], 1)   # around the corner (0.2, 0.2)
    assert (nao._signed_distance_convex(ring, grown) <= 1e-12).all()
    assert nao._signed_distance_convex(np.array([[0.27, 0.0]]), grown)[0] > 0


# ------------------------------------------------------------------------------------------------
# Seating


def test_seating_normal_case(normal_plan, chair):
    plan = normal_plan
    assert plan.feasible, plan.reason
    assert plan.reason == ""
    x, y, yaw = plan.stance
    assert x > 0.15 and abs(y) <= 0.04 + 1e-9
    assert abs(math.remainder(yaw - math.pi, 2 * math.pi)) < 1e-9
    # The bear 1 cm above the 0.25 m seat top, at the sitting xy, facing +x.
    np.testing.assert_allclose(plan.T_world_bear[:3, 3], [0.02, 0.0, 0.26], atol=1e-6)
    np.testing.assert_allclose(plan.T_world_bear[:3, :3], np.eye(3), atol=1e-12)
    assert plan.trajectory.shape[1] == len(plan.joint_names) == 13
    assert plan.bear_positions.shape == (len(plan.trajectory), 3)
    np.testing.assert_allclose(plan.bear_positions[-1], plan.T_world_bear[:3, 3], atol=1e-12)
    assert plan.min_clearance > 0
    robot = nao.Nao()
    names = list(plan.joint_names)
    for q, p in zip(plan.trajectory, plan.bear_positions):
        assert robot.within_limits(names, q)
        legs = q[:3]
        T_t = robot.torso_pose(plan.stance, legs)
        # Both hands on the bear's sides (NAO faces the bear, so its left hand is at the bear's -y).
        for side, sy, qa in (("L", -1, q[3:8]), ("R", 1, q[8:13])):
            target = p + [0.0, sy * (BEAR[1] / 2 + 0.01), 0.45 * BEAR[2]]
            assert np.linalg.norm(robot.arm_fk(side, qa, T_t)[:3, 3] - target) <= 0.01
    # Independent collision check of the place posture with trimesh's exact mesh distance.
    q = plan.trajectory[-1]
    for c in robot.collision_capsules(plan.stance, q[:3], q[3:8], q[8:13]):
        if c.name.startswith("hand"):
            continue
        pts = c.p0 + np.linspace(0, 1, 12)[:, None] * (c.p1 - c.p0)
        d = trimesh.proximity.closest_point(chair, pts)[1]
        assert d.min() > c.radius, c.name
    # The soles (documented: toes 0.10 m ahead of the base point, heels 0.055 m behind) are at
    # least 1 cm in front of the chair's front edge (x = 0.15); the stance is reachable.
    soles = np.vstack(robot.feet_polygons(plan.stance))
    assert soles[:, 0].min() >= 0.15 + 0.01 - 1e-9
    assert soles[:, 0].min() == pytest.approx(x - 0.10, abs=1e-9)
    path = nao.plan_approach((0.62, 0.0, math.pi), plan.stance, nao.footprint_polygon(chair), [], TABLE)
    np.testing.assert_array_equal(path.poses[-1], plan.stance)


def test_seating_mirrored_chair():
    chair = make_chair(back_sign=1.0)
    plan = nao.plan_seating([-0.02, 0.0, 0.30], math.pi, chair, BEAR, bounds=TABLE)
    assert plan.feasible, plan.reason
    assert plan.stance[0] < -0.15
    assert abs(math.remainder(plan.stance[2], 2 * math.pi)) < 1e-9
    np.testing.assert_allclose(plan.T_world_bear[:3, :3], rz(math.pi), atol=1e-12)


def test_seating_blocked_by_obstacle(chair):
    front = np.array([[0.16, -0.4], [0.8, -0.4], [0.8, 0.4], [0.16, 0.4]])
    plan = nao.plan_seating([0.02, 0.0, 0.30], 0.0, chair, BEAR, obstacles=[front], bounds=TABLE)
    assert not plan.feasible
    assert plan.reason.startswith(nao.REASON_NO_CLEAR_STANCE)
    assert "clear of obstacles" in plan.reason
    assert plan.stance is None and plan.trajectory is None


def test_seating_off_the_chair(chair):
    plan = nao.plan_seating([0.5, 0.3, 0.30], 0.0, chair, BEAR, bounds=TABLE)
    assert not plan.feasible
    assert plan.reason == "sitting position is not above the chair's seat"


def test_seating_tall_seat_out_of_reach():
    plan = nao.plan_seating([0.02, 0.0, 1.05], 0.0, make_chair(seat_top=1.0), BEAR, bounds=TABLE)
    assert not plan.feasible
    assert plan.reason.startswith("the hands cannot reach the bear at the seat")
    assert plan.T_world_bear[2, 3] == pytest.approx(1.01, abs=1e-6)


def test_bad_inputs(chair):
    robot = nao.Nao()
    with pytest.raises(InputError):
        robot.arm_fk("X", np.zeros(5))
    with pytest.raises(InputError):
        robot.arm_fk("L", [0.0, 0.0, np.nan, -0.5, 0.0])
    with pytest.raises(InputError):
        robot.arm_fk("L", np.zeros(4))
    with pytest.raises(InputError):
        robot.torso_pose([0.0, 0.0], [0, 0, 0])
    with pytest.raises(InputError):
        robot.arm_ik("L", [0.1, 0.1, np.inf])
    with pytest.raises(InputError):
        nao.plan_walk([0, 0], [0.5, 0, 0], [], TABLE)
    with pytest.raises(InputError):
        nao.plan_walk([0, 0, 0], [0.5, 0, np.nan], [], TABLE)
    with pytest.raises(InputError):
        nao.plan_walk([0, 0, 0], [0.5, 0, 0], [np.zeros((3, 3))], TABLE)
    with pytest.raises(InputError):
        nao.plan_walk([0, 0, 0], [0.5, 0, 0], [], ((0.8, 0.4), (-0.8, -0.4)))
    with pytest.raises(InputError):
        nao.plan_walk([0, 0, 0], [0.5, 0, 0], [], TABLE, robot_radius=-0.1)
    with pytest.raises(InputError):
        nao.path_is_valid(np.zeros((2, 2)), [], TABLE)
    with pytest.raises(InputError):
        nao.plan_seating([0.02, 0.0], 0.0, chair, BEAR)
    with pytest.raises(InputError):
        nao.plan_seating([0.02, 0.0, 0.3], 0.0, chair, (0.1, -0.1, 0.2))
    with pytest.raises(InputError):
        nao.plan_seating([0.02, 0.0, 0.3], float("nan"), chair, BEAR)
    with pytest.raises(InputError):
        nao.plan_seating([0.02, 0.0, 0.3], 0.0, "chair.obj", BEAR)
    with pytest.raises(InputError):
        nao.footprint_polygon(chair, margin=-0.01)
    # InputError is a ValueError, for callers that do not know chairprep.
    assert issubclass(InputError, ValueError)


def test_seating_leaves_inputs_alone(chair):
    sp = np.array([0.02, 0.0, 0.30])
    size = np.array(BEAR)
    verts = chair.vertices.copy()
    nao.plan_seating(sp, 0.0, chair, size, obstacles=[RECT], bounds=TABLE)
    np.testing.assert_array_equal(sp, [0.02, 0.0, 0.30])
    np.testing.assert_array_equal(size, BEAR)
    np.testing.assert_array_equal(chair.vertices, verts)


# ------------------------------------------------------------------------------------------------
# The stance close to the chair and the final step

START = (0.62, 0.0, math.pi)   # NAO's start in the default workcell
SQUARE = np.array([[-0.15, -0.15], [0.15, -0.15], [0.15, 0.15], [-0.15, 0.15]])   # make_chair()'s footprint


def test_feet_clearance_of_a_square():
    # Facing -x at x = 0.3: the toes (0.10 m ahead of the base point) are 5 cm from the square.
    assert nao.feet_clearance((0.3, 0.0, math.pi), SQUARE) == pytest.approx(0.05, abs=1e-12)
    # Facing +x at x = -0.3: the same, on the other side.
    assert nao.feet_clearance((-0.3, 0.0, 0.0), SQUARE) == pytest.approx(0.05, abs=1e-12)
    # Toes 2 cm into the square: negative, the penetration depth.
    assert nao.feet_clearance((0.23, 0.0, math.pi), SQUARE) == pytest.approx(-0.02, abs=1e-12)
    # Beside it, 45 deg off: a sole corner is the nearest point; the distance is positive and
    # no more than the base point's distance to the square.
    d = nao.feet_clearance((0.45, 0.45, -3 * math.pi / 4), SQUARE)
    assert 0.0 < d < math.hypot(0.3, 0.3)


@pytest.fixture(scope="module")
def generated_case():
    """The generated child chair upright at the origin, the bear against its backrest."""
    chair = generate("four_leg_chair", 0).mesh
    bear = TeddyBear()
    T_bear = bear_release_pose(chair, sitting_position=(0.014, -0.004, 0.254), sitting_yaw=0.0, bear=bear)
    arm = DEFAULT_WORKCELL.arm_footprint()
    plan = nao.plan_seating(T_bear[:3, 3], 0.0, chair, bear.size, obstacles=[arm], bounds=TABLE)
    return chair, bear, T_bear, arm, plan


def test_seating_generated_chair_stands_close(generated_case):
    chair, bear, T_bear, arm, plan = generated_case
    assert plan.feasible, plan.reason
    front = float(chair.vertices[:, 0].max())            # the chair's front edge (it faces +x)
    half_width = float(np.abs(chair.vertices[:, 1]).max())
    assert front == pytest.approx(0.175, abs=0.01)
    x, y, yaw = plan.stance
    assert abs(math.remainder(yaw - math.pi, 2 * math.pi)) < 1e-9
    # Facing -x, the soles are axis-aligned rectangles beside each other in front of the chair,
    # within its width: their gap to the chair is min x of the soles minus the front edge.
    soles = np.vstack(nao.Nao().feet_polygons(plan.stance))
    assert np.abs(soles[:, 1]).max() < half_width
    gap = soles[:, 0].min() - front
    assert 0.01 - 1e-9 <= gap <= 0.05
    assert nao.feet_clearance(plan.stance, nao.footprint_polygon(chair)) == pytest.approx(gap, abs=1e-9)
    # The walking disc at the stance overlaps the chair's footprint: NAO could not stand there
    # by the walking rule alone.
    assert x - nao.FOOTPRINT_RADIUS < front and abs(y) < half_width
    # The bear goes where the release pose put it, on the seat.
    np.testing.assert_allclose(plan.T_world_bear[:2, 3], T_bear[:2, 3], atol=1e-9)
    # The arm's disc (at x = -0.45) is far behind the chair; the stance's disc is clear of it.
    assert nao.path_is_valid([plan.stance], [arm], TABLE)
    # Independent collision check of the place posture with trimesh's exact mesh distance.
    robot = nao.Nao()
    q = plan.trajectory[-1]
    for c in robot.collision_capsules(plan.stance, q[:3], q[3:8], q[8:13]):
        if c.name.startswith("hand"):
            continue
        pts = c.p0 + np.linspace(0, 1, 12)[:, None] * (c.p1 - c.p0)
        assert trimesh.proximity.closest_point(chair, pts)[1].min() > c.radius, c.name


def test_plan_approach_final_step(generated_case):
    chair, bear, T_bear, arm, plan = generated_case
    assert plan.feasible, plan.reason
    fp = nao.footprint_polygon(chair)
    front = float(chair.vertices[:, 0].max())
    path = nao.plan_approach(START, plan.stance, fp, [arm], TABLE, seed=0)
    np.testing.assert_array_equal(path.poses[0], START)
    np.testing.assert_array_equal(path.poses[-1], plan.stance)
    assert path.planner.endswith("+final step")
    k = path.final_step_start
    assert k is not None and 1 <= k == len(path.poses) - 2
    pre = path.poses[k]
    # The final step is straight, at the stance's heading, backwards from the stance (NAO faces
    # -x, so the pre-stance has the larger x), and the pre-stance is the nearest (5 mm steps) from
    # which the walking disc clears the chair's front edge.
    assert pre[2] == pytest.approx(plan.stance[2], abs=1e-12)
    assert pre[1] == pytest.approx(plan.stance[1], abs=1e-12)
    assert pre[0] > plan.stance[0]
    assert 0.0 <= pre[0] - nao.FOOTPRINT_RADIUS - front < 0.005 + 1e-9
    np.testing.assert_allclose(plan.pre_stance, pre, atol=1e-12)
    assert path.length == pytest.approx(np.linalg.norm(np.diff(path.poses[:, :2], axis=0), axis=1).sum())
    # The travel part keeps the whole disc clear of the chair and the arm ...
    assert nao.path_is_valid(path.poses[:k + 1], [fp, arm], TABLE)
    # ... the whole path does not (the disc overlaps the chair at the stance, asserted above) ...
    assert not nao.path_is_valid(path.poses, [fp, arm], TABLE)
    # ... but it is valid with the final step checked by NAO's feet.
    assert nao.path_is_valid(path.poses, [fp, arm], TABLE, final_step_start=k, chair_polygon=fp)
    assert nao.path_is_valid(path.poses, [arm], TABLE, final_step_start=k, chair_polygon=fp)
    # The same on the dense poses a walk executes.
    dense = path.interpolate(0.02)
    kd = path.final_step_index(0.02)
    np.testing.assert_array_equal(dense[kd], pre)
    np.testing.assert_array_equal(dense[-1], plan.stance)
    assert nao.path_is_valid(dense, [fp, arm], TABLE, final_step_start=kd, chair_polygon=fp)
    assert not nao.path_is_valid(dense, [fp, arm], TABLE)
    # Starting the special treatment one pose too late puts the disc over the chair.
    assert not nao.path_is_valid(dense, [fp, arm], TABLE, final_step_start=kd + 1, chair_polygon=fp)


def test_plan_approach_rejects_feet_on_the_chair():
    fp = SQUARE
    # Toes 2 cm over the chair's front edge (x = 0.15): rejected, as is a path ending there.
    over = np.array([0.23, 0.0, math.pi])
    with pytest.raises(PlanningError, match="feet overlap"):
        nao.plan_approach(START, over, fp, [], TABLE)
    bad = np.array([START, [0.40, 0.0, math.pi], over])
    assert not nao.path_is_valid(bad, [fp], TABLE, final_step_start=1, chair_polygon=fp)
    # Toes 5 mm from it: inside the 1 cm margin, rejected; accepted without a margin.
    near = np.array([0.255, 0.0, math.pi])
    with pytest.raises(PlanningError, match="feet are 0.005 m from the chair.s footprint"):
        nao.plan_approach(START, near, fp, [], TABLE)
    path = nao.plan_approach(START, near, fp, [], TABLE, feet_margin=0.0)
    assert path.final_step_start == len(path.poses) - 2
    assert not nao.path_is_valid(path.poses, [fp], TABLE, final_step_start=path.final_step_start, chair_polygon=fp)
    assert nao.path_is_valid(path.poses, [fp], TABLE, final_step_start=path.final_step_start, chair_polygon=fp,
                             feet_margin=0.0)
    # plan_seating never picks such a stance: the stance of the normal case keeps 1 cm.
    plan = nao.plan_seating([0.02, 0.0, 0.30], 0.0, make_chair(), BEAR, bounds=TABLE)
    assert nao.feet_clearance(plan.stance, fp) >= 0.01 - 1e-9


def test_plan_approach_without_or_blocked_final_step():
    fp = SQUARE
    # Far enough for the disc: just a walk, no final step.
    path = nao.plan_approach(START, (0.40, 0.0, math.pi), fp, [], TABLE)
    assert path.planner == "straight" and path.final_step_start is None
    np.testing.assert_array_equal(path.poses[-1], [0.40, 0.0, math.pi])
    # Something right behind the stance: no pre-stance where the disc is free.
    behind = np.array([[0.45, -0.1], [0.6, -0.1], [0.6, 0.1], [0.45, 0.1]])
    with pytest.raises(PlanningError, match="no pre-stance"):
        nao.plan_approach(START, (0.27, 0.0, math.pi), fp, [behind], TABLE)
    # The stance's disc itself must be clear of the other obstacles and inside the bounds.
    with pytest.raises(PlanningError, match="obstacle 0"):
        nao.plan_approach(START, (0.27, 0.0, math.pi), fp, [np.array([[0.3, 0.1], [0.4, 0.1], [0.35, 0.2]])], TABLE)
    with pytest.raises(PlanningError, match="out of bounds"):
        nao.plan_approach(START, (0.27, 0.3, math.pi), fp, [], TABLE)
    # The chair listed among the obstacles too changes nothing.
    a = nao.plan_approach(START, (0.27, 0.0, math.pi), fp, [], TABLE)
    b = nao.plan_approach(START, (0.27, 0.0, math.pi), fp, [fp], TABLE)
    np.testing.assert_array_equal(a.poses, b.poses)
    with pytest.raises(InputError):
        nao.path_is_valid(a.poses, [fp], TABLE, final_step_start=len(a.poses), chair_polygon=fp)
    with pytest.raises(InputError):
        nao.plan_approach(START, (0.27, 0.0, math.pi), np.zeros((3, 3)), [], TABLE)


# ------------------------------------------------------------------------------------------------
# Armchairs and the batched screening


TEDDY = TeddyBear()   # 0.25 m: (0.192, 0.172, 0.25) m


@pytest.mark.parametrize("gap", [0.30, 0.20])
def test_seating_between_low_armrests(gap):
    # Armrests 10 cm above the seat: NAO's hands (2.5 cm radius, 1 cm outside the bear's 17.2 cm)
    # reach 12.1 cm from its centre line, so at 0.30 m they pass beside the armrests and at
    # 0.20 m they must pass over them: either way the whole body, hands included, must be clear
    # of the armrest boxes (checked here exactly, not with the planner's sampled chair).
    seat, arm = 0.22, 0.10
    chair = make_armchair(gap, arm, seat_top=seat)
    plan = nao.plan_seating([0.0, 0.0, 0.30], 0.0, chair, TEDDY.size, bounds=TABLE)
    assert plan.feasible, plan.reason
    T = plan.T_world_bear
    assert T[2, 3] - seat == pytest.approx(plan.posture["release_height"], abs=1e-9)
    assert plan.posture["release_height"] in (0.01, 0.03)
    # The bear's box sits between the armrests.
    d, w, h = TEDDY.size
    corners = np.array([[sx * d / 2, sy * w / 2, 0.0] for sx in (-1, 1) for sy in (-1, 1)]) @ T[:3, :3].T + T[:3, 3]
    assert np.abs(corners[:, 1]).max() < gap / 2
    # Each armrest: a rail from the back to the front and a post at the front, y from its inner
    # face at +-gap/2 to 3 cm outside.
    boxes = []
    for y0 in (gap / 2, -gap / 2 - 0.03):
        boxes.append((np.array([-0.14, y0, seat + arm - 0.03]), np.array([0.14, y0 + 0.03, seat + arm])))
        boxes.append((np.array([0.11, y0, seat]), np.array([0.14, y0 + 0.03, seat + arm])))
    for q in plan.trajectory:
        caps = nao.NAO.collision_capsules(plan.stance, q[:3], q[3:8], q[8:13])
        for c in caps:
            for lo, hi in boxes:
                assert _segment_box_distance(c.p0, c.p1, lo, hi) >= c.radius - 1e-3, c.name


def test_seating_armchair_too_high_or_too_narrow():
    # Armrests 14 cm above the seat and 20 cm apart: hands at the bear's sides, 12.1 cm out from
    # its centre line, would have to pass over them, but they are at most 0.45 * 0.25 + 3 cm =
    # 14.25 cm above the seat, their 2.5 cm radius below that.
    armchair = make_armchair(0.20, 0.14)
    plan = nao.plan_seating([0.0, 0.0, 0.30], 0.0, armchair, TEDDY.size, bounds=TABLE)
    assert not plan.feasible
    assert plan.reason.startswith(nao.REASON_BODY_COLLISION)
    # Held by its head (20 cm up, 6.5 cm out), the bear goes in.
    plan = nao.plan_seating([0.0, 0.0, 0.30], 0.0, armchair, TEDDY.size, bounds=TABLE, grips=TEDDY.grips())
    assert plan.feasible, plan.reason
    assert plan.posture["grip"] == pytest.approx(list(TEDDY.grips()[-1]))
    # 16 cm apart: the 17.2 cm bear itself does not fit, however it is turned.
    plan = nao.plan_seating([0.0, 0.0, 0.30], 0.0, make_armchair(0.16, 0.10), TEDDY.size, bounds=TABLE)
    assert not plan.feasible
    assert plan.reason.startswith(nao.REASON_BEAR_COLLISION)


def test_seating_leans_before_the_descent_when_it_must(monkeypatch):
    # A 0.28 m seat: the place posture reaches the bear at the seat, but blending into it in
    # proportion to the bear's way leaves the torso too upright for the hands near the end of
    # the descent. Taking the place posture by the time the bear is above the seat works.
    chair = make_chair(0.28)
    at = bear_release_pose(chair, [0.0, 0.0, 0.33], 0.0, TEDDY)[:3, 3]   # against the back
    monkeypatch.setattr(nao, "_POSTURE_BLENDS", ("way",))
    plan = nao.plan_seating(at, 0.0, chair, TEDDY.size, bounds=TABLE)
    assert not plan.feasible
    assert plan.reason.startswith(nao.REASON_MOTION_REACH)
    monkeypatch.undo()
    plan = nao.plan_seating(at, 0.0, chair, TEDDY.size, bounds=TABLE)
    assert plan.feasible, plan.reason
    robot = nao.Nao()
    d, w, h = TEDDY.size
    above = plan.bear_positions[:, :2] - plan.T_world_bear[:2, 3]
    descent = np.flatnonzero(np.linalg.norm(above, axis=1) < 1e-9)
    assert len(descent) >= 3   # at least 2 cm straight down, 1 cm steps
    # On the way down the legs hold the place posture; the hands stay on the bear throughout.
    for k in descent:
        np.testing.assert_allclose(plan.trajectory[k, :3], plan.trajectory[-1, :3], atol=1e-12)
    for q, p in zip(plan.trajectory, plan.bear_positions):
        T_t = robot.torso_pose(plan.stance, q[:3])
        for side, sy, qa in (("L", -1, q[3:8]), ("R", 1, q[8:13])):
            target = p + [0.0, sy * (w / 2 + 0.01), 0.45 * h]
            assert np.linalg.norm(robot.arm_fk(side, qa, T_t)[:3, 3] - target) <= 0.01


def test_seating_squares_the_bear_up_between_armrests():
    # Turned by 10 deg, the bear's box spans 0.172 cos 10 + 0.192 sin 10 = 0.203 m across: not
    # between armrests 0.20 m apart. NAO turns it back toward the chair's axis (the judge allows
    # 60 deg from the sitting direction).
    plan = nao.plan_seating([0.0, 0.0, 0.30], math.radians(10.0), make_armchair(0.20, 0.10), TEDDY.size, bounds=TABLE)
    assert plan.feasible, plan.reason
    yaw = math.atan2(plan.T_world_bear[1, 0], plan.T_world_bear[0, 0])
    assert abs(math.degrees(yaw)) < 10.0 - 1.0
    assert np.linalg.norm(plan.T_world_bear[:2, 3]) <= 0.05 + 0.03 + 1e-9
    assert plan.stance[2] == pytest.approx(nao._wrap(yaw + math.pi))


def test_batched_ik_matches_one_target_ik():
    rng = np.random.default_rng(3)
    for side, sy in (("L", 1.0), ("R", -1.0)):
        P = rng.uniform([0.0, -0.08, -0.10], [0.20, 0.16, 0.20], (150, 3)) * [1.0, sy, 1.0]
        palm = rng.normal(size=(150, 3))
        palm /= np.linalg.norm(palm, axis=1, keepdims=True)
        q, ok = nao.NAO._ik_batch(side, P, palm, 0.01)
        assert 20 < ok.sum() < 150
        for i in range(len(P)):
            one = nao.NAO.arm_ik(side, P[i], palm_normal=palm[i])
            assert (one is not None) == ok[i]
            if one is not None:
                np.testing.assert_allclose(q[i], one, atol=1e-9)


def test_batched_balance_matches_the_one_posture_check():
    # The screening's balance test (trunk moments tabulated per posture, arms added in a batch)
    # says what Nao.center_of_mass and the support polygon say, posture by posture.
    table = nao._posture_table()
    rng = np.random.default_rng(5)
    J = rng.integers(0, len(table.Q), 300)
    arms = {}
    for s in "LR":
        lo, hi = nao._limits_of(nao.ARM_JOINTS[s])
        arms[s] = rng.uniform(lo, hi, (len(J), 5))
    # A 4 cm margin, so that random arms leave about a quarter of the postures unbalanced.
    batch = nao._balanced_batch(table, J, arms["L"], arms["R"], margin=0.04)
    robot = nao.Nao()
    one = np.array([robot._balanced(np.zeros(3), table.Q[j], arms["L"][k], arms["R"][k], margin=0.04)
                    for k, j in enumerate(J)])
    assert 30 < one.sum() < len(J) - 30
    np.testing.assert_array_equal(batch, one)
    # And the centre of mass itself: the trunk's tabulated moment plus the arms'.
    k, j = 7, J[7]
    com = robot.center_of_mass(np.zeros(3), table.Q[j], arms["L"][k], arms["R"][k])
    R, o = table.T_tb[j, :3, :3], table.T_tb[j, :3, 3]
    moment = table.com_trunk[j] + sum(R @ nao._arm_moment(*robot._arm_points(s, arms[s][k])[:4]) + nao._ARM_MASS * o
                                      for s in "LR")
    np.testing.assert_allclose(moment / nao._TOTAL_MASS, com, atol=1e-12)


def test_batched_capsule_check_matches_clearance(chair):
    rng = np.random.default_rng(4)
    c = nao._Chair(chair)
    P0 = rng.uniform([-0.25, -0.25, 0.0], [0.25, 0.25, 0.6], (150, 4, 3))
    P1 = P0 + rng.normal(scale=0.06, size=P0.shape)
    radii = np.array([0.02, 0.03, 0.05, 0.06])
    hit, part = c.capsules_hit(P0, P1, radii)
    assert 10 < hit.sum() < 150
    for i in range(len(P0)):
        caps = [nao.Capsule(str(k), P0[i, k], P1[i, k], radii[k]) for k in range(4)]
        assert hit[i] == (c.capsule_clearance(caps, exact_below=0.0)[0] < 0)
        assert (part[i] >= 0) == hit[i]
