//! `porelab flow`: permeability, hydraulic conductivity and tortuosity of a
//! sphere packing or a segmented image, by pore-scale flow simulation.

use crate::plot::{self, Chart, Series, Style};
use crate::progress::Progress;
use anyhow::{anyhow, Result};
use porelab::experiment::{
    self,
    flow::{FlowConfig, FlowInput, FlowSummary, GridEstimate, Solver},
};
use porelab::flow::geometry::ImageWalls;
use porelab::flow::permeameter::FlowSetup;
use porelab::flow::solution::{FlowField, HistoryRow, SolveInfo};
use porelab::flow::stokes::KrylovStorage;
use porelab::io::vtk::{image_data_cells, CellArray};
use porelab::io::write_atomic;
use porelab::material::Fluid;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// Precision of the Stokes solver's stored work vectors.
#[derive(Clone, Copy, Debug, PartialEq, clap::ValueEnum)]
pub enum KrylovStorageArg {
    /// Single precision where the tolerance is at least 1e-6 (the default
    /// 1e-5 is), double for a tighter one.
    Auto,
    /// Double precision.
    F64,
    /// Single precision (a tolerance of at least 1e-6).
    F32,
}

impl From<KrylovStorageArg> for KrylovStorage {
    fn from(a: KrylovStorageArg) -> Self {
        match a {
            KrylovStorageArg::Auto => KrylovStorage::Auto,
            KrylovStorageArg::F64 => KrylovStorage::F64,
            KrylovStorageArg::F32 => KrylovStorage::F32,
        }
    }
}

/// Flow axis.
#[derive(Clone, Copy, Debug, clap::ValueEnum)]
pub enum Axis {
    X,
    Y,
    Z,
}

/// Where an image's walls are placed (see `porelab::flow::geometry::ImageWalls`).
#[derive(Clone, Copy, Debug, PartialEq, clap::ValueEnum)]
pub enum ImageWallsArg {
    /// Binary image, walls on the voxel boundaries.
    Staircase,
    /// Grey levels are solid fractions.
    PartialVolume,
}

/// Which equations are solved.
#[derive(Clone, Copy, Debug, PartialEq, clap::ValueEnum)]
pub enum SolverArg {
    /// Steady Stokes (Re → 0) by MINRES: the fast path.
    Stokes,
    /// Transient Navier–Stokes with inertia, marched to steady state.
    NavierStokes,
}

