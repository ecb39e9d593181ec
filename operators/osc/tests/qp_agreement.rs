//! The dense active-set solver against Clarabel (the oracle, sharing no code with it) on random
//! OSC-shaped QPs, many with binding torque limits; plus a closed form without binding limits.
#![allow(clippy::needless_range_loop)]

use nalgebra::{SMatrix, SVector, Vector3};
use palmflow_osc::{
    BoundState, ClarabelAccuracy, ClarabelSolver, DenseSolver, Matrix3x7, Matrix7, NV, OscQp, QpSolution, QpStatus,
    Vector7,
};

/// splitmix64: a tiny seeded generator so the instances are reproducible.
struct Rng(u64);
impl Rng {
    fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^ (z >> 31)
    }
    /// Uniform in [lo, hi).
    fn uniform(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64
    }
    fn mat<const R: usize, const C: usize>(&mut self, scale: f64) -> SMatrix<f64, R, C> {
        SMatrix::from_fn(|_, _| self.uniform(-scale, scale))
    }
    fn vec<const R: usize>(&mut self, scale: f64) -> SVector<f64, R> {
        SVector::from_fn(|_, _| self.uniform(-scale, scale))
    }
}

const FRANKA_LIMITS: [f64; NV] = [87.0, 87.0, 87.0, 87.0, 12.0, 12.0, 12.0];

/// A random QP with the structure of the OSC: SPD mass matrix of arm-like scale, EE position,
/// EE orientation and one joint task, tiny regularization, force objective on or off, and torque
/// limits scaled down at random so that they bind in many instances.
fn random_qp(rng: &mut Rng) -> OscQp {
    loop {
        let qp = random_qp_any(rng);
        // Away from (random) task singularities the solution is well determined, so it can be
        // compared with the oracle's to 1e-6; near-singular instances are tested by objective.
        if task_sigma_min(&qp) > 0.05 {
            return qp;
        }
    }
}

/// Smallest singular value of the stacked, weighted task Jacobian: sqrt(eig_min(H / 2)).
fn task_sigma_min(qp: &OscQp) -> f64 {
    (qp.cost_hessian * 0.5).symmetric_eigenvalues().min().max(0.0).sqrt()
}

fn random_qp_any(rng: &mut Rng) -> OscQp {
    let a: Matrix7 = rng.mat(1.0);
    let mut m = a * a.transpose() * rng.uniform(0.05, 0.5);
    for i in 0..NV {
        m[(i, i)] += rng.uniform(0.01, 0.6);
    }
    let j_pos: Matrix3x7 = rng.mat(0.6);
    let j_rot: Matrix3x7 = rng.mat(1.0);
    let mut j_elbow = SMatrix::<f64, 1, NV>::zeros();
    j_elbow[1] = 1.0;
    let mut qp = OscQp {
        mass_matrix: m,
        bias: Vector7::from_fn(|i, _| rng.uniform(-1.0, 1.0) * if i < 4 { 40.0 } else { 3.0 }),
        j_lambda: j_pos,
        force_enabled: rng.uniform(0.0, 1.0) < 0.7,
        lambda_des: rng.vec(20.0),
        w_lambda: Vector3::from_fn(|_, _| rng.uniform(0.1, 2.0)),
        ..OscQp::default()
    };
    qp.clear_cost();
    let demand = rng.uniform(0.05, 2.0);
    qp.add_task(&j_pos, &rng.vec(1.0), &(rng.vec::<3>(10.0) * demand), &Vector3::repeat(1.0));
    qp.add_task(&j_rot, &rng.vec(1.0), &(rng.vec::<3>(30.0) * demand), &Vector3::repeat(10.0));
    qp.add_task(&j_elbow, &SVector::<f64, 1>::zeros(), &(rng.vec::<1>(20.0) * demand), &SVector::<f64, 1>::repeat(1.0));
    qp.add_acceleration_regularization(1e-7);
    let s = rng.uniform(0.2, 2.0);
    for i in 0..NV {
        let lo = -FRANKA_LIMITS[i] * s * rng.uniform(0.5, 1.0);
        let hi = FRANKA_LIMITS[i] * s * rng.uniform(0.5, 1.0);
        qp.u_min[i] = lo;
        qp.u_max[i] = hi;
    }
    qp
}

