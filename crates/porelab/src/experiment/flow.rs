//! The `flow` experiment: the permeameter (or a periodic cell) on a sphere
//! packing or a segmented image.
//!
//! [`FlowConfig`] is the experiment as given (keys with units, defaults here);
//! [`FlowConfig::prepare`] reads the input, lays out the grid, estimates memory
//! and time and refuses a grid that cannot fit before anything large is
//! allocated, and builds the [`FlowSetup`]; [`solve`] runs the chosen solver;
//! [`FlowSummary`] is the typed report (summary.json).

use crate::error::{Error, Result};
use crate::flow::geometry::ImageWalls;
use crate::flow::navier_stokes::TransientParams;
use crate::flow::permeameter::{self, FlowSetup, Measurement, Mode};
use crate::flow::solution::{FlowField, HistoryRow, SolveInfo};
use crate::flow::stokes::{KrylovStorage, StokesParams};
use crate::io::{
    packing::read_packing,
    tiff::{read_tiff_fractions, read_tiff_stack},
};
use crate::material::Fluid;
use crate::voxel::VoxelGrid;
use glam::DVec3;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// Which equations are solved.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Solver {
    /// Steady Stokes (Re → 0) by MINRES: the fast path.
    #[default]
    Stokes,
    /// Transient Navier–Stokes with inertia, marched to steady state.
    NavierStokes,
}

/// What the flow runs on.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case", deny_unknown_fields)]
pub enum FlowInput {
    /// A sphere packing: CSV x,y,z,radius (m).
    Packing {
        /// The CSV file.
        path: PathBuf,
    },
    /// A segmented image, 0 = pore: raw 8-bit with its dimensions, or a TIFF
    /// stack (.tif/.tiff).
    Image {
        /// The file.
        path: PathBuf,
        /// Voxels along x, y, z (raw images; checked against a TIFF).
        dims: Option<[usize; 3]>,
        /// How the walls are read from the image (default: the staircase of
        /// a binary image).
        #[serde(default)]
        walls: ImageWalls,
    },
}

/// Cells per smallest sphere diameter by default (≈ +14 % on k for a dense
/// packing; see the resolution study in docs/).
pub const DEFAULT_CELLS_PER_DIAMETER: f64 = 8.0;
/// Pressure drop across the sample (Pa): SIMSOLS Table 1.
pub const DEFAULT_PRESSURE_DROP_PA: f64 = 40.0;

fn default_cells_per_diameter() -> f64 {
    DEFAULT_CELLS_PER_DIAMETER
}
fn default_pressure_drop() -> f64 {
    DEFAULT_PRESSURE_DROP_PA
}
fn default_axis() -> usize {
    2
}

/// A `flow` experiment.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FlowConfig {
    /// The sample.
    pub input: FlowInput,
    /// Cell edge (m): required for images; for packings it overrides
    /// `cells_per_diameter`.
    pub voxel_size_m: Option<f64>,
    /// Cells per smallest sphere diameter (packings).
    #[serde(default = "default_cells_per_diameter")]
    pub cells_per_diameter: f64,
    /// One period of a periodic medium, body-force driven, instead of the
    /// permeameter.
    #[serde(default)]
    pub periodic: bool,
    /// Periodic box of a packing (m), lower corner at the origin.
    pub box_m: Option<[f64; 3]>,
    /// Flow axis: 0, 1, 2 for x, y, z (packings in a mould: 2).
    #[serde(default = "default_axis")]
    pub axis: usize,
    /// Inner mould diameter (m); default: the pack summary beside the packing,
    /// else the outermost sphere surface.
    pub mould_diameter_m: Option<f64>,
    /// Fluid cells in each reservoir (default: the largest diameter, at least 8).
    pub reservoir_cells: Option<usize>,
    /// Pressure drop across the sample (Pa), permeameter mode.
    #[serde(default = "default_pressure_drop")]
    pub pressure_drop_pa: f64,
    /// Body force (N/m³), periodic mode (default: ρ g, a hydraulic gradient
    /// of 1, whatever the cell's size).
    pub body_force_n_m3: Option<f64>,
    /// The pore fluid (default water at 20 °C).
    #[serde(default = "Fluid::water_20c")]
    pub fluid: Fluid,
    /// Equations solved.
    #[serde(default)]
    pub solver: Solver,
    /// Steady criterion (the solver's default when absent).
    pub tolerance: Option<f64>,
    /// Most iterations or time steps (the solver's default when absent).
    pub max_iterations: Option<usize>,
    /// Precision of the Stokes solver's stored work vectors: `auto` (the
    /// default: f32, 96 bytes per cell less, where the tolerance is at least
    /// 1e-6; f64 for a tighter one), `f64` or `f32`.
    #[serde(default)]
    pub krylov_storage: KrylovStorage,
}