/// Arguments of `porelab flow`.
#[derive(clap::Args)]
pub struct FlowArgs {
    /// Sphere packing: CSV with x,y,z,radius (m), as written by `porelab pack`.
    #[arg(long, conflicts_with = "image", required_unless_present = "image")]
    packing: Option<PathBuf>,
    /// Segmented image: raw 8-bit volume (needs --dims) or multi-page TIFF
    /// (.tif/.tiff); 0 = pore, anything else = solid; x fastest, then y, then z.
    #[arg(long)]
    image: Option<PathBuf>,
    /// How the image's walls are placed: `staircase`, binary with each wall on
    /// the voxel boundary; or `partial-volume`, grey levels read as solid
    /// fractions (v/255 for 8 bits, v/65535 for 16, floats in [0, 1]) with the
    /// walls following them.
    #[arg(long, value_enum, requires = "image", default_value = "staircase")]
    image_walls: ImageWallsArg,
    /// Dimensions of a raw image: X,Y,Z voxels.
    #[arg(long, value_delimiter = ',', value_name = "X,Y,Z")]
    dims: Option<Vec<usize>>,
    /// Voxel edge (m): required for images; for packings it overrides
    /// --cells-per-diameter.
    #[arg(long = "voxel-size-m", alias = "voxel-size")]
    voxel_size: Option<f64>,
    /// Cells per smallest sphere diameter (packings; default 8).
    #[arg(long)]
    cells_per_diameter: Option<f64>,
    /// One period of a periodic medium, driven by a body force, instead of the
    /// permeameter (packings need --box-m).
    #[arg(long)]
    periodic: bool,
    /// Periodic box of a packing: X,Y,Z edges (m), lower corner at the origin.
    #[arg(
        long = "box-m",
        alias = "box",
        value_delimiter = ',',
        value_name = "X,Y,Z"
    )]
    box_m: Option<Vec<f64>>,
    /// Flow axis (packings in a mould: z, the mould axis).
    #[arg(long, value_enum, default_value = "z")]
    axis: Axis,
    /// Inner mould diameter (m). Default: container_diameter_m of the summary.json
    /// beside the packing, else the outermost sphere surface.
    #[arg(long = "mould-diameter-m", alias = "mould-diameter")]
    mould_diameter: Option<f64>,
    /// Fluid cells in each reservoir (default: the largest diameter, at least 8).
    #[arg(long)]
    reservoir_cells: Option<usize>,
    /// Pressure drop across the sample (Pa), permeameter mode [default: 40,
    /// SIMSOLS Table 1].
    #[arg(long)]
    pressure_drop_pa: Option<f64>,
    /// Body force (N/m³), periodic mode [default: ρ g, a hydraulic gradient
    /// of 1].
    #[arg(long)]
    body_force_n_m3: Option<f64>,
    /// Dynamic viscosity (Pa s); default water at 20 °C.
    #[arg(long, default_value_t = Fluid::water_20c().viscosity_pa_s)]
    viscosity_pa_s: f64,
    /// Fluid density (kg/m³); default water at 20 °C.
    #[arg(long, default_value_t = Fluid::water_20c().density_kg_m3)]
    density_kg_m3: f64,
    /// Equations solved.
    #[arg(long, value_enum, default_value = "stokes")]
    solver: SolverArg,
    /// Steady criterion: relative residual and flux change (Stokes, over 10
    /// iterations) or relative flux change per step (Navier–Stokes).
    #[arg(long)]
    tolerance: Option<f64>,
    /// Most iterations (Stokes) or time steps (Navier–Stokes).
    #[arg(long)]
    max_iterations: Option<usize>,
    /// Precision of the Stokes solver's stored work vectors: auto (f32 where
    /// the tolerance is at least 1e-6, as the default is; f64 for a tighter
    /// one), f64, or f32 (96 bytes per cell less and a faster solve; k agrees
    /// with f64 within the steady criterion).
    #[arg(long, value_enum, default_value = "auto")]
    krylov_storage: KrylovStorageArg,
    /// Trace this many streamlines from the inlet plane after the solve (see
    /// `porelab trace --help`).
    #[arg(long, value_name = "N")]
    streamlines: Option<usize>,
    #[command(flatten)]
    trace: crate::trace::TraceOptions,
    /// Output folder (created if missing).
    #[arg(long, default_value = "runs/flow")]
    out: PathBuf,
    /// Worker threads; 0 uses every core. Results do not depend on it.
    #[arg(long, default_value_t = 0)]
    threads: usize,
    /// No progress display.
    #[arg(long)]
    quiet: bool,
}

fn positive(name: &str, v: f64) -> Result<()> {
    if v.is_finite() && v > 0.0 {
        Ok(())
    } else {
        Err(anyhow!("{name} {v}: must be a positive, finite number"))
    }
}

impl FlowArgs {
    /// The experiment these arguments describe.
    fn config(&self) -> FlowConfig {
        let input = match (&self.packing, &self.image) {
            (Some(p), _) => FlowInput::Packing { path: p.clone() },
            (None, Some(p)) => FlowInput::Image {
                path: p.clone(),
                dims: self.dims.as_ref().map(|d| [d[0], d[1], d[2]]),
                walls: match self.image_walls {
                    ImageWallsArg::Staircase => ImageWalls::Staircase,
                    ImageWallsArg::PartialVolume => ImageWalls::PartialVolume,
                },
            },
            (None, None) => unreachable!("clap requires --packing or --image"),
        };
        FlowConfig {
            input,
            voxel_size_m: self.voxel_size,
            cells_per_diameter: self
                .cells_per_diameter
                .unwrap_or(experiment::flow::DEFAULT_CELLS_PER_DIAMETER),
            periodic: self.periodic,
            box_m: self.box_m.as_ref().map(|b| [b[0], b[1], b[2]]),
            axis: axis_index(self.axis),
            mould_diameter_m: self.mould_diameter,
            reservoir_cells: self.reservoir_cells,
            pressure_drop_pa: self
                .pressure_drop_pa
                .unwrap_or(experiment::flow::DEFAULT_PRESSURE_DROP_PA),
            body_force_n_m3: self.body_force_n_m3,
            fluid: Fluid {
                density_kg_m3: self.density_kg_m3,
                viscosity_pa_s: self.viscosity_pa_s,
            },
            solver: match self.solver {
                SolverArg::Stokes => Solver::Stokes,
                SolverArg::NavierStokes => Solver::NavierStokes,
            },
            tolerance: self.tolerance,
            max_iterations: self.max_iterations,
            krylov_storage: self.krylov_storage.into(),
        }
    }
}

