"""Pose conventions and coset maths: properties that hold for every rotation (hypothesis)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

import chairprep
from chairprep.errors import InputError
from chairprep.poses import as_pose, pose_matrix, rzyx, yaw_free, zyx_angles

angles = st.floats(-np.pi, np.pi, allow_nan=False)
seeds = st.integers(0, 2**32 - 1)


def random_rotation(seed: int) -> np.ndarray:
    return Rotation.random(random_state=seed).as_matrix()


def rz(a: float) -> np.ndarray:
    return rzyx(a, 0.0, 0.0)


def test_rzyx_is_z_then_y_then_x_about_world_axes():
    # Independent construction by scipy: extrinsic x, then y, then z = Rz·Ry·Rx.
    a, b, c = 0.3, -0.8, 1.9
    expected = Rotation.from_euler("xyz", [c, b, a]).as_matrix()
    np.testing.assert_allclose(rzyx(a, b, c), expected, atol=1e-12)


@given(angles, st.floats(-1.5, 1.5), angles)
def test_zyx_angles_round_trip(a, b, c):
    R = rzyx(a, b, c)
    np.testing.assert_allclose(rzyx(*zyx_angles(R)), R, atol=1e-9)


def test_d_pcp_of_known_rotations():
    I = np.eye(3)
    assert chairprep.perceptible_difference(I, rz(1.2)) == pytest.approx(0.0, abs=1e-12)
    assert chairprep.perceptible_difference(I, rzyx(0, 0, 0.7)) == pytest.approx(0.7)
    assert chairprep.perceptible_difference(I, rzyx(0, 0.4, 0)) == pytest.approx(0.4)
    assert chairprep.perceptible_difference(I, rzyx(0, np.pi, 0)) == pytest.approx(np.pi)


@settings(max_examples=200)
@given(seeds, seeds, angles, angles)
def test_d_pcp_is_invariant_under_planar_rotations_on_both_sides(s1, s2, a, b):
    R1, R2 = random_rotation(s1), random_rotation(s2)
    d = chairprep.perceptible_difference(R1, R2)
    assert 0.0 <= d <= np.pi
    assert chairprep.perceptible_difference(rz(a) @ R1, rz(b) @ R2) == pytest.approx(d, abs=1e-9)
    assert chairprep.perceptible_difference(R2, R1) == pytest.approx(d, abs=1e-12)
    # Definition: arccos(n_zᵀ R2 R1ᵀ n_z).
    expected = np.arccos(np.clip((R2 @ R1.T)[2, 2], -1, 1))
    assert d == pytest.approx(expected, abs=1e-6)


@settings(max_examples=100)
@given(seeds, seeds, seeds)
def test_d_pcp_triangle_inequality(s1, s2, s3):
    R1, R2, R3 = (random_rotation(s) for s in (s1, s2, s3))
    d = chairprep.perceptible_difference
    assert d(R1, R3) <= d(R1, R2) + d(R2, R3) + 1e-9


@settings(max_examples=100)
@given(seeds, angles, st.floats(-5, 5), st.floats(-5, 5), st.floats(0, 2))
def test_planar_motion_gives_an_equivalent_pose(seed, a, x, y, z):
    g1 = pose_matrix(random_rotation(seed), np.array([0.3, -0.2, z]))
    h = pose_matrix(rz(a), np.array([x, y, 0.0]))
    assert chairprep.equivalent(g1, h @ g1)
    # A lift beyond the height tolerance, or a tilt beyond the angle tolerance, is not.
    lift = pose_matrix(np.eye(3), np.array([0, 0, 0.02]))
    assert not chairprep.equivalent(g1, lift @ g1)
    tilt = pose_matrix(rzyx(0, 0, 0.1), np.zeros(3))
    assert not chairprep.equivalent(g1, tilt @ g1)


@given(seeds)
def test_yaw_free_representative_is_in_the_coset_and_has_no_yaw(seed):
    R = random_rotation(seed)
    rep = yaw_free(R)
    assert chairprep.perceptible_difference(R, rep) < 1e-9
    yaw, pitch, roll = zyx_angles(rep)
    assert abs(yaw) < 1e-9 or abs(abs(pitch) - np.pi / 2) < 1e-6


def test_equivalent_accepts_rotation_position_pairs():
    R = rzyx(0.1, 0.2, 0.3)
    assert chairprep.equivalent((R, [0, 0, 0.5]), (rz(2.0) @ R, [4, 4, 0.505]))
    assert not chairprep.equivalent((R, [0, 0, 0.5]), (R, [0, 0, 0.52]))


@pytest.mark.parametrize(
    "bad, match",
    [
        (np.eye(4)[:3], "shape"),
        (np.full((3, 3), np.nan), "NaN"),
        (np.diag([1.0, 1.0, -1.0]), "not a rotation"),
        (2 * np.eye(3), "not a rotation"),
        ("abc", "array of numbers"),
    ],
)
def test_bad_rotations_raise_input_error(bad, match):
    with pytest.raises(InputError, match=match):
        chairprep.perceptible_difference(bad, np.eye(3))


def test_bad_angles_raise_input_error():
    with pytest.raises(InputError, match="yaw"):
        rzyx(np.nan, 0, 0)
    with pytest.raises(InputError, match="roll"):
        rzyx(0, 0, "1")


def test_bad_poses_and_tolerances():
    with pytest.raises(InputError, match="4, 4"):
        as_pose(np.eye(3))
    with pytest.raises(InputError, match="last row"):
        as_pose(np.ones((4, 4)))
    with pytest.raises(InputError, match="max_angle"):
        chairprep.equivalent(np.eye(4), np.eye(4), max_angle=-1)
    with pytest.raises(InputError, match="max_height"):
        chairprep.equivalent(np.eye(4), np.eye(4), max_height=np.nan)
