//! The coupled experiment (`porelab couple`): DEM spheres settling through a
//! resolved fluid in a closed box.
//!
//! [`CoupleConfig`] is the experiment as given (units in the key names,
//! unknown keys rejected; the defaults are ten Cate et al.'s (2002) E2 case
//! at 6 cells per diameter); [`CoupleConfig::setup`] builds the coupled
//! [`Suspension`]; [`CoupleRun`] advances it step by step on state the caller
//! owns, with [`Record`] the rows of the particle time series and
//! [`CoupleSummary`] the typed report.

use crate::couple::fluid::{BoxFluid, FluidParams};
use crate::couple::suspension::{CoupledStep, Suspension};
use crate::dem::{World, WorldParams};
use crate::error::{require_positive, require_range, Error, Result};
use crate::material::Solid;
use glam::DVec3;
use serde::{Deserialize, Serialize};

/// A `porelab couple` experiment.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CoupleConfig {
    /// The fluid.
    pub fluid: FluidCfg,
    /// The box and its grid.
    #[serde(rename = "box")]
    pub domain: BoxCfg,
    /// The spheres' material.
    #[serde(default)]
    pub particles: ParticleCfg,
    /// Spheres placed one by one, released at rest.
    #[serde(default)]
    pub sphere: Vec<SphereCfg>,
    /// Many spheres placed at random, after the `[[sphere]]`s.
    #[serde(default)]
    pub cloud: Option<CloudCfg>,
    /// Measure the settled bed (and deposit the same spheres dry).
    #[serde(default)]
    pub bed: Option<BedCfg>,
    /// Duration, step and output.
    #[serde(default)]
    pub run: RunCfg,
    /// A reference terminal velocity to compare with (a measurement or a
    /// correlation: `source` says which).
    #[serde(default)]
    pub reference: Option<ReferenceCfg>,
}

/// `[fluid]`.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FluidCfg {
    /// Density (kg/m³).
    pub density_kg_m3: f64,
    /// Dynamic viscosity (Pa s).
    pub viscosity_pa_s: f64,
}

/// `[box]`: a closed box with no-slip walls, from the origin.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BoxCfg {
    /// Edges along x, y, z (m).
    pub size_m: [f64; 3],
    /// Cell edge (m); every edge must hold a whole number of cells.
    pub cell_size_m: f64,
}

/// `[particles]`: the spheres' solid (the box walls are glass).
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ParticleCfg {
    /// Density (kg/m³).
    pub density_kg_m3: f64,
    /// Young's modulus (Pa).
    pub youngs_modulus_pa: f64,
    /// Poisson's ratio.
    pub poisson_ratio: f64,
    /// Sliding friction coefficient.
    pub friction: f64,
    /// Dry coefficient of restitution.
    pub restitution: f64,
    /// Surface roughness (m): the smallest gap the lubrication force sees;
    /// by default 1 µm (at most 1 % of the effective radius).
    #[serde(default)]
    pub roughness_m: Option<f64>,
}

impl Default for ParticleCfg {
    /// Nylon, as ten Cate et al.'s sphere.
    fn default() -> Self {
        let s = crate::couple::ten_cate::nylon();
        ParticleCfg {
            density_kg_m3: s.density_kg_m3,
            youngs_modulus_pa: s.youngs_modulus_pa,
            poisson_ratio: s.poisson_ratio,
            friction: s.friction,
            restitution: s.restitution,
            roughness_m: None,
        }
    }
}

/// `[[sphere]]`.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SphereCfg {
    /// Centre at release (m).
    pub position_m: [f64; 3],
    /// Diameter (m).
    pub diameter_m: f64,
}

/// `[cloud]`: spheres placed at random without overlap (random sequential
/// addition, largest first) in a layer of the box, released at rest.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CloudCfg {
    /// Number of spheres.
    pub count: usize,
    /// Smallest and largest diameter (m); uniform between them.
    pub diameter_m: [f64; 2],
    /// Heights between which the spheres lie whole (m).
    pub z_range_m: [f64; 2],
    /// Clearance between spheres, and from the walls, at release (m);
    /// by default one cell.
    #[serde(default)]
    pub gap_m: Option<f64>,
    /// Seed of the placement and of the diameters.
    #[serde(default = "seed")]
    pub seed: u64,
}

fn seed() -> u64 {
    1
}

impl CloudCfg {
    fn validate(&self, cfg: &CoupleConfig) -> Result<()> {
        if self.count == 0 {
            return Err(Error::invalid("cloud.count", 0, "give at least one sphere"));
        }
        let [d0, d1] = self.diameter_m;
        require_positive("cloud.diameter_m[0]", d0)?;
        if d1 < d0 {
            return Err(Error::invalid(
                "cloud.diameter_m[1]",
                d1,
                &format!("must be at least cloud.diameter_m[0] = {d0} m"),
            ));
        }
        let [z0, z1] = self.z_range_m;
        let lz = cfg.domain.size_m[2];
        require_range("cloud.z_range_m[0]", z0, 0.0, lz)?;
        if z1 > lz || z1 - z0 < d1 {
            return Err(Error::invalid(
                "cloud.z_range_m[1]",
                z1,
                &format!(
                    "must lie at most at the lid ({lz} m) and at least a largest diameter ({d1} m) above cloud.z_range_m[0] = {z0} m"
                ),
            ));
        }
        if let Some(g) = self.gap_m {
            require_range("cloud.gap_m", g, 0.0, d1)?;
        }
        Ok(())
    }
}

/// `[bed]`: when present, the run ends when every sphere is at rest (or at
/// `run.duration_s`), and the bed is measured: free surface, void ratio, and
/// their profile; with `dry_comparison`, the same spheres from the same
/// release are also deposited without fluid.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BedCfg {
    /// Also deposit the spheres dry, as a reference.
    #[serde(default = "yes")]
    pub dry_comparison: bool,
    /// Rest: the RMS speed of the spheres below this (m/s); by default
    /// 0.005 √(g d) for the mean diameter d, the tolerance of `pack`.
    #[serde(default)]
    pub rest_speed_m_s: Option<f64>,
}

fn yes() -> bool {
    true
}

