//! Clay (issue #4, in progress): the diffuse double layer between
//! montmorillonite platelets, the surface forces and mechanical contact of 2D
//! platelets, their fabric, and a first 2D assembly loaded by a platen.

pub mod assembly;
pub mod contact;
pub mod ddl;
pub mod fabric;
pub mod interaction;
pub mod oedometer;
pub mod permeability;
