//! The operator API: ports, parameters, lifecycle hooks, the tick-time context.

use std::marker::PhantomData;
use std::time::Duration;

use palmflow_messages::{Message, MessageType};

pub use crate::edge::SampleMeta;
#[doc(hidden)]
pub use crate::edge::{InSlot, OutSlot};
use serde::Serialize;
use serde::de::DeserializeOwned;

/// How an input port reads its stream.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum InputMode {
    /// Latest value visible at the tick's time (default). Samples in between are skipped.
    Latest,
    /// Latest value published strictly *before* the tick's time: a feedback edge (the delay
    /// element that makes a cycle legal, e.g. the simulator's torque input).
    Delayed,
    /// Every sample, in order, one tick per sample (recorders, counters). Bounded in realtime.
    Queued,
    /// Latest value, read in the operator's second phase ([`Operator::tick_late`]): after every
    /// other member of its loop has run in this activation. The robot boundary's command input:
    /// the boundary publishes the measured state first, the loop computes the command from it,
    /// and the boundary sends that command in the same cycle (ros2_control's read / update /
    /// write). An edge into a late input from the same loop does not order the loop.
    Late,
}

/// A declared, typed input or output port of an operator kind.
#[derive(Clone, Copy)]
pub struct PortDecl {
    /// Port name (`[a-z0-9_]+`), unique among the kind's inputs (outputs).
    pub name: &'static str,
    /// Message type.
    pub ty: MessageType,
    /// Read mode (inputs only).
    pub mode: InputMode,
    /// A required input must be wired (inputs only).
    pub required: bool,
    #[doc(hidden)]
    pub erased: crate::edge::Erased,
}

impl std::fmt::Debug for PortDecl {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("PortDecl")
            .field("name", &self.name)
            .field("ty", &self.ty.name)
            .field("mode", &self.mode)
            .field("required", &self.required)
            .finish()
    }
}

/// Declares a required latest-value input of type `M`.
pub const fn input<M: Message>(name: &'static str) -> PortDecl {
    PortDecl {
        name,
        ty: MessageType::of::<M>(),
        mode: InputMode::Latest,
        required: true,
        erased: crate::edge::Erased::of::<M>(),
    }
}

/// Declares an output of type `M`.
pub const fn output<M: Message>(name: &'static str) -> PortDecl {
    PortDecl {
        name,
        ty: MessageType::of::<M>(),
        mode: InputMode::Latest,
        required: false,
        erased: crate::edge::Erased::of::<M>(),
    }
}

impl PortDecl {
    /// The input may be left unwired.
    pub const fn optional(mut self) -> Self {
        self.required = false;
        self
    }
    /// The input is a feedback edge ([`InputMode::Delayed`]).
    pub const fn delayed(mut self) -> Self {
        self.mode = InputMode::Delayed;
        self
    }
    /// Every sample is delivered ([`InputMode::Queued`]).
    pub const fn queued(mut self) -> Self {
        self.mode = InputMode::Queued;
        self
    }
    /// Read in the second phase of the tick ([`InputMode::Late`]).
    pub const fn late(mut self) -> Self {
        self.mode = InputMode::Late;
        self
    }
}

/// Typed handle of an input port, obtained from [`Setup::input`].
pub struct Input<M> {
    #[doc(hidden)]
    pub index: usize,
    _m: PhantomData<fn() -> M>,
}

/// Typed handle of an output port, obtained from [`Setup::output`].
pub struct Output<M> {
    #[doc(hidden)]
    pub index: usize,
    _m: PhantomData<fn() -> M>,
}

impl<M> Input<M> {
    /// The handle of input `index` of the kind's declaration (written by [`crate::ports!`]).
    #[doc(hidden)]
    pub const fn at(index: usize) -> Self {
        Input { index, _m: PhantomData }
    }
}
impl<M> Output<M> {
    /// The handle of output `index` of the kind's declaration (written by [`crate::ports!`]).
    #[doc(hidden)]
    pub const fn at(index: usize) -> Self {
        Output { index, _m: PhantomData }
    }
}
impl<M: Message> std::fmt::Debug for Input<M> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "Input<{}>({})", M::NAME, self.index)
    }
}
impl<M: Message> std::fmt::Debug for Output<M> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "Output<{}>({})", M::NAME, self.index)
    }
}

// Handles are plain indices: copy them freely.
impl<M> Clone for Input<M> {
    fn clone(&self) -> Self {
        *self
    }
}
impl<M> Copy for Input<M> {}
impl<M> Clone for Output<M> {
    fn clone(&self) -> Self {
        *self
    }
}
impl<M> Copy for Output<M> {}

