//! palmflow-toy: toy operator kinds for the runtime's tests and the runtime bench (not part of
//! the product; `palmflow-toy`, the CLI with these kinds, is a binary of `palmflow-cli`).
//!
//! They mirror the real graph's shape: a clock source (`toy_plant`, like the simulator) with a
//! delayed torque input, loop members (`toy_estimator` like state estimation, `toy_ctrl` like the
//! OSC, `toy_relay`, and `toy_boundary` like franka_io: the joint state out first, this cycle's
//! torque out last, in two phases), a slow operator with a modelled latency (`toy_planner`, like C3), and for
//! transport tests a periodic `toy_source`, a `toy_gain` transform and a `toy_sink` that writes
//! what it receives to a file.

use std::io::Write;
use std::time::Duration;

use palmflow_messages::{C3Plan, JointState, JointTorque, LcsState};

use palmflow_api::{Input, Io, Operator, OperatorError, Output, ParamCheck, Params, Setup};
use palmflow_runtime::Registry;

/// Registers every toy kind.
pub fn register(reg: &mut Registry) {
    reg.add::<ToyPlant>("toy_plant")
        .add::<ToyEstimator>("toy_estimator")
        .add::<ToyCtrl>("toy_ctrl")
        .add::<ToyRelay>("toy_relay")
        .add::<ToyBoundary>("toy_boundary")
        .add::<ToyPlanner>("toy_planner")
        .add::<ToySource>("toy_source")
        .add::<ToyGain>("toy_gain")
        .add::<ToySink>("toy_sink");
}

/// `toy_plant` parameters.
#[derive(Debug, Clone, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PlantParams {
    /// Time step, s (default 0.001).
    pub dt_s: f64,
    /// Viscous damping, 1/s (default 0.5).
    pub damping: f64,
    /// Initial joint positions, rad.
    pub q0: [f64; 7],
}
impl Default for PlantParams {
    fn default() -> Self {
        PlantParams { dt_s: 0.001, damping: 0.5, q0: [0.1, -0.2, 0.3, -0.4, 0.5, -0.6, 0.7] }
    }
}
impl Params for PlantParams {
    fn validate(&self, c: &mut ParamCheck) {
        c.in_range("dt_s", self.dt_s, 1e-6, 1.0);
        c.non_negative("damping", self.damping);
        c.all_finite("q0", &self.q0);
    }
}

/// Clock source: seven unit-mass joints, `qdd = tau - damping * v`, semi-implicit Euler.
pub struct ToyPlant {
    p: PlantParams,
    q: [f64; 7],
    v: [f64; 7],
    ticks: u64,
    torque: Input<JointTorque>,
    state: Output<JointState>,
}

palmflow_api::ports! {
    /// The `ToyPlant` kind's ports.
    pub struct ToyPlantPorts {
        inputs {
            torque: JointTorque => delayed optional,
        }
        outputs {
            joint_state: JointState,
        }
    }
}

impl Operator for ToyPlant {
    type Params = PlantParams;
    type Ports = ToyPlantPorts;
    const CLOCK_SOURCE: bool = true;
    fn new(p: PlantParams, ports: Self::Ports, s: &mut Setup) -> Result<Self, OperatorError> {
        s.clock_source(Duration::from_secs_f64(p.dt_s));
        Ok(ToyPlant { q: p.q0, v: [0.0; 7], p, ticks: 0, torque: ports.torque, state: ports.joint_state })
    }
    fn tick(&mut self, io: &mut Io) -> Result<(), OperatorError> {
        if self.ticks > 0 {
            let tau = io.read(&self.torque).map(|t| t.tau).unwrap_or([0.0; 7]);
            for ((q, v), tau) in self.q.iter_mut().zip(&mut self.v).zip(tau) {
                *v += self.p.dt_s * (tau - self.p.damping * *v);
                *q += self.p.dt_s * *v;
            }
        }
        let now = io.now_ns();
        let out = io.write(&self.state);
        out.stamp_ns = now;
        out.q = self.q;
        out.v = self.v;
        self.ticks += 1;
        Ok(())
    }
}

/// Joint state -> "LCS state" (q in x[0..7], v in x[7..14]).
pub struct ToyEstimator {
    js: Input<JointState>,
    out: Output<LcsState>,
}
palmflow_api::ports! {
    /// The `ToyEstimator` kind's ports.
    pub struct ToyEstimatorPorts {
        inputs {
            joint_state: JointState,
        }
        outputs {
            lcs_state: LcsState,
        }
    }
}