fn rel_err<const R: usize>(a: &SVector<f64, R>, b: &SVector<f64, R>) -> f64 {
    (a - b).amax() / b.amax().max(1.0)
}

#[test]
fn dense_equals_clarabel_on_1000_random_qps() {
    let mut rng = Rng(0x05c0_ffee);
    let mut dense = DenseSolver::new(50);
    let mut oracle = ClarabelSolver::new(ClarabelAccuracy::Oracle);
    let (mut binding, mut multi_binding, mut max_err, mut max_iters) = (0, 0, 0.0f64, 0);
    let (mut degenerate, mut reduced, mut none_binding) = (0, 0, 0);
    for k in 0..1000 {
        let qp = random_qp(&mut rng);
        if k % 3 == 0 {
            dense.reset_warm_start(); // exercise both cold and warm (from an unrelated QP) starts
        }
        let mut d = QpSolution::default();
        let mut c = QpSolution::default();
        dense.solve(&qp, &mut d);
        oracle.solve(&qp, &mut c);
        // At the oracle's tight tolerance Clarabel sometimes stops just short (reduced accuracy);
        // the agreement below is asserted either way.
        assert!(c.status.is_usable(), "instance {k}: clarabel {:?}", c.status);
        reduced += (c.status == QpStatus::ReducedAccuracy) as usize;
        assert_eq!(d.status, QpStatus::Solved, "instance {k}: dense {:?}", d.status);
        let err = rel_err(&d.u, &c.u).max(rel_err(&d.qdd, &c.qdd)).max(rel_err(&d.lambda, &c.lambda));
        assert!(
            err <= 1e-6,
            "instance {k}: dense and clarabel differ by {err:e}\n dense u {} active {:?}\n clar. u {} active {:?}",
            d.u.transpose(),
            d.active,
            c.u.transpose(),
            c.active
        );
        // The dense method is exact: its objective is not worse than the interior point's.
        assert!(d.objective <= c.objective + 1e-9 * c.objective.abs().max(1.0), "instance {k}");
        assert!(qp.dynamics_residual(&d) <= 1e-9 * qp.bias.amax().max(1.0), "instance {k}");
        for i in 0..NV {
            assert!(d.u[i] >= qp.u_min[i] && d.u[i] <= qp.u_max[i], "instance {k}: bound {i}");
        }
        // Active sets agree, except for weakly active bounds (zero multiplier, where the interior
        // point stops just inside): there the oracle's torque is at the bound to its accuracy.
        for i in 0..NV {
            if d.active[i] != c.active[i] {
                let bound = if d.active[i] == BoundState::Upper { qp.u_max[i] } else { qp.u_min[i] };
                let gap =
                    if d.active[i] == BoundState::Free { (c.u[i] - d.u[i]).abs() } else { (c.u[i] - bound).abs() };
                assert!(
                    gap <= 1e-6 * bound.abs().max(1.0),
                    "instance {k}: active sets differ at {i}: {:?} vs {:?}",
                    d.active,
                    c.active
                );
                degenerate += 1;
            }
        }
        if !qp.force_enabled {
            assert_eq!(d.lambda, Vector3::zeros());
        }
        let n_active = d.active_count();
        binding += (n_active > 0) as usize;
        none_binding += (n_active == 0) as usize;
        multi_binding += (n_active >= 3) as usize;
        max_err = max_err.max(err);
        max_iters = max_iters.max(d.iterations);
    }
    eprintln!(
        "binding {binding}/1000, >=3 bounds {multi_binding}, weakly active {degenerate}, oracle reduced accuracy {reduced}, max rel err {max_err:e}, max iters {max_iters}"
    );
    assert!(none_binding >= 100, "only {none_binding} instances without binding limits");
    assert!(binding >= 300, "only {binding} instances have a binding torque limit");
    assert!(multi_binding >= 50, "only {multi_binding} instances have >= 3 binding limits");
}