/// `[run]`.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RunCfg {
    /// Simulated time (s).
    #[serde(default = "duration")]
    pub duration_s: f64,
    /// Interval between ParaView frames (s).
    #[serde(default = "frame_interval")]
    pub frame_interval_s: f64,
    /// Courant number of the fluid step.
    #[serde(default = "cfl")]
    pub cfl: f64,
    /// Longest fluid step (s).
    #[serde(default = "max_dt")]
    pub max_dt_s: f64,
}

fn duration() -> f64 {
    3.0
}
fn frame_interval() -> f64 {
    0.1
}
fn cfl() -> f64 {
    0.3
}
fn max_dt() -> f64 {
    0.01
}

impl Default for RunCfg {
    fn default() -> Self {
        RunCfg {
            duration_s: duration(),
            frame_interval_s: frame_interval(),
            cfl: cfl(),
            max_dt_s: max_dt(),
        }
    }
}

/// `[reference]`.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ReferenceCfg {
    /// Where the number comes from.
    pub source: String,
    /// Measured terminal (largest) settling velocity (m/s).
    pub terminal_velocity_m_s: f64,
}

/// The first line of a checkpoint names its format.
const CHECKPOINT_FORMAT: &str = "porelab couple checkpoint 1";

/// The experiment as JSON text without `run.duration_s`, which a resumed run
/// may change.
fn resumable_text(cfg: &CoupleConfig) -> String {
    let mut c = cfg.clone();
    c.run.duration_s = 0.0;
    serde_json::to_string(&c).expect("a config serialises")
}

/// One row of `particles.csv`.
#[derive(Clone, Copy, Debug, Serialize)]
pub struct Record {
    /// Time (s).
    pub time_s: f64,
    /// Sphere id (order in the file).
    pub id: usize,
    /// Centre (m).
    pub position_m: [f64; 3],
    /// Velocity over the last step: displacement / Δt (m/s).
    pub velocity_m_s: [f64; 3],
    /// Hydrodynamic force of the last step (N).
    pub force_n: [f64; 3],
    /// Hydrodynamic torque of the last step (N m).
    pub torque_n_m: [f64; 3],
}

/// The header of `particles.csv`.
pub const CSV_HEADER: &str =
    "time_s,id,x_m,y_m,z_m,vx_m_s,vy_m_s,vz_m_s,fx_n,fy_n,fz_n,tx_n_m,ty_n_m,tz_n_m";

impl Record {
    /// The record of a row written by [`Record::csv`] (exact: the numbers are
    /// written in their shortest exact form).
    pub fn parse(line: &str) -> Option<Record> {
        let v: Vec<f64> = line
            .split(',')
            .map(|x| x.parse().ok())
            .collect::<Option<Vec<f64>>>()?;
        if v.len() != 14 {
            return None;
        }
        let three = |k: usize| [v[k], v[k + 1], v[k + 2]];
        Some(Record {
            time_s: v[0],
            id: v[1] as usize,
            position_m: three(2),
            velocity_m_s: three(5),
            force_n: three(8),
            torque_n_m: three(11),
        })
    }

    /// The CSV row.
    pub fn csv(&self) -> String {
        let [x, y, z] = self.position_m;
        let [u, v, w] = self.velocity_m_s;
        let [fx, fy, fz] = self.force_n;
        let [tx, ty, tz] = self.torque_n_m;
        format!(
            "{},{},{x:e},{y:e},{z:e},{u:e},{v:e},{w:e},{fx:e},{fy:e},{fz:e},{tx:e},{ty:e},{tz:e}",
            self.time_s, self.id
        )
    }
}

/// Wall-time model of a coupled step: about this many cell updates per
/// second on two threads (40 × 40 × 64 cells, 0.045–0.057 s per step, this
/// machine, 2026-12-24), in proportion to the threads up to two, plus
/// [`ASSUMED_SECONDS_PER_SPHERE_STEP`] per sphere.
pub const ASSUMED_CELL_STEPS_PER_S: f64 = 1.8e6;

/// The cost of a sphere per coupled step on two threads (s): its faces in
/// the coupled solve, its DEM sub-steps and the iterations a crowd of them
/// adds (fitted to examples/sedimentation.toml, 300 spheres on 40 × 40 ×
/// 110 cells, 0.478 s per step over the whole run, this machine, 2026-12-24).
pub const ASSUMED_SECONDS_PER_SPHERE_STEP: f64 = 1.3e-3;

/// What a run will take.
#[derive(Clone, Copy, Debug, Serialize)]
pub struct CoupleEstimate {
    /// Fluid cells.
    pub cells: usize,
    /// Cells per diameter of the smallest sphere.
    pub cells_per_diameter: f64,
    /// Fluid steps at the longest step (a lower bound).
    pub steps: usize,
    /// Memory (bytes).
    pub bytes: f64,
    /// Wall time (s) at the longest step.
    pub seconds: f64,
}

impl CoupleConfig {
    /// Checks every value; errors name the key.
    pub fn validate(&self) -> Result<()> {
        self.validated_spheres().map(|_| ())
    }

