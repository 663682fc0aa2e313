//! The articulated human agent used to imagine sitting: a ragdoll of spheres and capsules joined
//! by revolute joints with limits, damping and dry friction, simulated as one rapier multibody
//! (reduced coordinates).
//!
//! # Reference and frame conversion
//! The proportions, masses, inertias, joint anchors, axes, limits, damping and friction are the
//! authors' `humanoid_reference.urdf` (unit scale), written out in [`AgentSpec::reference`]
//! with the URDF numbers verbatim, in the URDF's own coordinates, and converted once by
//! [`urdf_to_world`]. The URDF's link frames are y-up (x forward, z to the body's right); the
//! authors load the robot rotated by +90° about x so that its y axis points up. We apply that
//! same rotation `C = R_x(+90°)`, `(x, y, z)_urdf ↦ (x, −z, y)`, to every anchor, axis, offset and
//! collider direction, so in our (z-up) link frames x points forward, y to the body's left and z
//! up. Every link frame is the URDF frame rotated by the same constant `C`, so a joint angle has
//! the same value and sign as in the URDF / PyBullet (e.g. a knee at −π/4 bends the shank
//! backwards, hip_rotz = π/2 lifts the thigh forwards to horizontal).
//!
//! Link frames: each link's body frame has its origin at the joint that attaches it to its
//! parent (the pelvis frame origin is the URDF `root` origin, level with the hip joints); the
//! collider (and centre of mass) is offset by [`LinkSpec::center`]. At the zero configuration
//! all link frames are parallel to the pelvis frame.
//!
//! # Joints
//! Each URDF revolute joint is one single-DoF multibody revolute joint; a multi-axis joint
//! (chest 3, neck 2, shoulders 3, hips 2) is a chain of revolutes through intermediate bodies of
//! tiny mass at the joint anchor, in the URDF's order (so the rotation composes as
//! `R(a1, q1)·R(a2, q2)·R(a3, q3)`, exactly the URDF's `*_f1`, `*_f2` links). Rapier's multibody
//! panics on joints with exactly two free angular DoFs, and its spherical-joint limits act on
//! accumulated per-axis coordinates, so the revolute chain is both the URDF's own structure and
//! the robust choice. Self-contacts are off for the whole multibody.
//!
//! # Scaling
//! [`AgentSpec::scaled`] scales lengths by `s`, masses by `s³`, inertias by `s⁵`, and, to keep
//! the motion dynamically similar under unchanged gravity (Froude scaling: time ∝ √s), viscous
//! joint damping by `s^4.5` and dry joint friction (a torque, ∝ m·g·L) by `s⁴`.
//!
//! The reference human measures [`REFERENCE_HEIGHT`] ≈ 6.26 units standing (shank bottoms to
//! head top; feet and forearms are trimmed), so the scale range of [`scale_for_object`],
//! `[1/8, 0.36]`, gives agents 0.78 m to 2.25 m tall. (The authors' comments say 1.3 m and
//! 2.5 m; they presumably counted the trimmed feet and a different head reference.)

use rapier3d::prelude::*;

use crate::math::{from_sim, pose_from_sim, pose_to_sim, to_sim, Mat3, Vec3};
use crate::pose::Pose;

/// Number of revolute joints (degrees of freedom besides the free pelvis).
pub const N_JOINTS: usize = 17;
/// Number of links with a collider.
pub const N_LINKS: usize = 9;

/// Standing height of the unit-scale agent, from the shank bottoms to the head top (stretched
/// legs, zero configuration): 1.686 + 0.8 + 0.62 + 0.2 (legs below the hip joint) +
/// 0.944604 + 0.895576 + 0.7 + 0.41 (torso and head above it).
pub const REFERENCE_HEIGHT: f64 = 1.686184 + 0.8 + 0.62 + 0.2 + 0.944604 + 0.895576 + 0.7 + 0.41;