fn axis_index(a: Axis) -> usize {
    match a {
        Axis::X => 0,
        Axis::Y => 1,
        Axis::Z => 2,
    }
}

/// Prints the size, memory and time of the grid.
fn print_estimate(e: &GridEstimate) {
    eprintln!(
        "  grid {}×{}×{} = {:.2} M cells of {:.4} mm; memory ≈ {:.2} GB{}; time ≈ {:.0}–{:.0} s \
         ({}–{} Stokes iterations; dense packings take the most)",
        e.dims[0],
        e.dims[1],
        e.dims[2],
        e.cells / 1e6,
        e.voxel_size_m * 1e3,
        e.bytes / 1e9,
        e.available_bytes.map_or(String::new(), |a| format!(
            " (of {:.1} GB available)",
            a / 1e9
        )),
        e.seconds[0],
        e.seconds[1],
        e.iterations[0],
        e.iterations[1]
    );
}

pub fn run(args: FlowArgs) -> Result<()> {
    if args.dims.as_ref().is_some_and(|d| d.len() != 3) {
        return Err(anyhow!(
            "--dims {:?}: give three voxel counts, X,Y,Z",
            args.dims.unwrap()
        ));
    }
    if args.box_m.as_ref().is_some_and(|d| d.len() != 3) {
        return Err(anyhow!(
            "--box-m {:?}: give three edges in m, X,Y,Z",
            args.box_m.unwrap()
        ));
    }
    positive("--viscosity-pa-s", args.viscosity_pa_s)?;
    positive("--density-kg-m3", args.density_kg_m3)?;
    if let Some(p) = args.pressure_drop_pa {
        positive("--pressure-drop-pa", p)?;
    }
    if let Some(f) = args.body_force_n_m3 {
        positive("--body-force-n-m3", f)?;
    }
    if let Some(t) = args.tolerance {
        if !(t > 0.0 && t < 1.0) {
            return Err(anyhow!(
                "--tolerance {t}: a relative tolerance must lie in (0, 1)"
            ));
        }
    }
    if args.reservoir_cells == Some(0) || args.reservoir_cells == Some(1) {
        return Err(anyhow!(
            "--reservoir-cells {}: a reservoir needs at least 2 cells",
            args.reservoir_cells.unwrap()
        ));
    }
    // Options that would do nothing in the chosen mode are errors, not ignored.
    let unused = |flag: &str, given: bool, why: &str| -> Result<()> {
        if given {
            Err(anyhow!("{flag} does nothing here: {why}"))
        } else {
            Ok(())
        }
    };
    unused(
        "--body-force-n-m3",
        args.body_force_n_m3.is_some() && !args.periodic,
        "the permeameter is driven by --pressure-drop-pa; a body force drives --periodic cells",
    )?;
    unused(
        "--pressure-drop-pa",
        args.pressure_drop_pa.is_some() && args.periodic,
        "a --periodic cell is driven by a body force (--body-force-n-m3)",
    )?;
    unused(
        "--box-m",
        args.box_m.is_some() && !(args.periodic && args.packing.is_some()),
        "it is the period of a --periodic packing (an image's box is its own size)",
    )?;
    unused(
        "--cells-per-diameter",
        args.cells_per_diameter.is_some() && (args.image.is_some() || args.voxel_size.is_some()),
        "an image's cells are its voxels, and --voxel-size-m sets the cells of a packing",
    )?;
    unused(
        "--mould-diameter-m",
        args.mould_diameter.is_some() && (args.image.is_some() || args.periodic),
        "only a packing in the permeameter sits in a mould",
    )?;
    unused(
        "--dims",
        args.dims.is_some() && args.packing.is_some(),
        "it gives the size of a raw image",
    )?;
    if let Some(n) = args.streamlines {
        args.trace.params(n)?;
    }
    let pool = crate::thread_pool(args.threads)?;
    pool.install(|| run_in_pool(&args))
}

fn run_in_pool(args: &FlowArgs) -> Result<()> {
    let cfg = args.config();
    let trace = match args.streamlines {
        Some(n) => Some(args.trace.spec(n)?),
        None => None,
    };
    let outcome = execute(&cfg, &args.out, args.quiet, trace.as_ref())?;
    if !outcome.converged {
        return Err(crate::NotConverged(format!(
            "the solver did not reach the steady criterion in {} iterations (residual {:.2e}); \
             the files are written, with converged = false",
            outcome.iterations, outcome.residual
        ))
        .into());
    }
    Ok(())
}

