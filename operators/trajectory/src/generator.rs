//! From C3 plans to a continuous EE command: jump-free switching, checks at the door, expiry hold.

use crate::hermite::{EE_TRAJECTORY_MAX_KNOTS as MAX_KNOTS, EeSample, EeTrajectory, Interpolation};
use palmflow_messages::{LCS_STATE_DIM, LcsParts};

/// Parameters of the [`TrajectoryGenerator`].
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TrajectoryParams {
    /// A plan whose first knot is older than this is no longer followed: the generator holds the
    /// EE where it is with zero force (and a plan already this old on arrival is rejected). Seconds; default 0.15, half of C3's horizon (4 x 0.075 s): an older plan has
    /// used up half of what it planned, and real-time plans arrive 1-15 ms after their state
    /// (the summary's `plan_age_ms`), so only a fault (a lost MPC, a cut or slow link) reaches it.
    pub max_plan_age_s: f64,
    /// The EE's own weight `m_ee g` (world, N), added to C3's input `u` to give the force the EE
    /// exerts on the environment: `f = u + m_ee g`. C3's `u` is the arm's force on the EE body
    /// (it includes holding the 0.37 kg disk, about 3.63 N up), while the OSC's model already
    /// carries the disk, so passing `u` straight through pushes 3.63 N too hard (the paper's
    /// code does). Default `[0, 0, -0.37 * 9.81]`; `[0, 0, 0]` reproduces the paper's code.
    pub ee_weight_n: [f64; 3],
    /// A plan whose first knot lies more than this ahead of now is rejected (a clock or stamp
    /// fault: it would never expire), s. Default 0.1.
    pub max_plan_lead_s: f64,
    /// Largest force on the EE (`|u|` at any knot) a plan may command, N. Default 50 (C3's input
    /// box of the tray task allows at most 33.2).
    pub max_force_n: f64,
    /// Every knot's EE position must lie in this box (world, m), else the plan is rejected.
    /// Default none.
    pub ee_box: Option<EeBox>,
    /// Plan knots less than this ahead of now are skipped: the command runs from its current
    /// position and velocity to the first knot beyond, s. Default 0.04 (about half of C3's knot
    /// spacing). A plan that arrives before its first knot (real time: C3 solved faster than the
    /// solve time it compensated) would otherwise make a segment of a few ms whose acceleration
    /// the OSC clamps, replan after replan: the EE ran away in every real-time run. Lockstep
    /// plans arrive at their first knot, which is skipped either way.
    pub min_knot_lead_s: f64,
    /// How the command runs between plan knots: `hermite` (ours, default: a cubic through the
    /// knots' positions and velocities) or `first_order_hold` (the paper's authors': linear
    /// positions, their slope, the planned velocities' finite difference as acceleration).
    pub interpolation: Interpolation,
    /// Where a new plan's trajectory starts: `command` (ours, default: from the current command's
    /// position and velocity, so a replan never jumps the setpoint; knots closer than
    /// `min_knot_lead_s` are skipped) or `plan` (the paper's authors': the plan's knots as they
    /// are, knot 0 being C3's initial state, the measured or latency-predicted EE; before knot 0
    /// it is held, `c3-dairlib-notes.md` 3.5). With `command` and plans faster than the knot
    /// spacing the setpoint keeps heading for knot 1 and never returns to the measured EE.
    pub start: PlanStart,
}

/// Where the trajectory of a new plan starts ([`TrajectoryParams::start`]).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum PlanStart {
    /// From the current command: continuous position and velocity (ours).
    #[default]
    Command,
    /// From the plan's own knot 0 (the paper's authors').
    Plan,
}

/// An axis-aligned box in world, m.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EeBox {
    /// Lower corner `[x, y, z]`, m.
    pub min: [f64; 3],
    /// Upper corner `[x, y, z]`, m.
    pub max: [f64; 3],
}

/// The EE disk's weight in world, N (0.37 kg, `models/panda_with_disk.urdf`).
pub const EE_DISK_WEIGHT_N: [f64; 3] = [0.0, 0.0, -0.37 * 9.81];