    /// [`Self::validate`], returning every sphere ([`Self::spheres`], placed
    /// once).
    fn validated_spheres(&self) -> Result<Vec<SphereCfg>> {
        require_positive("fluid.density_kg_m3", self.fluid.density_kg_m3)?;
        require_positive("fluid.viscosity_pa_s", self.fluid.viscosity_pa_s)?;
        let h = self.domain.cell_size_m;
        require_positive("box.cell_size_m", h)?;
        for (a, &l) in self.domain.size_m.iter().enumerate() {
            require_positive(&format!("box.size_m[{a}]"), l)?;
            let n = l / h;
            if (n - n.round()).abs() > 1e-6 * n || n.round() < 4.0 {
                return Err(Error::invalid(
                    &format!("box.size_m[{a}]"),
                    l,
                    &format!(
                        "must hold a whole number (≥ 4) of cells of box.cell_size_m = {h} m (it holds {n:.3})"
                    ),
                ));
            }
        }
        let p = &self.particles;
        self.solid().validate("particles")?;
        require_positive("particles.density_kg_m3", p.density_kg_m3)?;
        if let Some(k) = p.roughness_m {
            if !(k > 0.0 && k <= h) {
                return Err(Error::invalid(
                    "particles.roughness_m",
                    k,
                    &format!("must be positive and at most one cell (box.cell_size_m = {h} m)"),
                ));
            }
        }
        if let Some(c) = &self.cloud {
            c.validate(self)?;
        }
        if let Some(b) = &self.bed {
            if let Some(v) = b.rest_speed_m_s {
                require_positive("bed.rest_speed_m_s", v)?;
            }
        }
        let spheres = self.spheres()?;
        if spheres.is_empty() {
            return Err(Error::invalid(
                "sphere",
                "[]",
                "give at least one [[sphere]] with position_m and diameter_m, or a [cloud]",
            ));
        }
        let explicit = self.sphere.len();
        for (i, s) in spheres.iter().enumerate() {
            let key = if i < explicit {
                format!("sphere[{i}]")
            } else {
                format!("cloud (sphere {i})")
            };
            require_positive(&format!("{key}.diameter_m"), s.diameter_m)?;
            let r = 0.5 * s.diameter_m;
            for a in 0..3 {
                let x = s.position_m[a];
                if x - r < 0.0 || x + r > self.domain.size_m[a] {
                    return Err(Error::invalid(
                        &format!("{key}.position_m[{a}]"),
                        x,
                        &format!(
                            "the sphere must lie inside the box: between {r} and {} m",
                            self.domain.size_m[a] - r
                        ),
                    ));
                }
            }
            if s.diameter_m < 4.0 * h {
                return Err(Error::invalid(
                    &format!("{key}.diameter_m"),
                    s.diameter_m,
                    &format!(
                        "resolves the sphere with {:.1} cells; at least 4 cells per diameter are needed (lower box.cell_size_m)",
                        s.diameter_m / h
                    ),
                ));
            }
            // The cloud's own spheres are placed apart; check every pair
            // with a [[sphere]].
            for (j, o) in spheres.iter().enumerate().take(i.min(explicit)) {
                let d = DVec3::from_array(s.position_m).distance(DVec3::from_array(o.position_m));
                if d < 0.5 * (s.diameter_m + o.diameter_m) {
                    return Err(Error::invalid(
                        &format!("{key}.position_m"),
                        format!("{:?}", s.position_m),
                        &format!("overlaps sphere[{j}]"),
                    ));
                }
            }
        }
        let r = &self.run;
        require_positive("run.duration_s", r.duration_s)?;
        require_positive("run.frame_interval_s", r.frame_interval_s)?;
        require_range("run.cfl", r.cfl, 0.01, 1.0)?;
        require_positive("run.max_dt_s", r.max_dt_s)?;
        if let Some(re) = &self.reference {
            require_positive("reference.terminal_velocity_m_s", re.terminal_velocity_m_s)?;
        }
        Ok(spheres)
    }

    /// Every sphere: the `[[sphere]]`s, then the `[cloud]`'s, placed from its
    /// seed (the same list every time).
    pub fn spheres(&self) -> Result<Vec<SphereCfg>> {
        let mut out = self.sphere.clone();
        if let Some(c) = &self.cloud {
            let mut rng = crate::rng::Rng::new(c.seed, 0xc1_0d);
            let [d0, d1] = c.diameter_m;
            let radii: Vec<f64> = (0..c.count).map(|_| 0.5 * rng.range(d0, d1)).collect();
            let gap = c.gap_m.unwrap_or(self.domain.cell_size_m);
            let [z0, z1] = c.z_range_m;
            let [lx, ly, _] = self.domain.size_m;
            let pos = crate::lab::placement::place_in_slab(
                &radii,
                crate::lab::placement::Footprint::Rect([lx, ly]),
                z0,
                z1 - z0,
                gap,
                &mut rng,
            )
            .map_err(|e| {
                Error::invalid(
                    "cloud.count",
                    c.count,
                    &format!(
                        "does not fit between the heights cloud.z_range_m = {:?} m with a clearance of {gap} m ({e}): lower cloud.count or widen the range",
                        c.z_range_m
                    ),
                )
            })?;
            out.extend(pos.iter().zip(&radii).map(|(p, r)| SphereCfg {
                position_m: p.to_array(),
                diameter_m: 2.0 * r,
            }));
        }
        Ok(out)
    }

    /// The number of spheres, without placing the cloud.
    pub fn sphere_count(&self) -> usize {
        self.sphere.len() + self.cloud.as_ref().map_or(0, |c| c.count)
    }

    /// The smallest diameter given (m), without placing the cloud.
    fn smallest_diameter(&self) -> f64 {
        let cloud = self
            .cloud
            .as_ref()
            .map_or(f64::INFINITY, |c| c.diameter_m[0]);
        self.sphere
            .iter()
            .map(|s| s.diameter_m)
            .fold(cloud, f64::min)
    }

    fn solid(&self) -> Solid {
        let p = &self.particles;
        Solid {
            youngs_modulus_pa: p.youngs_modulus_pa,
            poisson_ratio: p.poisson_ratio,
            density_kg_m3: p.density_kg_m3,
            friction: p.friction,
            rolling_friction: 0.0,
            restitution: p.restitution,
        }
    }

    /// Cells along x, y, z.
    pub fn dims(&self) -> [usize; 3] {
        self.domain
            .size_m
            .map(|l| (l / self.domain.cell_size_m).round() as usize)
    }

    /// Size, memory and time, before any work.
    pub fn estimate(&self) -> CoupleEstimate {
        let cells: usize = self.dims().iter().product();
        let d_min = self.smallest_diameter();
        let r = &self.run;
        let by_speed = r.duration_s * self.expected_speed_m_s() / (r.cfl * self.domain.cell_size_m);
        let steps = (r.duration_s / r.max_dt_s).max(by_speed).ceil() as usize;
        let threads = rayon::current_num_threads().min(2) as f64;
        let per_step = cells as f64 / ASSUMED_CELL_STEPS_PER_S
            + self.sphere_count() as f64 * ASSUMED_SECONDS_PER_SPHERE_STEP;
        CoupleEstimate {
            cells,
            cells_per_diameter: d_min / self.domain.cell_size_m,
            steps,
            // Velocity, guess, advection ×2, CG vectors ×4, scratch: about
            // 40 f64 per cell with the multigrid.
            bytes: 40.0 * 8.0 * cells as f64,
            seconds: steps as f64 * per_step * 2.0 / threads,
        }
    }

