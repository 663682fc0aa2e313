//! Stable-pose imagination: drop the object onto a plane from a grid of orientations, let each
//! drop settle in its own small world, and group the resting poses into cosets of planar motions.
//!
//! Drop orientations are `R_ZYX(0, β, γ)` with β and γ on regular grids over [0, 2π). Each drop
//! is independent (its own [`PhysicsWorld`]), so the grid runs in parallel with rayon and the
//! result does not depend on the number of threads or their scheduling.

use crate::guard::catch_quietly;

use rand_chacha::rand_core::{RngCore, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rapier3d::math::Rotation;
use rapier3d::prelude::*;
use rayon::prelude::*;

use crate::error::{invalid_param, EngineError, Result};
use crate::math::{from_sim, mat_to_sim, pose_from_sim, to_sim, Mat3, Vec3};
use crate::pose::{rzyx, yaw_free, zyx_angles, Equivalence, Pose};
use crate::settle::{SettleMonitor, SettleParams};
use crate::shape::RigidObject;

/// Standard gravity, m/s².
pub const GRAVITY: f64 = 9.81;

/// The time step and solver substeps every simulation of the engine accepts; errors name them.
pub(crate) fn check_stepping(dt: f64, substeps: usize) -> Result<()> {
    if !(dt > 1e-5 && dt <= 0.05) {
        return Err(invalid_param(format!(
            "dt must be in (1e-5, 0.05] s, got {dt}"
        )));
    }
    if !(1..=64).contains(&substeps) {
        return Err(invalid_param(format!(
            "substeps must be in [1, 64], got {substeps}"
        )));
    }
    Ok(())
}
/// Half the side of the square ground slab, metres: room for any object up to 10 m to roll.
const GROUND_HALF_WIDTH: f32 = 50.0;
/// Half the thickness of the ground slab, metres; its top face is the plane z = 0.
const GROUND_HALF_THICKNESS: f32 = 0.5;

/// Parameters of a stable-pose imagination run. Defaults follow the paper's grid (15 × 15).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StablePoseParams {
    /// Number of pitch values β in [0, 2π).
    pub n_pitch: usize,
    /// Number of roll values γ in [0, 2π).
    pub n_roll: usize,
    /// Seed of the per-drop perturbations; the same seed gives the same result.
    pub seed: u64,
    /// Physics step, seconds.
    pub dt: f64,
    /// Solver substeps per step (rapier's `num_solver_iterations`).
    pub substeps: usize,
    /// Coulomb friction coefficient of object and plane.
    pub friction: f64,
    /// Restitution of object and plane.
    pub restitution: f64,
    /// Gap between the object's lowest point and the plane at release, metres.
    pub drop_clearance: f64,
    /// Horizontal gravity during the first `perturbation_time` seconds, as a fraction of g, in a
    /// seeded random direction per drop. It breaks exact balances (a cube released on an edge)
    /// the way the reference's random horizontal gravity does, then leaves a clean vertical
    /// gravity for settling.
    pub perturbation: f64,
    /// How long the horizontal perturbation acts, seconds.
    pub perturbation_time: f64,
    /// Angular velocity damping of the object, 1/s: rolling resistance that lets a rocking
    /// object (curved runners, round backs) come to rest in seconds, as a real one does.
    pub angular_damping: f64,
    /// When a drop counts as settled.
    pub settle: SettleParams,
    /// Coset tolerances.
    pub equivalence: Equivalence,
    /// Worker threads; 0 uses rayon's global pool (all cores).
    pub threads: usize,
}

impl Default for StablePoseParams {
    fn default() -> Self {
        StablePoseParams {
            n_pitch: 15,
            n_roll: 15,
            seed: 0,
            dt: 1.0 / 60.0,
            substeps: 4,
            friction: 0.8,
            restitution: 0.0,
            drop_clearance: 0.02,
            perturbation: 0.05,
            perturbation_time: 0.3,
            angular_damping: 0.0,
            settle: SettleParams::default(),
            equivalence: Equivalence::default(),
            threads: 0,
        }
    }
}

