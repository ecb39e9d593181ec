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
        cholesky_solve_vec(l, col.into());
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
