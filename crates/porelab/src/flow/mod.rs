//! Pore-scale flow (issue #3, in progress): the staggered MAC grid and its
//! projection, and the multigrid pressure solver.

pub mod mac;
pub mod multigrid;
pub mod stokes;
