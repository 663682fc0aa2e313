"""The whole loop on the twin: demo, not-a-chair, accessibility, bad input, report, figure, recording."""

import json
import math
from types import SimpleNamespace

import numpy as np
import pytest
import trimesh

from chairprep import imagine
from chairprep.errors import InputError
from chairprep.objects.generate import generate
from chairprep.prepare import OUTCOMES, PrepareReport, _accessible_pose, prepare
from chairprep.robots import franka, manipulation as M, nao
from chairprep.robots.bear import TeddyBear, bear_release_pose
from chairprep.robots.workcell import DEFAULT_WORKCELL as WC

from shapes import make_armchair


@pytest.fixture(scope="module")
def demo(tmp_path_factory):
    """``chairprep demo`` as a user runs it, with every output."""
    from chairprep.cli import main

    out = tmp_path_factory.mktemp("demo")
    args = ["demo", "--quiet", "--json", str(out / "run.json"), "--figure", str(out / "run.png")]
    try:
        import rerun  # noqa: F401

        args += ["--record", str(out / "run.rrd")]
    except ImportError:
        pass
    code = main(args)
    return code, out


def test_the_demo_ends_with_the_bear_seated(demo):
    code, out = demo
    report = json.loads((out / "run.json").read_text())
    assert code == 0, report["message"]
    assert report["outcome"] == "seated" and report["is_chair"] and report["prepared"] and report["seated"]
    names = [s["name"] for s in report["stages"]]
    for stage in ("overview", "scan_1", "reconstruct_1", "imagine_stable_poses", "turn", "scan_2",
                  "register_and_fuse", "imagine", "accessibility", "reorient", "walk", "seat", "judge"):
        assert stage in names
    assert all(s["ok"] for s in report["stages"])
    # The robot's belief of where the chair ended agrees with the truth within a centimetre and a few degrees.
    err = report["truth"]["final_pose_error"]
    assert err["translation"] < 0.01 and math.degrees(err["rotation"]) < 3.0
    # The accessible pose faces NAO's side of the table (+x): a sitter there faces within 45 degrees of it.
    access = next(s for s in report["stages"] if s["name"] == "accessibility")["details"]
    assert abs(math.remainder(access["sitting_yaw"], 2 * math.pi)) < math.radians(45)
    assert (out / "run.png").stat().st_size > 10_000


def test_the_recording_holds_the_scans_models_and_motions(demo):
    rerun = pytest.importorskip("rerun")
    _, out = demo
    from rerun.chunk import RrdReader

    schema = str(RrdReader(str(out / "run.rrd")).store().schema())
    for entity in ("/world/scan_1/view_0", "/world/models/complete", "/imagination/functional_pose",
                   "/world/arm/tcp", "/world/nao", "/world/bear", "/log"):
        assert entity in schema, entity
    del rerun


def test_a_storage_box_is_not_a_chair():
    box = generate("box", 0)
    report = prepare(box.mesh, seed=0)
    assert report.outcome == "not_a_chair", report.message
    assert report.is_chair is False and not report.prepared and report.seated is None
    # It has no handles: the turn is skipped and imagination runs on the incomplete model.
    turn = report.stage("turn")
    assert turn is not None and not turn.ok and "incomplete" in turn.details["fallback"]


def test_a_chair_facing_the_arm_is_not_accessible_until_turned():
    chair = generate("four_leg_chair", 0)
    mesh = chair.mesh
    im = imagine(mesh, seed=0)
    assert im.is_chair
    sp = im.sitting_poses[0]
    f = im.functional_pose
    T_f = np.eye(4)
    T_f[:3, :3], T_f[:3, 3] = f.rotation, f.position
    bear = TeddyBear()
    # Facing the arm: turn the functional pose so that a sitter faces -x.
    psi = math.pi - sp.yaw
    T_arm = M.resting_pose(mesh.vertices, T_f[:3, :3], WC.object_home, psi)
    H = T_arm @ np.linalg.inv(T_f)
    p = H[:3, :3] @ sp.position + H[:3, 3]
    placed = mesh.copy()
    placed.apply_transform(T_arm)
    T_bear = bear_release_pose(placed, p, math.pi, bear)
    seating = nao.plan_seating(T_bear[:3, 3], math.pi, placed, bear.size, obstacles=[WC.arm_footprint()],
                               bounds=WC.walk_bounds)
    assert not seating.feasible  # the arm stands where NAO would have to
    # The accessibility search turns it to face NAO's side, and NAO's walk and the arm's move plan.
    panda = franka.Panda(WC.arm_base)
    handles = {h.tag_id: np.asarray(h.pose) for h in chair.handles}
    details = {}
    plan = _accessible_pose(details, im, mesh, T_arm, handles, panda, WC, bear, np.asarray(WC.nao_start), 0)
    assert abs(math.remainder(plan["sitting_yaw"], 2 * math.pi)) < math.radians(45)
    assert plan["seating"].feasible and len(plan["moves"]) >= 1
    np.testing.assert_allclose(plan["moves"][0].T_from, T_arm, atol=1e-12)
    np.testing.assert_allclose(plan["moves"][-1].T_to, plan["T_world_model"], atol=1e-12)


