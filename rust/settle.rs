//! Deciding that a body has come to rest, instead of simulating a fixed long time.
//!
//! A body resting on a few contact points of a convex compound does not stand perfectly still
//! in an iterative solver: it rocks by hundredths of a rad/s and creeps by millimetres per
//! second. A pure velocity threshold then never fires, so the criterion is the reference's
//! one, displacement over a window, guarded by a loose speed bound that rules out the slow
//! middle of a topple.

use crate::error::{invalid_param, Result};
use crate::math::{Mat3, Vec3};
use crate::pose::Pose;

/// When a body counts as settled: for `window` seconds in a row every point moved slower than
/// `speed`, and over that window no point moved more than `displacement` in all. A run that has
/// not settled after `max_time` seconds is reported unsettled.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SettleParams {
    /// Largest point speed of a resting body, m/s (|v| + |ω|·radius).
    pub speed: f64,
    /// Largest displacement of any point over the window, metres.
    pub displacement: f64,
    /// How long the body must stay quiet, seconds.
    pub window: f64,
    /// Simulated-time cap, seconds.
    pub max_time: f64,
}

impl Default for SettleParams {
    fn default() -> Self {
        // 2 mm over 0.25 s is a fifth of Δz_es = 1 cm; 5 cm/s is rapier's own sleep threshold.
        // Some reference chairs take 6–9 s of slow rocking to come to rest, hence 10 s.
        SettleParams {
            speed: 0.05,
            displacement: 0.002,
            window: 0.25,
            max_time: 10.0,
        }
    }
}

impl SettleParams {
    /// Checks the ranges.
    pub fn validate(&self) -> Result<()> {
        let pos = |x: f64| x > 0.0 && x.is_finite();
        if !pos(self.speed) {
            return Err(invalid_param(format!(
                "settle speed must be positive m/s, got {}",
                self.speed
            )));
        }
        if !pos(self.displacement) {
            return Err(invalid_param(format!(
                "settle displacement must be positive m, got {}",
                self.displacement
            )));
        }
        if !pos(self.window) {
            return Err(invalid_param(format!(
                "settle window must be positive s, got {}",
                self.window
            )));
        }
        if !(self.max_time > self.window && self.max_time <= 120.0) {
            return Err(invalid_param(format!(
                "max_time must be in (window, 120] s, got {}",
                self.max_time
            )));
        }
        Ok(())
    }
}

/// Largest displacement of a point within `radius` of the centre `c` between two poses.
fn point_displacement(a: &Pose, b: &Pose, c: Vec3, radius: f64) -> f64 {
    let dc = (a.transform_point(c) - b.transform_point(c)).length();
    let rel: Mat3 = b.rotation * a.rotation.transpose();
    let cos = ((rel.col(0).x + rel.col(1).y + rel.col(2).z - 1.0) / 2.0).clamp(-1.0, 1.0);
    dc + cos.acos() * radius
}

/// Tracks one body's quiet streak.
#[derive(Clone, Debug)]
pub struct SettleMonitor {
    params: SettleParams,
    center: Vec3,
    radius: f64,
    needed: u32,
    quiet: u32,
    start: Option<Pose>,
}

impl SettleMonitor {
    /// A monitor for a body whose points lie within `radius` metres of its centre of mass
    /// `center` (body frame), stepped every `dt` seconds.
    pub fn new(params: &SettleParams, center: Vec3, radius: f64, dt: f64) -> Self {
        SettleMonitor {
            params: *params,
            center,
            radius,
            needed: (params.window / dt).ceil().max(1.0) as u32,
            quiet: 0,
            start: None,
        }
    }

    /// Feeds one step's state (pose, m/s, rad/s); returns whether the body is settled now.
    pub fn update(&mut self, pose: &Pose, linvel: Vec3, angvel: Vec3) -> bool {
        let point_speed = linvel.length() + angvel.length() * self.radius;
        if point_speed >= self.params.speed {
            self.quiet = 0;
            self.start = None;
            return false;
        }
        let start = *self.start.get_or_insert(*pose);
        self.quiet += 1;
        if self.quiet < self.needed {
            return false;
        }
        if point_displacement(&start, pose, self.center, self.radius) < self.params.displacement {
            return true;
        }
        // Quiet but creeping: start a new window from here.
        self.quiet = 0;
        self.start = Some(*pose);
        false
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::pose::rot_z;

    #[test]
    fn needs_a_full_quiet_window() {
        let p = SettleParams {
            speed: 0.01,
            displacement: 0.001,
            window: 0.1,
            max_time: 1.0,
        };
        let mut m = SettleMonitor::new(&p, Vec3::ZERO, 1.0, 0.01);
        for _ in 0..9 {
            assert!(!m.update(&Pose::IDENTITY, Vec3::ZERO, Vec3::ZERO));
        }
        assert!(m.update(&Pose::IDENTITY, Vec3::ZERO, Vec3::ZERO));
        // Rotation at the rim counts: 0.02 rad/s at 1 m radius is 2 cm/s.
        assert!(!m.update(&Pose::IDENTITY, Vec3::ZERO, Vec3::new(0.0, 0.0, 0.02)));
    }

    #[test]
    fn slow_creep_beyond_the_displacement_is_not_settled() {
        let p = SettleParams {
            speed: 0.05,
            displacement: 0.001,
            window: 0.1,
            max_time: 1.0,
        };
        let mut m = SettleMonitor::new(&p, Vec3::ZERO, 1.0, 0.01);
        // 1.5 cm/s of creep: 1.35 mm per window, never below the displacement bound.
        let v = Vec3::new(0.015, 0.0, 0.0);
        for k in 0..100 {
            let pose = Pose::new(Mat3::IDENTITY, v * (k as f64 * 0.01));
            assert!(!m.update(&pose, v, Vec3::ZERO));
        }
        // A slow turn about z: 0.02 rad/s at 1 m radius moves the rim 2 mm per window.
        let mut m = SettleMonitor::new(&p, Vec3::ZERO, 1.0, 0.01);
        for k in 0..100 {
            let pose = Pose::new(rot_z(0.02 * k as f64 * 0.01), Vec3::ZERO);
            assert!(!m.update(&pose, Vec3::ZERO, Vec3::new(0.0, 0.0, 0.02)));
        }
    }

    #[test]
    fn rejects_bad_ranges() {
        assert!(SettleParams {
            speed: 0.0,
            ..Default::default()
        }
        .validate()
        .is_err());
        assert!(SettleParams {
            displacement: f64::NAN,
            ..Default::default()
        }
        .validate()
        .is_err());
        assert!(SettleParams {
            max_time: 0.1,
            window: 0.2,
            ..Default::default()
        }
        .validate()
        .is_err());
        assert!(SettleParams::default().validate().is_ok());
    }
}