impl Default for TrajectoryParams {
    fn default() -> Self {
        Self {
            max_plan_age_s: 0.15,
            ee_weight_n: EE_DISK_WEIGHT_N,
            max_plan_lead_s: 0.1,
            max_force_n: 50.0,
            ee_box: None,
            min_knot_lead_s: 0.04,
            interpolation: Interpolation::Hermite,
            start: PlanStart::Command,
        }
    }
}

/// A parameter the generator cannot use.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("trajectory parameter `{field}` = {value}: {rule}")]
pub struct ParamError {
    pub field: &'static str,
    pub value: f64,
    pub rule: &'static str,
}

/// Why a plan was rejected at the door.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PlanError {
    #[error("plan has {x} states and {u} inputs; expected the same count, 1..={max}")]
    Shape { x: usize, u: usize, max: usize },
    #[error("plan field `{field}` is not finite (or dt <= 0); the plan was dropped and the previous one is kept")]
    NotFinite { field: &'static str },
    #[error("plan starts {lead_s:.3} s in the future (limit max_plan_lead_s); its stamp or a clock is wrong")]
    FromTheFuture { lead_s: f64 },
    #[error("plan is {age_s:.3} s old on arrival (limit max_plan_age_s)")]
    TooOld { age_s: f64 },
    #[error("plan is not newer than the one being followed (reordered or replayed)")]
    OutOfOrder,
    #[error("plan knot {knot}: EE position {value:.3} m on axis {axis} is outside ee_box")]
    OutsideEeBox { knot: usize, axis: usize, value: f64 },
    #[error("plan knot {knot}: force {norm_n:.1} N exceeds max_force_n")]
    ForceLimit { knot: usize, norm_n: f64 },
}

/// Why plans were rejected: one counter per [`PlanError`] kind, in [`PlanError::KINDS`] order.
pub type RejectionCounts = [u64; PlanError::KINDS.len()];

impl PlanError {
    /// The kinds of rejection, as reported (`snake_case`).
    pub const KINDS: [&'static str; 7] =
        ["shape", "not_finite", "from_the_future", "too_old", "out_of_order", "outside_ee_box", "force_limit"];

    /// Index of this error's kind in [`Self::KINDS`].
    pub fn kind(&self) -> usize {
        match self {
            PlanError::Shape { .. } => 0,
            PlanError::NotFinite { .. } => 1,
            PlanError::FromTheFuture { .. } => 2,
            PlanError::TooOld { .. } => 3,
            PlanError::OutOfOrder => 4,
            PlanError::OutsideEeBox { .. } => 5,
            PlanError::ForceLimit { .. } => 6,
        }
    }
}

impl TrajectoryParams {
    /// Checks every field; names the one that is wrong.
    pub fn validate(&self) -> Result<(), ParamError> {
        self.issues().next().map_or(Ok(()), Err)
    }

    /// Every rule the parameters break (the graph loader reports them all at once).
    pub fn issues(&self) -> impl Iterator<Item = ParamError> {
        let positive = |x: f64| x.is_finite() && x > 0.0;
        let mut v = Vec::new();
        let mut need = |ok: bool, field: &'static str, value: f64, rule: &'static str| {
            if !ok {
                v.push(ParamError { field, value, rule });
            }
        };
        need(
            positive(self.max_plan_age_s),
            "max_plan_age_s",
            self.max_plan_age_s,
            "must be a positive number of seconds",
        );
        let w = self.ee_weight_n.iter().copied().find(|w| !w.is_finite());
        need(w.is_none(), "ee_weight_n", w.unwrap_or(0.0), "must be finite (N, world)");
        need(positive(self.max_plan_lead_s), "max_plan_lead_s", self.max_plan_lead_s, "must be a positive number");
        need(positive(self.max_force_n), "max_force_n", self.max_force_n, "must be a positive number");
        let lead = self.min_knot_lead_s;
        need(lead.is_finite() && (0.0..=1.0).contains(&lead), "min_knot_lead_s", lead, "must be in [0, 1] s");
        if let Some(b) = &self.ee_box
            && let Some(a) = (0..3).find(|&a| !(b.min[a].is_finite() && b.max[a].is_finite() && b.min[a] < b.max[a]))
        {
            need(false, "ee_box", b.min[a], "needs finite min < max on every axis");
        }
        v.into_iter()
    }
}

/// The parts of a C3 plan the trajectory needs. `x[i]` is the 19-dim LCS state at knot `i`
/// (EE position and velocity through [`LcsParts`]), `u[i]` the force on the EE, knot `i` at
/// `t0_s + i dt_s`. C3 alone compensates its latency: it stamps knot 0 where its solve time puts
/// it, so the knots are taken as they come.
#[derive(Debug, Clone, Copy)]
pub struct PlanView<'a> {
    /// Time of knot 0, s.
    pub t0_s: f64,
    /// Knot spacing, s.
    pub dt_s: f64,
    pub x: &'a [[f64; LCS_STATE_DIM]],
    pub u: &'a [[f64; 3]],
}

