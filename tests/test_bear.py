"""Tests of chairprep.robots.bear: the teddy bear, its release pose, its seating simulation and
the judge of that seating.

The chairs are the project's own: ``toy_chair(seat_height=0.25)`` (a 0.3 x 0.3 x 0.03 m seat
whose top is at 0.25 m, on four legs, with a 0.3 m wide, 0.3 m tall, 0.03 m thick back standing
on the seat's rear edge, its front face at x = -0.12, the front +x) and generated four-leg chairs
(front +x). Every expectation below comes from the geometry or from what a person would say of
the scene, not from a previous run.
"""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

from chairprep import _engine, load_mesh
from chairprep.errors import InputError
from chairprep.objects import toy_chair
from chairprep.objects.generate import generate
from chairprep.robots.bear import (
    JUDGE_THRESHOLDS,
    TeddyBear,
    bear_release_pose,
    judge_seating,
    simulate_seating,
)

SEAT = 0.25  # seat top of the toy chair
BACK_FRONT = -0.12  # x of the toy chair's back, front face
SITTING = np.array([-0.05, 0.0, 0.35])  # an imagined sitting position over its seat, back half


@pytest.fixture(scope="module")
def chair() -> trimesh.Trimesh:
    return toy_chair(seat_height=SEAT)


@pytest.fixture(scope="module")
def bear() -> TeddyBear:
    return TeddyBear.for_seat(SEAT)


def _yaw(a: float, t=(0.0, 0.0, 0.0)) -> np.ndarray:
    T = np.eye(4)
    c, s = np.cos(a), np.sin(a)
    T[:3, :3] = [[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]]
    T[:3, 3] = t
    return T


def _world(mesh: trimesh.Trimesh, T: np.ndarray) -> trimesh.Trimesh:
    m = mesh.copy()
    m.apply_transform(T)
    return m


# ------------------------------------------------------------------------------------- the bear


def test_bear_bounding_box_spans_its_frame_and_mass_scales_with_height_cubed():
    b = TeddyBear()
    assert b.height == 0.25 and b.mass == pytest.approx(0.35)
    depth, width, height = b.size
    assert height == pytest.approx(0.25)
    assert 0.15 < depth < 0.25 and 0.12 < width < 0.22
    lo = np.min([p.bounds()[0] for p in b.primitives()], axis=0)
    hi = np.max([p.bounds()[1] for p in b.primitives()], axis=0)
    np.testing.assert_allclose(lo, [-depth / 2, -width / 2, 0.0], atol=1e-12)
    np.testing.assert_allclose(hi, [depth / 2, width / 2, height], atol=1e-12)
    # The mesh is the same solid: closed, inside the box, reaching it within the tessellation.
    m = b.to_trimesh()
    assert m.is_watertight
    np.testing.assert_allclose(m.bounds, [lo, hi], atol=3e-3)
    assert np.all(m.bounds[0] >= lo - 1e-9) and np.all(m.bounds[1] <= hi + 1e-9)

    parts = {p.name: p for p in b.primitives()}
    assert set(parts) == {"body", "head", "snout", "left_ear", "right_ear", "left_leg", "right_leg",
                          "left_arm", "right_arm"}
    # It sits on its buttocks and legs (lowest points at z = 0); the legs point +x, the snout too;
    # left is +y.
    for name in ("body", "left_leg", "right_leg"):
        assert parts[name].bounds()[0][2] == pytest.approx(0.0, abs=1e-12)
    for name in ("head", "left_arm", "left_ear"):
        assert parts[name].bounds()[0][2] > 0.03
    assert parts["left_leg"].bounds()[1][0] == pytest.approx(depth / 2)
    assert parts["snout"].pose[0, 3] > parts["head"].pose[0, 3]
    assert parts["left_leg"].pose[1, 3] > 0 > parts["right_leg"].pose[1, 3]
    assert b.seat_point[0] == pytest.approx(parts["body"].pose[0, 3])

    big = TeddyBear(height=0.3)
    assert big.mass == pytest.approx(0.35 * (0.3 / 0.25) ** 3)
    np.testing.assert_allclose(big.size, np.array(b.size) * 1.2, rtol=1e-12)
    assert TeddyBear(height=0.3, mass=0.5).mass == 0.5


