//! Cover stage: choose a minimum-cost set of candidate views that sees every surface cell
//! (thesis §3.4).
//!
//! # Problem
//! With the binary viewability matrix `A ∈ {0,1}^{m×n}` (rows = cells, columns = views),
//! costs `c ≥ 0` and a coverage multiplicity `k`, the stage solves (thesis eq. 3.9)
//!
//! ```text
//! min  cᵀv + M·1ᵀδ   s.t.  A v + δ ≥ r,  v ∈ {0,1}^n,  δ ≥ 0,
//! r_i = min(k, |{j : A_ij = 1}|)
//! ```
//!
//! The slack `δ_i` only matters on rows no column covers ("uncoverable" cells): there
//! `δ_i = 1` is forced and any other row can be covered, so the solvers drop the
//! uncoverable rows up front, solve the rest exactly as the plain covering problem, and
//! return those rows in [`Selection::uncoverable_rows`]. Capping `r_i` at the row's column
//! count does the same for `k > 1`.
//!
//! # Methods ([`Method`])
//! * [`Method::Greedy`] — Chvátal's greedy, lazily evaluated, then redundancy removal
//!   ([`greedy`]). Guarantee `H(max |col|)`; in practice +2…+5 over the optimum on OR-Library.
//! * [`Method::Sip`] — the thesis' sequential integer programming: LP relaxation, then a
//!   sequence of convex QPs with a linearised integrality penalty and a trust region
//!   (both through Clarabel), symmetry breaking by LP reduced costs and column fixing,
//!   rounding and pruning ([`sip`]); then the Lagrangian method's polish (dives warm-started
//!   from the LP duals, local search). [`Selection::stages`] shows which step found what:
//!   on OR-Library the QP sequence + rounding alone lands 2–15 % above the optimum, the
//!   polish closes most of that.
//! * [`Method::Lagrangian`] — the Caprara–Fischetti–Toth heuristic (1999): Lagrangian
//!   relaxation of the covering rows, subgradient optimisation on core problems priced by
//!   reduced costs, a greedy primal heuristic at many near-optimal multiplier vectors,
//!   column fixing and refinement (`cft`), then the row-weighting local search
//!   ([`lagrangian`], [`local_search`]). This is what reaches the OR-Library optima; `sip`
//!   uses the older full-matrix subgradient dives + local search as its polish.
//! * [`Method::Exact`] — branch and bound. With the cargo feature `highs` the ILP goes to
//!   HiGHS; without it a pure-Rust depth-first branch and bound on the Lagrangian bound
//!   runs under the time limit ([`exact`]); it returns the best cover and the root bound
//!   if the limit stops it first.
//!
//! The CLI entry point is [`cli::run`] with [`cli::CoverArgs`]; [`CoverReport`] is what it
//! prints (`Display`) or writes as JSON.
//!
//! Every method returns a cover that [`check_cover`] accepts (all coverable rows covered
//! `r_i` times) or an error; none panics on user input. When the time limit (or a failing
//! LP) cuts a method short it returns the best cover it has — the greedy one at worst. Results are deterministic for a
//! given seed as long as the time limit does not cut a search short (the searches are
//! bounded by iteration counts first, by the wall clock only as a safety net).
use std::fmt;
use std::str::FromStr;
use std::time::Instant;

use serde::{Deserialize, Serialize};

pub mod cft;
pub mod cli;
pub mod exact;
pub mod greedy;
mod instance;
pub mod lagrangian;
pub mod local_search;
pub mod orlib;
mod residual;
pub mod sip;

pub use instance::SetCoverInstance;

