//! The `sim` operator: the simulated world, and the clock source of `clock: lockstep` graphs.
//!
//! Each tick at time `t` integrates `[t - dt, t]` with the newest torque published before `t`
//! (the feedback edge from `franka_io`), then publishes the joint state at `t` — so a torque
//! computed in the control loop from the state at `t` acts over the next step, as on the real
//! Franka. It also publishes ground truth, a camera image at the camera rate (stamped with its
//! capture time) and, if enabled, motion-capture tray poses. The optional `task` input (the task's
//! status) ends the run when the task reports it is done and times the `pushes` on the tray.
//!
//! Experiment knobs (section VII of the paper; `--set sim.<param>=<value>`): `tray_offset_m`,
//! `tray_orientation_wxyz` and `tray_yaw_deg` edit the scene's initial tray pose, `payloads` adds
//! masses rigidly attached to the tray (`models/payloads.yaml` has the paper's mug and sugar box),
//! `pushes` pushes the tray after a target is reached. The report (`operators.sim` in
//! `summary.json`) lists each push: when it started and ended, and its impulse.

use std::time::Duration;

use crate::camera::{CameraParams, CameraRig};
use crate::mocap::{Mocap, MocapParams};
use crate::push::{Push, PushTrigger};
use crate::scene::{Payload, TrayEdit};
use crate::{NV, Sim};
use palmflow_api::{Input, Io, Operator, OperatorError, Output, ParamCheck, Params, RunEnd, Setup};
use palmflow_messages::{
    Image, JointState, JointTorque, SIM_MAX_CONTACTS, SimContact, SimGroundTruth, TaskStatus, TrayPose,
};
use serde::{Deserialize, Serialize};

/// Parameters of the `sim` operator.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SimOpParams {
    /// Scene file, relative to the graph file's folder. Default `models/scenes/tray_supports.yaml`.
    pub scene: String,
    /// Render camera images on `image`. Default true.
    pub camera_enabled: bool,
    /// The camera (intrinsics, pose, rate, noise). Defaults: 640 x 480, 10 Hz.
    pub camera: CameraParams,
    pub mocap: MocapParams,
    /// Added to the scene's initial tray position, m, world (robustness sweeps). Each component in
    /// [-0.1, 0.1]. Default zero.
    pub tray_offset_m: [f64; 3],
    /// Replaces the scene's initial tray orientation: a unit quaternion (w, x, y, z), world from
    /// tray (norm 1 within 1e-3). Default none (the scene's).
    pub tray_orientation_wxyz: Option<[f64; 4]>,
    /// Turns the initial tray orientation (the scene's, or `tray_orientation_wxyz`) about the
    /// world z axis through the tray origin, degrees: `q = Rz(yaw) * q`. In [-180, 180]. Default 0.
    ///
    /// The wall-rotation scene `tray_wall.yaml` has the paper's +45 degree case baked in
    /// (`[0.924988, 0, 0, 0.379995]`, +44.67 degrees), so on it the paper's -45 degree case is
    /// `tray_yaw_deg: -89.33` or, exactly the mirror, `tray_orientation_wxyz: [0.924988, 0.0, 0.0,
    /// -0.379995]` (clearer: the yaw composes, the orientation replaces). Both cases from any
    /// scene: `tray_orientation_wxyz: [1, 0, 0, 0]` with `tray_yaw_deg: 44.67` / `-44.67`. The tray
    /// is axisymmetric, so the yaw changes only where its payloads sit and the orientation error
    /// the task must undo.
    pub tray_yaw_deg: f64,
    /// Masses rigidly attached to the tray, appended to the scene's `tray.payloads` (same format
    /// and checks). Default none. The paper's mug and sugar box: `models/payloads.yaml`
    /// (`palmflow_sim::scene::load_payloads`).
    pub payloads: Vec<Payload>,
    /// Pushes on the tray timed by the task's progress (needs the `task` input wired): each starts
    /// `delay_s` after the task first reports target `after_target` (1-based) of its first cycle
    /// reached, pushes the tray frame origin with `force_n` [N, world] for `duration_s` (rounded
    /// to whole substeps), so its impulse is `force_n * duration_s`. Default none.
    pub pushes: Vec<Push>,
    /// Fault injection: the camera and the motion capture deliver nothing from this sim time on,
    /// s (as an unplugged camera, or a tag turned out of view), so the stack's handling of a
    /// lost tray pose can be tested. Default none.
    pub sensors_stop_s: Option<f64>,
}