    /// The settling speed to expect of the largest sphere (m/s): Stokes's
    /// Δρ g d²/(18 μ), at most Newton's √(4 Δρ g d/(3 · 0.44 ρ_f)); it sets
    /// the step length through the Courant number.
    fn expected_speed_m_s(&self) -> f64 {
        let d = self
            .sphere
            .iter()
            .map(|s| s.diameter_m)
            .chain(self.cloud.as_ref().map(|c| c.diameter_m[1]))
            .fold(0.0, f64::max);
        let (rho_f, mu) = (self.fluid.density_kg_m3, self.fluid.viscosity_pa_s);
        let drho = (self.particles.density_kg_m3 - rho_f).abs();
        let g = crate::material::STANDARD_GRAVITY_M_S2;
        let stokes = drho * g * d * d / (18.0 * mu);
        let newton = (4.0 * drho * g * d / (3.0 * 0.44 * rho_f)).sqrt();
        stokes.min(newton)
    }

    /// The DEM world of the spheres at release: the material, the box's
    /// bottom and sides as walls (the lid is not one), the spheres in order.
    fn world(&self, spheres: &[SphereCfg]) -> Result<World> {
        let mut world = World::new(WorldParams::new(self.solid(), Solid::glass()))?;
        world.walls.base_z = Some(0.0);
        world.walls.box_xy = Some([self.domain.size_m[0], self.domain.size_m[1]]);
        for s in spheres {
            world.add_sphere(DVec3::from_array(s.position_m), 0.5 * s.diameter_m, 0, 0);
        }
        Ok(world)
    }

    /// The coupled fluid and spheres at release.
    pub fn setup(&self) -> Result<Suspension> {
        self.setup_with(&self.validated_spheres()?)
    }

    /// [`Self::setup`] with the validated `spheres`.
    fn setup_with(&self, spheres: &[SphereCfg]) -> Result<Suspension> {
        let params = FluidParams {
            cfl: self.run.cfl,
            max_dt_s: self.run.max_dt_s,
            ..FluidParams::default()
        };
        let fluid = BoxFluid::new(
            self.dims(),
            self.domain.cell_size_m,
            [false; 3],
            self.fluid.viscosity_pa_s / self.fluid.density_kg_m3,
            params,
        )?;
        let world = self.world(spheres)?;
        let r_min = 0.5 * self.smallest_diameter();
        let limits = world.time_step_limits(r_min, 0.5);
        let mut s = Suspension::new(fluid, world, self.fluid.density_kg_m3, limits.auto_s)?;
        s.lubrication.roughness_m = self.particles.roughness_m;
        Ok(s)
    }

    /// The records of every sphere now.
    pub fn records(s: &Suspension) -> Vec<Record> {
        let p = s.world.particles.in_input_order();
        (0..p.len())
            .map(|i| {
                let hy = s.hydro(i);
                Record {
                    time_s: s.time(),
                    id: i,
                    position_m: p.pos[i].to_array(),
                    velocity_m_s: s.velocity(i).to_array(),
                    force_n: hy.force.to_array(),
                    torque_n_m: hy.torque.to_array(),
                }
            })
            .collect()
    }
}

/// The reference terminal velocity beside the simulated one.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct ReferenceComparison {
    /// Where the reference comes from.
    pub source: String,
    /// The reference (m/s).
    pub terminal_velocity_m_s: f64,
    /// The largest settling speed of sphere 0 (m/s).
    pub simulated_m_s: f64,
    /// simulated / reference − 1.
    pub relative_error: f64,
}

/// What a coupled run did: the measures of `summary.json`.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct CoupleSummary {
    /// Cells along x, y, z.
    pub grid: [usize; 3],
    /// Cells per diameter of the smallest sphere.
    pub cells_per_diameter: f64,
    /// Fluid steps.
    pub steps: usize,
    /// DEM sub-steps in all.
    pub dem_substeps: usize,
    /// Mean CG iterations of the coupled viscous solve per step.
    #[serde(default)]
    pub mean_viscous_iterations: f64,
    /// Mean multigrid V-cycles of the projection per step.
    #[serde(default)]
    pub mean_pressure_cycles: f64,
    /// Simulated time (s).
    pub simulated_time_s: f64,
    /// Largest speed of each sphere (m/s).
    pub largest_speed_m_s: Vec<f64>,
    /// Reynolds number ρ_f v d/μ of each sphere's largest speed.
    pub reynolds_number_of_largest_speed: Vec<f64>,
    /// The comparison with `[reference]`, if given.
    pub reference: Option<ReferenceComparison>,
    /// Wall time per coupled step (s).
    pub seconds_per_step: f64,
    /// Wall time per simulated second.
    pub seconds_per_simulated_second: f64,
    /// The lubrication model.
    pub lubrication: String,
    /// How the fluid's force acts on the DEM.
    pub force_coupling: String,
    /// The settled bed, with `[bed]`, once measured.
    #[serde(default)]
    pub bed: Option<BedReport>,
}

/// A bed of spheres at the end of a deposition.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct BedMeasure {
    /// Simulated time of the deposition (s).
    pub time_s: f64,
    /// Whether every sphere was at rest ([`BedCfg::rest_speed_m_s`]).
    pub at_rest: bool,
    /// RMS speed of the spheres (m/s).
    pub rms_speed_m_s: f64,
    /// Mean height of the free surface seen from above (m).
    pub surface_height_m: f64,
    /// Void ratio between the bottom and the free surface.
    pub void_ratio: f64,
    /// Void ratio between one largest diameter above the bottom and one below
    /// the surface (the bulk, without the layering at the bottom and the
    /// roughness of the top); `None` when the bed is thinner than three
    /// diameters.
    pub core_void_ratio: Option<f64>,
    /// Void ratio in slices one mean diameter thick.
    pub profile: Vec<crate::measure::Slice>,
}

