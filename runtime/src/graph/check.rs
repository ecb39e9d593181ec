//! Step 3 of loading a graph: whole-graph checks. No cycle without a delay element, the
//! dependency order inside each loop, and one clock source for a lockstep graph.

use std::collections::HashMap;

use super::{ClockMode, Ctx, LoopDef, OperatorDef};
use crate::node::Loc;
use crate::operator::InputMode;
use crate::registry::Registry;

/// Reports every cycle of non-delayed edges and orders each loop's members by dependency.
pub(super) fn cycles_and_order(
    cx: &mut Ctx,
    ops: &[OperatorDef],
    op_locs: &[Loc],
    edge_locs: &[Vec<Loc>],
    loop_defs: &mut [LoopDef],
) {
    // cycles without a delay element (edges into Delayed inputs are delays; an edge into a Late
    // input from a member of the same loop is read in the loop's second phase, after its producer)
    let n = ops.len();
    let same_loop = |a: usize, b: usize| loop_defs.iter().any(|l| l.members.contains(&a) && l.members.contains(&b));
    let mut adj: Vec<Vec<(usize, Loc)>> = vec![Vec::new(); n];
    for (ci, op) in ops.iter().enumerate() {
        for (e, loc) in op.inputs.iter().zip(&edge_locs[ci]) {
            let Some(pi) = ops.iter().position(|o| o.name == e.from.operator) else { continue };
            if e.mode == InputMode::Delayed || (e.mode == InputMode::Late && same_loop(ci, pi)) {
                continue;
            }
            adj[pi].push((ci, *loc));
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
            "cycle without a delay element through operators {}; declare one input of the cycle `.delayed()` (a feedback edge, e.g. the simulator's torque input), or, if the cycle closes on a `late` input (e.g. franka_io's torque), put its operators in one loop",
            names.iter().map(|n| format!("`{n}`")).collect::<Vec<_>>().join(" -> ")
        ));
    }
    // dependency order inside loops
    for lp in loop_defs.iter_mut() {
        lp.members = topo_order(&lp.members, &adj);
    }
}

/// A lockstep graph has exactly one clock source; `clock_loc` is where the file sets the clock.
pub(super) fn clock_source(cx: &mut Ctx, clock: ClockMode, ops: &[OperatorDef], reg: &Registry, clock_loc: Loc) {
    if clock == ClockMode::Lockstep && !ops.is_empty() {
        let sources: Vec<&str> =
            ops.iter().filter(|o| reg.kind(&o.kind).is_some_and(|k| k.clock_source)).map(|o| o.name.as_str()).collect();
        if sources.is_empty() && cx.diags.is_empty() {
            cx.err(clock_loc, "`clock: lockstep` needs one clock-source operator (e.g. the simulator) and the graph has none; add one or use `clock: realtime`");
        } else if sources.len() > 1 {
            cx.err(
                clock_loc,
                format!("`clock: lockstep` needs exactly one clock-source operator; found {}", sources.join(", ")),
            );
        }
    }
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
