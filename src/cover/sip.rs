//! Sequential integer programming (placeholder).
use std::time::Instant;

use super::{CoverError, RawSolution, SetCoverInstance};

pub(crate) fn solve(
    inst: &SetCoverInstance,
    req: &[u32],
    _seed: u64,
    _deadline: Instant,
) -> Result<RawSolution, CoverError> {
    Ok(super::greedy::solve(inst, req))
}
