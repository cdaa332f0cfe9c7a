//! Sparsity patterns of Jacobians and Hessians.

/// A sparsity pattern in coordinate form, sorted row-major without
/// duplicates. Row and column numbers are positions (0-based) in the output
/// list and in the `wrt` list the pattern was built with. A Hessian pattern
/// holds the lower triangle only (`row >= col`).
#[derive(Clone, Debug, PartialEq, Eq, Default)]
pub struct Pattern {
    nrows: usize,
    ncols: usize,
    rows: Vec<u32>,
    cols: Vec<u32>,
}

impl Pattern {
    /// Build from entries already sorted row-major and unique.
    pub(crate) fn from_sorted(nrows: usize, ncols: usize, entries: Vec<(u32, u32)>) -> Self {
        debug_assert!(entries.windows(2).all(|w| w[0] < w[1]));
        let (rows, cols) = entries.into_iter().unzip();
        Pattern {
            nrows,
            ncols,
            rows,
            cols,
        }
    }

    /// Number of rows.
    pub fn nrows(&self) -> usize {
        self.nrows
    }
    /// Number of columns.
    pub fn ncols(&self) -> usize {
        self.ncols
    }
    /// Number of structural nonzeros.
    pub fn nnz(&self) -> usize {
        self.rows.len()
    }
    /// Row of each nonzero.
    pub fn rows(&self) -> &[u32] {
        &self.rows
    }
    /// Column of each nonzero.
    pub fn cols(&self) -> &[u32] {
        &self.cols
    }
    /// `(row, col)` of each nonzero, in storage order.
    pub fn iter(&self) -> impl Iterator<Item = (usize, usize)> + '_ {
        self.rows
            .iter()
            .zip(&self.cols)
            .map(|(&r, &c)| (r as usize, c as usize))
    }
    /// Position of `(row, col)` in storage order, if it is a nonzero.
    pub fn position(&self, row: usize, col: usize) -> Option<usize> {
        let key = (row as u32, col as u32);
        let mut lo = 0;
        let mut hi = self.rows.len();
        while lo < hi {
            let mid = (lo + hi) / 2;
            match (self.rows[mid], self.cols[mid]).cmp(&key) {
                std::cmp::Ordering::Less => lo = mid + 1,
                std::cmp::Ordering::Greater => hi = mid,
                std::cmp::Ordering::Equal => return Some(mid),
            }
        }
        None
    }
    /// CSR row pointers (`nrows + 1` entries): the nonzeros of row `r` are
    /// `row_ptr[r]..row_ptr[r + 1]`.
    pub fn row_ptr(&self) -> Vec<usize> {
        let mut ptr = vec![0usize; self.nrows + 1];
        for &r in &self.rows {
            ptr[r as usize + 1] += 1;
        }
        for i in 0..self.nrows {
            ptr[i + 1] += ptr[i];
        }
        ptr
    }
}
