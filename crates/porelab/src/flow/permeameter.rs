//! The two flow experiments and what they report.
//!
//! * **Periodic cell**: the grid is one period of a periodic medium; a body
//!   force f (N/m³) in the fluid stands for a mean pressure gradient, and
//!   k = μ q / f with q the superficial (Darcy) velocity.
//! * **Permeameter**: the sample between two fluid reservoirs along the flow
//!   axis, inside its cylindrical mould (no-slip, exact wall distances) or, for
//!   an image, sealed sides ([`Sides`]). The reservoirs are joined through the
//!   periodic seam of the grid, across which the pressure jumps by J: the
//!   pump. A uniform force density f = J / L_grid on every fluid face is
//!   exactly the same discrete problem (P = p − f x is the physical pressure;
//!   its jump collects at the seam), and it keeps the computed p periodic and
//!   small, which MINRES resolves in fewer iterations than a jump on one plane
//!   of faces (a circular tube: 20 against 61; the quick packing: 350 against
//!   385) or a force in the sample only (48 and 412). The pressure drop across the
//!   sample, Δp = P̄(inlet face) − P̄(outlet face) (plane means over the open
//!   cells), is measured, and since Stokes flow is linear the solution is scaled
//!   so that Δp equals the requested drop exactly. k = μ q L / Δp with q = Q / A,
//!   Q the volumetric flow, A the open cross-section (π R² in the mould) and L
//!   the sample length (lowest to highest sphere point, rounded up to whole
//!   cells).
//!
//! Hydraulic conductivity (Darcy convention) K = k ρ g / μ. The SIMSOLS Table 1
//! convention K_s = ⟨v⟩ L ρ g / Δp uses the mean pore velocity ⟨v⟩ = q / n, so
//! K_s = K / n.

use super::geometry::{coords, face_distances_spheres, is_solid_face, Cylinder, FaceGeometry};
use super::navier_stokes::{self, TransientParams};
use super::solution::{FlowField, HistoryRow, SolveInfo};
use super::stokes::{self, StokesParams};
use crate::error::{Error, Result};
use crate::material::Fluid;
use crate::voxel::VoxelGrid;
use glam::DVec3;
use rayon::prelude::*;
use serde::Serialize;

/// Which experiment a setup is.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Mode {
    /// One period of a periodic medium, body-force driven.
    Periodic,
    /// Sample between reservoirs, pressure-drop driven.
    Permeameter,
}