/// Names of the joints in the order of [`Configuration::angles`] (PyBullet's depth-first order of
/// the URDF, without the fixed root joint).
pub const JOINT_NAMES: [&str; N_JOINTS] = [
    "chest_rotx",
    "chest_roty",
    "chest_rotz",
    "neck_rotx",
    "neck_rotz",
    "left_shoulder_rotz",
    "left_shoulder_roty",
    "left_shoulder_rotx",
    "right_shoulder_rotz",
    "right_shoulder_roty",
    "right_shoulder_rotx",
    "right_hip_rotx",
    "right_hip_rotz",
    "right_knee",
    "left_hip_rotx",
    "left_hip_rotz",
    "left_knee",
];

/// Converts a vector from the URDF's y-up link coordinates to ours (z-up): `R_x(+90°)`.
pub fn urdf_to_world(v: [f64; 3]) -> Vec3 {
    Vec3::new(v[0], -v[2], v[1])
}

/// The links that carry a collider.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum LinkName {
    /// The URDF `root` link: pelvis sphere, the multibody's free root.
    Pelvis,
    /// Chest sphere.
    Chest,
    /// The URDF `neck` link: head sphere.
    Head,
    /// The URDF `left_shoulder` link: upper-arm capsule.
    LeftUpperArm,
    /// The URDF `right_shoulder` link.
    RightUpperArm,
    /// The URDF `right_hip` link: thigh capsule.
    RightThigh,
    /// The URDF `right_knee` link: shank capsule.
    RightShank,
    /// The URDF `left_hip` link.
    LeftThigh,
    /// The URDF `left_knee` link.
    LeftShank,
}

impl LinkName {
    /// All links, in URDF order (the order of [`AgentSpec::links`]).
    pub const ALL: [LinkName; N_LINKS] = [
        LinkName::Pelvis,
        LinkName::Chest,
        LinkName::Head,
        LinkName::LeftUpperArm,
        LinkName::RightUpperArm,
        LinkName::RightThigh,
        LinkName::RightShank,
        LinkName::LeftThigh,
        LinkName::LeftShank,
    ];

    /// Index of the link in [`LinkName::ALL`] and [`AgentSpec::links`].
    pub fn index(self) -> usize {
        self as usize
    }
}

/// Collision geometry of a link, centred at [`LinkSpec::center`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum LinkShape {
    /// A sphere.
    Ball {
        /// Radius, metres.
        radius: f64,
    },
    /// A capsule along the link frame's z axis (the limb's long axis).
    Capsule {
        /// Half the distance between the two cap centres, metres.
        half_length: f64,
        /// Radius, metres.
        radius: f64,
    },
}

impl LinkShape {
    /// The shape's radius.
    pub fn radius(&self) -> f64 {
        match *self {
            LinkShape::Ball { radius } | LinkShape::Capsule { radius, .. } => radius,
        }
    }
}

/// One link of the agent.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LinkSpec {
    /// Which link.
    pub name: LinkName,
    /// Collider shape.
    pub shape: LinkShape,
    /// Centre of the collider and of mass in the link frame, metres.
    pub center: Vec3,
    /// Mass, kg.
    pub mass: f64,
    /// Principal moments of inertia about the centre of mass, kg·m².
    pub inertia: Vec3,
    /// Coulomb friction coefficient of the collider.
    pub friction: f64,
}

/// One revolute degree of freedom.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct JointSpec {
    /// URDF joint name.
    pub name: &'static str,
    /// The link the chain starts from.
    pub parent: LinkName,
    /// The link the chain ends at. Consecutive joints with the same child form one chain,
    /// joined by intermediate bodies, in order.
    pub child: LinkName,
    /// The chain's anchor in the parent link frame, metres.
    pub anchor: Vec3,
    /// Rotation axis (unit), in the frame of the chain's previous body (at the zero
    /// configuration all these frames are parallel to the parent link frame).
    pub axis: Vec3,
    /// Lower limit, radians.
    pub lower: f64,
    /// Upper limit, radians.
    pub upper: f64,
    /// Viscous damping, N·m·s/rad.
    pub damping: f64,
    /// Dry friction torque, N·m.
    pub friction: f64,
}

