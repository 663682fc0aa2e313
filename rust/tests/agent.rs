//! Tests of the articulated human agent (`chairprep_engine::agent`).

use std::time::Instant;

use chairprep_engine::agent::{
    scale_for_object, AgentSpec, Configuration, LinkName, LinkShape, Ragdoll, JOINT_NAMES, N_JOINTS,
};
use chairprep_engine::math::Vec3;
use chairprep_engine::Pose;
use rapier3d::prelude::*;

#[test]
fn scaled_scales_lengths_linearly_and_masses_cubically() {
    let r = AgentSpec::reference();
    let s = 0.25;
    let a = r.scaled(s);
    assert_eq!(a.scale, s);
    for (l0, l1) in r.links.iter().zip(&a.links) {
        assert!((l1.mass - l0.mass * s * s * s).abs() < 1e-12);
        assert!((l1.center - l0.center * s).length() < 1e-12);
        assert!((l1.shape.radius() - l0.shape.radius() * s).abs() < 1e-12);
        if let (
            LinkShape::Capsule {
                half_length: h0, ..
            },
            LinkShape::Capsule {
                half_length: h1, ..
            },
        ) = (l0.shape, l1.shape)
        {
            assert!((h1 - h0 * s).abs() < 1e-12);
        }
    }
    for (j0, j1) in r.joints.iter().zip(&a.joints) {
        assert!((j1.anchor - j0.anchor * s).length() < 1e-12);
        assert_eq!((j1.lower, j1.upper, j1.axis), (j0.lower, j0.upper, j0.axis));
    }
    assert!((a.total_mass() - r.total_mass() * s * s * s).abs() < 1e-9);
    // Scaling twice composes.
    let b = r.scaled(0.5).scaled(0.5);
    assert!(
        (b.link(LinkName::RightThigh).center.z - r.link(LinkName::RightThigh).center.z * 0.25)
            .abs()
            < 1e-12
    );

    // scale_for_object: 0.22 + 0.4 (m − 0.6), clamped to [1/8, 0.36].
    assert!((scale_for_object(0.6) - 0.22).abs() < 1e-12);
    assert!((scale_for_object(0.8) - 0.30).abs() < 1e-12);
    assert_eq!(scale_for_object(0.0), 1.0 / 8.0);
    assert_eq!(scale_for_object(0.3625), 1.0 / 8.0); // 0.22 − 0.095 = 0.125 exactly at the edge
    assert_eq!(scale_for_object(5.0), 0.36);
    assert_eq!(scale_for_object(0.95), 0.36);
}

#[test]
fn reference_mass_matches_urdf() {
    // URDF link masses: root 18 + chest 18 + neck 2 + right_hip 7 + left_hip 7 + right_knee 3
    // + left_knee 3 + left_shoulder 3 + right_shoulder 3 = 64 kg (the 0.0001 kg dummy "base"
    // and the massless *_f1/*_f2 links excluded).
    let expected = 18.0 + 18.0 + 2.0 + 7.0 + 7.0 + 3.0 + 3.0 + 3.0 + 3.0;
    assert!((AgentSpec::reference().total_mass() - expected).abs() < 1e-12);
    assert_eq!(expected, 64.0);
}

#[test]
fn configurations_follow_the_readme() {
    use std::f64::consts::PI;
    assert_eq!(JOINT_NAMES[0], "chest_rotx");
    assert_eq!(JOINT_NAMES[16], "left_knee");
    let p = Configuration::pre_sitting();
    let nonzero: Vec<_> = (0..N_JOINTS)
        .filter(|&i| p.angles[i] != 0.0)
        .map(|i| (JOINT_NAMES[i], p.angles[i]))
        .collect();
    assert_eq!(
        nonzero,
        vec![
            ("chest_rotz", PI / 10.0),
            ("right_hip_rotz", PI / 2.0),
            ("right_knee", -PI / 4.0),
            ("left_hip_rotz", PI / 2.0),
            ("left_knee", -PI / 4.0)
        ]
    );
    let k = Configuration::key_sitting();
    assert_eq!(k.get("chest_rotz"), Some(PI / 6.0));
    assert_eq!(k.get("left_hip_rotz"), Some(5.0 * PI / 12.0));
    assert_eq!(k.get("right_knee"), Some(-PI / 2.0));
    assert_eq!(k.get("neck_rotx"), Some(0.0));
}

