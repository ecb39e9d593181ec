//! From C3 plans to a continuous EE command: solve-time shift, jump-free switching, expiry hold.

use crate::hermite::{EE_TRAJECTORY_MAX_KNOTS as MAX_KNOTS, EeSample, EeTrajectory};

/// Parameters of the [`TrajectoryGenerator`].
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TrajectoryParams {
    /// A plan whose state time is older than this is no longer followed: the generator holds the
    /// last commanded position with zero force. Seconds; default 0.3 (the C3 horizon, 4 x 0.075 s).
    pub max_plan_age_s: f64,
    /// Weight of the old value in the solve-time filter `tau <- (1 - a) tau_new + a tau`
    /// (the paper's authors use 0.95). Dimensionless in [0, 1); default 0.95.
    pub solve_time_filter: f64,
    /// Shift knot times by the filtered solve time (paper section V-C). Default true.
    pub shift_by_solve_time: bool,
}

impl Default for TrajectoryParams {
    fn default() -> Self {
        Self { max_plan_age_s: 0.3, solve_time_filter: 0.95, shift_by_solve_time: true }
    }
}

/// A parameter or plan the generator cannot use.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PlanError {
    #[error("trajectory parameter `{field}` = {value}: {rule}")]
    Param { field: &'static str, value: f64, rule: &'static str },
    #[error("plan has {x} states and {u} inputs; expected the same count, 1..={max}")]
    Shape { x: usize, u: usize, max: usize },
    #[error("plan field `{field}` is not finite (or dt <= 0); the plan was dropped and the previous one is kept")]
    NotFinite { field: &'static str },
}

impl TrajectoryParams {
    /// Checks every field; names the one that is wrong.
    pub fn validate(&self) -> Result<(), PlanError> {
        if !(self.max_plan_age_s.is_finite() && self.max_plan_age_s > 0.0) {
            return Err(PlanError::Param {
                field: "max_plan_age_s",
                value: self.max_plan_age_s,
                rule: "must be a positive number of seconds",
            });
        }
        if !(self.solve_time_filter >= 0.0 && self.solve_time_filter < 1.0) {
            return Err(PlanError::Param {
                field: "solve_time_filter",
                value: self.solve_time_filter,
                rule: "must be in [0, 1)",
            });
        }
        Ok(())
    }
}

/// The parts of a C3 plan the trajectory needs. `x[i]` is the 19-dim LCS state at knot `i`
/// (EE position `x[i][0..3]`, EE velocity `x[i][10..13]`), `u[i]` the force on the EE.
#[derive(Debug, Clone, Copy)]
pub struct PlanView<'a> {
    /// Time of the state the plan was solved from, s.
    pub t_state_s: f64,
    /// Knot spacing, s.
    pub dt_s: f64,
    /// Solve time of this plan (measured, or modelled in lockstep), s.
    pub solve_time_s: f64,
    pub x: &'a [[f64; 19]],
    pub u: &'a [[f64; 3]],
}

/// What the generator is commanding.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TrajectoryMode {
    /// No plan yet: holding the EE where it was first seen, zero force.
    NoPlan,
    /// Following the newest plan.
    Tracking,
    /// The newest plan is older than `max_plan_age_s`: holding the last commanded position.
    Expired,
}

/// Turns C3 plans into the [`EeTrajectory`] the OSC tracks.
#[derive(Debug, Clone)]
pub struct TrajectoryGenerator {
    params: TrajectoryParams,
    traj: EeTrajectory,
    mode: TrajectoryMode,
    has_hold: bool,
    plan_state_time_s: f64,
    filtered_solve_s: Option<f64>,
    plans_accepted: u64,
    plans_rejected: u64,
}

/// Gap below which a plan knot is considered to coincide with the switch knot, s.
const MIN_KNOT_GAP_S: f64 = 1e-4;

impl TrajectoryGenerator {
    pub fn new(params: TrajectoryParams) -> Result<Self, PlanError> {
        params.validate()?;
        Ok(Self {
            params,
            traj: EeTrajectory::default(),
            mode: TrajectoryMode::NoPlan,
            has_hold: false,
            plan_state_time_s: f64::NEG_INFINITY,
            filtered_solve_s: None,
            plans_accepted: 0,
            plans_rejected: 0,
        })
    }

    pub fn mode(&self) -> TrajectoryMode {
        self.mode
    }

    /// Filtered solve time used for the knot shift, s (0 before the first plan).
    pub fn filtered_solve_time_s(&self) -> f64 {
        self.filtered_solve_s.unwrap_or(0.0)
    }

    pub fn plans_accepted(&self) -> u64 {
        self.plans_accepted
    }

    pub fn plans_rejected(&self) -> u64 {
        self.plans_rejected
    }

    /// The trajectory as it is now (after the last [`update`](Self::update) or plan).
    pub fn trajectory(&self) -> &EeTrajectory {
        &self.traj
    }

