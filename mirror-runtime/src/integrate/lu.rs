//! Dense LU factorisation with partial pivoting, for RODAS's linear systems.

// Index loops read as the textbook elimination.
#[allow(clippy::needless_range_loop)]
/// LU factorisation with partial pivoting of an `N × N` matrix, in place; `None` if singular.
pub(super) fn lu<const N: usize>(mut a: [[f64; N]; N]) -> Option<([[f64; N]; N], [usize; N])> {
    let mut piv = [0usize; N];
    for (k, p) in piv.iter_mut().enumerate() {
        *p = k;
    }
    for k in 0..N {
        let mut m = k;
        for i in k + 1..N {
            if a[i][k].abs() > a[m][k].abs() {
                m = i;
            }
        }
        if !(a[m][k].abs() > 0.0 && a[m][k].is_finite()) {
            return None;
        }
        a.swap(k, m);
        piv.swap(k, m);
        for i in k + 1..N {
            let l = a[i][k] / a[k][k];
            a[i][k] = l;
            for j in k + 1..N {
                a[i][j] -= l * a[k][j];
            }
        }
    }
    Some((a, piv))
}

/// Solves `A x = b` with the factors of [`lu`].
#[allow(clippy::needless_range_loop)]
pub(super) fn lu_solve<const N: usize>(f: &([[f64; N]; N], [usize; N]), b: &[f64; N]) -> [f64; N] {
    let (a, piv) = f;
    let mut x = [0.0; N];
    for i in 0..N {
        let mut s = b[piv[i]];
        for j in 0..i {
            s -= a[i][j] * x[j];
        }
        x[i] = s;
    }
    for i in (0..N).rev() {
        let mut s = x[i];
        for j in i + 1..N {
            s -= a[i][j] * x[j];
        }
        x[i] = s / a[i][i];
    }
    x
}
