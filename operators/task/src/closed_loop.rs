//! The tray-retrieval task in closed loop, without the runtime: one thread, deterministic,
//! simulated time only (feature `closed-loop`).
//!
//! Every 1 ms tick `k` (time `t = k dt`, `dt` = the sim's control period):
//!
//! ```text
//! joint state (q, v)  --FK-->  p_ee, v_ee                                  (EeKinematics)
//! tray pose of the sim at capture ticks (10 Hz) + seeded noise, delivered `pose_latency` later
//!                     -->  TrayFilter.measure(t_capture, ..) ; TrayFilter.estimate(t)
//! x = lcs_state(p_ee, v_ee, tray)  -->  TaskSequencer.update(t, x) -> x_des, outcome
//! every c3_period:   C3Controller.step(x, x_des, t, c3_latency) -> plan, delivered at t + c3_latency
//! delivered plan  -->  TrajectoryGenerator.on_plan(t_state = t_solve, solve_time = c3_latency)
//! TrajectoryGenerator.update(t)  -->  Osc.tick(q, v, t, new trajectory?) -> tau
//! SimFranka.cycle(tau): Franka limiter + one sim step
//! ```
//!
//! C3's computation is modelled in sim time: the plan solved from the state at `t` is applied
//! from `t + c3_latency`, and both the plan's knot times and the latency compensation use that
//! latency. The wall time of every C3 call is measured for the report only (no decision reads
//! the wall clock). A plan whose status is not [`palmflow_c3::SolveStatus::has_plan`] is not
//! delivered (the trajectory keeps the previous one; it is counted).
//!
//! [`run`] returns a [`Summary`] (task outcome, the time each target was reached, whether the tray
//! was held during the idle times, where it came to rest, counters, the C3 wall-time
//! percentiles) and, if asked, a time series ([`Sample`]) for plots; [`robustness_sweep`] repeats
//! the task over seeds of sensor noise and initial tray offset.
//!
//! What it takes to succeed (measured with this harness; the defaults of
//! [`ClosedLoopConfig::from_repo`]):
//! - palmflow-trajectory applies each plan's *first* force at the switch (it used to keep the
//!   previous command's force, so with 20 ms replans and 75 ms knots `u_0` was never applied) and
//!   subtracts the EE's weight from C3's `u` (the OSC's model carries the disk already);
//! - soft lateral OSC impedance ([`tray_osc_params`]): C3's two-iteration plans hold the EE at
//!   the workspace edge while asking for -10 N along x; with the authors' Kp = 200 the PD cancels
//!   that force and the drag stalls with the tray lifted and tilted on its far rim;
//! - `params/c3_tray_tuned.yaml`: EE x limit 0.35 (not 0.4) and tray velocity weight 50 (not 5).
//!
//! What decides a run (measured over sweep seeds 1-30): whether the palm is under the tray when
//! the lift starts. The drag ends with the EE at its x limit 13-17 cm behind the tray's centre
//! (the tray travels 25 cm, the EE 20 cm); as the tray slows on the supports the palm returns +x
//! and slides under it, until the tray's weight is mostly on the palm (palm friction 0.5 on ~6 N
//! against the supports' 0.18 on ~3.5 N): from then on (about 1.0 s) the tray rides along with
//! the palm and the offset is frozen — within 1 mm over a 2 s hold, and also when the EE target
//! is moved under the tray (the palm carries the tray +x, 7.0 cm off throughout). So the offset
//! is decided in the 0.8-0.95 s slide, by where the tray stops (0.45 in held runs, 0.475-0.49 in
//! lost ones) and how fast the palm returns; it is sensitive to the pose stream (the same seeds
//! at 30 Hz poses: 4 of 10 held; estimator PSD changes move single seeds both ways). When the
//! lift starts with the tray's centre within about 6.5 cm of the palm's (radius 7.25 cm) the
//! tray is lifted flat; from about 6.9 cm on it tips over the palm's rim (30-90 deg) and slides
//! back onto the supports. [`ClosedLoopConfig::osc_after_first_target`] = the authors' OSC
//! ([`OscParams::default`], lateral Kp 200, Kd 20; graph.yaml's `osc` schedule) makes the palm
//! return faster: 22 of 30 seeds held (9 of seeds 1-10), against 16 of 30 (8 of 10) with the
//! soft gains throughout.
//!
//! The defaults mirror graph.yaml: that schedule and the task's [`crate::PalmGate`] with 2
//! retries (lift only with the estimated tray centre within 6.8 cm of the palm's for 0.1 s;
//! otherwise, 1 s after the idle time, put the tray back on the supports and drag again). The gate
//! cannot move the palm under the tray (see above); it stops lifts that would drop the tray, and
//! a retry starts the drag over. Without retries, over seeds 1-30: 22 succeed, 6 end
//! PalmNotUnderTray at about 2.3 s (the tray resting on the palm and supports), seed 30 is lost
//! after a late release (TrayLost), seed 5 does not reach the third target (TimeLimit). With 2
//! retries the harness still holds 22 of 30: the second drag of its six retried seeds (11, 13,
//! 16, 17, 25, 29) does not reach target 1 before the 20 s limit. The graph
//! does better: `palmflow experiment sweep` (the task's own verdict), seeds 1-20, 20 of 20 (the 7 retried runs, seeds 7,
//! 8, 9, 13, 16, 17, 19, all succeed after one retry, at 8.4-8.6 s); 13 of 20 without retries.
//! The harness's pose stream differs from the graph's (10 Hz with 1 mm noise here; in the graph
//! about 20 Hz, the pose pipeline being busy for 50 ms per 30 Hz frame, with about 0.1 mm error),
//! so their per-seed outcomes differ.