impl FlowConfig {
    /// A permeameter run on `input` with every default.
    pub fn new(input: FlowInput) -> Self {
        FlowConfig {
            input,
            voxel_size_m: None,
            cells_per_diameter: DEFAULT_CELLS_PER_DIAMETER,
            periodic: false,
            box_m: None,
            axis: 2,
            mould_diameter_m: None,
            reservoir_cells: None,
            pressure_drop_pa: DEFAULT_PRESSURE_DROP_PA,
            body_force_n_m3: None,
            fluid: Fluid::water_20c(),
            solver: Solver::Stokes,
            tolerance: None,
            max_iterations: None,
            krylov_storage: KrylovStorage::Auto,
        }
    }
}

/// What the input was, for the summary.
#[derive(Clone, Debug, Serialize)]
pub struct InputInfo {
    /// "packing", "tiff", "raw" or "array" (an image handed over in memory).
    pub kind: &'static str,
    /// The file.
    pub path: String,
    /// Spheres of a packing.
    pub spheres: Option<usize>,
    /// Smallest sphere diameter (m).
    pub smallest_diameter_m: Option<f64>,
    /// Largest sphere diameter (m).
    pub largest_diameter_m: Option<f64>,
    /// Mould diameter (m), permeameter on a packing.
    pub mould_diameter_m: Option<f64>,
    /// Where the mould diameter came from.
    pub mould_diameter_source: Option<String>,
    /// Resolution of a packing.
    pub cells_per_smallest_diameter: Option<f64>,
    /// How an image's walls were placed.
    pub image_walls: Option<ImageWalls>,
}

/// Size, memory and time of a grid, before it is built.
#[derive(Clone, Copy, Debug, Serialize)]
pub struct GridEstimate {
    /// Cells along x, y, z.
    pub dims: [usize; 3],
    /// Cell edge (m).
    pub voxel_size_m: f64,
    /// Cells.
    pub cells: f64,
    /// Memory of a Stokes solve (bytes).
    pub bytes: f64,
    /// Memory available (bytes), if known.
    pub available_bytes: Option<f64>,
    /// Time range (s) for the range of iterations seen, on this many threads.
    pub seconds: [f64; 2],
    /// The range of iterations assumed.
    pub iterations: [f64; 2],
}

/// Seconds per cell and iteration of the Stokes solver on the reference
/// machine (bench flow, 128³, 2 threads: 1.46e-7) and the range of iterations
/// seen (periodic packings 35–59, dense packings in a mould 51–65; 100 for
/// what has not been seen).
const SECONDS_PER_CELL_ITERATION: f64 = 1.5e-7;
const ITERATIONS: [f64; 2] = [35.0, 100.0];

/// The estimate for a grid solved with the Stokes work vectors stored as
/// `storage`; refuses one that would not fit in memory (and names f32
/// storage when that would fit).
pub fn estimate(dims: [usize; 3], h: f64, storage: KrylovStorage) -> Result<GridEstimate> {
    let cells = dims.iter().map(|&d| d as f64).product::<f64>();
    let bytes = cells * permeameter::stokes_bytes_per_cell(storage);
    let compact = cells * permeameter::stokes_bytes_per_cell(KrylovStorage::F32);
    let fits_compact = crate::machine::available_memory().is_some_and(|a| compact <= 0.9 * a);
    let lower = if storage == KrylovStorage::F64 && fits_compact {
        format!(
            "use coarser cells (--voxel-size-m or --cells-per-diameter), or store the solver's \
             work vectors in single precision (--krylov-storage f32 or auto, with a tolerance of \
             at least 1e-6: about {})",
            crate::numerics::human_bytes(compact)
        )
    } else {
        "use coarser cells (--voxel-size-m or --cells-per-diameter)".to_string()
    };
    let avail = crate::machine::fits_in_memory(
        bytes,
        &format!(
            "a {}×{}×{} grid of {h:.3e} m cells ({cells:.3e} cells)",
            dims[0], dims[1], dims[2]
        ),
        &lower,
    )?;
    let threads = rayon::current_num_threads() as f64;
    let secs = |it: f64| cells * it * SECONDS_PER_CELL_ITERATION * 2.0 / threads.min(2.0);
    Ok(GridEstimate {
        dims,
        voxel_size_m: h,
        cells,
        bytes,
        available_bytes: avail,
        seconds: [secs(ITERATIONS[0]), secs(ITERATIONS[1])],
        iterations: ITERATIONS,
    })
}

fn positive(name: &str, v: f64) -> Result<()> {
    if v.is_finite() && v > 0.0 {
        Ok(())
    } else {
        Err(Error::Procedure(format!(
            "{name} {v}: must be a positive, finite number"
        )))
    }
}

