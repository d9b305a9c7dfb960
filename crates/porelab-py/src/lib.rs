//! `porelab._porelab`: the native half of the Python package. It hands NumPy
//! arrays to the library and the command line's stages without copies where
//! the layout allows, runs every long call on its own thread with the GIL
//! released, polls Ctrl-C while it runs (a request stops the library's long
//! loops at their next check, see `porelab::interrupt`), and turns the
//! library's errors into Python exceptions with the command line's messages.
//! The Python layer (`python/porelab/__init__.py`) holds the documented API.
//!
//! Index order: images are `[z, y, x]` (C order, x fastest), which is the
//! library's own storage order, so a C-contiguous array is read in place.

mod convert;
mod flow;
mod lab;

use pyo3::prelude::*;

/// The experiments' defaults, from the library and the command line, for the
/// Python signatures (one place for each value).
fn defaults(py: Python<'_>) -> PyResult<Bound<'_, pyo3::types::PyDict>> {
    use porelab::clay::montmorillonite as mm;
    use porelab::experiment::flow as f;
    let water = porelab::material::Fluid::water_20c();
    let pressures: Vec<f64> = porelab_cli::clay::DEFAULT_PRESSURES_KPA
        .split(',')
        .map(|p| p.parse().expect("a number"))
        .collect();
    let d = pyo3::types::PyDict::new(py);
    d.set_item("pressure_drop_pa", f::DEFAULT_PRESSURE_DROP_PA)?;
    d.set_item("cells_per_diameter", f::DEFAULT_CELLS_PER_DIAMETER)?;
    d.set_item("density_kg_m3", water.density_kg_m3)?;
    d.set_item("viscosity_pa_s", water.viscosity_pa_s)?;
    d.set_item("ddl_pressures_kpa", pressures)?;
    d.set_item("temperature_k", mm::TEMPERATURE_K)?;
    d.set_item("dielectric", mm::WATER_DIELECTRIC)?;
    d.set_item("specific_gravity", mm::SPECIFIC_GRAVITY)?;
    d.set_item("specific_surface_m2_g", mm::SPECIFIC_SURFACE_M2_G)?;
    Ok(d)
}

#[pymodule]
fn _porelab(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    m.add("DEFAULTS", defaults(m.py())?)?;
    m.add_function(wrap_pyfunction!(flow::permeability, m)?)?;
    m.add_function(wrap_pyfunction!(flow::packing_permeability, m)?)?;
    m.add_function(wrap_pyfunction!(flow::streamlines, m)?)?;
    m.add_function(wrap_pyfunction!(lab::pack, m)?)?;
    m.add_function(wrap_pyfunction!(lab::ddl, m)?)?;
    m.add_function(wrap_pyfunction!(lab::run, m)?)?;
    m.add_function(wrap_pyfunction!(lab::rev, m)?)?;
    m.add_function(wrap_pyfunction!(lab::consolidate, m)?)?;
    m.add_function(wrap_pyfunction!(lab::couple, m)?)?;
    m.add_class::<flow::FlowResult>()?;
    m.add_class::<flow::StreamlineResult>()?;
    m.add_class::<lab::PackResult>()?;
    m.add_class::<lab::PackState>()?;
    Ok(())
}