/// The agent's description: links and joints, SI units, at some global scale.
#[derive(Clone, Debug, PartialEq)]
pub struct AgentSpec {
    /// Links, in [`LinkName::ALL`] order.
    pub links: Vec<LinkSpec>,
    /// Joints, in [`JOINT_NAMES`] order.
    pub joints: Vec<JointSpec>,
    /// Global scale of this spec relative to the URDF (1 for [`AgentSpec::reference`]).
    pub scale: f64,
    /// Stiffness of the position motors that hold the chest's sideways lean and twist
    /// (chest_rotx, chest_roty) at their initial angles, as a multiple of the angular
    /// acceleration gravity gives the chest about its joint (dimensionless, scale-free). The
    /// authors hold chest_rotx with a weak motor; without a hold the torso slumps sideways onto a
    /// joint limit and no drop on a chair passes the link score (measured: L 1.6–3.0 on a
    /// child-size chair). Forward–backward flexion (chest_rotz) stays free, so the back still
    /// reclines onto a backrest. 3.0 is the smallest of 0.3, 1, 3 at which chair drops sit.
    pub chest_hold: f64,
}

/// The agent's global scale for an object whose middle OBB extent is `middle_extent` metres:
/// `clamp(0.22 + 0.4·(m − 0.60), 1/8, 0.36)` (the authors' rule). The agent is then
/// `REFERENCE_HEIGHT · s` = 0.78 m to 2.25 m tall.
pub fn scale_for_object(middle_extent: f64) -> f64 {
    (0.22 + 0.4 * (middle_extent - 0.60)).clamp(1.0 / 8.0, 0.36)
}