/// An operator's failure (bad configuration found at construction, or a failed tick).
#[derive(Debug, Clone, thiserror::Error)]
pub enum OperatorError {
    /// The operator cannot be built from its parameters (e.g. a file it names is missing).
    #[error("operator `{operator}`: {message}")]
    Setup { operator: String, message: String },
    /// A tick failed; the runtime stops the graph.
    #[error("operator `{operator}`: {message}")]
    Tick { operator: String, message: String },
}

/// One parameter problem: `field` broke `rule` with `value`.
#[derive(Debug, Clone, PartialEq)]
pub struct ParamIssue {
    /// Dotted field path inside `params`.
    pub field: String,
    /// The rule, e.g. `must be finite and > 0`.
    pub rule: String,
    /// The offending value, as text.
    pub value: String,
}

/// Collects [`ParamIssue`]s during [`Params::validate`].
#[derive(Debug, Default)]
pub struct ParamCheck {
    #[doc(hidden)]
    pub issues: Vec<ParamIssue>,
}

impl ParamCheck {
    /// Records an issue unless `ok`.
    pub fn require(&mut self, ok: bool, field: &str, rule: &str, value: impl std::fmt::Display) {
        if !ok {
            self.issues.push(ParamIssue { field: field.into(), rule: rule.into(), value: value.to_string() });
        }
    }
    /// `value` is finite.
    pub fn finite(&mut self, field: &str, value: f64) {
        self.require(value.is_finite(), field, "must be finite", value);
    }
    /// `value` is finite and > 0.
    pub fn positive(&mut self, field: &str, value: f64) {
        self.require(value.is_finite() && value > 0.0, field, "must be finite and > 0", value);
    }
    /// `value` is finite and >= 0.
    pub fn non_negative(&mut self, field: &str, value: f64) {
        self.require(value.is_finite() && value >= 0.0, field, "must be finite and >= 0", value);
    }
    /// `lo <= value <= hi`.
    pub fn in_range(&mut self, field: &str, value: f64, lo: f64, hi: f64) {
        self.require(
            value.is_finite() && value >= lo && value <= hi,
            field,
            &format!("must be in [{lo}, {hi}]"),
            value,
        );
    }
    /// Every element finite.
    pub fn all_finite(&mut self, field: &str, values: &[f64]) {
        for (i, v) in values.iter().enumerate() {
            self.require(v.is_finite(), &format!("{field}[{i}]"), "must be finite", v);
        }
    }
    /// Issues found so far.
    pub fn issues(&self) -> &[ParamIssue] {
        &self.issues
    }
}

/// An operator kind's parameters: `#[serde(deny_unknown_fields, default)]`, defaults in
/// `Default`, checks in `validate`. NaN is rejected by the loader for every float field already.
pub trait Params: Serialize + DeserializeOwned + Default + Send + 'static {
    /// Records every broken rule in `check` (field names as in the YAML).
    fn validate(&self, check: &mut ParamCheck) {
        let _ = check;
    }
}

/// Parameters of a kind that has none.
#[derive(Debug, Default, Clone, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct NoParams {}
impl Params for NoParams {}

/// An operator kind. See the crate docs for an example.
pub trait Operator: Send + Sized + 'static {
    /// Typed parameters, from the operator's `params:` in the graph file.
    type Params: Params;
    /// The kind's ports, declared once with [`crate::ports!`] (a struct of typed handles).
    type Ports: crate::Ports;
    /// True for the kind that owns time in `clock: lockstep` graphs (the simulator). It must call
    /// [`Setup::clock_source`] in `new`.
    const CLOCK_SOURCE: bool = false;

    /// Builds the operator (allocate everything here) with its port handles; `setup` tells
    /// which optional inputs are wired and takes the scheduling declarations.
    fn new(params: Self::Params, ports: Self::Ports, setup: &mut Setup) -> Result<Self, OperatorError>;
    /// Called once before the first tick.
    fn start(&mut self, io: &mut Io) -> Result<(), OperatorError> {
        let _ = io;
        Ok(())
    }
    /// One activation: read inputs, write outputs. Must not allocate after warm-up.
    fn tick(&mut self, io: &mut Io) -> Result<(), OperatorError>;
    /// The second phase of an activation, for a kind with [`InputMode::Late`] inputs: called
    /// after every other member of the operator's loop has ticked, with the late inputs read.
    /// Outputs written here are published at the same time as the tick's. Must not allocate.
    fn tick_late(&mut self, io: &mut Io) -> Result<(), OperatorError> {
        let _ = io;
        Ok(())
    }
    /// Called once after the last tick.
    fn stop(&mut self) {}
    /// Called once at the end of the run, after every unit of this process has stopped (also when
    /// the run failed): the operator may write files into the run folder and returns its part of
    /// the run summary (`operators.<name>` in `summary.json`).
    fn report(&mut self, run: &RunEnd) -> Option<serde_json::Value> {
        let _ = run;
        None
    }
}

