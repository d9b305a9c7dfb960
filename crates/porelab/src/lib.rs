//! # porelab — a virtual soil laboratory
//!
//! porelab prepares soil samples the way a laboratory does and measures them.
//! The granular pipeline is
//!
//! ```text
//! sieve curve ─► sampled diameters ─► DEM world ─► deposition (e_max) ─► vibration (e_min) ─► packing
//!                                                                                        │
//!                    permeability, K, tortuosity ◄─ Stokes / Navier–Stokes ◄─ voxel grid ◄┘
//! ```
//!
//! * [`psd`]: mass-based sieve curves, number-based stratified sampling.
//! * [`dem`]: spheres with Hertz–Mindlin (or linear) contacts, Coulomb
//!   friction, restitution-calibrated damping, optional rolling resistance,
//!   a cylindrical mould, a vibrating base and a free surcharge plate.
//! * [`lab`]: the procedures — layer-by-layer deposition and vibratory
//!   densification after ASTM D4253.
//! * [`measure`]: void ratio of the sample (exact sphere–slab–cylinder
//!   volumes), per slice and per radial shell.
//! * [`io`]: packing CSV, VTK PolyData and ImageData, TIFF stacks.
//! * [`voxel`]: voxel grids from sphere packings and segmented images.
//! * [`flow`]: the permeameter — MAC grid, wall geometry, steady Stokes
//!   (MINRES) and transient Navier–Stokes, permeability and tortuosity.
//! * [`trace`]: streamlines through the solved flow (adaptive Runge–Kutta on
//!   the staggered field), their tortuosity in 3D and in projection, and its
//!   distribution.
//! * [`clay`]: the double layer between clay platelets, their surface forces,
//!   contact and fabric, and a 2D platelet assembly.
//!
//! Units are SI everywhere inside the library. Results are deterministic:
//! the same input and seed give bit-identical output for any thread count.

pub mod clay;
pub mod couple;
pub mod dem;
pub mod error;
pub mod experiment;
pub mod flow;
pub mod interrupt;
pub mod io;
pub mod lab;
pub mod machine;
pub mod material;
pub mod measure;
pub mod models;
pub mod numerics;
pub mod psd;
pub mod rng;
pub mod trace;
pub mod voxel;

pub use error::{Error, Result};
