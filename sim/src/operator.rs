//! The `sim` operator: the simulated world, and the clock source of `clock: lockstep` graphs.
//!
//! Each tick at time `t` integrates `[t - dt, t]` with the newest torque published before `t`
//! (the feedback edge from `franka_io`), then publishes the joint state at `t` — so a torque
//! computed in the control loop from the state at `t` acts over the next step, as on the real
//! Franka. It also publishes ground truth, a camera image at the camera rate (stamped with its
//! capture time) and, if enabled, motion-capture tray poses. A `stop` input ends the run when the
//! task reports it is done.

use std::time::Duration;

use crate::camera::{Camera, CameraParams, FrameClock, MonoImage, SceneParams, render_scene};
use crate::{NV, Sim};
use palmflow_messages::{
    Image, JointState, JointTorque, SIM_MAX_CONTACTS, SimContact, SimGroundTruth, TaskStatus, TrayPose,
};
use palmflow_runtime::{
    Input, Io, Operator, OperatorError, Output, ParamCheck, Params, PortDecl, Setup, input, output,
};
use serde::{Deserialize, Serialize};

/// Motion-capture output: the true tray pose at a rate (the paper's hardware: 10 Hz).
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct MocapParams {
    /// Publish poses on `mocap`. Default false (the camera is used).
    pub enabled: bool,
    /// Rate, Hz. Default 10.
    pub rate_hz: f64,
}

impl Default for MocapParams {
    fn default() -> Self {
        Self { enabled: false, rate_hz: 10.0 }
    }
}

/// Parameters of the `sim` operator.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SimOpParams {
    /// Scene file, relative to the working directory. Default `models/scenes/tray_supports.yaml`.
    pub scene: String,
    /// Render camera images on `image`. Default true.
    pub camera_enabled: bool,
    /// The camera (intrinsics, pose, rate, noise). Defaults: 640 x 480, 10 Hz.
    pub camera: CameraParams,
    pub mocap: MocapParams,
    /// Added to the scene's initial tray position, m, world (robustness sweeps). Default zero.
    pub tray_offset_m: [f64; 3],
}

impl Default for SimOpParams {
    fn default() -> Self {
        Self {
            scene: "models/scenes/tray_supports.yaml".into(),
            camera_enabled: true,
            camera: CameraParams::default(),
            mocap: MocapParams::default(),
            tray_offset_m: [0.0; 3],
        }
    }
}

impl Params for SimOpParams {
    fn validate(&self, check: &mut ParamCheck) {
        if let Err(e) = self.camera.validate() {
            check.require(false, "camera", &e.to_string(), "(see message)");
        }
        check.in_range("mocap.rate_hz", self.mocap.rate_hz, 0.1, 1000.0);
        for (axis, o) in ["x", "y", "z"].iter().zip(self.tray_offset_m) {
            check.in_range(&format!("tray_offset_m.{axis}"), o, -0.1, 0.1);
        }
    }
}

/// Ports: `torque` (JointTorque, feedback) and `stop` (TaskStatus, optional) in; `joint_state`,
/// `ground_truth`, `image`, `mocap` out.
pub struct SimOp {
    sim: Sim,
    tau: [f64; NV],
    camera: Option<(Camera, FrameClock, MonoImage)>,
    mocap_period_ns: Option<u64>,
    next_mocap_ns: u64,
    torque: Input<JointTorque>,
    stop: Input<TaskStatus>,
    joint_state: Output<JointState>,
    ground_truth: Output<SimGroundTruth>,
    image: Output<Image>,
    mocap: Output<TrayPose>,
    seq: u64,
    started: bool,
}

impl SimOp {
    /// The world (for tests and reports).
    pub fn sim(&self) -> &Sim {
        &self.sim
    }
}