impl Operator for ToyEstimator {
    type Params = palmflow_api::NoParams;
    type Ports = ToyEstimatorPorts;
    fn new(_: palmflow_api::NoParams, ports: Self::Ports, _s: &mut Setup) -> Result<Self, OperatorError> {
        Ok(ToyEstimator { js: ports.joint_state, out: ports.lcs_state })
    }
    fn tick(&mut self, io: &mut Io) -> Result<(), OperatorError> {
        let Some(js) = io.read(&self.js) else { return Ok(()) };
        let (q, v, stamp) = (js.q, js.v, js.stamp_ns);
        let x = io.write(&self.out);
        x.stamp_ns = stamp;
        x.x[..7].copy_from_slice(&q);
        x.x[7..14].copy_from_slice(&v);
        Ok(())
    }
}

/// `toy_ctrl` parameters.
#[derive(Debug, Clone, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct CtrlParams {
    /// Proportional gain, 1/s^2 (default 20).
    pub kp: f64,
    /// Derivative gain, 1/s (default 5).
    pub kd: f64,
}
impl Default for CtrlParams {
    fn default() -> Self {
        CtrlParams { kp: 20.0, kd: 5.0 }
    }
}
impl Params for CtrlParams {
    fn validate(&self, c: &mut ParamCheck) {
        c.non_negative("kp", self.kp);
        c.non_negative("kd", self.kd);
    }
}

/// PD to the first knot of the latest plan (zero target before the first plan).
pub struct ToyCtrl {
    p: CtrlParams,
    state: Input<LcsState>,
    plan: Input<C3Plan>,
    torque: Output<JointTorque>,
}
palmflow_api::ports! {
    /// The `ToyCtrl` kind's ports.
    pub struct ToyCtrlPorts {
        inputs {
            state: LcsState,
            plan: C3Plan => optional,
        }
        outputs {
            torque: JointTorque,
        }
    }
}

impl Operator for ToyCtrl {
    type Params = CtrlParams;
    type Ports = ToyCtrlPorts;
    fn new(p: CtrlParams, ports: Self::Ports, _s: &mut Setup) -> Result<Self, OperatorError> {
        Ok(ToyCtrl { p, state: ports.state, plan: ports.plan, torque: ports.torque })
    }
    fn tick(&mut self, io: &mut Io) -> Result<(), OperatorError> {
        let Some(x) = io.read(&self.state) else { return Ok(()) };
        let (x, stamp) = (x.x, x.stamp_ns);
        let mut target = [0.0; 7];
        if let Some(plan) = io.read(&self.plan)
            && let Some(k) = plan.x.first()
        {
            target.copy_from_slice(&k[..7]);
        }
        let (kp, kd) = (self.p.kp, self.p.kd);
        let out = io.write(&self.torque);
        out.stamp_ns = stamp;
        for j in 0..7 {
            out.tau[j] = kp * (target[j] - x[j]) - kd * x[7 + j];
        }
        Ok(())
    }
}

/// Copies a torque (like franka_io forwarding the OSC's command).
pub struct ToyRelay {
    tin: Input<JointTorque>,
    tout: Output<JointTorque>,
}
palmflow_api::ports! {
    /// The `ToyRelay` kind's ports.
    pub struct ToyRelayPorts {
        inputs {
            tin as "torque": JointTorque,
        }
        outputs {
            tout as "torque": JointTorque,
        }
    }
}

impl Operator for ToyRelay {
    type Params = palmflow_api::NoParams;
    type Ports = ToyRelayPorts;
    fn new(_: palmflow_api::NoParams, ports: Self::Ports, _s: &mut Setup) -> Result<Self, OperatorError> {
        Ok(ToyRelay { tin: ports.tin, tout: ports.tout })
    }
    fn tick(&mut self, io: &mut Io) -> Result<(), OperatorError> {
        let Some(t) = io.read(&self.tin) else { return Ok(()) };
        let t = JointTorque { stamp_ns: t.stamp_ns, tau: t.tau, ..Default::default() };
        *io.write(&self.tout) = t;
        Ok(())
    }
}

/// The robot boundary in two phases (like franka_io): `tick` forwards the plant's joint state to
/// the loop, `tick_late` sends the torque the loop computed from it in the same cycle.
pub struct ToyBoundary {
    ports: ToyBoundaryPorts,
}
palmflow_api::ports! {
    /// The `ToyBoundary` kind's ports.
    pub struct ToyBoundaryPorts {
        inputs {
            robot_state: JointState,
            torque: JointTorque => optional late,
        }
        outputs {
            joint_state: JointState,
            torque_cmd: JointTorque,
        }
    }
}

impl Operator for ToyBoundary {
    type Params = palmflow_api::NoParams;
    type Ports = ToyBoundaryPorts;
    fn new(_: palmflow_api::NoParams, ports: Self::Ports, _s: &mut Setup) -> Result<Self, OperatorError> {
        Ok(ToyBoundary { ports })
    }
    fn tick(&mut self, io: &mut Io) -> Result<(), OperatorError> {
        let Some(js) = io.read(&self.ports.robot_state).map(|js| js.value.clone()) else { return Ok(()) };
        io.write(&self.ports.joint_state).clone_from(&js);
        Ok(())
    }
    fn tick_late(&mut self, io: &mut Io) -> Result<(), OperatorError> {
        let Some(t) = io.read_fresh(&self.ports.torque).cloned() else { return Ok(()) };
        io.write(&self.ports.torque_cmd).clone_from(&t);
        Ok(())
    }
}

