//! Step 2 of loading a graph: resolution. Operator kinds are looked up in the registry, their
//! parameters parsed, machines and loops found, and every input wired to a producer's output
//! of the same message type; loops get their members and triggers.

use std::collections::BTreeMap;

use super::parse::{RawGraph, RawLoopDef, RawOp};
use super::{Ctx, Diagnostic, InputEdge, LoopDef, OperatorDef, StreamRef, parse_stream};
use crate::node::Loc;
use crate::operator::InputMode;
use crate::registry::{KindSpec, Registry};

/// The operators, resolved, with where each was defined and where each of its inputs was wired.
pub(super) struct Resolved {
    pub(super) ops: Vec<OperatorDef>,
    pub(super) op_locs: Vec<Loc>,
    pub(super) edge_locs: Vec<Vec<Loc>>,
}

/// Resolves the operators of `raw` against `reg`.
pub(super) fn operators(cx: &mut Ctx, raw: &RawGraph, reg: &Registry) -> Resolved {
    let (machines, implicit_machine, loops, raw_ops) = (&raw.machines, raw.implicit_machine, &raw.loops, &raw.ops);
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
    for lp in loops {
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
    for op in raw_ops {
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
            (inputs, locs) = wire_inputs(cx, op, spec, raw_ops, reg);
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

    Resolved { ops, op_locs, edge_locs }
}

/// The loops of the graph with their members (in file order), triggers and timing.
pub(super) fn loops(cx: &mut Ctx, loops: &[RawLoopDef], ops: &[OperatorDef], reg: &Registry) -> Vec<LoopDef> {
    // loops: trigger, membership, machine
    let mut loop_defs = Vec::new();
    for lp in loops {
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
        let mut trigger = lp.trigger.as_ref().map(|t| t.0.clone());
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
                        // A member's output (the robot boundary's joint state): the loop runs on
                        // every sample of that member's one input from outside the loop.
                        let outside: Vec<&StreamRef> = o
                            .inputs
                            .iter()
                            .filter(|e| !matches!(e.mode, InputMode::Delayed | InputMode::Late))
                            .filter(|e| !members.iter().any(|&m| ops[m].name == e.from.operator))
                            .map(|e| &e.from)
                            .collect();
                        match outside[..] {
                            [upstream] => trigger = Some(upstream.clone()),
                            _ => cx.err(*tloc, format!(
                                "loop `{}`: trigger `{t}` is produced inside the loop by `{}`, which has {} inputs from outside it ({}); a loop triggered by a member's output runs on that member's one input from outside the loop (e.g. franka_io's `robot_state`): wire exactly one, or trigger the loop from outside",
                                lp.name,
                                o.name,
                                outside.len(),
                                outside.iter().map(|s| s.to_string()).collect::<Vec<_>>().join(", ")
                            )),
                        }
                    }
                }
            }
        }
        loop_defs.push(LoopDef {
            name: lp.name.clone(),
            trigger: trigger.unwrap_or(StreamRef { operator: String::new(), port: String::new() }),
            period_ns: lp.period_ns,
            deadline_ns: lp.deadline_ns,
            rt_priority: lp.rt_priority,
            members,
        });
    }

    loop_defs
}

/// The input edges of `op` (kind `spec`) and where each was wired: every input names a port of
/// the kind, one stream `operator/port` of an operator of the graph, whose output has the
/// input's message type.
fn wire_inputs(
    cx: &mut Ctx,
    op: &RawOp,
    spec: &KindSpec,
    raw_ops: &[RawOp],
    reg: &Registry,
) -> (Vec<InputEdge>, Vec<Loc>) {
    let mut inputs = Vec::new();
    let mut locs = Vec::new();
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
            let first = inputs.iter().position(|e: &InputEdge| &e.port == port).map(|i| locs[i]).unwrap_or_default();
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
                format!("operator `{}`: input `{port}` must name a stream `operator/port`, found `{src}`", op.name),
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
    (inputs, locs)
}