def test_nao_holds_the_bear_higher_over_high_armrests():
    # Armrests 14 cm above the seat, 20 cm apart: the hands at the bear's sides (12.1 cm out from
    # its centre line, at most 14.25 cm above the seat) can pass neither beside nor over them
    # (test_nao). The chair stands upright at the home facing NAO, where it is accessible if NAO
    # holds the bear higher: the accessibility search must try the bear's other grips.
    chair = make_armchair(0.20, 0.14)
    upright = SimpleNamespace(rotation=np.eye(3), position=np.zeros(3))
    im = SimpleNamespace(functional_pose=upright, stable_poses=[upright],
                         sitting_poses=[SimpleNamespace(position=np.array([0.0, 0.0, 0.30]), yaw=0.0)])
    bear = TeddyBear()
    d, w, h = bear.size
    panda = franka.Panda(WC.arm_base)
    plan = _accessible_pose({}, im, chair, np.eye(4), {}, panda, WC, bear, np.asarray(WC.nao_start), 0)
    assert plan["seating"].feasible and plan["moves"] == []
    grip = plan["seating"].posture["grip"]
    assert grip[2] - 0.45 * h > 0.02
    assert list(grip) in [list(g) for g in bear.grips()]


def test_an_object_too_big_for_the_arm_ends_with_a_clear_result():
    # 0.74 m tall (more than the arm handles), clear of the arm's parking pose.
    big = trimesh.creation.box(extents=(0.2, 0.25, 0.74))
    big.apply_translation([0, 0, 0.37])
    report = prepare(big, seed=0)
    assert report.outcome == "failed" and "too big" in report.message
    assert report.stage("overview") is not None and not report.stage("overview").ok


def test_prepare_refuses_bad_arguments():
    with pytest.raises(InputError):
        prepare()
    with pytest.raises(InputError):
        prepare(generate("box", 0).mesh, robots=object())
    with pytest.raises(InputError):
        prepare(generate("box", 0).mesh, workcell="table")
    with pytest.raises(InputError):
        prepare(generate("box", 0).mesh, rotation=np.full((3, 3), np.nan))
    assert set(OUTCOMES) >= {"seated", "not_a_chair", "not_seated", "not_accessible", "not_reoriented", "failed"}
    assert isinstance(PrepareReport(outcome="failed", message="x").to_json(), str)


def test_a_scan_move_stopped_by_the_collision_reflex_retraces_its_path():
    from chairprep.errors import RobotError
    from chairprep.prepare import _move_or_retreat
    from chairprep.robots.franka import JointPath

    class StoppingArm:
        """Stops at waypoint 7 of its first path, as a collision reflex would; then obeys."""

        def __init__(self):
            self.q, self.calls = np.zeros(7), []

        def joint_positions(self):
            return self.q.copy()

        def follow(self, waypoints, holding=False):
            self.calls.append(np.array(waypoints))
            if len(self.calls) == 1:
                self.q = np.array(waypoints[7])
                raise RobotError("the arm collided (waypoint 7): the motion was stopped")
            self.q = np.array(waypoints[-1])

    path = JointPath(np.linspace(np.zeros(7), np.full(7, 0.5), 3))
    arm = StoppingArm()
    assert _move_or_retreat(arm, path) is False
    back = arm.calls[1]
    np.testing.assert_allclose(back, arm.calls[0][:8][::-1])  # the same way back, to the start
    np.testing.assert_allclose(arm.q, np.zeros(7))
    arm = StoppingArm()
    arm.calls.append(None)  # this one does not stop
    assert _move_or_retreat(arm, path) is True
    np.testing.assert_allclose(arm.q, np.full(7, 0.5))


def test_a_move_that_fails_halfway_stops_the_run_but_one_that_never_started_does_not(monkeypatch):
    from types import SimpleNamespace

    from chairprep.errors import PlanningError, RobotError
    from chairprep.prepare import _run_moves

    class Arm:
        def __init__(self):
            self.q = np.zeros(7)

        def joint_positions(self):
            return self.q.copy()

    def fails_after(moved):
        def execute(arm, *args, **kwargs):
            if moved:
                arm.q = arm.q + 0.3  # the approach ran, then the next plan failed
            raise PlanningError("no way on")
        return execute

    move = SimpleNamespace(T_from=np.eye(4), T_to=np.eye(4))
    robots = SimpleNamespace(arm=Arm())
    monkeypatch.setattr(M, "execute_pick_place", fails_after(True))
    with pytest.raises(RobotError, match="halfway"):
        _run_moves(robots, None, None, [move], None, [], WC, 0, {})
    monkeypatch.setattr(M, "execute_pick_place", fails_after(False))
    with pytest.raises(PlanningError):
        _run_moves(robots, None, None, [move], None, [], WC, 0, {})


