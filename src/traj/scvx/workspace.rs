//! What SCvx allocates once per problem and updates in place every iteration:
//! the triplets of the constraint rows, their map into Clarabel's CSC matrix,
//! the cost vectors and the Clarabel solver itself.
//!
//! The first assembly fixes the sparsity pattern: the triplets sorted by
//! (column, row) give A in compressed-column form, and `perm` maps each
//! triplet to its place there. Every later iteration assembles the rows about
//! the new reference in the same order, writes the values through `perm`, and
//! hands Clarabel the new values (`update_A/b/P/q`, presolve off so the
//! pattern is kept): one symbolic setup per problem.

use clarabel::algebra::CscMatrix;
use clarabel::solver::{DefaultSettingsBuilder, DefaultSolver, IPSolver, SolverStatus};

use super::cost::Weights;
use super::rows::Assembly;
use super::subproblem::Subproblem;
use super::variables::Iterate;
use crate::traj::discretize::Segment;
use crate::traj::error::TrajectoryError;

/// Clarabel's interior-point iteration limit per subproblem.
const MAX_IPM_ITERATIONS: u32 = 200;

/// The buffers and the solver of one SCvx run.
pub(super) struct Workspace {
    /// The rows of the last assembly.
    asm: Assembly,
    /// Triplet t → its position in A's values.
    perm: Vec<usize>,
    /// A's values in CSC order.
    nzval: Vec<f64>,
    /// Diagonal of P.
    pd: Vec<f64>,
    /// Linear cost q.
    q: Vec<f64>,
    solver: DefaultSolver<f64>,
}

impl Workspace {
    /// Assembles the subproblem about `re` / `disc` and sets Clarabel up on it.
    pub fn new(
        sp: &Subproblem<'_>,
        re: &Iterate,
        disc: &[Segment],
        w: &Weights,
    ) -> Result<Self, TrajectoryError> {
        let mut asm = Assembly::default();
        sp.assemble(re, disc, &mut asm);
        let nvar = sp.lay.nvar;
        let (a_mat, perm) = csc_of(&asm, nvar);
        let (mut pd, mut q) = (Vec::new(), Vec::new());
        sp.cost(re, w, &mut pd, &mut q);
        let np = pd.len();
        let mut pcol = vec![0usize; nvar + 1];
        for c in 0..nvar {
            pcol[c + 1] = pcol[c] + usize::from(c < np);
        }
        let p_mat = CscMatrix::new(nvar, nvar, pcol, (0..np).collect(), pd.clone());
        let settings = DefaultSettingsBuilder::default()
            .verbose(false)
            .presolve_enable(false)
            .max_iter(MAX_IPM_ITERATIONS)
            .build()
            .map_err(|e| TrajectoryError::Solver {
                iteration: 0,
                status: format!("settings: {e:?}"),
            })?;
        let solver =
            DefaultSolver::new(&p_mat, &q, &a_mat, &asm.b, &asm.cones, settings).map_err(|e| {
                TrajectoryError::Solver {
                    iteration: 0,
                    status: format!("setup: {e}"),
                }
            })?;
        Ok(Self {
            asm,
            perm,
            nzval: a_mat.nzval,
            pd,
            q,
            solver,
        })
    }

    /// Rewrites the subproblem's values about the new reference `re` / `disc`
    /// with the weights `w` (SCvx iteration `iteration`).
    pub fn update(
        &mut self,
        sp: &Subproblem<'_>,
        re: &Iterate,
        disc: &[Segment],
        w: &Weights,
        iteration: usize,
    ) -> Result<(), TrajectoryError> {
        self.asm.clear();
        sp.assemble(re, disc, &mut self.asm);
        for (t, v) in self.asm.v.iter().enumerate() {
            self.nzval[self.perm[t]] = *v;
        }
        sp.cost(re, w, &mut self.pd, &mut self.q);
        let upd = |e: clarabel::solver::DataUpdateError| TrajectoryError::Solver {
            iteration,
            status: format!("update: {e:?}"),
        };
        self.solver.update_A(&self.nzval).map_err(upd)?;
        self.solver.update_b(&self.asm.b).map_err(upd)?;
        self.solver.update_P(&self.pd).map_err(upd)?;
        self.solver.update_q(&self.q).map_err(upd)?;
        Ok(())
    }

    /// Solves the subproblem: its primal solution and Clarabel's iterations.
    pub fn solve(&mut self, iteration: usize) -> Result<(&[f64], u32), TrajectoryError> {
        self.solver.solve();
        let sol = &self.solver.solution;
        if !matches!(
            sol.status,
            SolverStatus::Solved | SolverStatus::AlmostSolved
        ) {
            return Err(TrajectoryError::Solver {
                iteration,
                status: format!("{:?}", sol.status),
            });
        }
        Ok((&sol.x, sol.iterations))
    }
}

/// A in compressed-column form from the triplets of `asm`, and the position
/// of each triplet in its values.
fn csc_of(asm: &Assembly, nvar: usize) -> (CscMatrix<f64>, Vec<usize>) {
    let n_rows = asm.b.len();
    let mut order: Vec<usize> = (0..asm.v.len()).collect();
    order.sort_by_key(|&t| (asm.c[t], asm.r[t]));
    let mut colptr = vec![0usize; nvar + 1];
    let mut rowval = Vec::with_capacity(order.len());
    let mut nzval = Vec::with_capacity(order.len());
    let mut perm = vec![0usize; order.len()];
    for (pos, &t) in order.iter().enumerate() {
        colptr[asm.c[t] + 1] += 1;
        rowval.push(asm.r[t]);
        nzval.push(asm.v[t]);
        perm[t] = pos;
    }
    for c in 0..nvar {
        colptr[c + 1] += colptr[c];
    }
    (CscMatrix::new(n_rows, nvar, colptr, rowval, nzval), perm)
}
