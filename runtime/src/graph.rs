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

use std::collections::{BTreeMap, HashMap};
use std::fmt;
use std::path::{Path, PathBuf};

use serde::Deserialize;

use crate::node::{LNode, Loc, Node, from_node, parse_yaml};
use crate::operator::InputMode;
use crate::registry::{BoxedParams, Registry};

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
    /// Stream whose every sample runs one cycle.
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

/// Inserts `value` at dotted `path` under `node` (creating mappings), marking it as an override.
fn set_path(node: &mut LNode, path: &str, value: LNode) -> Result<(), String> {
    let (head, rest) = match path.split_once('.') {
        Some((h, r)) => (h, Some(r)),
        None => (path, None),
    };
    if matches!(node.node, Node::Null) {
        node.node = Node::Map(Vec::new());
    }
    let Node::Map(entries) = &mut node.node else {
        return Err(format!("cannot set `{path}`: the value there is {}, not a mapping", node.describe()));
    };
    let idx = match entries.iter().position(|(k, _)| k.name == head) {
        Some(i) => i,
        None => {
            entries.push((
                crate::node::LKey { name: head.into(), loc: Loc::default() },
                LNode { node: Node::Null, loc: Loc::default() },
            ));
            entries.len() - 1
        }
    };
    match rest {
        None => {
            entries[idx].1 = value;
            Ok(())
        }
        Some(r) => set_path(&mut entries[idx].1, r, value),
    }
}

struct RawOp {
    name: String,
    loc: Loc,
    kind: Option<(String, Loc)>,
    machine: Option<(String, Loc)>,
    loop_name: Option<(String, Loc)>,
    params: Option<LNode>,
    inputs: Vec<(String, Loc, Vec<(String, Loc)>)>,
    inputs_loc: Loc,
}