impl SimOpParams {
    /// The edit of the scene's tray these parameters make.
    pub fn tray_edit(&self) -> TrayEdit {
        TrayEdit {
            offset_m: self.tray_offset_m,
            orientation_wxyz: self.tray_orientation_wxyz,
            yaw_deg: self.tray_yaw_deg,
            payloads: self.payloads.clone(),
        }
    }

    /// Loads the scene file at `scene` (resolved by the caller) with the tray edit applied.
    pub fn build_sim(&self, scene: impl AsRef<std::path::Path>) -> Result<Sim, crate::SimError> {
        let edit = self.tray_edit();
        Sim::from_scene_file_edited(scene, |s| edit.apply(s))
    }
}

impl Default for SimOpParams {
    fn default() -> Self {
        Self {
            scene: "models/scenes/tray_supports.yaml".into(),
            camera_enabled: true,
            camera: CameraParams::default(),
            mocap: MocapParams::default(),
            tray_offset_m: [0.0; 3],
            tray_orientation_wxyz: None,
            tray_yaw_deg: 0.0,
            payloads: Vec::new(),
            pushes: Vec::new(),
            sensors_stop_s: None,
        }
    }
}

impl Params for SimOpParams {
    fn validate(&self, check: &mut ParamCheck) {
        if let Err(e) = self.camera.validate() {
            check.require(false, "camera", &e.to_string(), "(see message)");
        }
        check.in_range("mocap.rate_hz", self.mocap.rate_hz, 0.1, 1000.0);
        check.in_range("mocap.latency_s", self.mocap.latency_s, 0.0, 1.0);
        for (axis, o) in ["x", "y", "z"].iter().zip(self.tray_offset_m) {
            check.in_range(&format!("tray_offset_m.{axis}"), o, -0.1, 0.1);
        }
        if let Some(q) = self.tray_orientation_wxyz {
            let norm = q.iter().map(|x| x * x).sum::<f64>().sqrt();
            check.require(
                q.iter().all(|x| x.is_finite()) && (norm - 1.0).abs() <= 1e-3,
                "tray_orientation_wxyz",
                "must be a unit quaternion [w, x, y, z] (norm 1 within 1e-3)",
                format!("{q:?} (norm {norm:.6})"),
            );
        }
        check.in_range("tray_yaw_deg", self.tray_yaw_deg, -180.0, 180.0);
        if let Some(t) = self.sensors_stop_s {
            check.in_range("sensors_stop_s", t, 0.0, 1.0e6);
        }
        for (i, p) in self.payloads.iter().enumerate() {
            if let Err(e) = p.mass_properties() {
                let field = format!("payloads[{i}] ({}).{}", p.name, e.field);
                check.require(false, &field, &format!("must be {}; {}", e.expected, e.fix), e.found);
            }
        }
        for (i, p) in self.pushes.iter().enumerate() {
            if let Err(e) = p.check() {
                let field = format!("pushes[{i}].{}", e.field);
                check.require(false, &field, &format!("must be {}; {}", e.expected, e.fix), e.found);
            }
        }
    }
}

/// One push of the run and what became of it.
struct PushRun {
    push: Push,
    trigger: PushTrigger,
    applied: Option<AppliedPush>,
}

/// A push as applied, times on the graph clock.
#[derive(Debug, Clone, Copy, Serialize)]
struct AppliedPush {
    /// When the task reached the target plus the delay (the requested start), ns.
    requested_start_ns: u64,
    /// First and end of the substeps it acts on, ns.
    start_ns: u64,
    end_ns: u64,
    /// Applied duration [s] (whole substeps).
    duration_s: f64,
    /// `force_n * duration_s` [N s, world].
    impulse_n_s: [f64; 3],
}

