"""Chairs of known geometry built from boxes, shared by the robot tests (world frame, metres,
z up, the table top at z = 0)."""

import trimesh


def box(extents, centre) -> trimesh.Trimesh:
    return trimesh.creation.box(extents=extents).apply_translation(centre)


def make_chair(seat_top: float = 0.25, back_sign: float = -1.0) -> trimesh.Trimesh:
    """A 0.3 x 0.3 seat (top at ``seat_top``, 3 cm thick), a 0.3 wide, 0.3 tall back at
    ``back_sign`` * x, four 3 cm legs; centred at the origin on the table."""
    parts = [box((0.3, 0.3, 0.03), (0.0, 0.0, seat_top - 0.015)),
             box((0.03, 0.3, 0.3), (back_sign * 0.135, 0.0, seat_top + 0.15))]
    leg = seat_top - 0.03
    parts += [box((0.03, 0.03, leg), (sx * 0.135, sy * 0.135, leg / 2)) for sx in (-1, 1) for sy in (-1, 1)]
    return trimesh.util.concatenate(parts)


def make_armchair(gap: float, arm_height: float, seat_top: float = 0.22, depth: float = 0.28) -> trimesh.Trimesh:
    """A seat ``depth`` deep between two armrests ``gap`` apart (inner faces at y = +-gap/2), their
    tops ``arm_height`` above the seat top (3 cm rails from the back to the front, on a front post),
    a 0.3 m back at -x, four legs; front +x, centred on the origin."""
    aw = 0.03
    w = gap + 2 * aw
    parts = [box((depth, w, 0.03), (0.0, 0.0, seat_top - 0.015)),
             box((0.03, w, 0.30), (-depth / 2 + 0.015, 0.0, seat_top + 0.15))]
    for sy in (-1, 1):
        y = sy * (gap / 2 + aw / 2)
        parts += [box((depth, aw, 0.03), (0.0, y, seat_top + arm_height - 0.015)),
                  box((0.03, aw, arm_height), (depth / 2 - 0.015, y, seat_top + arm_height / 2))]
    leg = seat_top - 0.03
    parts += [box((0.03, 0.03, leg), (sx * (depth / 2 - 0.015), sy * (w / 2 - 0.015), leg / 2))
              for sx in (-1, 1) for sy in (-1, 1)]
    return trimesh.util.concatenate(parts)
