//! The permeameter and the streamlines on NumPy images.

use crate::convert::{json_to_py, run_job, to_py_err};
use numpy::{
    Element, PyArray1, PyArrayMethods, PyReadonlyArray1, PyReadonlyArray2, PyReadonlyArrayDyn,
    PyUntypedArrayMethods,
};
use porelab::experiment::flow::{self as flow_exp, FlowConfig, FlowInput, Solver};
use porelab::flow::geometry::ImageWalls;
use porelab::flow::permeameter::{image_layout, FlowSetup, Measurement, Mode};
use porelab::flow::solution::FlowField;
use porelab::flow::stokes::KrylovStorage;
use porelab::material::Fluid;
use porelab::trace::{self, Fate, Seeding, TraceParams};
use porelab::voxel::VoxelGrid;
use pyo3::exceptions::{PyTypeError, PyValueError};
use pyo3::prelude::*;
use rayon::prelude::*;
use std::sync::OnceLock;
use std::time::Instant;

/// How a voxel value becomes a solid fraction, or why it cannot.
trait Voxel: Element + Copy + Send + Sync {
    /// The solid fraction of a binary image (staircase walls).
    fn binary(self) -> Result<f32, String>;
    /// The solid fraction of a partial-volume image.
    fn fraction(self) -> Result<f32, String>;
}

impl Voxel for bool {
    fn binary(self) -> Result<f32, String> {
        Ok(f32::from(self))
    }
    fn fraction(self) -> Result<f32, String> {
        Ok(f32::from(self))
    }
}

/// Integers: 0 is pore, anything else solid (as the command line reads a raw
/// image); as grey levels, a full-scale fraction for 8 and 16 bits.
macro_rules! integer_voxel {
    ($($t:ty => $full:expr),*) => {$(
        impl Voxel for $t {
            fn binary(self) -> Result<f32, String> {
                Ok(f32::from(u8::from(self != 0)))
            }
            fn fraction(self) -> Result<f32, String> {
                match $full {
                    Some(full) => Ok((self as f64 / full) as f32),
                    None => Err(format!(
                        "{} grey levels have no full scale: give uint8 (v/255), uint16 (v/65535) \
                         or floating-point solid fractions in [0, 1]",
                        stringify!($t)
                    )),
                }
            }
        }
    )*};
}
integer_voxel!(u8 => Some(255.0), u16 => Some(65535.0), u32 => None::<f64>, u64 => None::<f64>,
    i8 => None::<f64>, i16 => None::<f64>, i32 => None::<f64>, i64 => None::<f64>);

macro_rules! float_voxel {
    ($($t:ty),*) => {$(
        impl Voxel for $t {
            fn binary(self) -> Result<f32, String> {
                if self == 0.0 || self == 1.0 {
                    Ok(self as f32)
                } else if self.is_nan() {
                    Err("NaN: a voxel is 0 (pore) or 1 (solid), or a solid fraction in [0, 1]".into())
                } else {
                    Err(format!(
                        "{self} in a binary image: a floating-point image with values other than \
                         0 and 1 holds solid fractions; pass walls=\"partial_volume\""
                    ))
                }
            }
            fn fraction(self) -> Result<f32, String> {
                if (0.0..=1.0).contains(&self) {
                    Ok(self as f32)
                } else {
                    Err(format!("{self}: a solid fraction must lie in [0, 1] (NaN is not one)"))
                }
            }
        }
    )*};
}
float_voxel!(f32, f64);

/// `[nx, ny, nz]` of a `[z, y, x]` shape.
fn dims_of(shape: &[usize]) -> PyResult<[usize; 3]> {
    if shape.len() != 3 {
        return Err(PyValueError::new_err(format!(
            "image: a 3D array indexed [z, y, x] is needed, this one has {} dimension{} (shape {:?}); \
             a 2D slice im2 can be given as im2[None] with periodic=True",
            shape.len(),
            if shape.len() == 1 { "" } else { "s" },
            shape
        )));
    }
    if shape.contains(&0) {
        return Err(PyValueError::new_err(format!(
            "image: the array is empty (shape {shape:?}); every dimension needs at least one voxel"
        )));
    }
    Ok([shape[2], shape[1], shape[0]])
}