/// A grid ready to solve: geometry, solid fractions and the sample's place in it.
#[derive(Clone, Debug)]
pub struct FlowSetup {
    /// Face geometry (walls) of the whole grid.
    pub geo: FaceGeometry,
    /// Solid fraction of every cell (mould and any sleeve included), for output.
    pub grid: VoxelGrid,
    /// Flow axis (0, 1, 2).
    pub axis: usize,
    /// The experiment.
    pub mode: Mode,
    /// Cell planes of the sample along the axis: first, one past the last.
    pub sample_planes: [usize; 2],
    /// Open cross-section of the sample normal to the axis (m²).
    pub area_m2: f64,
    /// Porosity of the sample (exact for spheres, from the cells for images).
    pub porosity: f64,
    /// Length scale of the Reynolds number (m) and its name.
    pub reynolds_length: (f64, &'static str),
}

/// What a solve measured.
#[derive(Clone, Debug, Serialize)]
pub struct Measurement {
    /// The experiment.
    pub mode: Mode,
    /// Intrinsic permeability k (m²).
    pub permeability_m2: f64,
    /// Darcy hydraulic conductivity K = k ρ g / μ (m/s).
    pub hydraulic_conductivity_m_s: f64,
    /// SIMSOLS convention K_s = ⟨v⟩ L ρ g / Δp = K / n (m/s).
    pub hydraulic_conductivity_seepage_convention_m_s: f64,
    /// Superficial (Darcy) velocity q = Q / A (m/s).
    pub darcy_velocity_m_s: f64,
    /// Mean pore (seepage) velocity q / n (m/s).
    pub mean_pore_velocity_m_s: f64,
    /// Pressure drop across the sample (Pa); in a periodic cell f L.
    pub pressure_drop_pa: f64,
    /// Body force (N/m³) in a periodic cell; the pressure gradient Δp / L otherwise.
    pub body_force_n_m3: Option<f64>,
    /// Sample length along the flow axis (m).
    pub sample_length_m: f64,
    /// Porosity n of the sample.
    pub porosity: f64,
    /// Void ratio e = n / (1 − n).
    pub void_ratio: f64,
    /// Re = ρ q ℓ / μ.
    pub reynolds_number: f64,
    /// ℓ of the Reynolds number (m).
    pub reynolds_length_m: f64,
    /// What ℓ is.
    pub reynolds_length_scale: &'static str,
    /// Σ|u| / Σ u_axis over the cell-centred velocities of the sample.
    pub hydraulic_tortuosity: f64,
    /// Largest cell-centred speed in the grid (m/s).
    pub max_speed_m_s: f64,
}

impl FlowSetup {
    /// Spheres in a cylindrical mould about the z axis, on cells of edge `h`, with
    /// `reservoir_cells` of fluid below and above the sample. The sample spans
    /// `z_range` (m), by default the lowest to the highest sphere point.
    pub fn mould(
        pos: &[DVec3],
        radii: &[f64],
        mould_radius_m: f64,
        h: f64,
        reservoir_cells: usize,
        z_range: Option<[f64; 2]>,
    ) -> Result<Self> {
        crate::error::require_positive("mould radius (m)", mould_radius_m)?;
        crate::error::require_positive("voxel size (m)", h)?;
        let [z_lo, z_hi] = match z_range {
            Some(z) => z,
            None if pos.is_empty() => {
                return Err(Error::Procedure("the packing holds no spheres".into()))
            }
            None => [
                pos.iter()
                    .zip(radii)
                    .map(|(p, r)| p.z - r)
                    .fold(f64::INFINITY, f64::min),
                pos.iter()
                    .zip(radii)
                    .map(|(p, r)| p.z + r)
                    .fold(f64::NEG_INFINITY, f64::max),
            ],
        };
        if z_hi.is_nan() || z_lo.is_nan() || z_hi <= z_lo {
            return Err(Error::invalid(
                "sample extent",
                format!("{z_lo} … {z_hi} m"),
                "the top must lie above the bottom",
            ));
        }
        let (dims, ns, nr) = mould_layout(z_hi - z_lo, mould_radius_m, h, reservoir_cells)?;
        let nxy = dims[0];
        let half = 0.5 * nxy as f64 * h;
        let origin = DVec3::new(-half, -half, z_lo - nr as f64 * h);
        let mould = Cylinder {
            centre: [half, half],
            radius_m: mould_radius_m,
        };
        let d = face_distances_spheres(dims, h, origin, pos, radii, [false; 3], Some(mould));
        let geo = FaceGeometry::from_distances(dims, h, &d);
        let mut grid = VoxelGrid::new(dims, h, origin);
        grid.rasterize_spheres(pos, radii, [false; 3], 4);
        grid.fill_outside_cylinder(mould.centre, mould_radius_m, 4);
        let length = ns as f64 * h;
        let sample = crate::measure::void_ratio::MouldSample {
            pos,
            radii,
            radius: mould_radius_m,
            z_base: z_lo,
            z_top: z_lo + length,
        };
        let e = sample.void_ratio();
        let mean_d = 2.0 * radii.iter().sum::<f64>() / radii.len().max(1) as f64;
        let reynolds_length = if radii.is_empty() {
            (2.0 * mould_radius_m, "mould diameter")
        } else {
            (mean_d, "mean sphere diameter")
        };
        Ok(FlowSetup {
            geo,
            grid,
            axis: 2,
            mode: Mode::Permeameter,
            sample_planes: [nr, nr + ns],
            area_m2: std::f64::consts::PI * mould_radius_m * mould_radius_m,
            porosity: if e.is_finite() { e / (1.0 + e) } else { 1.0 },
            reynolds_length,
        })
    }

