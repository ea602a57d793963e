//! The set-cover instance: a sparse 0/1 matrix given both column-wise and row-wise.

use super::CoverError;

/// A weighted set-cover instance.
///
/// Row `i` is a surface cell to see, column `j` a candidate view with cost `costs[j]`
/// (unit cost = "number of views"). `A[i][j] = 1` iff view `j` sees cell `i`.
/// Both directions of the sparse matrix are kept: `cols()[j]` lists the rows column `j`
/// covers and `rows()[i]` the columns that cover row `i`; both lists are sorted and free of
/// duplicates. Rows that no column covers are *uncoverable* (the thesis' δ, eq. 3.9): the
/// solvers cover every other row and report these instead of failing.
#[derive(Debug, Clone, PartialEq)]
pub struct SetCoverInstance {
    n_rows: usize,
    costs: Vec<f64>,
    cols: Vec<Vec<u32>>,
    rows: Vec<Vec<u32>>,
}

impl SetCoverInstance {
    /// Builds and validates an instance.
    ///
    /// `costs[j]` is the cost of column `j` (finite, ≥ 0), `cols[j]` the rows it covers
    /// (0-based, each `< n_rows`; order and duplicates do not matter, they are normalised).
    pub fn new(n_rows: usize, costs: Vec<f64>, cols: Vec<Vec<u32>>) -> Result<Self, CoverError> {
        if costs.len() != cols.len() {
            return Err(CoverError::InvalidInstance {
                reason: format!(
                    "{} costs given for {} columns; need one cost per column",
                    costs.len(),
                    cols.len()
                ),
            });
        }
        if n_rows > u32::MAX as usize || cols.len() > u32::MAX as usize {
            return Err(CoverError::InvalidInstance {
                reason: format!(
                    "{} rows × {} columns exceeds the u32 index range",
                    n_rows,
                    cols.len()
                ),
            });
        }
        for (j, &c) in costs.iter().enumerate() {
            if !c.is_finite() || c < 0.0 {
                return Err(CoverError::InvalidInstance {
                    reason: format!("column {j} has cost {c}; costs must be finite and ≥ 0"),
                });
            }
        }
        let mut cols = cols;
        let mut rows = vec![Vec::new(); n_rows];
        for (j, col) in cols.iter_mut().enumerate() {
            col.sort_unstable();
            col.dedup();
            if let Some(&r) = col.last() {
                if r as usize >= n_rows {
                    return Err(CoverError::InvalidInstance {
                        reason: format!(
                            "column {j} covers row {r} but the instance has {n_rows} rows"
                        ),
                    });
                }
            }
            for &r in col.iter() {
                rows[r as usize].push(j as u32);
            }
        }
        Ok(Self {
            n_rows,
            costs,
            cols,
            rows,
        })
    }

    /// The instance restricted to the columns `keep` (distinct, in range, any order):
    /// column `k` of the result is column `keep[k]`, rows unchanged.
    pub(crate) fn sub_instance(&self, keep: &[u32]) -> Self {
        let costs = keep.iter().map(|&j| self.costs[j as usize]).collect();
        let cols: Vec<Vec<u32>> = keep
            .iter()
            .map(|&j| self.cols[j as usize].clone())
            .collect();
        let mut rows = vec![Vec::new(); self.n_rows];
        for (k, col) in cols.iter().enumerate() {
            for &i in col {
                rows[i as usize].push(k as u32);
            }
        }
        Self {
            n_rows: self.n_rows,
            costs,
            cols,
            rows,
        }
    }

    /// The same instance with every cost set to 1 ("unicost": minimise the number of views).
    pub fn unicost(mut self) -> Self {
        self.costs.iter_mut().for_each(|c| *c = 1.0);
        self
    }

    /// Number of rows (cells to cover).
    pub fn n_rows(&self) -> usize {
        self.n_rows
    }

    /// Number of columns (candidate views).
    pub fn n_cols(&self) -> usize {
        self.costs.len()
    }

    /// Column costs, one per column.
    pub fn costs(&self) -> &[f64] {
        &self.costs
    }

    /// Rows covered by each column (sorted).
    pub fn cols(&self) -> &[Vec<u32>] {
        &self.cols
    }

    /// Columns covering each row (sorted): the row → columns index.
    pub fn rows(&self) -> &[Vec<u32>] {
        &self.rows
    }

    /// Number of non-zeros of the matrix.
    pub fn nnz(&self) -> usize {
        self.cols.iter().map(Vec::len).sum()
    }

    /// Rows that no column covers (sorted).
    pub fn uncoverable_rows(&self) -> Vec<u32> {
        (0..self.n_rows as u32)
            .filter(|&i| self.rows[i as usize].is_empty())
            .collect()
    }

    /// Whether every cost is an integer (then bounds can be rounded up).
    pub fn integral_costs(&self) -> bool {
        self.costs.iter().all(|c| c.fract() == 0.0)
    }

    /// Required multiplicity of each row for coverage `k`: `min(k, |rows[i]|)`.
    /// Uncoverable rows require 0.
    pub fn requirements(&self, k: u32) -> Vec<u32> {
        self.rows.iter().map(|r| k.min(r.len() as u32)).collect()
    }

    /// Total cost of a list of columns (each counted once per occurrence).
    pub fn cost_of(&self, columns: &[u32]) -> f64 {
        columns.iter().map(|&j| self.costs[j as usize]).sum()
    }
}