impl StablePoseParams {
    /// Checks every range; errors name the parameter.
    pub fn validate(&self) -> Result<()> {
        let check = |ok: bool, msg: String| if ok { Ok(()) } else { Err(invalid_param(msg)) };
        check(
            (1..=360).contains(&self.n_pitch),
            format!("n_pitch must be in [1, 360], got {}", self.n_pitch),
        )?;
        check(
            (1..=360).contains(&self.n_roll),
            format!("n_roll must be in [1, 360], got {}", self.n_roll),
        )?;
        check_stepping(self.dt, self.substeps)?;
        check(
            self.friction >= 0.0 && self.friction <= 10.0,
            format!("friction must be in [0, 10], got {}", self.friction),
        )?;
        check(
            (0.0..=1.0).contains(&self.restitution),
            format!("restitution must be in [0, 1], got {}", self.restitution),
        )?;
        check(
            self.drop_clearance >= 0.0 && self.drop_clearance <= 10.0,
            format!(
                "drop_clearance must be in [0, 10] m, got {}",
                self.drop_clearance
            ),
        )?;
        check(
            (0.0..=0.5).contains(&self.perturbation),
            format!(
                "perturbation must be in [0, 0.5] (fraction of g), got {}",
                self.perturbation
            ),
        )?;
        check(
            self.perturbation_time >= 0.0 && self.perturbation_time < self.settle.max_time,
            format!(
                "perturbation_time must be in [0, max_time), got {}",
                self.perturbation_time
            ),
        )?;
        check(
            self.equivalence.max_angle > 0.0 && self.equivalence.max_angle < std::f64::consts::PI,
            format!(
                "max_angle must be in (0, π), got {}",
                self.equivalence.max_angle
            ),
        )?;
        check(
            self.equivalence.max_height > 0.0,
            format!(
                "max_height must be positive, got {}",
                self.equivalence.max_height
            ),
        )?;
        check(
            self.angular_damping >= 0.0 && self.angular_damping <= 100.0,
            format!(
                "angular_damping must be in [0, 100] 1/s, got {}",
                self.angular_damping
            ),
        )?;
        check(
            self.threads <= 1024,
            format!("threads must be at most 1024, got {}", self.threads),
        )?;
        self.settle.validate()
    }

    /// The drop orientations `R_ZYX(0, β_i, γ_j)`, row-major over (pitch, roll), with their angles.
    pub fn drop_orientations(&self) -> Vec<(f64, f64, Mat3)> {
        let tau = std::f64::consts::TAU;
        let mut out = Vec::with_capacity(self.n_pitch * self.n_roll);
        for i in 0..self.n_pitch {
            for j in 0..self.n_roll {
                let beta = tau * i as f64 / self.n_pitch as f64;
                let gamma = tau * j as f64 / self.n_roll as f64;
                out.push((beta, gamma, rzyx(0.0, beta, gamma)));
            }
        }
        out
    }
}

/// How one drop ended.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DropOutcome {
    /// Pitch β of the release orientation, radians.
    pub pitch: f64,
    /// Roll γ of the release orientation, radians.
    pub roll: f64,
    /// Final pose of the object's body frame in the world.
    pub pose: Pose,
    /// Whether the settle criterion was met before the time cap.
    pub settled: bool,
    /// Physics steps taken.
    pub steps: u32,
    /// Index of the coset this drop joined (`None` if unsettled or failed).
    pub coset: Option<usize>,
    /// Whether the simulation failed (panicked or produced non-finite values).
    pub failed: bool,
}

/// One stable pose, i.e. one coset of planar motions.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StablePose {
    /// A resting pose of the body frame (the first drop that ended in this coset).
    pub pose: Pose,
    /// The coset's yaw-free representative: rotation `R_ZYX(0, β, γ)`, translation `(0, 0, z)`.
    pub representative: Pose,
    /// Pitch β of the representative, radians.
    pub pitch: f64,
    /// Roll γ of the representative, radians.
    pub roll: f64,
    /// Resting height of the body-frame origin, metres.
    pub height: f64,
    /// Resting height of the centre of mass, metres.
    pub com_height: f64,
    /// Number of settled drops that ended in this coset.
    pub count: usize,
    /// `count` over the number of settled drops: an empirical landing probability.
    pub probability: f64,
    /// Landing probability for a uniformly random release orientation: each drop weighted by
    /// `|cos β|`, the density of the rotation group's uniform measure in ZYX angles. The plain
    /// grid over-samples |β| near π/2; weighted, the drops agree with quasi-static analysis.
    pub uniform_probability: f64,
}

/// The result of stable-pose imagination.
#[derive(Clone, Debug, PartialEq)]
pub struct StablePoseSet {
    /// Stable poses, most probable first (ties keep drop order).
    pub poses: Vec<StablePose>,
    /// Every drop, row-major over (pitch, roll).
    pub drops: Vec<DropOutcome>,
}

impl StablePoseSet {
    /// Number of drops that settled.
    pub fn n_settled(&self) -> usize {
        self.drops.iter().filter(|d| d.settled).count()
    }
}

fn perturbation_direction(seed: u64, drop_index: usize) -> f64 {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    rng.set_stream(drop_index as u64);
    (rng.next_u64() >> 11) as f64 / (1u64 << 53) as f64 * std::f64::consts::TAU
}

