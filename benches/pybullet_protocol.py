"""PyBullet baseline of the stable-pose imagination *drop protocol*.

A self-contained re-implementation (no code copied) of the protocol that the
authors of "Is That a Chair? Imagining Affordances Using Simulations of an
Articulated Human Body" (ICRA 2020) ran in PyBullet,
``ChirikjianLab/chair_imagination`` -> ``src/chair_stability_matrix.py``
(``ChairStabilityMatrix.get_stable_pose``), ``src/utils.py``,
``src/preprocessing.py`` and ``src/chair_imagination_classification.py``.
It is the baseline the Rust engine is benchmarked (speed ratio) and
cross-checked (same stable-pose cosets) against.

Protocol choices and where they come from
-----------------------------------------
Confirmed in the reference source:

* **Drop orientations.**  ``p.getQuaternionFromEuler([2*pi*i/15, 2*pi*j/15, 0])``
  for ``i`` (roll, about x, outer loop) and ``j`` (pitch, about y, inner loop)
  in ``range(15)``; PyBullet's Euler convention is ``R = Rz(yaw) Ry(pitch)
  Rx(roll)``, i.e. ``R = R_ZYX(0, beta, gamma) = Ry(beta) Rx(gamma)``.  The
  reference's drop index is ``obj_idx = roll_idx * 15 + pitch_idx`` and its
  greedy clustering walks that order; ``per_drop`` and the greedy coset
  assignment here use the same order (roll outer, pitch inner).
* **Drop pose.**  The rotation is applied about the centre of mass: in PyBullet
  the *base* pose of a URDF body is its inertial frame, so
  ``resetBasePositionAndOrientation(id, [x, y, h], q)`` puts the COM at height
  ``h``.  ``h = |extents| / 2 + 0.05`` where ``extents`` are those of the
  OBB-transformed mesh (``preprocessing.obb_transform`` = ``trimesh``
  ``apply_obb``), i.e. half the OBB diagonal plus 5 cm.  Here the extents are
  those of ``trimesh.bounds.oriented_bounds`` of all hull vertices (frame
  independent, so it does not matter that e.g. chair_0890's calibration mesh is
  not OBB-aligned).  *Deviation (guard):* the reference formula only clears
  the plane when the COM is near the box centre; if, for a drop orientation,
  the lowest hull point would be closer than 1 cm to the plane, the COM is
  raised so that it is exactly 1 cm (``_MIN_CLEARANCE``).  The number of drops
  that needed this is reported in the result as ``n_raised`` (chair_0890 in
  its calibration mesh frame: h = 1.012 m, 20 of 225 drops would start up to
  6.2 cm inside the plane, 25 are raised).
* **Gravity perturbation.**  Before *every* ``stepSimulation`` the reference
  calls ``p.setGravity(0.5*np.random.random(), 0.5*np.random.random(), -10)``:
  a horizontal component uniform in ``[0, 0.5)`` m/s^2 on each of +x and +y
  (always positive, mean (0.25, 0.25)) and ``g_z = -10`` (not -9.81).  Here
  the draws come from ``np.random.default_rng(seed)``, x then y per step, drop
  after drop.
* **Steps / rate.**  1200 ``stepSimulation`` calls per drop; the reference
  never calls ``setTimeStep`` so it runs PyBullet's default 1/240 s, which is
  set explicitly here (``hz``).  Everything else is PyBullet's default
  (50 solver iterations, ERP, split impulse, sleeping, ...), as in the
  reference.
* **Ground.**  ``pybullet_data/plane.urdf`` (a 200x200x10 m box with its top at
  z = 0, lateral friction 1, restitution 0), loaded exactly as the reference.
* **Collision shape.**  The reference gives the V-HACD OBJ as the URDF
  ``<collision>`` mesh; Bullet's URDF importer (``createConvexHullFromShapes``)
  turns it into ONE ``btCompoundShape`` holding one ``btConvexHullShape`` per
  OBJ shape (``o``/``g`` group), collision margin 0.001 m.  Here the given
  hulls are written to a temporary OBJ (one ``o`` group per hull) plus URDF
  and loaded through the same importer, so the body is one multibody with a
  compound of exactly the given hulls, built by the same code path as the
  reference (incl. its float32 parsing of OBJ coordinates, ~1e-8 m).
  (``createCollisionShapeArray`` has no per-child ``vertices``
  argument, and ``createCollisionShape(GEOM_MESH, vertices, indices)`` makes a
  concave triangle mesh that is only valid for static bodies.)
* **Friction / restitution.**  The reference URDF (``preprocessing.
  meshlabcompute``) writes ``<lateral_friction value="1.0"/>``; the reference
  then calls ``changeDynamics(obj, -1, restitution=0.1)``.  Same here
  (``friction``, ``restitution``).  NB Bullet *multiplies* the two bodies'
  coefficients, and the plane's restitution is 0, so the effective restitution
  of the reference (and of this baseline) is 0 and the effective friction is
  1 * 1 = 1.
* **Mass properties.**  Explicit, as the caller gives them: the URDF written
  here has its ``<inertial>`` origin at the COM with ``rpy`` = the principal
  axes of the given tensor and the principal moments on the diagonal, and is
  loaded with ``URDF_USE_INERTIA_FROM_FILE`` (checked back with
  ``getDynamicsInfo``).  *Deviation:* the reference loads its URDF *without*
  that flag, so Bullet ignored the MeshLab inertia tensor and used the
  box inertia of the compound's AABB (for chair_0890: diag (5.16, 7.39,
  7.70) kg m^2 with axes = mesh axes, vs the URDF tensor's principal moments
  (2.48, 2.87, 4.01)).  ``bullet_default_urdf_inertia`` returns that tensor so
  a caller can reproduce the reference exactly by passing it as ``inertia``.
* **Stability test.**  ``prev`` pose recorded at step index ``steps - 50``;
  for each later step the reference accumulates ``|p_prev - p_cur|`` (COM
  position, as returned by ``getBasePositionAndOrientation``) and
  ``arccos((tr(R_prev^T R_cur) - 1) / 2)`` (its ``matrixexponential``), i.e.
  49 increments over the last 49 steps; the drop is *settled* iff both sums
  are ``<= 0.01`` (``pos_threshold``, ``orn_threshold``).
* **Per-drop world.**  *Deviation:* the reference loads 15 copies of the body
  into one world 2 m apart and drops one roll value's 15 pitches at once, all
  sharing the same per-step gravity draw, without resetting velocities.  Here
  one world holds one body that is reset (pose and zero velocity) before each
  of the 225 drops, each drop drawing its own gravity sequence; the drops are
  therefore independent of each other and of batching (checked: a drop run
  after others in the reset world equals the same drop in a fresh world
  bit for bit).

Coset clustering (the protocol of this project, not the reference's)
--------------------------------------------------------------------
Settled poses are grouped into cosets of the planar motions
``H = {(Rz(a), [x, y, 0])}``: ``g1 ~ g2`` iff
``arccos(n_z . R2 R1^T n_z) < dphi`` and ``|z1 - z2| < dz`` with ``z`` the COM
height; greedy in drop order, a pose joins the first coset whose first member
it matches, else founds a new one.  The reference's own de-duplication is
looser and different: it merges when the relative rotation angle is < 0.05
rad, OR when the relative rotation axis is within ``1 - |a_z| < 0.05`` of
vertical and ``|dz| < 0.05`` m; it keeps one representative and no counts.
``reference_unique_poses`` re-implements it for comparison.

Run ``python benches/pybullet_protocol.py`` for a cuboid check (6 cosets,
COM heights = half-extents + the 1 mm Bullet margin) and chair_0890.
"""