/// Mould diameter: the configured one, the pack summary beside the packing,
/// or the outermost sphere surface.
pub fn mould_diameter(
    configured: Option<f64>,
    packing: &Path,
    pos: &[DVec3],
    radii: &[f64],
) -> Result<(f64, String)> {
    if let Some(d) = configured {
        positive("--mould-diameter-m", d)?;
        return Ok((d, "--mould-diameter-m".into()));
    }
    let summary = packing.with_file_name("summary.json");
    if let Ok(text) = std::fs::read_to_string(&summary) {
        let v: serde_json::Value = serde_json::from_str(&text).map_err(|e| Error::Parse {
            source_name: summary.display().to_string(),
            line: e.line(),
            message: format!("not valid JSON: {e}"),
        })?;
        if let Some(d) = v.get("container_diameter_m").and_then(|d| d.as_f64()) {
            return Ok((d, summary.display().to_string()));
        }
    }
    Ok(outermost_diameter(pos, radii))
}

/// The diameter of the outermost sphere surface about the z axis (m), and
/// that name.
fn outermost_diameter(pos: &[DVec3], radii: &[f64]) -> (f64, String) {
    let r = pos
        .iter()
        .zip(radii)
        .map(|(p, r)| p.x.hypot(p.y) + r)
        .fold(0.0, f64::max);
    (2.0 * r, "outermost sphere surface".into())
}

/// A flow experiment ready to solve.
pub struct Prepared {
    /// The grid and the sample's place in it.
    pub setup: FlowSetup,
    /// What the input was.
    pub input: InputInfo,
    /// Size, memory and time of the grid.
    pub estimate: GridEstimate,
    /// Implausible inputs, said before the solve.
    pub warnings: Vec<String>,
}

/// A warning for spheres outside micrometres to decimetres: most likely a
/// file in millimetres read as metres (or the reverse).
fn size_warning(d_min: f64, d_max: f64) -> Option<String> {
    (d_min < 1e-6 || d_max > 0.1).then(|| {
        format!(
            "sphere diameters {} … {} m lie outside micrometres to decimetres: porelab reads \
             packings in metres; is the file in millimetres?",
            crate::numerics::display(d_min),
            crate::numerics::display(d_max)
        )
    })
}

impl FlowConfig {
    /// Reads the input and builds the grid; `on_estimate` sees the grid's size,
    /// memory and time before it is allocated. Bad input is refused before any
    /// allocation of the grid.
    pub fn prepare(&self, on_estimate: &mut dyn FnMut(&GridEstimate)) -> Result<Prepared> {
        self.check_inputs()?;
        let mut checked = self.checked_estimate(on_estimate);
        match &self.input {
            FlowInput::Packing { path } => {
                let spheres = read_packing(path)?;
                if spheres.is_empty() {
                    return Err(Error::Procedure(format!("{}: no spheres", path.display())));
                }
                let pos: Vec<DVec3> = spheres.iter().map(|s| s.pos).collect();
                let radii: Vec<f64> = spheres.iter().map(|s| s.radius).collect();
                let mould = |pos: &[DVec3], radii: &[f64]| {
                    mould_diameter(self.mould_diameter_m, path, pos, radii)
                };
                self.sphere_setup(
                    &pos,
                    &radii,
                    path.display().to_string(),
                    &mould,
                    &mut checked,
                )
            }
            FlowInput::Image { path, dims, walls } => {
                let h = self.voxel_size_m.ok_or_else(|| {
                    Error::Procedure("--image needs --voxel-size-m (the voxel edge in m)".into())
                })?;
                positive("--voxel-size-m", h)?;
                let name = path.display().to_string();
                let is_tiff = matches!(
                    path.extension()
                        .and_then(|e| e.to_str())
                        .map(|e| e.to_ascii_lowercase())
                        .as_deref(),
                    Some("tif" | "tiff")
                );
                // The image's size from its header (TIFF) or its dimensions
                // (raw, checked against the file size), and the grid's memory,
                // before the file is read.
                let image_dims = if is_tiff {
                    let found = crate::io::tiff::stack_dims(path)?;
                    if let Some(d) = dims {
                        if *d != found {
                            return Err(Error::Procedure(format!(
                                "--dims {},{},{} does not match {name}, which is {}×{}×{}",
                                d[0], d[1], d[2], found[0], found[1], found[2]
                            )));
                        }
                    }
                    found
                } else {
                    let d = dims.ok_or_else(|| {
                        Error::Procedure("a raw image needs --dims X,Y,Z (voxels)".into())
                    })?;
                    let size = std::fs::metadata(path)
                        .map_err(|e| Error::Io {
                            path: name.clone(),
                            message: format!("cannot read: {e}"),
                        })?
                        .len();
                    let need = (d[0] as u64) * (d[1] as u64) * (d[2] as u64);
                    if size != need {
                        return Err(Error::invalid(
                            "dims",
                            format!("{}×{}×{}", d[0], d[1], d[2]),
                            &format!("{name} holds {size} bytes, but these dimensions need {need}"),
                        ));
                    }
                    d
                };
                let estimate = checked(self.image_grid_dims(image_dims), h)?;
                let bytes = std::fs::read(path).map_err(|e| Error::Io {
                    path: name.clone(),
                    message: format!("cannot read: {e}"),
                })?;
                let partial = *walls == ImageWalls::PartialVolume;
                let grid = match (is_tiff, partial) {
                    (true, false) => {
                        let (found, vox) = read_tiff_stack(&bytes, &name)?;
                        VoxelGrid::from_raw_u8(&vox, found, h, &name)?
                    }
                    (true, true) => {
                        let (dims, solid) = read_tiff_fractions(&bytes, &name)?;
                        VoxelGrid {
                            dims,
                            voxel_size: h,
                            origin: DVec3::ZERO,
                            solid,
                        }
                    }
                    (false, false) => VoxelGrid::from_raw_u8(&bytes, image_dims, h, &name)?,
                    (false, true) => {
                        VoxelGrid::from_raw_u8_fractions(&bytes, image_dims, h, &name)?
                    }
                };
                drop(bytes);
                let kind = if is_tiff { "tiff" } else { "raw" };
                self.image_setup(grid, image_input(kind, name, *walls), estimate)
            }
        }
    }

