//! Step 1 of loading a graph: the file's syntax. Every key, name and value is read and checked
//! on its own (unknown keys, duplicates, names, durations, the shape of `inputs`), and the
//! command line's `--place` / `--set` overrides are applied; nothing is looked up yet.

use std::path::Path;

use super::{
    ClockMode, Ctx, Diagnostic, Dur, Machine, Overrides, RawLoop, RawMachine, StreamRef, parse_stream, valid_id,
};
use crate::node::{LNode, Loc, Node, from_node, parse_yaml};

/// The file as written (plus overrides), before resolution.
pub(super) struct RawGraph {
    pub(super) name: String,
    pub(super) clock: ClockMode,
    pub(super) lease_ns: Option<u64>,
    pub(super) machines: Vec<Machine>,
    /// The graph defines no `machines:` (everything runs on `local`).
    pub(super) implicit_machine: bool,
    pub(super) loops: Vec<RawLoopDef>,
    pub(super) ops: Vec<RawOp>,
}

pub(super) struct RawLoopDef {
    pub(super) name: String,
    pub(super) loc: Loc,
    pub(super) trigger: Option<(StreamRef, Loc)>,
    pub(super) period_ns: Option<u64>,
    pub(super) deadline_ns: Option<u64>,
    pub(super) rt_priority: Option<u8>,
}

pub(super) struct RawOp {
    pub(super) name: String,
    pub(super) loc: Loc,
    pub(super) kind: Option<(String, Loc)>,
    pub(super) machine: Option<(String, Loc)>,
    pub(super) loop_name: Option<(String, Loc)>,
    pub(super) params: Option<LNode>,
    pub(super) inputs: Vec<(String, Loc, Vec<(String, Loc)>)>,
    pub(super) inputs_loc: Loc,
}

/// Reads the mapping `root` of graph file `path` and applies the overrides `ov`.
pub(super) fn parse(cx: &mut Ctx, root: &LNode, path: &Path, ov: &Overrides) -> RawGraph {
    cx.check_dups(root, "key");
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

    let mut machines = machines(cx, root, &dir);
    let implicit_machine = machines.is_empty();
    if implicit_machine {
        machines.push(Machine { name: "local".into(), zenoh: None });
    }
    let loops = loops(cx, root);
    let mut raw_ops = operators(cx, root);
    overrides(cx, &mut raw_ops, ov);
    RawGraph { name, clock, lease_ns, machines, implicit_machine, loops, ops: raw_ops }
}

/// `machines:`, each with its Zenoh configuration file (relative to the graph's folder `dir`).
fn machines(cx: &mut Ctx, root: &LNode, dir: &Path) -> Vec<Machine> {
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

    machines
}

/// `loops:`, each with its trigger stream, period, deadline and real-time priority.
fn loops(cx: &mut Ctx, root: &LNode) -> Vec<RawLoopDef> {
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

    loops
}

/// `operators:`, each with its kind, machine, loop, parameters and inputs (as written).
fn operators(cx: &mut Ctx, root: &LNode) -> Vec<RawOp> {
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

    raw_ops
}

/// The command line's `--place OP=MACHINE` and `--set OP.FIELD=VALUE`.
fn overrides(cx: &mut Ctx, raw_ops: &mut [RawOp], ov: &Overrides) {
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