def test_size_rule_for_child_size_seats():
    assert TeddyBear.for_seat(0.22).height == pytest.approx(0.20)
    assert TeddyBear.for_seat(0.27).height == pytest.approx(0.25)
    assert TeddyBear.for_seat(0.32).height == pytest.approx(0.30)
    assert TeddyBear.for_seat(0.45).height == pytest.approx(0.30)
    assert TeddyBear.for_seat(0.10).height == pytest.approx(0.20)
    # A shallow seat gets a smaller bear: depth at most 85 % of the seat's.
    shallow = TeddyBear.for_seat(0.30, seat_depth=0.18)
    assert shallow.size[0] == pytest.approx(0.85 * 0.18)
    assert TeddyBear.for_seat(0.30, seat_depth=0.5).height == pytest.approx(0.28)


# ----------------------------------------------------------------------------- the release pose


def test_release_pose_is_a_centimetre_over_the_seat_and_clear_of_the_back(chair, bear):
    T = bear_release_pose(chair, SITTING, 0.0, bear)
    np.testing.assert_allclose(T[:3, :3], np.eye(3), atol=1e-12)
    assert T[2, 3] == pytest.approx(SEAT + 0.01)
    # The back is 7 cm behind the sitting point, closer than half the bear (8.8 cm) + 1 cm:
    # the bear moves forward until its back is 1 cm from the chair's.
    assert T[0, 3] == pytest.approx(BACK_FRONT + bear.size[0] / 2 + 0.01)
    assert T[1, 3] == pytest.approx(0.0)
    # Farther from the back: slid back against it (snug, the default), or left where it is.
    T = bear_release_pose(chair, [0.04, 0.03, 0.3], 0.0, bear)
    np.testing.assert_allclose(T[:3, 3], [BACK_FRONT + bear.size[0] / 2 + 0.01, 0.03, SEAT + 0.01])
    T = bear_release_pose(chair, [0.04, 0.03, 0.3], 0.0, bear, snug=False)
    np.testing.assert_allclose(T[:3, 3], [0.04, 0.03, SEAT + 0.01])
    T = bear_release_pose(chair, [0.04, 0.03, 0.3], 0.0, bear, reach=0.05)  # out of reach
    np.testing.assert_allclose(T[:3, 3], [0.04, 0.03, SEAT + 0.01])
    # Facing the back, the toes are kept off it.
    T = bear_release_pose(chair, SITTING, np.pi, bear)
    assert T[0, 3] - bear.size[0] / 2 >= BACK_FRONT + 0.01 - 1e-9
    np.testing.assert_allclose(T[:3, 0], [-1.0, 0.0, 0.0], atol=1e-12)


# ------------------------------------------------------------------------- seating and the judge


def test_bear_released_at_the_seat_facing_the_front_is_seated(chair, bear):
    T = bear_release_pose(chair, SITTING, 0.0, bear)
    out = simulate_seating(chair, np.eye(4), bear, T, duration=3.0, seed=0)
    j = judge_seating(out, chair, np.eye(4), 0.0)
    assert j.seated, j.reasons
    assert j.on_seat and j.back_supported and j.upright and j.stayed and j.reasons == ()
    # It dropped its centimetre and rests on the seat, within a few mm of where it was let go.
    final = out.T_world_bear
    assert final[2, 3] == pytest.approx(SEAT, abs=3e-3)
    assert np.linalg.norm(final[:2, 3] - T[:2, 3]) < 0.01
    assert out.times[0] == 0.0 and out.times[-1] == pytest.approx(3.0)
    assert out.positions.shape == (len(out.times), 3) and out.rotations.shape == (len(out.times), 3, 3)
    # The seat carries its body and legs from below, the back touches its body from behind
    # (pushing it forward, +x); nothing touches the floor.
    for name in ("body", "left_leg", "right_leg"):
        c = out.contacts[name]
        assert c.chair > 0 and c.ground == 0
        up = c.chair_normals[:, 2] > 0.9
        assert up.any()
        np.testing.assert_allclose(c.chair_points[up, 2], SEAT, atol=3e-3)
        if name != "body":
            assert up.all()
        else:
            assert np.all(c.chair_normals[~up, 0] > 0.9)
            assert np.all(c.chair_points[~up, 0] < BACK_FRONT + 0.015)  # the back (its pieces)
    assert all(c.ground == 0 for c in out.contacts.values())
    assert j.metrics["back_gap"] < JUDGE_THRESHOLDS["max_back_gap"]
    assert j.metrics["tilt_deg"] < 5 and j.metrics["facing_error_deg"] < 5


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_bear_on_generated_four_leg_chairs_is_seated(seed):
    g = generate("four_leg_chair", seed)
    v, f = np.asarray(g.mesh.vertices), np.asarray(g.mesh.faces)
    b = TeddyBear.for_seat(g.seat_height, g.params["seat_depth"])
    # The imagined sitting position: 7 cm in front of the back's face (found by a ray along -x
    # just over the seat), 8 cm over the seat, as sitting imagination reports it for a
    # child-size agent sitting back on the seat.
    start = np.array([v[:, 0].max() + 0.1, 0.0, g.seat_height + 0.03])
    hit, _, _ = trimesh.Trimesh(v, f, process=False).ray.intersects_location([start], [[-1.0, 0.0, 0.0]])
    rear = float(hit[:, 0].max())
    assert -g.params["seat_depth"] / 2 - 0.05 < rear < 0.0
    T = bear_release_pose(g.mesh, [rear + 0.07, 0.0, g.seat_height + 0.08], 0.0, b)
    assert T[2, 3] == pytest.approx(g.seat_height + 0.01, abs=1e-9)
    out = simulate_seating(g.mesh, np.eye(4), b, T, seed=seed)
    j = judge_seating(out, g.mesh, np.eye(4), 0.0)
    assert j.seated, (j.reasons, j.metrics)