fn new_world() -> PhysicsWorld {
    let mut world = PhysicsWorld::new();
    // rapier's default gravity is along −y; our world is z-up.
    world.gravity = Vector::new(0.0, 0.0, -9.81);
    world.integration_parameters.dt = 1.0 / 60.0;
    world.integration_parameters.num_solver_iterations = 4;
    world.integration_parameters.contact_clustering = false;
    world.integration_parameters.max_ccd_substeps = 0;
    let ground = world.insert_body(RigidBodyBuilder::fixed());
    world.insert_collider(
        ColliderBuilder::cuboid(50.0, 50.0, 0.5)
            .translation(Vector::new(0.0, 0.0, -0.5))
            .friction(1.0)
            .restitution(0.0),
        Some(ground),
    );
    world
}

#[test]
fn built_ragdoll_reads_back_its_configuration() {
    let spec = AgentSpec::reference().scaled(0.2);
    let mut world = new_world();
    let pelvis = Pose::new(
        chairprep_engine::pose::rot_z(0.3),
        Vec3::new(0.1, -0.2, 1.0),
    );
    let q = Configuration::pre_sitting();
    let rag = Ragdoll::build(&mut world, &spec, &pelvis, &q);
    let got = rag.joint_angles(&world);
    for ((name, a), b) in JOINT_NAMES.iter().zip(got.angles).zip(q.angles) {
        assert!((a - b).abs() < 1e-4, "{name}: {a} vs {b}");
    }
    let poses = rag.link_poses(&world);
    let fk = spec.forward_kinematics(&pelvis, &q);
    for ((n, p), (_, f)) in poses.iter().zip(&fk) {
        assert!((p.translation - f.translation).length() < 1e-4, "{n:?}");
        assert!(
            (p.rotation - f.rotation)
                .abs()
                .to_cols_array()
                .iter()
                .all(|e| *e < 1e-4),
            "{n:?}"
        );
    }
    let pose = |n: LinkName| poses[n.index()].1;
    assert!((rag.pelvis_pose(&world).translation - pelvis.translation).length() < 1e-5);
    // Knee anchor: the thigh frame's knee point is the shank frame's origin.
    for (thigh, shank) in [
        (LinkName::RightThigh, LinkName::RightShank),
        (LinkName::LeftThigh, LinkName::LeftShank),
    ] {
        let knee = spec
            .joints
            .iter()
            .find(|j| j.child == shank)
            .unwrap()
            .anchor;
        let a = pose(thigh).transform_point(knee);
        assert!((a - pose(shank).translation).length() < 1e-4);
    }
    // Hips at the pelvis frame's sides, chest above: anchors coincide with child origins.
    for j in &spec.joints {
        let a = pose(j.parent).transform_point(j.anchor);
        assert!(
            (a - pose(j.child).translation).length() < 1e-4,
            "{}",
            j.name
        );
    }
    // In C_pre the thighs point forward (hip_rotz = π/2): the thigh frame's −z (its long axis,
    // pointing to the knee) is the pelvis frame's +x, here rotated by 0.3 about world z.
    let thigh_dir = pose(LinkName::RightThigh).rotation * Vec3::new(0.0, 0.0, -1.0);
    let forward = pelvis.rotation * Vec3::X;
    assert!((thigh_dir - forward).length() < 1e-4, "{thigh_dir:?}");
    // The right hip is on the body's right (−y in the pelvis frame).
    assert!(
        pose(LinkName::Pelvis)
            .inverse()
            .transform_point(pose(LinkName::RightThigh).translation)
            .y
            < 0.0
    );
}

struct DropResult {
    poses: Vec<Vec<(LinkName, Pose)>>,
    max_limit_violation: f64,
    pelvis_contacts: usize,
    pelvis_center: Vec3,
    seat_top: f64,
    pelvis_radius: f64,
}