/// The solid fractions of `a`, x fastest: read in place when C-contiguous,
/// in index order otherwise.
fn fractions_of<T: Voxel>(
    a: PyReadonlyArrayDyn<'_, T>,
    partial: bool,
) -> PyResult<([usize; 3], Vec<f32>)> {
    let dims = dims_of(a.shape())?;
    let convert = |v: T| if partial { v.fraction() } else { v.binary() };
    let solid: Vec<f32> = match a.as_slice() {
        Ok(s) => s
            .par_iter()
            .map(|&v| convert(v).unwrap_or(f32::NAN))
            .collect(),
        Err(_) => a
            .as_array()
            .iter()
            .map(|&v| convert(v).unwrap_or(f32::NAN))
            .collect(),
    };
    if let Some(m) = solid.iter().position(|f| f.is_nan()) {
        let value = a
            .as_array()
            .iter()
            .nth(m)
            .copied()
            .expect("an index inside the array");
        let (nx, ny) = (dims[0], dims[1]);
        let why = convert(value)
            .err()
            .unwrap_or_else(|| "not a number".into());
        return Err(PyValueError::new_err(format!(
            "image[{}, {}, {}] = {why}",
            m / (nx * ny),
            (m / nx) % ny,
            m % nx
        )));
    }
    Ok((dims, solid))
}

/// The solid fractions of an image of any accepted dtype.
fn image_fractions(image: &Bound<'_, PyAny>, partial: bool) -> PyResult<([usize; 3], Vec<f32>)> {
    macro_rules! try_dtype {
        ($($t:ty),*) => {$(
            if let Ok(a) = image.extract::<PyReadonlyArrayDyn<'_, $t>>() {
                return fractions_of(a, partial);
            }
        )*};
    }
    try_dtype!(bool, u8, f32, f64, u16, i8, i16, i32, i64, u32, u64);
    let what = match image.getattr("dtype") {
        Ok(d) => format!("a NumPy array of dtype {d}"),
        Err(_) => format!("a {}", image.get_type().name()?),
    };
    Err(PyTypeError::new_err(format!(
        "image: {what}; give a NumPy array of bool or uint8 (True/nonzero = solid), of another \
         integer type, or of float32/float64 solid fractions"
    )))
}

fn walls_of(walls: &str) -> PyResult<ImageWalls> {
    match walls {
        "staircase" => Ok(ImageWalls::Staircase),
        "partial_volume" | "partial-volume" => Ok(ImageWalls::PartialVolume),
        _ => Err(PyValueError::new_err(format!(
            "walls = {walls:?}: must be \"staircase\" (binary, walls on the voxel faces) or \
             \"partial_volume\" (grey levels are solid fractions, walls inside the voxels)"
        ))),
    }
}

fn solver_of(solver: &str) -> PyResult<Solver> {
    match solver {
        "stokes" => Ok(Solver::Stokes),
        "navier_stokes" | "navier-stokes" => Ok(Solver::NavierStokes),
        _ => Err(PyValueError::new_err(format!(
            "solver = {solver:?}: must be \"stokes\" (steady, Re → 0) or \"navier_stokes\" \
             (transient, with inertia)"
        ))),
    }
}

/// A solved permeameter or periodic cell on an image.
#[pyclass(frozen, module = "porelab._porelab")]
pub struct FlowResult {
    setup: FlowSetup,
    field: FlowField,
    summary_json: String,
    converged: bool,
    iterations: usize,
    residual: f64,
    measurement: Measurement,
    impermeable: Option<String>,
    /// Voxels of the image along x, y, z and its first cell in the grid.
    image_dims: [usize; 3],
    offset: [usize; 3],
    velocity: OnceLock<Py<PyAny>>,
    pressure: OnceLock<Py<PyAny>>,
}

/// The arguments of a flow call, as the Python layer passes them (every key
/// present; None where the experiment's default holds).
#[derive(FromPyObject)]
#[pyo3(from_item_all)]
pub struct FlowArgs {
    voxel_size: Option<f64>,
    cells_per_diameter: Option<f64>,
    box_m: Option<[f64; 3]>,
    mould_diameter_m: Option<f64>,
    axis: usize,
    periodic: bool,
    walls: String,
    pressure_drop_pa: f64,
    body_force_n_m3: Option<f64>,
    viscosity_pa_s: f64,
    density_kg_m3: f64,
    solver: String,
    tolerance: Option<f64>,
    max_iterations: Option<usize>,
    reservoir_cells: Option<usize>,
    krylov_storage: String,
}

