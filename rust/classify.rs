//! Sitting imagination over an object's stable poses, chair classification, the functional
//! pose and the sitting poses.
//!
//! For every stable pose g_s and every yaw α_k = 2πk/n_yaw of the object about the vertical (all
//! functionally equivalent to g_s), the agent is dropped in C_pre at `n_positions` points along
//! the world +x axis from the object's centre, and each settled configuration is judged by the
//! sitting affordance model. N_k counts correct sittings per orientation, N_s = Σ_k N_k per
//! stable pose. The candidate functional pose is the stable pose with the largest N_s; the object
//! is a chair iff its largest per-orientation N_k exceeds `n_min`.
//!
//! All drops are independent worlds, run in parallel with rayon; the result does not depend on
//! the number of threads.

use std::sync::atomic::{AtomicUsize, Ordering};

use rayon::prelude::*;

use crate::agent::{scale_for_object, AgentSpec, LinkName, LinkShape, REFERENCE_HEIGHT};
use crate::error::{invalid_param, EngineError, Result};
use crate::math::{Mat3, Vec3};
use crate::pose::{rot_z, Pose};
use crate::sam::{evaluate, SamParams, SamResult};
use crate::shape::bounds_of;
use crate::sitting::{drop_onto, FixedObject, SittingDropParams};

/// Parameters of sitting imagination.
#[derive(Clone, Debug, PartialEq)]
pub struct SittingImaginationParams {
    /// Object yaw orientations per stable pose (the paper: 8, steps of π/4).
    pub n_yaw: usize,
    /// Drop positions per orientation, along world +x from the object's centre.
    pub n_positions: usize,
    /// Spacing of the drop positions as a fraction of the object's smallest OBB extent. The
    /// authors used 0.1 with three positions; six at 0.05 span the same quarter of the extent
    /// twice as densely (measured: more correct sittings on the functional pose of the smaller
    /// calibration chairs, where the third and later positions at 0.1 land on the seat edge).
    pub position_step: f64,
    /// Height of the pelvis above the object's top at release, metres (the authors' 0.15 m).
    pub drop_height: f64,
    /// A correct sitting in more than this many drops of one orientation makes a chair (N_min).
    /// The paper's 3 was tuned for PyBullet; `benches/calibrate_sitting.py` chose 2 for this
    /// engine together with the SAM thresholds (with 6 drop positions per orientation, the
    /// functional pose of a chair gets 3–6 in its best orientation, a stool or table at most 2).
    pub n_min: usize,
    /// One drop's simulation parameters.
    pub drop: SittingDropParams,
    /// The sitting affordance model.
    pub sam: SamParams,
    /// Agent scale; `None` uses the authors' rule on the object's middle OBB extent.
    pub agent_scale: Option<f64>,
    /// Worker threads; 0 uses rayon's global pool.
    pub threads: usize,
    /// Imagine in two passes: first the even position indices (0, 2, 4: the authors' three
    /// positions, at twice `position_step`) on every stable pose, then the other positions
    /// only on the stable poses where a first-pass drop sat correctly. A pose on which none
    /// of those drops sits is not imagined further and keeps its first-pass counts
    /// ([`SittingImagination::pruned`]). Measured on the three reference chairs and two of every
    /// generated kind (35 objects): the same functional pose, per-orientation counts and
    /// verdict as the full enumeration in 0.57 of the physics steps. Off (`false`) for
    /// threshold studies, which re-judge every drop ([`summarise`]).
    pub prune: bool,
}

impl Default for SittingImaginationParams {
    fn default() -> Self {
        // Six positions, twice the authors' three at half their spacing: measured, three
        // positions left reference chairs with one or no correct sitting in some orientations.
        // N_min = 2 is the calibrated value: no calibration non-chair had more than one correct
        // sitting in any orientation, every chair at least three.
        SittingImaginationParams {
            n_yaw: 8,
            n_positions: 6,
            position_step: 0.05,
            drop_height: 0.15,
            n_min: 2,
            drop: SittingDropParams::default(),
            sam: SamParams::default(),
            agent_scale: None,
            threads: 0,
            prune: true,
        }
    }
}