/// What an operator sees of the finished run in [`Operator::report`].
#[derive(Debug)]
pub struct RunEnd<'a> {
    /// Graph name.
    pub graph: &'a str,
    /// Machine this process ran (`all` for the whole graph).
    pub machine: &'a str,
    /// Run folder (summary, recording, reports), if the launch has one.
    pub run_dir: Option<&'a std::path::Path>,
    /// Wall time of the run, s.
    pub wall_s: f64,
    /// The units (loops and single operators) of this process.
    pub units: &'a [crate::summary::UnitSummary],
    /// The first error that ended the run, if any.
    pub error: Option<&'a str>,
}

/// Construction-time context of an operator: port handles and scheduling declarations.
pub struct Setup {
    #[doc(hidden)]
    pub operator: String,
    #[doc(hidden)]
    pub graph: String,
    #[doc(hidden)]
    pub wired: Vec<bool>,
    #[doc(hidden)]
    pub period_ns: Option<u64>,
    #[doc(hidden)]
    pub clock_step_ns: Option<u64>,
    #[doc(hidden)]
    pub latency_ns: u64,
    #[doc(hidden)]
    pub triggers: Option<Vec<usize>>,
    #[doc(hidden)]
    pub realtime: bool,
    /// Folder of the graph file; relative paths in parameters are resolved from it.
    #[doc(hidden)]
    pub base_dir: std::path::PathBuf,
}

impl Setup {
    #[doc(hidden)]
    pub fn new(operator: &str, graph: &str, wired: Vec<bool>) -> Setup {
        Setup {
            operator: operator.into(),
            graph: graph.into(),
            wired,
            period_ns: None,
            clock_step_ns: None,
            latency_ns: 0,
            triggers: None,
            realtime: false,
            base_dir: std::path::PathBuf::new(),
        }
    }

    /// Resolves a path given in this operator's parameters: a relative path is taken from the
    /// folder of the graph file (as ROS 2 launch files and MuJoCo includes do), so a graph runs
    /// the same from any working directory; an absolute path is kept.
    pub fn resolve_path(&self, path: impl AsRef<std::path::Path>) -> std::path::PathBuf {
        let path = path.as_ref();
        if path.is_absolute() { path.to_path_buf() } else { self.base_dir.join(path) }
    }

    /// The graph runs on the wall clock (`clock: realtime`): computation takes real time, so work
    /// that would stall a fixed-rate tick belongs on a thread of its own. False in lockstep, where
    /// time waits for every tick.
    pub fn realtime(&self) -> bool {
        self.realtime
    }

    /// This operator's name in the graph.
    pub fn operator_name(&self) -> &str {
        &self.operator
    }
    /// The graph's name.
    pub fn graph_name(&self) -> &str {
        &self.graph
    }

    /// Whether an (optional) input is wired in the graph.
    pub fn is_wired<M>(&self, input: &Input<M>) -> bool {
        self.wired[input.index]
    }

    /// Runs this operator every `period` of graph time (ignored inside a loop group).
    pub fn set_period(&mut self, period: Duration) {
        self.period_ns = Some((period.as_nanos() as u64).max(1));
    }

    /// Ticks only when one of the inputs given this way has a new sample (default: any
    /// input that is neither delayed nor late).
    pub fn trigger_on<M>(&mut self, input: &Input<M>) {
        self.triggers.get_or_insert_with(Vec::new).push(input.index);
    }

    /// Modelled computation latency: in `clock: lockstep` graphs, outputs of a tick at time `t`
    /// become visible at `t + latency`, the operator is busy until then, and the clock does not
    /// pass `t + latency` before they arrived. Ignored in `clock: realtime` (the real compute time is
    /// the latency).
    pub fn set_latency(&mut self, latency: Duration) {
        self.latency_ns = latency.as_nanos() as u64;
    }

    /// Declares this operator the clock source, advancing time by `step` per tick.
    pub fn clock_source(&mut self, step: Duration) {
        self.clock_step_ns = Some((step.as_nanos() as u64).max(1));
    }
}

/// The value of an input at this tick.
pub struct In<'a, M> {
    /// The latest value.
    pub value: &'a M,
    /// Its sequence number and stamp.
    pub meta: SampleMeta,
    /// True if it arrived since the previous tick of this operator.
    pub fresh: bool,
}

impl<M> std::ops::Deref for In<'_, M> {
    type Target = M;
    fn deref(&self) -> &M {
        self.value
    }
}

/// Tick-time context: the time, the inputs, the output slots.
pub struct Io {
    #[doc(hidden)]
    pub now_ns: u64,
    /// Graph time at which this process's run started (see [`Io::secs`]).
    #[doc(hidden)]
    pub origin_ns: u64,
    #[doc(hidden)]
    pub inputs: Vec<InSlot>,
    #[doc(hidden)]
    pub outputs: Vec<OutSlot>,
    #[doc(hidden)]
    pub finished: bool,
    #[doc(hidden)]
    pub operator: String,
}

