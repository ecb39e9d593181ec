//! Test oracles that share no code with the crate: Lemke's LCP method, brute-force mode
//! enumeration with clarabel, dense KKT solves, a seeded RNG.
#![allow(dead_code)]

use clarabel::algebra::CscMatrix;
use clarabel::solver::{DefaultSettings, DefaultSolver, IPSolver, SolverStatus, SupportedConeT};
use nalgebra::{DMatrix, DVector};

/// xorshift64* RNG (seeded, reproducible).
pub struct Rng(pub u64);
impl Rng {
    pub fn next_u64(&mut self) -> u64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        self.0.wrapping_mul(0x2545F4914F6CDD1D)
    }
    /// Uniform in [lo, hi).
    pub fn uniform(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * ((self.next_u64() >> 11) as f64 / (1u64 << 53) as f64)
    }
}

/// Lemke's complementary pivoting for `w = M z + q, 0 <= z _|_ w >= 0`, lexicographic ratio test.
/// Returns `None` on ray termination.
pub fn lemke(m: &DMatrix<f64>, q: &DVector<f64>) -> Option<DVector<f64>> {
    let n = q.len();
    if q.iter().all(|&v| v >= 0.0) {
        return Some(DVector::zeros(n));
    }
    let cols = 2 * n + 2;
    let rhs = 2 * n + 1;
    let z0 = 2 * n;
    // Tableau: I w - M z - e z0 = q.
    let mut t = DMatrix::<f64>::zeros(n, cols);
    for i in 0..n {
        t[(i, i)] = 1.0;
        for j in 0..n {
            t[(i, n + j)] = -m[(i, j)];
        }
        t[(i, z0)] = -1.0;
        t[(i, rhs)] = q[i];
    }
    let mut basis: Vec<usize> = (0..n).collect();
    let pivot = |t: &mut DMatrix<f64>, basis: &mut Vec<usize>, r: usize, c: usize| {
        let p = t[(r, c)];
        for k in 0..cols {
            t[(r, k)] /= p;
        }
        for i in 0..n {
            if i != r {
                let f = t[(i, c)];
                if f != 0.0 {
                    for k in 0..cols {
                        t[(i, k)] -= f * t[(r, k)];
                    }
                }
            }
        }
        basis[r] = c;
    };
    let mut r0 = 0;
    for i in 1..n {
        if q[i] < q[r0] {
            r0 = i;
        }
    }
    let mut leaving = basis[r0];
    pivot(&mut t, &mut basis, r0, z0);
    let mut entering = if leaving < n { leaving + n } else { leaving - n };
    for _ in 0..(50 * n + 100) {
        let c = entering;
        // Lexicographic minimum ratio over rows with positive pivot entries.
        let col_max = (0..n).map(|i| t[(i, c)].abs()).fold(0.0, f64::max);
        let piv_tol = 1e-9 * col_max.max(1.0);
        let mut best: Option<usize> = None;
        for i in 0..n {
            if t[(i, c)] > piv_tol {
                best = match best {
                    None => Some(i),
                    Some(b) => {
                        let ri = t[(i, rhs)] / t[(i, c)];
                        let rb = t[(b, rhs)] / t[(b, c)];
                        let tie = 1e-10 * (1.0 + ri.abs().max(rb.abs()));
                        if ri < rb - tie {
                            Some(i)
                        } else if ri > rb + tie {
                            Some(b)
                        } else if basis[i] == z0 {
                            Some(i)
                        } else if basis[b] == z0 {
                            Some(b)
                        } else {
                            let mut pick = b;
                            for k in 0..n {
                                let li = t[(i, k)] / t[(i, c)];
                                let lb = t[(b, k)] / t[(b, c)];
                                if li < lb - 1e-10 {
                                    pick = i;
                                    break;
                                } else if li > lb + 1e-10 {
                                    break;
                                }
                            }
                            Some(pick)
                        }
                    }
                };
            }
        }
        let r = best?;
        leaving = basis[r];
        pivot(&mut t, &mut basis, r, c);
        if leaving == z0 {
            let mut z = DVector::zeros(n);
            for i in 0..n {
                if basis[i] >= n && basis[i] < 2 * n {
                    z[basis[i] - n] = t[(i, rhs)];
                }
            }
            return Some(z);
        }
        entering = if leaving < n { leaving + n } else { leaving - n };
    }
    None
}

/// Dense matrix -> clarabel CSC (upper triangle only if `upper`).
pub fn csc(a: &DMatrix<f64>, upper: bool) -> CscMatrix<f64> {
    let (m, n) = a.shape();
    let mut colptr = vec![0usize];
    let mut rowval = vec![];
    let mut nzval = vec![];
    for j in 0..n {
        for i in 0..m {
            if upper && i > j {
                continue;
            }
            if a[(i, j)] != 0.0 {
                rowval.push(i);
                nzval.push(a[(i, j)]);
            }
        }
        colptr.push(rowval.len());
    }
    CscMatrix::new(m, n, colptr, rowval, nzval)
}

/// min 1/2 y'Py + q'y  s.t. Aeq y = beq, Ain y <= bin, by clarabel (tight tolerances).
/// Returns (y, objective) or None if not solved.
pub fn clarabel_qp(
    p: &DMatrix<f64>,
    q: &DVector<f64>,
    aeq: &DMatrix<f64>,
    beq: &DVector<f64>,
    ain: &DMatrix<f64>,
    bin: &DVector<f64>,
) -> Option<(DVector<f64>, f64)> {
    let n = q.len();
    let (me, mi) = (aeq.nrows(), ain.nrows());
    let mut a = DMatrix::zeros(me + mi, n);
    let mut b = vec![0.0; me + mi];
    for i in 0..me {
        a.row_mut(i).copy_from(&aeq.row(i));
        b[i] = beq[i];
    }
    for i in 0..mi {
        a.row_mut(me + i).copy_from(&ain.row(i));
        b[me + i] = bin[i];
    }
    let mut cones = vec![];
    if me > 0 {
        cones.push(SupportedConeT::ZeroConeT(me));
    }
    if mi > 0 {
        cones.push(SupportedConeT::NonnegativeConeT(mi));
    }
    let settings = clarabel::solver::DefaultSettingsBuilder::default()
        .verbose(false)
        .tol_gap_abs(1e-10)
        .tol_gap_rel(1e-10)
        .tol_feas(1e-10)
        .build()
        .unwrap();
    let _ = DefaultSettings::<f64>::default();
    let qv: Vec<f64> = q.iter().copied().collect();
    let mut solver = DefaultSolver::new(&csc(p, true), &qv, &csc(&a, false), &b, &cones, settings).ok()?;
    solver.solve();
    match solver.solution.status {
        SolverStatus::Solved | SolverStatus::AlmostSolved => {
            let y = DVector::from_column_slice(&solver.solution.x);
            let obj = 0.5 * y.dot(&(p * &y)) + q.dot(&y);
            Some((y, obj))
        }
        _ => None,
    }
}