impl SittingImaginationParams {
    /// Checks the ranges.
    pub fn validate(&self) -> Result<()> {
        if !(1..=64).contains(&self.n_yaw) {
            return Err(invalid_param(format!(
                "n_yaw must be in [1, 64], got {}",
                self.n_yaw
            )));
        }
        if !(1..=32).contains(&self.n_positions) {
            return Err(invalid_param(format!(
                "n_positions must be in [1, 32], got {}",
                self.n_positions
            )));
        }
        if !(self.position_step >= 0.0 && self.position_step <= 1.0) {
            return Err(invalid_param(format!(
                "position_step must be in [0, 1], got {}",
                self.position_step
            )));
        }
        if !(self.drop_height > 0.0 && self.drop_height <= 5.0) {
            return Err(invalid_param(format!(
                "drop_height must be in (0, 5] m, got {}",
                self.drop_height
            )));
        }
        if let Some(s) = self.agent_scale {
            if !(s.is_finite() && s > 0.01 && s < 2.0) {
                return Err(invalid_param(format!(
                    "agent_scale must be in (0.01, 2), got {s}"
                )));
            }
        }
        self.drop.validate()
    }
}

/// One drop of the agent.
#[derive(Clone, Debug, PartialEq)]
pub struct SittingTrial {
    /// Index of the stable pose.
    pub stable_pose: usize,
    /// Index of the yaw orientation, `yaw = 2π·orientation / n_yaw`.
    pub orientation: usize,
    /// Index of the drop position along +x.
    pub position: usize,
    /// Object yaw about the vertical, radians.
    pub yaw: f64,
    /// Offset of the drop along world +x from the object's centre, metres.
    pub offset: f64,
    /// The SAM judgement.
    pub sam: SamResult,
    /// Pelvis pose at the end, in the frame of the object (its mesh frame).
    pub pelvis_in_object: Pose,
    /// Final joint angles C_res.
    pub joint_angles: crate::agent::Configuration,
    /// World pose of the object during the drop (the stable pose turned by `yaw`, footprint
    /// centred on the origin).
    pub object_pose: Pose,
    /// Physics steps simulated.
    pub steps: u32,
    /// Final collision geometry of every link, in the object frame, [`LinkName::ALL`] order:
    /// the two end points of the capsule's axis (equal for a sphere) and the radius, metres.
    /// Empty for a failed drop. For inspection and figures.
    pub link_segments: Vec<(Vec3, Vec3, f64)>,
}

/// Correct sittings of one orientation.
#[derive(Clone, Debug, PartialEq)]
pub struct OrientationSitting {
    /// Object yaw, radians.
    pub yaw: f64,
    /// Number of correct sittings N_k.
    pub n_correct: usize,
    /// Mean sitting score SS over the correct sittings (0 if none).
    pub mean_score: f64,
    /// SS-weighted mean pelvis position over the correct sittings, object frame, metres.
    pub position: Option<Vec3>,
    /// Sitting direction: the SS-weighted circular mean of the pelvis heading (its forward x
    /// axis, projected on the plane normal to the up direction of the stable pose), as a unit
    /// vector in the object frame. A vector rather than an angle, so that it maps to any frame.
    pub direction: Option<Vec3>,
}

/// Sitting imagination of one stable pose.
#[derive(Clone, Debug, PartialEq)]
pub struct PoseSitting {
    /// Per orientation.
    pub orientations: Vec<OrientationSitting>,
    /// N_s: correct sittings over all orientations.
    pub n_total: usize,
    /// Largest per-orientation N_k.
    pub n_max: usize,
}

/// The result of sitting imagination.
#[derive(Clone, Debug, PartialEq)]
pub struct SittingImagination {
    /// Per stable pose, in the order given.
    pub poses: Vec<PoseSitting>,
    /// Index of the functional pose (largest N_s), `None` if no drop sat correctly anywhere.
    pub functional: Option<usize>,
    /// Whether the object is a chair: largest N_k of the functional pose > `n_min`.
    pub is_chair: bool,
    /// Agent scale used, and its standing height in metres.
    pub agent_scale: f64,
    /// Agent standing height, metres.
    pub agent_height: f64,
    /// Every drop that ran, ordered by stable pose, orientation and position.
    pub trials: Vec<SittingTrial>,
    /// Per stable pose: whether its odd drop positions were skipped because no drop at the
    /// even ones sat correctly ([`SittingImaginationParams::prune`]).
    pub pruned: Vec<bool>,
}

/// Progress of a running imagination, for a display on another thread: drops finished, and
/// drops to run in all (which drops once the first pass has pruned stable poses).
#[derive(Debug, Default)]
pub struct Progress {
    /// Drops finished.
    pub done: AtomicUsize,
    /// Drops to run: `stable poses · n_yaw · n_positions` at the start.
    pub total: AtomicUsize,
}

/// The extents of the points' axis-aligned bounding box (the OBB in the canonical frame),
/// smallest first, metres.
fn sorted_extents(points: &[Vec3]) -> [f64; 3] {
    let (lo, hi) = bounds_of(points.iter().copied());
    let mut e = (hi - lo).to_array();
    e.sort_by(f64::total_cmp);
    e
}