/// The flow experiment of `args` on `input`.
fn flow_config(args: &FlowArgs, input: FlowInput) -> PyResult<FlowConfig> {
    let mut cfg = FlowConfig::new(input);
    cfg.voxel_size_m = args.voxel_size;
    if let Some(c) = args.cells_per_diameter {
        cfg.cells_per_diameter = c;
    }
    cfg.box_m = args.box_m;
    cfg.mould_diameter_m = args.mould_diameter_m;
    cfg.axis = args.axis;
    cfg.periodic = args.periodic;
    cfg.pressure_drop_pa = args.pressure_drop_pa;
    cfg.body_force_n_m3 = args.body_force_n_m3;
    cfg.fluid = Fluid {
        density_kg_m3: args.density_kg_m3,
        viscosity_pa_s: args.viscosity_pa_s,
    };
    cfg.solver = solver_of(&args.solver)?;
    cfg.tolerance = args.tolerance;
    cfg.max_iterations = args.max_iterations;
    cfg.reservoir_cells = args.reservoir_cells;
    cfg.krylov_storage = match args.krylov_storage.as_str() {
        "auto" => KrylovStorage::Auto,
        "f64" => KrylovStorage::F64,
        "f32" => KrylovStorage::F32,
        other => {
            return Err(PyValueError::new_err(format!(
                "krylov_storage = {other:?}: must be \"auto\" (the default: f32 where the \
                 tolerance is at least 1e-6, f64 for a tighter one), \"f64\" or \"f32\" (the \
                 solver's work vectors in single precision: 96 bytes per cell less)"
            )))
        }
    };
    Ok(cfg)
}

/// Prepares (`prepare`) and solves `cfg` on the worker thread; `view` gives
/// the voxels the result's arrays cover (their count and first grid cell).
fn solve_flow(
    py: Python<'_>,
    cfg: FlowConfig,
    threads: usize,
    progress: Option<Bound<'_, PyAny>>,
    prepare: impl FnOnce(&FlowConfig) -> porelab::Result<porelab::experiment::flow::Prepared> + Send,
    view: impl FnOnce(&FlowConfig, &FlowSetup) -> ([usize; 3], [usize; 3]) + Send,
) -> PyResult<FlowResult> {
    let start = Instant::now();
    let job = |p: &crate::convert::Progress| -> anyhow::Result<FlowResult> {
        let prepared = prepare(&cfg)?;
        let setup_s = start.elapsed().as_secs_f64();
        let solved = flow_exp::solve(&cfg, &prepared.setup, &mut |r| {
            p.report(serde_json::json!({
                "stage": "flow",
                "iteration": r.iteration,
                "residual": r.residual,
                "darcy_velocity_m_s": r.flux_m_s,
            }))
        })?;
        let summary =
            porelab_cli::flow::summary_document(&cfg, &prepared, &solved, setup_s, start)?;
        let (image_dims, offset) = view(&cfg, &prepared.setup);
        Ok(FlowResult {
            summary_json: serde_json::to_string(&summary)?,
            converged: solved.info.converged,
            iterations: solved.info.iterations,
            residual: solved.info.residual,
            measurement: solved.measurement,
            impermeable: solved.impermeable,
            setup: prepared.setup,
            field: solved.field,
            image_dims,
            offset,
            velocity: OnceLock::new(),
            pressure: OnceLock::new(),
        })
    };
    run_job(py, threads, progress.as_ref(), job)
}