/// Errors of the cover stage.
#[derive(Debug, thiserror::Error)]
pub enum CoverError {
    /// The instance file could not be read.
    #[error("cannot read set-cover file {path}: {source}")]
    Io {
        /// File that failed.
        path: String,
        /// Underlying I/O error.
        source: std::io::Error,
    },
    /// The instance file is malformed.
    #[error("{path}:{line}: token {token}: expected {expected}, found {found}")]
    Parse {
        /// File (or origin) being parsed.
        path: String,
        /// 1-based line of the offending token.
        line: usize,
        /// 1-based number of the offending token in the file.
        token: usize,
        /// What the format requires there.
        expected: String,
        /// What the file has there.
        found: String,
    },
    /// The instance data are inconsistent.
    #[error("invalid set-cover instance: {reason}")]
    InvalidInstance {
        /// What is wrong.
        reason: String,
    },
    /// A solver option is out of range.
    #[error("invalid cover option {name} = {value}: {reason}")]
    InvalidOption {
        /// Option name.
        name: &'static str,
        /// Value given.
        value: String,
        /// Allowed range.
        reason: &'static str,
    },
    /// A method name that is not one of greedy, sip, lagrangian, exact.
    #[error("unknown cover method {0:?}; expected greedy, sip, lagrangian or exact")]
    UnknownMethod(String),
    /// A column list given to [`check_cover`] names a column that does not exist.
    #[error("column {column} does not exist (instance has {n_cols} columns)")]
    ColumnOutOfRange {
        /// Offending column (0-based).
        column: u32,
        /// Columns of the instance.
        n_cols: usize,
    },
    /// A column list given to [`check_cover`] does not cover a row often enough.
    #[error("row {row} is covered {covered} times, needs {required}")]
    NotCovered {
        /// First row (0-based) that is short.
        row: u32,
        /// How often the columns cover it.
        covered: u32,
        /// How often it must be covered (`min(k, columns covering it)`).
        required: u32,
    },
    /// A numerical solver (Clarabel, HiGHS) failed.
    #[error("{method} solver failed: {message}")]
    Solver {
        /// Method that used the solver.
        method: Method,
        /// Solver status or message.
        message: String,
    },
    /// The report could not be serialised.
    #[error("cannot serialise the cover report: {0}")]
    Report(String),
}

/// A set-cover algorithm.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum Method {
    /// Lazy greedy + redundancy removal.
    Greedy,
    /// Sequential integer programming (thesis §3.4.2) + polish.
    Sip,
    /// Lagrangian relaxation with subgradient optimisation + polish.
    #[default]
    Lagrangian,
    /// Exact branch and bound (HiGHS with feature `highs`, else pure Rust).
    Exact,
}

impl Method {
    /// All methods, in a fixed order.
    pub const ALL: [Method; 4] = [
        Method::Greedy,
        Method::Sip,
        Method::Lagrangian,
        Method::Exact,
    ];

    /// Lower-case name as used on the command line.
    pub fn name(self) -> &'static str {
        match self {
            Method::Greedy => "greedy",
            Method::Sip => "sip",
            Method::Lagrangian => "lagrangian",
            Method::Exact => "exact",
        }
    }
}

impl fmt::Display for Method {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for Method {
    type Err = CoverError;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        Method::ALL
            .into_iter()
            .find(|m| m.name().eq_ignore_ascii_case(s))
            .ok_or_else(|| CoverError::UnknownMethod(s.to_string()))
    }
}

/// Options of [`solve`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CoverOptions {
    /// Algorithm.
    pub method: Method,
    /// Coverage multiplicity: every row must be seen by `min(k, its column count)` chosen
    /// columns. At least 1.
    pub k: u32,
    /// Wall-clock limit in seconds (> 0). The searches stop at their own iteration budgets
    /// first; the limit is a safety net and, for `exact`, the budget of the proof.
    pub time_limit_s: f64,
    /// Seed of the random choices of the local search (results are reproducible per seed).
    pub seed: u64,
}

impl Default for CoverOptions {
    fn default() -> Self {
        Self {
            method: Method::default(),
            k: 1,
            time_limit_s: 10.0,
            seed: 0,
        }
    }
}

impl CoverOptions {
    /// Options with the given method and defaults otherwise.
    pub fn with_method(method: Method) -> Self {
        Self {
            method,
            ..Self::default()
        }
    }

    fn validate(&self) -> Result<(), CoverError> {
        if self.k == 0 {
            return Err(CoverError::InvalidOption {
                name: "k",
                value: "0".into(),
                reason: "coverage multiplicity must be at least 1",
            });
        }
        if !(self.time_limit_s.is_finite() && self.time_limit_s > 0.0) {
            return Err(CoverError::InvalidOption {
                name: "time_limit_s",
                value: self.time_limit_s.to_string(),
                reason: "time limit must be a positive number of seconds",
            });
        }
        Ok(())
    }
}