impl Operator for SimOp {
    type Params = SimOpParams;
    const INPUTS: &'static [PortDecl] =
        &[input::<JointTorque>("torque").delayed(), input::<TaskStatus>("stop").optional().delayed()];
    const OUTPUTS: &'static [PortDecl] = &[
        output::<JointState>("joint_state"),
        output::<SimGroundTruth>("ground_truth"),
        output::<Image>("image"),
        output::<TrayPose>("mocap"),
    ];
    const CLOCK_SOURCE: bool = true;

    fn new(p: SimOpParams, setup: &mut Setup) -> Result<Self, OperatorError> {
        let err = |message: String| OperatorError::Setup { operator: setup.operator_name().into(), message };
        let offset = p.tray_offset_m;
        let sim = Sim::from_scene_file_edited(&p.scene, |scene| {
            scene.tray.position.iter_mut().zip(offset).for_each(|(x, o)| *x += o);
        })
        .map_err(|e| err(format!("params.scene `{}`: {e} (paths are relative to the working directory)", p.scene)))?;
        let model = sim.model().ok_or_else(|| err(format!("scene `{}` has no robot", p.scene)))?;
        // Before the first command the arm is held by its gravity torque (a start at rest).
        let mut data = palmflow_model::Data::new(model);
        let g = palmflow_model::gravity(model, &mut data, &sim.q()).map_err(|e| err(e.to_string()))?;
        let mut tau = [0.0; NV];
        tau.iter_mut().zip(g.iter()).for_each(|(t, g)| *t = *g);
        let camera = if p.camera_enabled {
            let cam = Camera::new(p.camera.clone(), SceneParams::default())
                .map_err(|e| err(format!("params.camera: {e}")))?;
            let clock = FrameClock::new(&p.camera);
            let img = cam.new_image();
            Some((cam, clock, img))
        } else {
            None
        };
        setup.clock_source(Duration::from_secs_f64(sim.dt()));
        Ok(Self {
            sim,
            tau,
            camera,
            mocap_period_ns: p.mocap.enabled.then(|| (1e9 / p.mocap.rate_hz).round() as u64),
            next_mocap_ns: 0,
            torque: setup.input("torque")?,
            stop: setup.input("stop")?,
            joint_state: setup.output("joint_state")?,
            ground_truth: setup.output("ground_truth")?,
            image: setup.output("image")?,
            mocap: setup.output("mocap")?,
            seq: 0,
            started: false,
        })
    }

    fn tick(&mut self, io: &mut Io) -> Result<(), OperatorError> {
        if let Some(status) = io.read(&self.stop)
            && status.done
        {
            io.finish();
            return Ok(());
        }
        let now_ns = io.now_ns();
        if let Some(cmd) = io.read(&self.torque) {
            self.tau = cmd.tau;
        }
        if self.started {
            self.sim.step(&self.tau);
        }
        self.started = true;
        self.seq += 1;
        let seq = self.seq;
        let (q, v, tau_m) = (self.sim.q(), self.sim.v(), self.sim.tau_measured());
        let js = io.write(&self.joint_state);
        js.stamp_ns = now_ns;
        js.seq = seq;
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
        gt.seq = seq;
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

        if let Some(period) = self.mocap_period_ns
            && now_ns >= self.next_mocap_ns
        {
            self.next_mocap_ns = now_ns + period;
            let m = io.write(&self.mocap);
            m.stamp_ns = now_ns;
            m.seq = seq;
            m.p = p_tray;
            m.q_wxyz = q_wxyz;
            m.valid = true;
        }
        if let Some((cam, clock, img)) = &mut self.camera
            && let Some(frame) = clock.poll(now_ns)
        {
            let x_w_ee = self.sim.ee_pose().unwrap_or_else(nalgebra::Isometry3::identity);
            render_scene(cam, &x_w_tray, &x_w_ee, frame.index, img).map_err(|e| io.error(e.to_string()))?;
            let out = io.write(&self.image);
            out.stamp_ns = frame.capture_ns;
            out.seq = frame.index;
            out.width = img.width;
            out.height = img.height;
            out.data.clear();
            out.data.extend_from_slice(&img.data);
        }
        Ok(())
    }
}