def test_bear_at_the_imagined_sitting_pose_is_seated(chair, bear):
    """The whole chain: sitting imagination on the toy chair (its functional pose turns it about
    z, so the world frame is not the file frame), the bear released at the best sitting pose."""
    import chairprep

    im = chairprep.imagine(chair, seed=0)
    assert im.is_chair and im.sitting_poses
    g, s = im.functional_pose, im.sitting_poses[0]
    Tc = np.eye(4)
    Tc[:3, :3], Tc[:3, 3] = g.rotation, g.position
    T = bear_release_pose(_world(chair, Tc), s.position, s.yaw, bear)
    out = simulate_seating(chair, Tc, bear, T)
    j = judge_seating(out, chair, Tc, s.yaw)
    assert j.seated, (j.reasons, j.metrics)
    # It faces the chair's front: the file frame's +x, wherever the functional pose put it.
    front = Tc[:3, :3] @ [1.0, 0.0, 0.0]
    assert out.T_world_bear[:3, 0] @ front > np.cos(np.radians(30))


def test_seating_is_invariant_under_moving_the_chair(chair, bear):
    """The chair given as a trimesh or as a chairprep Mesh, moved on the floor: the bear ends in
    the same place relative to it (no hand jitter, so the release is exactly the moved one)."""
    T0 = bear_release_pose(chair, SITTING, 0.0, bear)
    ref = simulate_seating(chair, np.eye(4), bear, T0, jitter_position=0.0, jitter_angle=0.0)
    Tc = _yaw(np.pi / 2, (0.3, -0.2, 0.0))
    T1 = bear_release_pose(_world(chair, Tc), Tc[:3, :3] @ SITTING + Tc[:3, 3], np.pi / 2, bear)
    np.testing.assert_allclose(T1, Tc @ T0, atol=1e-9)
    mesh = load_mesh(chair)
    for given in (chair, mesh):
        out = simulate_seating(given, Tc, bear, T1, jitter_position=0.0, jitter_angle=0.0)
        expected = Tc @ ref.T_world_bear
        assert np.linalg.norm(out.T_world_bear[:3, 3] - expected[:3, 3]) < 2e-3
        assert np.degrees(np.arccos(np.clip((np.trace(out.T_world_bear[:3, :3] @ expected[:3, :3].T) - 1) / 2,
                                            -1, 1))) < 1.0
        j = judge_seating(out, given, Tc, np.pi / 2)
        assert j.seated, j.reasons


def test_bear_released_facing_the_back_is_not_back_supported(chair, bear):
    T = bear_release_pose(chair, SITTING, np.pi, bear)
    out = simulate_seating(chair, np.eye(4), bear, T)
    j = judge_seating(out, chair, np.eye(4), 0.0)
    assert not j.seated
    assert not j.back_supported
    # It does sit on the seat, upright and still: only its back is unsupported (the chair's back
    # is in front of its face, its own back faces the open front of the seat).
    assert j.on_seat and j.upright and j.stayed
    assert any("back" in r for r in j.reasons) and any("faces" in r for r in j.reasons)
    assert j.metrics["facing_error_deg"] > 150