    /// Like [`prepare`](Self::prepare), for spheres already in memory (a front
    /// end's arrays; `self.input` is not used): centres `pos` and `radii` in m,
    /// the mould axis z. The mould diameter is `self.mould_diameter_m`, else
    /// `mould_diameter_m` (the pack's own), else the outermost sphere surface.
    pub fn prepare_spheres(
        &self,
        pos: &[DVec3],
        radii: &[f64],
        mould_diameter_m: Option<f64>,
        name: &str,
        on_estimate: &mut dyn FnMut(&GridEstimate),
    ) -> Result<Prepared> {
        self.check_inputs()?;
        if pos.is_empty() || pos.len() != radii.len() {
            return Err(Error::Procedure(format!(
                "{name}: {} centres and {} radii; give one radius per centre, at least one sphere",
                pos.len(),
                radii.len()
            )));
        }
        if let Some(k) = (0..pos.len())
            .find(|&k| !(pos[k].is_finite() && radii[k].is_finite() && radii[k] > 0.0))
        {
            return Err(Error::Procedure(format!(
                "{name}: sphere {k} has centre {:?} and radius {}: centres must be finite and \
                 radii finite and positive",
                pos[k].to_array(),
                radii[k]
            )));
        }
        let mould = |pos: &[DVec3], radii: &[f64]| match (self.mould_diameter_m, mould_diameter_m) {
            (Some(d), _) => {
                positive("mould_diameter_m", d)?;
                Ok((d, "mould_diameter_m".to_string()))
            }
            (None, Some(d)) => {
                positive("the pack's mould diameter", d)?;
                Ok((d, "the pack's mould".to_string()))
            }
            (None, None) => Ok(outermost_diameter(pos, radii)),
        };
        let mut checked = self.checked_estimate(on_estimate);
        self.sphere_setup(pos, radii, name.to_string(), &mould, &mut checked)
    }

