//! The graph file: parsing, overrides and validation.
//!
//! ```yaml
//! name: tray-retrieval
//! clock: lockstep                 # or realtime (default lockstep)
//! lease: 2s                       # optional Zenoh session lease
//! machines:                       # optional; omitted = one local machine
//!   robot: { zenoh: ../deploy/zenoh/robot.json5 }   # path relative to this file
//! loops:
//!   control: { trigger: sim/joint_state, period: 1ms, deadline: 900us, rt_priority: 80 }
//! operators:
//!   sim: { kind: sim, machine: robot, params: { ... }, inputs: { torque: osc/torque } }
//! ```
//!
//! [`load`] reports every problem at once as [`Diagnostic`]s (`FILE:LINE:COL: message`).

use std::collections::HashMap;
use std::fmt;
use std::path::{Path, PathBuf};

use serde::Deserialize;

use crate::node::{LNode, Loc, Node, parse_yaml};
use crate::operator::InputMode;
use crate::registry::{BoxedParams, Registry};

mod check;
mod parse;
mod resolve;

/// One problem found in a graph file.
#[derive(Debug, Clone, PartialEq)]
pub struct Diagnostic {
    /// Where (None: the file as a whole, or a command-line override).
    pub loc: Option<Loc>,
    /// What, naming operators, ports and types.
    pub message: String,
}

/// All problems of a graph file.
#[derive(Debug, Clone)]
pub struct CheckError {
    /// The file.
    pub file: PathBuf,
    /// Sorted by location.
    pub diagnostics: Vec<Diagnostic>,
}

impl fmt::Display for CheckError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        for (i, d) in self.diagnostics.iter().enumerate() {
            if i > 0 {
                writeln!(f)?;
            }
            match d.loc {
                Some(l) if l.line > 0 => write!(f, "{}:{}:{}: {}", self.file.display(), l.line, l.column, d.message)?,
                _ => write!(f, "{}: {}", self.file.display(), d.message)?,
            }
        }
        Ok(())
    }
}
impl std::error::Error for CheckError {}

/// Who owns time.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum ClockMode {
    /// The clock-source operator owns (sim) time; runs are deterministic.
    #[default]
    Lockstep,
    /// Wall-clock time.
    Realtime,
}

/// A duration written with a unit: `1ms`, `900us`, `2s`, `250ns`, `1.5ms`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Dur(pub u64);

impl<'de> Deserialize<'de> for Dur {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        let s = String::deserialize(d)?;
        parse_duration(&s).map(Dur).map_err(serde::de::Error::custom)
    }
}

/// Parses `1ms`, `900us`, `2s`, `250ns`, `1.5ms` into ns.
pub fn parse_duration(s: &str) -> Result<u64, String> {
    let s = s.trim();
    let split = s.find(|c: char| !(c.is_ascii_digit() || c == '.')).unwrap_or(s.len());
    let (num, unit) = s.split_at(split);
    let scale = match unit.trim() {
        "ns" => 1.0,
        "us" | "µs" => 1e3,
        "ms" => 1e6,
        "s" => 1e9,
        "min" => 60e9,
        _ => return Err(format!("expected a duration with a unit (ns, us, ms, s, min), e.g. `1ms`; found `{s}`")),
    };
    let x: f64 = num.parse().map_err(|_| format!("expected a duration such as `1ms`, found `{s}`"))?;
    if !x.is_finite() || x < 0.0 {
        return Err(format!("expected a non-negative duration, found `{s}`"));
    }
    Ok((x * scale).round() as u64)
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawMachine {
    #[serde(default)]
    zenoh: Option<String>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawLoop {
    trigger: String,
    #[serde(default)]
    period: Option<Dur>,
    #[serde(default)]
    deadline: Option<Dur>,
    #[serde(default)]
    rt_priority: Option<i64>,
}

/// A machine of the graph.
#[derive(Debug, Clone)]
pub struct Machine {
    /// Name.
    pub name: String,
    /// Zenoh configuration file (resolved relative to the graph file).
    pub zenoh: Option<PathBuf>,
}

/// A stream `<operator>/<port>`.
#[derive(Debug, Clone, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct StreamRef {
    /// Producing operator.
    pub operator: String,
    /// Its output port.
    pub port: String,
}

impl fmt::Display for StreamRef {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}/{}", self.operator, self.port)
    }
}

