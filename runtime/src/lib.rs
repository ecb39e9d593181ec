//! palmflow-runtime: runs a dataflow graph of typed operators described by a YAML file, in one
//! process or spread over machines connected by Zenoh.
//!
//! * [`graph`]: the file (`name`, `clock`, `machines`, `loops`, `operators`), parsed into
//!   `deny_unknown_fields` structs and validated as a whole ([`graph::load_file`] reports every
//!   problem at once as `FILE:LINE:COL: message`).
//! * [`Operator`]: an operator kind declares typed ports ([`input`], [`output`] over the message
//!   types of `palmflow-messages`), a [`Params`] type and the hooks `new` / `start` / `tick` /
//!   `stop`. A [`Registry`] built by the binary maps kind names to kinds.
//! * Scheduling: operators with the same `loop:` run in one thread, in dependency order, once per
//!   sample of the loop's trigger stream (a member's output, e.g. the robot boundary's
//!   `franka/joint_state`, stands for that member's one input from outside the loop); a member
//!   with `late` inputs (the robot boundary's torque) has a second phase after the rest of the
//!   loop, in the same cycle. Every other operator has its own thread and runs when its inputs
//!   change, every period, or (the clock source) every step.
//! * Clocks: `lockstep` — the clock-source operator owns time `t`; every unit of work publishes a
//!   promise `G` ("every output with visible time < G is out"), and a unit runs at `t` only when
//!   all its producers promise `G > t` (`G >= t` over a `.delayed()` feedback edge). An operator
//!   with a modelled latency `L` ([`Setup::set_latency`]) triggered at `t` publishes outputs
//!   visible at `t + L`, so a run is deterministic whatever the machines' speed. `realtime` —
//!   wall-clock time.
//! * Transport: in-process edges copy values into preallocated slots (`clone_from`, no encoding);
//!   streams that leave the process go over Zenoh on `<graph>/<operator>/<port>` with the
//!   `palmflow-messages` codec (type name + schema hash header, bincode payload).
//!
//! # Layers
//!
//! Each module imports only the ones below it (no cycles):
//!
//! | layer | modules |
//! |---|---|
//! | bottom | `edge` (erased message ops, queues, slots, wake-ups), `summary` (what a unit reports), [`node`] (YAML with locations), [`rt`] (OS real time) |
//! | operator API | `operator` ([`Operator`], ports, [`Io`], [`Setup`], [`RunEnd`]), `registry` ([`Registry`]) |
//! | graph | [`graph`] (parse, resolve, check) |
//! | execution | [`exec`] (units, loops, the lockstep promises), [`record`] (MCAP) |
//! | transport | [`transport`] (Zenoh sessions, QoS, liveliness, producers, the loop's sender thread) |
//! | launch | [`launch`] (wires a graph onto units and, in `launch/wiring.rs`, onto Zenoh; runs it) |
//!
//! The commands (`launch`, `check`, `graph`, `list`, `echo`, `hz`, `record`, `bench`), the
//! monitors and the Mermaid printer are the `palmflow-cli` crate, above this one; the toy kinds
//! of the runtime's tests are `palmflow-toy` (`testing/toy`).
//!
//! # An operator
//!
//! Operator kinds are written against `palmflow-api` (re-exported here), which has the trait,
//! the ports, the parameters, [`Io`] and a bench to tick one operator in tests; a [`Registry`]
//! built by the binary maps kind names to kinds:
//!
//! ```ignore
//! let mut registry = palmflow_runtime::Registry::new();
//! registry.add::<Damping>("damping"); // the example of palmflow_api's docs
//! ```

// Style lints left for a later pass (nested `if`s read better than let-chains here; erased
// fn-pointer types are spelled out where they are used once).
#![allow(
    clippy::collapsible_if,
    clippy::type_complexity,
    clippy::needless_range_loop,
    clippy::manual_clamp,
    clippy::for_kv_map
)]

pub mod exec;
pub mod graph;
pub mod launch;
pub mod node;
pub mod record;
mod registry;
pub mod rt;
pub mod transport;

pub use graph::{ClockMode, Graph, Overrides, load_file};
// The operator API lives in its own crate (no transport in an operator's dependencies); the
// runtime's modules name its parts by the paths they had here.
pub use palmflow_api::{
    In, Input, InputMode, Io, NoParams, NoPorts, Operator, OperatorBench, OperatorError, Output, ParamCheck,
    ParamIssue, Params, PortDecl, Ports, RunEnd, SampleMeta, Setup, UnitSummary, input, output, ports,
};
pub(crate) use palmflow_api::{edge, operator};
pub use registry::{KindSpec, Registry};
