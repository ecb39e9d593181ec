//! The MIQP projection is exact on the tray problem (N = 5, 7 contacts = 28 pairs, 2 ADMM
//! iterations): every knot of one C3 call per bench state, checked against oracles that share no
//! code with it:
//! - brute force (all `2^m` modes, one clarabel QP each) on tray knots reduced to the `m = 8..10`
//!   most ambiguous pairs (the other pairs' lambdas become plain variables; all 50 variables,
//!   the real E, F, H, c rows, weights and targets);
//! - at full size (m = 28), a clarabel best-first branch and bound searching for any point better
//!   than the MIQP's (none found = optimal), after an independent feasibility check;
//! - on all 160 knots, the previous branch and bound (cold generic dual active-set node QPs).
#![allow(clippy::needless_range_loop)]

mod common;
mod support;

use palmflow_c3::projection::{MiqpProjection, MiqpStatus};
use support::clarabel_bb::{Instance, clarabel_branch_and_bound};
use support::old_miqp::DasMiqp;
use support::{TrayKnots, tray_knots};

fn instance(tk: &TrayKnots, i: usize) -> Instance {
    let kn = &tk.knots[i];
    let o = &tk.opts.miqp;
    Instance::from_lcs(&tk.lcs[kn.lcs], &tk.weights, &kn.target, o.big_m, o.box_bound)
}

/// Solves `inst` with the MIQP projection (cold, and seeded with `seed_mode` if given).
fn solve(inst: &Instance, seed_mode: Option<&[u8]>, max_nodes: usize) -> (MiqpStatus, f64, Vec<f64>, Vec<u8>, usize) {
    let mut mq = MiqpProjection::new(inst.n, inst.m, inst.p, inst.big_m, inst.box_bound, max_nodes);
    mq.set_lcs(&inst.lcs());
    mq.set_weights(&inst.w);
    let mut out = vec![0.0; inst.nz()];
    let mut mode = vec![0u8; inst.m];
    if let Some(s) = seed_mode {
        mode.copy_from_slice(s);
    }
    let (st, obj) = mq.project(&inst.t, &mut out, &mut mode, seed_mode.is_some());
    (st, obj, out, mode, mq.nodes)
}

/// The `count` pairs most violated by the target (`min(t_lambda, eta(t))`, largest first).
fn ambiguous_pairs(inst: &Instance, count: usize) -> Vec<usize> {
    let eta = inst.eta(&inst.t);
    let mut idx: Vec<usize> = (0..inst.m).collect();
    let key = |j: usize| inst.t[inst.n + j].min(eta[j]);
    idx.sort_by(|a, b| key(*b).partial_cmp(&key(*a)).unwrap());
    idx.truncate(count);
    idx.sort();
    idx
}

fn close(a: f64, b: f64, rel: f64) -> bool {
    (a - b).abs() <= rel * (1.0 + a.abs().max(b.abs()))
}

#[test]
fn miqp_equals_brute_force_on_reduced_tray_knots() {
    let tk = tray_knots();
    let mut branched = 0;
    // 10 knots across the task and both ADMM iterations; two of them with 10 pairs.
    for (i, count) in (0..tk.knots.len()).step_by(16).map(|i| (i, if i % 64 == 0 { 10 } else { 8 })) {
        let full = instance(&tk, i);
        let inst = full.reduced(&ambiguous_pairs(&full, count));
        let (j_bf, y_bf) = inst.brute_force();
        assert!(j_bf.is_finite());
        let (st, j, out, _, nodes) = solve(&inst, None, 100_000);
        assert_eq!(st, MiqpStatus::Optimal, "knot {i}");
        assert!(close(j, j_bf, 1e-7), "knot {i} (m = {count}): MIQP {j} vs brute force {j_bf}");
        assert!(inst.violation(&out) < 1e-7, "knot {i}: MIQP point violates by {}", inst.violation(&out));
        assert!(close(inst.objective(&out), j, 1e-9), "knot {i}: reported objective is not the point's");
        let d = out.iter().zip(y_bf.iter()).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max);
        assert!(d < 1e-3, "knot {i}: argmin differs from brute force by {d}");
        branched += usize::from(nodes > 1);
    }
    assert!(branched >= 5, "the reduced knots should need branching ({branched} did)");
}

