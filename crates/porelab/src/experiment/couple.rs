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
    /// The spheres, released at rest.
    pub sphere: Vec<SphereCfg>,
    /// Duration, step and output.
    #[serde(default)]
    pub run: RunCfg,
    /// A measured terminal velocity to compare with.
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
/// second on two threads (40 × 40 × 64 cells, 0.113–0.125 s per step, this
/// machine), in proportion to the threads up to two.
pub const ASSUMED_CELL_STEPS_PER_S: f64 = 8.0e5;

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
        if self.sphere.is_empty() {
            return Err(Error::invalid(
                "sphere",
                "[]",
                "give at least one [[sphere]] with position_m and diameter_m",
            ));
        }
        for (i, s) in self.sphere.iter().enumerate() {
            let key = format!("sphere[{i}]");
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
            for (j, o) in self.sphere.iter().enumerate().take(i) {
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
        Ok(())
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
        let d_min = self
            .sphere
            .iter()
            .map(|s| s.diameter_m)
            .fold(f64::INFINITY, f64::min);
        let steps = (self.run.duration_s / self.run.max_dt_s).ceil() as usize;
        let threads = rayon::current_num_threads().min(2) as f64;
        CoupleEstimate {
            cells,
            cells_per_diameter: d_min / self.domain.cell_size_m,
            steps,
            // Velocity, guess, advection ×2, CG vectors ×4, scratch: about
            // 40 f64 per cell with the multigrid.
            bytes: 40.0 * 8.0 * cells as f64,
            seconds: steps as f64 * cells as f64 / (ASSUMED_CELL_STEPS_PER_S * threads / 2.0),
        }
    }

    /// The coupled fluid and spheres at release.
    pub fn setup(&self) -> Result<Suspension> {
        self.validate()?;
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
        let mut world = World::new(WorldParams::new(self.solid(), Solid::glass()))?;
        world.walls.base_z = Some(0.0);
        for s in &self.sphere {
            world.add_sphere(DVec3::from_array(s.position_m), 0.5 * s.diameter_m, 0, 0);
        }
        let r_min = self
            .sphere
            .iter()
            .map(|s| 0.5 * s.diameter_m)
            .fold(f64::INFINITY, f64::min);
        let limits = world.time_step_limits(r_min, 0.5);
        Suspension::new(fluid, world, self.fluid.density_kg_m3, limits.auto_s)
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

/// The measured terminal velocity beside the simulated one.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct ReferenceComparison {
    /// Where the measurement comes from.
    pub source: String,
    /// Measured (m/s).
    pub terminal_velocity_m_s: f64,
    /// The largest settling speed of sphere 0 (m/s).
    pub simulated_m_s: f64,
    /// simulated / measured − 1.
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
}

/// A coupled run in progress: the suspension and what it did so far.
pub struct CoupleRun<'a> {
    cfg: &'a CoupleConfig,
    /// The fluid and the spheres.
    pub suspension: Suspension,
    /// The report so far.
    pub summary: CoupleSummary,
    step_seconds: f64,
}