impl AgentSpec {
    /// The URDF agent at unit scale.
    // The URDF's numbers verbatim: its shoulder limit is 3.14, not π.
    #[allow(clippy::approx_constant)]
    pub fn reference() -> AgentSpec {
        use LinkName::*;
        let u = urdf_to_world;
        let ball = |r: f64| LinkShape::Ball { radius: r };
        // URDF capsule `length` is the cylinder length between the cap centres.
        let capsule = |len: f64, r: f64| LinkShape::Capsule {
            half_length: len / 2.0,
            radius: r,
        };
        let link = |name, shape, c: [f64; 3], mass, i: f64, friction| LinkSpec {
            name,
            shape,
            center: u(c),
            mass,
            inertia: Vec3::splat(i),
            friction,
        };
        let links = vec![
            link(Pelvis, ball(0.36), [0.0, 0.28, 0.0], 18.0, 0.3, 1.0),
            link(Chest, ball(0.44), [0.0, 0.48, 0.0], 18.0, 0.3, 0.3),
            link(Head, ball(0.41), [0.0, 0.70, 0.0], 2.0, 0.1, 0.3),
            link(
                LeftUpperArm,
                capsule(0.72, 0.18),
                [0.0, -0.56, 0.0],
                3.0,
                0.2,
                1.0,
            ),
            link(
                RightUpperArm,
                capsule(0.72, 0.18),
                [0.0, -0.56, 0.0],
                3.0,
                0.2,
                1.0,
            ),
            link(
                RightThigh,
                capsule(1.2, 0.22),
                [0.0, -0.84, 0.0],
                7.0,
                0.16,
                1.0,
            ),
            link(
                RightShank,
                capsule(1.24, 0.2),
                [0.0, -0.8, 0.0],
                3.0,
                0.1,
                1.0,
            ),
            link(
                LeftThigh,
                capsule(1.2, 0.22),
                [0.0, -0.84, 0.0],
                7.0,
                0.16,
                1.0,
            ),
            link(
                LeftShank,
                capsule(1.24, 0.2),
                [0.0, -0.8, 0.0],
                3.0,
                0.1,
                1.0,
            ),
        ];
        const X: [f64; 3] = [1.0, 0.0, 0.0];
        const Y: [f64; 3] = [0.0, 1.0, 0.0];
        const Z: [f64; 3] = [0.0, 0.0, 1.0];
        #[allow(clippy::too_many_arguments)]
        let joint = |name,
                     parent,
                     child,
                     anchor: [f64; 3],
                     axis: [f64; 3],
                     lower,
                     upper,
                     damping,
                     friction| JointSpec {
            name,
            parent,
            child,
            anchor: u(anchor),
            axis: u(axis),
            lower,
            upper,
            damping,
            friction,
        };
        let chest = [0.0, 0.944604, 0.0];
        let neck = [0.0, 0.895576, 0.0];
        let l_sh = [-0.0962, 0.974, -0.73244];
        let r_sh = [-0.0962, 0.974, 0.73244];
        let r_hip = [0.0, 0.0, 0.339548];
        let l_hip = [0.0, 0.0, -0.339548];
        let knee = [0.0, -1.686184, 0.0];
        // One row per URDF joint, verbatim: a table reads better than rustfmt's one field per line.
        #[rustfmt::skip]
        let joints = vec![
            joint("chest_rotx", Pelvis, Chest, chest, X, -0.785, 0.785, 5.0, 1.0),
            joint("chest_roty", Pelvis, Chest, chest, Y, -0.523, 0.523, 5.0, 1.0),
            joint("chest_rotz", Pelvis, Chest, chest, Z, -0.785, 0.785, 5.0, 1.0),
            joint("neck_rotx", Chest, Head, neck, X, -0.785, 0.785, 3.0, 1.0),
            joint("neck_rotz", Chest, Head, neck, Z, -0.523, 0.523, 3.0, 1.0),
            joint("left_shoulder_rotz", Chest, LeftUpperArm, l_sh, Z, -0.785, 3.14, 2.0, 0.5),
            joint("left_shoulder_roty", Chest, LeftUpperArm, l_sh, Y, -0.785, 0.785, 2.0, 0.5),
            joint("left_shoulder_rotx", Chest, LeftUpperArm, l_sh, X, -1.57, 0.0, 2.0, 0.5),
            joint("right_shoulder_rotz", Chest, RightUpperArm, r_sh, Z, -0.785, 3.14, 2.0, 0.5),
            joint("right_shoulder_roty", Chest, RightUpperArm, r_sh, Y, -0.785, 0.785, 2.0, 0.5),
            joint("right_shoulder_rotx", Chest, RightUpperArm, r_sh, X, 0.0, 1.57, 2.0, 0.5),
            joint("right_hip_rotx", Pelvis, RightThigh, r_hip, X, -0.523, 0.785, 5.0, 0.5),
            joint("right_hip_rotz", Pelvis, RightThigh, r_hip, Z, -1.0, 2.09, 8.0, 0.5),
            joint("right_knee", RightThigh, RightShank, knee, Z, -2.09, 0.0, 3.0, 1.0),
            joint("left_hip_rotx", Pelvis, LeftThigh, l_hip, X, -0.785, 0.523, 5.0, 0.5),
            joint("left_hip_rotz", Pelvis, LeftThigh, l_hip, Z, -1.0, 2.09, 8.0, 0.5),
            joint("left_knee", LeftThigh, LeftShank, knee, Z, -2.09, 0.0, 3.0, 1.0),
        ];
        AgentSpec {
            links,
            joints,
            scale: 1.0,
            chest_hold: 3.0,
        }
    }

    /// This spec scaled by `s`: lengths × s, masses × s³, inertias × s⁵, damping × s^4.5, joint
    /// friction × s⁴ (see the module documentation).
    pub fn scaled(&self, s: f64) -> AgentSpec {
        let links = self
            .links
            .iter()
            .map(|l| LinkSpec {
                shape: match l.shape {
                    LinkShape::Ball { radius } => LinkShape::Ball { radius: radius * s },
                    LinkShape::Capsule {
                        half_length,
                        radius,
                    } => LinkShape::Capsule {
                        half_length: half_length * s,
                        radius: radius * s,
                    },
                },
                center: l.center * s,
                mass: l.mass * s.powi(3),
                inertia: l.inertia * s.powi(5),
                ..*l
            })
            .collect();
        let joints = self
            .joints
            .iter()
            .map(|j| JointSpec {
                anchor: j.anchor * s,
                damping: j.damping * s.powf(4.5),
                friction: j.friction * s.powi(4),
                ..*j
            })
            .collect();
        AgentSpec {
            links,
            joints,
            scale: self.scale * s,
            chest_hold: self.chest_hold,
        }
    }

    /// Total mass of the links, kg.
    pub fn total_mass(&self) -> f64 {
        self.links.iter().map(|l| l.mass).sum()
    }

