//! Sphere discrete element method: storage, contact laws, neighbour search,
//! walls, time step and the stepping pipeline.

pub mod contact;
pub mod lanes;
pub mod neighbors;
mod pair_forces;
pub mod particles;
pub mod restitution;
pub mod timestep;
pub mod walls;
pub mod world;

pub use contact::ContactModel;
pub use particles::Particles;
pub use walls::{MouldMotion, Plate, Walls};
pub use world::{Overlaps, StepTimings, Stepper, TimeStepLimits, World, WorldParams};