    /// One period `box_m` of a periodic sphere packing (lower corner at the
    /// origin), cells of edge close to `h` (each edge holds a whole number of cells).
    pub fn periodic_spheres(
        pos: &[DVec3],
        radii: &[f64],
        box_m: [f64; 3],
        h: f64,
        axis: usize,
    ) -> Result<Self> {
        check_axis(axis)?;
        crate::error::require_positive("voxel size (m)", h)?;
        for (a, &l) in box_m.iter().enumerate() {
            crate::error::require_positive(["box x (m)", "box y (m)", "box z (m)"][a], l)?;
        }
        let lmax = box_m.iter().cloned().fold(0.0, f64::max);
        let nmax = (lmax / h).round().max(4.0);
        let h = lmax / nmax;
        let mut dims = [0usize; 3];
        for a in 0..3 {
            let n = box_m[a] / h;
            if (n - n.round()).abs() > 1e-3 * n.max(1.0) || n.round() < 1.0 {
                return Err(Error::invalid(
                    "box",
                    format!("{:?} m", box_m),
                    &format!(
                        "every edge must hold a whole number of cells of {h:.4e} m; edge {a} holds {n:.3}"
                    ),
                ));
            }
            dims[a] = n.round() as usize;
        }
        let d = face_distances_spheres(dims, h, DVec3::ZERO, pos, radii, [true; 3], None);
        let geo = FaceGeometry::from_distances(dims, h, &d);
        let mut grid = VoxelGrid::new(dims, h, DVec3::ZERO);
        grid.rasterize_spheres(pos, radii, [true; 3], 4);
        let mean_d = 2.0 * radii.iter().sum::<f64>() / radii.len().max(1) as f64;
        let porosity = grid.porosity();
        Ok(FlowSetup {
            geo,
            grid,
            axis,
            mode: Mode::Periodic,
            sample_planes: [0, dims[axis]],
            area_m2: (box_m[0] * box_m[1] * box_m[2]) / box_m[axis],
            porosity,
            reynolds_length: (mean_d, "mean sphere diameter"),
        })
    }

    /// An image as one period of a periodic medium.
    pub fn periodic_image(grid: VoxelGrid, axis: usize) -> Result<Self> {
        check_axis(axis)?;
        let geo = FaceGeometry::from_image(&grid);
        let n = grid.dims;
        let h = grid.voxel_size;
        let area = (n[0] * n[1] * n[2] / n[axis]) as f64 * h * h;
        let porosity = grid.porosity();
        Ok(FlowSetup {
            geo,
            axis,
            mode: Mode::Periodic,
            sample_planes: [0, n[axis]],
            area_m2: area,
            porosity,
            reynolds_length: (0.0, "square root of the permeability"),
            grid,
        })
    }

    /// An image in a permeameter: `reservoir_cells` of fluid before and after it
    /// along `axis`, its lateral sides closed as `sides` says.
    pub fn image_permeameter(
        image: &VoxelGrid,
        axis: usize,
        reservoir_cells: usize,
        sides: Sides,
    ) -> Result<Self> {
        check_axis(axis)?;
        let n = image.dims;
        let h = image.voxel_size;
        let nr = reservoir_cells.max(2);
        let (dims, offset) = image_layout(n, axis, nr, sides);
        let mut grid = VoxelGrid::new(
            dims,
            h,
            image.origin - DVec3::from_array(offset.map(|o| o as f64 * h)),
        );
        let len = grid.len();
        grid.solid = (0..len)
            .into_par_iter()
            .map(|m| {
                let c = coords(dims, m);
                let mut inside = true;
                let mut lateral_out = false;
                let mut q = [0usize; 3];
                for a in 0..3 {
                    let x = c[a] as isize - offset[a] as isize;
                    if x < 0 || x >= n[a] as isize {
                        inside = false;
                        if a != axis {
                            lateral_out = true;
                        }
                    } else {
                        q[a] = x as usize;
                    }
                }
                if inside {
                    image.solid[image.index(q[0], q[1], q[2])]
                } else if lateral_out {
                    1.0
                } else {
                    0.0
                }
            })
            .collect();
        let sealed = std::array::from_fn(|a| sides == Sides::Sealed && a != axis);
        let geo = FaceGeometry::from_image_sealed(&grid, sealed);
        let area = (n[0] * n[1] * n[2] / n[axis]) as f64 * h * h;
        let porosity = image.porosity();
        Ok(FlowSetup {
            geo,
            grid,
            axis,
            mode: Mode::Permeameter,
            sample_planes: [nr, nr + n[axis]],
            area_m2: area,
            porosity,
            reynolds_length: (0.0, "square root of the permeability"),
        })
    }

