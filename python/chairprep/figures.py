"""Figures of imagination results (matplotlib, imported lazily; Agg backend, files only)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

__all__ = ["imagination_figure"]


def _best_trial(trials: dict, pose: int) -> int | None:
    """The drop shown for a stable pose: its correct sitting with the highest SS, else the drop
    closest to sitting (smallest J·L)."""
    idx = np.flatnonzero(trials["stable_pose"] == pose)
    if idx.size == 0:
        return None
    good = idx[trials["correct"][idx]]
    if good.size:
        return int(good[np.argmax(trials["SS"][good])])
    jl = trials["J"][idx] * trials["L"][idx]
    jl = np.where(np.isfinite(jl), jl, np.inf)
    return int(idx[np.argmin(jl)])


def imagination_figure(imagination, path, *, max_poses: int = 12, max_faces: int = 4000) -> Path:
    """Draw every stable pose (object in grey) with its N_s and the agent's best sitting drop on it
    (links as red capsules), like the paper's Figure 4. Writes a PNG to ``path`` and returns it.
    """
    import matplotlib

    matplotlib.use("Agg", force=True)
    import matplotlib.pyplot as plt
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection

    im = imagination
    tr = im.trials
    V, F = im.mesh.vertices, im.mesh.faces
    if len(F) > max_faces:
        F = F[np.linspace(0, len(F) - 1, max_faces).astype(int)]
    n = min(len(im.stable_poses), max_poses)
    cols = min(n, 4)
    rows = int(np.ceil(n / cols))
    fig = plt.figure(figsize=(3.2 * cols, 3.4 * rows))
    for i in range(n):
        ax = fig.add_subplot(rows, cols, i + 1, projection="3d")
        t = _best_trial(tr, i)
        if t is None:
            continue
        R, p = tr["object_rotation"][t], tr["object_position"][t]
        Vw = V @ R.T + p
        ax.add_collection3d(Poly3DCollection(Vw[F], facecolor=(0.7, 0.7, 0.7, 0.5), edgecolor="none"))
        pts = [Vw]
        for a, b, r in ((s[:3], s[3:6], s[6]) for s in tr["link_segments"][t]):
            if not np.isfinite(r):
                continue
            a, b = R @ a + p, R @ b + p
            ax.plot(*np.stack([a, b]).T, color="tab:red", linewidth=max(1.0, 300 * r))
            ax.scatter(*np.stack([a, b]).T, color="tab:red", s=(400 * r) ** 2 / 4)
            pts.append(np.stack([a, b]))
        allp = np.concatenate(pts)
        c, h = (allp.max(0) + allp.min(0)) / 2, (allp.max(0) - allp.min(0)).max() / 2
        ax.set_xlim(c[0] - h, c[0] + h)
        ax.set_ylim(c[1] - h, c[1] + h)
        ax.set_zlim(max(0.0, c[2] - h), max(0.0, c[2] - h) + 2 * h)
        ax.view_init(elev=15, azim=-60)
        ax.set_axis_off()
        mark = " ★ functional" if i == im.functional_index else ""
        ax.set_title(f"pose {i}: p={im.stable_poses[i].probability:.2f}, N_s={int(im.correct_sittings[i])}{mark}",
                     fontsize=9)
    verdict = "chair" if im.is_chair else "not a chair"
    fig.suptitle(f"{im.stable_poses.mesh_name}: {verdict} (agent {im.agent_height:.2f} m)")
    fig.tight_layout()
    path = Path(path)
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return path