    /// The link's spec.
    pub fn link(&self, name: LinkName) -> &LinkSpec {
        &self.links[name.index()]
    }

    /// Index in [`JOINT_NAMES`] of the named joint.
    pub fn joint_index(name: &str) -> Option<usize> {
        JOINT_NAMES.iter().position(|n| *n == name)
    }

    /// Forward kinematics: every link's pose in the world for the pelvis pose `pelvis` and the
    /// joint angles `q`.
    pub fn forward_kinematics(&self, pelvis: &Pose, q: &Configuration) -> Vec<(LinkName, Pose)> {
        let mut poses: Vec<Option<Pose>> = vec![None; N_LINKS];
        poses[LinkName::Pelvis.index()] = Some(*pelvis);
        // Joints are listed parents-first, chains contiguous.
        let mut k = 0;
        while k < self.joints.len() {
            let j0 = &self.joints[k];
            let parent = poses[j0.parent.index()].expect("parent placed before child");
            let mut rot = Mat3::IDENTITY;
            while k < self.joints.len() && self.joints[k].child == j0.child {
                rot *= Mat3::from_axis_angle(self.joints[k].axis, q.angles[k]);
                k += 1;
            }
            poses[j0.child.index()] = Some(parent.compose(&Pose::new(rot, j0.anchor)));
        }
        LinkName::ALL
            .iter()
            .map(|&n| (n, poses[n.index()].unwrap()))
            .collect()
    }
}

/// Joint angles, radians, in [`JOINT_NAMES`] order (PyBullet's order: chest_rotx/roty/rotz,
/// neck_rotx/rotz, left_shoulder z/y/x, right_shoulder z/y/x, right_hip_rotx, right_hip_rotz,
/// right_knee, left_hip_rotx, left_hip_rotz, left_knee).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Configuration {
    /// The angles.
    pub angles: [f64; N_JOINTS],
}

impl Configuration {
    /// All joints at zero: standing upright, arms down.
    pub const ZERO: Configuration = Configuration {
        angles: [0.0; N_JOINTS],
    };

    /// The angle of the named joint.
    pub fn get(&self, name: &str) -> Option<f64> {
        AgentSpec::joint_index(name).map(|i| self.angles[i])
    }

    /// Sets the angle of the named joint; returns false if there is no such joint.
    pub fn set(&mut self, name: &str, angle: f64) -> bool {
        match AgentSpec::joint_index(name) {
            Some(i) => {
                self.angles[i] = angle;
                true
            }
            None => false,
        }
    }

    /// The authors' pre-sitting configuration C_pre: chest_rotz = π/10, both hip_rotz = π/2,
    /// both knees = −π/4, all else 0.
    pub fn pre_sitting() -> Configuration {
        use std::f64::consts::PI;
        let mut c = Configuration::ZERO;
        c.set("chest_rotz", PI / 10.0);
        c.set("right_hip_rotz", PI / 2.0);
        c.set("left_hip_rotz", PI / 2.0);
        c.set("right_knee", -PI / 4.0);
        c.set("left_knee", -PI / 4.0);
        c
    }

    /// The authors' key sitting configuration C_key: chest_rotz = π/6, both hip_rotz = 5π/12,
    /// both knees = −π/2, all else 0.
    pub fn key_sitting() -> Configuration {
        use std::f64::consts::PI;
        let mut c = Configuration::ZERO;
        c.set("chest_rotz", PI / 6.0);
        c.set("right_hip_rotz", 5.0 * PI / 12.0);
        c.set("left_hip_rotz", 5.0 * PI / 12.0);
        c.set("right_knee", -PI / 2.0);
        c.set("left_knee", -PI / 2.0);
        c
    }
}

/// Contacts of one link with a given collider.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct LinkContact {
    /// Number of contact points with `dist <= CONTACT_EPS`.
    pub count: usize,
    /// Mean world height (z) of those points, metres (0 when `count == 0`).
    pub mean_height: f64,
}

/// Contacts of every link with a given collider, indexed by [`LinkName::index`].
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct LinkContacts {
    /// Per link, in [`LinkName::ALL`] order.
    pub links: [LinkContact; N_LINKS],
}

