//! Tests of one dynamic compound body dropped onto a fixed object (`chairprep_engine::body`).

use std::f64::consts::PI;

use chairprep_engine::body::{
    fixed_object_from_pieces, simulate_body, BodyDropParams, BodyMass, BodySpec, Primitive,
    PrimitiveShape,
};
use chairprep_engine::math::{Mat3, Vec3};
use chairprep_engine::pose::rot_z;
use chairprep_engine::shape::box_mesh;
use chairprep_engine::sitting::FixedObject;
use chairprep_engine::{EngineError, MassProps, Pose};

/// A 0.3 × 0.3 × 0.25 m box standing on the ground, its centre at (`x`, 0), turned by `yaw`.
fn box_object(x: f64, yaw: f64) -> FixedObject {
    let pose = Pose::new(rot_z(yaw), Vec3::new(x, 0.0, 0.125));
    fixed_object_from_pieces(vec![box_mesh(Vec3::new(0.15, 0.15, 0.125))], &pose).unwrap()
}

fn ball(radius: f64, mass: f64) -> BodySpec {
    BodySpec {
        primitives: vec![Primitive {
            shape: PrimitiveShape::Ball { radius },
            pose: Pose::IDENTITY,
        }],
        mass: BodyMass::Uniform(mass),
    }
}

fn at(x: f64, y: f64, z: f64) -> Pose {
    Pose::new(Mat3::IDENTITY, Vec3::new(x, y, z))
}

fn params(duration: f64) -> BodyDropParams {
    BodyDropParams {
        duration,
        ..BodyDropParams::default()
    }
}

#[test]
fn ball_beside_the_object_rests_on_the_ground() {
    let object = box_object(0.0, 0.3);
    let r = 0.05;
    let out = simulate_body(
        Some(&object),
        &ball(r, 0.2),
        &at(0.6, 0.1, 0.4),
        &params(2.0),
    )
    .unwrap();
    let p = out.final_pose.translation;
    assert!((p.z - r).abs() < 2e-3, "ball centre at z = {}", p.z);
    assert!(
        (p.x - 0.6).abs() < 1e-3 && (p.y - 0.1).abs() < 1e-3,
        "{p:?}"
    );
    assert!(out.linear_speed() < 1e-2, "{}", out.linear_speed());
    let c = &out.contacts[0];
    assert!(c.object.is_empty(), "{:?}", c.object);
    assert!(!c.ground.is_empty());
    for pt in &c.ground {
        assert!((pt.normal - Vec3::Z).length() < 1e-3, "{:?}", pt.normal);
        assert!(pt.position.z.abs() < 3e-3, "{:?}", pt.position);
        assert!((pt.position.x - 0.6).abs() < 2e-3);
    }
    // Released at 0.4 m: after 0.1 s of free fall the centre is 0.049 m lower (f32 physics,
    // symplectic Euler at 60 Hz: within a few mm).
    let k = out
        .times
        .iter()
        .position(|&t| (t - 0.1).abs() < 1e-9)
        .unwrap();
    let fallen = 0.4 - out.poses[k].translation.z;
    assert!((fallen - 0.5 * 9.81 * 0.01).abs() < 5e-3, "fell {fallen}");
}

#[test]
fn ball_above_the_object_rests_on_its_top() {
    // The box is placed off the origin and turned: the object pose must be honoured.
    let object = box_object(0.4, PI / 5.0);
    let r = 0.04;
    let out = simulate_body(
        Some(&object),
        &ball(r, 0.2),
        &at(0.42, -0.03, 0.4),
        &params(2.0),
    )
    .unwrap();
    let p = out.final_pose.translation;
    assert!(
        (p.z - (0.25 + r)).abs() < 2e-3,
        "ball centre at z = {}",
        p.z
    );
    assert!(
        (p.x - 0.42).abs() < 1e-3 && (p.y + 0.03).abs() < 1e-3,
        "{p:?}"
    );
    let c = &out.contacts[0];
    assert!(c.ground.is_empty());
    assert!(!c.object.is_empty());
    for pt in &c.object {
        assert!((pt.normal - Vec3::Z).length() < 1e-3, "{:?}", pt.normal);
        assert!((pt.position.z - 0.25).abs() < 3e-3, "{:?}", pt.position);
    }
}