/// `toy_planner` parameters.
#[derive(Debug, Clone, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PlannerParams {
    /// Modelled latency, s (default 0.007).
    pub latency_s: f64,
    /// Real compute time is drawn uniformly in [0, work_max_s] s (default 0.002), to show that
    /// lockstep results do not depend on it.
    pub work_max_s: f64,
    /// Knots per plan (default 5).
    pub knots: u32,
    /// Set-point amplitude, rad (default 0.5).
    pub amplitude: f64,
}
impl Default for PlannerParams {
    fn default() -> Self {
        PlannerParams { latency_s: 0.007, work_max_s: 0.002, knots: 5, amplitude: 0.5 }
    }
}
impl Params for PlannerParams {
    fn validate(&self, c: &mut ParamCheck) {
        c.in_range("latency_s", self.latency_s, 0.0, 10.0);
        c.in_range("work_max_s", self.work_max_s, 0.0, 1.0);
        c.require(self.knots >= 1 && self.knots <= 100, "knots", "must be in [1, 100]", self.knots);
        c.finite("amplitude", self.amplitude);
    }
}

/// Slow planner: plans a set-point that depends on the state it was solved from.
pub struct ToyPlanner {
    p: PlannerParams,
    rng: u64,
    state: Input<LcsState>,
    plan: Output<C3Plan>,
}
palmflow_api::ports! {
    /// The `ToyPlanner` kind's ports.
    pub struct ToyPlannerPorts {
        inputs {
            state: LcsState,
        }
        outputs {
            plan: C3Plan,
        }
    }
}

impl Operator for ToyPlanner {
    type Params = PlannerParams;
    type Ports = ToyPlannerPorts;
    fn new(p: PlannerParams, ports: Self::Ports, s: &mut Setup) -> Result<Self, OperatorError> {
        s.set_latency(Duration::from_secs_f64(p.latency_s));
        // seeded from the wall clock: the work's length is random, never its result
        let rng =
            std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map_or(1, |d| d.as_nanos() as u64) | 1;
        Ok(ToyPlanner { p, rng, state: ports.state, plan: ports.plan })
    }
    fn tick(&mut self, io: &mut Io) -> Result<(), OperatorError> {
        let Some(x) = io.read(&self.state) else { return Ok(()) };
        let (x, stamp) = (x.x, x.stamp_ns);
        // wall-clock work of random length (never influences the result)
        self.rng ^= self.rng << 13;
        self.rng ^= self.rng >> 7;
        self.rng ^= self.rng << 17;
        let work = (self.rng % 1000) as f64 / 1000.0 * self.p.work_max_s;
        std::thread::sleep(Duration::from_secs_f64(work));
        let n = self.p.knots as usize;
        let now = io.now_ns();
        let amp = self.p.amplitude;
        let plan = io.write(&self.plan);
        plan.stamp_ns = stamp;
        plan.t0_ns = now;
        plan.dt_s = 0.01;
        plan.n_knots = n as u32;
        plan.x.resize(n, [0.0; 19]);
        plan.u.resize(n, [0.0; 3]);
        let phase = (now / 100_000_000) % 2; // alternate set-points every 0.1 s of graph time
        for (k, knot) in plan.x.iter_mut().enumerate() {
            for j in 0..7 {
                let s = if phase == 0 { amp } else { -amp };
                knot[j] = s * (1.0 + 0.1 * j as f64) + 0.05 * x[j] + 0.001 * k as f64;
            }
        }
        Ok(())
    }
}

/// `toy_source` parameters.
#[derive(Debug, Clone, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SourceParams {
    /// Period, s (default 0.001).
    pub period_s: f64,
    /// Number of samples before finishing (default 1000).
    pub count: u64,
}
impl Default for SourceParams {
    fn default() -> Self {
        SourceParams { period_s: 0.001, count: 1000 }
    }
}
impl Params for SourceParams {
    fn validate(&self, c: &mut ParamCheck) {
        c.in_range("period_s", self.period_s, 1e-6, 10.0);
        c.require(self.count >= 1, "count", "must be >= 1", self.count);
    }
}

/// Periodic source of `count` joint states with `q[0] = 0, 1, ...` (the runtime numbers them
/// `seq = 1, 2, ...`).
pub struct ToySource {
    count: u64,
    sent: u64,
    out: Output<JointState>,
}
palmflow_api::ports! {
    /// The `ToySource` kind's ports.
    pub struct ToySourcePorts {
        inputs {}
        outputs {
            out: JointState,
        }
    }
}