/// What the generator is commanding.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TrajectoryMode {
    /// No plan yet: holding the EE where it was first seen, zero force.
    NoPlan,
    /// Following the newest plan.
    Tracking,
    /// The newest plan is older than `max_plan_age_s`: holding the EE where it was then.
    Expired,
}

/// Turns C3 plans into the [`EeTrajectory`] the OSC tracks.
#[derive(Debug, Clone)]
pub struct TrajectoryGenerator {
    params: TrajectoryParams,
    traj: EeTrajectory,
    mode: TrajectoryMode,
    has_hold: bool,
    plan_t0_s: f64,
    plans_accepted: u64,
    rejected: RejectionCounts,
    /// The first rejection of each kind, to say what was wrong (no heap data: kept in the loop).
    first_rejected: [Option<PlanError>; PlanError::KINDS.len()],
}

/// Gap below which a plan knot coincides with the switch knot, s (with `min_knot_lead_s` 0).
const MIN_KNOT_GAP_S: f64 = 1e-4;

impl TrajectoryGenerator {
    pub fn new(params: TrajectoryParams) -> Result<Self, ParamError> {
        params.validate()?;
        Ok(Self {
            params,
            traj: EeTrajectory::default(),
            mode: TrajectoryMode::NoPlan,
            has_hold: false,
            plan_t0_s: f64::NEG_INFINITY,
            plans_accepted: 0,
            rejected: [0; PlanError::KINDS.len()],
            first_rejected: Default::default(),
        })
    }

    pub fn mode(&self) -> TrajectoryMode {
        self.mode
    }

    /// Plans rejected, all reasons.
    pub fn plans_rejected(&self) -> u64 {
        self.rejected.iter().sum()
    }

    /// Plans rejected per reason ([`PlanError::KINDS`]).
    pub fn rejections(&self) -> &RejectionCounts {
        &self.rejected
    }

    /// The first rejection of each kind ([`PlanError::KINDS`] order), if any.
    pub fn first_rejections(&self) -> &[Option<PlanError>; PlanError::KINDS.len()] {
        &self.first_rejected
    }

    /// Plans taken.
    pub fn plans_accepted(&self) -> u64 {
        self.plans_accepted
    }

    /// The trajectory as it is now (after the last [`update`](Self::update) or plan).
    pub fn trajectory(&self) -> &EeTrajectory {
        &self.traj
    }