/// Simulates one drop of `object` released at `orientation` (its lowest point `drop_clearance`
/// above the plane); `drop_index` selects the seeded perturbation direction.
pub fn drop_once(
    object: &RigidObject,
    orientation: Mat3,
    params: &StablePoseParams,
    drop_index: usize,
) -> DropOutcome {
    let (pitch, roll) = {
        let (_, b, g) = zyx_angles(&orientation);
        (b, g)
    };
    let failed = |steps| DropOutcome {
        pitch,
        roll,
        pose: Pose::IDENTITY,
        settled: false,
        steps,
        coset: None,
        failed: true,
    };
    let run = catch_quietly(|| simulate_drop(object, orientation, params, drop_index));
    match run {
        Some((pose, settled, steps)) if pose.is_finite() => DropOutcome {
            pitch,
            roll,
            pose,
            settled,
            steps,
            coset: None,
            failed: false,
        },
        Some((_, _, steps)) => failed(steps),
        None => failed(0),
    }
}

fn simulate_drop(
    object: &RigidObject,
    orientation: Mat3,
    params: &StablePoseParams,
    drop_index: usize,
) -> (Pose, bool, u32) {
    let mut world = PhysicsWorld::new();
    world.integration_parameters.dt = params.dt as f32;
    world.integration_parameters.num_solver_iterations = params.substeps;
    // Rapier's contact clustering merges the manifolds of the compound's pieces; on a body
    // resting on several legs the merged contacts trade places every few steps and drive a
    // rocking, creeping limit cycle that never settles (measured on the reference chairs).
    world.integration_parameters.contact_clustering = false;
    // A drop moves a few centimetres per step at most, against a ground one metre thick, and
    // rapier's automatic CCD recomputes the compound's mass properties every step: half the
    // run time for nothing.
    world.integration_parameters.max_ccd_substeps = 0;

    let ground = world.insert_body(RigidBodyBuilder::fixed());
    world.insert_collider(
        // A thick slab, not a half-space: parry's half-space contact keeps only the support
        // feature of a piece, which turns a hexagonal face into an edge at the slightest
        // tilt and topples a hexagonal prism standing on its end (measured); box–polyhedron
        // contacts clip the whole face.
        ColliderBuilder::cuboid(GROUND_HALF_WIDTH, GROUND_HALF_WIDTH, GROUND_HALF_THICKNESS)
            .translation(rapier3d::math::Vector::new(
                0.0,
                0.0,
                -GROUND_HALF_THICKNESS,
            ))
            .friction(params.friction as f32)
            .restitution(params.restitution as f32),
        Some(ground),
    );

    let lowest = object
        .support_points()
        .iter()
        .map(|p| (orientation * *p).z)
        .fold(f64::INFINITY, f64::min);
    let start = Vec3::new(0.0, 0.0, params.drop_clearance - lowest);
    let body = world.insert_body(
        RigidBodyBuilder::dynamic()
            .pose(rapier3d::math::Pose::from_parts(
                to_sim(start),
                Rotation::from_mat3(&mat_to_sim(orientation)).normalize(),
            ))
            // Our own settle criterion decides when to stop; rapier's sleeping would freeze a
            // slow topple through a balance point.
            .can_sleep(false)
            .angular_damping(params.angular_damping as f32),
    );
    world.insert_collider(
        ColliderBuilder::new(object.shape().clone())
            .mass_properties(object.mass().to_sim())
            .friction(params.friction as f32)
            .restitution(params.restitution as f32),
        Some(body),
    );

    let heading = perturbation_direction(params.seed, drop_index);
    let push = params.perturbation * GRAVITY;
    let tilted = Vec3::new(push * heading.cos(), push * heading.sin(), -GRAVITY);
    let straight = Vec3::new(0.0, 0.0, -GRAVITY);

    let mut monitor = SettleMonitor::new(
        &params.settle,
        object.mass().center_of_mass,
        object.radius(),
        params.dt,
    );
    let max_steps = (params.settle.max_time / params.dt).ceil() as u32;
    let perturbed_steps = (params.perturbation_time / params.dt).round() as u32;
    let mut settled = false;
    let mut steps = 0;
    while steps < max_steps {
        world.gravity = to_sim(if steps < perturbed_steps {
            tilted
        } else {
            straight
        });
        world.step();
        steps += 1;
        let rb = &world.bodies[body];
        let pose = pose_from_sim(rb.position());
        let quiet = monitor.update(&pose, from_sim(rb.linvel()), from_sim(rb.angvel()));
        if quiet && steps > perturbed_steps {
            settled = true;
            break;
        }
    }
    (pose_from_sim(world.bodies[body].position()), settled, steps)
}