/// Parses and validates graph text (`path` is used for messages and relative paths).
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
    cx.check_dups(&root, "key");
    const TOP: &[&str] = &["name", "clock", "lease", "machines", "loops", "operators"];
    for (k, _) in root.entries() {
        if !TOP.contains(&k.name.as_str()) {
            cx.err(k.loc, format!("unknown key `{}`; expected one of: {}", k.name, TOP.join(", ")));
        }
    }
    let name = match root.get("name") {
        Some(n) => cx.string(n, "`name`").unwrap_or_default(),
        None => {
            cx.err(root.loc, "missing key `name`: give the graph a name (the first chunk of every Zenoh key)");
            String::new()
        }
    };
    if !name.is_empty() && !valid_id(&name) {
        cx.err(
            root.get("name").map(|n| n.loc).unwrap_or_default(),
            format!("graph name `{name}` must use only letters, digits, `_` and `-`"),
        );
    }
    let clock = root
        .get("clock")
        .map(|n| {
            from_node::<ClockMode>(n).unwrap_or_else(|e| {
                cx.node_err(e, n.loc, "`clock` (expected `lockstep` or `realtime`)");
                ClockMode::Lockstep
            })
        })
        .unwrap_or_default();
    let clock = ov.clock.unwrap_or(clock);
    let lease_ns = root.get("lease").and_then(|n| match from_node::<Dur>(n) {
        Ok(d) => Some(d.0),
        Err(e) => {
            cx.node_err(e, n.loc, "`lease`");
            None
        }
    });
    let dir = path.parent().map(Path::to_path_buf).unwrap_or_default();

    // machines
    let mut machines = Vec::new();
    if let Some(ms) = root.get("machines") {
        cx.check_dups(ms, "machine");
        match &ms.node {
            Node::Map(entries) => {
                for (k, v) in entries {
                    if !valid_id(&k.name) {
                        cx.err(k.loc, format!("machine name `{}` must use only letters, digits, `_` and `-`", k.name));
                    }
                    let raw = if matches!(v.node, Node::Null) {
                        Some(RawMachine { zenoh: None })
                    } else {
                        from_node::<RawMachine>(v)
                            .map_err(|e| cx.node_err(e, v.loc, &format!("machine `{}`", k.name)))
                            .ok()
                    };
                    if let Some(raw) = raw {
                        machines.push(Machine { name: k.name.clone(), zenoh: raw.zenoh.map(|z| dir.join(z)) });
                    }
                }
            }
            Node::Null => {}
            _ => cx.err(ms.loc, format!("`machines` must be a mapping of machine names, found {}", ms.describe())),
        }
    }
    let implicit_machine = machines.is_empty();
    if implicit_machine {
        machines.push(Machine { name: "local".into(), zenoh: None });
    }

    // loops
    struct RawLoopDef {
        name: String,
        loc: Loc,
        trigger: Option<(StreamRef, Loc)>,
        period_ns: Option<u64>,
        deadline_ns: Option<u64>,
        rt_priority: Option<u8>,
    }
    let mut loops: Vec<RawLoopDef> = Vec::new();
    if let Some(ls) = root.get("loops") {
        cx.check_dups(ls, "loop");
        match &ls.node {
            Node::Map(entries) => {
                for (k, v) in entries {
                    if !valid_id(&k.name) {
                        cx.err(k.loc, format!("loop name `{}` must use only letters, digits, `_` and `-`", k.name));
                    }
                    match from_node::<RawLoop>(v) {
                        Ok(raw) => {
                            let tloc = v.get("trigger").map(|n| n.loc).unwrap_or(v.loc);
                            let trigger = parse_stream(&raw.trigger);
                            if trigger.is_none() {
                                cx.err(
                                    tloc,
                                    format!(
                                        "loop `{}`: trigger `{}` must be a stream `operator/port`",
                                        k.name, raw.trigger
                                    ),
                                );
                            }
                            let rt_priority = match raw.rt_priority {
                                None => None,
                                Some(p @ 1..=99) => Some(p as u8),
                                Some(p) => {
                                    let ploc = v.get("rt_priority").map(|n| n.loc).unwrap_or(v.loc);
                                    cx.err(
                                        ploc,
                                        format!(
                                            "loop `{}`: rt_priority {p} is out of range: give a SCHED_FIFO priority 1-99, or leave it out for the default scheduler",
                                            k.name
                                        ),
                                    );
                                    None
                                }
                            };
                            loops.push(RawLoopDef {
                                name: k.name.clone(),
                                loc: k.loc,
                                trigger: trigger.map(|t| (t, tloc)),
                                period_ns: raw.period.map(|d| d.0),
                                deadline_ns: raw.deadline.map(|d| d.0),
                                rt_priority,
                            });
                        }
                        Err(e) => {
                            cx.node_err(e, v.loc, &format!("loop `{}`", k.name));
                            loops.push(RawLoopDef {
                                name: k.name.clone(),
                                loc: k.loc,
                                trigger: None,
                                period_ns: None,
                                deadline_ns: None,
                                rt_priority: None,
                            });
                        }
                    }
                }
            }
            Node::Null => {}
            _ => cx.err(ls.loc, format!("`loops` must be a mapping of loop names, found {}", ls.describe())),
        }
    }

    // operators (syntax)
    let mut raw_ops: Vec<RawOp> = Vec::new();
    match root.get("operators") {
        None => cx.err(root.loc, "missing key `operators`: a graph needs at least one operator"),
        Some(os) => {
            cx.check_dups(os, "operator");
            if !matches!(os.node, Node::Map(_)) {
                cx.err(os.loc, format!("`operators` must be a mapping of operator names, found {}", os.describe()));
            }
            for (k, v) in os.entries() {
                let opname = k.name.clone();
                if !valid_id(&opname) {
                    cx.err(k.loc, format!("operator name `{opname}` must use only letters, digits, `_` and `-`"));
                }
                let mut op = RawOp {
                    name: opname.clone(),
                    loc: k.loc,
                    kind: None,
                    machine: None,
                    loop_name: None,
                    params: None,
                    inputs: Vec::new(),
                    inputs_loc: k.loc,
                };
                if !matches!(v.node, Node::Map(_)) {
                    cx.err(v.loc, format!("operator `{opname}` must be a mapping with `kind`, found {}", v.describe()));
                    raw_ops.push(op);
                    continue;
                }
                cx.check_dups(v, &format!("key of operator `{opname}`"));
                const OPK: &[&str] = &["kind", "machine", "loop", "params", "inputs"];
                for (kk, vv) in v.entries() {
                    let what = format!("operator `{opname}`: `{}`", kk.name);
                    match kk.name.as_str() {
                        "kind" => op.kind = cx.string(vv, &what).map(|s| (s, vv.loc)),
                        "machine" => op.machine = cx.string(vv, &what).map(|s| (s, vv.loc)),
                        "loop" => op.loop_name = cx.string(vv, &what).map(|s| (s, vv.loc)),
                        "params" => op.params = Some(vv.clone()),
                        "inputs" => {
                            op.inputs_loc = kk.loc;
                            match &vv.node {
                                Node::Map(entries) => {
                                    for (pk, pv) in entries {
                                        let srcs: Vec<(String, Loc)> = match &pv.node {
                                            Node::Str(s) => vec![(s.clone(), pv.loc)],
                                            Node::Seq(items) => items
                                                .iter()
                                                .filter_map(|i| cx.string(i, &format!("operator `{opname}`: input `{}`", pk.name)).map(|s| (s, i.loc)))
                                                .collect(),
                                            _ => {
                                                cx.err(pv.loc, format!("operator `{opname}`: input `{}` must name a stream `operator/port`, found {}", pk.name, pv.describe()));
                                                continue;
                                            }
                                        };
                                        op.inputs.push((pk.name.clone(), pk.loc, srcs));
                                    }
                                }
                                Node::Null => {}
                                _ => cx.err(vv.loc, format!("operator `{opname}`: `inputs` must map input ports to streams `operator/port`, found {}", vv.describe())),
                            }
                        }
                        other => cx.err(
                            kk.loc,
                            format!("operator `{opname}`: unknown key `{other}`; expected one of: {}", OPK.join(", ")),
                        ),
                    }
                }
                if op.kind.is_none() && v.get("kind").is_none() {
                    cx.err(k.loc, format!("operator `{opname}`: missing key `kind`"));
                }
                raw_ops.push(op);
            }
        }
    }

    // overrides
    for (opn, m) in &ov.place {
        match raw_ops.iter_mut().find(|o| &o.name == opn) {
            Some(o) => o.machine = Some((m.clone(), Loc::default())),
            None => cx.diags.push(Diagnostic {
                loc: None,
                message: format!("--place {opn}={m}: no operator `{opn}` in the graph"),
            }),
        }
    }
    for (opn, field, value) in &ov.set {
        let Some(o) = raw_ops.iter_mut().find(|o| &o.name == opn) else {
            cx.diags.push(Diagnostic {
                loc: None,
                message: format!("--set {opn}.{field}={value}: no operator `{opn}` in the graph"),
            });
            continue;
        };
        let mut vnode = match parse_yaml(value) {
            Ok(n) => n,
            Err(e) => {
                cx.diags.push(Diagnostic { loc: None, message: format!("--set {opn}.{field}={value}: {}", e.message) });
                continue;
            }
        };
        vnode.loc = Loc::default();
        let params = o.params.get_or_insert(LNode { node: Node::Null, loc: Loc::default() });
        if let Err(e) = set_path(params, field, vnode) {
            cx.diags.push(Diagnostic { loc: None, message: format!("--set {opn}.{field}={value}: {e}") });
        }
    }

    // operators (semantics)
    let single_machine = machines.len() == 1;
    let op_names: Vec<String> = raw_ops.iter().map(|o| o.name.clone()).collect();
    let mut ops: Vec<OperatorDef> = Vec::new();
    let mut op_locs: Vec<Loc> = Vec::new();
    let mut edge_locs: Vec<Vec<Loc>> = Vec::new();
    let kinds_list = || {
        let mut ks: Vec<&str> = reg.kinds().iter().map(|k| k.name.as_str()).collect();
        ks.sort();
        if ks.is_empty() { "(none registered in this binary)".to_string() } else { ks.join(", ") }
    };
    for lp in &loops {
        if op_names.contains(&lp.name) {
            cx.err(
                lp.loc,
                format!(
                    "loop `{}` has the name of an operator; its diagnostics stream `{}/diagnostics` would collide",
                    lp.name, lp.name
                ),
            );
        }
    }
    for op in &raw_ops {
        let spec = match &op.kind {
            Some((k, kloc)) => match reg.kind(k) {
                Some(s) => Some(s),
                None => {
                    cx.err(
                        *kloc,
                        format!("operator `{}`: unknown operator kind `{k}`; known kinds: {}", op.name, kinds_list()),
                    );
                    None
                }
            },
            None => None,
        };
        let machine = match &op.machine {
            Some((m, mloc)) => {
                if !machines.iter().any(|x| &x.name == m) {
                    let known: Vec<&str> = machines.iter().map(|x| x.name.as_str()).collect();
                    let msg = format!(
                        "operator `{}` is placed on undefined machine `{m}`; defined machines: {}{}",
                        op.name,
                        known.join(", "),
                        if implicit_machine {
                            " (the graph defines no `machines:`, so all operators run on `local`)"
                        } else {
                            ""
                        }
                    );
                    if mloc.line == 0 {
                        cx.diags.push(Diagnostic { loc: None, message: format!("--place: {msg}") });
                    } else {
                        cx.err(*mloc, msg);
                    }
                }
                m.clone()
            }
            None if single_machine => machines[0].name.clone(),
            None => {
                cx.err(
                    op.loc,
                    format!(
                        "operator `{}` has no `machine:` and the graph defines {} machines ({}); choose one",
                        op.name,
                        machines.len(),
                        machines.iter().map(|m| m.name.as_str()).collect::<Vec<_>>().join(", ")
                    ),
                );
                String::new()
            }
        };
        if let Some((l, lloc)) = &op.loop_name {
            if !loops.iter().any(|x| &x.name == l) {
                let known: Vec<&str> = loops.iter().map(|x| x.name.as_str()).collect();
                cx.err(
                    *lloc,
                    format!(
                        "operator `{}`: loop `{l}` is not defined under `loops:` (defined: {})",
                        op.name,
                        if known.is_empty() { "none".into() } else { known.join(", ") }
                    ),
                );
            }
        }
        let mut inputs = Vec::new();
        let mut locs = Vec::new();
        let mut params = None;
        if let Some(spec) = spec {
            if spec.clock_source && op.loop_name.is_some() {
                cx.err(
                    op.loop_name.as_ref().map(|l| l.1).unwrap_or(op.loc),
                    format!(
                        "operator `{}` (kind `{}`) is a clock source and cannot be in a loop group",
                        op.name, spec.name
                    ),
                );
            }
            for (port, ploc, srcs) in &op.inputs {
                let Some((port_index, decl)) = spec.inputs.iter().enumerate().find(|(_, p)| p.name == port) else {
                    let known: Vec<&str> = spec.inputs.iter().map(|p| p.name).collect();
                    cx.err(
                        *ploc,
                        format!(
                            "operator `{}` (kind `{}`) has no input port `{port}`; its inputs are: {}",
                            op.name,
                            spec.name,
                            if known.is_empty() { "none".into() } else { known.join(", ") }
                        ),
                    );
                    continue;
                };
                if srcs.len() > 1 {
                    let list: Vec<String> = srcs.iter().map(|(s, l)| format!("`{s}` ({l})")).collect();
                    cx.err(
                        srcs[1].1,
                        format!(
                            "input `{}.{port}` ({}) has {} producers: {}; an input takes exactly one stream",
                            op.name,
                            decl.ty.name,
                            srcs.len(),
                            list.join(", ")
                        ),
                    );
                    continue;
                }
                if inputs.iter().any(|e: &InputEdge| &e.port == port) {
                    let first =
                        inputs.iter().position(|e: &InputEdge| &e.port == port).map(|i| locs[i]).unwrap_or_default();
                    cx.err(*ploc, format!(
                        "input `{}.{port}` ({}) has two producers (first wired at {first}); an input takes exactly one stream",
                        op.name, decl.ty.name
                    ));
                    continue;
                }
                let Some((src, sloc)) = srcs.first() else {
                    continue;
                };
                let Some(from) = parse_stream(src) else {
                    cx.err(
                        *sloc,
                        format!(
                            "operator `{}`: input `{port}` must name a stream `operator/port`, found `{src}`",
                            op.name
                        ),
                    );
                    continue;
                };
                let Some(prod) = raw_ops.iter().find(|o| o.name == from.operator) else {
                    cx.err(
                        *sloc,
                        format!(
                            "input `{}.{port}` is wired to `{from}`, but there is no operator `{}` in the graph",
                            op.name, from.operator
                        ),
                    );
                    continue;
                };
                if let Some(pspec) = prod.kind.as_ref().and_then(|(k, _)| reg.kind(k)) {
                    match pspec.output(&from.port) {
                        None => {
                            let known: Vec<&str> = pspec.outputs.iter().map(|p| p.name).collect();
                            cx.err(*sloc, format!(
                                "input `{}.{port}` is wired to `{from}`, but operator `{}` (kind `{}`) has no output port `{}`; its outputs are: {}",
                                op.name,
                                from.operator,
                                pspec.name,
                                from.port,
                                if known.is_empty() { "none".into() } else { known.join(", ") }
                            ));
                            continue;
                        }
                        Some(out) if out.ty.name != decl.ty.name => {
                            cx.err(
                                *sloc,
                                format!(
                                    "type mismatch: output `{from}` ({}) feeds input `{}.{port}` ({})",
                                    out.ty.name, op.name, decl.ty.name
                                ),
                            );
                            continue;
                        }
                        Some(_) => {}
                    }
                }
                inputs.push(InputEdge { port: port.clone(), port_index, from, mode: decl.mode });
                locs.push(*sloc);
            }
            for decl in spec.inputs.iter().filter(|d| d.required) {
                let wired = op.inputs.iter().any(|(p, _, _)| p == decl.name);
                if !wired {
                    cx.err(op.inputs_loc, format!(
                        "operator `{}` (kind `{}`): required input `{}` ({}) has no producer; wire it under `inputs: {{ {}: <operator>/<port> }}`",
                        op.name, spec.name, decl.name, decl.ty.name, decl.name
                    ));
                }
            }
            match (spec.parse_params)(op.params.as_ref(), op.loc) {
                Ok(p) => params = Some(p),
                Err(fails) => {
                    for f in fails {
                        let field = if f.field.is_empty() { String::new() } else { format!(" `{}`", f.field) };
                        let msg =
                            format!("operator `{}` (kind `{}`): parameter{field}: {}", op.name, spec.name, f.message);
                        if f.loc.line == 0 {
                            cx.diags.push(Diagnostic { loc: None, message: format!("--set: {msg}") });
                        } else {
                            cx.err(f.loc, msg);
                        }
                    }
                }
            }
        }
        ops.push(OperatorDef {
            name: op.name.clone(),
            kind: op.kind.as_ref().map(|k| k.0.clone()).unwrap_or_default(),
            machine,
            loop_name: op.loop_name.as_ref().map(|l| l.0.clone()),
            inputs,
            params,
        });
        op_locs.push(op.loc);
        edge_locs.push(locs);
    }

    // loops: trigger, membership, machine
    let mut loop_defs = Vec::new();
    for lp in &loops {
        let members: Vec<usize> =
            ops.iter().enumerate().filter(|(_, o)| o.loop_name.as_deref() == Some(&lp.name)).map(|(i, _)| i).collect();
        if members.is_empty() {
            cx.err(lp.loc, format!("loop `{}` has no operators (tag operators with `loop: {}`)", lp.name, lp.name));
        }
        let mut by_machine: BTreeMap<&str, Vec<&str>> = BTreeMap::new();
        for &m in &members {
            by_machine.entry(ops[m].machine.as_str()).or_default().push(&ops[m].name);
        }
        if by_machine.len() > 1 {
            let parts: Vec<String> = by_machine.iter().map(|(m, os)| format!("{} on `{m}`", os.join(", "))).collect();
            cx.err(
                lp.loc,
                format!(
                    "loop `{}` is split across machines ({}); a loop group must run on one machine",
                    lp.name,
                    parts.join("; ")
                ),
            );
        }
        if let Some((t, tloc)) = &lp.trigger {
            match ops.iter().find(|o| o.name == t.operator) {
                None => cx.err(*tloc, format!("loop `{}`: trigger `{t}` names no operator of the graph", lp.name)),
                Some(o) => {
                    if let Some(k) = reg.kind(&o.kind) {
                        if k.output(&t.port).is_none() {
                            cx.err(
                                *tloc,
                                format!(
                                    "loop `{}`: trigger `{t}`: operator `{}` (kind `{}`) has no output port `{}`",
                                    lp.name, o.name, k.name, t.port
                                ),
                            );
                        }
                    }
                    if o.loop_name.as_deref() == Some(&lp.name) {
                        cx.err(*tloc, format!("loop `{}`: trigger `{t}` is produced inside the loop; trigger a loop from outside (e.g. the simulator's or robot's state stream)", lp.name));
                    }
                }
            }
        }
        loop_defs.push(LoopDef {
            name: lp.name.clone(),
            trigger: lp
                .trigger
                .as_ref()
                .map(|t| t.0.clone())
                .unwrap_or(StreamRef { operator: String::new(), port: String::new() }),
            period_ns: lp.period_ns,
            deadline_ns: lp.deadline_ns,
            rt_priority: lp.rt_priority,
            members,
        });
    }

    // cycles without a delay element (edges into Delayed inputs are delays)
    let n = ops.len();
    let mut adj: Vec<Vec<(usize, Loc)>> = vec![Vec::new(); n];
    for (ci, op) in ops.iter().enumerate() {
        for (e, loc) in op.inputs.iter().zip(&edge_locs[ci]) {
            if e.mode == InputMode::Delayed {
                continue;
            }
            if let Some(pi) = ops.iter().position(|o| o.name == e.from.operator) {
                adj[pi].push((ci, *loc));
            }
        }
    }
    for scc in strongly_connected(&adj) {
        let cyclic = scc.len() > 1 || adj[scc[0]].iter().any(|(c, _)| *c == scc[0]);
        if !cyclic {
            continue;
        }
        let names: Vec<&str> = scc.iter().map(|&i| ops[i].name.as_str()).collect();
        // locate at the first edge inside the cycle
        let loc = scc
            .iter()
            .flat_map(|&p| adj[p].iter().filter(|(c, _)| scc.contains(c)).map(|(_, l)| *l))
            .min()
            .unwrap_or(op_locs[scc[0]]);
        cx.err(loc, format!(
            "cycle without a delay element through operators {}; declare one input of the cycle `.delayed()` (a feedback edge, e.g. the simulator's torque input)",
            names.iter().map(|n| format!("`{n}`")).collect::<Vec<_>>().join(" -> ")
        ));
    }
    // dependency order inside loops
    for lp in &mut loop_defs {
        lp.members = topo_order(&lp.members, &adj);
    }

    if clock == ClockMode::Lockstep && !ops.is_empty() {
        let sources: Vec<&str> =
            ops.iter().filter(|o| reg.kind(&o.kind).is_some_and(|k| k.clock_source)).map(|o| o.name.as_str()).collect();
        let clock_loc = root.get("clock").map(|n| n.loc).unwrap_or(root.loc);
        if sources.is_empty() && cx.diags.is_empty() {
            cx.err(clock_loc, "`clock: lockstep` needs one clock-source operator (e.g. the simulator) and the graph has none; add one or use `clock: realtime`");
        } else if sources.len() > 1 {
            cx.err(
                clock_loc,
                format!("`clock: lockstep` needs exactly one clock-source operator; found {}", sources.join(", ")),
            );
        }
    }

    if !cx.diags.is_empty() {
        let mut diags = cx.diags;
        diags.sort_by_key(|d| d.loc.map(|l| (l.line, l.column)).unwrap_or((u32::MAX, 0)));
        diags.dedup();
        return Err(fail(diags));
    }
    Ok(Graph { file: path.into(), name, clock, lease_ns, machines, loops: loop_defs, operators: ops })
}