use std::collections::VecDeque;
use std::path::{Path, PathBuf};
use std::time::Instant;

use nalgebra::{UnitQuaternion, Vector3};
use palmflow_c3::{C3Controller, C3Error, C3Params, Scene};
use palmflow_franka_io::{FrankaIoError, FrankaLimits, SimFranka};
use palmflow_model::{Model, ModelError};
use palmflow_osc::{JointState as OscJointState, Osc, OscError, OscParams, OscStatus};
use palmflow_sim::{Sim, SimError};
use palmflow_state_estimation::{
    EeKinematics, FilterParamError, TrayEstimate, TrayFilter, TrayFilterParams, lcs_state,
};
use palmflow_trajectory::{EE_TRAJECTORY_MAX_KNOTS, PlanView, TrajectoryGenerator, TrajectoryMode, TrajectoryParams};

use crate::{MAX_TARGETS, PalmGate, TaskOutcome, TaskParamError, TaskParams, TaskSequencer};

/// Most C3 plans in flight (solved, not yet delivered) at once.
pub const MAX_PLANS_IN_FLIGHT: usize = 32;
/// Most tray pose measurements in flight at once.
pub const MAX_POSES_IN_FLIGHT: usize = 64;

/// Why a closed-loop run could not be set up.
#[derive(Debug, thiserror::Error)]
pub enum ClosedLoopError {
    #[error("closed loop: simulator: {0}")]
    Sim(#[from] SimError),
    #[error("closed loop: robot model: {0}")]
    Model(#[from] ModelError),
    #[error("closed loop: C3: {0}")]
    C3(#[from] C3Error),
    #[error("closed loop: OSC: {0}")]
    Osc(#[from] OscError),
    #[error("closed loop: Franka limits: {0}")]
    Franka(#[from] FrankaIoError),
    #[error("closed loop: task: {0}")]
    Task(#[from] TaskParamError),
    #[error("closed loop: tray filter: {0}")]
    Filter(#[from] FilterParamError),
    #[error("closed loop: trajectory: {0}")]
    Trajectory(#[from] palmflow_trajectory::PlanError),
    #[error("closed loop: reading `{path}`: {message}")]
    Io { path: PathBuf, message: String },
    #[error("closed loop: `{field}` = {value}: {rule}")]
    Param { field: &'static str, value: String, rule: &'static str },
}

/// Seeded sensor noise on the tray pose measurements (Gaussian, per axis).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PoseNoise {
    /// Position noise standard deviation, m. 0 = none.
    pub pos_std_m: f64,
    /// Orientation noise standard deviation (rotation vector, per axis), rad. 0 = none.
    pub rot_std_rad: f64,
    /// Seed of the noise generator.
    pub seed: u64,
}

impl Default for PoseNoise {
    fn default() -> Self {
        Self { pos_std_m: 0.0, rot_std_rad: 0.0, seed: 1 }
    }
}

/// Everything a closed-loop run needs. [`ClosedLoopConfig::from_repo`] gives the paper's task.
#[derive(Debug, Clone)]
pub struct ClosedLoopConfig {
    /// Sim scene file (e.g. `models/scenes/tray_supports.yaml`).
    pub scene_file: PathBuf,
    /// Offset added to the scene's initial tray position, m (world).
    pub tray_offset_m: [f64; 3],
    /// Replaces the scene's initial EE position (IK, disk flat), m. Default none.
    pub ee_initial_m: Option<[f64; 3]>,
    /// Robot URDF for the estimator's FK and the OSC (the arm with the EE disk).
    pub robot_urdf: PathBuf,
    pub c3: C3Params,
    /// The contact scene of C3's LCS (default: `Scene::from_kind(c3.scene)`).
    pub c3_scene: Scene,
    pub task: TaskParams,
    pub osc: OscParams,
    /// OSC parameters from the tick the first target is reached on (re-centring the palm under
    /// the tray, the lift, the place); default (as graph.yaml's `osc` schedule) the authors'
    /// [`OscParams::default`]; `None` keeps `osc` throughout.
    /// The drag needs the soft lateral impedance of [`tray_osc_params`]; carrying the tray
    /// profits from stiff lateral gains (see the module docs).
    pub osc_after_first_target: Option<OscParams>,
    pub trajectory: TrajectoryParams,
    pub tray_filter: TrayFilterParams,
    pub franka_limits: FrankaLimits,
    /// C3 is called every `c3_period_s` of sim time (rounded to ticks). Default 0.02 s.
    pub c3_period_s: f64,
    /// Modelled C3 computation latency: a plan solved at `t` is applied from `t + c3_latency_s`
    /// (rounded to ticks). Default 0.02 s (so with the default period C3 solves back to back at
    /// 50 Hz, like the paper's 30-60 Hz).
    pub c3_latency_s: f64,
    /// Tray pose capture period, s. Default 0.1 (10 Hz motion capture).
    pub pose_period_s: f64,
    /// Tray pose latency (capture to delivery), s. Default 0.05.
    pub pose_latency_s: f64,
    pub pose_noise: PoseNoise,
    /// Stop after this much sim time even if the task is still running, s. Default 25.
    pub max_sim_time_s: f64,
    /// Record a [`Sample`] every this many ticks; 0 = no time series. Default 0.
    pub record_every: usize,
    /// After a success the loop keeps running this long (C3 keeps the last target) so the
    /// summary can say where the tray comes to rest, s. Default 1.5.
    pub settle_s: f64,
}

/// The OSC parameters of the tray task: [`OscParams::default`] (the paper authors' values)
/// except the EE position gains along world x and y, `Kp = 20 1/s^2`, `Kd = 2 sqrt(20) 1/s`
/// (z keeps 200 / 20). With the authors' lateral stiffness the PD cancels the friction force C3
/// plans for the retrieval (its two-iteration plans hold the EE position at the workspace edge
/// while they ask for -10 N along x): the palm pushes ~0 N tangentially and the drag stalls.
/// With a soft lateral impedance the planned force acts and the tray slides onto the palm.
pub fn tray_osc_params() -> OscParams {
    let mut p = OscParams::default();
    for i in 0..2 {
        p.position.kp_per_s2[i] = 20.0;
        p.position.kd_per_s[i] = 2.0 * 20.0f64.sqrt();
    }
    p
}

/// The repository root (this crate lives in `operators/task`).
pub fn repo_root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

impl ClosedLoopConfig {
    /// The paper's tray retrieval as tuned for palmflow-sim, with graph.yaml's task and OSC
    /// settings: `models/scenes/tray_supports.yaml`, `params/c3_tray_tuned.yaml` (Table III with
    /// two marked deviations), Table I targets with the default [`PalmGate`] at target 1,
    /// [`tray_osc_params`] (the authors' OSC with soft lateral gains) until target 1 and the
    /// authors' OSC from then on, 10 Hz tray poses 50 ms late, C3 every 20 ms with a modelled
    /// 20 ms latency, no noise, no offset.
    pub fn from_repo(root: &Path) -> Result<Self, ClosedLoopError> {
        let c3_file = root.join("params/c3_tray_tuned.yaml");
        let c3 = C3Params::from_yaml_file(&c3_file)?;
        Ok(Self {
            scene_file: root.join("models/scenes/tray_supports.yaml"),
            tray_offset_m: [0.0; 3],
            ee_initial_m: None,
            robot_urdf: root.join("models/panda_with_disk.urdf"),
            c3_scene: Scene::from_kind(c3.scene),
            c3,
            task: TaskParams {
                palm_gate: Some(PalmGate { retries: 2, ..PalmGate::default() }),
                ..TaskParams::default()
            },
            osc: tray_osc_params(),
            osc_after_first_target: Some(OscParams::default()),
            trajectory: TrajectoryParams::default(),
            tray_filter: TrayFilterParams::default(),
            franka_limits: FrankaLimits::default(),
            c3_period_s: 0.02,
            c3_latency_s: 0.02,
            pose_period_s: 0.1,
            pose_latency_s: 0.05,
            pose_noise: PoseNoise::default(),
            max_sim_time_s: 25.0,
            record_every: 0,
            settle_s: 1.5,
        })
    }

    /// [`Self::from_repo`] of this source tree.
    pub fn paper() -> Result<Self, ClosedLoopError> {
        Self::from_repo(&repo_root())
    }
}

/// One row of the time series (ground truth from the sim unless named otherwise).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sample {
    pub t_s: f64,
    /// EE position (FK of the measured joints), m.
    pub p_ee: [f64; 3],
    /// EE position the OSC tracks this tick, m.
    pub p_ee_des: [f64; 3],
    /// Tray frame origin, m.
    pub p_tray: [f64; 3],
    /// Estimated tray position (filter), m (NaN before the first pose).
    pub p_tray_est: [f64; 3],
    /// Tray frame origin velocity, m/s.
    pub v_tray: [f64; 3],
    /// Estimated tray velocity (filter), m/s (NaN before the first pose).
    pub v_tray_est: [f64; 3],
    /// Tray tilt (angle of its z axis from world z), deg.
    pub tray_tilt_deg: f64,
    /// Tray target of the current phase, m.
    pub tray_target: [f64; 3],
    pub phase: usize,
    /// The OSC's desired EE force on the environment, N.
    pub f_des: [f64; 3],
    /// Contact force of the palm on the tray (sim), N (compare with `f_des`).
    pub f_palm: [f64; 3],
    /// Total force of the supports on the tray (sim), N.
    pub f_supports: [f64; 3],
}

/// What a run measured that does not depend on the machine (compare two runs with `==`).
#[derive(Debug, Clone, PartialEq)]
pub struct RunSummary {
    pub outcome: TaskOutcome,
    /// When each target was first reached (sim time, s), per target of the task.
    pub reached_at_s: Vec<Option<f64>>,
    /// Per target: the largest distance of the tray (ground truth) from it during its idle time
    /// (after it was reached, before the next target was given), m. The sequencer, like the
    /// paper's, does not check this: a tray that slides off the palm during the 3 s hold back
    /// onto the supports "reaches" the third target at once.
    pub max_idle_excursion_m: Vec<f64>,
    /// Every idle excursion stayed within twice the reach threshold (the tray was held).
    pub held_every_target: bool,
    /// Sim time at the end of the run, s.
    pub sim_time_s: f64,
    pub ticks: u64,
    /// C3 calls, and those whose status had no plan (not delivered).
    pub c3_solves: u64,
    pub c3_failed: u64,
    /// Largest tray tilt over the run (ground truth), deg.
    pub max_tray_tilt_deg: f64,
    /// Tray position (ground truth) when the outcome was decided, m.
    pub final_tray_m: [f64; 3],
    /// After a success and `settle_s` more: where the tray came to rest (ground truth).
    pub settled: Option<SettledTray>,
    /// Largest distance between the filter's tray estimate and the truth (after the first pose), m.
    pub max_tray_estimate_error_m: f64,
    /// Largest OSC EE position error, m.
    pub max_ee_tracking_error_m: f64,
    /// OSC ticks whose QP failed (previous torque repeated).
    pub osc_qp_failures: u64,
    /// Ticks in which the OSC's EE acceleration command was clamped.
    pub osc_acceleration_clamped: u64,
    /// Cycles in which the Franka limiter clamped torque / torque rate / braked a joint.
    pub franka_torque_clamped: u64,
    pub franka_rate_clamped: u64,
    pub franka_velocity_braked: u64,
    /// Ticks in which the trajectory generator held because plans were too old.
    pub trajectory_expired_ticks: u64,
}

/// The tray `settle_s` after a success (ground truth).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SettledTray {
    /// Position, m.
    pub p_m: [f64; 3],
    /// Speed of the tray frame origin, m/s.
    pub speed_m_per_s: f64,
    /// Tilt (angle of its z axis from world z), deg.
    pub tilt_deg: f64,
}

/// Wall-clock measurements of a run (machine dependent; reported, never used in decisions).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct WallTiming {
    /// Whole run, s.
    pub total_s: f64,
    /// C3 call wall time percentiles, s.
    pub c3_p50_s: f64,
    pub c3_p99_s: f64,
    pub c3_max_s: f64,
}

/// The result of a run.
#[derive(Debug, Clone, PartialEq)]
pub struct Summary {
    pub run: RunSummary,
    pub wall: WallTiming,
}

impl Summary {
    /// Whether the task succeeded for real: the sequencer says [`TaskOutcome::Success`], every target
    /// was reached, and the tray stayed near each target during its idle time
    /// ([`RunSummary::held_every_target`]).
    pub fn success(&self) -> bool {
        self.run.outcome == TaskOutcome::Success
            && self.run.reached_at_s.iter().all(|r| r.is_some())
            && self.run.held_every_target
    }
}

impl std::fmt::Display for Summary {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let r = &self.run;
        let reached: Vec<String> =
            r.reached_at_s.iter().map(|t| t.map_or("-".to_string(), |t| format!("{t:.3}"))).collect();
        write!(
            f,
            "{:?}{} reached [{}] s; idle excursion [{}] mm; sim {:.3} s; C3 {} solves ({} failed), wall p50 {:.2} ms p99 {:.2} ms max {:.2} ms; \
             max tilt {:.2} deg; final tray [{:.3}, {:.3}, {:.3}]{}; \
             est err max {:.1} mm; EE err max {:.1} mm; \
             OSC qp fail {}, acc clamp {}; franka torque/rate/vel {}/{}/{}; traj expired {} ticks; wall {:.2} s",
            r.outcome,
            if r.outcome == TaskOutcome::Success && !r.held_every_target { " (NOT HELD)" } else { "" },
            reached.join(", "),
            r.max_idle_excursion_m.iter().map(|e| format!("{:.0}", e * 1e3)).collect::<Vec<_>>().join(", "),
            r.sim_time_s,
            r.c3_solves,
            r.c3_failed,
            self.wall.c3_p50_s * 1e3,
            self.wall.c3_p99_s * 1e3,
            self.wall.c3_max_s * 1e3,
            r.max_tray_tilt_deg,
            r.final_tray_m[0],
            r.final_tray_m[1],
            r.final_tray_m[2],
            r.settled.map_or(String::new(), |st| format!(
                ", settled [{:.3}, {:.3}, {:.3}] at {:.3} m/s, tilt {:.1} deg",
                st.p_m[0], st.p_m[1], st.p_m[2], st.speed_m_per_s, st.tilt_deg
            )),
            r.max_tray_estimate_error_m * 1e3,
            r.max_ee_tracking_error_m * 1e3,
            r.osc_qp_failures,
            r.osc_acceleration_clamped,
            r.franka_torque_clamped,
            r.franka_rate_clamped,
            r.franka_velocity_braked,
            r.trajectory_expired_ticks,
            self.wall.total_s,
        )
    }
}

/// Seeded Gaussian generator (splitmix64 + Box-Muller); no dependency, reproducible everywhere.
#[derive(Debug, Clone)]
pub struct NoiseRng {
    state: u64,
}

impl NoiseRng {
    pub fn new(seed: u64) -> Self {
        Self { state: seed }
    }
    pub fn next_u64(&mut self) -> u64 {
        self.state = self.state.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.state;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
    /// Uniform in (0, 1].
    pub fn uniform(&mut self) -> f64 {
        ((self.next_u64() >> 11) as f64 + 1.0) / (1u64 << 53) as f64
    }
    /// Standard normal.
    pub fn gaussian(&mut self) -> f64 {
        let (u1, u2) = (self.uniform(), self.uniform());
        (-2.0 * u1.ln()).sqrt() * (2.0 * std::f64::consts::PI * u2).cos()
    }
}

#[derive(Debug, Clone, Copy)]
struct PendingPose {
    due_tick: u64,
    t_capture_s: f64,
    p: Vector3<f64>,
    q_wxyz: [f64; 4],
}

#[derive(Debug, Clone, Copy)]
struct PendingPlan {
    due_tick: u64,
    t_state_s: f64,
    dt_s: f64,
    n: usize,
    x: [[f64; 19]; EE_TRAJECTORY_MAX_KNOTS],
    u: [[f64; 3]; EE_TRAJECTORY_MAX_KNOTS],
}

fn ticks(field: &'static str, s: f64, dt: f64, min: u64) -> Result<u64, ClosedLoopError> {
    let n = (s / dt).round();
    if !(s.is_finite() && n >= min as f64) {
        return Err(ClosedLoopError::Param {
            field,
            value: s.to_string(),
            rule: "must be a finite time of at least the given number of sim ticks",
        });
    }
    Ok(n as u64)
}

/// The closed loop: all operators' algorithm objects and the sim, stepped by [`ClosedLoop::tick`].
pub struct ClosedLoop {
    franka: SimFranka,
    tray_body: usize,
    ee: EeKinematics,
    filter: TrayFilter,
    task: TaskSequencer,
    c3: C3Controller,
    traj: TrajectoryGenerator,
    osc: Osc,
    /// [`ClosedLoopConfig::osc_after_first_target`], and whether it is the one in use.
    osc_after: Option<Osc>,
    osc_after_active: bool,
    dt_s: f64,
    tick: u64,
    c3_period_ticks: u64,
    c3_latency_ticks: u64,
    c3_latency_s: f64,
    pose_period_ticks: u64,
    pose_latency_ticks: u64,
    noise: PoseNoise,
    rng: NoiseRng,
    poses: VecDeque<PendingPose>,
    plans: VecDeque<PendingPlan>,
    c3_wall_s: Vec<f64>,
    max_ticks: u64,
    settle_ticks: u64,
    excursion_limit_m: f64,
    record_every: usize,
    samples: Vec<Sample>,
    run: RunSummary,
    outcome: TaskOutcome,
    /// The filter's estimate in the last tick (at that tick's time).
    tray_estimate: Option<TrayEstimate>,
}

impl ClosedLoop {
    /// Builds the sim (with the tray offset), the stack, and checks every parameter.
    pub fn new(cfg: &ClosedLoopConfig) -> Result<Self, ClosedLoopError> {
        let text = std::fs::read_to_string(&cfg.scene_file)
            .map_err(|e| ClosedLoopError::Io { path: cfg.scene_file.clone(), message: e.to_string() })?;
        let mut scene: palmflow_sim::scene::SceneFile = serde_saphyr::from_str(&text)
            .map_err(|e| ClosedLoopError::Io { path: cfg.scene_file.clone(), message: format!("scene YAML: {e}") })?;
        for (p, o) in scene.tray.position.iter_mut().zip(cfg.tray_offset_m) {
            *p += o;
        }
        if let (Some(p), Some(robot)) = (cfg.ee_initial_m, scene.robot.as_mut()) {
            robot.initial.ee_position = Some(p);
            robot.initial.q = None;
        }
        let base = cfg.scene_file.parent().unwrap_or(Path::new("."));
        let file = cfg.scene_file.display().to_string();
        let sim = Sim::new(palmflow_sim::scene::resolve(&scene, base, &file)?)?;
        let dt_s = sim.dt();
        let tray_body = sim.body_id("tray").unwrap_or(0);
        let model = sim.model().ok_or(ClosedLoopError::Param {
            field: "scene_file",
            value: file.clone(),
            rule: "the scene needs a robot",
        })?;
        let mut data = palmflow_model::Data::new(model);
        let g = palmflow_model::gravity(model, &mut data, &sim.q())?;
        let tau0: [f64; 7] = std::array::from_fn(|i| g[i]);
        let franka = SimFranka::new(sim, cfg.franka_limits, &tau0)?;

        let robot = Model::from_urdf_file(&cfg.robot_urdf)?;
        let ee = EeKinematics::new(robot.clone(), &cfg.osc.ee_frame)?;
        let osc_after = cfg.osc_after_first_target.clone().map(|p| Osc::new(robot.clone(), p)).transpose()?;
        let osc = Osc::new(robot, cfg.osc.clone())?;
        let c3 = C3Controller::new(cfg.c3.clone(), cfg.c3_scene.clone())?;
        if cfg.c3.N + 1 > EE_TRAJECTORY_MAX_KNOTS {
            return Err(ClosedLoopError::Param {
                field: "c3.N",
                value: cfg.c3.N.to_string(),
                rule: "the EE trajectory holds at most 15 plan knots",
            });
        }
        let c3_period_ticks = ticks("c3_period_s", cfg.c3_period_s, dt_s, 1)?;
        let c3_latency_ticks = ticks("c3_latency_s", cfg.c3_latency_s, dt_s, 0)?;
        if c3_latency_ticks / c3_period_ticks >= MAX_PLANS_IN_FLIGHT as u64 {
            return Err(ClosedLoopError::Param {
                field: "c3_latency_s",
                value: cfg.c3_latency_s.to_string(),
                rule: "at most 31 C3 periods (plans in flight)",
            });
        }
        let pose_period_ticks = ticks("pose_period_s", cfg.pose_period_s, dt_s, 1)?;
        let pose_latency_ticks = ticks("pose_latency_s", cfg.pose_latency_s, dt_s, 0)?;
        if pose_latency_ticks / pose_period_ticks >= MAX_POSES_IN_FLIGHT as u64 {
            return Err(ClosedLoopError::Param {
                field: "pose_latency_s",
                value: cfg.pose_latency_s.to_string(),
                rule: "at most 63 pose periods",
            });
        }
        let n = &cfg.pose_noise;
        if !(n.pos_std_m >= 0.0 && n.rot_std_rad >= 0.0 && n.pos_std_m.is_finite() && n.rot_std_rad.is_finite()) {
            return Err(ClosedLoopError::Param {
                field: "pose_noise",
                value: format!("{n:?}"),
                rule: "standard deviations must be finite and >= 0",
            });
        }
        let max_ticks = ticks("max_sim_time_s", cfg.max_sim_time_s, dt_s, 1)?;
        let task = TaskSequencer::new(cfg.task.clone())?;
        let n_targets = cfg.task.targets.len();
        let c3_latency_s = c3_latency_ticks as f64 * dt_s;
        Ok(Self {
            franka,
            tray_body,
            ee,
            filter: TrayFilter::new(cfg.tray_filter)?,
            task,
            c3,
            traj: TrajectoryGenerator::new(cfg.trajectory)?,
            osc,
            osc_after,
            osc_after_active: false,
            dt_s,
            tick: 0,
            c3_period_ticks,
            c3_latency_ticks,
            c3_latency_s,
            pose_period_ticks,
            pose_latency_ticks,
            noise: cfg.pose_noise,
            rng: NoiseRng::new(cfg.pose_noise.seed),
            poses: VecDeque::with_capacity(MAX_POSES_IN_FLIGHT),
            plans: VecDeque::with_capacity(MAX_PLANS_IN_FLIGHT),
            c3_wall_s: Vec::with_capacity(max_ticks as usize / c3_period_ticks as usize + 1),
            max_ticks,
            settle_ticks: ticks("settle_s", cfg.settle_s, dt_s, 0)?,
            excursion_limit_m: 2.0 * cfg.task.threshold_m,
            record_every: cfg.record_every,
            samples: Vec::with_capacity((max_ticks as usize).checked_div(cfg.record_every).map_or(0, |n| n + 1)),
            run: RunSummary {
                outcome: TaskOutcome::Running,
                reached_at_s: vec![None; n_targets],
                max_idle_excursion_m: vec![0.0; n_targets],
                held_every_target: false,
                sim_time_s: 0.0,
                ticks: 0,
                c3_solves: 0,
                c3_failed: 0,
                max_tray_tilt_deg: 0.0,
                final_tray_m: [0.0; 3],
                settled: None,
                max_tray_estimate_error_m: 0.0,
                max_ee_tracking_error_m: 0.0,
                osc_qp_failures: 0,
                osc_acceleration_clamped: 0,
                franka_torque_clamped: 0,
                franka_rate_clamped: 0,
                franka_velocity_braked: 0,
                trajectory_expired_ticks: 0,
            },
            outcome: TaskOutcome::Running,
            tray_estimate: None,
        })
    }

    /// The simulator (ground truth).
    pub fn sim(&self) -> &Sim {
        self.franka.sim()
    }

    /// The task outcome so far.
    pub fn outcome(&self) -> TaskOutcome {
        self.outcome
    }

    /// Sim time, s.
    pub fn time_s(&self) -> f64 {
        self.tick as f64 * self.dt_s
    }

    /// The C3 controller (its last plan, LCS).
    pub fn c3(&self) -> &C3Controller {
        &self.c3
    }

    /// The task sequencer (phase, when each target was reached).
    pub fn task(&self) -> &TaskSequencer {
        &self.task
    }

    /// The sim's control period (one tick), s.
    pub fn dt_s(&self) -> f64 {
        self.dt_s
    }

    /// Ground truth of the tray now: world pose of its frame, and the world velocity of the frame
    /// origin (m/s), the quantities the filter estimates (`p`, `v` of [`TrayEstimate`]). Read it
    /// before a [`Self::tick`] to compare with that tick's [`Self::tray_estimate`].
    pub fn tray_truth(&self) -> (nalgebra::Isometry3<f64>, Vector3<f64>) {
        let sim = self.franka.sim();
        (sim.body_pose(self.tray_body), sim.body_twist(self.tray_body).0)
    }

    /// The state estimator's tray estimate of the last tick, at that tick's time
    /// (`time_s() - dt_s()` after the tick): the tray part of the state C3 and the sequencer saw.
    /// `None` before the first pose was delivered (and before the first tick).
    pub fn tray_estimate(&self) -> Option<&TrayEstimate> {
        self.tray_estimate.as_ref()
    }

    /// One 1 kHz tick; returns the task outcome after it.
    pub fn tick(&mut self) -> TaskOutcome {
        let k = self.tick;
        let t = k as f64 * self.dt_s;
        let js = self.franka.state();

        // Tray poses: capture at 10 Hz from the truth, deliver after the latency.
        if k.is_multiple_of(self.pose_period_ticks) && self.poses.len() < MAX_POSES_IN_FLIGHT {
            let pose = self.franka.sim().body_pose(self.tray_body);
            let mut p = pose.translation.vector;
            let mut q = pose.rotation;
            if self.noise.pos_std_m > 0.0 {
                for i in 0..3 {
                    p[i] += self.noise.pos_std_m * self.rng.gaussian();
                }
            }
            if self.noise.rot_std_rad > 0.0 {
                let r = Vector3::from_fn(|_, _| self.noise.rot_std_rad * self.rng.gaussian());
                q = UnitQuaternion::from_scaled_axis(r) * q;
            }
            self.poses.push_back(PendingPose {
                due_tick: k + self.pose_latency_ticks,
                t_capture_s: t,
                p,
                q_wxyz: [q.w, q.i, q.j, q.k],
            });
        }
        while let Some(m) = self.poses.front().copied()
            && m.due_tick <= k
        {
            self.poses.pop_front();
            self.filter.measure(m.t_capture_s, m.p, m.q_wxyz);
        }

        // State estimation.
        let ee = self.ee.compute(&js.q, &js.v).expect("the sim's joint state has 7 finite entries");
        let tray = self.filter.estimate(t);
        self.tray_estimate = tray;
        let x = tray.map(|tr| lcs_state(&ee.p, &ee.v, &tr));
        if let Some(tr) = tray {
            let truth = self.franka.sim().body_pose(self.tray_body).translation.vector;
            self.run.max_tray_estimate_error_m = self.run.max_tray_estimate_error_m.max((tr.p - truth).norm());
        }

        // Task and C3.
        if let Some(x) = x.as_ref() {
            let out = *self.task.update(t, x);
            self.outcome = out.outcome;
            for (r, &at) in self.run.reached_at_s.iter_mut().zip(&out.reached_at_s[..MAX_TARGETS]) {
                if r.is_none() && !at.is_nan() {
                    *r = Some(at);
                }
            }
            let ph = out.phase;
            if ph < self.run.max_idle_excursion_m.len() && !out.reached_at_s[ph].is_nan() {
                let truth = self.franka.sim().body_pose(self.tray_body).translation.vector;
                let d = (truth - Vector3::from(self.task.params().targets[ph].tray)).norm();
                let e = &mut self.run.max_idle_excursion_m[ph];
                *e = e.max(d);
            }
            if k.is_multiple_of(self.c3_period_ticks) && self.plans.len() < MAX_PLANS_IN_FLIGHT {
                let wall = Instant::now();
                let res = self.c3.step(x, &out.x_des, t, self.c3_latency_s);
                self.c3_wall_s.push(wall.elapsed().as_secs_f64());
                self.run.c3_solves += 1;
                match res.map(|p| p.status.has_plan()) {
                    Ok(true) => {
                        let plan = self.c3.plan();
                        let n = plan.u.ncols();
                        let mut pp = PendingPlan {
                            due_tick: k + self.c3_latency_ticks,
                            t_state_s: t,
                            dt_s: plan.dt_s,
                            n,
                            x: [[0.0; 19]; EE_TRAJECTORY_MAX_KNOTS],
                            u: [[0.0; 3]; EE_TRAJECTORY_MAX_KNOTS],
                        };
                        for i in 0..n {
                            for r in 0..19 {
                                pp.x[i][r] = plan.x[(r, i)];
                            }
                            for r in 0..3 {
                                pp.u[i][r] = plan.u[(r, i)];
                            }
                        }
                        self.plans.push_back(pp);
                    }
                    _ => self.run.c3_failed += 1,
                }
            }
        }

        // Trajectory.
        let mode_before = self.traj.mode();
        let mut changed = false;
        while let Some(p) = self.plans.front()
            && p.due_tick <= k
        {
            let p = self.plans.pop_front().expect("front exists");
            let view = PlanView {
                t_state_s: p.t_state_s,
                dt_s: p.dt_s,
                solve_time_s: self.c3_latency_s,
                x: &p.x[..p.n],
                u: &p.u[..p.n],
            };
            changed |= self.traj.on_plan(&view, t).is_ok();
        }
        let first = k == 0;
        self.traj.update(t, ee.p);
        changed |= first || self.traj.mode() != mode_before;
        if self.traj.mode() == TrajectoryMode::Expired {
            self.run.trajectory_expired_ticks += 1;
        }

        // OSC and the robot.
        let state = OscJointState { q: js.q, v: js.v };
        let switch = self.osc_after.is_some() && !self.osc_after_active && !self.task.output().reached_at_s[0].is_nan();
        self.osc_after_active |= switch;
        let active = self.osc_after_active;
        let out = match self.osc_after.as_mut().filter(|_| active) {
            Some(osc) => osc.tick(&state, t, (changed || switch).then(|| self.traj.trajectory())),
            None => self.osc.tick(&state, t, changed.then(|| self.traj.trajectory())),
        };
        let tau = out.tau;
        let d = out.diagnostics;
        if out.status == OscStatus::QpFailed {
            self.run.osc_qp_failures += 1;
        }
        if d.acceleration_clamped {
            self.run.osc_acceleration_clamped += 1;
        }
        let e = d.position_error_m;
        self.run.max_ee_tracking_error_m =
            self.run.max_ee_tracking_error_m.max((e[0] * e[0] + e[1] * e[1] + e[2] * e[2]).sqrt());
        let (_, rep) = self.franka.cycle(Some(&tau));
        self.run.franka_torque_clamped += rep.torque_clamped as u64;
        self.run.franka_rate_clamped += rep.rate_clamped as u64;
        self.run.franka_velocity_braked += rep.velocity_braked as u64;

        // Ground truth bookkeeping (state after the step).
        let sim = self.franka.sim();
        let pose = sim.body_pose(self.tray_body);
        let z = pose.rotation * Vector3::z();
        let tilt_deg = z.z.clamp(-1.0, 1.0).acos().to_degrees();
        self.run.max_tray_tilt_deg = self.run.max_tray_tilt_deg.max(tilt_deg);
        self.tick += 1;
        if self.record_every > 0 && k.is_multiple_of(self.record_every as u64) {
            let pair_force = |name: &str| sim.pair(name).map_or([0.0; 3], |p| p.force_w.into());
            let mut f_sup = [0.0; 3];
            for p in sim.contact_pairs() {
                if p.name.starts_with("tray/") && p.name != "tray/ee_disk" && p.name != "tray/floor" {
                    for (f, pf) in f_sup.iter_mut().zip(p.force_w.iter()) {
                        *f += pf;
                    }
                }
            }
            let spec = self.task.params().targets[self.task.output().phase.min(self.task.params().targets.len() - 1)];
            let est = tray.map_or([f64::NAN; 3], |e| e.p.into());
            let v_est = tray.map_or([f64::NAN; 3], |e| e.v.into());
            self.samples.push(Sample {
                t_s: t,
                p_ee: ee.p,
                p_ee_des: d.p_des_w_ee,
                p_tray: pose.translation.vector.into(),
                p_tray_est: est,
                v_tray: sim.body_twist(self.tray_body).0.into(),
                v_tray_est: v_est,
                tray_tilt_deg: tilt_deg,
                tray_target: spec.tray,
                phase: self.task.output().phase,
                f_des: d.lambda_des,
                f_palm: pair_force("tray/ee_disk"),
                f_supports: f_sup,
            });
        }
        self.outcome
    }

    /// Runs until the task ends or `max_sim_time_s` (then `settle_s` more after a success);
    /// returns the summary and the time series.
    pub fn run(mut self) -> (Summary, Vec<Sample>) {
        let wall = Instant::now();
        while self.outcome == TaskOutcome::Running && self.tick < self.max_ticks {
            self.tick();
        }
        let mut run = self.run.clone();
        run.outcome = self.outcome;
        run.ticks = self.tick;
        run.sim_time_s = self.tick as f64 * self.dt_s;
        run.held_every_target = run.max_idle_excursion_m.iter().all(|&e| e <= self.excursion_limit_m);
        let tray_pose = |s: &Self| s.franka.sim().body_pose(s.tray_body);
        run.final_tray_m = tray_pose(&self).translation.vector.into();
        if self.outcome == TaskOutcome::Success {
            for _ in 0..self.settle_ticks {
                self.tick();
            }
            let pose = tray_pose(&self);
            run.settled = Some(SettledTray {
                p_m: pose.translation.vector.into(),
                speed_m_per_s: self.franka.sim().body_twist(self.tray_body).0.norm(),
                tilt_deg: (pose.rotation * Vector3::z()).z.clamp(-1.0, 1.0).acos().to_degrees(),
            });
        }
        let total_s = wall.elapsed().as_secs_f64();
        let mut w = self.c3_wall_s.clone();
        w.sort_by(f64::total_cmp);
        let pct = |q: f64| if w.is_empty() { 0.0 } else { w[((w.len() - 1) as f64 * q).round() as usize] };
        let wall = WallTiming { total_s, c3_p50_s: pct(0.5), c3_p99_s: pct(0.99), c3_max_s: pct(1.0) };
        (Summary { run, wall }, self.samples)
    }
}

/// Runs one closed-loop task.
pub fn run(cfg: &ClosedLoopConfig) -> Result<(Summary, Vec<Sample>), ClosedLoopError> {
    Ok(ClosedLoop::new(cfg)?.run())
}

/// The configuration of sweep run `seed`: `base` plus tray pose noise (1 mm, 0.01 rad) from the
/// seed and an initial tray offset uniform in +-1 cm in x and y (drawn from the seed).
pub fn sweep_config(base: &ClosedLoopConfig, seed: u64) -> ClosedLoopConfig {
    let mut rng = NoiseRng::new(seed ^ 0x005E_ED0F_F5E7);
    let mut off = [0.0; 3];
    for o in off.iter_mut().take(2) {
        *o = 0.01 * (2.0 * rng.uniform() - 1.0);
    }
    ClosedLoopConfig {
        tray_offset_m: off,
        pose_noise: PoseNoise { pos_std_m: 0.001, rot_std_rad: 0.01, seed },
        ..base.clone()
    }
}

/// One run of a sweep.
#[derive(Debug, Clone)]
pub struct SweepRun {
    pub seed: u64,
    pub tray_offset_m: [f64; 3],
    pub summary: Summary,
}

/// Runs [`sweep_config`] for every seed.
pub fn robustness_sweep(base: &ClosedLoopConfig, seeds: &[u64]) -> Result<Vec<SweepRun>, ClosedLoopError> {
    seeds
        .iter()
        .map(|&seed| {
            let cfg = sweep_config(base, seed);
            let (summary, _) = run(&cfg)?;
            Ok(SweepRun { seed, tray_offset_m: cfg.tray_offset_m, summary })
        })
        .collect()
}

/// Writes a time series as CSV (header + one line per sample).
pub fn write_csv(samples: &[Sample], out: &mut impl std::io::Write) -> std::io::Result<()> {
    writeln!(
        out,
        "t,ee_x,ee_y,ee_z,ee_des_x,ee_des_y,ee_des_z,tray_x,tray_y,tray_z,tray_est_x,tray_est_y,tray_est_z,\
         tilt_deg,target_x,target_y,target_z,phase,f_des_x,f_des_y,f_des_z,f_palm_x,f_palm_y,f_palm_z,\
         f_sup_x,f_sup_y,f_sup_z,tray_vx,tray_vy,tray_vz,tray_est_vx,tray_est_vy,tray_est_vz"
    )?;
    for s in samples {
        let v3 = |a: [f64; 3]| format!("{:.6},{:.6},{:.6}", a[0], a[1], a[2]);
        writeln!(
            out,
            "{:.3},{},{},{},{},{:.4},{},{},{},{},{},{},{}",
            s.t_s,
            v3(s.p_ee),
            v3(s.p_ee_des),
            v3(s.p_tray),
            v3(s.p_tray_est),
            s.tray_tilt_deg,
            v3(s.tray_target),
            s.phase,
            v3(s.f_des),
            v3(s.f_palm),
            v3(s.f_supports),
            v3(s.v_tray),
            v3(s.v_tray_est)
        )?;
    }
    Ok(())
}