    /// Takes a new plan at time `t_now_s`. With `start: command` the new trajectory starts from
    /// the current command (position, velocity, force) so the switch is continuous; plan knots less than `min_knot_lead_s` after `t_now_s`
    /// are dropped. A plan is checked at the door: its shape, finite values, its age both ways
    /// (from the future, or already older than `max_plan_age_s`), newer than the plan being
    /// followed, every knot's force within `max_force_n` and EE position within `ee_box`. With
    /// `start: plan` the trajectory is the plan's knots as they are. A bad plan is rejected and
    /// counted by reason; the previous trajectory stays.
    pub fn on_plan(&mut self, plan: &PlanView<'_>, t_now_s: f64) -> Result<(), PlanError> {
        if let Err(e) = check_plan(plan).and_then(|()| self.check_admission(plan, t_now_s)) {
            self.rejected[e.kind()] += 1;
            self.first_rejected[e.kind()].get_or_insert_with(|| e.clone());
            return Err(e);
        }
        self.plans_accepted += 1;
        let current =
            (self.params.start == PlanStart::Command && self.has_command()).then(|| self.traj.evaluate(t_now_s));
        self.traj.clear();
        self.traj.interpolation = self.params.interpolation;
        self.plan_t0_s = plan.t0_s;
        self.mode = TrajectoryMode::Tracking;
        if self.params.start == PlanStart::Plan {
            for (i, (x, u)) in plan.x.iter().zip(plan.u).enumerate() {
                // check_plan bounds the knot count and the times increase: cannot fail.
                let _ = self.traj.push(plan.t0_s + i as f64 * plan.dt_s, x.p_ee(), x.v_ee(), self.env_force(*u));
            }
            return Ok(());
        }
        if let Some(c) = current {
            // Position and velocity continue from the current command (no jump); the force is the
            // new plan's, first-order hold at `t_now_s`: the plan's first input is the one to apply
            // now. (Holding the old command's force here delays every plan's force by up to one
            // knot: with replans faster than the knot spacing the first input is never applied.)
            let f = self.env_force(plan_force_at(plan, t_now_s));
            let _ = self.traj.push(t_now_s, c.p.into(), c.v.into(), f); // empty: cannot fail
        }
        for (i, (x, u)) in plan.x.iter().zip(plan.u).enumerate() {
            let t = plan.t0_s + i as f64 * plan.dt_s;
            if t <= t_now_s + self.params.min_knot_lead_s.max(MIN_KNOT_GAP_S) {
                continue;
            }
            // check_plan bounds the knot count, so the trajectory cannot overflow.
            let _ = self.traj.push(t, x.p_ee(), x.v_ee(), self.env_force(*u));
        }
        if self.traj.n == 0 {
            // No command yet and every knot is already in the past: start at the plan's last knot.
            let (x, u) = (plan.x[plan.x.len() - 1], plan.u[plan.u.len() - 1]);
            let _ = self.traj.push(t_now_s, x.p_ee(), [0.0; 3], self.env_force(u));
        }
        Ok(())
    }

    /// Advances to `t_now_s` and gives the command of this tick. Checks the plan age and falls
    /// back to a hold when needed: before the first plan, and when the plan expires, it holds
    /// the EE where it is measured (`p_ee_measured`) with zero velocity and force, until a plan
    /// comes.
    pub fn update(&mut self, t_now_s: f64, p_ee_measured: [f64; 3]) -> EeSample {
        match self.mode {
            TrajectoryMode::NoPlan if !self.has_hold => {
                self.traj = EeTrajectory::hold(t_now_s, p_ee_measured);
                self.has_hold = true;
            }
            TrajectoryMode::Tracking if t_now_s - self.plan_t0_s > self.params.max_plan_age_s => {
                self.traj = EeTrajectory::hold(t_now_s, p_ee_measured);
                self.mode = TrajectoryMode::Expired;
            }
            _ => {}
        }
        self.traj.evaluate(t_now_s)
    }

    /// The command at `t_s` as the trajectory stands (no expiry check; see [`update`](Self::update)).
    pub fn sample(&self, t_s: f64) -> EeSample {
        self.traj.evaluate(t_s)
    }