def test_a_look_between_moves_that_finds_no_view_re_plans_from_the_commanded_pose(monkeypatch):
    # After an intermediate put-down the arm looks at the tags; where no view keeps the scan's
    # margin from the object, nor the margin it was put down with, the run goes on from the pose
    # it commanded (as when no tag is seen), not to an end.
    import chairprep.prepare as P

    class Arm:
        def joint_positions(self):
            return np.zeros(7)

    def execute(arm, panda, model, move, **kwargs):
        return {"handle": 0, "descent": 0.01}

    margins = []

    def no_view(*args, margin, **kwargs):
        margins.append(margin)
        raise P._Stop("failed", "the arm reaches only 0 scan viewpoints around the object")

    T_mid = np.eye(4)
    T_mid[:3, 3] = (0.05, 0.0, 0.1)
    first = SimpleNamespace(T_from=np.eye(4), T_to=T_mid)
    last = SimpleNamespace(T_from=T_mid, T_to=np.eye(4))
    replanned_from = []

    def plan_from(T):
        replanned_from.append(T)
        return [last]
    monkeypatch.setattr(M, "execute_pick_place", execute)
    monkeypatch.setattr(P, "_scan_model", no_view)
    d = {}
    T = P._run_moves(SimpleNamespace(arm=Arm()), None, None, [first, last], plan_from, [], WC, 0, d)
    assert margins == [P._SCAN_MARGIN, M._OBJECT_MARGIN]
    assert len(replanned_from) == 1 and replanned_from[0] is T_mid
    assert d["looks"] == [None] and d["grasped_handles"] == [0, 0]
    np.testing.assert_array_equal(T, np.eye(4))

def test_the_turn_envelope_holds_what_the_scan_missed_and_leaves_the_handles_to_the_model():
    # A 0.5 m square seat 0.2 m up on a post, one exact camera straight above: the post is in
    # the seat's shadow. The model is what was seen, the seat. The envelope must hold the post,
    # keep within the grown hull of the seat and its shadow, and leave the cube around the
    # handle under a seat corner empty.
    from chairprep.perception import DepthNoise, look_at, render_depth
    from chairprep.prepare import _ENVELOPE_GROW, _ENVELOPE_HANDLE_ROOM, _turn_envelope

    seat = trimesh.creation.box(extents=(0.5, 0.5, 0.02)).apply_translation((0, 0, 0.21))
    post = trimesh.creation.box(extents=(0.04, 0.04, 0.2)).apply_translation((0, 0, 0.1))
    table = trimesh.creation.box(extents=(1.6, 1.6, 0.05)).apply_translation((0, 0, -0.025))
    frame = render_depth([table, seat, post], None, look_at((0, 0, 1.2), (0, 0, 0), up=(0, 1, 0)), DepthNoise.none())
    handle = np.eye(4)
    handle[:3, 3] = (0.22, 0.22, 0.19)
    before = seat.vertices.copy()
    envelope = _turn_envelope([frame], seat, {0: handle})
    np.testing.assert_array_equal(seat.vertices, before)
    assert envelope is not None and envelope.is_watertight
    hidden = trimesh.sample.sample_surface(post, 2000, seed=0)[0]
    hidden = hidden[(hidden[:, 2] > 0.02) & (hidden[:, 2] < 0.19)]
    assert _inside(envelope, hidden).all()
    # Beside the seat the camera saw the table: the envelope stays within the grown hull.
    assert np.abs(envelope.vertices[:, :2]).max() <= 0.25 + _ENVELOPE_GROW + 0.02
    assert envelope.vertices[:, 2].max() <= 0.22 + _ENVELOPE_GROW + 0.02
    near = handle[:3, 3] + np.random.default_rng(1).uniform(-1, 1, (2000, 3)) * (_ENVELOPE_HANDLE_ROOM - 0.015)
    near = near[(near[:, 2] > 0.02) & (near[:, 2] < 0.19) & (np.abs(near[:, :2]).max(axis=1) < 0.24)]
    assert len(near) > 100 and not _inside(envelope, near).any()
    # ... which without the handle is in it.
    assert _inside(_turn_envelope([frame], seat, {}), near).all()


def _inside(mesh, points):
    return franka._MeshQuery([mesh]).hits(points, np.zeros(len(points)))
