//! The Franka command limiter (see the crate doc for the rules and their order).

use serde::{Deserialize, Serialize};

/// Joints of the Panda.
pub const NJ: usize = 7;

/// Published Panda limits (libfranka 0.9.x) and the velocity brake gain.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct FrankaLimits {
    /// Torque limits [N m]. Default 87 (joints 1-4), 12 (5-7).
    pub tau_max: [f64; NJ],
    /// Largest torque change per cycle [N m]. Default 1.0 (1000 N m/s at 1 kHz).
    pub dtau_max: f64,
    /// Joint velocity limits [rad/s]. Default 2.175 (1-4), 2.61 (5-7).
    pub v_max: [f64; NJ],
    /// Braking gain above the velocity limit [N m s/rad]. Default 20 (1-4), 2 (5-7).
    pub brake_gain: [f64; NJ],
}

impl Default for FrankaLimits {
    fn default() -> Self {
        FrankaLimits {
            tau_max: [87.0, 87.0, 87.0, 87.0, 12.0, 12.0, 12.0],
            dtau_max: 1.0,
            v_max: [2.175, 2.175, 2.175, 2.175, 2.61, 2.61, 2.61],
            brake_gain: [20.0, 20.0, 20.0, 20.0, 2.0, 2.0, 2.0],
        }
    }
}

/// Bad limiter parameters.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum FrankaIoError {
    #[error(
        "franka limits: `{field}` must be {expected}, found {found}; use the published Panda values (FrankaLimits::default())"
    )]
    InvalidLimit { field: &'static str, expected: &'static str, found: String },
}

impl FrankaLimits {
    pub fn validate(&self) -> Result<(), FrankaIoError> {
        let pos = |field: &'static str, xs: &[f64]| -> Result<(), FrankaIoError> {
            if xs.iter().all(|x| x.is_finite() && *x > 0.0) {
                Ok(())
            } else {
                Err(FrankaIoError::InvalidLimit {
                    field,
                    expected: "finite and > 0 for every joint",
                    found: format!("{xs:?}"),
                })
            }
        };
        pos("tau_max", &self.tau_max)?;
        pos("v_max", &self.v_max)?;
        pos("dtau_max", &[self.dtau_max])?;
        if !self.brake_gain.iter().all(|x| x.is_finite() && *x >= 0.0) {
            return Err(FrankaIoError::InvalidLimit {
                field: "brake_gain",
                expected: "finite and >= 0 for every joint",
                found: format!("{:?}", self.brake_gain),
            });
        }
        Ok(())
    }
}

/// What happened to one cycle's command.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct CycleReport {
    pub missed: bool,
    pub rejected_nan: bool,
    pub velocity_braked: bool,
    pub torque_clamped: bool,
    pub rate_clamped: bool,
}

/// Cumulative counts (cycles, and per joint for the clamps).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct LimitCounters {
    pub cycles: u64,
    pub missed: u64,
    pub rejected_nan: u64,
    /// Cycles with at least one joint braked / clamped.
    pub velocity_braked: u64,
    pub torque_clamped: u64,
    pub rate_clamped: u64,
    pub velocity_braked_joint: [u64; NJ],
    pub torque_clamped_joint: [u64; NJ],
    pub rate_clamped_joint: [u64; NJ],
}

/// Enforces [`FrankaLimits`] on a stream of torque commands. Allocation-free.
#[derive(Clone, Debug)]
pub struct Limiter {
    limits: FrankaLimits,
    last: [f64; NJ],
    counters: LimitCounters,
}

impl Limiter {
    /// A limiter whose previous applied torque is `tau_initial` (e.g. the torque holding the
    /// initial state; zeros for a robot that starts unpowered).
    pub fn new(limits: FrankaLimits, tau_initial: &[f64; NJ]) -> Result<Limiter, FrankaIoError> {
        limits.validate()?;
        if !tau_initial.iter().all(|x| x.is_finite()) {
            return Err(FrankaIoError::InvalidLimit {
                field: "tau_initial",
                expected: "finite",
                found: format!("{tau_initial:?}"),
            });
        }
        let mut last = *tau_initial;
        for (t, m) in last.iter_mut().zip(&limits.tau_max) {
            *t = t.clamp(-m, *m);
        }
        Ok(Limiter { limits, last, counters: LimitCounters::default() })
    }

    /// One cycle: `cmd` is this cycle's command (`None` = none arrived), `v` the joint
    /// velocities [rad/s]. Returns the torque to apply.
    pub fn apply(&mut self, cmd: Option<&[f64; NJ]>, v: &[f64; NJ]) -> ([f64; NJ], CycleReport) {
        let mut rep = CycleReport::default();
        self.counters.cycles += 1;
        let mut tau = match cmd {
            None => {
                rep.missed = true;
                self.counters.missed += 1;
                self.last
            }
            Some(c) if c.iter().any(|x| !x.is_finite()) => {
                rep.rejected_nan = true;
                self.counters.rejected_nan += 1;
                self.last
            }
            Some(c) => *c,
        };
        let l = &self.limits;
        for i in 0..NJ {
            if v[i].is_finite() && v[i].abs() > l.v_max[i] {
                let excess = v[i] - v[i].clamp(-l.v_max[i], l.v_max[i]);
                tau[i] -= l.brake_gain[i] * excess;
                rep.velocity_braked = true;
                self.counters.velocity_braked_joint[i] += 1;
            }
            if tau[i].abs() > l.tau_max[i] {
                tau[i] = tau[i].clamp(-l.tau_max[i], l.tau_max[i]);
                rep.torque_clamped = true;
                self.counters.torque_clamped_joint[i] += 1;
            }
            let d = tau[i] - self.last[i];
            if d.abs() > l.dtau_max {
                tau[i] = self.last[i] + l.dtau_max.copysign(d);
                rep.rate_clamped = true;
                self.counters.rate_clamped_joint[i] += 1;
            }
        }
        self.counters.velocity_braked += u64::from(rep.velocity_braked);
        self.counters.torque_clamped += u64::from(rep.torque_clamped);
        self.counters.rate_clamped += u64::from(rep.rate_clamped);
        self.last = tau;
        (tau, rep)
    }

    /// The torque applied in the last cycle.
    pub fn last_applied(&self) -> &[f64; NJ] {
        &self.last
    }
    pub fn counters(&self) -> &LimitCounters {
        &self.counters
    }
    pub fn limits(&self) -> &FrankaLimits {
        &self.limits
    }
}