#[test]
fn without_binding_limits_the_solution_is_the_closed_form() {
    // No binding bounds: lambda = lambda_des, qdd = -H^{-1} f, u = M qdd + h + J^T lambda_des.
    let mut rng = Rng(42);
    let mut dense = DenseSolver::new(50);
    for _ in 0..50 {
        let mut qp = random_qp(&mut rng);
        qp.force_enabled = true;
        qp.u_min = Vector7::repeat(-1e6);
        qp.u_max = Vector7::repeat(1e6);
        let mut d = QpSolution::default();
        dense.solve(&qp, &mut d);
        assert_eq!(d.status, QpStatus::Solved);
        let qdd = -qp.cost_hessian.lu().solve(&qp.cost_gradient).unwrap();
        let u = qp.mass_matrix * qdd + qp.bias + qp.j_lambda.transpose() * qp.lambda_des;
        assert!(rel_err(&d.qdd, &qdd) < 1e-8, "{} vs {}", d.qdd, qdd);
        assert!(rel_err(&d.u, &u) < 1e-8);
        assert!(rel_err(&d.lambda, &qp.lambda_des) < 1e-8);
        assert_eq!(d.active, [BoundState::Free; NV]);
        assert_eq!(d.iterations, 1, "warm start from a free set needs one subproblem");
    }
}

#[test]
fn singular_mass_matrix_is_a_numerical_error() {
    let mut rng = Rng(7);
    let mut qp = random_qp(&mut rng);
    qp.mass_matrix[(3, 3)] = f64::NAN;
    let mut d = QpSolution::default();
    DenseSolver::new(50).solve(&qp, &mut d);
    assert_eq!(d.status, QpStatus::NumericalError);
    qp.mass_matrix = Matrix7::zeros();
    DenseSolver::new(50).solve(&qp, &mut d);
    assert_eq!(d.status, QpStatus::NumericalError);
}

#[test]
fn near_singular_tasks_reach_the_oracle_objective() {
    // Near a task singularity the minimizer is poorly determined along the singular direction
    // (only the 1e-7 regularization fixes it), so compare optimal values and feasibility.
    let mut rng = Rng(0x51a6);
    let mut dense = DenseSolver::new(50);
    let mut oracle = ClarabelSolver::new(ClarabelAccuracy::Oracle);
    let mut tested = 0;
    while tested < 30 {
        let mut qp = random_qp_any(&mut rng);
        // Make the position task nearly dependent on the orientation task.
        let mut j_pos: Matrix3x7 = rng.mat(0.6);
        let j_rot: Matrix3x7 = rng.mat(1.0);
        j_pos.set_row(2, &(j_rot.row(0) * 0.5 + j_rot.row(1) * 0.2 + rng.mat::<1, NV>(1e-5)));
        qp.clear_cost();
        qp.add_task(&j_pos, &rng.vec(1.0), &rng.vec::<3>(10.0), &Vector3::repeat(1.0));
        qp.add_task(&j_rot, &rng.vec(1.0), &rng.vec::<3>(30.0), &Vector3::repeat(10.0));
        let mut j_elbow = SMatrix::<f64, 1, NV>::zeros();
        j_elbow[1] = 1.0;
        qp.add_task(&j_elbow, &SVector::zeros(), &rng.vec::<1>(20.0), &SVector::repeat(1.0));
        qp.add_acceleration_regularization(1e-7);
        qp.j_lambda = j_pos;
        assert!(task_sigma_min(&qp) < 1e-3);
        let (mut d, mut c) = (QpSolution::default(), QpSolution::default());
        dense.solve(&qp, &mut d);
        oracle.solve(&qp, &mut c);
        if !c.status.is_usable() {
            continue;
        }
        tested += 1;
        assert_eq!(d.status, QpStatus::Solved);
        let scale = c.objective.abs().max(1.0);
        assert!(d.objective <= c.objective + 1e-7 * scale, "{} vs {}", d.objective, c.objective);
        assert!((d.objective - c.objective).abs() <= 1e-5 * scale, "{} vs {}", d.objective, c.objective);
        assert!(qp.dynamics_residual(&d) <= 1e-8 * qp.bias.amax().max(1.0));
        for i in 0..NV {
            assert!(d.u[i] >= qp.u_min[i] && d.u[i] <= qp.u_max[i]);
        }
    }
}
