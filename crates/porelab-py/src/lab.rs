//! The laboratory's stages through the command line's own code: the pack
//! experiment, the double-layer table and the whole SIMSOLS run, so that the
//! Python package writes the same files and says the same things.

use crate::convert::{json_to_py, run_job, to_py_err};
use numpy::{PyArray1, PyArrayMethods};
use porelab::experiment::pack::{PackConfig, PackedState};
use porelab_cli::clay::{Boundary, DdlArgs};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use std::path::{Path, PathBuf};

/// A pack experiment's configuration: a TOML file, or the same keys as a
/// JSON document (a dict from Python), checked like the file.
fn pack_config(path: Option<String>, json: Option<String>) -> anyhow::Result<(PackConfig, String)> {
    match (path, json) {
        (Some(p), _) => Ok((porelab_cli::config::load(p.as_ref())?, p)),
        (None, Some(j)) => {
            let (text, name) = dict_as_toml(&j)?;
            Ok((porelab_cli::config::parse(&text, &name)?, name))
        }
        (None, None) => Ok((
            porelab_cli::config::parse(porelab_cli::config::QUICK_TOML, "built-in quick.toml")?,
            "built-in quick.toml".into(),
        )),
    }
}

/// A command line's command that writes summary.json: `run` on its file
/// (or built-in default), `run_text` on an experiment's text.
struct Command<A> {
    run: fn(A) -> anyhow::Result<()>,
    run_text: fn(A, &str, &str) -> anyhow::Result<()>,
}

impl<A: Send> Command<A> {
    /// Runs the command with `args` (on a configuration dict, given as
    /// JSON, when there is one) as a job of `threads`; returns the
    /// summary.json it wrote in `out` and its verdict.
    fn on(
        &self,
        py: Python<'_>,
        args: A,
        json: Option<String>,
        out: &Path,
        threads: usize,
        progress: Option<Bound<'_, PyAny>>,
    ) -> PyResult<(String, Option<String>)> {
        let job = |_: &crate::convert::Progress| {
            let ran = match &json {
                Some(j) => {
                    dict_as_toml(j).and_then(|(text, name)| (self.run_text)(args, &text, &name))
                }
                None => (self.run)(args),
            };
            written_with_verdict(ran, &out.join("summary.json"))
        };
        run_job(py, threads, progress.as_ref(), job)
    }
}

/// A configuration dict (given as JSON) as TOML text, and its name in messages.
fn dict_as_toml(json: &str) -> anyhow::Result<(String, String)> {
    let value: serde_json::Value = serde_json::from_str(json)?;
    let text = toml::to_string(&value).map_err(|e| {
        anyhow::anyhow!("the configuration dict: {e} (values must be numbers, strings, booleans, lists or dicts; None has no TOML form)")
    })?;
    Ok((text, "the configuration dict".to_string()))
}

/// One prepared state of a pack: the spheres and the sample's void ratio.
#[pyclass(frozen, module = "porelab._porelab")]
pub struct PackState {
    name: &'static str,
    positions: Vec<f64>,
    radii: Vec<f64>,
    void_ratio: f64,
    height_m: f64,
    coordination_number: f64,
    mould_diameter_m: f64,
}

impl PackState {
    fn new(s: &PackedState, mould_radius: f64) -> Self {
        PackState {
            name: s.name,
            positions: s
                .world
                .particles
                .pos
                .iter()
                .flat_map(|p| p.to_array())
                .collect(),
            radii: s.world.particles.radius.clone(),
            void_ratio: s.sample(mould_radius).void_ratio(),
            height_m: s.z_top,
            coordination_number: s.coordination_number(),
            mould_diameter_m: 2.0 * mould_radius,
        }
    }
}

#[pymethods]
impl PackState {
    /// "loose" or "dense".
    #[getter]
    fn name(&self) -> &'static str {
        self.name
    }
    /// Sphere centres (m), shape (N, 3), columns (x, y, z); the mould axis is
    /// z, its base at z = 0.
    #[getter]
    fn positions<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        Ok(PyArray1::from_slice(py, &self.positions)
            .reshape([self.radii.len(), 3])?
            .into_any())
    }
    /// Sphere radii (m), shape (N,).
    #[getter]
    fn radii<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_slice(py, &self.radii)
    }
    /// Void ratio of the sample in its mould (exact sphere–slab volumes).
    #[getter]
    fn void_ratio(&self) -> f64 {
        self.void_ratio
    }
    /// Porosity n = e / (1 + e).
    #[getter]
    fn porosity(&self) -> f64 {
        self.void_ratio / (1.0 + self.void_ratio)
    }
    /// Sample height (m): the mean free surface (loose) or the plate (dense).
    #[getter]
    fn height_m(&self) -> f64 {
        self.height_m
    }
    /// Mean sphere–sphere contacts per sphere.
    #[getter]
    fn coordination_number(&self) -> f64 {
        self.coordination_number
    }
    /// Inner diameter of the mould (m).
    #[getter]
    fn mould_diameter_m(&self) -> f64 {
        self.mould_diameter_m
    }
    fn __len__(&self) -> usize {
        self.radii.len()
    }
    fn __repr__(&self) -> String {
        format!(
            "PackState('{}', {} spheres, void_ratio={:.4}, height_m={:.4e})",
            self.name,
            self.radii.len(),
            self.void_ratio,
            self.height_m
        )
    }
}

