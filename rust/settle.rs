//! Deciding that a body has come to rest, instead of simulating a fixed long time.

use crate::error::{invalid_param, Result};
use crate::math::Vec3;

/// When a body counts as settled: every point of it moves slower than `speed` for `window`
/// seconds in a row. A run that has not settled after `max_time` seconds is reported unsettled.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SettleParams {
    /// Largest point speed of a resting body, m/s (|v| + |ω|·radius).
    pub speed: f64,
    /// How long the body must stay below `speed`, seconds.
    pub window: f64,
    /// Simulated-time cap, seconds.
    pub max_time: f64,
}

impl Default for SettleParams {
    fn default() -> Self {
        // 5 mm/s held for 0.25 s leaves < 1.5 mm of drift, well inside Δz_es = 1 cm, while
        // ruling out the single quiet step at the apex of a bounce or a slow topple through
        // a balance point.
        SettleParams { speed: 0.005, window: 0.25, max_time: 6.0 }
    }
}

impl SettleParams {
    /// Checks the ranges.
    pub fn validate(&self) -> Result<()> {
        if !(self.speed > 0.0 && self.speed.is_finite()) {
            return Err(invalid_param(format!("settle speed must be positive, got {}", self.speed)));
        }
        if !(self.window > 0.0 && self.window.is_finite()) {
            return Err(invalid_param(format!("settle window must be positive, got {}", self.window)));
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

/// Counts consecutive quiet steps of one body.
#[derive(Clone, Debug)]
pub struct SettleMonitor {
    speed: f64,
    radius: f64,
    needed: u32,
    quiet: u32,
}

impl SettleMonitor {
    /// A monitor for a body whose points lie within `radius` metres of its centre of mass,
    /// stepped every `dt` seconds.
    pub fn new(params: &SettleParams, radius: f64, dt: f64) -> Self {
        SettleMonitor {
            speed: params.speed,
            radius,
            needed: (params.window / dt).ceil().max(1.0) as u32,
            quiet: 0,
        }
    }

    /// Feeds one step's velocities (m/s, rad/s); returns whether the body is settled now.
    pub fn update(&mut self, linvel: Vec3, angvel: Vec3) -> bool {
        let point_speed = linvel.length() + angvel.length() * self.radius;
        if point_speed < self.speed {
            self.quiet += 1;
        } else {
            self.quiet = 0;
        }
        self.quiet >= self.needed
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn needs_a_full_quiet_window() {
        let p = SettleParams { speed: 0.01, window: 0.1, max_time: 1.0 };
        let mut m = SettleMonitor::new(&p, 1.0, 0.01);
        for _ in 0..9 {
            assert!(!m.update(Vec3::ZERO, Vec3::ZERO));
        }
        assert!(m.update(Vec3::ZERO, Vec3::ZERO));
        // Rotation at the rim counts: 0.02 rad/s at 1 m radius is 2 cm/s.
        assert!(!m.update(Vec3::ZERO, Vec3::new(0.0, 0.0, 0.02)));
    }

    #[test]
    fn rejects_bad_ranges() {
        assert!(SettleParams { speed: 0.0, ..Default::default() }.validate().is_err());
        assert!(SettleParams { max_time: 0.1, window: 0.2, ..Default::default() }.validate().is_err());
        assert!(SettleParams::default().validate().is_ok());
    }
}