/// The document of summary.json: the experiment's summary and the provenance
/// (`start`: when the run began, `setup_s` its setup time).
pub fn summary_document(
    cfg: &FlowConfig,
    prepared: &experiment::flow::Prepared,
    solved: &experiment::flow::Solved,
    setup_s: f64,
    start: Instant,
) -> Result<serde_json::Value> {
    let summary = FlowSummary::new(
        cfg,
        prepared,
        solved,
        setup_s,
        start.elapsed().as_secs_f64(),
        porelab::machine::peak_memory_bytes(),
    );
    let mut summary = serde_json::to_value(&summary)?;
    crate::provenance(&mut summary);
    Ok(summary)
}

/// The files `flow` writes (with --streamlines also those of `trace`).
pub const FLOW_OUTPUTS: [&str; 5] = [
    "summary.json",
    "flow.vti",
    "flow_field.bin",
    "convergence.csv",
    "convergence.png",
];

/// A finished flow run.
pub struct FlowOutcome {
    /// Whether the solver met its steady criterion.
    pub converged: bool,
    /// Iterations done.
    pub iterations: usize,
    /// Last residual.
    pub residual: f64,
}

/// Runs the flow experiment `cfg` and writes every output under `out`; with
/// `trace = Some((n, options))` also n streamlines. An unconverged solve
/// still writes its files (converged = false) and is reported in the outcome.
pub fn execute(
    cfg: &FlowConfig,
    out: &Path,
    quiet: bool,
    trace: Option<&crate::trace::TraceSpec>,
) -> Result<FlowOutcome> {
    let start = Instant::now();
    if let FlowInput::Packing { path } = &cfg.input {
        let same = |a: &Path, b: &Path| match (a.canonicalize(), b.canonicalize()) {
            (Ok(x), Ok(y)) => x == y,
            _ => false,
        };
        let folder = path
            .parent()
            .filter(|p| !p.as_os_str().is_empty())
            .unwrap_or(Path::new("."));
        if same(folder, out) {
            return Err(anyhow!(
                "--out {}: the packing's own folder; its summary.json (the mould diameter) would be \
                 overwritten: give another folder",
                out.display()
            ));
        }
    }
    crate::clear_outputs(out, &FLOW_OUTPUTS, &[])?;
    crate::clear_outputs(
        out,
        &crate::trace::TRACE_OUTPUTS,
        &[("streamlines_", ".png")],
    )?;
    let input = match &cfg.input {
        FlowInput::Packing { path } | FlowInput::Image { path, .. } => path.clone(),
    };
    if !quiet {
        eprintln!(
            "porelab flow: {} → {} ({} threads)",
            input.display(),
            out.display(),
            rayon::current_num_threads()
        );
    }
    let prepared = cfg.prepare(&mut |e| {
        if !quiet {
            print_estimate(e)
        }
    })?;
    let setup = &prepared.setup;
    for w in &prepared.warnings {
        eprintln!("warning: {w}");
    }
    let estimate = prepared.estimate.seconds;
    crate::prepare_out_dir(out)?;
    let setup_s = start.elapsed().as_secs_f64();
    let bar = Progress::spinner(quiet, "  {spinner} {elapsed_precise} {msg}", "flow");
    let mut on_row = |r: &HistoryRow| {
        bar.set_message(format!(
            "iteration {}: superficial velocity {:.6e} m/s, residual {:.2e} (expected {:.0}–{:.0} s)",
            r.iteration, r.flux_m_s, r.residual, estimate[0], estimate[1]
        ));
        bar.tick();
    };
    let solved = experiment::flow::solve(cfg, setup, &mut on_row)?;
    bar.finish_and_clear();
    let (field, info, m) = (&solved.field, &solved.info, &solved.measurement);
    write_convergence(out, info)?;
    write_vti(&out.join("flow.vti"), setup, field)?;
    crate::trace::write_field(out, setup, field)?;
    if !quiet {
        eprintln!(
            "  {} after {} iterations (residual {:.1e}) in {:.1} s",
            if info.converged {
                "converged"
            } else {
                "NOT converged"
            },
            info.iterations,
            info.residual,
            solved.solve_s
        );
    }
    let untraceable =
        experiment::flow::not_traceable(solved.impermeable.as_deref(), solved.info.converged);
    let traced = match (trace, untraceable) {
        (Some(_), Some(why)) => {
            eprintln!("  streamlines not traced: {why}");
            None
        }
        (Some(spec), None) => {
            let (view, passage) = porelab::trace::passage_of(setup, field)?;
            let rep = crate::trace::trace_and_write(&view, &passage, spec, out, quiet)?;
            Some(rep)
        }
        (None, _) => None,
    };
    for w in experiment::flow::regime_warnings(cfg, &solved.measurement, setup.geo.h) {
        eprintln!("warning: {w}");
    }
    let mut summary = summary_document(cfg, &prepared, &solved, setup_s, start)?;
    if let Some(rep) = &traced {
        summary["streamlines"] = serde_json::to_value(rep)?;
    }
    write_atomic(
        &out.join("summary.json"),
        serde_json::to_string_pretty(&summary)?.as_bytes(),
    )?;
    match &solved.impermeable {
        Some(reason) => println!(
            "permeability 0 m², hydraulic conductivity 0 m/s: impermeable — {reason}; porosity {:.4}, void ratio {:.4}",
            m.porosity, m.void_ratio
        ),
        None => println!(
        "permeability {:.4e} m², hydraulic conductivity {:.4e} m/s (SIMSOLS convention {:.4e} m/s), \
         porosity {:.4}, void ratio {:.4}, tortuosity {:.4}, Re {:.2e}",
        m.permeability_m2,
        m.hydraulic_conductivity_m_s,
        m.hydraulic_conductivity_seepage_convention_m_s,
        m.porosity,
        m.void_ratio,
        m.hydraulic_tortuosity,
        m.reynolds_number
    ),
    }
    if let Some(rep) = &traced {
        crate::trace::print_line(rep);
    }
    Ok(FlowOutcome {
        converged: info.converged,
        iterations: info.iterations,
        residual: info.residual,
    })
}