    /// The flow setup of spheres: grid, reservoirs and warnings, in a mould
    /// (its diameter from `mould`) or a periodic box.
    fn sphere_setup(
        &self,
        pos: &[DVec3],
        radii: &[f64],
        name: String,
        mould: &MouldDiameter<'_>,
        checked: &mut dyn FnMut([usize; 3], f64) -> Result<GridEstimate>,
    ) -> Result<Prepared> {
        let axis = self.axis;
        let d_min = 2.0 * radii.iter().cloned().fold(f64::INFINITY, f64::min);
        let d_max = 2.0 * radii.iter().cloned().fold(0.0, f64::max);
        let h = match self.voxel_size_m {
            Some(h) => {
                positive("--voxel-size-m", h)?;
                h
            }
            None => {
                positive("--cells-per-diameter", self.cells_per_diameter)?;
                d_min / self.cells_per_diameter
            }
        };
        let reservoir = self
            .reservoir_cells
            .unwrap_or(((d_max / h).ceil() as usize).max(8));
        let warnings: Vec<String> = size_warning(d_min, d_max)
            .into_iter()
            .chain((d_min / h < 4.0).then(|| {
                format!(
                    "{} cells per smallest sphere diameter: below 4 the gaps between spheres \
                 are not resolved and k is tens of per cent high (+49 % at 4 on the quick \
                 sample); use 8 or more",
                    crate::numerics::display((d_min / h * 100.0).round() / 100.0)
                )
            }))
            .collect();
        let mut input = InputInfo {
            kind: "packing",
            path: name,
            spheres: Some(pos.len()),
            smallest_diameter_m: Some(d_min),
            largest_diameter_m: Some(d_max),
            mould_diameter_m: None,
            mould_diameter_source: None,
            cells_per_smallest_diameter: Some(d_min / h),
            image_walls: None,
        };
        if self.periodic {
            let b = self.box_m.ok_or_else(|| {
                Error::Procedure(
                    "--periodic with --packing needs --box-m X,Y,Z (the period in m)".into(),
                )
            })?;
            for (k, &v) in b.iter().enumerate() {
                positive(["--box-m x", "--box-m y", "--box-m z"][k], v)?;
            }
            let dims = [0, 1, 2].map(|a| (b[a] / h).round().max(1.0) as usize);
            if dims.iter().map(|&d| d as f64).product::<f64>() > 1e12 {
                return Err(Error::Procedure(format!(
                    "--voxel-size-m {h:e}: the box would hold more than 10¹² cells"
                )));
            }
            let estimate = checked(dims, h)?;
            let setup = FlowSetup::periodic_spheres(pos, radii, b, h, axis)?;
            return Ok(Prepared {
                setup,
                input,
                estimate,
                warnings,
            });
        }
        if axis != 2 {
            return Err(Error::Procedure(format!(
                "--axis {}: a packing in its mould flows along the mould axis, z; use --periodic for other axes",
                ["X", "Y", "Z"][axis]
            )));
        }
        let (diameter, source) = mould(pos, radii)?;
        let z_lo = pos
            .iter()
            .zip(radii)
            .map(|(p, r)| p.z - r)
            .fold(f64::INFINITY, f64::min);
        let z_hi = pos
            .iter()
            .zip(radii)
            .map(|(p, r)| p.z + r)
            .fold(f64::NEG_INFINITY, f64::max);
        let (dims, _, _) = permeameter::mould_layout(z_hi - z_lo, 0.5 * diameter, h, reservoir)?;
        input.mould_diameter_m = Some(diameter);
        input.mould_diameter_source = Some(source);
        let estimate = checked(dims, h)?;
        let setup = FlowSetup::mould(pos, radii, 0.5 * diameter, h, reservoir, None)?;
        Ok(Prepared {
            setup,
            input,
            estimate,
            warnings,
        })
    }

    /// Like [`prepare`](Self::prepare), for an image already in memory (a
    /// front end's array): `grid` holds the solid fraction of every voxel, x
    /// fastest, and `walls` says how they are read. `self.input` is not used.
    pub fn prepare_grid(
        &self,
        grid: VoxelGrid,
        walls: ImageWalls,
        name: &str,
        on_estimate: &mut dyn FnMut(&GridEstimate),
    ) -> Result<Prepared> {
        let estimate = self.image_estimate(grid.dims, grid.voxel_size)?;
        on_estimate(&estimate);
        self.image_setup(
            grid,
            image_input("array", name.to_string(), walls),
            estimate,
        )
    }

    /// The estimate for an image of `image_dims` voxels of edge `h` (m), its
    /// axis and voxel size checked: a front end calls it before it converts
    /// its array, so that a grid too large is refused before any allocation.
    pub fn image_estimate(&self, image_dims: [usize; 3], h: f64) -> Result<GridEstimate> {
        self.check_inputs()?;
        positive("voxel_size_m", h)?;
        estimate(self.image_grid_dims(image_dims), h, self.storage())
    }

    /// The Stokes solver's parameters: its defaults with this experiment's
    /// tolerance (residual and flux), iteration limit and storage.
    pub fn stokes_params(&self) -> StokesParams {
        let mut p = StokesParams::default();
        if let Some(t) = self.tolerance {
            p.tolerance = t;
            p.flux_tolerance = t;
        }
        if let Some(n) = self.max_iterations {
            p.max_iterations = n;
        }
        p.krylov_storage = self.krylov_storage;
        p
    }

    /// The precision of the Stokes work vectors at this experiment's
    /// tolerance ([`KrylovStorage::resolved`]): f32 or f64.
    pub fn storage(&self) -> KrylovStorage {
        self.stokes_params().storage()
    }

    /// The axis, and the Stokes parameters where the Stokes solver runs,
    /// checked before anything is read or allocated.
    fn check_inputs(&self) -> Result<()> {
        if self.solver == Solver::Stokes {
            self.stokes_params().check()?;
        }
        if self.axis > 2 {
            return Err(Error::invalid(
                "axis",
                self.axis,
                "must be 0, 1 or 2 (x, y, z)",
            ));
        }
        Ok(())
    }

