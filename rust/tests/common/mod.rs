//! Geometry shared by the integration tests.

use chairprep_engine::math::Vec3;
use chairprep_engine::shape::TriMeshData;

/// Appends a closed, outward-oriented axis-aligned box `[lo, hi]` to `m`.
pub fn add_box(m: &mut TriMeshData, lo: [f64; 3], hi: [f64; 3]) {
    let b = m.vertices.len() as u32;
    for i in 0..8 {
        m.vertices.push(Vec3::new(
            if i & 1 == 0 { lo[0] } else { hi[0] },
            if i & 2 == 0 { lo[1] } else { hi[1] },
            if i & 4 == 0 { lo[2] } else { hi[2] },
        ));
    }
    let quads = [
        [0, 2, 3, 1],
        [4, 5, 7, 6],
        [0, 1, 5, 4],
        [2, 6, 7, 3],
        [0, 4, 6, 2],
        [1, 3, 7, 5],
    ];
    for q in quads {
        m.faces.push([b + q[0], b + q[1], b + q[2]]);
        m.faces.push([b + q[0], b + q[2], b + q[3]]);
    }
}