    /// The checks against now, the plan being followed and the limits.
    fn check_admission(&self, plan: &PlanView<'_>, t_now_s: f64) -> Result<(), PlanError> {
        let p = &self.params;
        let age_s = t_now_s - plan.t0_s;
        if -age_s > p.max_plan_lead_s {
            return Err(PlanError::FromTheFuture { lead_s: -age_s });
        }
        if age_s > p.max_plan_age_s {
            return Err(PlanError::TooOld { age_s });
        }
        if self.mode != TrajectoryMode::NoPlan && plan.t0_s <= self.plan_t0_s {
            return Err(PlanError::OutOfOrder);
        }
        for (knot, u) in plan.u.iter().enumerate() {
            let norm_n = (u[0] * u[0] + u[1] * u[1] + u[2] * u[2]).sqrt();
            if norm_n > p.max_force_n {
                return Err(PlanError::ForceLimit { knot, norm_n });
            }
        }
        if let Some(b) = &p.ee_box {
            for (knot, x) in plan.x.iter().enumerate() {
                let pe = x.p_ee();
                if let Some(axis) = (0..3).find(|&a| pe[a] < b.min[a] || pe[a] > b.max[a]) {
                    return Err(PlanError::OutsideEeBox { knot, axis, value: pe[axis] });
                }
            }
        }
        Ok(())
    }

    /// The force on the environment for C3's input `u` (force on the EE body).
    fn env_force(&self, u: [f64; 3]) -> [f64; 3] {
        std::array::from_fn(|i| u[i] + self.params.ee_weight_n[i])
    }

    fn has_command(&self) -> bool {
        self.mode != TrajectoryMode::NoPlan || self.has_hold
    }
}

/// The plan's force at `t_s` (first-order hold between its knots, knot `i` at `t0 + i dt`; the
/// end values outside).
fn plan_force_at(plan: &PlanView<'_>, t_s: f64) -> [f64; 3] {
    let n = plan.u.len();
    let s = ((t_s - plan.t0_s) / plan.dt_s).clamp(0.0, (n - 1) as f64);
    let i = (s.floor() as usize).min(n.saturating_sub(2));
    if n == 1 {
        return plan.u[0];
    }
    let w = s - i as f64;
    std::array::from_fn(|r| (1.0 - w) * plan.u[i][r] + w * plan.u[i + 1][r])
}