/// Greedy grouping of settled drops into cosets, in drop order: a drop joins the first coset
/// whose founding pose it is equivalent to, or founds a new one. Fills each drop's `coset`.
pub fn group_into_cosets(
    drops: &mut [DropOutcome],
    object: &RigidObject,
    eq: &Equivalence,
) -> Vec<StablePose> {
    let com = object.mass().center_of_mass;
    let mut poses: Vec<StablePose> = Vec::new();
    for d in drops.iter_mut() {
        if !d.settled || d.failed {
            continue;
        }
        let found = poses.iter().position(|s| eq.equivalent(&s.pose, &d.pose));
        let k = match found {
            Some(k) => k,
            None => {
                let rep = yaw_free(&d.pose.rotation);
                let (_, pitch, roll) = zyx_angles(&rep);
                poses.push(StablePose {
                    pose: d.pose,
                    representative: Pose::new(rep, Vec3::new(0.0, 0.0, d.pose.translation.z)),
                    pitch,
                    roll,
                    height: d.pose.translation.z,
                    com_height: d.pose.transform_point(com).z,
                    count: 0,
                    probability: 0.0,
                    uniform_probability: 0.0,
                });
                poses.len() - 1
            }
        };
        poses[k].count += 1;
        poses[k].uniform_probability += d.pitch.cos().abs();
        d.coset = Some(k);
    }
    let total: usize = poses.iter().map(|p| p.count).sum();
    let total_weight: f64 = poses.iter().map(|p| p.uniform_probability).sum();
    for p in &mut poses {
        p.probability = p.count as f64 / total.max(1) as f64;
        p.uniform_probability /= if total_weight > 0.0 {
            total_weight
        } else {
            1.0
        };
    }
    // Most probable first; the permutation is applied to the drops' coset indices too.
    let mut order: Vec<usize> = (0..poses.len()).collect();
    order.sort_by(|&a, &b| poses[b].count.cmp(&poses[a].count).then(a.cmp(&b)));
    let mut new_index = vec![0; poses.len()];
    for (new, &old) in order.iter().enumerate() {
        new_index[old] = new;
    }
    for d in drops.iter_mut() {
        if let Some(k) = d.coset {
            d.coset = Some(new_index[k]);
        }
    }
    order.into_iter().map(|k| poses[k]).collect()
}

/// Runs the whole drop grid in parallel and groups the resting poses into cosets.
pub fn imagine_stable_poses(
    object: &RigidObject,
    params: &StablePoseParams,
) -> Result<StablePoseSet> {
    params.validate()?;
    drop_and_group(object, &params.drop_orientations(), params)
}

/// Drops the object from each of `rotations` (object frame → world, in place of the pitch-roll
/// grid; `n_pitch` and `n_roll` are ignored) and groups the resting poses into cosets. This is
/// how a method that proposes its own orientations (the OBB baselines, a registration) learns
/// where the object comes to rest. Each drop's reported angles are the rotation's Z-Y-X pitch and
/// roll.
pub fn stable_poses_from(
    object: &RigidObject,
    rotations: &[Mat3],
    params: &StablePoseParams,
) -> Result<StablePoseSet> {
    params.validate()?;
    if rotations.is_empty() {
        return Err(invalid_param("no drop rotation given"));
    }
    if let Some(i) = rotations
        .iter()
        .position(|r| !(r.is_finite() && (r.determinant() - 1.0).abs() < 1e-3))
    {
        return Err(invalid_param(format!(
            "drop rotation {i} is not a proper rotation matrix"
        )));
    }
    let orientations: Vec<(f64, f64, Mat3)> = rotations
        .iter()
        .map(|&r| {
            let (_, pitch, roll) = zyx_angles(&r);
            (pitch, roll, r)
        })
        .collect();
    drop_and_group(object, &orientations, params)
}

fn drop_and_group(
    object: &RigidObject,
    orientations: &[(f64, f64, Mat3)],
    params: &StablePoseParams,
) -> Result<StablePoseSet> {
    let run = || -> Vec<DropOutcome> {
        orientations
            .par_iter()
            .enumerate()
            .map(|(i, &(_, _, r))| drop_once(object, r, params, i))
            .collect()
    };
    let mut drops = if params.threads == 0 {
        run()
    } else {
        rayon::ThreadPoolBuilder::new()
            .num_threads(params.threads)
            .build()
            .map_err(|e| EngineError::Simulation(format!("cannot start worker threads: {e}")))?
            .install(run)
    };
    // Report the given angles, not angles re-extracted from the matrix (those wrap differently).
    for (d, &(b, g, _)) in drops.iter_mut().zip(orientations) {
        d.pitch = b;
        d.roll = g;
    }
    if drops.iter().all(|d| d.failed) {
        return Err(EngineError::Simulation(
            "every drop failed (non-finite state or panic)".into(),
        ));
    }
    if !drops.iter().any(|d| d.settled) {
        return Err(EngineError::Simulation(format!(
            "no drop settled within {} s; raise settle.max_time or loosen settle.speed",
            params.settle.max_time
        )));
    }
    let poses = group_into_cosets(&mut drops, object, &params.equivalence);
    Ok(StablePoseSet { poses, drops })
}
