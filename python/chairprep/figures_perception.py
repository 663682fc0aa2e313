"""Figures of perception results (matplotlib, imported lazily; Agg backend, files only)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from .errors import InputError

__all__ = ["active_scan_figure"]

# Points of the complete model farther than this from the incomplete one are new, metres.
_NEW = 0.005


def _evenly(n: int, k: int) -> list[int]:
    """``k`` indices spread over ``range(n)`` (all of them when ``n <= k``)."""
    if n <= k:
        return list(range(n))
    return [int(round(i)) for i in np.linspace(0, n - 1, k)]


def _scatter(ax, points: np.ndarray, colors: np.ndarray, title: str, limits: tuple, max_points: int,
             seed: int) -> None:
    if len(points) > max_points:
        pick = np.sort(np.random.default_rng(seed).choice(len(points), max_points, replace=False))
        points, colors = points[pick], colors[pick]
    ax.scatter(points[:, 0], points[:, 1], points[:, 2], c=colors, s=0.6, linewidths=0)
    centre, half = limits
    ax.set_xlim(centre[0] - half, centre[0] + half)
    ax.set_ylim(centre[1] - half, centre[1] + half)
    ax.set_zlim(centre[2] - half, centre[2] + half)
    ax.set_box_aspect((1, 1, 1))
    # From below the first scan's table: the side that faced it, which the second scan added.
    ax.view_init(elev=-20, azim=-60)
    ax.set_xlabel("x (m)", fontsize=7)
    ax.set_ylabel("y (m)", fontsize=7)
    ax.set_zlabel("z (m)", fontsize=7)
    ax.tick_params(labelsize=6)
    ax.set_title(title, fontsize=9, y=1.15)  # above the axis labels, which a view from below puts on top


def active_scan_figure(result, path, *, n_depth: int = 3, max_points: int = 20_000) -> Path:
    """Draw an active scan like the paper's Figure 7: depth images of both scans, then the
    incomplete model (first scan) and the complete model (both scans fused) side by side.

    Both models are drawn in the first scan's world frame (metres, z up), as point clouds (their
    vertices) on the same axes; the complete model's points farther than 5 mm from the incomplete
    model -- what the second scan added -- are red.

    Parameters
    ----------
    result : chairprep.perception.active.ActiveReconstruction
        What :func:`~chairprep.perception.active.active_reconstruction` returned.
    path : str or Path
        PNG file to write.
    n_depth : int
        Depth images shown per scan (spread over its views), 1 to 6.
    max_points : int
        Points drawn per model at most (a seeded subsample).

    Returns
    -------
    Path
        ``path``.
    """
    from .perception.active import ActiveReconstruction

    if not isinstance(result, ActiveReconstruction):
        raise InputError(f"result must be an ActiveReconstruction, got {type(result).__name__}")
    if isinstance(n_depth, bool) or not isinstance(n_depth, int) or not 1 <= n_depth <= 6:
        raise InputError(f"n_depth must be an integer in [1, 6], got {n_depth!r}")
    if isinstance(max_points, bool) or not isinstance(max_points, int) or max_points < 100:
        raise InputError(f"max_points must be an integer >= 100, got {max_points!r}")

    import matplotlib

    matplotlib.use("Agg", force=True)
    import matplotlib.pyplot as plt
    from scipy.spatial import cKDTree

    scans = result.frames
    columns = 2 * n_depth
    fig = plt.figure(figsize=(2.3 * columns, 2.0 + 4.4))
    grid = fig.add_gridspec(2, columns, height_ratios=(1.0, 2.4))
    depths = [f.depth[f.depth > 0] for scan in scans for f in scan]
    vmin = float(min(d.min() for d in depths if d.size))
    vmax = float(max(d.max() for d in depths if d.size))
    for k, scan in enumerate(scans):
        for j, i in enumerate(_evenly(len(scan), n_depth)):
            ax = fig.add_subplot(grid[0, k * n_depth + j])
            depth = np.where(scan[i].depth > 0, scan[i].depth, np.nan)
            ax.imshow(depth, cmap="magma_r", vmin=vmin, vmax=vmax, interpolation="nearest")
            ax.set_title(f"scan {k + 1}, view {i}", fontsize=8)
            ax.set_axis_off()

    initial, complete = np.asarray(result.initial.points), np.asarray(result.complete.points)
    both = np.concatenate([initial, complete])
    low, high = both.min(axis=0), both.max(axis=0)
    limits = ((low + high) / 2.0, float((high - low).max()) / 2.0 * 1.05)
    t_err, r_err = result.registration_error()
    half = columns // 2
    ax = fig.add_subplot(grid[1, :half], projection="3d")
    grey, red = np.array([0.45, 0.45, 0.45]), np.array([0.84, 0.15, 0.16])
    _scatter(ax, initial, np.tile(grey, (len(initial), 1)), f"incomplete model (scan 1): {len(initial)} points",
             limits, max_points, 0)
    new = cKDTree(initial).query(complete, distance_upper_bound=_NEW)[0] > _NEW
    ax = fig.add_subplot(grid[1, half:], projection="3d")
    _scatter(ax, complete, np.where(new[:, None], red, grey),
             f"complete model (scans 1 + 2): {len(complete)} points, {int(new.sum())} new (red)",
             limits, max_points, 1)
    fig.suptitle(
        f"active scan: next pose {result.next_pose_index}, d_pcp = {math.degrees(result.d_pcp):.0f} deg; "
        f"motion from {result.guess_source} + ICP, error {t_err * 1000:.1f} mm / {math.degrees(r_err):.2f} deg "
        "(models in the first scan's world frame)", fontsize=9)
    fig.tight_layout()
    path = Path(path)
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return path