/// The settled bed in the fluid beside the same spheres deposited dry.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct BedReport {
    /// Settled in the fluid.
    pub wet: BedMeasure,
    /// The same spheres from the same release, without fluid (air).
    pub dry: Option<BedMeasure>,
    /// Wet void ratio − dry void ratio: what the fluid changes.
    pub void_ratio_change: Option<f64>,
}

impl BedReport {
    /// The beds measured: `("wet", …)` and, if deposited, `("dry", …)`.
    pub fn beds(&self) -> impl Iterator<Item = (&'static str, &BedMeasure)> {
        std::iter::once(("wet", &self.wet)).chain(self.dry.iter().map(|d| ("dry", d)))
    }

    /// Why the report is not a settled bed's: the beds not at rest when
    /// their deposition ended; `None` when both are.
    pub fn not_at_rest(&self) -> Option<String> {
        let moving: Vec<String> = self
            .beds()
            .filter(|(_, m)| !m.at_rest)
            .map(|(what, m)| {
                format!(
                    "the {what} bed is not at rest after {:.2} s (RMS speed {:.2e} m/s)",
                    m.time_s, m.rms_speed_m_s
                )
            })
            .collect();
        (!moving.is_empty()).then(|| moving.join("; "))
    }
}

impl CoupleSummary {
    /// The fastest sphere: its id and largest speed (m/s).
    pub fn fastest(&self) -> (usize, f64) {
        self.largest_speed_m_s
            .iter()
            .copied()
            .enumerate()
            .fold((0, 0.0), |a, (i, v)| if v > a.1 { (i, v) } else { a })
    }
}

/// A coupled run in progress: the suspension and what it did so far.
pub struct CoupleRun<'a> {
    cfg: &'a CoupleConfig,
    /// Every sphere of the experiment, in id order.
    spheres: Vec<SphereCfg>,
    /// The fluid and the spheres.
    pub suspension: Suspension,
    /// The report so far.
    pub summary: CoupleSummary,
    step_seconds: f64,
}

impl<'a> CoupleRun<'a> {
    /// The experiment `cfg` at release.
    pub fn new(cfg: &'a CoupleConfig) -> Result<Self> {
        let spheres = cfg.validated_spheres()?;
        let suspension = cfg.setup_with(&spheres)?;
        let est = cfg.estimate();
        let n = spheres.len();
        Ok(CoupleRun {
            cfg,
            spheres,
            suspension,
            summary: CoupleSummary {
                grid: cfg.dims(),
                cells_per_diameter: est.cells_per_diameter,
                steps: 0,
                dem_substeps: 0,
                mean_viscous_iterations: 0.0,
                mean_pressure_cycles: 0.0,
                simulated_time_s: 0.0,
                largest_speed_m_s: vec![0.0; n],
                reynolds_number_of_largest_speed: vec![0.0; n],
                reference: None,
                seconds_per_step: 0.0,
                seconds_per_simulated_second: 0.0,
                lubrication: format!(
                    "normal Stokes lubrication force below a gap of one cell, at every DEM \
                     sub-step; gaps floored at the roughness {}",
                    cfg.particles.roughness_m.map_or(
                        format!(
                            "{} m (at most 0.01 R_e)",
                            crate::couple::lubrication::DEFAULT_ROUGHNESS_M
                        ),
                        |r| format!("{r} m")
                    )
                ),
                force_coupling: "hydrodynamic force and torque held over the DEM sub-steps \
                                 of each fluid step"
                    .into(),
                bed: None,
            },
            step_seconds: 0.0,
        })
    }

    /// The checkpoint of the run now: a JSON line (the experiment, the
    /// report so far and the caller's `extra`) and the suspension's state as
    /// little-endian f64 ([`Suspension::save_state`]).
    pub fn checkpoint(&self, extra: serde_json::Value) -> Vec<u8> {
        let values = self.suspension.save_state();
        let header = serde_json::json!({
            "format": CHECKPOINT_FORMAT,
            "experiment": resumable_text(self.cfg),
            "summary": self.summary,
            "step_seconds": self.step_seconds,
            "values": values.len(),
            "extra": extra,
        });
        crate::io::checkpoint::encode(&header, &values)
    }

    /// The run of `cfg` continued from the checkpoint `bytes` (from file
    /// `name`), and the caller's `extra`. Refused when the experiment
    /// differs from the checkpoint's in anything but `run.duration_s`.
    pub fn resume(
        cfg: &'a CoupleConfig,
        bytes: &[u8],
        name: &str,
    ) -> Result<(Self, serde_json::Value)> {
        let announced = |h: &serde_json::Value| h["values"].as_u64().unwrap_or(0) as usize;
        let (header, values) =
            crate::io::checkpoint::decode(bytes, name, CHECKPOINT_FORMAT, announced)?;
        if header["experiment"].as_str() != Some(resumable_text(cfg).as_str()) {
            return Err(Error::Procedure(format!(
                "{name} was written for another experiment: only run.duration_s may change \
                 on --resume; run without --resume to start again"
            )));
        }
        let bad = |why: &str| Error::Io {
            path: name.into(),
            message: format!("not a porelab couple checkpoint: {why}"),
        };
        let mut run = CoupleRun::new(cfg)?;
        run.suspension.restore_state(&values)?;
        run.summary =
            serde_json::from_value(header["summary"].clone()).map_err(|e| bad(&e.to_string()))?;
        run.step_seconds = header["step_seconds"].as_f64().unwrap_or(0.0);
        Ok((run, header["extra"].clone()))
    }

    /// Whether `run.duration_s` is reached or, with `[bed]`, every sphere is
    /// at rest.
    pub fn done(&self) -> bool {
        self.suspension.time() >= self.cfg.run.duration_s * (1.0 - 1e-12)
            || (self.cfg.bed.is_some() && self.at_rest().0)
    }

    /// Every sphere, in id order.
    pub fn spheres(&self) -> &[SphereCfg] {
        &self.spheres
    }