    /// [`estimate`] at this experiment's storage, shown to `on_estimate`.
    fn checked_estimate<'a>(
        &'a self,
        on_estimate: &'a mut dyn FnMut(&GridEstimate),
    ) -> impl FnMut([usize; 3], f64) -> Result<GridEstimate> + 'a {
        move |dims, h| {
            let e = estimate(dims, h, self.storage())?;
            on_estimate(&e);
            Ok(e)
        }
    }

    /// The grid of an image of `image_dims` voxels: the image itself in a
    /// periodic cell, with its reservoirs (and the sides' rounding, or the
    /// transient solver's sleeve) in the permeameter.
    pub fn image_grid_dims(&self, image_dims: [usize; 3]) -> [usize; 3] {
        if self.periodic {
            image_dims
        } else {
            let reservoir = self.reservoir_cells.unwrap_or(8);
            permeameter::image_layout(image_dims, self.axis, reservoir, self.image_sides()).0
        }
    }

    /// How the sides of an image in the permeameter are closed: walls on the
    /// grid's sealed seams for the Stokes solver, a layer of solid voxels for
    /// the transient one (whose stencils are all periodic); the same walls.
    pub fn image_sides(&self) -> permeameter::Sides {
        match self.solver {
            Solver::Stokes => permeameter::Sides::Sealed,
            Solver::NavierStokes => permeameter::Sides::SolidLayer,
        }
    }

    /// The flow setup of an image read into `grid`.
    fn image_setup(
        &self,
        grid: VoxelGrid,
        input: InputInfo,
        estimate: GridEstimate,
    ) -> Result<Prepared> {
        let setup = if self.periodic {
            FlowSetup::periodic_image(grid, self.axis)?
        } else {
            let reservoir = self.reservoir_cells.unwrap_or(8);
            FlowSetup::image_permeameter(&grid, self.axis, reservoir, self.image_sides())?
        };
        Ok(Prepared {
            setup,
            input,
            estimate,
            warnings: Vec::new(),
        })
    }

    /// The drive: the body force (N/m³) of a periodic cell, by default ρ g
    /// (a hydraulic gradient of 1); the pressure drop (Pa) of a permeameter.
    pub fn drive(&self, setup: &FlowSetup) -> f64 {
        match setup.mode {
            Mode::Periodic => self
                .body_force_n_m3
                .unwrap_or(self.fluid.density_kg_m3 * crate::material::STANDARD_GRAVITY_M_S2),
            Mode::Permeameter => self.pressure_drop_pa,
        }
    }
}

/// Where a packing's mould diameter comes from: (diameter in m, its source)
/// for the spheres' centres and radii.
type MouldDiameter<'a> = dyn Fn(&[DVec3], &[f64]) -> Result<(f64, String)> + 'a;

/// The input record of an image.
fn image_input(kind: &'static str, path: String, walls: ImageWalls) -> InputInfo {
    InputInfo {
        kind,
        path,
        spheres: None,
        smallest_diameter_m: None,
        largest_diameter_m: None,
        mould_diameter_m: None,
        mould_diameter_source: None,
        cells_per_smallest_diameter: None,
        image_walls: Some(walls),
    }
}

/// A solved flow: the field, how the solve ended, what it measured.
pub struct Solved {
    /// Face velocities and pressures.
    pub field: FlowField,
    /// The solver's record.
    pub info: SolveInfo,
    /// Permeability, conductivities, velocities, tortuosity.
    pub measurement: Measurement,
    /// Why the sample is impermeable (k = 0, no solve), when it is.
    pub impermeable: Option<String>,
    /// Wall time of the solve (s).
    pub solve_s: f64,
}

/// Solves the flow of `cfg` on `setup`; `on_row` sees every iteration.
pub fn solve(
    cfg: &FlowConfig,
    setup: &FlowSetup,
    on_row: &mut dyn FnMut(&HistoryRow),
) -> Result<Solved> {
    let t = std::time::Instant::now();
    let drive = cfg.drive(setup);
    if let Some(reason) = setup.impermeable_reason() {
        // A valid measurement: no path, no flow, k = 0.
        return Ok(Solved {
            field: FlowField::zeros(setup.geo.dims, setup.geo.h),
            info: SolveInfo {
                iterations: 0,
                converged: true,
                residual: 0.0,
                flux_change: 0.0,
                history: Vec::new(),
            },
            measurement: setup.impermeable_measurement(&cfg.fluid, drive),
            impermeable: Some(reason),
            solve_s: t.elapsed().as_secs_f64(),
        });
    }
    let (field, info, measurement) = match cfg.solver {
        Solver::Stokes => setup.solve_stokes(&cfg.fluid, drive, &cfg.stokes_params(), on_row)?,
        Solver::NavierStokes => {
            let mut p = TransientParams::default();
            if let Some(t) = cfg.tolerance {
                p.tolerance = t;
            }
            if let Some(n) = cfg.max_iterations {
                p.max_steps = n;
            }
            setup.solve_navier_stokes(&cfg.fluid, drive, &p, on_row)?
        }
    };
    Ok(Solved {
        field,
        info,
        measurement,
        impermeable: None,
        solve_s: t.elapsed().as_secs_f64(),
    })
}