/// Ports: `torque` (JointTorque, feedback) and `task` (TaskStatus, optional: ends the run when
/// `done`, times the pushes) in; `joint_state`, `ground_truth`, `image`, `mocap` out.
pub struct SimOp {
    sim: Sim,
    tau: [f64; NV],
    camera: Option<CameraRig>,
    mocap_source: Option<Mocap>,
    pushes: Vec<PushRun>,
    /// From when the sensors deliver nothing (`sensors_stop_s`), s from the run's start.
    sensors_stop_s: f64,
    tray: usize,
    torque: Input<JointTorque>,
    task: Input<TaskStatus>,
    joint_state: Output<JointState>,
    ground_truth: Output<SimGroundTruth>,
    image: Output<Image>,
    mocap: Output<TrayPose>,
    started: bool,
}

impl SimOp {
    /// The world (for tests and reports).
    pub fn sim(&self) -> &Sim {
        &self.sim
    }
}

palmflow_api::ports! {
    /// The `SimOp` kind's ports.
    pub struct SimPorts {
        inputs {
            torque: JointTorque => delayed,
            task: TaskStatus => optional delayed,
        }
        outputs {
            joint_state: JointState,
            ground_truth: SimGroundTruth,
            image: Image,
            mocap: TrayPose,
        }
    }
}

impl Operator for SimOp {
    type Params = SimOpParams;
    type Ports = SimPorts;
    const CLOCK_SOURCE: bool = true;

    fn new(p: SimOpParams, ports: Self::Ports, setup: &mut Setup) -> Result<Self, OperatorError> {
        let name = setup.operator_name().to_string();
        let err = |message: String| OperatorError::Setup { operator: name.clone(), message };
        let mut sim = p.build_sim(setup.resolve_path(&p.scene)).map_err(|e| {
            err(format!("params.scene `{}`: {e} (relative paths are taken from the graph file's folder)", p.scene))
        })?;
        let model = sim.model().ok_or_else(|| err(format!("scene `{}` has no robot", p.scene)))?;
        // Before the first command the arm is held by its gravity torque (a start at rest).
        let mut data = palmflow_model::Data::new(model);
        let g = palmflow_model::gravity(model, &mut data, &sim.q()).map_err(|e| err(e.to_string()))?;
        let mut tau = [0.0; NV];
        tau.iter_mut().zip(g.iter()).for_each(|(t, g)| *t = *g);
        // Realtime: the image is rendered off the simulator's thread, which must keep 1 kHz.
        let camera = if p.camera_enabled {
            Some(CameraRig::new(&p.camera, setup.realtime()).map_err(|e| err(format!("params.camera: {e}")))?)
        } else {
            None
        };
        setup.clock_source(Duration::from_secs_f64(sim.dt()));
        let task = ports.task;
        if !p.pushes.is_empty() && !setup.is_wired(&task) {
            return Err(err(format!(
                "params.pushes: {} push(es) are timed by the task's progress, but the `task` input is not wired; wire `task: task/status`",
                p.pushes.len()
            )));
        }
        sim.reserve_wrenches(p.pushes.len());
        let tray = sim.body_id("tray").ok_or_else(|| err(format!("scene `{}` has no body `tray`", p.scene)))?;
        let pushes = p
            .pushes
            .iter()
            .map(|push| PushRun { push: push.clone(), trigger: PushTrigger::new(push), applied: None })
            .collect();
        Ok(Self {
            sim,
            tau,
            camera,
            mocap_source: p.mocap.enabled.then(|| Mocap::new(&p.mocap)),
            pushes,
            sensors_stop_s: p.sensors_stop_s.unwrap_or(f64::INFINITY),
            tray,
            torque: ports.torque,
            task,
            joint_state: ports.joint_state,
            ground_truth: ports.ground_truth,
            image: ports.image,
            mocap: ports.mocap,
            started: false,
        })
    }