impl LinkContacts {
    /// The contacts of one link.
    pub fn get(&self, name: LinkName) -> LinkContact {
        self.links[name.index()]
    }

    /// Total number of contact points over all links.
    pub fn total(&self) -> usize {
        self.links.iter().map(|l| l.count).sum()
    }
}

/// A contact point counts as active when its signed distance is at most this, metres
/// (speculative contacts, within the prediction distance, have `dist > 0`).
pub const CONTACT_EPS: f32 = 1e-3;

/// Mass of each intermediate body of a multi-axis joint, as a fraction of the chain's child link.
const INTERMEDIATE_MASS_FRACTION: f64 = 1e-3;

/// The agent in a physics world: one multibody with a free pelvis root.
#[derive(Clone, Debug)]
pub struct Ragdoll {
    spec: AgentSpec,
    /// Per link (in [`LinkName::ALL`] order): body and collider.
    link_bodies: Vec<(RigidBodyHandle, ColliderHandle)>,
    /// Per joint: the body whose parent joint is this DoF.
    joint_bodies: Vec<RigidBodyHandle>,
}

impl Ragdoll {
    /// Builds the agent described by `spec` into `world`, its pelvis frame at `pelvis` and its
    /// joints at `q` (clamped into their limits), at rest. It does not touch the world's
    /// gravity or integration parameters: rapier's default gravity points along −y, so a z-up
    /// caller sets `world.gravity = (0, 0, −9.81)` itself.
    pub fn build(
        world: &mut PhysicsWorld,
        spec: &AgentSpec,
        pelvis: &Pose,
        q: &Configuration,
    ) -> Ragdoll {
        let mut q = *q;
        for (a, j) in q.angles.iter_mut().zip(&spec.joints) {
            *a = a.clamp(j.lower, j.upper);
        }
        let poses = spec.forward_kinematics(pelvis, &q);
        let mut link_bodies = Vec::with_capacity(N_LINKS);
        for (l, (_, pose)) in spec.links.iter().zip(&poses) {
            let body = world.insert_body(
                RigidBodyBuilder::dynamic()
                    .pose(pose_to_sim(pose))
                    .can_sleep(false),
            );
            let shape = match l.shape {
                LinkShape::Ball { radius } => ColliderBuilder::ball(radius as f32),
                LinkShape::Capsule {
                    half_length,
                    radius,
                } => ColliderBuilder::capsule_z(half_length as f32, radius as f32),
            };
            let collider = world.insert_collider(
                shape
                    .translation(to_sim(l.center))
                    .mass_properties(MassProperties::new(
                        Vector::ZERO,
                        l.mass as f32,
                        to_sim(l.inertia),
                    ))
                    .friction(l.friction as f32)
                    .restitution(0.0),
                Some(body),
            );
            link_bodies.push((body, collider));
        }

        let mut joint_bodies = Vec::with_capacity(N_JOINTS);
        let mut k = 0;
        while k < spec.joints.len() {
            let j0 = spec.joints[k];
            let end = (k..spec.joints.len())
                .find(|&i| spec.joints[i].child != j0.child)
                .unwrap_or(spec.joints.len());
            let child = spec.link(j0.child);
            let parent_pose = poses[j0.parent.index()].1;
            let mut prev = link_bodies[j0.parent.index()].0;
            let mut rot = Mat3::IDENTITY;
            for i in k..end {
                let j = spec.joints[i];
                rot *= Mat3::from_axis_angle(j.axis, q.angles[i]);
                let body = if i + 1 == end {
                    link_bodies[j0.child.index()].0
                } else {
                    let m = child.mass * INTERMEDIATE_MASS_FRACTION;
                    let inertia = child.inertia * INTERMEDIATE_MASS_FRACTION;
                    let pose = parent_pose.compose(&Pose::new(rot, j0.anchor));
                    world.insert_body(
                        RigidBodyBuilder::dynamic()
                            .pose(pose_to_sim(&pose))
                            .can_sleep(false)
                            .additional_mass_properties(MassProperties::new(
                                Vector::ZERO,
                                m as f32,
                                to_sim(inertia),
                            )),
                    )
                };
                let anchor1 = if i == k { j0.anchor } else { Vec3::ZERO };
                let mut joint = RevoluteJointBuilder::new(to_sim(j.axis))
                    .local_anchor1(to_sim(anchor1))
                    .local_anchor2(Vector::ZERO)
                    .limits([j.lower as f32, j.upper as f32])
                    .contacts_enabled(false);
                if spec.chest_hold > 0.0 && (j.name == "chest_rotx" || j.name == "chest_roty") {
                    // Acceleration-based motor: stiffness in 1/s², relative to g / lever, the
                    // angular acceleration gravity gives the chest about its joint; critically
                    // damped.
                    let lever = child.center.length().max(1e-6);
                    let k = spec.chest_hold * 9.81 / lever;
                    joint =
                        joint.motor_position(q.angles[i] as f32, k as f32, (2.0 * k.sqrt()) as f32);
                }
                world
                    .insert_multibody_joint(prev, body, joint)
                    .expect("the agent's joints form a tree");
                joint_bodies.push(body);
                prev = body;
            }
            k = end;
        }

        // Joint coordinates, damping, friction; then place every body by the multibody's own
        // forward kinematics.
        let root = link_bodies[0].0;
        let mb_index = world
            .multibody_joints
            .rigid_body_link(root)
            .expect("pelvis is in the multibody")
            .multibody;
        let link_ids: Vec<usize> = joint_bodies
            .iter()
            .map(|b| world.multibody_joints.rigid_body_link(*b).unwrap().id)
            .collect();
        let mb = world.multibody_joints.get_multibody_mut(mb_index).unwrap();
        mb.set_self_contacts_enabled(false);
        // The free root gets rapier's default angular damping of 0.1: drop it (the pelvis is
        // free in the air).
        for d in 0..6 {
            mb.damping_mut()[d] = 0.0;
        }
        for (i, &id) in link_ids.iter().enumerate() {
            let j = &spec.joints[i];
            let link = mb.link_mut(id).unwrap();
            link.joint.apply_displacement(&[q.angles[i] as f32]);
            let dof = link.assembly_id();
            mb.damping_mut()[dof] = j.damping as f32;
            mb.frictions_mut()[dof] = j.friction as f32;
        }
        mb.forward_kinematics(&world.bodies, true);
        mb.update_rigid_bodies(&mut world.bodies, true);

        Ragdoll {
            spec: spec.clone(),
            link_bodies,
            joint_bodies,
        }
    }

