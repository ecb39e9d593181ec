//! Small in-place dense kernels (no allocation): Cholesky factorisation and solves.

use nalgebra::{DMatrix, DVectorViewMut};

/// In-place lower Cholesky `A = L L'` (the strict upper triangle is left untouched).
/// Returns `false` if `A` is not (numerically) positive definite.
pub fn cholesky_in_place(a: &mut DMatrix<f64>) -> bool {
    let n = a.nrows();
    for j in 0..n {
        let mut d = a[(j, j)];
        for k in 0..j {
            d -= a[(j, k)] * a[(j, k)];
        }
        if d <= 0.0 || !d.is_finite() {
            return false;
        }
        let d = d.sqrt();
        a[(j, j)] = d;
        for i in (j + 1)..n {
            let mut s = a[(i, j)];
            for k in 0..j {
                s -= a[(i, k)] * a[(j, k)];
            }
            a[(i, j)] = s / d;
        }
    }
    true
}

/// Solves `L L' x = b` in place for a vector.
pub fn cholesky_solve_vec(l: &DMatrix<f64>, mut b: DVectorViewMut<f64>) {
    let n = l.nrows();
    for i in 0..n {
        let mut s = b[i];
        for k in 0..i {
            s -= l[(i, k)] * b[k];
        }
        b[i] = s / l[(i, i)];
    }
    for i in (0..n).rev() {
        let mut s = b[i];
        for k in (i + 1)..n {
            s -= l[(k, i)] * b[k];
        }
        b[i] = s / l[(i, i)];
    }
}

/// Solves `L L' X = B` in place, column by column.
pub fn cholesky_solve_mat(l: &DMatrix<f64>, b: &mut DMatrix<f64>) {
    for j in 0..b.ncols() {
        let col = b.column_mut(j);
        cholesky_solve_vec(l, col);
    }
}

/// `a <- (a + a') / 2`.
pub fn symmetrize(a: &mut DMatrix<f64>) {
    let n = a.nrows();
    for i in 0..n {
        for j in (i + 1)..n {
            let v = 0.5 * (a[(i, j)] + a[(j, i)]);
            a[(i, j)] = v;
            a[(j, i)] = v;
        }
    }
}

/// `C <- alpha A B + beta C` (column-major loops; no allocation, unlike nalgebra's large-size
/// path through matrixmultiply, which allocates packing buffers).
pub fn gemm_nn(c: &mut DMatrix<f64>, alpha: f64, a: &DMatrix<f64>, b: &DMatrix<f64>, beta: f64) {
    let (m, k) = a.shape();
    let n = b.ncols();
    debug_assert!(b.nrows() == k && c.shape() == (m, n));
    let (a_s, b_s) = (a.as_slice(), b.as_slice());
    let c_s = c.as_mut_slice();
    for j in 0..n {
        let cj = &mut c_s[j * m..(j + 1) * m];
        if beta == 0.0 {
            cj.fill(0.0);
        } else if beta != 1.0 {
            cj.iter_mut().for_each(|v| *v *= beta);
        }
        for p in 0..k {
            let bpj = alpha * b_s[j * k + p];
            if bpj == 0.0 {
                continue;
            }
            let ap = &a_s[p * m..(p + 1) * m];
            for (ci, ai) in cj.iter_mut().zip(ap) {
                *ci += bpj * ai;
            }
        }
    }
}

/// `C <- alpha A' B + beta C` (dots of columns; no allocation).
pub fn gemm_tn(c: &mut DMatrix<f64>, alpha: f64, a: &DMatrix<f64>, b: &DMatrix<f64>, beta: f64) {
    let (k, m) = a.shape();
    let n = b.ncols();
    debug_assert!(b.nrows() == k && c.shape() == (m, n));
    let (a_s, b_s) = (a.as_slice(), b.as_slice());
    let c_s = c.as_mut_slice();
    for j in 0..n {
        let bj = &b_s[j * k..(j + 1) * k];
        for i in 0..m {
            let ai = &a_s[i * k..(i + 1) * k];
            let mut s = 0.0;
            for (x, y) in ai.iter().zip(bj) {
                s += x * y;
            }
            let cij = &mut c_s[j * m + i];
            *cij = if beta == 0.0 { alpha * s } else { alpha * s + beta * *cij };
        }
    }
}
