//! palmflow-api: what an operator crate needs to be a node of a palmflow graph, and nothing
//! heavy (no Zenoh, no tokio, no MCAP): the [`Operator`] trait, its typed ports declared once
//! ([`ports!`]: a struct of handles over the message types of `palmflow-messages`), [`Params`] checked at load time,
//! the tick-time context [`Io`] (time in ns and seconds since the run's start, inputs with their
//! runtime-owned sequence numbers and stamps, output slots filled in place), and
//! [`OperatorBench`] to tick one operator in its crate's tests. `palmflow-runtime` schedules
//! operators and carries their streams; an operator never sees it.
//!
//! # An operator
//!
//! A thin adapter over a library struct (here a gain), about 30 lines, ticked on the bench:
//!
//! ```
//! use palmflow_api::{ports, Io, Operator, OperatorBench, OperatorError, ParamCheck, Params, Setup};
//! use palmflow_messages::{JointState, JointTorque};
//!
//! #[derive(Debug, Clone, serde::Serialize, serde::Deserialize)]
//! #[serde(deny_unknown_fields, default)]
//! pub struct DampingParams {
//!     /// Damping gain, N m s/rad (default 2).
//!     pub kd: f64,
//! }
//! impl Default for DampingParams {
//!     fn default() -> Self { DampingParams { kd: 2.0 } }
//! }
//! impl Params for DampingParams {
//!     fn validate(&self, check: &mut ParamCheck) { check.non_negative("kd", self.kd); }
//! }
//!
//! ports! {
//!     pub struct DampingPorts {
//!         inputs { state: JointState }
//!         outputs { torque: JointTorque }
//!     }
//! }
//!
//! pub struct Damping { kd: f64, ports: DampingPorts }
//!
//! impl Operator for Damping {
//!     type Params = DampingParams;
//!     type Ports = DampingPorts;
//!
//!     fn new(p: DampingParams, ports: DampingPorts, _setup: &mut Setup) -> Result<Self, OperatorError> {
//!         Ok(Damping { kd: p.kd, ports })
//!     }
//!     fn tick(&mut self, io: &mut Io) -> Result<(), OperatorError> {
//!         let Some(state) = io.read(&self.ports.state) else { return Ok(()) };
//!         let (v, stamp) = (state.v, state.stamp_ns);
//!         let out = io.write(&self.ports.torque);
//!         out.stamp_ns = stamp; // the data's time; the runtime numbers the samples (`seq`)
//!         for (t, v) in out.tau.iter_mut().zip(v) { *t = -self.kd * v; }
//!         Ok(())
//!     }
//! }
//!
//! let mut bench = OperatorBench::<Damping>::new("damping", DampingParams::default(), &["state"], ".").unwrap();
//! bench.tick(0).unwrap();
//! assert!(bench.output::<JointTorque>("torque").is_none(), "no state yet, no torque");
//! bench.set("state", &JointState { v: [1.0; 7], ..Default::default() }, 1_000_000);
//! bench.tick(1_000_000).unwrap();
//! assert_eq!(bench.output::<JointTorque>("torque").unwrap().tau, [-2.0; 7]);
//! let bad = OperatorBench::<Damping>::new("damping", DampingParams { kd: -1.0 }, &["state"], ".");
//! assert!(bad.err().unwrap().to_string().contains("params.kd: must be finite and >= 0"));
//! ```
//!
//! A graph file names the kind (`kind: damping`) once the binary's registry maps the name to
//! it (`palmflow_runtime::Registry::add::<Damping>("damping")`).

mod bench;
#[doc(hidden)]
pub mod edge;
#[doc(hidden)]
pub mod operator;
#[doc(hidden)]
pub mod ports;
pub mod stats;
mod summary;

pub use bench::OperatorBench;
pub use operator::{
    In, Input, InputMode, Io, NoParams, Operator, OperatorError, Output, ParamCheck, ParamIssue, Params, PortDecl,
    RunEnd, SampleMeta, Setup, input, output,
};
pub use ports::{NoPorts, Ports};
pub use summary::UnitSummary;
