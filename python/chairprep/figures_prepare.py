"""A figure of the key moments of a :func:`chairprep.prepare.prepare` run, like the paper's Figure 6
(matplotlib, imported lazily; Agg backend, files only)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from .errors import InputError

__all__ = ["prepare_figure"]

_MAX_FACES = 4000


def _mesh(ax, mesh, color, alpha=0.85, max_faces=_MAX_FACES):
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection

    faces = np.asarray(mesh.faces)
    if len(faces) > max_faces:
        faces = faces[np.random.default_rng(0).choice(len(faces), max_faces, replace=False)]
    tri = np.asarray(mesh.vertices)[faces]
    # Lambert shading from above-front, so shapes read without a renderer.
    n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    n /= np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-12)
    shade = 0.45 + 0.55 * np.clip(n @ np.array([0.3, -0.4, 0.87]), 0, 1)
    colors = np.clip(np.asarray(color)[None, :] * shade[:, None], 0, 1)
    ax.add_collection3d(Poly3DCollection(tri, facecolors=colors, edgecolors="none", alpha=alpha))


def _limits(ax, points, pad=1.1):
    low, high = points.min(axis=0), points.max(axis=0)
    c, h = (low + high) / 2, float((high - low).max()) / 2 * pad
    ax.set_xlim(c[0] - h, c[0] + h)
    ax.set_ylim(c[1] - h, c[1] + h)
    ax.set_zlim(max(c[2] - h, -0.02), max(c[2] - h, -0.02) + 2 * h)
    ax.set_box_aspect((1, 1, 1))
    ax.tick_params(labelsize=5)


def _points(ax, pts, color, k=15000):
    pts = np.asarray(pts)
    if len(pts) > k:
        pts = pts[np.random.default_rng(1).choice(len(pts), k, replace=False)]
    ax.scatter(pts[:, 0], pts[:, 1], pts[:, 2], s=0.5, c=[color], linewidths=0)


def prepare_figure(report, path) -> Path:
    """Draw a run: the object as found with the scan cameras, the incomplete and complete models,
    the imagined sitting pose on the functional pose, a top view of the accessible pose with
    NAO's walk, and the bear where physics left it.

    Panels whose stage did not run are left out. World frame, metres, z up.

    Parameters
    ----------
    report : chairprep.prepare.PrepareReport
    path : str or Path
        PNG file to write.
    """
    from .prepare import PrepareReport

    if not isinstance(report, PrepareReport):
        raise InputError(f"report must be a PrepareReport, got {type(report).__name__}")
    import matplotlib

    matplotlib.use("Agg", force=True)
    import matplotlib.pyplot as plt

    a = report.artifacts
    twin = a.get("twin")
    fig = plt.figure(figsize=(13, 8.2))
    grey, blue, brown, red = (np.array(c) for c in ([0.6, 0.6, 0.62], [0.3, 0.45, 0.75], [0.6, 0.4, 0.2],
                                                     [0.85, 0.2, 0.2]))

    ax = fig.add_subplot(2, 3, 1, projection="3d")
    if twin is not None:
        obj = twin.initial_scene.object_world()
        _mesh(ax, obj, grey)
        pts = [np.asarray(obj.vertices)]
        for f in a.get("frames_1", ()):
            c = np.asarray(f.T_world_camera)[:3, 3]
            ax.scatter(*c, s=12, c="k", marker="^")
            ax.plot(*np.column_stack([c, c + 0.08 * np.asarray(f.T_world_camera)[:3, 2]]), c="k", lw=0.6)
            pts.append(c[None])
        _limits(ax, np.concatenate(pts))
    ax.set_title("1. the object as found; scan-1 cameras", fontsize=9)

    for k, (key, title) in enumerate((("incomplete_model", "2. incomplete model (scan 1)"),
                                      ("complete_model", "3. complete model (scans 1 + 2)"))):
        ax = fig.add_subplot(2, 3, 2 + k, projection="3d")
        m = a.get(key)
        if m is not None:
            _points(ax, m.vertices, blue)
            _limits(ax, np.asarray(m.vertices))
        ax.set_title(title, fontsize=9)

    ax = fig.add_subplot(2, 3, 4, projection="3d")
    im = a.get("imagination")
    if im is not None and im.functional_pose is not None:
        f = im.functional_pose
        model = a.get("complete_model", a.get("incomplete_model"))
        shown = model.copy()
        T = np.eye(4)
        T[:3, :3], T[:3, 3] = f.rotation, f.position
        shown.apply_transform(T)
        _mesh(ax, shown, grey, alpha=0.6)
        for sp in im.sitting_poses[:3]:
            p, dvec = np.asarray(sp.position), np.asarray(sp.direction)
            ax.scatter(*p, s=25, c=[red])
            ax.quiver(*p, *(0.15 * dvec), color=red, lw=1.2)
        _limits(ax, np.asarray(shown.vertices))
    ax.set_title("4. imagined: functional pose and sitting poses" if im is not None else "4. (no imagination)",
                 fontsize=9)

    ax = fig.add_subplot(2, 3, 5)
    wc = twin.workcell if twin is not None else None
    if wc is not None:
        (x0, y0), (x1, y1) = wc.walk_bounds
        ax.plot([x0, x1, x1, x0, x0], [y0, y0, y1, y1, y0], c="k", lw=0.8)
        fp = wc.arm_footprint()
        ax.fill(fp[:, 0], fp[:, 1], color="0.75", label="arm")
        if twin is not None:
            from .robots.nao import footprint_polygon

            poly = footprint_polygon(twin.scene.object_world())
            ax.fill(poly[:, 0], poly[:, 1], color=brown, alpha=0.6, label="chair (final, true)")
        acc = a.get("access")
        if acc is not None:
            walk = np.asarray(acc["walk"].poses)
            ax.plot(walk[:, 0], walk[:, 1], c=blue, lw=1.2, label="NAO walk")
            s = np.asarray(acc["seating"].stance)
            ax.scatter(s[0], s[1], c=[blue], s=30)
            p = np.asarray(acc["sitting_position"])
            ax.arrow(p[0], p[1], 0.12 * math.cos(acc["sitting_yaw"]), 0.12 * math.sin(acc["sitting_yaw"]),
                     color=red, width=0.006, label="sitting direction")
        ax.scatter(*wc.nao_start[:2], marker="s", c="k", s=20, label="NAO start")
        ax.set_aspect("equal")
        ax.legend(fontsize=6, loc="lower left")
        ax.tick_params(labelsize=6)
    ax.set_title("5. accessible pose, NAO's stance and walk (top view)", fontsize=9)

    ax = fig.add_subplot(2, 3, 6, projection="3d")
    if twin is not None:
        chair = twin.scene.object_world()
        _mesh(ax, chair, brown, alpha=0.7)
        pts = [np.asarray(chair.vertices)]
        if twin.bear_outcome is not None:
            bear = twin.bear.to_trimesh()
            bear.apply_transform(np.asarray(twin.bear_outcome.T_world_bear))
            _mesh(ax, bear, np.array([0.75, 0.55, 0.3]))
            pts.append(np.asarray(bear.vertices))
        _limits(ax, np.concatenate(pts))
        ax.view_init(elev=15, azim=-70)
    verdict = "seated" if report.seated else ("not seated" if report.seated is False else "-")
    ax.set_title(f"6. the bear after {'physics' if twin is not None else 'placing'}: {verdict}", fontsize=9)

    fig.suptitle(f"chairprep prepare: {report.outcome} -- {report.message}", fontsize=10)
    fig.tight_layout()
    path = Path(path)
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return path