/// One step of a method's pipeline, for an honest account of who found what.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Stage {
    /// Stage name, e.g. `"lp"`, `"qp-sequence"`, `"round+prune"`, `"local-search"`.
    pub name: String,
    /// Objective after the stage (cost of the cover, or LP value for relaxations).
    pub value: f64,
    /// Time spent in the stage, seconds.
    pub elapsed_s: f64,
}

/// The chosen views.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Selection {
    /// Chosen columns, 0-based, sorted ascending.
    pub columns: Vec<u32>,
    /// Total cost of the chosen columns.
    pub cost: f64,
    /// Rows (0-based, sorted) that no column covers; they are not covered by `columns`.
    pub uncoverable_rows: Vec<u32>,
    /// A proven lower bound on the optimum, when the method has one (LP value, Lagrangian
    /// bound, or the branch-and-bound bound).
    pub lower_bound: Option<f64>,
    /// Whether `cost` is proven optimal (lower bound reached).
    pub optimal: bool,
    /// Method that produced it.
    pub method: Method,
    /// Main iterations of the method (QP solves for sip, subgradient steps for lagrangian,
    /// nodes for exact, picks for greedy).
    pub iterations: u64,
    /// Wall-clock time, seconds.
    pub elapsed_s: f64,
    /// Per-stage account.
    pub stages: Vec<Stage>,
}

/// Solves a set-cover instance with the chosen method.
pub fn solve(instance: &SetCoverInstance, options: &CoverOptions) -> Result<Selection, CoverError> {
    options.validate()?;
    let start = Instant::now();
    let deadline = start + std::time::Duration::from_secs_f64(options.time_limit_s.min(1.0e7));
    let req = instance.requirements(options.k);
    let job = Job {
        inst: instance,
        req: &req,
        seed: options.seed,
        deadline,
    };
    let mut out = match options.method {
        Method::Greedy => greedy::solve(instance, &req),
        Method::Sip => sip::solve(&job)?,
        Method::Lagrangian => lagrangian::solve(&job),
        Method::Exact => exact::solve(&job)?,
    };
    out.columns.sort_unstable();
    out.columns.dedup();
    if out.columns.iter().any(|&j| j as usize >= instance.n_cols())
        || !covers(instance, &req, &out.columns)
    {
        // A bug guard, not a user-input check: every method returns a cover.
        return Err(CoverError::Solver {
            method: options.method,
            message: "internal error: the result is not a cover".into(),
        });
    }
    let cost = instance.cost_of(&out.columns);
    let integral = instance.integral_costs();
    let lower_bound = out.lower_bound.map(|lb| {
        // Integer costs: the optimum is an integer ≥ lb (tolerance for LP round-off).
        if integral {
            (lb - 1e-6).ceil()
        } else {
            lb
        }
    });
    let optimal = out.optimal || lower_bound.is_some_and(|lb| cost <= lb + 1e-9);
    Ok(Selection {
        columns: out.columns,
        cost,
        uncoverable_rows: instance.uncoverable_rows(),
        lower_bound,
        optimal,
        method: options.method,
        iterations: out.iterations,
        elapsed_s: start.elapsed().as_secs_f64(),
        stages: out.stages,
    })
}

/// What every solver entry point is handed: the instance, the coverage required
/// of each row, the random seed and the time limit.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Job<'a> {
    pub inst: &'a SetCoverInstance,
    pub req: &'a [u32],
    pub seed: u64,
    pub deadline: Instant,
}

/// What a method hands back to [`solve`], which completes it into a [`Selection`].
#[derive(Debug, Clone, Default)]
pub(crate) struct RawSolution {
    pub columns: Vec<u32>,
    pub lower_bound: Option<f64>,
    pub optimal: bool,
    pub iterations: u64,
    pub stages: Vec<Stage>,
}