    /// Sample length along the axis (m).
    pub fn sample_length_m(&self) -> f64 {
        (self.sample_planes[1] - self.sample_planes[0]) as f64 * self.geo.h
    }

    /// Fails with a clear message when no fluid path joins inlet and outlet.
    pub fn check_connected(&self) -> Result<()> {
        if self.geo.percolates(self.axis) {
            Ok(())
        } else {
            Err(Error::Procedure(format!(
                "no connected pore path along {} from inlet to outlet: the sample is \
                 impermeable at this resolution ({} m cells); refine the grid",
                ["x", "y", "z"][self.axis],
                self.geo.h
            )))
        }
    }

    /// F of [`Self::physical_pressure`] at the centre of cell plane `k` (m): its
    /// distance along the axis from the grid's lower face.
    fn forced_length(&self, k: usize) -> f64 {
        (k as f64 + 0.5) * self.geo.h
    }

    /// Mean physical pressure P = p − f F on the face before cell plane `k` (Pa).
    fn face_pressure(&self, field: &FlowField, f: f64, k: usize) -> f64 {
        let at =
            |k: usize| field.plane_pressure(&self.geo, self.axis, k) - f * self.forced_length(k);
        0.5 * (at(k - 1) + at(k))
    }

    /// Mean physical pressure on the sample's inlet face minus that on its outlet
    /// face (Pa), for a field driven by [`Self::force`] `f` (N/m³).
    fn sample_pressure_drop(&self, field: &FlowField, f: f64) -> Result<f64> {
        let [k0, k1] = self.sample_planes;
        let dp = self.face_pressure(field, f, k0) - self.face_pressure(field, f, k1);
        if dp.is_nan() || dp <= 0.0 {
            return Err(Error::Procedure(format!(
                "the drive produced no pressure drop across the sample ({dp:e} Pa)"
            )));
        }
        Ok(dp)
    }

    /// The drive of a solve: the force density `f` (N/m³) on every fluid face of
    /// the flow axis.
    fn force(&self, f: f64) -> Vec<f64> {
        vec![f; self.geo.len()]
    }

    /// Turns the periodic pressure of a permeameter solve (force density `f`)
    /// into the physical pressure P = p − f x_axis, zero on average over the
    /// outlet face.
    fn physical_pressure(&self, field: &mut FlowField, f: f64) {
        let n = self.geo.dims;
        let outlet = self.face_pressure(field, f, self.sample_planes[1]);
        let axis = self.axis;
        let forced: Vec<f64> = (0..n[axis]).map(|k| self.forced_length(k)).collect();
        field.p.par_iter_mut().enumerate().for_each(|(m, p)| {
            *p -= f * forced[coords(n, m)[axis]] + outlet;
        });
    }

    fn check_inputs(&self, fluid: &Fluid, drive: f64) -> Result<()> {
        fluid.validate()?;
        if self.mode == Mode::Periodic
            && self
                .geo
                .diagonal
                .iter()
                .flatten()
                .all(|&d| !is_solid_face(d))
        {
            return Err(Error::invalid(
                "sample",
                "a periodic cell without solid",
                "a body force accelerates the fluid without bound, so there is no steady flow \
                 (k is infinite); give an image or packing with solid, or use the permeameter",
            ));
        }
        crate::error::require_positive(
            match self.mode {
                Mode::Periodic => "body_force_n_m3",
                Mode::Permeameter => "pressure_drop_pa",
            },
            drive,
        )?;
        self.check_connected()
    }