fn write_convergence(out: &Path, info: &SolveInfo) -> Result<()> {
    let mut csv = String::from("iteration,superficial_velocity_m_s,residual\n");
    for r in &info.history {
        csv.push_str(&format!(
            "{},{:e},{:e}\n",
            r.iteration, r.flux_m_s, r.residual
        ));
    }
    write_atomic(&out.join("convergence.csv"), csv.as_bytes())?;
    let last = info.history.last().map_or(0.0, |r| r.flux_m_s);
    let log = |x: f64| if x > 0.0 { x.log10() } else { f64::NAN };
    let chart = Chart {
        title: "Convergence of the flow solve".into(),
        x_label: "iteration".into(),
        y_label: "log10 (relative value)".into(),
        log_x: false,
        series: vec![
            Series {
                label: "residual".into(),
                points: info
                    .history
                    .iter()
                    .map(|r| (r.iteration as f64, log(r.residual)))
                    .collect(),
                style: Style::Line,
            },
            Series {
                label: "|flux / final flux − 1|".into(),
                points: info
                    .history
                    .iter()
                    .map(|r| (r.iteration as f64, log((r.flux_m_s / last - 1.0).abs())))
                    .collect(),
                style: Style::Line,
            },
        ],
    };
    plot::draw(&out.join("convergence.png"), &chart)
}

/// flow.vti: solid fraction, pressure and cell-centred velocity.
fn write_vti(path: &Path, setup: &FlowSetup, field: &FlowField) -> Result<()> {
    let g = &setup.grid;
    let solid: Vec<f32> = g.solid.clone();
    let pressure: Vec<f32> = field.p.iter().map(|&p| p as f32).collect();
    let mut velocity = Vec::with_capacity(3 * field.len());
    for m in 0..field.len() {
        let v = field.cell_velocity(m);
        velocity.extend(v.iter().map(|&x| x as f32));
    }
    let bytes = image_data_cells(
        g.dims,
        g.voxel_size,
        [g.origin.x, g.origin.y, g.origin.z],
        &[
            CellArray {
                name: "solid_fraction",
                components: 1,
                values: &solid,
            },
            CellArray {
                name: "pressure_pa",
                components: 1,
                values: &pressure,
            },
            CellArray {
                name: "velocity_m_s",
                components: 3,
                values: &velocity,
            },
        ],
    );
    write_atomic(path, &bytes)?;
    Ok(())
}