/// Checks that `columns` cover every row of `instance` at least `min(k, its column count)`
/// times (uncoverable rows need nothing). Duplicated columns count once.
pub fn check_cover(instance: &SetCoverInstance, columns: &[u32], k: u32) -> Result<(), CoverError> {
    let mut chosen = vec![false; instance.n_cols()];
    for &j in columns {
        if j as usize >= instance.n_cols() {
            return Err(CoverError::ColumnOutOfRange {
                column: j,
                n_cols: instance.n_cols(),
            });
        }
        chosen[j as usize] = true;
    }
    for (i, (cols, required)) in instance
        .rows()
        .iter()
        .zip(instance.requirements(k))
        .enumerate()
    {
        let covered = cols.iter().filter(|&&j| chosen[j as usize]).count() as u32;
        if covered < required {
            return Err(CoverError::NotCovered {
                row: i as u32,
                covered,
                required,
            });
        }
    }
    Ok(())
}

/// Whether `columns` (distinct, in range) meet the requirements `req`.
pub(crate) fn covers(instance: &SetCoverInstance, req: &[u32], columns: &[u32]) -> bool {
    let mut cov = vec![0u32; instance.n_rows()];
    for &j in columns {
        for &i in &instance.cols()[j as usize] {
            cov[i as usize] += 1;
        }
    }
    cov.iter().zip(req).all(|(&c, &r)| c >= r)
}

/// A summary of one `scanplan cover` run: what the CLI prints (`Display`) or writes as JSON
/// (`serde`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CoverReport {
    /// Instance file or name.
    pub instance: String,
    /// Rows (cells) of the instance.
    pub n_rows: usize,
    /// Columns (candidate views) of the instance.
    pub n_cols: usize,
    /// Non-zeros of the matrix.
    pub nnz: usize,
    /// Whether costs were replaced by 1.
    pub unicost: bool,
    /// Coverage multiplicity asked for.
    pub k: u32,
    /// The result.
    pub selection: Selection,
    /// Whether [`check_cover`] accepted the result.
    pub verified: bool,
}

impl CoverReport {
    /// Builds the report and verifies the cover independently.
    pub fn new(
        instance_name: impl Into<String>,
        instance: &SetCoverInstance,
        unicost: bool,
        k: u32,
        selection: Selection,
    ) -> Self {
        let verified = check_cover(instance, &selection.columns, k).is_ok();
        Self {
            instance: instance_name.into(),
            n_rows: instance.n_rows(),
            n_cols: instance.n_cols(),
            nnz: instance.nnz(),
            unicost,
            k,
            selection,
            verified,
        }
    }
}