    /// Solves steady Stokes flow driven by `drive`: the pressure drop across the
    /// sample (Pa) in a permeameter, the body force (N/m³) in a periodic cell.
    pub fn solve_stokes(
        &self,
        fluid: &Fluid,
        drive: f64,
        params: &StokesParams,
        on_iteration: &mut dyn FnMut(&HistoryRow),
    ) -> Result<(FlowField, SolveInfo, Measurement)> {
        self.check_inputs(fluid, drive)?;
        // A permeameter starts from the gradient Δp / L everywhere.
        let f = match self.mode {
            Mode::Periodic => drive,
            Mode::Permeameter => drive / self.sample_length_m(),
        };
        let mu = fluid.viscosity_pa_s;
        let (mut field, info) =
            stokes::solve_uniform(&self.geo, self.axis, mu, f, params, on_iteration)?;
        if self.mode == Mode::Permeameter {
            // Stokes flow is linear in the drive: scale to the requested drop.
            let s = drive / self.sample_pressure_drop(&field, f)?;
            for a in 0..3 {
                field.u[a].par_iter_mut().for_each(|u| *u *= s);
            }
            field.p.par_iter_mut().for_each(|p| *p *= s);
            self.physical_pressure(&mut field, f * s);
        }
        let m = self.measure(&field, fluid, drive);
        Ok((field, info, m))
    }

    /// Marches the transient Navier–Stokes equations (inertia kept) to steady
    /// state. In a permeameter the drive is set from a Stokes solve so that the
    /// drop across the sample is `drive` at Re → 0; the drop reported is the
    /// one measured on the Navier–Stokes field.
    pub fn solve_navier_stokes(
        &self,
        fluid: &Fluid,
        drive: f64,
        params: &TransientParams,
        on_check: &mut dyn FnMut(&HistoryRow),
    ) -> Result<(FlowField, SolveInfo, Measurement)> {
        self.check_inputs(fluid, drive)?;
        let f = match self.mode {
            Mode::Periodic => drive,
            Mode::Permeameter => {
                let f1 = drive / self.sample_length_m();
                let (unit, _) = stokes::solve_uniform(
                    &self.geo,
                    self.axis,
                    fluid.viscosity_pa_s,
                    f1,
                    &StokesParams::default(),
                    &mut |_| {},
                )?;
                f1 * drive / self.sample_pressure_drop(&unit, f1)?
            }
        };
        let (mut field, info) = navier_stokes::solve(
            &self.geo,
            self.axis,
            fluid,
            &self.force(f),
            params,
            on_check,
        )?;
        let dp = match self.mode {
            Mode::Periodic => drive,
            Mode::Permeameter => {
                let dp = self.sample_pressure_drop(&field, f)?;
                self.physical_pressure(&mut field, f);
                dp
            }
        };
        let m = self.measure(&field, fluid, dp);
        Ok((field, info, m))
    }

    /// The measurement of a sample without a connected pore path from inlet
    /// to outlet: k = 0, no flow (`drive` as for a solve).
    pub fn impermeable_measurement(&self, fluid: &Fluid, drive: f64) -> Measurement {
        let field = FlowField::zeros(self.geo.dims, self.geo.h);
        let mut m = self.measure(&field, fluid, drive);
        m.hydraulic_tortuosity = f64::NAN;
        m
    }

    /// Why the sample is impermeable, when it is: no connected pore path along
    /// the axis at this resolution.
    pub fn impermeable_reason(&self) -> Option<String> {
        (!self.geo.percolates(self.axis)).then(|| {
            format!(
                "no connected pore path along {} from inlet to outlet at {:e} m cells: the pores \
                 are closed at this resolution (an all-solid sample, or pores narrower than a cell: \
                 refine the grid if the sample should be permeable)",
                ["x", "y", "z"][self.axis],
                self.geo.h
            )
        })
    }