/// Imagines sitting on `object` (mesh in its own frame, ideally the OBB-canonical frame) in each
/// of its `stable_poses` (resting poses of that frame on the plane z = 0).
pub fn imagine_sitting(
    object: &FixedObject,
    stable_poses: &[Pose],
    params: &SittingImaginationParams,
) -> Result<SittingImagination> {
    imagine_sitting_with_progress(object, stable_poses, params, &Progress::default())
}

/// [`imagine_sitting`], counting drops in `progress` as they finish.
pub fn imagine_sitting_with_progress(
    object: &FixedObject,
    stable_poses: &[Pose],
    params: &SittingImaginationParams,
    progress: &Progress,
) -> Result<SittingImagination> {
    params.validate()?;
    if stable_poses.is_empty() {
        return Err(invalid_param("at least one stable pose is needed"));
    }
    if stable_poses.iter().any(|g| !g.is_finite()) {
        return Err(invalid_param("a stable pose is not finite"));
    }
    let extents = sorted_extents(object.points());
    let scale = params
        .agent_scale
        .unwrap_or_else(|| scale_for_object(extents[1]));
    let spec = AgentSpec::reference().scaled(scale);
    let agent_height = REFERENCE_HEIGHT * scale;
    let step = params.position_step * extents[0];

    // (stable pose, yaw, position) triples; each becomes one independent world.
    let jobs = |first: bool, poses: &[usize]| -> Vec<(usize, usize, usize)> {
        let mut out = Vec::new();
        for &s in poses {
            for k in 0..params.n_yaw {
                for j in 0..params.n_positions {
                    if !params.prune || (j % 2 == 0) == first {
                        out.push((s, k, j));
                    }
                }
            }
        }
        out
    };
    let n_poses = stable_poses.len();
    progress
        .total
        .store(n_poses * params.n_yaw * params.n_positions, Ordering::Relaxed);
    let run_job = |&(s, k, j): &(usize, usize, usize)| -> Result<SittingTrial> {
        let yaw = orientation_yaw(k, params.n_yaw);
        let offset = j as f64 * step;
        // Turn the resting object about the vertical and centre its footprint at the origin.
        let turned = Pose::new(rot_z(yaw), Vec3::ZERO).compose(&stable_poses[s]);
        let (lo, hi) = bounds_of(object.points().iter().map(|v| turned.transform_point(*v)));
        let centre = (lo + hi) * 0.5;
        let object_pose = Pose::new(
            turned.rotation,
            turned.translation - Vec3::new(centre.x, centre.y, 0.0),
        );
        let pelvis = Pose::new(
            Mat3::IDENTITY,
            Vec3::new(offset, 0.0, hi.z + params.drop_height),
        );
        let outcome = drop_onto(&object.placed(&object_pose)?, &spec, &pelvis, &params.drop)?;
        let sam = evaluate(&outcome, agent_height, &params.sam);
        let pelvis_world = outcome.link_pose(LinkName::Pelvis).unwrap_or(pelvis);
        let to_object = object_pose.inverse();
        let link_segments = outcome
            .link_poses
            .iter()
            .map(|(name, pose)| {
                let l = spec.link(*name);
                let half = match l.shape {
                    LinkShape::Ball { .. } => 0.0,
                    LinkShape::Capsule { half_length, .. } => half_length,
                };
                let (a, b) = (l.center - Vec3::Z * half, l.center + Vec3::Z * half);
                let p = to_object.compose(pose);
                (p.transform_point(a), p.transform_point(b), l.shape.radius())
            })
            .collect();
        progress.done.fetch_add(1, Ordering::Relaxed);
        Ok(SittingTrial {
            link_segments,
            stable_pose: s,
            orientation: k,
            position: j,
            yaw,
            offset,
            sam,
            pelvis_in_object: object_pose.inverse().compose(&pelvis_world),
            joint_angles: outcome.joint_angles,
            object_pose,
            steps: outcome.steps,
        })
    };
    let run = || -> Result<(Vec<SittingTrial>, Vec<bool>)> {
        let all: Vec<usize> = (0..n_poses).collect();
        let mut trials = jobs(true, &all)
            .par_iter()
            .map(run_job)
            .collect::<Result<Vec<_>>>()?;
        let mut pruned = vec![false; n_poses];
        if params.prune {
            let mut sat = vec![false; n_poses];
            for t in trials.iter().filter(|t| t.sam.correct) {
                sat[t.stable_pose] = true;
            }
            for (p, &sat) in pruned.iter_mut().zip(&sat) {
                *p = params.n_positions > 1 && !sat;
            }
            let on: Vec<usize> = all.iter().copied().filter(|&s| sat[s]).collect();
            let second = jobs(false, &on);
            progress.total.store(
                trials.len() + second.len(),
                Ordering::Relaxed,
            );
            trials.extend(
                second
                    .par_iter()
                    .map(run_job)
                    .collect::<Result<Vec<_>>>()?,
            );
            trials.sort_by_key(|t| (t.stable_pose, t.orientation, t.position));
        }
        Ok((trials, pruned))
    };
    let (trials, pruned) = if params.threads == 0 {
        run()?
    } else {
        rayon::ThreadPoolBuilder::new()
            .num_threads(params.threads)
            .build()
            .map_err(|e| EngineError::Simulation(format!("cannot start worker threads: {e}")))?
            .install(run)?
    };
    Ok(summarise(
        trials,
        stable_poses,
        params.n_yaw,
        params.n_min,
        scale,
        pruned,
    ))
}