#[test]
fn miqp_is_optimal_on_full_tray_knots_by_clarabel_branch_and_bound() {
    let tk = tray_knots();
    assert_eq!(tk.m, 28);
    for i in (3..tk.knots.len()).step_by(16) {
        let inst = instance(&tk, i);
        let (st, j, out, _, _) = solve(&inst, None, 100_000);
        assert_eq!(st, MiqpStatus::Optimal, "knot {i}");
        assert!(inst.violation(&out) < 1e-7, "knot {i}: MIQP point violates by {}", inst.violation(&out));
        assert!(close(inst.objective(&out), j, 1e-9), "knot {i}: reported objective is not the point's");
        // Search for a complementarity-feasible point better than the MIQP's.
        let bb = clarabel_branch_and_bound(&inst, j, 1e-7, 20_000);
        assert!(bb.complete, "knot {i}: the clarabel search did not finish ({} nodes)", bb.nodes);
        assert!(bb.objective >= j - 1e-7 * (1.0 + j.abs()), "knot {i}: clarabel B&B found {} < MIQP {j}", bb.objective);
    }
}

#[test]
fn miqp_equals_plain_clarabel_branch_and_bound_on_easy_full_knots() {
    // Without a cutoff, on knots where the plain search is small: the same optimum.
    let tk = tray_knots();
    let mut compared = 0;
    for i in (0..tk.knots.len()).step_by(5) {
        let inst = instance(&tk, i);
        let bb = clarabel_branch_and_bound(&inst, f64::INFINITY, 1e-9, 300);
        if !bb.complete {
            continue;
        }
        compared += 1;
        let (st, j, _, _, _) = solve(&inst, None, 100_000);
        assert_eq!(st, MiqpStatus::Optimal);
        assert!(close(j, bb.objective, 1e-6), "knot {i}: MIQP {j} vs clarabel B&B {}", bb.objective);
    }
    assert!(compared >= 10, "only {compared} knots compared");
}

#[test]
fn miqp_equals_the_previous_branch_and_bound_on_all_tray_knots() {
    let tk = tray_knots();
    let (n, m, p) = (tk.n, tk.m, tk.p);
    let o = &tk.opts.miqp;
    let mut new = MiqpProjection::new(n, m, p, o.big_m, o.box_bound, o.max_nodes);
    let mut old = DasMiqp::new(n, m, p, o.big_m, o.box_bound, 100_000);
    new.set_weights(&tk.weights);
    old.set_weights(&tk.weights);
    let (mut a, mut b) = (vec![0.0; n + m + p], vec![0.0; n + m + p]);
    let (mut nodes_new, mut nodes_old) = (0, 0);
    for (i, kn) in tk.knots.iter().enumerate() {
        new.set_lcs(&tk.lcs[kn.lcs]);
        old.set_lcs(&tk.lcs[kn.lcs]);
        let (mut ma, mut mb) = (vec![0u8; m], vec![0u8; m]);
        let (sa, ja) = new.project(&kn.target, &mut a, &mut ma, false);
        let (sb, jb) = old.project(&kn.target, &mut b, &mut mb, false);
        assert_eq!((sa, sb), (MiqpStatus::Optimal, MiqpStatus::Optimal), "knot {i}");
        assert!(close(ja, jb, 1e-8), "knot {i}: new {ja} vs previous {jb}");
        nodes_new += new.nodes;
        nodes_old += old.nodes;
    }
    assert!(nodes_new < nodes_old / 10, "nodes: new {nodes_new}, previous {nodes_old}");
}

#[test]
fn any_seed_mode_gives_the_same_optimum() {
    let tk = tray_knots();
    let mut rng = common::Rng(5);
    for i in (0..tk.knots.len()).step_by(7) {
        let inst = instance(&tk, i);
        let (_, j, _, mode, _) = solve(&inst, None, 100_000);
        let random: Vec<u8> = (0..inst.m).map(|_| (rng.next_u64() & 1) as u8).collect();
        let neighbour = {
            let nb = instance(&tk, (i + 1) % tk.knots.len());
            solve(&nb, None, 100_000).3
        };
        for seed in [&mode, &random, &neighbour] {
            let (st, js, out, _, _) = solve(&inst, Some(seed), 100_000);
            assert_eq!(st, MiqpStatus::Optimal, "knot {i}");
            assert!(close(js, j, 1e-9), "knot {i}: seeded {js} vs cold {j}");
            assert!(inst.violation(&out) < 1e-7);
        }
    }
}

