//! Triplet lists turned once into CSC patterns with a slot map, so values are
//! later scattered (`nz[slot[k]] += v_k`) without searching or allocating.

// Index loops over several parallel arrays read best in numerical code.
#![allow(clippy::needless_range_loop)]

use clarabel::algebra::CscMatrix;

/// A CSC pattern built from triplets; `slot[k]` is the position of triplet
/// `k` in `nzval` (duplicates share a slot and are summed).
pub struct Assembled {
    pub mat: CscMatrix<f64>,
    pub slot: Vec<usize>,
}

pub fn assemble(m: usize, n: usize, rows: &[usize], cols: &[usize]) -> Assembled {
    debug_assert_eq!(rows.len(), cols.len());
    let nt = rows.len();
    // Triplets in (column, row) order by two stable counting sorts (rows,
    // then columns): linear in the triplets, where a comparison sort took
    // a fifth of the SQP's setup.
    let bucket = |keys: &[usize], len: usize, src: &mut dyn Iterator<Item = usize>| {
        let mut next = vec![0usize; len + 1];
        for &k in keys {
            next[k + 1] += 1;
        }
        for i in 0..len {
            next[i + 1] += next[i];
        }
        let mut out = vec![0usize; nt];
        for t in src {
            out[next[keys[t]]] = t;
            next[keys[t]] += 1;
        }
        out
    };
    let by_row = bucket(rows, m, &mut (0..nt));
    let order = bucket(cols, n, &mut by_row.into_iter());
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

    /// The pattern is every distinct (row, column) pair sorted by column
    /// then row, and every triplet's slot holds its own pair.
    #[test]
    fn matches_a_sorted_reference() {
        let mut s: u64 = 7;
        let mut rnd = |k: usize| {
            s = s
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            ((s >> 33) as usize) % k
        };
        for &(m, n, nt) in &[(1, 1, 3), (5, 4, 30), (40, 17, 500), (3, 60, 90)] {
            let rows: Vec<usize> = (0..nt).map(|_| rnd(m)).collect();
            let cols: Vec<usize> = (0..nt).map(|_| rnd(n)).collect();
            let a = assemble(m, n, &rows, &cols);
            let mut pairs: Vec<(usize, usize)> =
                cols.iter().copied().zip(rows.iter().copied()).collect();
            pairs.sort_unstable();
            pairs.dedup();
            let mut got = Vec::new();
            for j in 0..n {
                for p in a.mat.colptr[j]..a.mat.colptr[j + 1] {
                    got.push((j, a.mat.rowval[p]));
                }
            }
            assert_eq!(got, pairs);
            for k in 0..nt {
                assert_eq!(got[a.slot[k]], (cols[k], rows[k]));
            }
        }
    }
}