/// The yaw of orientation `k` of `n`, radians.
pub fn orientation_yaw(k: usize, n: usize) -> f64 {
    std::f64::consts::TAU * k as f64 / n as f64
}

/// Counts the correct sittings of `trials` per orientation and stable pose and derives the
/// functional pose, the chair verdict and the sitting poses. Separate from the drops so that
/// the verdict can be recomputed with other thresholds ([`crate::sam::SamResult::rejudge`])
/// without simulating again (of a pruned run, only the drops that ran: imagine with
/// `prune = false` to study thresholds). `pruned` is the run's
/// [`SittingImagination::pruned`], one flag per stable pose.
pub fn summarise(
    trials: Vec<SittingTrial>,
    stable_poses: &[Pose],
    n_yaw: usize,
    n_min: usize,
    agent_scale: f64,
    pruned: Vec<bool>,
) -> SittingImagination {
    let mut poses = Vec::with_capacity(stable_poses.len());
    for (s, g) in stable_poses.iter().enumerate() {
        let mut orientations = Vec::with_capacity(n_yaw);
        for k in 0..n_yaw {
            let good: Vec<&SittingTrial> = trials
                .iter()
                .filter(|t| t.stable_pose == s && t.orientation == k && t.sam.correct)
                .collect();
            orientations.push(summarise_orientation(orientation_yaw(k, n_yaw), &good, g));
        }
        let n_total = orientations.iter().map(|o| o.n_correct).sum();
        let n_max = orientations.iter().map(|o| o.n_correct).max().unwrap_or(0);
        poses.push(PoseSitting {
            orientations,
            n_total,
            n_max,
        });
    }
    let functional = (0..poses.len())
        .filter(|&i| poses[i].n_total > 0)
        // Largest N_s; ties keep the earlier (more probable) stable pose.
        .max_by(|&a, &b| poses[a].n_total.cmp(&poses[b].n_total).then(b.cmp(&a)));
    let is_chair = functional.is_some_and(|f| poses[f].n_max > n_min);
    SittingImagination {
        poses,
        functional,
        is_chair,
        agent_scale,
        agent_height: REFERENCE_HEIGHT * agent_scale,
        trials,
        pruned,
    }
}

fn summarise_orientation(yaw: f64, good: &[&SittingTrial], g: &Pose) -> OrientationSitting {
    if good.is_empty() {
        return OrientationSitting {
            yaw,
            n_correct: 0,
            mean_score: 0.0,
            position: None,
            direction: None,
        };
    }
    // SS can be huge when J·L is tiny; weights are SS, floored so every correct sitting counts.
    let weights: Vec<f64> = good.iter().map(|t| t.sam.ss.max(1e-9)).collect();
    let total: f64 = weights.iter().sum();
    let position = good
        .iter()
        .zip(&weights)
        .map(|(t, w)| t.pelvis_in_object.translation * *w)
        .sum::<Vec3>()
        / total;
    // The circular mean of headings is the direction of the weighted sum of unit heading
    // vectors, taken in the plane normal to the stable pose's up (world z seen from the object).
    let up = g.rotation.transpose() * Vec3::Z;
    let sum: Vec3 = good
        .iter()
        .zip(&weights)
        .map(|(t, w)| {
            let fwd = t.pelvis_in_object.rotation * Vec3::X;
            (fwd - up * fwd.dot(up)).normalize_or_zero() * *w
        })
        .sum();
    OrientationSitting {
        yaw,
        n_correct: good.len(),
        mean_score: good.iter().map(|t| t.sam.ss).sum::<f64>() / good.len() as f64,
        position: Some(position),
        direction: Some(sum.normalize_or_zero()),
    }
}