#[test]
fn node_limit_returns_a_feasible_point_with_its_status() {
    let tk = tray_knots();
    // A knot that needs branching.
    let (i, inst) = (0..tk.knots.len())
        .map(|i| (i, instance(&tk, i)))
        .find(|(_, inst)| solve(inst, None, 100_000).4 > 3)
        .expect("a knot that branches");
    let (_, j, _, mode, _) = solve(&inst, None, 100_000);
    // One node (the root, not complementary): the seed's mode is solved as a last resort.
    let (st, js, out, _, _) = solve(&inst, Some(&mode), 1);
    assert_eq!(st, MiqpStatus::NodeLimit, "knot {i}");
    assert!(close(js, j, 1e-9) && inst.violation(&out) < 1e-7);
    // Without a seed: the root rounded pair by pair; feasible, not better than the optimum.
    let (st, jr, out, _, _) = solve(&inst, None, 1);
    assert_eq!(st, MiqpStatus::NodeLimit, "knot {i}");
    assert!(jr >= j - 1e-9 * (1.0 + j) && inst.violation(&out) < 1e-7, "knot {i}: {jr} vs optimum {j}");
}

#[test]
fn plans_equal_the_previous_branch_and_bound_on_the_bench_states() {
    // One C3 call per bench state with each projection: the plan's forces and inputs (the last
    // projection's lambda and u) agree.
    let (ctl, calls) = support::call_inputs();
    let opts = ctl.solver().options().clone();
    let (n, m, p) = (19, ctl.lcs().m(), 3);
    let w = support::projection_weights(&opts);
    let o = &opts.miqp;
    let mut replay = support::Replay::new(&opts, n, m, p);
    let mut new = MiqpProjection::new(n, m, p, o.big_m, o.box_bound, o.max_nodes);
    let mut old = DasMiqp::new(n, m, p, o.big_m, o.box_bound, 100_000);
    new.set_weights(&w);
    old.set_weights(&w);
    let mut mode = vec![0u8; m];
    let mut worst: f64 = 0.0;
    for (c, inp) in calls.iter().enumerate() {
        new.set_lcs(&inp.lcs);
        old.set_lcs(&inp.lcs);
        let (la, ua) = replay.call(inp, |_, _, t, d| {
            assert_eq!(new.project(t, d, &mut mode, false).0, MiqpStatus::Optimal);
        });
        let (lb, ub) = replay.call(inp, |_, _, t, d| {
            assert_eq!(old.project(t, d, &mut mode, false).0, MiqpStatus::Optimal);
        });
        let d = (&la - &lb).amax().max((&ua - &ub).amax());
        assert!(d < 1e-5 * (1.0 + la.amax()), "state {c}: plans differ by {d}");
        worst = worst.max(d);
    }
    eprintln!("largest plan difference (lambda, u; LCS units): {worst:.2e}");
}

#[test]
fn miqp_equals_brute_force_when_the_box_and_big_m_bind() {
    // Reduced tray knots with a tight box and big-M, so that those rows are active.
    let tk = tray_knots();
    let (mut box_active, mut m_active, mut compared) = (0, 0, 0);
    for i in (5..tk.knots.len()).step_by(20) {
        let full = instance(&tk, i);
        let mut inst = full.reduced(&ambiguous_pairs(&full, 7));
        let lam_max = (0..inst.m).map(|j| inst.t[inst.n + j].abs()).fold(0.0, f64::max);
        inst.big_m = 0.5 * lam_max.max(0.1);
        inst.box_bound = 0.9 * inst.t.iter().map(|v| v.abs()).fold(0.0, f64::max);
        let (j_bf, _) = inst.brute_force();
        let (st, j, out, _, _) = solve(&inst, None, 100_000);
        if !j_bf.is_finite() {
            assert_eq!(st, MiqpStatus::Infeasible, "knot {i}: brute force finds no point");
            continue;
        }
        compared += 1;
        assert_eq!(st, MiqpStatus::Optimal, "knot {i}");
        assert!(close(j, j_bf, 1e-7), "knot {i}: MIQP {j} vs brute force {j_bf}");
        assert!(inst.violation(&out) < 1e-7, "knot {i}: violation {}", inst.violation(&out));
        let eta = inst.eta(&out);
        box_active += usize::from(out.iter().any(|v| v.abs() > inst.box_bound - 1e-7));
        m_active += usize::from((0..inst.m).any(|j| out[inst.n + j].max(eta[j]) > inst.big_m - 1e-7));
    }
    assert!(compared >= 5, "{compared} knots compared");
    assert!(box_active >= 2 && m_active >= 2, "box active in {box_active}, big-M in {m_active}");
}
