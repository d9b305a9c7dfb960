//! Particles moving in a resolved fluid (issue #12, SIMSOLS §2.3): the DEM
//! and a transient incompressible Navier–Stokes solver on the MAC grid,
//! coupled through the momentum the fluid and the particles exchange.
//!
//! * [`fluid`]: the fluid in a box with no-slip or periodic sides, stepped
//!   semi-implicitly (Crank–Nicolson viscous terms, so that the step is
//!   limited by advection, not by h²/ν; bounded TVD advection; incremental
//!   projection).
//! * [`immersed`]: spheres moving rigidly inside it, a sharp no-slip surface
//!   and their velocities solved with the viscous system.
//! * [`lubrication`]: the normal force of gaps narrower than a cell.
//! * [`suspension`]: the DEM's spheres in the fluid, one coupled step.
//! * [`ten_cate`]: the settling-sphere experiment of ten Cate et al. (2002).

pub mod fluid;
pub mod immersed;
pub mod lubrication;
pub mod suspension;
pub mod ten_cate;