from __future__ import annotations

import os
import sys
import tempfile
import time

import numpy as np
import pybullet as p

try:  # plane.urdf ships with pybullet
    import pybullet_data

    _PLANE_URDF = os.path.join(pybullet_data.getDataPath(), "plane.urdf")
except ImportError:  # pragma: no cover
    _PLANE_URDF = None

# reference constants (chair_stability_matrix.py)
_DROP_MARGIN = 0.05  # obj_drop_height = obj_extent / 2 + 0.05
_GRAVITY_Z = -10.0  # p.setGravity(x_rand, y_rand, -10)
_GRAVITY_XY_SCALE = 0.5  # 0.5 * np.random.random()
_STABLE_WINDOW = 50  # start_calculation_iteration = simulation_iteration - 50
_POS_THRESHOLD = 0.01
_ORN_THRESHOLD = 0.01
# this baseline's guard against starting in penetration (not in the reference)
_MIN_CLEARANCE = 0.01

_NZ = np.array([0.0, 0.0, 1.0])


# ----------------------------------------------------------------- rotations
def _rx(a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def _ry(a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def _quat_to_mat(q) -> np.ndarray:
    return np.asarray(p.getMatrixFromQuaternion(q), dtype=np.float64).reshape(3, 3)


def _mat_to_quat(R: np.ndarray) -> tuple:
    """Rotation matrix -> PyBullet quaternion (x, y, z, w)."""
    R = np.asarray(R, dtype=np.float64)
    t = np.trace(R)
    if t > 0.0:
        s = 2.0 * np.sqrt(t + 1.0)
        w = 0.25 * s
        x = (R[2, 1] - R[1, 2]) / s
        y = (R[0, 2] - R[2, 0]) / s
        z = (R[1, 0] - R[0, 1]) / s
    elif R[0, 0] > R[1, 1] and R[0, 0] > R[2, 2]:
        s = 2.0 * np.sqrt(1.0 + R[0, 0] - R[1, 1] - R[2, 2])
        w = (R[2, 1] - R[1, 2]) / s
        x = 0.25 * s
        y = (R[0, 1] + R[1, 0]) / s
        z = (R[0, 2] + R[2, 0]) / s
    elif R[1, 1] > R[2, 2]:
        s = 2.0 * np.sqrt(1.0 + R[1, 1] - R[0, 0] - R[2, 2])
        w = (R[0, 2] - R[2, 0]) / s
        x = (R[0, 1] + R[1, 0]) / s
        y = 0.25 * s
        z = (R[1, 2] + R[2, 1]) / s
    else:
        s = 2.0 * np.sqrt(1.0 + R[2, 2] - R[0, 0] - R[1, 1])
        w = (R[1, 0] - R[0, 1]) / s
        x = (R[0, 2] + R[2, 0]) / s
        y = (R[1, 2] + R[2, 1]) / s
        z = 0.25 * s
    q = np.array([x, y, z, w])
    q /= np.linalg.norm(q)
    return tuple(float(v) for v in q)


def _mat_to_rpy(R: np.ndarray) -> tuple[float, float, float]:
    """URDF rpy (R = Rz(y) Ry(p) Rx(r))."""
    sp = -R[2, 0]
    sp = min(1.0, max(-1.0, sp))
    pitch = np.arcsin(sp)
    if abs(sp) < 1.0 - 1e-12:
        roll = np.arctan2(R[2, 1], R[2, 2])
        yaw = np.arctan2(R[1, 0], R[0, 0])
    else:  # gimbal lock: put everything into yaw
        roll = 0.0
        yaw = np.arctan2(-R[0, 1], R[1, 1])
    return float(roll), float(pitch), float(yaw)


def _rot_angle(R: np.ndarray) -> float:
    """The reference's ``matrixexponential``: rotation angle of R in [0, pi]."""
    return float(np.arccos(np.clip((np.trace(R) - 1.0) / 2.0, -1.0, 1.0)))


# -------------------------------------------------------------- input files
def _write_obj(path: str, hulls) -> None:
    with open(path, "w") as f:
        f.write("# chairprep pybullet baseline: one o-group per convex hull\n")
        base = 1
        for k, (v, fc) in enumerate(hulls):
            f.write(f"o hull_{k:03d}\n")
            for x, y, z in v.tolist():  # Python floats: repr is round-trip exact
                f.write(f"v {x!r} {y!r} {z!r}\n")
            for a, b, c in fc.tolist():
                f.write(f"f {a + base} {b + base} {c + base}\n")
            base += len(v)


def _write_urdf(path: str, obj_name: str, mass: float, com, rpy, diag, friction: float) -> None:
    cx, cy, cz = (float(c) for c in com)
    r, pi_, y = (float(a) for a in rpy)
    ixx, iyy, izz = (float(d) for d in diag)
    with open(path, "w") as f:
        f.write(
            '<?xml version="1.0" ?>\n'
            '<robot name="chairprep_object">\n'
            '  <link name="baseLink">\n'
            "    <contact>\n"
            f'      <lateral_friction value="{float(friction)!r}"/>\n'
            "    </contact>\n"
            "    <inertial>\n"
            f'      <origin rpy="{r!r} {pi_!r} {y!r}" xyz="{cx!r} {cy!r} {cz!r}"/>\n'
            f'      <mass value="{float(mass)!r}"/>\n'
            f'      <inertia ixx="{ixx!r}" ixy="0" ixz="0" iyy="{iyy!r}" iyz="0" izz="{izz!r}"/>\n'
            "    </inertial>\n"
            "    <collision>\n"
            '      <origin rpy="0 0 0" xyz="0 0 0"/>\n'
            f'      <geometry><mesh filename="{obj_name}" scale="1 1 1"/></geometry>\n'
            "    </collision>\n"
            "  </link>\n"
            "</robot>\n"
        )


def _clean_hulls(hulls):
    out = []
    for v, fc in hulls:
        v = np.asarray(v, dtype=np.float64).reshape(-1, 3)
        fc = np.asarray(fc, dtype=np.int64).reshape(-1, 3)
        if len(v) < 4 or len(fc) < 1:
            raise ValueError("each hull needs >= 4 vertices and >= 1 face")
        # Bullet only adds vertices that faces reference; keep the same set
        used = np.unique(fc)
        remap = -np.ones(len(v), dtype=np.int64)
        remap[used] = np.arange(len(used))
        out.append((v[used], remap[fc]))
    return out


def _principal_frame(inertia: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    inertia = np.asarray(inertia, dtype=np.float64).reshape(3, 3)
    inertia = 0.5 * (inertia + inertia.T)
    evals, evecs = np.linalg.eigh(inertia)
    if np.linalg.det(evecs) < 0.0:
        evecs[:, 2] *= -1.0
    if np.any(evals <= 0.0):
        raise ValueError(f"inertia tensor is not positive definite: {evals}")
    return evals, evecs


def _drop_height_base(all_verts: np.ndarray) -> float:
    """Reference: |OBB extents| / 2 + 0.05 (COM height at release)."""
    try:
        import trimesh

        _, extents = trimesh.bounds.oriented_bounds(all_verts)
    except Exception:  # pragma: no cover - fall back to the AABB
        extents = all_verts.max(0) - all_verts.min(0)
    return float(np.linalg.norm(extents) / 2.0 + _DROP_MARGIN)


# -------------------------------------------------------------- clustering
def _planar_equivalent(R1, z1, R2, z2, dphi: float, dz: float) -> bool:
    c = float(_NZ @ (R2 @ R1.T) @ _NZ)
    return np.arccos(np.clip(c, -1.0, 1.0)) < dphi and abs(z1 - z2) < dz


def _greedy_cosets(poses, dphi: float, dz: float):
    """poses: list of (R, p, com_z) in drop order -> list of coset dicts."""
    cosets = []
    for R, pos, zc in poses:
        for c in cosets:
            if _planar_equivalent(c["R"], c["com_z"], R, zc, dphi, dz):
                c["count"] += 1
                break
        else:
            cosets.append({"R": R.copy(), "p": pos.copy(), "com_z": float(zc), "count": 1})
    return cosets


def _reference_axis_angle(R: np.ndarray) -> tuple[float, float]:
    """(angle, axis_z) as the reference's ``rotm2angle`` reports them."""
    eps, eps2 = 0.01, 0.1
    if (abs(R[0, 1] - R[1, 0]) < eps and abs(R[0, 2] - R[2, 0]) < eps
            and abs(R[1, 2] - R[2, 1]) < eps):
        if (abs(R[0, 1] + R[1, 0]) < eps2 and abs(R[0, 2] + R[2, 0]) < eps2
                and abs(R[1, 2] + R[2, 1]) < eps2 and abs(np.trace(R) - 3.0) < eps2):
            return 0.0, 0.0
        xx, yy, zz = (R[0, 0] + 1) / 2, (R[1, 1] + 1) / 2, (R[2, 2] + 1) / 2
        xz, yz = (R[0, 2] + R[2, 0]) / 4, (R[1, 2] + R[2, 1]) / 4
        if xx > yy and xx > zz:
            z = 0.7071 if xx < eps else xz / np.sqrt(xx)
        elif yy > zz:
            z = 0.7071 if yy < eps else yz / np.sqrt(yy)
        else:
            z = 0.0 if zz < eps else np.sqrt(zz)
        return float(np.pi), float(z)
    s = np.sqrt((R[2, 1] - R[1, 2]) ** 2 + (R[0, 2] - R[2, 0]) ** 2 + (R[1, 0] - R[0, 1]) ** 2)
    if abs(s) < 0.001:
        s = 1.0
    angle = float(np.arccos(np.clip((np.trace(R) - 1) / 2, -1.0, 1.0)))
    return angle, float((R[1, 0] - R[0, 1]) / s)


def reference_unique_poses(result: dict, rot_diff_angle: float = 0.05,
                           z_rot_axis_threshold: float = 0.05,
                           z_axis_pos_threshold: float = 0.05) -> list[dict]:
    """The reference's own de-duplication of the settled drops of ``result``.

    A candidate is dropped when, against any kept pose, the angle of
    ``R_kept R_cand^T`` is < 0.05 rad, or its axis has ``1 - |a_z| < 0.05`` and
    the COM heights differ by < 0.05 m.  Returns the kept poses (with a count
    of the drops assigned to them, which the reference does not keep).
    """
    kept: list[dict] = []
    for (R, pos, settled), zc in zip(result["per_drop"], result["_com_z"]):
        if not settled:
            continue
        for k in kept:
            ang, az = _reference_axis_angle(k["R"] @ R.T)
            if ang < rot_diff_angle or (
                    1 - abs(az) < z_rot_axis_threshold and abs(zc - k["com_z"]) < z_axis_pos_threshold):
                k["count"] += 1
                break
        else:
            kept.append({"R": R, "p": pos, "com_z": zc, "count": 1})
    return kept


def bullet_default_urdf_inertia(hulls, mass: float, center_of_mass) -> np.ndarray:
    """The inertia tensor (about the COM, object axes) that the reference's
    ``p.loadURDF`` (no ``URDF_USE_INERTIA_FROM_FILE``) really simulated:
    Bullet's box approximation from the compound's AABB.  Queried from Bullet.
    """
    hulls = _clean_hulls(hulls)
    cid = p.connect(p.DIRECT)
    try:
        with tempfile.TemporaryDirectory(prefix="chairprep_pb_") as tmp:
            _write_obj(os.path.join(tmp, "hulls.obj"), hulls)
            _write_urdf(os.path.join(tmp, "obj.urdf"), "hulls.obj", mass, center_of_mass,
                        (0.0, 0.0, 0.0), (1.0, 1.0, 1.0), 1.0)
            bid = p.loadURDF(os.path.join(tmp, "obj.urdf"), physicsClientId=cid)
            diag = p.getDynamicsInfo(bid, -1, physicsClientId=cid)[2]
    finally:
        p.disconnect(cid)
    return np.diag(np.asarray(diag, dtype=np.float64))


# ------------------------------------------------------------------- main API
def pybullet_stable_poses(hulls: list[tuple[np.ndarray, np.ndarray]],
                          mass: float, center_of_mass: np.ndarray, inertia: np.ndarray,
                          *, n_pitch: int = 15, n_roll: int = 15, steps: int = 1200, hz: float = 240.0,
                          seed: int = 0, friction: float = 1.0, restitution: float = 0.1,
                          dphi: float = 0.05, dz: float = 0.01) -> dict:
    """Run the drop protocol and cluster the settled poses into planar cosets.

    ``hulls``: convex pieces ``(verts (k,3) m, faces (f,3) int)`` in the object
    frame; ``mass`` kg; ``center_of_mass`` (3,) m and ``inertia`` (3,3) kg m^2
    about the COM, both in the object frame.  See the module docstring.

    Returns ``{"cosets": [{"R", "p", "com_z", "count", "probability"}, ...]``
    (descending count; ``R``/``p`` = world-from-object pose of the first
    member), ``"n_drops"``, ``"n_settled"``, ``"seconds"`` (wall time of the
    drops only), ``"per_drop"``: ``[(R, p, settled), ...]`` in drop order
    (roll outer, pitch inner)}``, plus diagnostics ``"n_raised"`` (drops whose
    release height the clearance guard raised), ``"release_com_z"`` (the
    reference height) and ``"_com_z"`` (final COM height per drop).
    """
    if _PLANE_URDF is None or not os.path.isfile(_PLANE_URDF):
        raise RuntimeError("pybullet_data/plane.urdf not found")
    if steps <= _STABLE_WINDOW:
        raise ValueError(f"steps must exceed the {_STABLE_WINDOW}-step stability window")
    hulls = _clean_hulls(hulls)
    com = np.asarray(center_of_mass, dtype=np.float64).reshape(3)
    evals, R_pa = _principal_frame(inertia)  # I = R_pa diag(evals) R_pa^T
    all_verts = np.vstack([v for v, _ in hulls])
    rel = all_verts - com  # vertices relative to the COM, object axes
    h_ref = _drop_height_base(all_verts)
    rng = np.random.default_rng(seed)

    # drop orientations in the reference's order (roll outer, pitch inner)
    drops = []
    for i in range(n_roll):
        gamma = 2.0 * np.pi * i / n_roll
        for j in range(n_pitch):
            beta = 2.0 * np.pi * j / n_pitch
            drops.append(_ry(beta) @ _rx(gamma))

    cid = p.connect(p.DIRECT)
    tmp = tempfile.TemporaryDirectory(prefix="chairprep_pb_")
    try:
        # ---------------------------------------------------------- setup
        p.resetSimulation(physicsClientId=cid)
        p.setTimeStep(1.0 / hz, physicsClientId=cid)
        p.setGravity(0.0, 0.0, _GRAVITY_Z, physicsClientId=cid)
        p.loadURDF(_PLANE_URDF, physicsClientId=cid)
        obj_path = os.path.join(tmp.name, "hulls.obj")
        urdf_path = os.path.join(tmp.name, "obj.urdf")
        _write_obj(obj_path, hulls)
        _write_urdf(urdf_path, "hulls.obj", mass, com, _mat_to_rpy(R_pa), evals, friction)
        body = p.loadURDF(urdf_path, flags=p.URDF_USE_INERTIA_FROM_FILE, physicsClientId=cid)
        p.changeDynamics(body, -1, lateralFriction=friction, restitution=restitution,
                         localInertiaDiagonal=[float(e) for e in evals], physicsClientId=cid)
        info = p.getDynamicsInfo(body, -1, physicsClientId=cid)
        if (abs(info[0] - mass) > 1e-9 * max(1.0, mass)
                or np.max(np.abs(np.asarray(info[2]) - evals)) > 1e-9 * max(1.0, evals.max())
                or np.max(np.abs(np.asarray(info[3]) - com)) > 1e-9
                or np.max(np.abs(_quat_to_mat(info[4]) - R_pa)) > 1e-6):
            raise RuntimeError(f"PyBullet did not take the mass properties as given: {info}")
        # base (= inertial) frame  <->  object frame
        def base_pose(R_obj: np.ndarray, com_world: np.ndarray):
            return [float(c) for c in com_world], _mat_to_quat(R_obj @ R_pa)

        def object_pose(pos, quat):
            R_obj = _quat_to_mat(quat) @ R_pa.T
            return R_obj, np.asarray(pos, dtype=np.float64) - R_obj @ com

        start_calc = steps - _STABLE_WINDOW
        step = p.stepSimulation
        set_g = p.setGravity
        get_pose = p.getBasePositionAndOrientation
        per_drop, com_z, settled_poses = [], [], []
        n_raised = 0

        # ---------------------------------------------------------- drops
        t0 = time.perf_counter()
        for R0 in drops:
            low = float(-(rel @ R0.T)[:, 2].min())  # COM height that touches
            h = h_ref
            if h - low < _MIN_CLEARANCE:
                h = low + _MIN_CLEARANCE
                n_raised += 1
            pos0, q0 = base_pose(R0, np.array([0.0, 0.0, h]))
            p.resetBasePositionAndOrientation(body, pos0, q0, physicsClientId=cid)
            p.resetBaseVelocity(body, [0.0, 0.0, 0.0], [0.0, 0.0, 0.0], physicsClientId=cid)
            g_xy = _GRAVITY_XY_SCALE * rng.random((steps, 2))
            pos_change = 0.0
            orn_change = 0.0
            prev_p = prev_R = None
            for k in range(steps):
                set_g(g_xy[k, 0], g_xy[k, 1], _GRAVITY_Z, physicsClientId=cid)
                step(physicsClientId=cid)
                if k >= start_calc:
                    cp, cq = get_pose(body, physicsClientId=cid)
                    cp = np.asarray(cp)
                    cR = _quat_to_mat(cq)
                    if k > start_calc:
                        pos_change += float(np.linalg.norm(prev_p - cp))
                        orn_change += _rot_angle(prev_R.T @ cR)
                    prev_p, prev_R = cp, cR
            settled = pos_change <= _POS_THRESHOLD and orn_change <= _ORN_THRESHOLD
            R_obj, p_obj = object_pose(prev_p, cq)
            per_drop.append((R_obj, p_obj, bool(settled)))
            com_z.append(float(prev_p[2]))
            if settled:
                settled_poses.append((R_obj, p_obj, float(prev_p[2])))
        seconds = time.perf_counter() - t0
    finally:
        p.disconnect(cid)
        tmp.cleanup()

    cosets = _greedy_cosets(settled_poses, dphi, dz)
    n_settled = len(settled_poses)
    for c in cosets:
        c["probability"] = c["count"] / n_settled
    cosets.sort(key=lambda c: -c["count"])  # stable: ties keep drop order
    return {
        "cosets": cosets,
        "n_drops": len(drops),
        "n_settled": n_settled,
        "seconds": seconds,
        "per_drop": per_drop,
        "n_raised": n_raised,
        "release_com_z": h_ref,
        "_com_z": com_z,
    }


# ------------------------------------------------------------------ helpers
def load_obj_groups(path: str) -> list[tuple[np.ndarray, np.ndarray]]:
    """Split an OBJ into its ``o``/``g`` groups, as Bullet's importer does
    (one convex hull per group).  Returns [(verts, faces)], faces re-indexed."""
    verts: list[list[float]] = []
    groups: list[list[list[int]]] = []
    cur: list[list[int]] | None = None
    with open(path) as f:
        for line in f:
            tok = line.split()
            if not tok:
                continue
            if tok[0] == "v":
                verts.append([float(t) for t in tok[1:4]])
            elif tok[0] in ("o", "g"):
                cur = []
                groups.append(cur)
            elif tok[0] == "f":
                if cur is None:
                    cur = []
                    groups.append(cur)
                idx = []
                for t in tok[1:]:
                    i = int(t.split("/")[0])
                    idx.append(i - 1 if i > 0 else len(verts) + i)
                for a in range(1, len(idx) - 1):  # fan-triangulate
                    cur.append([idx[0], idx[a], idx[a + 1]])
    V = np.asarray(verts, dtype=np.float64)
    out = []
    for g in groups:
        if not g:
            continue
        F = np.asarray(g, dtype=np.int64)
        used, inv = np.unique(F, return_inverse=True)
        out.append((V[used], inv.reshape(F.shape)))
    return out


def load_urdf_inertial(path: str) -> tuple[float, np.ndarray, np.ndarray]:
    """(mass, COM, inertia tensor) from a URDF's first ``<inertial>``
    (its ``rpy`` must be zero, as in the reference's URDFs)."""
    import xml.etree.ElementTree as ET

    inert = ET.parse(path).getroot().find("link").find("inertial")
    org = inert.find("origin")
    if org is not None and any(abs(float(v)) > 0 for v in org.get("rpy", "0 0 0").split()):
        raise ValueError("non-zero inertial rpy not supported")
    com = np.array([float(v) for v in (org.get("xyz", "0 0 0") if org is not None else "0 0 0").split()])
    mass = float(inert.find("mass").get("value"))
    a = {k: float(v) for k, v in inert.find("inertia").attrib.items()}
    inertia = np.array([[a["ixx"], a["ixy"], a["ixz"]],
                        [a["ixy"], a["iyy"], a["iyz"]],
                        [a["ixz"], a["iyz"], a["izz"]]])
    return mass, com, inertia


def _print_result(name: str, res: dict) -> None:
    print(f"== {name}: {len(res['cosets'])} cosets, {res['n_settled']}/{res['n_drops']} settled, "
          f"{res['seconds']:.2f} s of drops ({1e3 * res['seconds'] / res['n_drops']:.1f} ms/drop), "
          f"release COM z {res['release_com_z']:.3f} m, {res['n_raised']} drops raised by the guard")
    for k, c in enumerate(res["cosets"]):
        down = c["R"].T @ _NZ  # world up, in the object frame
        print(f"  #{k:2d} count {c['count']:3d}  P {c['probability']:.3f}  com_z {c['com_z']:.4f}  "
              f"up(obj) [{down[0]:+.3f} {down[1]:+.3f} {down[2]:+.3f}]")


def _cuboid_hull(ext) -> tuple[np.ndarray, np.ndarray]:
    import itertools

    import scipy.spatial

    v = np.array(list(itertools.product(*[(-e / 2, e / 2) for e in ext])), dtype=np.float64)
    return v, scipy.spatial.ConvexHull(v).simplices.astype(np.int64)


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    # --- cuboid 0.3 x 0.2 x 0.1 m, 600 kg/m^3 ---
    ext = np.array([0.3, 0.2, 0.1])
    m = 600.0 * float(np.prod(ext))
    I = m / 12.0 * np.diag([ext[1] ** 2 + ext[2] ** 2, ext[0] ** 2 + ext[2] ** 2, ext[0] ** 2 + ext[1] ** 2])
    res = pybullet_stable_poses([_cuboid_hull(ext)], m, np.zeros(3), I)
    _print_result("cuboid 0.3x0.2x0.1", res)
    heights = sorted(round(c["com_z"], 3) for c in res["cosets"])
    print(f"  expected 6 cosets at COM heights 0.05,0.05,0.10,0.10,0.15,0.15 (+1 mm Bullet margin): "
          f"got {len(res['cosets'])} at {heights}")
    # --- chair_0890: the authors' V-HACD hulls and URDF ---
    here = os.path.dirname(os.path.abspath(__file__))
    cdir = argv[0] if argv else os.path.join(here, "..", "..", "shared", "data", "calibration", "chair_0890")
    obj = os.path.join(cdir, "chair_0890_vhacd.obj")
    if not os.path.isfile(obj):
        print(f"(chair_0890 not found at {cdir}; skipped)")
        return 0
    hulls = load_obj_groups(obj)
    mass, com, inertia = load_urdf_inertial(os.path.join(cdir, "chair_0890.urdf"))
    print(f"chair_0890: {len(hulls)} hulls, {sum(len(v) for v, _ in hulls)} vertices, mass {mass}, COM {com}")
    res = pybullet_stable_poses(hulls, mass, com, inertia)
    _print_result("chair_0890 (URDF inertia tensor)", res)
    ref = reference_unique_poses(res)
    print(f"  reference-style de-duplication: {len(ref)} unique poses "
          f"(counts {[k['count'] for k in ref]})")
    ann = os.path.join(cdir, "chair_0890_annotation.csv")
    if os.path.isfile(ann):  # row 0: annotated upright COM (x, y, z); rows 1-3: its rotation
        rows = [[float(t) for t in line.split(",")] for line in open(ann) if line.strip()]
        z_up, R_up = rows[0][-1], np.array(rows[1:4])
        for k, c in enumerate(res["cosets"]):
            if _planar_equivalent(R_up, z_up, c["R"], c["com_z"], 0.05, 0.01):
                print(f"  annotated upright pose (COM z {z_up:.4f}) = coset #{k} "
                      f"(count {c['count']}, P {c['probability']:.3f})")
                break
        else:
            print(f"  annotated upright pose (COM z {z_up:.4f}) matches no coset")
    return 0


if __name__ == "__main__":
    sys.exit(main())