fn check_plan(plan: &PlanView<'_>) -> Result<(), PlanError> {
    let (nx, nu) = (plan.x.len(), plan.u.len());
    if nx == 0 || nx != nu || nx >= MAX_KNOTS {
        return Err(PlanError::Shape { x: nx, u: nu, max: MAX_KNOTS - 1 });
    }
    if !plan.t0_s.is_finite() {
        return Err(PlanError::NotFinite { field: "t0_s" });
    }
    if !(plan.dt_s.is_finite() && plan.dt_s > 0.0) {
        return Err(PlanError::NotFinite { field: "dt_s" });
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

    /// C3 alone compensates its latency: the knots are where its stamp puts them, unshifted.
    #[test]
    fn knot_times_are_the_plans_own() {
        let mut g = TrajectoryGenerator::new(TrajectoryParams { min_knot_lead_s: 0.0, ..Default::default() }).unwrap();
        let (x, u) = plan(0.5, 0.1, 10.0);
        g.update(1.0, [0.5, 0.0, 0.45]);
        g.on_plan(&PlanView { t0_s: 1.02, dt_s: 0.075, x: &x, u: &u }, 1.0).unwrap();
        let tr = g.trajectory();
        // The switch knot at now, then plan knots 0..4 at t0 + i dt.
        assert_eq!(tr.n, 6);
        assert_eq!(tr.t_s[0], 1.0);
        assert!((tr.t_s[1] - 1.02).abs() < 1e-12);
        assert!((tr.t_s[5] - (1.02 + 4.0 * 0.075)).abs() < 1e-12);
    }

    /// Real time: C3 solves in 1 ms but stamps its first knot 19 ms ahead (the solve time it
    /// compensates), and replans every 1 ms; the plans follow one line 5 mm ahead of the
    /// resting command. Blending into that first knot makes a segment of 19 ms or less per
    /// replan: the command accelerates at hundreds of m/s^2 (the OSC clamps it at 10, and the EE
    /// ran away). Skipping knots closer than `min_knot_lead_s` keeps it under the clamp (7.7).
    #[test]
    fn plans_that_arrive_before_their_first_knot_make_no_short_segments() {
        let peak_accel = |min_knot_lead_s: f64| {
            let mut g = TrajectoryGenerator::new(TrajectoryParams { min_knot_lead_s, ..Default::default() }).unwrap();
            g.update(0.0, [0.5, 0.0, 0.45]);
            let mut peak: f64 = 0.0;
            for k in 0..200 {
                let now = 1e-3 * k as f64;
                let (x, u) = plan(0.505 + 0.1 * (now + 0.019), 0.1, 0.0);
                g.on_plan(&PlanView { t0_s: now + 0.019, dt_s: 0.075, x: &x, u: &u }, now).unwrap();
                peak = peak.max(g.sample(now).a.norm());
            }
            peak
        };
        let (skipped, blended) = (peak_accel(0.04), peak_accel(0.0));
        assert!(skipped < 10.0, "with the default lead the command accelerates at {skipped} m/s^2");
        assert!(blended > 50.0, "the short segments reach {blended} m/s^2 (the test would not see the fault)");
    }

    /// The authors' start: each plan's trajectory begins at its own knot 0 (C3's initial state),
    /// so with replans faster than the knot spacing the setpoint returns to where C3 saw the EE
    /// each time; from the current command it ratchets on toward knot 1 plan after plan.
    #[test]
    fn a_plan_start_returns_to_the_plans_knot_0_each_replan() {
        let run = |start: PlanStart| {
            let params = TrajectoryParams { start, interpolation: Interpolation::FirstOrderHold, ..Default::default() };
            let mut g = TrajectoryGenerator::new(params).unwrap();
            g.update(0.0, [0.5, 0.0, 0.45]);
            // The EE stays at 0.5 and every plan, 25 ms apart, puts knot 1 at 0.6.
            let mut x = vec![[0.0; 19]; 5];
            for (i, k) in x.iter_mut().enumerate() {
                k[0] = if i == 0 { 0.5 } else { 0.6 };
                k[2] = 0.45;
            }
            let u = vec![[-10.0, 0.0, 0.0]; 5];
            let mut p = 0.0;
            for k in 0..20 {
                let t = 0.025 * k as f64;
                g.on_plan(&PlanView { t0_s: t, dt_s: 0.075, x: &x, u: &u }, t).unwrap();
                p = g.update(t + 0.024, [0.5, 0.0, 0.45]).p.x;
            }
            p
        };
        let (authors, ours) = (run(PlanStart::Plan), run(PlanStart::Command));
        // Knot 0 to knot 1 is 10 cm in 75 ms: 24 ms along is 3.2 cm.
        assert!((authors - 0.532).abs() < 1e-9, "from knot 0 each time: {authors}");
        assert!(ours > 0.59, "from the current command the setpoint reaches knot 1: {ours}");
    }

    #[test]
    fn switching_plans_never_jumps_the_position() {
        let mut g = TrajectoryGenerator::new(TrajectoryParams::default()).unwrap();
        g.update(0.0, [0.5, 0.0, 0.45]);
        let (x, u) = plan(0.5, 0.2, 5.0);
        g.on_plan(&PlanView { t0_s: 0.0, dt_s: 0.075, x: &x, u: &u }, 0.0).unwrap();
        let t_switch = 0.05;
        let before = g.sample(t_switch);
        // A new plan that disagrees by 2 cm and a different force.
        let (x2, u2) = plan(0.53, -0.1, 12.0);
        g.on_plan(&PlanView { t0_s: 0.04, dt_s: 0.075, x: &x2, u: &u2 }, t_switch).unwrap();
        let after = g.sample(t_switch);
        assert!((before.p - after.p).norm() < 1e-12, "position continuous");
        assert!((before.v - after.v).norm() < 1e-12, "velocity continuous");
        // The force is the new plan's from the switch on (its u is constant here).
        let w = EE_DISK_WEIGHT_N[2];
        assert!((after.f.z - (12.0 + w)).abs() < 1e-12, "force {}", after.f.z);
        // And the new plan is reached at its later knots.
        let later = g.sample(0.04 + 0.15);
        assert!((later.p.x - (0.53 - 0.1 * 0.15)).abs() < 1e-12);
    }

    /// C3 replans every 20 ms with 20 ms latency while its knots are 75 ms apart: the force
    /// commanded right after each switch must be the new plan's first input (first-order hold at
    /// the switch time), not a blend that starts from the previous command and heads for knot 1.
    /// (Holding the old force at the switch knot dropped knot 0, so u_0 was never applied.)
    #[test]
    fn fast_replans_apply_each_plans_first_input() {
        let p = TrajectoryParams { ee_weight_n: [0.0; 3], ..Default::default() };
        let mut g = TrajectoryGenerator::new(p).unwrap();
        g.update(0.0, [0.5, 0.0, 0.45]);
        let (latency, period) = (0.02, 0.02);
        for j in 0..10 {
            let t_state = j as f64 * period;
            let t_now = t_state + latency;
            let (x, mut u) = plan(0.5, 0.0, 0.0);
            // First input -10 N, the later ones 0: what C3 wants now differs from knot 1.
            for (i, ui) in u.iter_mut().enumerate() {
                ui[0] = if i == 0 { -10.0 } else { 0.0 };
            }
            g.on_plan(&PlanView { t0_s: t_state + latency, dt_s: 0.075, x: &x, u: &u }, t_now).unwrap();
            let f = g.sample(t_now).f.x;
            assert!((f + 10.0).abs() < 1e-9, "replan {j}: force {f} at the switch, want u_0 = -10");
            // 10 ms later the hold has moved 10/75 of the way to knot 1.
            let f10 = g.sample(t_now + 0.01).f.x;
            assert!((f10 - (-10.0 + 10.0 * 0.01 / 0.075)).abs() < 1e-9, "replan {j}: {f10}");
        }
    }

    #[test]
    fn the_ee_weight_is_taken_out_of_the_force() {
        let mut g = TrajectoryGenerator::new(TrajectoryParams::default()).unwrap();
        // Holding the EE alone: C3's u is m_ee g up; the EE pushes nothing on the environment.
        let (x, u) = plan(0.5, 0.0, 0.37 * 9.81);
        g.on_plan(&PlanView { t0_s: 0.0, dt_s: 0.075, x: &x, u: &u }, 0.0).unwrap();
        for t in [0.0, 0.1, 0.3] {
            assert!(g.sample(t).f.norm() < 1e-12, "t {t}: {:?}", g.sample(t).f);
        }
        let bad = TrajectoryParams { ee_weight_n: [0.0, f64::NAN, 0.0], ..Default::default() };
        assert!(TrajectoryGenerator::new(bad).is_err());
    }

    #[test]
    fn stale_plans_fall_back_to_a_zero_force_hold_and_resume() {
        let mut g = TrajectoryGenerator::new(TrajectoryParams::default()).unwrap();
        g.update(0.0, [0.55, 0.0, 0.45]);
        assert_eq!(g.mode(), TrajectoryMode::NoPlan);
        assert_eq!(g.sample(0.0).f.norm(), 0.0);
        let (x, u) = plan(0.55, 0.1, 13.0);
        g.on_plan(&PlanView { t0_s: 0.0, dt_s: 0.075, x: &x, u: &u }, 0.0).unwrap();
        let limit = TrajectoryParams::default().max_plan_age_s;
        g.update(0.9 * limit, [0.0; 3]);
        assert_eq!(g.mode(), TrajectoryMode::Tracking);
        // The EE is measured 1 cm off the command at expiry: the hold is where the EE is.
        let p_at_expiry = [0.57, 0.01, 0.45];
        let p_hold = nalgebra::Vector3::from(p_at_expiry);
        let first = g.update(limit + 0.01, p_at_expiry);
        assert_eq!(g.mode(), TrajectoryMode::Expired);
        assert_eq!(first.p, p_hold);
        let held = g.update(5.0, [0.0; 3]);
        assert_eq!(held.p, p_hold, "the hold stays where it began");
        assert_eq!(held.f.norm() + held.v.norm(), 0.0, "hold has zero force and velocity");
        g.on_plan(&PlanView { t0_s: 5.0, dt_s: 0.075, x: &x, u: &u }, 5.0).unwrap();
        assert_eq!(g.mode(), TrajectoryMode::Tracking);
        assert_eq!(g.sample(5.0).p, p_hold, "resumes from the hold without a jump");
    }

    #[test]
    fn bad_plans_are_rejected_and_the_old_trajectory_kept() {
        let mut g = TrajectoryGenerator::new(TrajectoryParams::default()).unwrap();
        let (mut x, u) = plan(0.5, 0.1, 1.0);
        g.on_plan(&PlanView { t0_s: 0.0, dt_s: 0.075, x: &x, u: &u }, 0.0).unwrap();
        let kept = *g.trajectory();
        x[2][11] = f64::NAN;
        assert_eq!(
            g.on_plan(&PlanView { t0_s: 0.1, dt_s: 0.075, x: &x, u: &u }, 0.1),
            Err(PlanError::NotFinite { field: "x" })
        );
        assert!(matches!(
            g.on_plan(&PlanView { t0_s: 0.1, dt_s: 0.075, x: &x[..3], u: &u }, 0.1),
            Err(PlanError::Shape { .. })
        ));
        assert_eq!(g.plans_rejected(), 2);
        assert_eq!(*g.trajectory(), kept);
        assert!(TrajectoryGenerator::new(TrajectoryParams { max_plan_age_s: f64::NAN, ..Default::default() }).is_err());
    }

    #[test]
    fn plans_are_checked_at_the_door_and_counted_by_reason() {
        let p = TrajectoryParams {
            ee_box: Some(EeBox { min: [0.3, -0.2, 0.3], max: [0.7, 0.2, 0.8] }),
            ..Default::default()
        };
        let mut g = TrajectoryGenerator::new(p).unwrap();
        let (x, u) = plan(0.5, 0.1, 10.0);
        fn view<'a>(t: f64, x: &'a [[f64; 19]], u: &'a [[f64; 3]]) -> PlanView<'a> {
            PlanView { t0_s: t, dt_s: 0.075, x, u }
        }
        g.on_plan(&view(1.0, &x, &u), 1.0).unwrap();
        let kept = *g.trajectory();
        // From the future (0.2 s ahead, limit 0.1): it would never expire.
        assert!(matches!(g.on_plan(&view(1.3, &x, &u), 1.1), Err(PlanError::FromTheFuture { .. })));
        // Already too old on arrival.
        assert!(matches!(g.on_plan(&view(1.05, &x, &u), 1.4), Err(PlanError::TooOld { .. })));
        // Not newer than the plan being followed (replayed / reordered).
        assert_eq!(g.on_plan(&view(1.0, &x, &u), 1.01), Err(PlanError::OutOfOrder));
        assert_eq!(g.on_plan(&view(0.99, &x, &u), 1.01), Err(PlanError::OutOfOrder));
        // A force of 1e6 N, an EE outside the box.
        let mut big = u.clone();
        big[2][2] = -1e6;
        assert!(matches!(g.on_plan(&view(1.02, &x, &big), 1.02), Err(PlanError::ForceLimit { knot: 2, .. })));
        let mut far = x.clone();
        far[3][0] = 1.5;
        assert!(matches!(
            g.on_plan(&view(1.02, &far, &u), 1.02),
            Err(PlanError::OutsideEeBox { knot: 3, axis: 0, .. })
        ));
        assert_eq!(*g.trajectory(), kept, "every rejected plan left the trajectory alone");
        assert_eq!(g.plans_accepted(), 1);
        let by = |k: &str| g.rejections()[PlanError::KINDS.iter().position(|n| *n == k).unwrap()];
        assert_eq!(
            [by("from_the_future"), by("too_old"), by("out_of_order"), by("force_limit"), by("outside_ee_box")],
            [1, 1, 2, 1, 1]
        );
        assert_eq!(g.plans_rejected(), 6);
        // A good newer plan is taken.
        g.on_plan(&view(1.02, &x, &u), 1.03).unwrap();
        assert_eq!(g.plans_accepted(), 2);
        let bad = TrajectoryParams { max_force_n: 0.0, ..Default::default() };
        assert!(TrajectoryGenerator::new(bad).is_err());
    }
}
