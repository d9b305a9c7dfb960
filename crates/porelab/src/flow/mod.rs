//! Pore-scale flow (issue #3): the staggered MAC grid, the wall geometry of its
//! faces, the multigrid solver, steady Stokes (MINRES) and transient
//! Navier–Stokes solvers, and what is measured on the solution.

pub mod geometry;
pub mod mac;
pub mod multigrid;
pub mod navier_stokes;
pub mod permeameter;
pub mod pore_multigrid;
pub mod solution;
pub mod stencil;
pub mod stokes;