/// Solves the flow through `image` (see `porelab.permeability`).
#[pyfunction]
#[pyo3(signature = (image, args, threads=0, progress=None))]
pub fn permeability(
    py: Python<'_>,
    image: &Bound<'_, PyAny>,
    args: FlowArgs,
    threads: usize,
    progress: Option<Bound<'_, PyAny>>,
) -> PyResult<FlowResult> {
    let walls = walls_of(&args.walls)?;
    let shape: Vec<usize> = image.getattr("shape")?.extract()?;
    let dims = dims_of(&shape)?;
    let h = args.voxel_size.unwrap_or(f64::NAN);
    let cfg = flow_config(
        &args,
        FlowInput::Image {
            path: "<NumPy array>".into(),
            dims: Some(dims),
            walls,
        },
    )?;
    // The grid's memory is checked before the image is converted: a job too
    // large for this machine is refused before anything is allocated.
    cfg.image_estimate(dims, h)
        .map_err(|e| to_py_err(e.into()))?;
    let (_, solid) = image_fractions(image, walls == ImageWalls::PartialVolume)?;
    let grid = VoxelGrid {
        dims,
        voxel_size: h,
        origin: glam::DVec3::ZERO,
        solid,
    };
    solve_flow(
        py,
        cfg,
        threads,
        progress,
        |cfg| cfg.prepare_grid(grid, walls, "the array", &mut |_| {}),
        |cfg, setup| {
            let offset = if cfg.periodic {
                [0; 3]
            } else {
                image_layout(dims, cfg.axis, setup.sample_planes[0], cfg.image_sides()).1
            };
            (dims, offset)
        },
    )
}

/// Solves the flow through a sphere packing (see `porelab.packing_permeability`):
/// `positions` (N, 3) and `radii` (N,) in m; `pack_mould_m` the pack's own
/// mould diameter, when it came from `porelab.pack`.
#[pyfunction]
#[pyo3(signature = (positions, radii, pack_mould_m, args, threads=0, progress=None))]
pub fn packing_permeability(
    py: Python<'_>,
    positions: PyReadonlyArray2<'_, f64>,
    radii: PyReadonlyArray1<'_, f64>,
    pack_mould_m: Option<f64>,
    args: FlowArgs,
    threads: usize,
    progress: Option<Bound<'_, PyAny>>,
) -> PyResult<FlowResult> {
    let shape = positions.shape();
    if shape.len() != 2 || shape[1] != 3 {
        return Err(PyValueError::new_err(format!(
            "positions: an (N, 3) array of sphere centres (x, y, z) in m is needed, not shape {shape:?}"
        )));
    }
    let pos: Vec<glam::DVec3> = positions
        .as_array()
        .rows()
        .into_iter()
        .map(|r| glam::DVec3::new(r[0], r[1], r[2]))
        .collect();
    let radii: Vec<f64> = radii.as_array().iter().copied().collect();
    let cfg = flow_config(
        &args,
        FlowInput::Packing {
            path: "<NumPy arrays>".into(),
        },
    )?;
    solve_flow(
        py,
        cfg,
        threads,
        progress,
        |cfg| cfg.prepare_spheres(&pos, &radii, pack_mould_m, "the arrays", &mut |_| {}),
        |_, setup| (setup.grid.dims, [0; 3]),
    )
}

impl FlowResult {
    /// Grid index of image voxel (i, j, k).
    fn grid_index(&self, i: usize, j: usize, k: usize) -> usize {
        let g = self.setup.grid.dims;
        let o = self.offset;
        (i + o[0]) + g[0] * ((j + o[1]) + g[1] * (k + o[2]))
    }

    /// One value per image voxel, `[z, y, x]` order, `per` values each.
    fn image_array<'py>(
        &self,
        py: Python<'py>,
        per: usize,
        value: impl Fn(usize, &mut [f64]) + Sync,
    ) -> PyResult<Bound<'py, PyAny>> {
        let [nx, ny, nz] = self.image_dims;
        let mut out = vec![0.0f64; nx * ny * nz * per];
        out.par_chunks_mut(nx * ny * per)
            .enumerate()
            .for_each(|(k, plane)| {
                for j in 0..ny {
                    for i in 0..nx {
                        let at = (i + nx * j) * per;
                        value(self.grid_index(i, j, k), &mut plane[at..at + per]);
                    }
                }
            });
        let flat = PyArray1::from_vec(py, out);
        let shape: Vec<usize> = if per == 1 {
            vec![nz, ny, nx]
        } else {
            vec![nz, ny, nx, per]
        };
        let a = flat.reshape(shape)?;
        Ok(a.into_any())
    }
}