impl fmt::Display for CoverReport {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let s = &self.selection;
        writeln!(
            f,
            "instance   {} ({} rows × {} columns, {} non-zeros{}{})",
            self.instance,
            self.n_rows,
            self.n_cols,
            self.nnz,
            if self.unicost { ", unicost" } else { "" },
            if self.k > 1 {
                format!(", k = {}", self.k)
            } else {
                String::new()
            }
        )?;
        writeln!(
            f,
            "method     {} ({} iterations, {:.3} s)",
            s.method, s.iterations, s.elapsed_s
        )?;
        write!(f, "cost       {}", s.cost)?;
        match s.lower_bound {
            Some(lb) if s.optimal => writeln!(f, " (optimal, lower bound {lb})")?,
            Some(lb) => {
                let gap = if s.cost > 0.0 {
                    100.0 * (s.cost - lb) / s.cost
                } else {
                    0.0
                };
                writeln!(f, " (lower bound {lb}, gap ≤ {gap:.2} %)")?
            }
            None => writeln!(f)?,
        }
        writeln!(
            f,
            "columns    {} chosen{}",
            s.columns.len(),
            if self.verified {
                ", cover verified"
            } else {
                ", COVER CHECK FAILED"
            }
        )?;
        if !s.uncoverable_rows.is_empty() {
            let shown: Vec<String> = s
                .uncoverable_rows
                .iter()
                .take(10)
                .map(u32::to_string)
                .collect();
            writeln!(
                f,
                "uncovered  {} rows no column covers: {}{}",
                s.uncoverable_rows.len(),
                shown.join(" "),
                if s.uncoverable_rows.len() > 10 {
                    " …"
                } else {
                    ""
                }
            )?;
        }
        for st in &s.stages {
            writeln!(
                f,
                "  stage {:<14} value {:>12.3}  {:.3} s",
                st.name, st.value, st.elapsed_s
            )?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn opts(method: Method, k: u32) -> CoverOptions {
        CoverOptions {
            method,
            k,
            time_limit_s: 10.0,
            seed: 1,
        }
    }

    /// All covers of a tiny instance by enumeration.
    fn brute_force(inst: &SetCoverInstance, k: u32) -> f64 {
        let n = inst.n_cols();
        let mut best = f64::INFINITY;
        for mask in 0u32..(1 << n) {
            let cols: Vec<u32> = (0..n as u32).filter(|j| mask >> j & 1 == 1).collect();
            if check_cover(inst, &cols, k).is_ok() {
                best = best.min(inst.cost_of(&cols));
            }
        }
        best
    }

    fn tiny() -> SetCoverInstance {
        // 6 rows; optimum {1, 4} = 5, greedy is lured by column 0.
        SetCoverInstance::new(
            6,
            vec![3.0, 2.0, 4.0, 1.5, 3.0, 2.5],
            vec![
                vec![0, 1, 2, 3],
                vec![0, 1, 2],
                vec![3, 4, 5],
                vec![4],
                vec![3, 4, 5],
                vec![0, 5],
            ],
        )
        .unwrap()
    }

    #[test]
    fn all_methods_find_the_enumerated_optimum_of_tiny_instances() {
        let inst = tiny();
        let opt = brute_force(&inst, 1);
        assert_eq!(opt, 5.0);
        for method in Method::ALL {
            let sel = solve(&inst, &opts(method, 1)).unwrap();
            check_cover(&inst, &sel.columns, 1).unwrap();
            if method != Method::Greedy {
                assert_eq!(sel.cost, opt, "{method}");
            }
            if let Some(lb) = sel.lower_bound {
                assert!(lb <= opt + 1e-9, "{method}: bound {lb}");
            }
        }
        let g = solve(&inst, &opts(Method::Greedy, 1)).unwrap();
        assert!(g.cost >= opt);
    }

    #[test]
    fn multicover_on_a_tiny_instance() {
        let inst = tiny();
        let opt2 = brute_force(&inst, 2);
        for method in Method::ALL {
            let sel = solve(&inst, &opts(method, 2)).unwrap();
            check_cover(&inst, &sel.columns, 2).unwrap();
            assert!(sel.cost >= opt2, "{method}");
            if matches!(method, Method::Lagrangian | Method::Exact | Method::Sip) {
                assert_eq!(sel.cost, opt2, "{method}");
            }
        }
        // Row 4 has 3 columns, so k = 5 is capped at 3 and every column of it is needed.
        let sel = solve(&inst, &opts(Method::Greedy, 5)).unwrap();
        for &j in &inst.rows()[4] {
            assert!(sel.columns.contains(&j));
        }
    }

    #[test]
    fn invalid_instances_are_rejected() {
        assert!(matches!(
            SetCoverInstance::new(2, vec![1.0], vec![vec![0], vec![1]]),
            Err(CoverError::InvalidInstance { .. })
        ));
        assert!(matches!(
            SetCoverInstance::new(2, vec![-1.0], vec![vec![0]]),
            Err(CoverError::InvalidInstance { .. })
        ));
        assert!(matches!(
            SetCoverInstance::new(2, vec![1.0], vec![vec![2]]),
            Err(CoverError::InvalidInstance { .. })
        ));
        let inst = SetCoverInstance::new(3, vec![1.0], vec![vec![2, 0, 2]]).unwrap();
        assert_eq!(inst.cols()[0], vec![0, 2]);
        assert!(matches!(
            check_cover(&inst, &[5], 1),
            Err(CoverError::ColumnOutOfRange { column: 5, .. })
        ));
    }

    #[test]
    fn empty_and_all_uncoverable_instances() {
        let inst = SetCoverInstance::new(3, vec![1.0, 2.0], vec![vec![], vec![]]).unwrap();
        for method in Method::ALL {
            let sel = solve(&inst, &opts(method, 1)).unwrap();
            assert!(sel.columns.is_empty(), "{method}");
            assert_eq!(sel.uncoverable_rows, vec![0, 1, 2]);
        }
    }

    #[test]
    fn same_seed_same_answer() {
        let inst = tiny();
        let a = solve(&inst, &opts(Method::Sip, 1)).unwrap();
        let b = solve(&inst, &opts(Method::Sip, 1)).unwrap();
        assert_eq!(a.columns, b.columns);
    }
}
