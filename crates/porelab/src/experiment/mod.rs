//! The experiments, as stages: a serde configuration as a person writes it
//! (units in the key names, unknown keys rejected, defaults in one place) is
//! resolved to SI, run on state the caller owns with progress reported through
//! callbacks, and answered by a typed, serialisable report. The command line,
//! the benchmarks and any other front end call these; none re-implements a
//! stage, a default or a derived measure.
//!
//! * [`pack`]: deposition (e_max) and vibration (e_min) of a granular sample.
//! * [`flow`]: the permeameter or a periodic cell on a packing or an image.
//! * [`clay`]: the oedometer test of a 2D montmorillonite platelet assembly.
//! * [`run`]: the SIMSOLS experiment end to end, with its Table 1 report.
//! * [`rev`]: the representative elementary volume (slices, moulds, cubes).
//! * [`couple`]: DEM spheres settling through a resolved fluid.

pub mod clay;
pub mod couple;
pub mod flow;
pub mod pack;
pub mod rev;
pub mod run;