    /// The measurements on a solved field; `drive` is the body force (periodic)
    /// or the pressure drop across the sample (permeameter).
    fn measure(&self, field: &FlowField, fluid: &Fluid, drive: f64) -> Measurement {
        let (n, h) = (self.geo.dims, self.geo.h);
        let length = self.sample_length_m();
        let (dp, body) = match self.mode {
            Mode::Periodic => (drive * length, Some(drive)),
            Mode::Permeameter => (drive, None),
        };
        // Q through the grid's cross-section, the same in every plane.
        let box_area = (n[0] * n[1] * n[2] / n[self.axis]) as f64 * h * h;
        let q = field.superficial_velocity(self.axis) * box_area / self.area_m2;
        let mu = fluid.viscosity_pa_s;
        let k = mu * q * length / dp;
        let cond = k * fluid.density_kg_m3 * crate::material::STANDARD_GRAVITY_M_S2 / mu;
        let por = self.porosity;
        let (ell, ell_name) = if self.reynolds_length.0 > 0.0 {
            self.reynolds_length
        } else {
            (k.sqrt(), self.reynolds_length.1)
        };
        Measurement {
            mode: self.mode,
            permeability_m2: k,
            hydraulic_conductivity_m_s: cond,
            hydraulic_conductivity_seepage_convention_m_s: cond / por,
            darcy_velocity_m_s: q,
            mean_pore_velocity_m_s: q / por,
            pressure_drop_pa: dp,
            body_force_n_m3: body.or(Some(dp / length)),
            sample_length_m: length,
            porosity: por,
            void_ratio: por / (1.0 - por),
            reynolds_number: fluid.density_kg_m3 * q * ell / mu,
            reynolds_length_m: ell,
            reynolds_length_scale: ell_name,
            hydraulic_tortuosity: field
                .hydraulic_tortuosity(self.axis, self.sample_planes[0]..self.sample_planes[1]),
            max_speed_m_s: field.max_speed(),
        }
    }
}

/// Bytes per cell of a steady Stokes solve in f64 (six MINRES vectors, the
/// shared velocity hierarchy, the pore-network hierarchy, geometry, image).
/// Measured peak RSS / cells on `bench flow` with a fixed mmap threshold
/// (`MALLOC_MMAP_THRESHOLD_=1048576`, so that freed vectors leave the
/// process): 248 at 128³ in f64 (257 before its velocity hierarchy went to
/// f32), 151 in f32; 148 at 256³ in f32 (its vectors are mmapped anyway);
/// the live heap of the 64³ image permeameter in f32 (valgrind massif): 152.
pub const STOKES_BYTES_PER_CELL: f64 = 256.0;

/// [`STOKES_BYTES_PER_CELL`] with the MINRES work vectors stored as `storage`.
pub fn stokes_bytes_per_cell(storage: super::stokes::KrylovStorage) -> f64 {
    use super::stokes::KrylovStorage;
    STOKES_BYTES_PER_CELL - KrylovStorage::F64.bytes_per_cell() + storage.bytes_per_cell()
}

/// Grid of a mould permeameter: dims (each a multiple of 8, for multigrid),
/// sample cells along z and reservoir cells below it.
pub fn mould_layout(
    sample_height_m: f64,
    mould_radius_m: f64,
    h: f64,
    reservoir_cells: usize,
) -> Result<([usize; 3], usize, usize)> {
    let round8 = |n: usize| n.div_ceil(8) * 8;
    let across = (2.0 * mould_radius_m / h).ceil() + 2.0;
    let along = (sample_height_m / h).ceil().max(1.0);
    if across * across * (along + 2.0 * reservoir_cells as f64) > 1e12 {
        return Err(Error::invalid(
            "resolution",
            format!("{h:e} m cells"),
            &format!(
                "a {:.0} × {:.0} × {:.0} cell grid is far beyond any memory; use coarser cells",
                across, across, along
            ),
        ));
    }
    let ns = along as usize;
    let nr = reservoir_cells.max(2);
    let nxy = round8(across as usize);
    Ok(([nxy, nxy, round8(ns + 2 * nr)], ns, nr))
}

/// How the lateral sides of an image in a permeameter are closed.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Sides {
    /// Joined periodically: one period of a medium that repeats sideways.
    Periodic,
    /// Walls on the sealed seams of the grid
    /// ([`super::geometry::FaceGeometry::sealed`]), the image filling the
    /// grid up to them (solid cells only where it is rounded up to a
    /// multiple of 8): the Stokes solver's.
    Sealed,
    /// A layer of solid voxels around the image, the grid rounded up to a
    /// multiple of 8 beyond it: the transient solver's, whose stencils are
    /// all periodic.
    SolidLayer,
}

