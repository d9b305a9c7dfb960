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

#[pymodule]
fn _porelab(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    m.add_function(wrap_pyfunction!(flow::permeability, m)?)?;
    m.add_function(wrap_pyfunction!(flow::packing_permeability, m)?)?;
    m.add_function(wrap_pyfunction!(flow::streamlines, m)?)?;
    m.add_function(wrap_pyfunction!(lab::pack, m)?)?;
    m.add_function(wrap_pyfunction!(lab::ddl, m)?)?;
    m.add_function(wrap_pyfunction!(lab::run, m)?)?;
    m.add_class::<flow::FlowResult>()?;
    m.add_class::<flow::StreamlineResult>()?;
    m.add_class::<lab::PackResult>()?;
    m.add_class::<lab::PackState>()?;
    Ok(())
}