/// Tarjan's strongly connected components.
fn strongly_connected(adj: &[Vec<(usize, Loc)>]) -> Vec<Vec<usize>> {
    struct T<'a> {
        adj: &'a [Vec<(usize, Loc)>],
        index: Vec<Option<usize>>,
        low: Vec<usize>,
        on: Vec<bool>,
        stack: Vec<usize>,
        next: usize,
        out: Vec<Vec<usize>>,
    }
    fn visit(t: &mut T, v: usize) {
        t.index[v] = Some(t.next);
        t.low[v] = t.next;
        t.next += 1;
        t.stack.push(v);
        t.on[v] = true;
        for &(w, _) in &t.adj[v] {
            match t.index[w] {
                None => {
                    visit(t, w);
                    t.low[v] = t.low[v].min(t.low[w]);
                }
                Some(iw) if t.on[w] => t.low[v] = t.low[v].min(iw),
                _ => {}
            }
        }
        if Some(t.low[v]) == t.index[v] {
            let mut comp = Vec::new();
            while let Some(w) = t.stack.pop() {
                t.on[w] = false;
                comp.push(w);
                if w == v {
                    break;
                }
            }
            comp.sort();
            t.out.push(comp);
        }
    }
    let n = adj.len();
    let mut t = T {
        adj,
        index: vec![None; n],
        low: vec![0; n],
        on: vec![false; n],
        stack: Vec::new(),
        next: 0,
        out: Vec::new(),
    };
    for v in 0..n {
        if t.index[v].is_none() {
            visit(&mut t, v);
        }
    }
    t.out
}

/// Members sorted so that producers come before consumers (stable: file order among equals).
fn topo_order(members: &[usize], adj: &[Vec<(usize, Loc)>]) -> Vec<usize> {
    let mut order = Vec::new();
    let mut indeg: HashMap<usize, usize> = members.iter().map(|&m| (m, 0)).collect();
    for &p in members {
        for (c, _) in &adj[p] {
            if let Some(d) = indeg.get_mut(c) {
                *d += 1;
            }
        }
    }
    let mut done = vec![false; adj.len()];
    while order.len() < members.len() {
        let Some(&next) = members.iter().find(|m| !done[**m] && indeg[*m] == 0) else {
            // a cycle (already reported): keep file order for the rest
            order.extend(members.iter().filter(|m| !done[**m]));
            break;
        };
        done[next] = true;
        order.push(next);
        for (c, _) in &adj[next] {
            if let Some(d) = indeg.get_mut(c) {
                *d = d.saturating_sub(1);
            }
        }
    }
    order
}