    /// Whether the spheres are at rest (after ten steps: they start at
    /// rest): the RMS speed below the rest speed and none ten times faster;
    /// and the RMS speed (m/s).
    fn at_rest(&self) -> (bool, f64) {
        let s = &self.suspension;
        let n = self.spheres.len();
        let (sum2, max2) = (0..n)
            .map(|i| s.velocity(i).length_squared())
            .fold((0.0, 0.0f64), |(a, m), v2| (a + v2, m.max(v2)));
        let (rms, max) = ((sum2 / n as f64).sqrt(), max2.sqrt());
        let tol = self.cfg.rest_speed();
        (
            self.summary.steps >= 10 && rms < tol && max < 10.0 * tol,
            rms,
        )
    }

    /// With `[bed]`: measures the bed now into the summary's `bed` and,
    /// with `dry_comparison`, deposits the same spheres dry; returns the dry
    /// world.
    pub fn measure_bed(&mut self) -> Result<Option<World>> {
        if self.cfg.bed.is_none() {
            return Ok(None);
        }
        let (at_rest, rms) = self.at_rest();
        let wet =
            self.cfg
                .bed_measure(&self.suspension.world, self.suspension.time(), at_rest, rms);
        let (world, dry) = match self.cfg.bed.as_ref().is_some_and(|b| b.dry_comparison) {
            true => {
                let (w, m) = self.cfg.deposit_dry(&self.spheres)?;
                (Some(w), Some(m))
            }
            false => (None, None),
        };
        let change = dry.as_ref().map(|d| wet.void_ratio - d.void_ratio);
        self.summary.bed = Some(BedReport {
            wet,
            dry,
            void_ratio_change: change,
        });
        Ok(world)
    }

    /// The spheres now.
    pub fn records(&self) -> Vec<Record> {
        CoupleConfig::records(&self.suspension)
    }

    /// One coupled step (the advective limit, capped by `run.max_dt_s` and
    /// the time left); returns the spheres after it. A sphere that reaches
    /// the lid ends the run with an error: the bottom and the sides are DEM
    /// walls, the lid is not.
    pub fn step(&mut self) -> Result<(CoupledStep, Vec<Record>)> {
        crate::interrupt::check()?;
        let (cfg, s) = (self.cfg, &mut self.suspension);
        let dt = s
            .next_dt(cfg.run.max_dt_s)
            .min(cfg.run.duration_s - s.time());
        let clock = std::time::Instant::now();
        let info = s.step(dt)?;
        self.step_seconds += clock.elapsed().as_secs_f64();
        let now = self.records();
        cfg.check_inside(&now, &self.spheres)?;
        let nu = cfg.fluid.viscosity_pa_s / cfg.fluid.density_kg_m3;
        let sm = &mut self.summary;
        sm.steps += 1;
        sm.dem_substeps += info.dem_substeps;
        let w = 1.0 / sm.steps as f64;
        sm.mean_viscous_iterations +=
            w * (info.fluid.viscous_iterations as f64 - sm.mean_viscous_iterations);
        sm.mean_pressure_cycles +=
            w * (info.fluid.pressure_cycles as f64 - sm.mean_pressure_cycles);
        sm.simulated_time_s = self.suspension.time();
        for (i, r) in now.iter().enumerate() {
            let v = DVec3::from_array(r.velocity_m_s).length();
            if v > sm.largest_speed_m_s[i] {
                sm.largest_speed_m_s[i] = v;
                sm.reynolds_number_of_largest_speed[i] = v * self.spheres[i].diameter_m / nu;
            }
        }
        sm.reference = cfg.reference.as_ref().map(|re| ReferenceComparison {
            source: re.source.clone(),
            terminal_velocity_m_s: re.terminal_velocity_m_s,
            simulated_m_s: sm.largest_speed_m_s[0],
            relative_error: sm.largest_speed_m_s[0] / re.terminal_velocity_m_s - 1.0,
        });
        sm.seconds_per_step = self.step_seconds / sm.steps as f64;
        sm.seconds_per_simulated_second = self.step_seconds / sm.simulated_time_s;
        Ok((info, now))
    }
}

impl CoupleConfig {
    /// Refuses spheres past the lid (the bottom and the sides are DEM walls,
    /// the lid is not).
    fn check_inside(&self, now: &[Record], spheres: &[SphereCfg]) -> Result<()> {
        for (r, sp) in now.iter().zip(spheres) {
            if r.position_m[2] > self.domain.size_m[2] - 0.5 * sp.diameter_m {
                return Err(Error::Procedure(format!(
                    "sphere {} touched the lid of the box, which is not a DEM wall (t = {:.3} s)",
                    r.id, r.time_s
                )));
            }
        }
        Ok(())
    }

    /// The rest speed of `[bed]` (m/s): as given, or 0.005 √(g d) for the
    /// mean diameter d.
    fn rest_speed(&self) -> f64 {
        let given = self.bed.as_ref().and_then(|b| b.rest_speed_m_s);
        given.unwrap_or_else(|| {
            let d = self.mean_diameter();
            0.005 * (crate::material::STANDARD_GRAVITY_M_S2 * d).sqrt()
        })
    }

    fn mean_diameter(&self) -> f64 {
        let mut sum: f64 = self.sphere.iter().map(|s| s.diameter_m).sum();
        if let Some(c) = &self.cloud {
            sum += c.count as f64 * 0.5 * (c.diameter_m[0] + c.diameter_m[1]);
        }
        sum / self.sphere_count().max(1) as f64
    }

    /// The bed of `world`'s spheres after `time_s` (s) of deposition.
    fn bed_measure(&self, world: &World, time_s: f64, at_rest: bool, rms: f64) -> BedMeasure {
        let p = world.particles.in_input_order();
        let bed = crate::measure::BoxBed {
            pos: &p.pos,
            radii: &p.radius,
            size_xy: [self.domain.size_m[0], self.domain.size_m[1]],
        };
        let d_min = 2.0 * p.radius.iter().cloned().fold(f64::INFINITY, f64::min);
        let d_max = 2.0 * p.radius.iter().cloned().fold(0.0, f64::max);
        let top = bed.surface_height(0.25 * d_min);
        let core = (top - 2.0 * d_max > d_max).then(|| bed.void_ratio_between(d_max, top - d_max));
        BedMeasure {
            time_s,
            at_rest,
            rms_speed_m_s: rms,
            surface_height_m: top,
            void_ratio: bed.void_ratio_between(0.0, top),
            core_void_ratio: core,
            profile: bed.slice_profile(self.mean_diameter(), top),
        }
    }