/// What each reported quantity means.
pub const FLOW_CONVENTIONS: [(&str, &str); 6] = [
    ("hydraulic_conductivity_m_s", "Darcy: K = k ρ g / μ, from the superficial velocity q = Q / A"),
    ("hydraulic_conductivity_seepage_convention_m_s", "SIMSOLS Table 1: K_s = ⟨v⟩ L ρ g / Δp with ⟨v⟩ = q / n the mean pore velocity; K_s = K / n"),
    ("reynolds_number", "Re = ρ q ℓ / μ, q the superficial velocity, ℓ reynolds_length_m"),
    ("hydraulic_tortuosity", "Σ|u| / Σ u_axis over the cell-centred velocities of the sample"),
    ("permeameter", "sample between fluid reservoirs joined through the periodic seam, where a pump plane imposes a pressure jump; Δp is the drop between the sample's inlet and outlet faces (plane means over open cells)"),
    ("sample_length_m", "lowest to highest sphere point, rounded up to whole cells (the image length for images)"),
];

/// The grid in the summary.
#[derive(Clone, Debug, Serialize)]
pub struct GridSummary {
    /// Cells along x, y, z.
    pub dims: [usize; 3],
    /// Cell edge (m).
    pub voxel_size_m: f64,
    /// Lower corner (m).
    pub origin_m: [f64; 3],
    /// Cells.
    pub cells: usize,
    /// Cell planes of the sample along the axis.
    pub sample_cell_planes: [usize; 2],
    /// Open cross-section (m²).
    pub open_area_m2: f64,
}

/// What `flow` measured (summary.json): the measurement and the run.
#[derive(Clone, Debug, Serialize)]
pub struct FlowSummary {
    /// Permeability, conductivities, velocities, tortuosity.
    #[serde(flatten)]
    pub measurement: Measurement,
    /// Equations solved.
    pub solver: Solver,
    /// Precision of the Stokes solver's stored work vectors, as used (f32
    /// or f64).
    pub krylov_storage: KrylovStorage,
    /// Flow axis.
    pub axis: &'static str,
    /// The grid.
    pub grid: GridSummary,
    /// Porosity of all cells of the grid (reservoirs and walls included).
    pub grid_porosity_whole_box: f64,
    /// What the input was.
    pub input: InputInfo,
    /// The pore fluid.
    pub fluid: Fluid,
    /// g for the hydraulic conductivity (m/s²).
    pub gravity_m_s2: f64,
    /// Whether the sample is impermeable (k = 0: no connected pore path).
    pub impermeable: bool,
    /// Why, when it is.
    pub impermeable_reason: Option<String>,
    /// Whether the steady criterion was met.
    pub converged: bool,
    /// Iterations (or time steps).
    pub iterations: usize,
    /// Last residual.
    pub residual: f64,
    /// Last relative flux change.
    pub flux_change: f64,
    /// Wall time of the setup (s).
    pub setup_time_s: f64,
    /// Wall time of the solve (s).
    pub solve_time_s: f64,
    /// Wall time in all (s).
    pub wall_time_s: f64,
    /// Peak resident memory (bytes), if known.
    pub peak_memory_bytes: Option<u64>,
    /// Worker threads.
    pub threads: usize,
    /// Implausible inputs and results outside the solver's regime.
    pub warnings: Vec<String>,
    /// What each quantity means.
    pub conventions: std::collections::BTreeMap<&'static str, &'static str>,
}

/// Why no streamlines may be traced through a flow, or `None` for a
/// converged flow through a permeable sample: paths through no flow, or
/// through a field that is not the steady one, would look like results.
/// `impermeable` is the reason a sample has k = 0, when it has.
pub fn not_traceable(impermeable: Option<&str>, converged: bool) -> Option<String> {
    match (impermeable, converged) {
        (Some(why), _) => Some(format!("the sample is impermeable ({why})")),
        (None, false) => Some(
            "the flow did not converge (a field that is not the steady one would give paths \
             that look like results); solve again with more iterations"
                .into(),
        ),
        (None, true) => None,
    }
}