impl Operator for ToySource {
    type Params = SourceParams;
    type Ports = ToySourcePorts;
    fn new(p: SourceParams, ports: Self::Ports, s: &mut Setup) -> Result<Self, OperatorError> {
        s.set_period(Duration::from_secs_f64(p.period_s));
        Ok(ToySource { count: p.count, sent: 0, out: ports.out })
    }
    fn tick(&mut self, io: &mut Io) -> Result<(), OperatorError> {
        let now = io.now_ns();
        let k = self.sent;
        let o = io.write(&self.out);
        o.stamp_ns = now;
        o.q[0] = k as f64;
        o.q[1] = (k as f64 * 0.01).sin();
        self.sent += 1;
        if self.sent >= self.count {
            io.finish();
        }
        Ok(())
    }
}

/// `toy_gain` parameters.
#[derive(Debug, Clone, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct GainParams {
    /// Gain applied to q (default 2).
    pub gain: f64,
}
impl Default for GainParams {
    fn default() -> Self {
        GainParams { gain: 2.0 }
    }
}
impl Params for GainParams {
    fn validate(&self, c: &mut ParamCheck) {
        c.in_range("gain", self.gain, -1e6, 1e6);
    }
}

/// `q <- gain * q` on every sample (queued input: none is skipped).
pub struct ToyGain {
    gain: f64,
    inp: Input<JointState>,
    out: Output<JointState>,
}
palmflow_api::ports! {
    /// The `ToyGain` kind's ports.
    pub struct ToyGainPorts {
        inputs {
            r#in: JointState => queued,
        }
        outputs {
            out: JointState,
        }
    }
}

impl Operator for ToyGain {
    type Params = GainParams;
    type Ports = ToyGainPorts;
    fn new(p: GainParams, ports: Self::Ports, _s: &mut Setup) -> Result<Self, OperatorError> {
        Ok(ToyGain { gain: p.gain, inp: ports.r#in, out: ports.out })
    }
    fn tick(&mut self, io: &mut Io) -> Result<(), OperatorError> {
        let Some(i) = io.read_fresh(&self.inp) else { return Ok(()) };
        let mut v =
            JointState { stamp_ns: i.stamp_ns, q: i.q, v: i.v, tau_measured: i.tau_measured, ..Default::default() };
        for q in &mut v.q {
            *q *= self.gain;
        }
        *io.write(&self.out) = v;
        Ok(())
    }
}

/// `toy_sink` parameters.
#[derive(Debug, Clone, Default, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SinkParams {
    /// File to write `seq q0 q1` lines to at stop (empty: none).
    pub out: String,
}
impl Params for SinkParams {}

/// Records every sample it receives and writes them at stop.
pub struct ToySink {
    path: String,
    lines: Vec<(u64, f64, f64)>,
    inp: Input<JointState>,
}
palmflow_api::ports! {
    /// The `ToySink` kind's ports.
    pub struct ToySinkPorts {
        inputs {
            r#in: JointState => queued,
        }
        outputs {}
    }
}

impl Operator for ToySink {
    type Params = SinkParams;
    type Ports = ToySinkPorts;
    fn new(p: SinkParams, ports: Self::Ports, _s: &mut Setup) -> Result<Self, OperatorError> {
        Ok(ToySink { path: p.out, lines: Vec::with_capacity(100_000), inp: ports.r#in })
    }
    fn tick(&mut self, io: &mut Io) -> Result<(), OperatorError> {
        if let Some(i) = io.read_fresh(&self.inp) {
            self.lines.push((i.seq, i.q[0], i.q[1]));
        }
        Ok(())
    }
    fn stop(&mut self) {
        if self.path.is_empty() {
            return;
        }
        let write = || -> std::io::Result<()> {
            let mut f = std::io::BufWriter::new(std::fs::File::create(&self.path)?);
            for (s, a, b) in &self.lines {
                writeln!(f, "{s} {a} {b}")?;
            }
            f.flush()
        };
        if let Err(e) = write() {
            tracing::error!("toy_sink: cannot write {}: {e}", self.path);
        }
    }
}

/// A plant and a loop of four trivial operators.
pub const FOUR_OP_LOOP: &str = r#"
name: bench
clock: lockstep
loops:
  control: { trigger: plant/joint_state }
operators:
  plant: { kind: toy_plant, inputs: { torque: relay2/torque } }
  est: { kind: toy_estimator, loop: control, inputs: { joint_state: plant/joint_state } }
  ctrl: { kind: toy_ctrl, loop: control, inputs: { state: est/lcs_state } }
  relay: { kind: toy_relay, loop: control, inputs: { torque: ctrl/torque } }
  relay2: { kind: toy_relay, loop: control, inputs: { torque: relay/torque } }
"#;