#[test]
fn ball_over_the_edge_falls_off() {
    // Released with its centre 2 cm beyond the top's edge (box at the origin, edge at x = 0.15):
    // it touches nothing on the way and lands on the ground.
    let object = box_object(0.0, 0.0);
    let r = 0.03;
    let out = simulate_body(
        Some(&object),
        &ball(r, 0.1),
        &at(0.15 + r + 0.02, 0.0, 0.5),
        &params(1.5),
    )
    .unwrap();
    assert!((out.final_pose.translation.z - r).abs() < 2e-3);
    assert!(out.contacts[0].object.is_empty());
}

/// A capsule along body x (local z turned onto x), released 0.1 mm above a support whose top
/// is at `top`, turned by `yaw`; it must stay where it was put.
fn lying_capsule_stays(object: Option<&FixedObject>, xy: (f64, f64), top: f64, yaw: f64) {
    let (h, r) = (0.1, 0.03);
    let body = BodySpec {
        primitives: vec![Primitive {
            shape: PrimitiveShape::Capsule {
                half_length: h,
                radius: r,
            },
            pose: Pose::new(
                chairprep_engine::pose::rot_y(PI / 2.0),
                Vec3::new(0.02, 0.0, 0.0),
            ),
        }],
        mass: BodyMass::Uniform(0.3),
    };
    let start = Pose::new(rot_z(yaw), Vec3::new(xy.0, xy.1, top + r + 1e-4));
    let out = simulate_body(object, &body, &start, &params(2.0)).unwrap();
    let moved = (out.final_pose.translation - start.translation).length();
    assert!(moved < 2e-3, "moved {moved}");
    let rel = out.final_pose.rotation * start.rotation.transpose();
    let angle = ((rel.col(0).x + rel.col(1).y + rel.col(2).z - 1.0) / 2.0)
        .clamp(-1.0, 1.0)
        .acos();
    assert!(angle < 1e-2, "turned {angle}");
    assert!(out.linear_speed() < 1e-2 && out.angular_speed() < 1e-1);
    // A lying capsule touches along its length: at least two points.
    let c = &out.contacts[0];
    let (on, off) = if object.is_some() {
        (&c.object, &c.ground)
    } else {
        (&c.ground, &c.object)
    };
    assert!(on.len() >= 2, "{on:?}");
    assert!(off.is_empty(), "{off:?}");
    for pt in on {
        assert!(pt.distance.abs() < 1e-3, "{pt:?}");
        assert!((pt.position.z - top).abs() < 3e-3, "{pt:?}");
        assert!((pt.normal - Vec3::Z).length() < 1e-3, "{pt:?}");
    }
}

#[test]
fn capsule_lying_on_the_ground_stays() {
    lying_capsule_stays(None, (-0.5, 0.2), 0.0, 0.7);
}

#[test]
fn capsule_lying_on_the_object_stays() {
    let object = box_object(0.1, 0.4);
    lying_capsule_stays(Some(&object), (0.08, 0.02), 0.25, -0.3);
}

#[test]
fn contacts_are_read_at_the_end_after_a_short_drop() {
    // A standing capsule released 1 cm above the box top: the contacts reported are those of
    // its resting pose (with rapier's contact recycling on, the manifold of a pair that moved
    // less than 5 cm keeps its release-time points: here, none within 5 mm).
    let object = box_object(0.0, 0.0);
    let body = BodySpec {
        primitives: vec![Primitive {
            shape: PrimitiveShape::Capsule {
                half_length: 0.03,
                radius: 0.05,
            },
            pose: at(0.0, 0.0, 0.08),
        }],
        mass: BodyMass::Uniform(0.3),
    };
    let out = simulate_body(Some(&object), &body, &at(0.02, 0.0, 0.26), &params(1.0)).unwrap();
    assert!((out.final_pose.translation.z - 0.25).abs() < 1e-3);
    let c = &out.contacts[0].object;
    assert!(!c.is_empty());
    for pt in c {
        assert!(pt.distance.abs() < 1e-3, "{pt:?}");
        assert!(
            (pt.position - Vec3::new(0.02, 0.0, 0.25)).length() < 2e-3,
            "{pt:?}"
        );
    }
}