    /// Takes a new plan at time `t_now_s`. The new trajectory starts from the current command
    /// (position, velocity, force) so the switch is continuous; plan knots at or before `t_now_s`
    /// are dropped. A bad plan is rejected and counted; the previous trajectory stays.
    pub fn on_plan(&mut self, plan: &PlanView<'_>, t_now_s: f64) -> Result<(), PlanError> {
        if let Err(e) = check_plan(plan) {
            self.plans_rejected += 1;
            return Err(e);
        }
        let a = self.params.solve_time_filter;
        let tau = match self.filtered_solve_s {
            None => plan.solve_time_s,
            Some(old) => (1.0 - a) * plan.solve_time_s + a * old,
        };
        self.filtered_solve_s = Some(tau);
        let shift = if self.params.shift_by_solve_time { tau } else { 0.0 };

        let current = self.has_command().then(|| self.traj.evaluate(t_now_s));
        self.traj.clear();
        if let Some(c) = current {
            let _ = self.traj.push(t_now_s, c.p.into(), c.v.into(), c.f.into()); // empty: cannot fail
        }
        for (i, (x, u)) in plan.x.iter().zip(plan.u).enumerate() {
            let t = plan.t_state_s + shift + i as f64 * plan.dt_s;
            if t <= t_now_s + MIN_KNOT_GAP_S {
                continue;
            }
            // check_plan bounds the knot count, so the trajectory cannot overflow.
            let _ = self.traj.push(t, [x[0], x[1], x[2]], [x[10], x[11], x[12]], *u);
        }
        if self.traj.n == 0 {
            // No command yet and every knot is already in the past: start at the plan's last knot.
            let (x, u) = (plan.x[plan.x.len() - 1], plan.u[plan.u.len() - 1]);
            let _ = self.traj.push(t_now_s, [x[0], x[1], x[2]], [0.0; 3], u);
        }
        self.plan_state_time_s = plan.t_state_s;
        self.mode = TrajectoryMode::Tracking;
        self.plans_accepted += 1;
        Ok(())
    }

    /// Advances to `t_now_s`: checks the plan age and falls back to a hold when needed.
    /// `p_ee_measured` is used only to latch the first hold before any plan has come.
    pub fn update(&mut self, t_now_s: f64, p_ee_measured: [f64; 3]) -> &EeTrajectory {
        match self.mode {
            TrajectoryMode::NoPlan if !self.has_hold => {
                self.traj = EeTrajectory::hold(t_now_s, p_ee_measured);
                self.has_hold = true;
            }
            TrajectoryMode::Tracking if t_now_s - self.plan_state_time_s > self.params.max_plan_age_s => {
                let p = self.traj.evaluate(t_now_s).p;
                self.traj = EeTrajectory::hold(t_now_s, p.into());
                self.mode = TrajectoryMode::Expired;
            }
            _ => {}
        }
        &self.traj
    }

    /// The command at `t_now_s` (call after [`update`](Self::update)).
    pub fn sample(&self, t_now_s: f64) -> EeSample {
        self.traj.evaluate(t_now_s)
    }

    fn has_command(&self) -> bool {
        self.mode != TrajectoryMode::NoPlan || self.has_hold
    }
}