impl<'a> CoupleRun<'a> {
    /// The experiment `cfg` at release.
    pub fn new(cfg: &'a CoupleConfig) -> Result<Self> {
        let suspension = cfg.setup()?;
        let est = cfg.estimate();
        let n = cfg.sphere.len();
        Ok(CoupleRun {
            cfg,
            suspension,
            summary: CoupleSummary {
                grid: cfg.dims(),
                cells_per_diameter: est.cells_per_diameter,
                steps: 0,
                dem_substeps: 0,
                simulated_time_s: 0.0,
                largest_speed_m_s: vec![0.0; n],
                reynolds_number_of_largest_speed: vec![0.0; n],
                reference: None,
                seconds_per_step: 0.0,
                seconds_per_simulated_second: 0.0,
                lubrication: "normal Stokes lubrication force below a gap of one cell, \
                              at every DEM sub-step"
                    .into(),
                force_coupling: "hydrodynamic force and torque held over the DEM sub-steps \
                                 of each fluid step"
                    .into(),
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
        let mut out = serde_json::to_vec(&header).expect("a JSON value");
        out.push(b'\n');
        out.reserve(8 * values.len());
        for v in values {
            out.extend_from_slice(&v.to_le_bytes());
        }
        out
    }

    /// The run of `cfg` continued from the checkpoint `bytes` (from file
    /// `name`), and the caller's `extra`. Refused when the experiment
    /// differs from the checkpoint's in anything but `run.duration_s`.
    pub fn resume(
        cfg: &'a CoupleConfig,
        bytes: &[u8],
        name: &str,
    ) -> Result<(Self, serde_json::Value)> {
        let bad = |why: &str| Error::Io {
            path: name.into(),
            message: format!("not a porelab couple checkpoint: {why}"),
        };
        let line = bytes
            .iter()
            .position(|&b| b == b'\n')
            .ok_or_else(|| bad("no header line"))?;
        let header: serde_json::Value =
            serde_json::from_slice(&bytes[..line]).map_err(|e| bad(&e.to_string()))?;
        if header["format"] != CHECKPOINT_FORMAT {
            return Err(bad("unknown format"));
        }
        if header["experiment"].as_str() != Some(resumable_text(cfg).as_str()) {
            return Err(Error::Procedure(format!(
                "{name} was written for another experiment: only run.duration_s may change \
                 on --resume; run without --resume to start again"
            )));
        }
        let count = header["values"]
            .as_u64()
            .ok_or_else(|| bad("no value count"))? as usize;
        let raw = &bytes[line + 1..];
        if raw.len() != 8 * count {
            return Err(bad(&format!(
                "{} bytes of state, {} expected (cut short?)",
                raw.len(),
                8 * count
            )));
        }
        let values: Vec<f64> = raw
            .chunks_exact(8)
            .map(|c| f64::from_le_bytes(c.try_into().expect("8 bytes")))
            .collect();
        let mut run = CoupleRun::new(cfg)?;
        run.suspension.restore_state(&values)?;
        run.summary =
            serde_json::from_value(header["summary"].clone()).map_err(|e| bad(&e.to_string()))?;
        run.step_seconds = header["step_seconds"].as_f64().unwrap_or(0.0);
        Ok((run, header["extra"].clone()))
    }

    /// Whether `run.duration_s` is reached.
    pub fn done(&self) -> bool {
        self.suspension.time() >= self.cfg.run.duration_s * (1.0 - 1e-12)
    }

    /// The spheres now.
    pub fn records(&self) -> Vec<Record> {
        CoupleConfig::records(&self.suspension)
    }

    /// One coupled step (the advective limit, capped by `run.max_dt_s` and
    /// the time left); returns the spheres after it. A sphere that reaches a
    /// side wall or the lid ends the run with an error: only the bottom is a
    /// DEM wall.
    pub fn step(&mut self) -> Result<(CoupledStep, Vec<Record>)> {
        let (cfg, s) = (self.cfg, &mut self.suspension);
        let dt = s
            .next_dt(cfg.run.max_dt_s)
            .min(cfg.run.duration_s - s.time());
        let clock = std::time::Instant::now();
        let info = s.step(dt)?;
        self.step_seconds += clock.elapsed().as_secs_f64();
        let now = self.records();
        cfg.check_inside(&now)?;
        let nu = cfg.fluid.viscosity_pa_s / cfg.fluid.density_kg_m3;
        let sm = &mut self.summary;
        sm.steps += 1;
        sm.dem_substeps += info.dem_substeps;
        sm.simulated_time_s = self.suspension.time();
        for (i, r) in now.iter().enumerate() {
            let v = DVec3::from_array(r.velocity_m_s).length();
            if v > sm.largest_speed_m_s[i] {
                sm.largest_speed_m_s[i] = v;
                sm.reynolds_number_of_largest_speed[i] = v * cfg.sphere[i].diameter_m / nu;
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
    /// Refuses spheres past the side walls or the lid (they are not DEM
    /// walls).
    fn check_inside(&self, now: &[Record]) -> Result<()> {
        for (r, sp) in now.iter().zip(&self.sphere) {
            let rad = 0.5 * sp.diameter_m;
            let side = (0..2).any(|a| {
                let x = r.position_m[a];
                x < rad || x > self.domain.size_m[a] - rad
            });
            let what = if side {
                "a side wall of the box: the side walls are not DEM walls yet; place the \
                 spheres farther from them"
            } else if r.position_m[2] > self.domain.size_m[2] - rad {
                "the lid of the box: the lid is not a DEM wall"
            } else {
                continue;
            };
            return Err(Error::Procedure(format!(
                "sphere {} touched {what} (t = {:.3} s)",
                r.id, r.time_s
            )));
        }
        Ok(())
    }
}

/// A sphere's approach to the bottom and its rebound.
#[derive(Clone, Copy, Debug, Serialize)]
pub struct Rebound {
    /// Dynamic viscosity of the fluid (Pa s).
    pub viscosity_pa_s: f64,
    /// Largest settling speed before the first contact (m/s).
    pub impact_speed_m_s: f64,
    /// Stokes number of the approach, ρ_p v d/(9μ).
    pub stokes_number: f64,
    /// Reynolds number of the approach, ρ_f v d/μ.
    pub reynolds_number: f64,
    /// Largest upward speed after the contact / the impact speed.
    pub effective_restitution: f64,
    /// The dry restitution of the sphere–bottom contact.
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
        },
        sphere: vec![SphereCfg {
            position_m: [0.018, 0.018, 0.04],
            diameter_m: 0.006,
        }],
        run: RunCfg {
            duration_s: 1.0,
            frame_interval_s: 1.0,
            cfl: 0.3,
            max_dt_s: 0.002,
        },
        reference: None,
    }
}

/// Drops sphere 0 of `cfg` onto the bottom and measures its rebound: the
/// impact speed is the largest settling speed before it first turns upward
/// within a cell of the bottom (the approach, before the last gap's drainage
/// slows it), the rebound the largest upward speed (the displacement over a
/// fluid step / Δt) until it comes down again; 0 when it settles without
/// turning.
pub fn measure_rebound(cfg: &CoupleConfig) -> Result<Rebound> {
    let mut run = CoupleRun::new(cfg)?;
    let (r, d) = (0.5 * cfg.sphere[0].diameter_m, cfg.sphere[0].diameter_m);
    let h = cfg.domain.cell_size_m;
    // The rebound starts when the sphere turns upward within a cell of the
    // bottom (the contact itself lasts microseconds, inside one fluid step).
    let mut rebounding = false;
    let (mut approach, mut up, mut gap): (f64, f64, f64) = (0.0, 0.0, f64::INFINITY);
    while !run.done() {
        let (_, now) = run.step()?;
        let vz = now[0].velocity_m_s[2];
        gap = now[0].position_m[2] - r;
        if !rebounding {
            approach = approach.max(-vz);
            rebounding = vz > 0.0 && gap < h;
        }
        if rebounding {
            if vz < 0.0 {
                break;
            }
            up = up.max(vz);
        }
    }
    // A sphere that settles into the last cell without turning does not
    // rebound; one still farther off did not arrive.
    if !rebounding && gap > h {
        return Err(Error::Procedure(format!(
            "the sphere did not reach the bottom in {} s (gap {gap:.2e} m)",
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
        dry_restitution: Solid::glass().restitution,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The fluid damps the rebound as the Stokes number falls (Gondret et
    /// al. 2002: no rebound below St ≈ 10, e/e_dry → 1 above St ≈ 1000;
    /// Legendre et al. 2006 fit e/e_dry = exp(−35/St)): printed for five
    /// viscosities with
    /// `cargo test --release -p porelab --lib rebound -- --ignored --nocapture`
    /// (MU=a,b,… for other viscosities; figures in docs/findings.md).
    #[test]
    #[ignore = "about two minutes; a documented command"]
    fn rebound_against_the_stokes_number() {
        let list: Vec<f64> = std::env::var("MU").map_or(vec![1.0, 0.3, 0.1, 0.05, 0.03], |s| {
            s.split(',').map(|x| x.parse().unwrap()).collect()
        });
        let mut last: Option<Rebound> = None;
        for mu in list {
            let r = measure_rebound(&rebound_config(mu)).unwrap();
            // The fluid takes energy: never above the dry restitution, none
            // left below St = 10, more left at a higher Stokes number.
            let e = r.effective_restitution;
            assert!(e < r.dry_restitution, "{r:?}");
            if r.stokes_number < 10.0 {
                assert_eq!(e, 0.0, "{r:?}");
            }
            if let Some(l) = last.filter(|l| l.stokes_number < r.stokes_number) {
                assert!(e >= l.effective_restitution, "{l:?} then {r:?}");
            }
            last = Some(r);
            eprintln!(
                "μ {mu} Pa s: impact {:.4} m/s, St {:.1}, Re {:.1}, e/e_dry {:.3} (exp(−35/St) = {:.3})",
                r.impact_speed_m_s,
                r.stokes_number,
                r.reynolds_number,
                r.effective_restitution / r.dry_restitution,
                (-35.0 / r.stokes_number).exp()
            );
        }
    }
}