#[test]
fn mass_properties_follow_the_primitives() {
    // A capsule at uniform density against the closed-form volume.
    let (h, r, m) = (0.08, 0.03, 0.5);
    let capsule = BodySpec {
        primitives: vec![Primitive {
            shape: PrimitiveShape::Capsule {
                half_length: h,
                radius: r,
            },
            pose: Pose::IDENTITY,
        }],
        mass: BodyMass::Uniform(m),
    };
    let mp = capsule.mass_properties().unwrap();
    let rho = m / (PI * r * r * 2.0 * h + 4.0 / 3.0 * PI * r.powi(3));
    let parry = rapier3d::parry::mass_properties::MassProperties::from_capsule(
        rho as f32,
        rapier3d::math::Vector::new(0.0, 0.0, -h as f32),
        rapier3d::math::Vector::new(0.0, 0.0, h as f32),
        r as f32,
    );
    assert!((parry.mass() as f64 - m).abs() < 1e-5 * m);
    let pi = parry.principal_inertia();
    let mut ours = [
        mp.inertia.col(0).x,
        mp.inertia.col(1).y,
        mp.inertia.col(2).z,
    ];
    let mut theirs = [pi.x as f64, pi.y as f64, pi.z as f64];
    ours.sort_by(f64::total_cmp);
    theirs.sort_by(f64::total_cmp);
    for (a, b) in ours.iter().zip(&theirs) {
        assert!((a - b).abs() < 1e-4 * b, "{ours:?} vs {theirs:?}");
    }

    // Two equal balls 0.2 m apart along x: centre of mass midway, I_yy gains 2 m_i d².
    let (rb, d) = (0.05, 0.1);
    let two = BodySpec {
        primitives: [-d, d]
            .iter()
            .map(|&x| Primitive {
                shape: PrimitiveShape::Ball { radius: rb },
                pose: at(x, 0.0, 0.3),
            })
            .collect(),
        mass: BodyMass::Uniform(1.0),
    };
    let mp = two.mass_properties().unwrap();
    assert!((mp.center_of_mass - Vec3::new(0.0, 0.0, 0.3)).length() < 1e-12);
    let own = 0.4 * 1.0 * rb * rb;
    assert!((mp.inertia.col(0).x - own).abs() < 1e-12);
    assert!((mp.inertia.col(1).y - (own + 1.0 * d * d)).abs() < 1e-12);
    assert!(mp.inertia.col(0).y.abs() < 1e-12);

    // A cuboid: I_xx = m (b² + c²) / 12 with full edges.
    let cub = BodySpec {
        primitives: vec![Primitive {
            shape: PrimitiveShape::Cuboid {
                half_extents: Vec3::new(0.1, 0.05, 0.02),
            },
            pose: Pose::IDENTITY,
        }],
        mass: BodyMass::Uniform(2.0),
    };
    let mp = cub.mass_properties().unwrap();
    assert!((mp.inertia.col(0).x - 2.0 * (0.01 + 0.0016) / 12.0).abs() < 1e-12);

    // Given mass properties are used as they are.
    let given = MassProps {
        mass: 0.7,
        center_of_mass: Vec3::new(0.0, 0.0, 0.01),
        inertia: Mat3::from_diagonal(Vec3::new(1e-3, 1e-3, 1.5e-3)),
    };
    let b = BodySpec {
        mass: BodyMass::Given(given),
        ..cub
    };
    assert_eq!(b.mass_properties().unwrap(), given);
}

#[test]
fn compound_on_the_object_is_deterministic() {
    // A small dumbbell-and-plate body tumbling onto the box corner: same inputs, same bits.
    let body = BodySpec {
        primitives: vec![
            Primitive {
                shape: PrimitiveShape::Cuboid {
                    half_extents: Vec3::new(0.05, 0.03, 0.01),
                },
                pose: Pose::IDENTITY,
            },
            Primitive {
                shape: PrimitiveShape::Ball { radius: 0.025 },
                pose: at(0.06, 0.0, 0.02),
            },
            Primitive {
                shape: PrimitiveShape::Capsule {
                    half_length: 0.03,
                    radius: 0.01,
                },
                pose: Pose::new(
                    chairprep_engine::pose::rot_x(1.0),
                    Vec3::new(-0.05, 0.0, 0.0),
                ),
            },
        ],
        mass: BodyMass::Uniform(0.3),
    };
    let object = box_object(0.0, 0.2);
    let start = Pose::new(
        chairprep_engine::pose::rzyx(0.3, 0.4, -0.2),
        Vec3::new(0.13, 0.1, 0.35),
    );
    let p = BodyDropParams {
        sample_every: 3,
        ..params(1.5)
    };
    let a = simulate_body(Some(&object), &body, &start, &p).unwrap();
    let b = simulate_body(Some(&object), &body, &start, &p).unwrap();
    assert_eq!(a, b);
    assert_eq!(a.steps, 90);
    // 0, every 3 steps through 90: 31 samples, the last at the end.
    assert_eq!(a.times.len(), 31);
    assert_eq!(a.poses.len(), 31);
    assert!((a.times[30] - 1.5).abs() < 1e-12);
    assert_eq!(a.poses[30], a.final_pose);
    assert!((a.poses[0].translation - start.translation).length() < 1e-6);
    assert_eq!(a.contacts.len(), 3);
    // It left its release point.
    assert!((a.final_pose.translation - start.translation).length() > 0.05);
}