/// A loop group.
#[derive(Debug, Clone)]
pub struct LoopDef {
    /// Name (also the diagnostics stream `<graph>/<loop>/diagnostics`).
    pub name: String,
    /// Stream whose every sample runs one cycle. A trigger named as a member's output (e.g.
    /// `franka/joint_state`, the robot boundary's) resolves to that member's one input from
    /// outside the loop (e.g. `sim/joint_state`).
    pub trigger: StreamRef,
    /// Nominal period, ns (informative).
    pub period_ns: Option<u64>,
    /// Cycle deadline, ns (wall-clock duration of one cycle).
    pub deadline_ns: Option<u64>,
    /// Real-time priority of the loop's thread (Linux `SCHED_FIFO`, 1-99); None: the default
    /// scheduler. If the OS refuses it, the loop runs at the default priority with a warning.
    pub rt_priority: Option<u8>,
    /// Members in dependency order.
    pub members: Vec<usize>,
}

/// A wired input.
#[derive(Debug, Clone)]
pub struct InputEdge {
    /// Consumer port.
    pub port: String,
    /// Index of the port in the kind's INPUTS.
    pub port_index: usize,
    /// Producer stream.
    pub from: StreamRef,
    /// Read mode of the port.
    pub mode: InputMode,
}

/// An operator instance.
pub struct OperatorDef {
    /// Name.
    pub name: String,
    /// Kind name.
    pub kind: String,
    /// Machine it runs on.
    pub machine: String,
    /// Loop group, if any.
    pub loop_name: Option<String>,
    /// Wired inputs.
    pub inputs: Vec<InputEdge>,
    pub(crate) params: Option<BoxedParams>,
}

impl fmt::Debug for OperatorDef {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("OperatorDef")
            .field("name", &self.name)
            .field("kind", &self.kind)
            .field("machine", &self.machine)
            .field("loop", &self.loop_name)
            .field("inputs", &self.inputs)
            .finish()
    }
}

/// A validated graph.
#[derive(Debug)]
pub struct Graph {
    /// File it came from.
    pub file: PathBuf,
    /// Graph name (first chunk of every key).
    pub name: String,
    /// Clock.
    pub clock: ClockMode,
    /// Zenoh lease, ns.
    pub lease_ns: Option<u64>,
    /// Machines (one implicit `local` machine when the file defines none).
    pub machines: Vec<Machine>,
    /// Loop groups.
    pub loops: Vec<LoopDef>,
    /// Operators, in file order.
    pub operators: Vec<OperatorDef>,
}

impl Graph {
    /// Index of operator `name`.
    pub fn op_index(&self, name: &str) -> Option<usize> {
        self.operators.iter().position(|o| o.name == name)
    }
    /// Zenoh key of a stream.
    pub fn key(&self, s: &StreamRef) -> String {
        format!("{}/{}/{}", self.name, s.operator, s.port)
    }
    /// Every stream (output port) with its type name, in operator order.
    pub fn streams<'a>(&'a self, reg: &'a Registry) -> Vec<(StreamRef, &'static str)> {
        let mut v = Vec::new();
        for op in &self.operators {
            if let Some(k) = reg.kind(&op.kind) {
                for p in k.outputs {
                    v.push((StreamRef { operator: op.name.clone(), port: p.name.into() }, p.ty.name));
                }
            }
        }
        v
    }
}

/// Command-line changes applied before validation.
#[derive(Debug, Clone, Default)]
pub struct Overrides {
    /// `--place op=machine`.
    pub place: Vec<(String, String)>,
    /// `--set op.field.sub=value` (value parsed as YAML).
    pub set: Vec<(String, String, String)>,
    /// `--clock lockstep|realtime`: the graph's clock, over its `clock:` key.
    pub clock: Option<ClockMode>,
}

impl Overrides {
    /// Parses `op=machine`.
    pub fn parse_place(s: &str) -> Result<(String, String), String> {
        let (op, m) = s.split_once('=').ok_or_else(|| format!("expected `--place operator=machine`, found `{s}`"))?;
        Ok((op.trim().into(), m.trim().into()))
    }
    /// Parses `op.field=value`.
    pub fn parse_set(s: &str) -> Result<(String, String, String), String> {
        let (lhs, value) =
            s.split_once('=').ok_or_else(|| format!("expected `--set operator.param=value`, found `{s}`"))?;
        let (op, field) =
            lhs.split_once('.').ok_or_else(|| format!("expected `--set operator.param=value`, found `{s}`"))?;
        Ok((op.trim().into(), field.trim().into(), value.into()))
    }
}