    /// The spec the ragdoll was built from.
    pub fn spec(&self) -> &AgentSpec {
        &self.spec
    }

    /// Body handle of a link.
    pub fn body(&self, name: LinkName) -> RigidBodyHandle {
        self.link_bodies[name.index()].0
    }

    /// Collider handle of a link.
    pub fn collider(&self, name: LinkName) -> ColliderHandle {
        self.link_bodies[name.index()].1
    }

    /// Current joint angles, read from the multibody's joint coordinates.
    pub fn joint_angles(&self, world: &PhysicsWorld) -> Configuration {
        let mut c = Configuration::ZERO;
        for (i, b) in self.joint_bodies.iter().enumerate() {
            let id = world
                .multibody_joints
                .rigid_body_link(*b)
                .expect("joint body in the multibody");
            let mb = world.multibody_joints.get_multibody(id.multibody).unwrap();
            // A revolute joint's free DoF is the joint frame's AngX: coordinate 3.
            c.angles[i] = mb.link(id.id).unwrap().joint().coords()[3] as f64;
        }
        c
    }

    /// Current world pose of every link frame (f64), in [`LinkName::ALL`] order.
    pub fn link_poses(&self, world: &PhysicsWorld) -> Vec<(LinkName, Pose)> {
        LinkName::ALL
            .iter()
            .map(|&n| (n, pose_from_sim(world.bodies[self.body(n)].position())))
            .collect()
    }

    /// Current world pose of the pelvis link frame.
    pub fn pelvis_pose(&self, world: &PhysicsWorld) -> Pose {
        pose_from_sim(world.bodies[self.body(LinkName::Pelvis)].position())
    }

