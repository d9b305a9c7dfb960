//! Measurements on packings: exact sphere volumes and void ratios.

pub mod bed;
pub mod void_ratio;
pub mod volume;

pub use bed::BoxBed;
pub use void_ratio::{free_surface_height, MouldSample, Shell, Slice};