    /// The spheres from the same release deposited without fluid, in the
    /// same box, until at rest (10 s at most): the world and its bed.
    pub fn deposit_dry(&self, spheres: &[SphereCfg]) -> Result<(World, BedMeasure)> {
        let mut world = self.world(spheres)?;
        let g = crate::material::STANDARD_GRAVITY_M_S2;
        let z_top = spheres.iter().map(|s| s.position_m[2]).fold(0.0, f64::max);
        let impact = (2.0 * g * z_top).sqrt();
        let limits = world.time_step_limits(0.5 * self.smallest_diameter(), impact);
        world.set_time_step(None, &limits)?;
        let tol = self.rest_speed();
        let criterion = crate::lab::settle::SteadyCriterion {
            speed_tolerance_m_s: tol,
            check_interval_s: 0.01,
            max_time_s: 10.0,
        };
        let fall = (2.0 * z_top / g).sqrt();
        let mut stepper = crate::dem::Stepper::new();
        let info = crate::lab::settle::settle(
            &mut world,
            &mut stepper,
            0,
            fall,
            &criterion,
            &mut |_, _| {},
        );
        let bed = self.bed_measure(&world, info.time_s, info.steady, info.rms_speed_m_s);
        Ok((world, bed))
    }
}

/// A sphere's approach to the bottom (or to another sphere) and its rebound.
#[derive(Clone, Copy, Debug, Serialize)]
pub struct Rebound {
    /// Dynamic viscosity of the fluid (Pa s).
    pub viscosity_pa_s: f64,
    /// Largest approach speed before the first contact (m/s).
    pub impact_speed_m_s: f64,
    /// Stokes number of the approach, ρ_p v d/(9μ).
    pub stokes_number: f64,
    /// Reynolds number of the approach, ρ_f v d/μ.
    pub reynolds_number: f64,
    /// Largest speed away after the contact / the impact speed.
    pub effective_restitution: f64,
    /// The dry restitution of the contact: the bottom's (glass) or the
    /// particles' for a sphere landing on another.
    pub dry_restitution: f64,
}

/// A steel sphere (d = 6 mm, 7800 kg/m³) dropped from 40 mm onto the bottom
/// of a 36 × 36 × 60 mm box of a fluid of density 1000 kg/m³ and viscosity
/// `viscosity_pa_s`, at 6 cells per diameter: the rebound experiment of
/// Gondret, Lance & Petit (2002) on one grid.
pub fn rebound_config(viscosity_pa_s: f64) -> CoupleConfig {
    CoupleConfig {
        fluid: FluidCfg {
            density_kg_m3: 1000.0,
            viscosity_pa_s,
        },
        domain: BoxCfg {
            size_m: [0.036, 0.036, 0.06],
            cell_size_m: 0.001,
        },
        particles: ParticleCfg {
            density_kg_m3: 7800.0,
            youngs_modulus_pa: 2e11,
            poisson_ratio: 0.3,
            friction: 0.3,
            restitution: 0.97,
            roughness_m: None,
        },
        sphere: vec![SphereCfg {
            position_m: [0.018, 0.018, 0.04],
            diameter_m: 0.006,
        }],
        cloud: None,
        bed: None,
        run: RunCfg {
            duration_s: 1.0,
            frame_interval_s: 1.0,
            cfl: 0.3,
            max_dt_s: 0.002,
        },
        reference: None,
    }
}

/// [`rebound_config`] with a second, identical steel sphere resting on the
/// bottom under the falling one: a sphere–sphere collision in the fluid
/// (SIMSOLS Figs. 4–5; Yang & Hunt 2006 for the experiments).
pub fn sphere_collision_config(viscosity_pa_s: f64) -> CoupleConfig {
    let mut cfg = rebound_config(viscosity_pa_s);
    cfg.sphere.push(SphereCfg {
        position_m: [0.018, 0.018, 0.003],
        diameter_m: 0.006,
    });
    cfg
}

