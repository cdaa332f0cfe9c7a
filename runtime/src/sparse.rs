//! Triplet lists turned once into CSC patterns with a slot map, so values are
//! later scattered (`nz[slot[k]] += v_k`) without searching or allocating.

// Index loops over several parallel arrays read best in numerical code.
#![allow(clippy::needless_range_loop)]

use clarabel::algebra::CscMatrix;

/// A CSC pattern built from triplets; `slot[k]` is the position of triplet
/// `k` in `nzval` (duplicates share a slot and are summed).
pub(crate) struct Assembled {
    pub mat: CscMatrix<f64>,
    pub slot: Vec<usize>,
}

pub(crate) fn assemble(m: usize, n: usize, rows: &[usize], cols: &[usize]) -> Assembled {
    debug_assert_eq!(rows.len(), cols.len());
    let nt = rows.len();
    let mut order: Vec<usize> = (0..nt).collect();
    order.sort_unstable_by_key(|&k| (cols[k], rows[k]));
    let mut colptr = vec![0usize; n + 1];
    let mut rowval = Vec::with_capacity(nt);
    let mut slot = vec![0usize; nt];
    let mut last: Option<(usize, usize)> = None;
    for &k in &order {
        let key = (cols[k], rows[k]);
        if last != Some(key) {
            rowval.push(rows[k]);
            colptr[cols[k] + 1] += 1;
            last = Some(key);
        }
        slot[k] = rowval.len() - 1;
    }
    for j in 0..n {
        colptr[j + 1] += colptr[j];
    }
    let nnz = rowval.len();
    Assembled {
        mat: CscMatrix::new(m, n, colptr, rowval, vec![0.0; nnz]),
        slot,
    }
}

/// `y += A^T x` for a CSC `A`.
pub(crate) fn at_mul_add(a: &CscMatrix<f64>, x: &[f64], y: &mut [f64]) {
    for j in 0..a.n {
        let mut s = 0.0;
        for p in a.colptr[j]..a.colptr[j + 1] {
            s += a.nzval[p] * x[a.rowval[p]];
        }
        y[j] += s;
    }
}

/// `y += A x` for a CSC `A`.
pub(crate) fn a_mul_add(a: &CscMatrix<f64>, x: &[f64], y: &mut [f64]) {
    for (j, &xj) in x.iter().enumerate().take(a.n) {
        if xj == 0.0 {
            continue;
        }
        for p in a.colptr[j]..a.colptr[j + 1] {
            y[a.rowval[p]] += a.nzval[p] * xj;
        }
    }
}

/// `y += P x` for a symmetric `P` stored as its upper triangle in CSC
/// arrays.
pub(crate) fn sym_upper_mul_add(
    colptr: &[usize],
    rowval: &[usize],
    val: &[f64],
    x: &[f64],
    y: &mut [f64],
) {
    for j in 0..colptr.len().saturating_sub(1) {
        for p in colptr[j]..colptr[j + 1] {
            let i = rowval[p];
            y[i] += val[p] * x[j];
            if i != j {
                y[j] += val[p] * x[i];
            }
        }
    }
}

/// `x^T P x` for an upper-triangular symmetric CSC `P`.
pub(crate) fn quad_upper(p: &CscMatrix<f64>, x: &[f64]) -> f64 {
    let mut s = 0.0;
    for j in 0..p.n {
        for k in p.colptr[j]..p.colptr[j + 1] {
            let i = p.rowval[k];
            let v = p.nzval[k] * x[i] * x[j];
            s += if i == j { v } else { 2.0 * v };
        }
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn duplicates_share_a_slot() {
        let a = assemble(3, 2, &[0, 2, 0, 1], &[1, 0, 1, 1]);
        assert_eq!(a.mat.colptr, vec![0, 1, 3]);
        assert_eq!(a.mat.rowval, vec![2, 0, 1]);
        assert_eq!(a.slot, vec![1, 0, 1, 2]);
    }
}
