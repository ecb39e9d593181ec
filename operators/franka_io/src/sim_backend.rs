//! The simulated Franka: limiter + simulator, one 1 kHz cycle at a time.

use palmflow_sim::Sim;

use crate::limiter::{CycleReport, FrankaIoError, FrankaLimits, LimitCounters, Limiter, NJ};

/// The robot state published every cycle.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct JointState {
    /// Simulated time at the end of the cycle [s].
    pub time_s: f64,
    /// Joint positions [rad].
    pub q: [f64; NJ],
    /// Joint velocities [rad/s].
    pub v: [f64; NJ],
    /// Measured joint torques [N m] (what was applied).
    pub tau_measured: [f64; NJ],
}

/// A [`Sim`] driven through a [`Limiter`].
pub struct SimFranka {
    sim: Sim,
    limiter: Limiter,
}

impl SimFranka {
    /// `tau_initial`: the torque considered applied before the first cycle (for a start at rest,
    /// the gravity torque at the initial configuration, so the rate limit does not drop the arm).
    pub fn new(sim: Sim, limits: FrankaLimits, tau_initial: &[f64; NJ]) -> Result<SimFranka, FrankaIoError> {
        Ok(SimFranka { sim, limiter: Limiter::new(limits, tau_initial)? })
    }

    /// The state before any cycle.
    pub fn state(&self) -> JointState {
        JointState { time_s: self.sim.time(), q: self.sim.q(), v: self.sim.v(), tau_measured: self.sim.tau_measured() }
    }

    /// One 1 ms cycle: limit `cmd` (None = no command arrived), step the simulator, return the new
    /// state. Allocation-free.
    pub fn cycle(&mut self, cmd: Option<&[f64; NJ]>) -> (JointState, CycleReport) {
        let v = self.sim.v();
        let (tau, rep) = self.limiter.apply(cmd, &v);
        self.sim.step(&tau);
        (self.state(), rep)
    }

    pub fn sim(&self) -> &Sim {
        &self.sim
    }
    pub fn sim_mut(&mut self) -> &mut Sim {
        &mut self.sim
    }
    pub fn counters(&self) -> &LimitCounters {
        self.limiter.counters()
    }
    pub fn limiter(&self) -> &Limiter {
        &self.limiter
    }
}