#[test]
fn bad_inputs_are_rejected() {
    let object = box_object(0.0, 0.0);
    let good = ball(0.05, 0.2);
    let start = at(0.0, 0.0, 0.5);
    let p = params(0.5);
    let bad_param = |r: chairprep_engine::Result<_>| {
        assert!(
            matches!(r, Err(EngineError::InvalidParameter(_))),
            "{:?}",
            r.map(|_: chairprep_engine::body::BodyOutcome| ())
        )
    };
    bad_param(simulate_body(Some(&object), &ball(-0.05, 0.2), &start, &p));
    bad_param(simulate_body(
        Some(&object),
        &ball(f64::NAN, 0.2),
        &start,
        &p,
    ));
    bad_param(simulate_body(Some(&object), &ball(0.05, 0.0), &start, &p));
    bad_param(simulate_body(
        Some(&object),
        &ball(0.05, f64::INFINITY),
        &start,
        &p,
    ));
    let empty = BodySpec {
        primitives: vec![],
        mass: BodyMass::Uniform(1.0),
    };
    bad_param(simulate_body(Some(&object), &empty, &start, &p));
    let zero_box = BodySpec {
        primitives: vec![Primitive {
            shape: PrimitiveShape::Cuboid {
                half_extents: Vec3::new(0.1, 0.0, 0.1),
            },
            pose: Pose::IDENTITY,
        }],
        mass: BodyMass::Uniform(1.0),
    };
    bad_param(simulate_body(None, &zero_box, &start, &p));
    let skew = BodySpec {
        primitives: vec![Primitive {
            shape: PrimitiveShape::Ball { radius: 0.05 },
            pose: Pose::new(Mat3::from_diagonal(Vec3::new(2.0, 1.0, 1.0)), Vec3::ZERO),
        }],
        mass: BodyMass::Uniform(1.0),
    };
    bad_param(simulate_body(None, &skew, &start, &p));
    let mirrored = Pose::new(Mat3::from_diagonal(Vec3::new(1.0, 1.0, -1.0)), Vec3::ZERO);
    bad_param(simulate_body(None, &good, &Pose { ..mirrored }, &p));
    bad_param(simulate_body(None, &good, &at(0.0, f64::NAN, 0.5), &p));
    let not_inertia = BodySpec {
        mass: BodyMass::Given(MassProps {
            mass: 1.0,
            center_of_mass: Vec3::ZERO,
            inertia: Mat3::from_diagonal(Vec3::new(1.0, 1.0, -1.0)),
        }),
        ..good.clone()
    };
    bad_param(simulate_body(None, &not_inertia, &start, &p));
    for bad in [
        BodyDropParams { dt: 0.0, ..p },
        BodyDropParams { dt: f64::NAN, ..p },
        BodyDropParams { substeps: 0, ..p },
        BodyDropParams {
            duration: -1.0,
            ..p
        },
        BodyDropParams {
            duration: f64::INFINITY,
            ..p
        },
        BodyDropParams {
            sample_every: 0,
            ..p
        },
        BodyDropParams {
            friction: -0.1,
            ..p
        },
        BodyDropParams {
            restitution: 1.5,
            ..p
        },
        BodyDropParams {
            angular_damping: f64::NAN,
            ..p
        },
        BodyDropParams {
            contact_distance: 0.5,
            ..p
        },
    ] {
        bad_param(simulate_body(Some(&object), &good, &start, &bad));
    }
    // Objects: no piece, a flat piece, a non-finite pose.
    assert!(fixed_object_from_pieces(vec![], &Pose::IDENTITY).is_err());
    let mut flat = box_mesh(Vec3::new(0.1, 0.1, 0.1));
    for v in &mut flat.vertices {
        v.z = 0.0;
    }
    assert!(fixed_object_from_pieces(vec![flat], &Pose::IDENTITY).is_err());
    assert!(
        fixed_object_from_pieces(vec![box_mesh(Vec3::splat(0.1))], &at(f64::NAN, 0.0, 0.0))
            .is_err()
    );
}