#[pymethods]
impl FlowResult {
    /// Intrinsic permeability k (m²).
    #[getter]
    fn permeability_m2(&self) -> f64 {
        self.measurement.permeability_m2
    }
    /// Darcy hydraulic conductivity K = k ρ g / μ (m/s).
    #[getter]
    fn hydraulic_conductivity_m_s(&self) -> f64 {
        self.measurement.hydraulic_conductivity_m_s
    }
    /// SIMSOLS convention K_s = K / n (m/s).
    #[getter]
    fn hydraulic_conductivity_seepage_convention_m_s(&self) -> f64 {
        self.measurement
            .hydraulic_conductivity_seepage_convention_m_s
    }
    /// Superficial (Darcy) velocity q = Q / A (m/s).
    #[getter]
    fn darcy_velocity_m_s(&self) -> f64 {
        self.measurement.darcy_velocity_m_s
    }
    /// Porosity of the image.
    #[getter]
    fn porosity(&self) -> f64 {
        self.measurement.porosity
    }
    /// Void ratio e = n / (1 − n).
    #[getter]
    fn void_ratio(&self) -> f64 {
        self.measurement.void_ratio
    }
    /// Σ|u| / Σ u_axis over the cell-centred velocities of the sample.
    #[getter]
    fn hydraulic_tortuosity(&self) -> f64 {
        self.measurement.hydraulic_tortuosity
    }
    /// Re = ρ q ℓ / μ.
    #[getter]
    fn reynolds_number(&self) -> f64 {
        self.measurement.reynolds_number
    }
    /// Pressure drop across the sample (Pa); in a periodic cell f L.
    #[getter]
    fn pressure_drop_pa(&self) -> f64 {
        self.measurement.pressure_drop_pa
    }
    /// Whether the solver met its steady criterion.
    #[getter]
    fn converged(&self) -> bool {
        self.converged
    }
    /// Iterations (Stokes) or time steps (Navier–Stokes).
    #[getter]
    fn iterations(&self) -> usize {
        self.iterations
    }
    /// The solver's last relative residual.
    #[getter]
    fn residual(&self) -> f64 {
        self.residual
    }
    /// Why the sample is impermeable (k = 0, no solve), or None.
    #[getter]
    fn impermeable_reason(&self) -> Option<String> {
        self.impermeable.clone()
    }
    /// Cell-centred velocity (m/s), shape (nz, ny, nx, 3): the components
    /// (u_x, u_y, u_z) of every image voxel, 0 in the solid. Built once, on
    /// first access.
    #[getter]
    fn velocity(&self, py: Python<'_>) -> PyResult<Py<PyAny>> {
        if let Some(v) = self.velocity.get() {
            return Ok(v.clone_ref(py));
        }
        let a = self.image_array(py, 3, |m, out| {
            out.copy_from_slice(&self.field.cell_velocity(m));
        })?;
        Ok(self.velocity.get_or_init(|| a.unbind()).clone_ref(py))
    }
    /// Pressure at the voxel centres (Pa), shape (nz, ny, nx). In the
    /// permeameter the physical pressure; in a periodic cell its periodic part
    /// (the mean gradient is the body force, along the axis).
    #[getter]
    fn pressure(&self, py: Python<'_>) -> PyResult<Py<PyAny>> {
        if let Some(v) = self.pressure.get() {
            return Ok(v.clone_ref(py));
        }
        let a = self.image_array(py, 1, |m, out| out[0] = self.field.p[m])?;
        Ok(self.pressure.get_or_init(|| a.unbind()).clone_ref(py))
    }
    /// "permeameter" or "periodic".
    #[getter]
    fn mode(&self) -> &'static str {
        match self.setup.mode {
            Mode::Periodic => "periodic",
            Mode::Permeameter => "permeameter",
        }
    }
    /// The summary as JSON text: the keys of the command line's summary.json.
    #[getter]
    fn summary_json(&self) -> &str {
        &self.summary_json
    }
    /// The summary as a dict, with the keys of the command line's
    /// summary.json.
    fn to_dict<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        json_to_py(py, &self.summary_json)
    }
    fn __repr__(&self) -> String {
        format!(
            "FlowResult(permeability_m2={:.6e}, porosity={:.4}, hydraulic_tortuosity={:.4}, \
             converged={}, iterations={}, mode='{}')",
            self.measurement.permeability_m2,
            self.measurement.porosity,
            self.measurement.hydraulic_tortuosity,
            if self.converged { "True" } else { "False" },
            self.iterations,
            self.mode()
        )
    }
}

