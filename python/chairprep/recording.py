"""A rerun recording of a :func:`chairprep.prepare.prepare` run (optional extra ``chairprep[record]``).

One ``.rrd`` file, one timeline ``step`` (the order things happened in the run), so a user can
replay in the rerun viewer what the robot saw, imagined and did:

- ``world/table``, ``world/arm_base``: the workcell;
- ``world/scan_1/view_k``, ``world/scan_2/view_k``: each camera pose, its pinhole and depth image;
- ``world/models/incomplete``, ``world/models/complete``: the reconstructions (model frame = world
  frame of the first scan, as points);
- ``imagination/functional_pose``: the complete model in its functional pose, and the agent's
  links of every correct sitting drop as capsule axes (``imagination/drops``);
- ``world/arm/tcp``: the gripper's path through every arm motion, ``world/object`` the true object
  at every release (twin), ``world/nao``: NAO's walk, ``world/bear``: the bear where physics left it;
- ``log``: one text line per stage with its outcome and time.

World z up, metres.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .errors import InputError, RobotError

__all__ = ["record"]


def _rerun():
    try:
        import rerun as rr
    except ImportError:
        raise RobotError("recording needs the rerun SDK: pip install 'chairprep[record]'") from None
    return rr


def _mesh3d(rr, mesh, color):
    return rr.Mesh3D(vertex_positions=np.asarray(mesh.vertices, dtype=np.float32),
                     triangle_indices=np.asarray(mesh.faces, dtype=np.uint32),
                     albedo_factor=color)


def record(report, path) -> Path:
    """Write the run of ``report`` as a rerun recording (see the module notes for what is in it).

    Parameters
    ----------
    report : chairprep.prepare.PrepareReport
    path : str or Path
        The ``.rrd`` file to write (open it with ``rerun path``).

    Raises
    ------
    RobotError
        The rerun SDK is not installed.
    """
    from .prepare import PrepareReport

    if not isinstance(report, PrepareReport):
        raise InputError(f"report must be a PrepareReport, got {type(report).__name__}")
    rr = _rerun()
    path = Path(path)
    stream = rr.RecordingStream("chairprep_prepare")
    stream.save(str(path))
    a = report.artifacts
    twin = a.get("twin")
    step = 0

    def at(k: int) -> None:
        stream.set_time("step", sequence=k)

    at(0)
    if twin is not None:
        stream.log("world/table", _mesh3d(rr, twin.initial_scene.table_mesh(), [0.8, 0.8, 0.8, 1.0]), static=True)
        base = np.asarray(twin.workcell.arm_base)
        stream.log("world/arm_base", rr.Points3D([base[:3, 3]], radii=[0.06], colors=[[90, 90, 90]]), static=True)
        stream.log("world/object", _mesh3d(rr, twin.initial_scene.object_world(), [0.6, 0.4, 0.2, 1.0]))
    for scan in ("frames_1", "frames_2"):
        for k, f in enumerate(a.get(scan, ())):
            step += 1
            at(step)
            name = f"world/scan_{scan[-1]}/view_{k}"
            T = np.asarray(f.T_world_camera)
            stream.log(name, rr.Transform3D(translation=T[:3, 3], mat3x3=T[:3, :3]))
            K = f.intrinsics
            stream.log(name, rr.Pinhole(focal_length=[K.fx, K.fy], principal_point=[K.cx, K.cy],
                                        width=K.width, height=K.height))
            stream.log(f"{name}/depth", rr.DepthImage(np.asarray(f.depth, dtype=np.float32), meter=1.0))
        key = "incomplete_model" if scan == "frames_1" else "complete_model"
        model = a.get(key)
        if model is not None:
            step += 1
            at(step)
            stream.log(f"world/models/{key.split('_')[0]}", rr.Points3D(np.asarray(model.vertices), radii=0.002))
    im = a.get("imagination")
    if im is not None and im.functional_pose is not None:
        step += 1
        at(step)
        model = a.get("complete_model", a.get("incomplete_model"))
        shown = model.copy()
        T = np.eye(4)
        T[:3, :3], T[:3, 3] = im.functional_pose.rotation, im.functional_pose.position
        shown.apply_transform(T)
        stream.log("imagination/functional_pose", rr.Points3D(np.asarray(shown.vertices), radii=0.002))
        trials = im.trials
        # Drops are recorded in the engine's object frame (the mesh's canonical frame).
        T_obj = T @ np.asarray(im.mesh.T_file_from_canonical)
        correct = np.flatnonzero(np.asarray(trials["correct"], dtype=bool)
                                 & (np.asarray(trials["stable_pose"]) == im.functional_index))
        for j in correct[:40]:
            seg = np.asarray(trials["link_segments"][j])  # (9, 7): two axis end points and the radius
            strips = [seg[i, :6].reshape(2, 3) @ T_obj[:3, :3].T + T_obj[:3, 3] for i in range(len(seg))]
            stream.log(f"imagination/drops/{j}", rr.LineStrips3D(strips, radii=seg[:, 6] * 0.3))
        for k, sp in enumerate(im.sitting_poses):
            stream.log(f"imagination/sitting_poses/{k}", rr.Arrows3D(origins=[sp.position], vectors=[0.15 * sp.direction]))
    if twin is not None:
        for ev in twin.events:
            step += 1
            at(step)
            if ev.kind == "arm":
                tcp = np.array([twin.panda.fk(q)[:3, 3] for q in ev.data["path"][::3]])
                stream.log("world/arm/tcp", rr.LineStrips3D([tcp], colors=[[40, 90, 200]]))
            elif ev.kind == "release":
                m = twin.scene.object_mesh.copy()
                m.apply_transform(np.asarray(ev.data["T_world_object"]))
                stream.log("world/object", _mesh3d(rr, m, [0.6, 0.4, 0.2, 1.0]))
            elif ev.kind == "walk":
                p = np.asarray(ev.data["poses"])
                stream.log("world/nao", rr.LineStrips3D([np.column_stack([p[:, :2], np.zeros(len(p))])],
                                                        colors=[[200, 60, 40]]))
            elif ev.kind == "bear" and twin.bear_outcome is not None:
                bear = twin.bear.to_trimesh()
                bear.apply_transform(np.asarray(twin.bear_outcome.T_world_bear))
                stream.log("world/bear", _mesh3d(rr, bear, [0.8, 0.6, 0.35, 1.0]))
    for s in report.stages:
        step += 1
        at(step)
        stream.log("log", rr.TextLog(f"{s.name}: {'ok' if s.ok else 'failed'} in {s.seconds:.2f} s"))
    at(step + 1)
    stream.log("log", rr.TextLog(f"outcome: {report.outcome} -- {report.message}"))
    stream.flush()
    if hasattr(stream, "disconnect"):
        stream.disconnect()
    return path
