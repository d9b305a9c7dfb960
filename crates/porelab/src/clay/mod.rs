//! Clay (issue #4, in progress): the diffuse double layer between
//! montmorillonite platelets.

pub mod ddl;