def test_bear_on_the_bare_table_is_not_seated(chair, bear):
    T = _yaw(0.0, (0.6, 0.0, 0.01))  # beside the chair, on the table
    for given in (chair, None):
        out = simulate_seating(given, np.eye(4), bear, T)
        j = judge_seating(out, given, np.eye(4), 0.0)
        assert not j.seated and not j.on_seat and not j.back_supported
        # A bear sits on a table as well as on a chair: upright and still, but on the floor.
        assert j.upright and j.stayed
        assert any("ground" in r for r in j.reasons)
        assert out.contacts["body"].ground > 0
        assert sum(c.chair for c in out.contacts.values()) == 0
        assert out.T_world_bear[2, 3] == pytest.approx(0.0, abs=3e-3)


def test_bear_on_an_upside_down_chair_is_not_seated(chair, bear):
    # Held upside down (turned pi about x, standing on the top of its back; the simulation holds
    # the chair fixed): the bear can be put on the upturned underside of the seat, between the
    # legs, and it stays there upright -- but nothing is behind its back.
    Tc = np.diag([1.0, -1.0, -1.0, 1.0])
    Tc[2, 3] = -_world(chair, Tc).bounds[0, 2]
    world = _world(chair, Tc)
    assert world.bounds[0, 2] == pytest.approx(0.0) and world.bounds[1, 2] == pytest.approx(0.55)
    T = bear_release_pose(world, [0.0, 0.0, 0.6], 0.0, bear)
    assert T[2, 3] == pytest.approx(0.55 - 0.22 + 0.01)  # the seat's underside, now up
    out = simulate_seating(chair, Tc, bear, T)
    j = judge_seating(out, chair, Tc, 0.0)
    assert not j.seated and not j.back_supported
    assert j.on_seat and j.upright and j.stayed
    assert any("back" in r for r in j.reasons)

    # As physics leaves it when dropped upside down (it topples onto its back): no seat up top;
    # the bear let go over it falls off.
    from chairprep.perception import place_on_table

    scene = place_on_table(chair, np.diag([1.0, -1.0, -1.0]))
    Tc = np.eye(4)
    Tc[:3, :3], Tc[:3, 3] = scene.rotation, scene.position
    lo, hi = _world(chair, Tc).bounds
    T = _yaw(0.0, ((lo[0] + hi[0]) / 2, (lo[1] + hi[1]) / 2, hi[2] + 0.01))
    out = simulate_seating(chair, Tc, bear, T)
    j = judge_seating(out, chair, Tc, 0.0)
    assert not j.seated and not j.stayed and not j.on_seat
    assert any("moved" in r for r in j.reasons)


def test_same_seed_same_outcome(chair, bear):
    T = bear_release_pose(chair, SITTING, 0.0, bear)
    a = simulate_seating(chair, np.eye(4), bear, T, seed=3, duration=1.5)
    b = simulate_seating(chair, np.eye(4), bear, T, seed=3, duration=1.5)
    assert np.array_equal(a.T_world_bear, b.T_world_bear)
    assert np.array_equal(a.positions, b.positions) and np.array_equal(a.rotations, b.rotations)
    assert all(np.array_equal(a.contacts[k].chair_points, b.contacts[k].chair_points) for k in a.contacts)
    c = simulate_seating(chair, np.eye(4), bear, T, seed=4, duration=1.5)
    assert not np.array_equal(a.T_world_bear_release, c.T_world_bear_release)
    # The hand's jitter is small: within 1 mm and 1 degree of the requested pose, never lower.
    for o in (a, c):
        d = o.T_world_bear_release[:3, 3] - T[:3, 3]
        assert np.linalg.norm(d[:2]) <= 1e-3 + 1e-12 and 0 <= d[2] < 2e-3


