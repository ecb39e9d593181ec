//! `palmflow graph FILE`: a Mermaid flowchart of operators (grouped by machine, loop groups as
//! nested subgraphs) and streams (edges labelled `port: Type`; feedback edges dotted).

use std::fmt::Write;

use palmflow_api::InputMode;
use palmflow_runtime::Registry;
use palmflow_runtime::graph::Graph;

fn short(ty: &str) -> &str {
    ty.strip_prefix("palmflow/").unwrap_or(ty)
}

/// Mermaid text for `graph`.
pub fn mermaid(graph: &Graph, reg: &Registry) -> String {
    let mut s = String::new();
    let _ = writeln!(s, "flowchart LR");
    let _ = writeln!(s, "  %% graph `{}`, clock {:?}", graph.name, graph.clock);
    for m in &graph.machines {
        let _ = writeln!(s, "  subgraph m_{0}[\"machine {0}\"]", m.name);
        for lp in &graph.loops {
            let members: Vec<&palmflow_runtime::graph::OperatorDef> =
                lp.members.iter().map(|&i| &graph.operators[i]).filter(|o| o.machine == m.name).collect();
            if members.is_empty() {
                continue;
            }
            let _ = writeln!(s, "    subgraph l_{0}[\"loop {0} (trigger {1})\"]", lp.name, lp.trigger);
            for o in members {
                let _ = writeln!(s, "      {0}[\"{0}<br/><i>{1}</i>\"]", o.name, o.kind);
            }
            let _ = writeln!(s, "    end");
        }
        for o in graph.operators.iter().filter(|o| o.machine == m.name && o.loop_name.is_none()) {
            let clock = reg.kind(&o.kind).is_some_and(|k| k.clock_source);
            let _ =
                writeln!(s, "    {0}[\"{0}<br/><i>{1}</i>{2}\"]", o.name, o.kind, if clock { " (clock)" } else { "" });
        }
        let _ = writeln!(s, "  end");
    }
    for o in &graph.operators {
        let Some(k) = reg.kind(&o.kind) else { continue };
        for e in &o.inputs {
            let ty = k.input(&e.port).map(|p| short(p.ty.name)).unwrap_or("?");
            // dotted: a feedback edge (delayed); thick: read in the consumer's second phase (late)
            let arrow = match e.mode {
                InputMode::Delayed => "-.->",
                InputMode::Late => "==>",
                _ => "-->",
            };
            let _ = writeln!(s, "  {} {arrow}|\"{}→{}: {ty}\"| {}", e.from.operator, e.from.port, e.port, o.name);
        }
    }
    s
}