/// A finished pack experiment.
#[pyclass(frozen, module = "porelab._porelab")]
pub struct PackResult {
    summary_json: String,
    #[pyo3(get)]
    loose: Py<PackState>,
    #[pyo3(get)]
    dense: Option<Py<PackState>>,
    /// Why the sample did not come to rest in the time limits, or None.
    #[pyo3(get)]
    not_at_rest: Option<String>,
    #[pyo3(get)]
    out: String,
}

#[pymethods]
impl PackResult {
    /// The summary as a dict: the keys of the command line's summary.json.
    fn to_dict<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        json_to_py(py, &self.summary_json)
    }
    fn __repr__(&self) -> String {
        let dense = match &self.dense {
            Some(d) => d.get().__repr__(),
            None => "None".into(),
        };
        format!(
            "PackResult(loose={}, dense={}, out='{}')",
            self.loose.get().__repr__(),
            dense,
            self.out
        )
    }
}

/// Runs the pack experiment (see `porelab.pack`).
#[pyfunction]
#[pyo3(signature = (config_path, config_json, out, loose_only=false, vibration_s=None, threads=0, progress=None, resume=false))]
#[allow(clippy::too_many_arguments)]
pub fn pack(
    py: Python<'_>,
    config_path: Option<String>,
    config_json: Option<String>,
    out: String,
    loose_only: bool,
    vibration_s: Option<f64>,
    threads: usize,
    progress: Option<Bound<'_, PyAny>>,
    resume: bool,
) -> PyResult<PackResult> {
    let job = |_: &crate::convert::Progress| {
        let (mut cfg, file) = pack_config(config_path, config_json)?;
        if let Some(t) = vibration_s {
            cfg.vibration.duration_s = t;
        }
        let out_dir = PathBuf::from(&out);
        porelab_cli::prepare_out_dir(&out_dir)?;
        let o = porelab_cli::pack::execute_states(
            &cfg,
            &file,
            &out_dir,
            true,
            loose_only,
            &porelab_cli::pack::Checkpoints {
                resume,
                ..Default::default()
            },
        )?;
        let radius = 0.5 * o.summary.container_diameter_m;
        let mut summary = serde_json::to_value(&o.summary)?;
        porelab_cli::provenance(&mut summary);
        let summary = serde_json::to_string(&summary)?;
        let not_at_rest = o.summary.not_at_rest();
        let loose = PackState::new(&o.loose, radius);
        let dense = o.dense.as_ref().map(|d| PackState::new(d, radius));
        anyhow::Ok((summary, loose, dense, not_at_rest))
    };
    let (summary_json, loose, dense, not_at_rest) = run_job(py, threads, progress.as_ref(), job)?;
    Ok(PackResult {
        summary_json,
        loose: Py::new(py, loose)?,
        dense: dense.map(|d| Py::new(py, d)).transpose()?,
        not_at_rest,
        out,
    })
}

/// The double-layer table (see `porelab.ddl`), as JSON text.
#[pyfunction]
#[pyo3(signature = (salt_molar, valence, surface_charge, surface_potential_mv, boundary, specific_surface, pressures_kpa, temperature_k, dielectric, specific_gravity))]
#[allow(clippy::too_many_arguments)]
pub fn ddl<'py>(
    py: Python<'py>,
    salt_molar: f64,
    valence: u32,
    surface_charge: Option<f64>,
    surface_potential_mv: Option<f64>,
    boundary: &str,
    specific_surface: f64,
    pressures_kpa: Vec<f64>,
    temperature_k: f64,
    dielectric: f64,
    specific_gravity: f64,
) -> PyResult<Bound<'py, PyAny>> {
    let boundary = match boundary {
        "charge" => Boundary::Charge,
        "potential" => Boundary::Potential,
        _ => {
            return Err(PyValueError::new_err(format!(
                "boundary = {boundary:?}: must be \"charge\" (constant surface charge during the \
                 approach) or \"potential\" (constant surface potential)"
            )))
        }
    };
    if surface_charge.is_some() == surface_potential_mv.is_some() {
        return Err(PyValueError::new_err(
            "give exactly one of surface_charge (C/m²) and surface_potential_mv (mV)",
        ));
    }
    let args = DdlArgs {
        salt_molar,
        valence,
        surface_charge,
        surface_potential_mv,
        boundary,
        specific_surface,
        pressures_kpa,
        temperature_k,
        dielectric,
        specific_gravity,
        json: None,
    };
    let table = porelab_cli::clay::ddl_table(&args).map_err(to_py_err)?;
    let text = serde_json::to_string(&table).map_err(|e| to_py_err(e.into()))?;
    json_to_py(py, &text)
}