fn check_plan(plan: &PlanView<'_>) -> Result<(), PlanError> {
    let (nx, nu) = (plan.x.len(), plan.u.len());
    if nx == 0 || nx != nu || nx >= MAX_KNOTS {
        return Err(PlanError::Shape { x: nx, u: nu, max: MAX_KNOTS - 1 });
    }
    if !plan.t_state_s.is_finite() {
        return Err(PlanError::NotFinite { field: "t_state_s" });
    }
    if !(plan.dt_s.is_finite() && plan.dt_s > 0.0) {
        return Err(PlanError::NotFinite { field: "dt_s" });
    }
    if !(plan.solve_time_s.is_finite() && plan.solve_time_s >= 0.0) {
        return Err(PlanError::NotFinite { field: "solve_time_s" });
    }
    if !plan.x.iter().flatten().all(|v| v.is_finite()) {
        return Err(PlanError::NotFinite { field: "x" });
    }
    if !plan.u.iter().flatten().all(|v| v.is_finite()) {
        return Err(PlanError::NotFinite { field: "u" });
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A plan moving the EE along x at `speed` from `x0`, force `fz`.
    fn plan(x0: f64, speed: f64, fz: f64) -> (Vec<[f64; 19]>, Vec<[f64; 3]>) {
        let dt = 0.075;
        let xs = (0..5)
            .map(|i| {
                let mut x = [0.0; 19];
                x[0] = x0 + speed * dt * i as f64;
                x[2] = 0.45;
                x[10] = speed;
                x
            })
            .collect();
        (xs, vec![[0.0, 0.0, fz]; 5])
    }

    #[test]
    fn knot_times_are_shifted_by_the_filtered_solve_time() {
        let mut g = TrajectoryGenerator::new(TrajectoryParams::default()).unwrap();
        let (x, u) = plan(0.5, 0.1, 10.0);
        g.update(1.0, [0.5, 0.0, 0.45]);
        g.on_plan(&PlanView { t_state_s: 1.0, dt_s: 0.075, solve_time_s: 0.02, x: &x, u: &u }, 1.0).unwrap();
        let tr = g.trajectory();
        // switch knot at t_now, then plan knots 0..4 shifted by 0.02 s.
        assert_eq!(tr.n, 6);
        assert!((tr.t_s[1] - 1.02).abs() < 1e-12);
        assert!((tr.t_s[5] - (1.02 + 4.0 * 0.075)).abs() < 1e-12);
        // Second plan: the filter moves 5 % of the way to the new solve time.
        g.on_plan(&PlanView { t_state_s: 1.05, dt_s: 0.075, solve_time_s: 0.04, x: &x, u: &u }, 1.06).unwrap();
        assert!((g.filtered_solve_time_s() - (0.05 * 0.04 + 0.95 * 0.02)).abs() < 1e-15);
    }

    #[test]
    fn switching_plans_never_jumps_the_command() {
        let mut g = TrajectoryGenerator::new(TrajectoryParams::default()).unwrap();
        g.update(0.0, [0.5, 0.0, 0.45]);
        let (x, u) = plan(0.5, 0.2, 5.0);
        g.on_plan(&PlanView { t_state_s: 0.0, dt_s: 0.075, solve_time_s: 0.0, x: &x, u: &u }, 0.0).unwrap();
        let t_switch = 0.05;
        let before = g.sample(t_switch);
        // A new plan that disagrees by 2 cm and a different force.
        let (x2, u2) = plan(0.53, -0.1, 12.0);
        g.on_plan(&PlanView { t_state_s: 0.04, dt_s: 0.075, solve_time_s: 0.0, x: &x2, u: &u2 }, t_switch).unwrap();
        let after = g.sample(t_switch);
        assert!((before.p - after.p).norm() < 1e-12, "position continuous");
        assert!((before.v - after.v).norm() < 1e-12, "velocity continuous");
        assert!((before.f - after.f).norm() < 1e-12, "force continuous");
        // And the new plan is reached at its later knots.
        let later = g.sample(0.04 + 0.15);
        assert!((later.p.x - (0.53 - 0.1 * 0.15)).abs() < 1e-12);
    }

    #[test]
    fn stale_plans_fall_back_to_a_zero_force_hold_and_resume() {
        let mut g = TrajectoryGenerator::new(TrajectoryParams::default()).unwrap();
        g.update(0.0, [0.55, 0.0, 0.45]);
        assert_eq!(g.mode(), TrajectoryMode::NoPlan);
        assert_eq!(g.sample(0.0).f.norm(), 0.0);
        let (x, u) = plan(0.55, 0.1, 13.0);
        g.on_plan(&PlanView { t_state_s: 0.0, dt_s: 0.075, solve_time_s: 0.0, x: &x, u: &u }, 0.0).unwrap();
        g.update(0.2, [0.0; 3]);
        assert_eq!(g.mode(), TrajectoryMode::Tracking);
        let p_at_expiry = g.sample(0.31).p;
        g.update(0.31, [0.0; 3]);
        assert_eq!(g.mode(), TrajectoryMode::Expired);
        let held = g.sample(5.0);
        assert!((held.p - p_at_expiry).norm() < 1e-12);
        assert_eq!(held.f.norm() + held.v.norm(), 0.0, "hold has zero force and velocity");
        g.on_plan(&PlanView { t_state_s: 5.0, dt_s: 0.075, solve_time_s: 0.0, x: &x, u: &u }, 5.0).unwrap();
        assert_eq!(g.mode(), TrajectoryMode::Tracking);
        assert!((g.sample(5.0).p - p_at_expiry).norm() < 1e-12, "resumes from the hold without a jump");
    }

    #[test]
    fn bad_plans_are_rejected_and_the_old_trajectory_kept() {
        let mut g = TrajectoryGenerator::new(TrajectoryParams::default()).unwrap();
        let (mut x, u) = plan(0.5, 0.1, 1.0);
        g.on_plan(&PlanView { t_state_s: 0.0, dt_s: 0.075, solve_time_s: 0.0, x: &x, u: &u }, 0.0).unwrap();
        let kept = *g.trajectory();
        x[2][11] = f64::NAN;
        assert_eq!(
            g.on_plan(&PlanView { t_state_s: 0.1, dt_s: 0.075, solve_time_s: 0.0, x: &x, u: &u }, 0.1),
            Err(PlanError::NotFinite { field: "x" })
        );
        assert!(matches!(
            g.on_plan(&PlanView { t_state_s: 0.1, dt_s: 0.075, solve_time_s: 0.0, x: &x[..3], u: &u }, 0.1),
            Err(PlanError::Shape { .. })
        ));
        assert_eq!(g.plans_rejected(), 2);
        assert_eq!(*g.trajectory(), kept);
        assert!(TrajectoryGenerator::new(TrajectoryParams { solve_time_filter: 1.0, ..Default::default() }).is_err());
        assert!(TrajectoryGenerator::new(TrajectoryParams { max_plan_age_s: f64::NAN, ..Default::default() }).is_err());
    }
}