    /// Current world position of a link's collider centre (sphere centre, capsule midpoint).
    pub fn link_center(&self, world: &PhysicsWorld, name: LinkName) -> Vec3 {
        from_sim(world.colliders[self.collider(name)].position().translation)
    }

    /// Per link, the active contact points (`dist <= CONTACT_EPS`) with collider `other`, and
    /// their mean world height.
    pub fn contact_counts(&self, world: &PhysicsWorld, other: ColliderHandle) -> LinkContacts {
        self.contacts_within(world, other, CONTACT_EPS as f64)
    }

    /// Per link, the narrow phase's manifold points with collider `other` whose signed distance
    /// is at most `max_dist` metres, and their mean world height (the midpoint of the two
    /// witness points).
    pub fn contacts_within(
        &self,
        world: &PhysicsWorld,
        other: ColliderHandle,
        max_dist: f64,
    ) -> LinkContacts {
        let mut out = LinkContacts::default();
        for (k, &(_, co)) in self.link_bodies.iter().enumerate() {
            let Some(pair) = world.narrow_phase.contact_pair(co, other) else {
                continue;
            };
            let (Some(c1), Some(c2)) = (
                world.colliders.get(pair.collider1),
                world.colliders.get(pair.collider2),
            ) else {
                continue;
            };
            let mut n = 0usize;
            let mut sum_z = 0.0f64;
            for m in pair.manifolds() {
                let p1 = m
                    .subshape_pos1()
                    .map_or(*c1.position(), |s| *c1.position() * *s);
                let p2 = m
                    .subshape_pos2()
                    .map_or(*c2.position(), |s| *c2.position() * *s);
                for pt in &m.points {
                    if (pt.dist as f64) <= max_dist {
                        let w = 0.5 * (from_sim(p1 * pt.local_p1) + from_sim(p2 * pt.local_p2));
                        n += 1;
                        sum_z += w.z;
                    }
                }
            }
            out.links[k] = LinkContact {
                count: n,
                mean_height: if n > 0 { sum_z / n as f64 } else { 0.0 },
            };
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn urdf_conversion_is_the_plus_90_degree_x_rotation() {
        let c = crate::pose::rot_x(std::f64::consts::FRAC_PI_2);
        for v in [
            [1.0, 0.0, 0.0],
            [0.0, 1.0, 0.0],
            [0.0, 0.0, 1.0],
            [0.3, -0.2, 0.7],
        ] {
            let a = urdf_to_world(v);
            let b = c * Vec3::from_array(v);
            assert!((a - b).length() < 1e-12);
        }
        // URDF y (up) becomes world z; the right hip (URDF +z) is on the body's right, world −y.
        assert_eq!(urdf_to_world([0.0, 1.0, 0.0]), Vec3::Z);
        let spec = AgentSpec::reference();
        let rh = spec
            .joints
            .iter()
            .find(|j| j.name == "right_hip_rotx")
            .unwrap();
        assert!(rh.anchor.y < 0.0);
    }

    #[test]
    fn reference_height_spans_the_documented_range() {
        assert!((REFERENCE_HEIGHT - 6.25636).abs() < 1e-5);
        assert!((REFERENCE_HEIGHT * scale_for_object(0.0) - 0.782).abs() < 1e-3);
        assert!((REFERENCE_HEIGHT * scale_for_object(10.0) - 2.252).abs() < 1e-3);
    }

    #[test]
    fn chains_are_contiguous_and_parents_first() {
        let spec = AgentSpec::reference();
        assert_eq!(spec.joints.len(), N_JOINTS);
        for (j, name) in spec.joints.iter().zip(JOINT_NAMES) {
            assert_eq!(j.name, name);
            assert!(j.lower < j.upper);
            assert!((j.axis.length() - 1.0).abs() < 1e-12);
        }
        let mut placed = vec![LinkName::Pelvis];
        for w in spec.joints.windows(2) {
            if w[0].child != w[1].child {
                placed.push(w[0].child);
                assert!(
                    placed.contains(&w[1].parent),
                    "{} before its parent",
                    w[1].name
                );
                assert!(!placed.contains(&w[1].child));
            } else {
                assert_eq!((w[0].parent, w[0].anchor), (w[1].parent, w[1].anchor));
            }
        }
    }
}