fn drop_on_seat(s: f64) -> DropResult {
    let spec = AgentSpec::reference().scaled(s);
    let mut world = new_world();
    // The seat: a 0.6 × 0.6 m box, top at 0.45 m.
    let seat_top = 0.45;
    let seat_body = world.insert_body(RigidBodyBuilder::fixed().translation(Vector::new(
        0.0,
        0.0,
        (seat_top / 2.0) as f32,
    )));
    let seat = world.insert_collider(
        ColliderBuilder::cuboid(0.3, 0.3, (seat_top / 2.0) as f32)
            .friction(1.0)
            .restitution(0.0),
        Some(seat_body),
    );
    let pelvis_spec = spec.link(LinkName::Pelvis);
    let r = pelvis_spec.shape.radius();
    // Pelvis sphere bottom 0.3·s above the seat top, over the seat centre, facing +x.
    let z = seat_top + 0.3 * s + r - pelvis_spec.center.z;
    let pelvis = Pose::new(chairprep_engine::pose::rot_z(0.0), Vec3::new(0.0, 0.0, z));
    let rag = Ragdoll::build(&mut world, &spec, &pelvis, &Configuration::pre_sitting());
    let mut poses = Vec::new();
    let mut worst = 0.0f64;
    let mut worst_joint = "";
    for _ in 0..180 {
        world.step();
        let q = rag.joint_angles(&world);
        for (a, j) in q.angles.iter().zip(&spec.joints) {
            assert!(a.is_finite());
            let v = (j.lower - a).max(a - j.upper);
            if v > worst {
                worst = v;
                worst_joint = j.name;
            }
        }
        let p = rag.link_poses(&world);
        assert!(p
            .iter()
            .all(|(_, p)| p.translation.is_finite() && p.rotation.is_finite()));
        poses.push(p);
    }
    let c = rag.contact_counts(&world, seat);
    eprintln!(
        "worst limit violation at {worst_joint}; final joint angles {:.3?}",
        rag.joint_angles(&world).angles
    );
    for (n, p) in rag.link_poses(&world) {
        eprintln!(
            "  {n:?} centre {:.3?}",
            p.transform_point(spec.link(n).center)
        );
    }
    eprintln!(
        "seat contacts per link (count, mean height): {:?}",
        c.links
            .map(|l| (l.count, (l.mean_height * 1e3).round() / 1e3))
    );
    DropResult {
        poses,
        max_limit_violation: worst,
        pelvis_contacts: c.get(LinkName::Pelvis).count,
        pelvis_center: rag.link_center(&world, LinkName::Pelvis),
        seat_top,
        pelvis_radius: r,
    }
}

#[test]
fn dropped_on_a_seat_it_sits_within_limits_deterministically() {
    let s = 0.2;
    let t0 = Instant::now();
    let a = drop_on_seat(s);
    eprintln!(
        "one 3 s drop of the ragdoll (180 steps at 60 Hz): {:.1} ms wall",
        t0.elapsed().as_secs_f64() * 1e3
    );
    eprintln!(
        "max joint-limit violation {:.4} rad; pelvis centre {:?}; pelvis contacts {}",
        a.max_limit_violation, a.pelvis_center, a.pelvis_contacts
    );
    assert!(
        a.max_limit_violation <= 0.05,
        "joint limit violated by {}",
        a.max_limit_violation
    );
    assert!(a.pelvis_contacts > 0, "pelvis not touching the seat");
    // A sphere resting on a flat top has its centre one radius above it whatever the body's
    // tilt; allow a few millimetres of solver penetration.
    let expected = a.seat_top + a.pelvis_radius;
    assert!(
        (a.pelvis_center.z - expected).abs() < 0.005,
        "pelvis centre at {}, expected {expected}",
        a.pelvis_center.z
    );
    // Still on the seat's top face.
    assert!(a.pelvis_center.x.abs() < 0.3 && a.pelvis_center.y.abs() < 0.3);
    let b = drop_on_seat(s);
    assert_eq!(a.poses.len(), b.poses.len());
    for (pa, pb) in a.poses.iter().zip(&b.poses) {
        for ((na, xa), (nb, xb)) in pa.iter().zip(pb) {
            assert_eq!(na, nb);
            assert_eq!(
                xa.translation.to_array().map(f64::to_bits),
                xb.translation.to_array().map(f64::to_bits)
            );
            assert_eq!(
                xa.rotation.to_cols_array().map(f64::to_bits),
                xb.rotation.to_cols_array().map(f64::to_bits)
            );
        }
    }
}