/// Streamlines through a solved flow.
#[pyclass(frozen, module = "porelab._porelab")]
pub struct StreamlineResult {
    report_json: String,
    lines: Vec<trace::Streamline>,
    sample_length_m: f64,
    lateral: [usize; 2],
}

/// The tracer's parameters, with the Python names in messages.
fn trace_params(n: usize, seeding: &str, tolerance_cells: f64) -> PyResult<TraceParams> {
    let params = TraceParams {
        seeds: n,
        seeding: match seeding {
            "uniform" => Seeding::Uniform,
            "flux_weighted" | "flux-weighted" => Seeding::FluxWeighted,
            _ => {
                return Err(PyValueError::new_err(format!(
                    "seeding = {seeding:?}: must be \"uniform\" (a square grid on the inlet) or \
                     \"flux_weighted\" (seed density proportional to the inlet flux)"
                )))
            }
        },
        tolerance_cells,
        ..TraceParams::default()
    };
    params.validate().map_err(|e| {
        PyValueError::new_err(
            e.to_string()
                .replace("trace.seeds", "n")
                .replace("trace.tolerance_cells", "tolerance_cells"),
        )
    })?;
    Ok(params)
}

/// The library's refusal to trace a flow (`not_traceable`), as the call's
/// `ValueError`.
fn untraceable(impermeable: Option<&str>, converged: bool) -> PyResult<()> {
    match flow_exp::not_traceable(impermeable, converged) {
        Some(why) => Err(PyValueError::new_err(format!(
            "streamlines not traced: {why}"
        ))),
        None => Ok(()),
    }
}

/// Traces the streamlines of `params` through `view`, reporting progress to `p`.
fn trace_lines(
    view: &trace::FieldView,
    passage: &trace::Passage,
    params: &TraceParams,
    keep_points: bool,
    p: &crate::convert::Progress,
) -> anyhow::Result<StreamlineResult> {
    let seeds = trace::seeds(view, passage, params)?;
    let est = trace::estimate(seeds.points.len(), passage.length_m / view.h, keep_points);
    est.fits(0.0, "the trace")?;
    let (lines, report) = trace::trace_all(
        view,
        passage,
        params,
        &seeds,
        keep_points,
        &mut |d, total| {
            p.report(serde_json::json!({
                "stage": "streamlines",
                "done": d,
                "total": total,
            }))
        },
    )?;
    Ok(StreamlineResult {
        report_json: serde_json::to_string(&porelab_cli::trace::trace_document(&report))?,
        sample_length_m: passage.length_m,
        lateral: passage.lateral(),
        lines,
    })
}

/// Traces `n` streamlines (see `porelab.streamlines`) through `result`: a
/// `FlowResult`, or the folder of a finished `porelab flow` (its
/// flow_field.bin and summary.json), as `porelab trace` reads it.
#[pyfunction]
#[pyo3(signature = (result, n, seeding, tolerance_cells, keep_points, threads=0, progress=None))]
#[allow(clippy::too_many_arguments)]
pub fn streamlines(
    py: Python<'_>,
    result: &Bound<'_, PyAny>,
    n: usize,
    seeding: &str,
    tolerance_cells: f64,
    keep_points: bool,
    threads: usize,
    progress: Option<Bound<'_, PyAny>>,
) -> PyResult<StreamlineResult> {
    if let Ok(r) = result.cast::<FlowResult>() {
        let r = r.get();
        untraceable(r.impermeable.as_deref(), r.converged)?;
        let params = trace_params(n, seeding, tolerance_cells)?;
        let job = |p: &crate::convert::Progress| {
            let (view, passage) = trace::passage_of(&r.setup, &r.field)?;
            trace_lines(&view, &passage, &params, keep_points, p)
        };
        return run_job(py, threads, progress.as_ref(), job);
    }
    let folder: std::path::PathBuf = result.extract().map_err(|_| {
        PyTypeError::new_err(
            "result: give the FlowResult of porelab.permeability, or the folder of a porelab flow",
        )
    })?;
    let summary = porelab_cli::config::read_json(&folder.join("summary.json")).map_err(|e| {
        PyValueError::new_err(format!(
            "{}: not the folder of a finished porelab flow (its summary.json, written last: {e:#})",
            folder.display()
        ))
    })?;
    let reason = summary["impermeable_reason"]
        .as_str()
        .unwrap_or("no connected pore path");
    // Only a summary that says so is a converged flow.
    untraceable(
        (summary["impermeable"] == true).then_some(reason),
        summary["converged"] == true,
    )?;
    let params = trace_params(n, seeding, tolerance_cells)?;
    let path = folder.join("flow_field.bin");
    let job = |p: &crate::convert::Progress| {
        // The field and the paths must fit before the field is read.
        porelab::io::flow_field::trace_estimate(&path, n)?;
        let field = porelab::io::flow_field::read(&path)?;
        let (view, passage) = field
            .view()
            .map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))?;
        trace_lines(&view, &passage, &params, keep_points, p)
    };
    run_job(py, threads, progress.as_ref(), job)
}