/// Reads and validates a graph file.
pub fn load_file(path: &Path, reg: &Registry, ov: &Overrides) -> Result<Graph, CheckError> {
    match std::fs::read_to_string(path) {
        Ok(text) => load(path, &text, reg, ov),
        Err(e) => Err(CheckError {
            file: path.into(),
            diagnostics: vec![Diagnostic { loc: None, message: format!("cannot read the graph file: {e}") }],
        }),
    }
}

fn valid_id(s: &str) -> bool {
    !s.is_empty() && s.chars().all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-')
}

struct Ctx {
    diags: Vec<Diagnostic>,
}

impl Ctx {
    fn err(&mut self, loc: Loc, message: impl Into<String>) {
        self.diags.push(Diagnostic { loc: Some(loc), message: message.into() });
    }
    fn node_err(&mut self, e: crate::node::NodeError, fallback: Loc, what: &str) {
        let field = e.path.as_deref().filter(|p| !p.is_empty()).map(|p| format!(" field `{p}`")).unwrap_or_default();
        self.err(e.loc.unwrap_or(fallback), format!("{what}{field}: {}", e.message));
    }
    fn string(&mut self, n: &LNode, what: &str) -> Option<String> {
        match &n.node {
            Node::Str(s) => Some(s.clone()),
            _ => {
                self.err(n.loc, format!("{what}: expected a string, found {}", n.describe()));
                None
            }
        }
    }
    fn check_dups(&mut self, map: &LNode, what: &str) {
        let mut seen: HashMap<&str, Loc> = HashMap::new();
        for (k, _) in map.entries() {
            if let Some(first) = seen.get(k.name.as_str()) {
                self.err(k.loc, format!("duplicate {what} `{}` (first defined at {first})", k.name));
            } else {
                seen.insert(&k.name, k.loc);
            }
        }
    }
}

fn parse_stream(s: &str) -> Option<StreamRef> {
    let (op, port) = s.split_once('/')?;
    if op.is_empty() || port.is_empty() || port.contains('/') {
        return None;
    }
    Some(StreamRef { operator: op.trim().into(), port: port.trim().into() })
}

/// Parses and validates graph text (`path` is used for messages and relative paths), in three
/// steps: the syntax ([`parse`]), resolution against the registry ([`resolve`]) and the
/// whole-graph checks ([`check`]). Every problem of every step is reported at once.
pub fn load(path: &Path, text: &str, reg: &Registry, ov: &Overrides) -> Result<Graph, CheckError> {
    let fail = |diagnostics| CheckError { file: path.into(), diagnostics };
    let root = match parse_yaml(text) {
        Ok(r) => r,
        Err(e) => return Err(fail(vec![Diagnostic { loc: Some(e.loc), message: e.message }])),
    };
    let mut cx = Ctx { diags: Vec::new() };
    if !matches!(root.node, Node::Map(_)) {
        cx.err(root.loc, format!("a graph file is a mapping with `name` and `operators`; found {}", root.describe()));
        return Err(fail(cx.diags));
    }
    let raw = parse::parse(&mut cx, &root, path, ov);
    let resolve::Resolved { ops, op_locs, edge_locs } = resolve::operators(&mut cx, &raw, reg);
    let mut loops = resolve::loops(&mut cx, &raw.loops, &ops, reg);
    check::cycles_and_order(&mut cx, &ops, &op_locs, &edge_locs, &mut loops);
    let clock_loc = root.get("clock").map(|n| n.loc).unwrap_or(root.loc);
    check::clock_source(&mut cx, raw.clock, &ops, reg, clock_loc);
    if !cx.diags.is_empty() {
        let mut diags = cx.diags;
        diags.sort_by_key(|d| d.loc.map(|l| (l.line, l.column)).unwrap_or((u32::MAX, 0)));
        diags.dedup();
        return Err(fail(diags));
    }
    let parse::RawGraph { name, clock, lease_ns, machines, .. } = raw;
    Ok(Graph { file: path.into(), name, clock, lease_ns, machines, loops, operators: ops })
}