/// Grid of an image permeameter: dims (multiples of 8 where not periodic,
/// for multigrid) and the image's offset in it.
pub fn image_layout(
    n: [usize; 3],
    axis: usize,
    reservoir_cells: usize,
    sides: Sides,
) -> ([usize; 3], [usize; 3]) {
    let round8 = |n: usize| n.div_ceil(8) * 8;
    let mut dims = [0; 3];
    let mut offset = [0; 3];
    for a in 0..3 {
        if a == axis {
            dims[a] = round8(n[a] + 2 * reservoir_cells);
            offset[a] = reservoir_cells;
        } else {
            match sides {
                Sides::Periodic => dims[a] = n[a],
                Sides::Sealed => dims[a] = round8(n[a].max(2)),
                Sides::SolidLayer => {
                    dims[a] = round8(n[a] + 2);
                    offset[a] = 1;
                }
            }
        }
    }
    (dims, offset)
}

fn check_axis(axis: usize) -> Result<()> {
    if axis > 2 {
        Err(Error::invalid("axis", axis, "must be x, y or z"))
    } else {
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The Stokes solver on an image with sealed sides (walls on the grid's
    /// seams, the image filling the grid) gives the flow of the same image
    /// inside a layer of solid voxels: k, the tortuosity and every face
    /// velocity of the sample agree to the solve's tolerance (1e-9 in the
    /// residual: 1e-7 here), on a random binary image whose spheres cut the
    /// sides, with 16 cells across (no rounding: the grid is the image) and
    /// with 13 (rounded up to 16: three solid cells beside the image).
    #[test]
    fn sealed_sides_are_the_solid_layer_without_its_cells() {
        use crate::numerics::linear_index;
        for across in [16, 13] {
            let (n, h) = ([across, across, 12], 1e-4);
            let mut image = VoxelGrid::new(n, h, DVec3::ZERO);
            let mut rng = crate::rng::Rng::new(9, across as u64);
            let centres: Vec<DVec3> = (0..14)
                .map(|_| {
                    DVec3::new(
                        rng.range(0.0, n[0] as f64 * h),
                        rng.range(0.0, n[1] as f64 * h),
                        rng.range(0.0, n[2] as f64 * h),
                    )
                })
                .collect();
            image.rasterize_spheres(&centres, &vec![2.2 * h; centres.len()], [false; 3], 1);
            let params = StokesParams {
                tolerance: 1e-9,
                flux_tolerance: 1e-9,
                krylov_storage: crate::flow::stokes::KrylovStorage::F64,
                ..StokesParams::default()
            };
            let solve = |sides| {
                let setup = FlowSetup::image_permeameter(&image, 2, 4, sides).unwrap();
                let (field, info, m) = setup
                    .solve_stokes(&Fluid::water_20c(), 40.0, &params, &mut |_| {})
                    .unwrap();
                assert!(info.converged, "{sides:?}: {info:?}");
                (setup, field, m)
            };
            let (s_sealed, f_sealed, m_sealed) = solve(Sides::Sealed);
            let (s_layer, f_layer, m_layer) = solve(Sides::SolidLayer);
            assert_eq!(s_sealed.geo.dims, [16, 16, 24]);
            assert_eq!(s_layer.geo.dims[0], if across == 16 { 24 } else { 16 });
            let dk = m_sealed.permeability_m2 / m_layer.permeability_m2 - 1.0;
            let dt = m_sealed.hydraulic_tortuosity - m_layer.hydraulic_tortuosity;
            eprintln!(
                "{across} across: k sealed {:.6e}, solid layer {:.6e} ({dk:+.1e}); tortuosity {dt:+.1e}",
                m_sealed.permeability_m2, m_layer.permeability_m2
            );
            assert!(m_sealed.permeability_m2 > 0.0);
            assert!(dk.abs() < 1e-7, "{dk}");
            assert!(dt.abs() < 1e-7, "{dt}");
            // Face a of sample cell c: cell c in the sealed grid, c + 1
            // across in the one with the layer.
            let umax = f_layer.u[2].iter().fold(0.0f64, |m, u| m.max(u.abs()));
            let (ds, dl) = (s_sealed.geo.dims, s_layer.geo.dims);
            for a in 0..3 {
                for k in 0..ds[2] {
                    for j in 0..n[1] {
                        for i in 0..n[0] {
                            let us = f_sealed.u[a][linear_index(ds, [i, j, k])];
                            let ul = f_layer.u[a][linear_index(dl, [i + 1, j + 1, k])];
                            assert!(
                                (us - ul).abs() <= 1e-6 * umax,
                                "{across} across, face {a} of cell {:?}: {us} against {ul}",
                                [i, j, k]
                            );
                        }
                    }
                }
            }
        }
    }

    /// Issue #3: the empty mould in permeameter mode is a circular tube; Hagen–
    /// Poiseuille gives k = R²/8 on the open area π R². Within 3 % at 32 cells
    /// across; streamlines are straight, so the hydraulic tortuosity is 1 (1e-6).
    #[test]
    fn empty_mould_is_a_hagen_poiseuille_tube() {
        let h = 1e-4;
        let r = 16.0 * h;
        let setup = FlowSetup::mould(&[], &[], r, h, 8, Some([0.0, 32.0 * h])).unwrap();
        let (_, info, m) = setup
            .solve_stokes(
                &Fluid::water_20c(),
                40.0,
                &StokesParams::default(),
                &mut |_| {},
            )
            .unwrap();
        assert!(info.converged);
        let err = m.permeability_m2 / (r * r / 8.0) - 1.0;
        eprintln!(
            "tube 32 cells across: k/(R²/8) − 1 = {err:+.3e}, tortuosity − 1 = {:.1e}, {} iterations",
            m.hydraulic_tortuosity - 1.0,
            info.iterations
        );
        assert!(err.abs() < 0.03, "{err}");
        assert!((m.hydraulic_tortuosity - 1.0).abs() < 1e-6);
        assert!((m.pressure_drop_pa - 40.0).abs() < 1e-9);
        assert_eq!(m.porosity, 1.0);
    }

    /// Issue #3: permeameter and periodic modes agree on the same sample interior.
    /// A simple-cubic array (c = 0.2, unit cell 1 mm, 20 cells) as an image: one
    /// periodic cell, and a column of 6 cells between reservoirs with periodic
    /// sides. The permeameter includes the entrance and exit of the flow at the
    /// sample faces, which the periodic cell has not; agreement within 2 %.
    #[test]
    fn permeameter_and_periodic_modes_agree() {
        let l = 1e-3;
        let n = 20;
        let h = l / n as f64;
        let a = l * (3.0 * 0.2 / (4.0 * std::f64::consts::PI)).cbrt();
        let cell = |cells: usize| {
            let mut g = VoxelGrid::new([n, n, n * cells], h, DVec3::ZERO);
            let centres: Vec<DVec3> = (0..cells)
                .map(|k| DVec3::new(0.5 * l, 0.5 * l, (k as f64 + 0.5) * l))
                .collect();
            g.rasterize_spheres(&centres, &vec![a; cells], [true, true, false], 4);
            g
        };
        let fluid = Fluid::water_20c();
        let p = StokesParams::default();
        let periodic = FlowSetup::periodic_image(cell(1), 2).unwrap();
        let (_, _, mp) = periodic.solve_stokes(&fluid, 1e3, &p, &mut |_| {}).unwrap();
        let column = FlowSetup::image_permeameter(&cell(6), 2, 10, Sides::Periodic).unwrap();
        let (_, info, mc) = column.solve_stokes(&fluid, 40.0, &p, &mut |_| {}).unwrap();
        assert!(info.converged);
        let diff = mc.permeability_m2 / mp.permeability_m2 - 1.0;
        eprintln!(
            "SC c = 0.2: periodic k = {:.4e} m², permeameter k = {:.4e} m² ({diff:+.3e}); \
             tortuosity {:.4} / {:.4}",
            mp.permeability_m2,
            mc.permeability_m2,
            mp.hydraulic_tortuosity,
            mc.hydraulic_tortuosity
        );
        assert!(diff.abs() < 0.02, "{diff}");
    }
}