/// Runs the whole experiment (see `porelab.run`); returns the report as JSON
/// text and, when a stage ended out of equilibrium or unconverged, why.
#[pyfunction]
#[pyo3(signature = (config, out, resume=false, resolution_study=false, threads=0, progress=None))]
pub fn run(
    py: Python<'_>,
    config: Option<String>,
    out: String,
    resume: bool,
    resolution_study: bool,
    threads: usize,
    progress: Option<Bound<'_, PyAny>>,
) -> PyResult<(String, Option<String>)> {
    let out_dir = PathBuf::from(&out);
    let job = |_: &crate::convert::Progress| {
        let args = porelab_cli::run::RunArgs {
            config: config.map(PathBuf::from),
            out: out_dir.clone(),
            resume,
            resolution_study,
            threads,
            quiet: true,
        };
        written_with_verdict(porelab_cli::run::run(args), &out_dir.join("report.json"))
    };
    run_job(py, threads, progress.as_ref(), job)
}

/// The JSON text a finished command wrote at `path`, and why the command
/// fell short of its criterion (its [`porelab_cli::NotConverged`]), if it
/// did; any other error is the call's.
fn written_with_verdict(
    outcome: anyhow::Result<()>,
    path: &std::path::Path,
) -> anyhow::Result<(String, Option<String>)> {
    let verdict = match outcome {
        Ok(()) => None,
        Err(e) => match e.downcast_ref::<porelab_cli::NotConverged>() {
            Some(n) => Some(n.0.clone()),
            None => return Err(e),
        },
    };
    let text =
        std::fs::read_to_string(path).map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))?;
    Ok((text, verdict))
}

/// Runs the REV study (see `porelab.rev`); returns rev.json as JSON text
/// and, when a mould or cube did not reach its criterion, why.
#[pyfunction]
#[pyo3(signature = (config, out, only=None, resume=false, threads=0, progress=None))]
pub fn rev(
    py: Python<'_>,
    config: Option<String>,
    out: String,
    only: Option<Vec<String>>,
    resume: bool,
    threads: usize,
    progress: Option<Bound<'_, PyAny>>,
) -> PyResult<(String, Option<String>)> {
    let only = only
        .map(|names| {
            names
                .iter()
                .map(|n| porelab_cli::rev::Part::named(n))
                .collect::<anyhow::Result<Vec<_>>>()
        })
        .transpose()
        .map_err(to_py_err)?;
    let out_dir = PathBuf::from(&out);
    let job = |_: &crate::convert::Progress| {
        let args = porelab_cli::rev::RevArgs {
            config: config.map(PathBuf::from),
            out: out_dir.clone(),
            only,
            resume,
            threads,
            quiet: true,
        };
        written_with_verdict(porelab_cli::rev::run(args), &out_dir.join("rev.json"))
    };
    run_job(py, threads, progress.as_ref(), job)
}

/// `porelab clay consolidate`: the summary.json text and the verdict of a
/// test out of equilibrium (None when every step reached it).
#[pyfunction]
#[pyo3(signature = (config_path, config_json, out, resume=false, threads=0, progress=None))]
pub fn consolidate(
    py: Python<'_>,
    config_path: Option<String>,
    config_json: Option<String>,
    out: String,
    resume: bool,
    threads: usize,
    progress: Option<Bound<'_, PyAny>>,
) -> PyResult<(String, Option<String>)> {
    let args = porelab_cli::consolidate::ConsolidateArgs {
        config: config_path.map(PathBuf::from),
        out: PathBuf::from(&out),
        resume,
        checkpoint_interval_s: porelab_cli::consolidate::CHECKPOINT_INTERVAL_S,
        threads,
        quiet: true,
    };
    let command = Command {
        run: porelab_cli::consolidate::run,
        run_text: porelab_cli::consolidate::run_text,
    };
    command.on(py, args, config_json, Path::new(&out), threads, progress)
}

/// `porelab couple`: the summary.json text and the verdict of a bed not at
/// rest (None when it came to rest, or has no bed).
#[pyfunction]
#[pyo3(signature = (config_path, config_json, out, duration_s=None, resume=false, threads=0, progress=None))]
#[allow(clippy::too_many_arguments)]
pub fn couple(
    py: Python<'_>,
    config_path: Option<String>,
    config_json: Option<String>,
    out: String,
    duration_s: Option<f64>,
    resume: bool,
    threads: usize,
    progress: Option<Bound<'_, PyAny>>,
) -> PyResult<(String, Option<String>)> {
    let args = porelab_cli::couple::CoupleArgs {
        config: config_path.map(PathBuf::from),
        out: PathBuf::from(&out),
        duration_s,
        resume,
        threads,
        quiet: true,
    };
    let command = Command {
        run: porelab_cli::couple::run,
        run_text: porelab_cli::couple::run_text,
    };
    command.on(py, args, config_json, Path::new(&out), threads, progress)
}
