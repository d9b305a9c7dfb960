//! Clay (issue #4, in progress): the diffuse double layer between
//! montmorillonite platelets, and the surface forces between 2D platelets.

pub mod assembly;
pub mod contact;
pub mod ddl;
pub mod fabric;
pub mod interaction;
