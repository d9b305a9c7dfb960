//! # porelab — a virtual soil laboratory
//!
//! porelab prepares soil samples the way a laboratory does and measures them.
//! The granular pipeline is
//!
//! ```text
//! sieve curve ─► sampled diameters ─► DEM world ─► deposition (e_max) ─► vibration (e_min) ─► packing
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
//! * [`io`]: packing CSV and VTK PolyData writers and readers.
//!
//! Units are SI everywhere inside the library. Results are deterministic:
//! the same input and seed give bit-identical output for any thread count.

pub mod clay;
pub mod dem;
pub mod error;
pub mod flow;
pub mod io;
pub mod lab;
pub mod material;
pub mod measure;
pub mod psd;
pub mod rng;
pub mod voxel;

pub use error::{Error, Result};
