//! Pore-scale flow (issue #3, in progress): the pressure solver.

pub mod multigrid;