    fn tick(&mut self, io: &mut Io) -> Result<(), OperatorError> {
        let now_ns = io.now_ns();
        if let Some(status) = io.read(&self.task) {
            if status.done {
                io.finish();
                return Ok(());
            }
            // Sim time at `now_ns`: this tick's step ends there.
            let now_s = self.sim.time() + if self.started { self.sim.dt() } else { 0.0 };
            let h = self.sim.substep_dt();
            for run in self.pushes.iter_mut() {
                if let Some(start_ns) = run.trigger.poll(&status) {
                    let start_s = now_s + (start_ns as i128 - now_ns as i128) as f64 * 1e-9;
                    let w = run.push.wrench(self.tray, start_s, now_s, h);
                    self.sim.schedule_wrench(w);
                    let at_ns = |t_s: f64| (now_ns as i128 + ((t_s - now_s) * 1e9).round() as i128).max(0) as u64;
                    run.applied = Some(AppliedPush {
                        requested_start_ns: start_ns,
                        start_ns: at_ns(w.t_start_s),
                        end_ns: at_ns(w.t_start_s + w.duration_s),
                        duration_s: w.duration_s,
                        impulse_n_s: (w.force_w * w.duration_s).into(),
                    });
                }
            }
        }
        if let Some(cmd) = io.read(&self.torque) {
            self.tau = cmd.tau;
        }
        let first = !self.started;
        if !first {
            self.sim.step(&self.tau);
        }
        self.started = true;
        // Before the first step the arm is held by `self.tau` (its gravity torque): that is what
        // the joints measure, and where franka_io's torque-rate limit starts from.
        let tau_m = if first { self.tau } else { self.sim.tau_measured() };
        let (q, v) = (self.sim.q(), self.sim.v());
        let js = io.write(&self.joint_state);
        js.stamp_ns = now_ns;
        js.q = q;
        js.v = v;
        js.tau_measured = tau_m;

        let x_w_tray = self.sim.tray_pose();
        let (v_tray, w_tray) = self.sim.tray_twist();
        let q_wxyz = {
            let r = x_w_tray.rotation;
            [r.w, r.i, r.j, r.k]
        };
        let p_tray = [x_w_tray.translation.x, x_w_tray.translation.y, x_w_tray.translation.z];
        let pairs = self.sim.contact_pairs();
        let gt = io.write(&self.ground_truth);
        gt.stamp_ns = now_ns;
        gt.p_tray = p_tray;
        gt.q_tray_wxyz = q_wxyz;
        gt.v_tray = v_tray.into();
        gt.w_tray = w_tray.into();
        let mut n = 0;
        gt.contacts_omitted = 0;
        for pair in pairs.iter().filter(|p| p.active_points > 0) {
            if n == SIM_MAX_CONTACTS {
                gt.contacts_omitted += 1;
                continue;
            }
            gt.contacts[n] = SimContact {
                a: pair.kinds[0],
                b: pair.kinds[1],
                points: pair.active_points as u32,
                force_w: pair.force_w.into(),
            };
            n += 1;
        }
        gt.n_contacts = n as u32;

        let sensing = io.secs(now_ns) < self.sensors_stop_s;
        if let Some(sample) = self.mocap_source.as_mut().and_then(|m| m.tick(now_ns, p_tray, q_wxyz))
            && sensing
        {
            let m = io.write(&self.mocap);
            m.stamp_ns = sample.stamp_ns;
            m.p = sample.p;
            m.q_wxyz = sample.q_wxyz;
            m.valid = true;
        }
        if let Some(cam) = &mut self.camera {
            let x_w_ee = self.sim.ee_pose().unwrap_or_else(nalgebra::Isometry3::identity);
            let frame = cam.tick(now_ns, &x_w_tray, &x_w_ee).map_err(|e| io.error(format!("camera: {e}")))?;
            if let Some(frame) = frame.filter(|_| sensing) {
                let out = io.write(&self.image);
                out.stamp_ns = frame.capture_ns;
                out.width = frame.image.width;
                out.height = frame.image.height;
                out.data.clear();
                out.data.extend_from_slice(&frame.image.data);
            }
        }
        Ok(())
    }

    fn report(&mut self, _run: &RunEnd) -> Option<serde_json::Value> {
        let mut r = serde_json::Map::new();
        if !self.pushes.is_empty() {
            let pushes: Vec<_> =
                self.pushes.iter().map(|r| serde_json::json!({ "push": r.push, "applied": r.applied })).collect();
            r.insert("pushes".into(), pushes.into());
        }
        if let Some(cam) = self.camera.as_ref().filter(|c| c.dropped() > 0) {
            r.insert("camera_frames_dropped".into(), cam.dropped().into());
        }
        (!r.is_empty()).then_some(serde_json::Value::Object(r))
    }
}