impl Io {
    /// The context of operator `operator` with these ports, before its first tick: empty input
    /// slots and default-valued output slots (used by the runtime and [`crate::OperatorBench`]).
    #[doc(hidden)]
    pub fn new(operator: &str, inputs: &[PortDecl], outputs: &[PortDecl]) -> Io {
        Io {
            now_ns: 0,
            origin_ns: 0,
            inputs: inputs
                .iter()
                .map(|p| InSlot {
                    value: (p.erased.new_value)(),
                    meta: SampleMeta::default(),
                    has: false,
                    fresh: false,
                })
                .collect(),
            outputs: outputs.iter().map(|p| OutSlot { value: (p.erased.new_value)(), dirty: false }).collect(),
            finished: false,
            operator: operator.into(),
        }
    }

    /// Time of this activation, ns (sim time in lockstep graphs, UNIX time in realtime graphs).
    pub fn now_ns(&self) -> u64 {
        self.now_ns
    }

    /// Graph time at which this process's run started, ns (lockstep 0; realtime the wall clock
    /// at launch).
    pub fn origin_ns(&self) -> u64 {
        self.origin_ns
    }

    /// Seconds from the start of this process's run to the graph time `ns` (negative before
    /// it). Use this, not `ns as f64 * 1e-9`, for arithmetic in seconds: realtime graph times are
    /// UNIX nanoseconds (~1.8e18), whose seconds as f64 resolve only 0.24 us, so two stamps 100 ns
    /// apart can compare the wrong way round; relative to the run's start they are exact to the
    /// nanosecond for 100 days.
    pub fn secs(&self, ns: u64) -> f64 {
        (ns as i128 - self.origin_ns as i128) as f64 * 1e-9
    }

    /// The graph time `s` seconds after the start of this process's run (inverse of
    /// [`Io::secs`], rounded to the nanosecond, 0 for times before the epoch).
    pub fn ns_at(&self, s: f64) -> u64 {
        if !s.is_finite() {
            return if s > 0.0 { u64::MAX } else { 0 };
        }
        (self.origin_ns as i128 + (s * 1e9).round() as i128).clamp(0, u64::MAX as i128) as u64
    }

    /// The input's latest value, or `None` if nothing has arrived yet (or it is unwired).
    pub fn read<M: Message>(&self, input: &Input<M>) -> Option<In<'_, M>> {
        let slot = &self.inputs[input.index];
        if !slot.has {
            return None;
        }
        let value = slot.value.downcast_ref::<M>().expect("input handle type checked at setup");
        Some(In { value, meta: slot.meta, fresh: slot.fresh })
    }

    /// The input's latest value only if it is fresh this tick.
    pub fn read_fresh<M: Message>(&self, input: &Input<M>) -> Option<&M> {
        self.read(input).filter(|i| i.fresh).map(|i| i.value)
    }

    /// The output's slot, to fill in place; it is published after the tick. It still holds the
    /// previously written value (so a partial update is possible).
    pub fn write<M: Message>(&mut self, output: &Output<M>) -> &mut M {
        let slot = &mut self.outputs[output.index];
        slot.dirty = true;
        slot.value.downcast_mut::<M>().expect("output handle type checked at setup")
    }

    /// No more ticks for this operator (a finite source is exhausted); downstream operators
    /// finish once they have consumed everything.
    pub fn finish(&mut self) {
        self.finished = true;
    }

    /// A tick error naming this operator.
    pub fn error(&self, message: impl Into<String>) -> OperatorError {
        OperatorError::Tick { operator: self.operator.clone(), message: message.into() }
    }
}

/// Object-safe form of [`Operator`], used by the scheduler.
#[doc(hidden)]
pub trait DynOperator: Send {
    fn start(&mut self, io: &mut Io) -> Result<(), OperatorError>;
    fn tick(&mut self, io: &mut Io) -> Result<(), OperatorError>;
    fn tick_late(&mut self, io: &mut Io) -> Result<(), OperatorError>;
    fn stop(&mut self);
    fn report(&mut self, run: &RunEnd) -> Option<serde_json::Value>;
}

impl<T: Operator> DynOperator for T {
    fn start(&mut self, io: &mut Io) -> Result<(), OperatorError> {
        Operator::start(self, io)
    }
    fn tick(&mut self, io: &mut Io) -> Result<(), OperatorError> {
        Operator::tick(self, io)
    }
    fn tick_late(&mut self, io: &mut Io) -> Result<(), OperatorError> {
        Operator::tick_late(self, io)
    }
    fn stop(&mut self) {
        Operator::stop(self)
    }
    fn report(&mut self, run: &RunEnd) -> Option<serde_json::Value> {
        Operator::report(self, run)
    }
}