def test_bad_input_is_rejected(chair, bear):
    T = bear_release_pose(chair, SITTING, 0.0, bear)
    for kw in ({"height": -0.2}, {"height": float("nan")}, {"height": 5.0}, {"mass": 0.0},
               {"height": "tall"}):
        with pytest.raises(InputError):
            TeddyBear(**kw)
    with pytest.raises(InputError):
        TeddyBear.for_seat(float("inf"))
    # No seat under the point (beside the chair), a bad point, a bad yaw, not a bear.
    with pytest.raises(InputError, match="no seat"):
        bear_release_pose(chair, [0.6, 0.0, 0.35], 0.0, bear)
    with pytest.raises(InputError):
        bear_release_pose(chair, [0.0, 0.0], 0.0, bear)
    with pytest.raises(InputError):
        bear_release_pose(chair, [0.0, np.nan, 0.3], 0.0, bear)
    with pytest.raises(InputError):
        bear_release_pose(chair, SITTING, float("nan"), bear)
    with pytest.raises(InputError):
        bear_release_pose(chair, SITTING, 0.0, "bear")
    # A seat too shallow for the bear between the back and a wall in front.
    wall = trimesh.creation.box(extents=[0.02, 0.4, 0.3])
    wall.apply_translation([-0.02, 0.0, 0.4])
    with pytest.raises(InputError, match="no room"):
        bear_release_pose(trimesh.util.concatenate([chair, wall]), SITTING, 0.0, bear)

    scaled = np.diag([2.0, 1.0, 1.0, 1.0])
    for args in ((chair, scaled, bear, T), (chair, np.eye(4), bear, scaled), (chair, np.eye(3), bear, T),
                 (chair, np.full((4, 4), np.nan), bear, T), (chair, np.eye(4), "bear", T)):
        with pytest.raises(InputError):
            simulate_seating(*args)
    for kw in ({"duration": 0.0}, {"duration": float("nan")}, {"seed": -1}, {"seed": 1.5},
               {"friction": -1.0}, {"jitter_angle": 3.0}):
        with pytest.raises(InputError):
            simulate_seating(chair, np.eye(4), bear, T, **kw)
    out = simulate_seating(chair, np.eye(4), bear, T, duration=0.5)
    with pytest.raises(InputError):
        judge_seating(out, chair, np.eye(4), 0.0, thresholds={"no_such": 1.0})
    with pytest.raises(InputError):
        judge_seating("outcome", chair, np.eye(4), 0.0)

    # The engine itself: every bad primitive is an InputError, never a crash.
    R, z = np.eye(3), np.zeros(3)
    good = [("ball", [0.05], R, z)]
    call = dict(mass=0.2, start_rotation=R, start_position=np.array([0.0, 0.0, 0.5]), pieces=[],
                object_rotation=R, object_position=z)
    for prims, extra in (([("ball", [-0.05], R, z)], {}), ([("ball", [0.05, 1.0], R, z)], {}),
                         ([("cone", [0.05], R, z)], {}), ([("capsule", [0.05, 0.0], R, z)], {}),
                         ([("ball", [0.05], 2 * R, z)], {}), ([], {}), (good, {"mass": -1.0}),
                         (good, {"dt": 0.0}), (good, {"start_position": np.array([0.0, np.inf, 0.5])}),
                         (good, {"center_of_mass": z})):
        with pytest.raises(InputError):
            _engine.simulate_body(prims, **{**call, **extra})


def test_grips_press_a_hand_into_the_bear(bear):
    # A hand of NAO is about 5 cm thick: a capsule of radius 2.5 cm about its hand point. Held
    # there, it must touch the plush (hand point nearer than 2.5 cm to the surface) without
    # reaching deep into it (no more than 1.5 cm), and the two hands must face each other.
    surface = bear.to_trimesh()
    grips = bear.grips()
    assert len(grips) >= 2
    d, w, h = bear.size
    for x, y, z in grips:
        assert y > 0
        for p in ([x, y, z], [x, -y, z]):
            closest, dist, _ = trimesh.proximity.closest_point(surface, [p])
            inside = surface.contains([p])[0] if surface.is_watertight else False
            assert not inside
            assert 0.01 <= dist[0] <= 0.025, (p, dist[0])
    # Its sides first, lowest first, no wider than 1 cm outside its box; the last at its head,
    # higher and narrower.
    assert grips[0][2] < grips[1][2] < grips[-1][2] and grips[-1][2] > 0.7 * h
    assert all(g[1] <= w / 2 + 0.01 + 1e-12 for g in grips)
    assert grips[-1][1] < w / 2 - 0.01


def test_bear_let_go_three_centimetres_above_the_seat_is_seated(chair, bear):
    # NAO may let go higher to keep its hands over an armrest: a 2 cm longer drop still ends
    # with the bear seated, and it moved about the drop (well within the judge's 5 cm).
    T = bear_release_pose(chair, SITTING, 0.0, bear)
    T[2, 3] += 0.02
    out = simulate_seating(chair, np.eye(4), bear, T, duration=3.0, seed=0)
    j = judge_seating(out, chair, np.eye(4), 0.0)
    assert j.seated, j.reasons
    assert out.T_world_bear[2, 3] == pytest.approx(SEAT, abs=3e-3)
    assert 0.02 < j.metrics["moved"] < 0.04