/// Drops sphere 0 of `cfg` onto the bottom (or onto another sphere) and
/// measures its rebound: the impact speed is the largest approach speed to
/// the nearest surface (along the line of centres for a sphere) before it
/// first turns away within a cell of it faster than 0.1 % of its approach
/// (the approach, before the last gap's drainage slows it); the rebound is
/// the largest speed away (the displacement over a fluid step / Δt) until it
/// comes back; 0 when it settles without turning.
pub fn measure_rebound(cfg: &CoupleConfig) -> Result<Rebound> {
    let mut run = CoupleRun::new(cfg)?;
    let (r, d) = (0.5 * cfg.sphere[0].diameter_m, cfg.sphere[0].diameter_m);
    let h = cfg.domain.cell_size_m;
    // The rebound starts when the sphere turns away within a cell of the
    // surface it approaches (the contact itself lasts microseconds, inside
    // one fluid step): the bottom, or the nearest other sphere, along the
    // line of centres.
    let mut rebounding = false;
    let (mut approach, mut up, mut gap): (f64, f64, f64) = (0.0, 0.0, f64::INFINITY);
    let mut on_sphere = false;
    while !run.done() {
        let (_, now) = run.step()?;
        let x0 = DVec3::from_array(now[0].position_m);
        let v0 = DVec3::from_array(now[0].velocity_m_s);
        // (gap, normal speed away from the surface) to the bottom, then to
        // each other sphere.
        let mut near = (x0.z - r, v0.z, false);
        for (o, sp) in now.iter().zip(run.spheres()).skip(1) {
            let dx = x0 - DVec3::from_array(o.position_m);
            let g = dx.length() - r - 0.5 * sp.diameter_m;
            if g < near.0 {
                let n = dx.normalize();
                near = (g, (v0 - DVec3::from_array(o.velocity_m_s)).dot(n), true);
            }
        }
        let v_n;
        (gap, v_n, on_sphere) = near;
        if !rebounding {
            approach = approach.max(-v_n);
            // A drift away below 0.1 % of the approach is the film's
            // settling, not a rebound.
            rebounding = v_n > 1e-3 * approach && gap < h;
        }
        if rebounding {
            if v_n < 0.0 {
                break;
            }
            up = up.max(v_n);
        }
    }
    // A sphere that settles into the last cell without turning does not
    // rebound; one still farther off did not arrive.
    if !rebounding && gap > h {
        return Err(Error::Procedure(format!(
            "the sphere did not reach the bottom or another sphere in {} s (gap {gap:.2e} m)",
            cfg.run.duration_s
        )));
    }
    let v = approach;
    let (mu, rho_p, rho_f) = (
        cfg.fluid.viscosity_pa_s,
        cfg.particles.density_kg_m3,
        cfg.fluid.density_kg_m3,
    );
    Ok(Rebound {
        viscosity_pa_s: mu,
        impact_speed_m_s: v,
        stokes_number: rho_p * v * d / (9.0 * mu),
        reynolds_number: rho_f * v * d / mu,
        effective_restitution: up / v,
        dry_restitution: if on_sphere {
            cfg.particles.restitution
        } else {
            Solid::glass().restitution
        },
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A run continued from a checkpoint taken while beads touch (each other
    /// and the walls, their tangential springs loaded) goes on exactly as
    /// the uninterrupted run: the DEM's contact state is in the checkpoint.
    #[test]
    fn a_run_resumed_while_beads_touch_is_the_uninterrupted_run() {
        let mut cfg = rebound_config(0.05);
        cfg.domain = BoxCfg {
            size_m: [0.0096, 0.0096, 0.008],
            cell_size_m: 0.0004,
        };
        cfg.particles = ParticleCfg {
            density_kg_m3: 2500.0,
            youngs_modulus_pa: 1e8,
            poisson_ratio: 0.25,
            friction: 0.3,
            restitution: 0.5,
            // Rough enough that the films drain to contact within the run.
            roughness_m: Some(1e-5),
        };
        cfg.sphere.clear();
        cfg.cloud = Some(CloudCfg {
            count: 12,
            diameter_m: [0.0018, 0.0022],
            z_range_m: [0.0, 0.0056],
            gap_m: Some(1e-5),
            seed: 3,
        });
        let mut whole = CoupleRun::new(&cfg).unwrap();
        for _ in 0..60 {
            whole.step().unwrap();
        }
        let p = whole.suspension.world.particles.in_input_order();
        let touching = (0..p.len()).any(|i| {
            p.pos[i].z < p.radius[i]
                || (0..i).any(|j| p.pos[i].distance(p.pos[j]) < p.radius[i] + p.radius[j])
        });
        assert!(touching, "no contact at the checkpoint");
        let bytes = whole.checkpoint(serde_json::Value::Null);
        let (mut resumed, _) = CoupleRun::resume(&cfg, &bytes, "test").unwrap();
        for _ in 0..30 {
            let (_, a) = whole.step().unwrap();
            let (_, b) = resumed.step().unwrap();
            let (a, b): (Vec<String>, Vec<String>) = (
                a.iter().map(Record::csv).collect(),
                b.iter().map(Record::csv).collect(),
            );
            assert_eq!(a, b);
        }
    }

    /// The drops of `config(μ)` for the viscosities `MU` (default `mu`),
    /// with the roughness `ROUGHNESS_M` if set, each printed and checked as
    /// it comes: the fluid takes energy (never above the dry restitution),
    /// none is left below St 10, and more at a higher Stokes number.
    fn rebounds_against_the_stokes_number(mu: &[f64], config: fn(f64) -> CoupleConfig) {
        let list: Vec<f64> = std::env::var("MU").map_or(mu.to_vec(), |s| {
            s.split(',').map(|x| x.parse().unwrap()).collect()
        });
        let roughness: Option<f64> = std::env::var("ROUGHNESS_M")
            .ok()
            .map(|s| s.parse().unwrap());
        let mut last: Option<Rebound> = None;
        for mu in list {
            let mut cfg = config(mu);
            cfg.particles.roughness_m = roughness;
            let r = measure_rebound(&cfg).unwrap();
            eprintln!(
                "μ {mu} Pa s: impact {:.4} m/s, St {:.1}, Re {:.1}, e/e_dry {:.3} (e_dry {}; exp(−35/St) = {:.3})",
                r.impact_speed_m_s,
                r.stokes_number,
                r.reynolds_number,
                r.effective_restitution / r.dry_restitution,
                r.dry_restitution,
                (-35.0 / r.stokes_number).exp()
            );
            let e = r.effective_restitution;
            assert!(e < r.dry_restitution, "{r:?}");
            if r.stokes_number < 10.0 {
                assert_eq!(e, 0.0, "{r:?}");
            }
            if let Some(l) = last.filter(|l| l.stokes_number < r.stokes_number) {
                assert!(e >= l.effective_restitution, "{l:?} then {r:?}");
            }
            last = Some(r);
        }
    }

    /// A steel sphere falling onto a second one resting on the bottom: the
    /// effective restitution against the Stokes number, printed
    /// (`cargo test --release -p porelab --lib sphere_collision -- --ignored --nocapture`;
    /// MU, ROUGHNESS_M as below; figures in docs/findings.md).
    #[test]
    #[ignore = "minutes; a documented command"]
    fn sphere_collision_against_the_stokes_number() {
        rebounds_against_the_stokes_number(&[0.3, 0.1, 0.05, 0.03], sphere_collision_config);
    }

    /// The fluid damps the rebound as the Stokes number falls (Gondret et
    /// al. 2002: no rebound below St ≈ 10, e/e_dry → 1 above St ≈ 1000;
    /// Legendre et al. 2006 fit e/e_dry = exp(−35/St)): printed for five
    /// viscosities with
    /// `cargo test --release -p porelab --lib rebound -- --ignored --nocapture`
    /// (MU=a,b,… for other viscosities, ROUGHNESS_M for the roughness;
    /// figures in docs/findings.md).
    #[test]
    #[ignore = "about two minutes; a documented command"]
    fn rebound_against_the_stokes_number() {
        rebounds_against_the_stokes_number(&[1.0, 0.3, 0.1, 0.05, 0.03], rebound_config);
    }
}