#[pymethods]
impl StreamlineResult {
    /// Number of streamlines traced.
    fn __len__(&self) -> usize {
        self.lines.len()
    }
    /// Path lengths (m), one per streamline.
    #[getter]
    fn lengths<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_iter(py, self.lines.iter().map(|l| l.length_m))
    }
    /// Tortuosities: path length over sample length.
    #[getter]
    fn tortuosities<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_iter(
            py,
            self.lines
                .iter()
                .map(|l| l.tortuosity(self.sample_length_m)),
        )
    }
    /// Tortuosities of the projections onto the planes (axis, lateral₀) and
    /// (axis, lateral₁), shape (n, 2); the planes are in the report.
    #[getter]
    fn projected_tortuosities<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let v: Vec<f64> = self
            .lines
            .iter()
            .flat_map(|l| l.projected_length_m.map(|p| p / self.sample_length_m))
            .collect();
        Ok(PyArray1::from_vec(py, v)
            .reshape([self.lines.len(), 2])?
            .into_any())
    }
    /// Share of the inlet flux each streamline stands for (sums to 1 over
    /// those that reached the outlet).
    #[getter]
    fn flux_shares<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_iter(py, self.lines.iter().map(|l| l.weight))
    }
    /// Travel times from the seed to the end (s).
    #[getter]
    fn travel_times_s<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_iter(py, self.lines.iter().map(|l| l.travel_time_s))
    }
    /// How each streamline ended: "outlet", "stalled", "wall", "too_long",
    /// "recirculating" or "too_many_steps".
    #[getter]
    fn fates(&self) -> Vec<&'static str> {
        self.lines.iter().map(|l| l.fate.name()).collect()
    }
    /// Seeds on the inlet plane, shape (n, 3), columns (x, y, z) in metres.
    #[getter]
    fn seeds<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let v: Vec<f64> = self.lines.iter().flat_map(|l| l.seed.to_array()).collect();
        Ok(PyArray1::from_vec(py, v)
            .reshape([self.lines.len(), 3])?
            .into_any())
    }
    /// The paths: one array of shape (m, 3) per streamline, columns (x, y, z)
    /// in metres (unwrapped across periodic seams), the seed first; empty
    /// arrays when traced with keep_points=False.
    #[getter]
    fn polylines<'py>(&self, py: Python<'py>) -> PyResult<Vec<Bound<'py, PyAny>>> {
        self.lines
            .iter()
            .map(|l| {
                let v: Vec<f64> = l.points.iter().flat_map(|p| p.to_array()).collect();
                Ok(PyArray1::from_vec(py, v)
                    .reshape([l.points.len(), 3])?
                    .into_any())
            })
            .collect()
    }
    /// The lateral axes of the two projection planes (0 = x, 1 = y, 2 = z).
    #[getter]
    fn lateral_axes(&self) -> [usize; 2] {
        self.lateral
    }
    /// Sample length along the flow axis (m).
    #[getter]
    fn sample_length_m(&self) -> f64 {
        self.sample_length_m
    }
    /// The report as a dict, as the command line's trace.json: the statistics
    /// under "trace", with "conventions" and the provenance.
    fn to_dict<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        json_to_py(py, &self.report_json)
    }
    fn __repr__(&self) -> String {
        let reached = self.lines.iter().filter(|l| l.fate == Fate::Outlet).count();
        format!(
            "StreamlineResult({} streamlines, {} reached the outlet)",
            self.lines.len(),
            reached
        )
    }
}