/// Warnings on a solved flow on cells of `h` (m): a Stokes result at a
/// Reynolds number where inertia matters, a transient solve at a cell
/// Reynolds number where central advection oscillates, a hydraulic gradient
/// far from laboratory values.
pub fn regime_warnings(cfg: &FlowConfig, m: &Measurement, h: f64) -> Vec<String> {
    let mut w = Vec::new();
    if cfg.solver == Solver::Stokes && m.reynolds_number > 1.0 {
        w.push(format!(
            "Reynolds number {} above 1: inertia matters and the steady Stokes k is its Re → 0 \
             limit (inertia lowers k by a few per cent at Re ≈ 5); lower the drive or use \
             --solver navier-stokes",
            crate::numerics::display((m.reynolds_number * 100.0).round() / 100.0)
        ));
    }
    let cell_re = cfg.fluid.density_kg_m3 * m.max_speed_m_s * h / cfg.fluid.viscosity_pa_s;
    if cfg.solver == Solver::NavierStokes && cell_re > 2.0 {
        w.push(format!(
            "cell Reynolds number {} above 2: the central advection of the transient solver \
             may oscillate; refine the grid or lower the drive",
            crate::numerics::display((cell_re * 100.0).round() / 100.0)
        ));
    }
    let gradient = m.pressure_drop_pa
        / (cfg.fluid.density_kg_m3 * crate::material::STANDARD_GRAVITY_M_S2 * m.sample_length_m);
    if !(1e-3..=30.0).contains(&gradient) {
        w.push(format!(
            "hydraulic gradient {} is far from laboratory values (about 0.01–30): the drive is \
             implausible for a permeameter",
            crate::numerics::display((gradient * 1e3).round() / 1e3)
        ));
    }
    w
}

impl FlowSummary {
    /// The summary of a solved experiment.
    pub fn new(
        cfg: &FlowConfig,
        prepared: &Prepared,
        solved: &Solved,
        setup_s: f64,
        wall_time_s: f64,
        peak_memory_bytes: Option<u64>,
    ) -> Self {
        let setup = &prepared.setup;
        let g = &setup.grid;
        FlowSummary {
            measurement: solved.measurement.clone(),
            solver: cfg.solver,
            krylov_storage: cfg.storage(),
            axis: ["x", "y", "z"][setup.axis],
            grid: GridSummary {
                dims: g.dims,
                voxel_size_m: g.voxel_size,
                origin_m: [g.origin.x, g.origin.y, g.origin.z],
                cells: g.len(),
                sample_cell_planes: setup.sample_planes,
                open_area_m2: setup.area_m2,
            },
            grid_porosity_whole_box: g.porosity(),
            input: prepared.input.clone(),
            fluid: cfg.fluid,
            gravity_m_s2: crate::material::STANDARD_GRAVITY_M_S2,
            impermeable: solved.impermeable.is_some(),
            impermeable_reason: solved.impermeable.clone(),
            converged: solved.info.converged,
            iterations: solved.info.iterations,
            residual: solved.info.residual,
            flux_change: solved.info.flux_change,
            setup_time_s: setup_s,
            solve_time_s: solved.solve_s,
            wall_time_s,
            peak_memory_bytes,
            threads: rayon::current_num_threads(),
            warnings: prepared
                .warnings
                .iter()
                .cloned()
                .chain(regime_warnings(cfg, &solved.measurement, setup.geo.h))
                .collect(),
            conventions: FLOW_CONVENTIONS.iter().copied().collect(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Only a converged flow through a permeable sample is traced; an
    /// impermeable one is refused with its reason, first.
    #[test]
    fn only_a_converged_permeable_flow_is_traceable() {
        assert_eq!(not_traceable(None, true), None);
        let why = not_traceable(Some("no pore path"), false).unwrap();
        assert!(why.contains("impermeable (no pore path)"), "{why}");
        let why = not_traceable(None, false).unwrap();
        assert!(why.contains("did not converge"), "{why}");
    }

    /// A grid that fits with f32 work vectors but not with f64 ones is
    /// refused in f64 with the way out named, and accepted in f32; one that
    /// fits neither is refused without it. Nothing is allocated: the
    /// estimate comes first.
    #[test]
    fn the_memory_refusal_names_f32_storage_when_that_would_fit() {
        let avail = crate::machine::available_memory().expect("Linux reports MemAvailable");
        let per_cell = |s| permeameter::stokes_bytes_per_cell(s);
        // Halfway between the two limits, as a cube.
        let cells = 0.9
            * avail
            * 0.5
            * (1.0 / per_cell(KrylovStorage::F64) + 1.0 / per_cell(KrylovStorage::F32));
        let n = cells.cbrt().round() as usize;
        let e = estimate([n; 3], 1e-5, KrylovStorage::F64).unwrap_err();
        assert!(matches!(e, Error::OutOfMemory(_)), "{e}");
        assert!(e.to_string().contains("--krylov-storage f32"), "{e}");
        let ok = estimate([n; 3], 1e-5, KrylovStorage::F32).unwrap();
        assert_eq!(ok.bytes, (n as f64).powi(3) * per_cell(KrylovStorage::F32));
        let huge = estimate([4 * n; 3], 1e-5, KrylovStorage::F64).unwrap_err();
        assert!(!huge.to_string().contains("krylov"), "{huge}");
    }
}
