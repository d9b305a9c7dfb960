//! `porelab clay consolidate`: the DEM oedometer test of a platelet assembly,
//! from a TOML experiment (units in the key names, unknown keys rejected).

use crate::plot::{self, Chart, Series, Style};
use anyhow::{anyhow, Context, Result};
use indicatif::{ProgressBar, ProgressStyle};
use plotters::prelude::*;
use porelab::clay::assembly::{Assembly, PlateletProps};
use porelab::clay::ddl::{self, Electrolyte, Surface};
use porelab::clay::interaction::SurfaceForces;
use porelab::clay::oedometer::{
    consolidate, dispersed_start, FlowParams, OedometerParams, SampleSpec, StepRecord,
    DEFAULT_LOADING_KPA, DEFAULT_UNLOADING_KPA,
};
use porelab::flow::stokes::StokesParams;
use porelab::io::{vtk, write_atomic};
use porelab::material::Fluid;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// The default experiment (also `examples/clay_na_1e-3.toml`).
pub const DEFAULT_TOML: &str = include_str!("../../../examples/clay_na_1e-3.toml");

#[derive(clap::Args)]
pub struct ConsolidateArgs {
    /// Experiment file (TOML); without it the built-in default (examples/clay_na_1e-3.toml).
    config: Option<PathBuf>,
    /// Output folder.
    #[arg(long, default_value = "runs/clay")]
    out: PathBuf,
    /// Worker threads (0: all cores).
    #[arg(long, default_value_t = 0)]
    threads: usize,
    /// No progress display.
    #[arg(long)]
    quiet: bool,
}

/// A `porelab clay consolidate` experiment.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ClayConfig {
    /// The platelets and the cell.
    pub sample: SampleCfg,
    /// Pore fluid and surface forces.
    pub fluid: FluidCfg,
    /// Mechanical contact.
    #[serde(default)]
    pub contact: ContactCfg,
    /// Load steps and equilibrium.
    #[serde(default)]
    pub loading: LoadingCfg,
    /// Flow through the rasterised fabric.
    #[serde(default)]
    pub flow: FlowCfg,
}

#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SampleCfg {
    /// Number of platelets.
    pub platelets: usize,
    /// Shortest platelet (nm).
    pub length_min_nm: f64,
    /// Longest platelet (nm); lengths uniform between.
    pub length_max_nm: f64,
    /// Platelet thickness (nm).
    #[serde(default = "one")]
    pub thickness_nm: f64,
    /// Periodic width of the cell (nm).
    pub width_nm: f64,
    /// Void ratio of the dispersed start.
    pub initial_void_ratio: f64,
    /// Smallest clear gap between platelets at placement (nm).
    #[serde(default = "two")]
    pub min_clearance_nm: f64,
    /// Solid density (kg/m³).
    #[serde(default = "solid_density")]
    pub density_kg_m3: f64,
    /// Seed of the random placement.
    #[serde(default = "seed")]
    pub seed: u64,
}

#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FluidCfg {
    /// Salt concentration (mol/L).
    pub salt_molar: f64,
    /// Cation valence of the symmetric salt (1: Na, 2: Ca).
    pub valence: u32,
    /// Temperature (K).
    #[serde(default = "temperature")]
    pub temperature_k: f64,
    /// Relative permittivity.
    #[serde(default = "dielectric")]
    pub dielectric: f64,
    /// Surface charge density (C/m²).
    #[serde(default = "charge")]
    pub surface_charge_c_m2: f64,
    /// Hamaker constant (J).
    #[serde(default = "hamaker")]
    pub hamaker_j: f64,
    /// Smallest gap at which the surface forces are evaluated (nm): the
    /// hydration layer the continuum theory does not resolve.
    #[serde(default = "min_gap")]
    pub min_gap_nm: f64,
    /// Range of the surface forces in Debye lengths.
    #[serde(default = "cutoff")]
    pub cutoff_debye_lengths: f64,
    /// Largest surface-force element along a platelet (nm).
    #[serde(default = "element")]
    pub element_nm: f64,
    /// Pore water density (kg/m³) and viscosity (Pa s), for the flow.
    #[serde(default = "water_density")]
    pub water_density_kg_m3: f64,
    #[serde(default = "water_viscosity")]
    pub water_viscosity_pa_s: f64,
}

#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ContactCfg {
    /// Contact stiffness number κ = K_N / σ′ (the normal stiffness per unit
    /// depth follows the load step's stress).
    pub stiffness_number: f64,
    /// K_S / K_N.
    pub shear_to_normal: f64,
    /// Coulomb friction coefficient.
    pub friction: f64,
}

impl Default for ContactCfg {
    fn default() -> Self {
        ContactCfg {
            // Contacts overlap by ≈ l / κ ≈ 0.03 nm for 60–100 nm platelets.
            stiffness_number: 3000.0,
            shear_to_normal: 0.5,
            // Residual friction of montmorillonite, φ_r ≈ 4–10° (Kenney 1967).
            friction: 0.1,
        }
    }
}

#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LoadingCfg {
    /// Loading branch (kPa), increasing.
    pub loading_kpa: Vec<f64>,
    /// Unloading branch (kPa), decreasing, below the last loading step.
    pub unloading_kpa: Vec<f64>,
    /// Equilibrium: Σ|F_net| / Σ|f| and the platen stress error below this.
    pub tolerance: f64,
    /// Most relaxation steps per load step.
    pub max_steps_per_load: usize,
}

impl Default for LoadingCfg {
    fn default() -> Self {
        LoadingCfg {
            loading_kpa: DEFAULT_LOADING_KPA.to_vec(),
            unloading_kpa: DEFAULT_UNLOADING_KPA.to_vec(),
            tolerance: 1e-2,
            max_steps_per_load: 100_000,
        }
    }
}

#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FlowCfg {
    /// Run the flow solver after each load step.
    pub enabled: bool,
    /// Cell edge (nm).
    pub voxel_nm: f64,
    /// Fluid cells below and above the sample.
    pub reservoir_cells: usize,
    /// Relative residual and flux-change tolerance of the Stokes solve.
    #[serde(default = "flow_tolerance")]
    pub tolerance: f64,
}

fn flow_tolerance() -> f64 {
    1e-4
}

impl Default for FlowCfg {
    fn default() -> Self {
        FlowCfg {
            enabled: true,
            voxel_nm: 1.0,
            reservoir_cells: 8,
            tolerance: flow_tolerance(),
        }
    }
}

fn one() -> f64 {
    1.0
}
fn two() -> f64 {
    2.0
}
fn solid_density() -> f64 {
    2700.0
}
fn seed() -> u64 {
    1
}
fn temperature() -> f64 {
    298.15
}
fn dielectric() -> f64 {
    78.5
}
fn charge() -> f64 {
    0.121
}
fn hamaker() -> f64 {
    2.2e-20
}
fn min_gap() -> f64 {
    0.5
}
fn cutoff() -> f64 {
    5.0
}
fn element() -> f64 {
    5.0
}
fn water_density() -> f64 {
    998.2
}
fn water_viscosity() -> f64 {
    1.002e-3
}

/// Parses and checks an experiment; `file` names it in errors.
pub fn parse(text: &str, file: &str) -> Result<ClayConfig> {
    let c: ClayConfig = toml::from_str(text).map_err(|e| anyhow!("{file}: {e}"))?;
    let positive = |key: &str, v: f64| -> Result<()> {
        if v.is_finite() && v > 0.0 {
            Ok(())
        } else {
            Err(anyhow!("{file}: {key} = {v}: must be a positive number"))
        }
    };
    positive("sample.thickness_nm", c.sample.thickness_nm)?;
    positive("sample.density_kg_m3", c.sample.density_kg_m3)?;
    positive("fluid.salt_molar", c.fluid.salt_molar)?;
    positive("fluid.surface_charge_c_m2", c.fluid.surface_charge_c_m2)?;
    positive("fluid.min_gap_nm", c.fluid.min_gap_nm)?;
    positive("fluid.cutoff_debye_lengths", c.fluid.cutoff_debye_lengths)?;
    positive("fluid.element_nm", c.fluid.element_nm)?;
    positive("fluid.water_density_kg_m3", c.fluid.water_density_kg_m3)?;
    positive("fluid.water_viscosity_pa_s", c.fluid.water_viscosity_pa_s)?;
    positive("contact.stiffness_number", c.contact.stiffness_number)?;
    positive("contact.shear_to_normal", c.contact.shear_to_normal)?;
    positive("loading.tolerance", c.loading.tolerance)?;
    if c.contact.friction < 0.0 || !c.contact.friction.is_finite() {
        return Err(anyhow!(
            "{file}: contact.friction = {}: must be ≥ 0",
            c.contact.friction
        ));
    }
    if c.loading.loading_kpa.is_empty() {
        return Err(anyhow!(
            "{file}: loading.loading_kpa: give at least one stress"
        ));
    }
    for (key, list) in [
        ("loading.loading_kpa", &c.loading.loading_kpa),
        ("loading.unloading_kpa", &c.loading.unloading_kpa),
    ] {
        for &v in list.iter() {
            positive(key, v)?;
        }
    }
    if c.loading.max_steps_per_load == 0 {
        return Err(anyhow!(
            "{file}: loading.max_steps_per_load must be at least 1"
        ));
    }
    if c.flow.enabled {
        positive("flow.voxel_nm", c.flow.voxel_nm)?;
        positive("flow.tolerance", c.flow.tolerance)?;
    }
    Ok(c)
}

pub fn run(args: ConsolidateArgs) -> Result<()> {
    let (text, file) = match &args.config {
        Some(p) => (
            std::fs::read_to_string(p).with_context(|| format!("reading {}", p.display()))?,
            p.display().to_string(),
        ),
        None => (
            DEFAULT_TOML.to_string(),
            "built-in clay_na_1e-3.toml".to_string(),
        ),
    };
    let cfg = parse(&text, &file)?;
    crate::prepare_out_dir(&args.out)?;
    let pool = crate::thread_pool(args.threads)?;
    pool.install(|| run_config(&cfg, &file, &args))
}

/// The electrolyte, surface and force law of the experiment.
fn chemistry(c: &ClayConfig, file: &str) -> Result<(Electrolyte, Surface, SurfaceForces)> {
    let f = &c.fluid;
    let fluid = Electrolyte {
        molar: f.salt_molar,
        valence: f.valence,
        temperature_k: f.temperature_k,
        dielectric: f.dielectric,
    };
    fluid
        .validate()
        .map_err(|e| anyhow!("{file}: [fluid] {e}"))?;
    let surface = Surface::ConstantCharge {
        charge_c_m2: f.surface_charge_c_m2,
    };
    let law = SurfaceForces::new(
        &fluid,
        &surface,
        f.hamaker_j,
        c.sample.thickness_nm * 1e-9,
        f.min_gap_nm * 1e-9,
        f.cutoff_debye_lengths * fluid.debye_length_m(),
    )
    .map_err(|e| anyhow!("{file}: [fluid] {e}"))?;
    Ok((fluid, surface, law))
}

/// An experiment ready to run: the assembly at its dispersed start and what
/// [`consolidate`] needs.
pub struct Prepared {
    pub fluid: Electrolyte,
    pub surface: Surface,
    pub props: PlateletProps,
    pub assembly: Assembly,
    pub schedule: Vec<(f64, &'static str)>,
    pub params: OedometerParams,
}

/// Builds the dispersed start, the force law and the schedule of `cfg`.
pub fn prepare(cfg: &ClayConfig, file: &str) -> Result<Prepared> {
    let (fluid, surface, law) = chemistry(cfg, file)?;
    let s = &cfg.sample;
    let spec = SampleSpec {
        platelets: s.platelets,
        length_m: [s.length_min_nm * 1e-9, s.length_max_nm * 1e-9],
        width_m: s.width_nm * 1e-9,
        initial_void_ratio: s.initial_void_ratio,
        min_clearance_m: s.min_clearance_nm * 1e-9,
        seed: s.seed,
    };
    let t = s.thickness_nm * 1e-9;
    let start = dispersed_start(&spec, t).map_err(|e| anyhow!("{file}: [sample] {e}"))?;
    let props = PlateletProps {
        thickness_m: t,
        density_kg_m3: s.density_kg_m3,
        stiffness_number: cfg.contact.stiffness_number,
        shear_to_normal: cfg.contact.shear_to_normal,
        friction: cfg.contact.friction,
    };
    let assembly = Assembly::from_platelets(
        &start.platelets,
        &props,
        spec.width_m,
        start.height_m,
        law,
        cfg.fluid.element_nm * 1e-9,
    );
    let mut schedule: Vec<(f64, &'static str)> = cfg
        .loading
        .loading_kpa
        .iter()
        .map(|&k| (k, "loading"))
        .collect();
    schedule.extend(cfg.loading.unloading_kpa.iter().map(|&k| (k, "unloading")));
    let water = Fluid {
        density_kg_m3: cfg.fluid.water_density_kg_m3,
        viscosity_pa_s: cfg.fluid.water_viscosity_pa_s,
    };
    let params = OedometerParams {
        tolerance: cfg.loading.tolerance,
        max_steps: cfg.loading.max_steps_per_load,
        flow: cfg.flow.enabled.then_some(FlowParams {
            voxel_m: cfg.flow.voxel_nm * 1e-9,
            reservoir_cells: cfg.flow.reservoir_cells,
        }),
        fluid: water,
        stokes: StokesParams {
            tolerance: cfg.flow.tolerance,
            flux_tolerance: cfg.flow.tolerance,
            ..StokesParams::default()
        },
    };
    Ok(Prepared {
        fluid,
        surface,
        props,
        assembly,
        schedule,
        params,
    })
}

fn run_config(cfg: &ClayConfig, file: &str, args: &ConsolidateArgs) -> Result<()> {
    let t0 = std::time::Instant::now();
    let Prepared {
        fluid,
        surface,
        props,
        assembly: mut a,
        schedule,
        params,
    } = prepare(cfg, file)?;
    let s = &cfg.sample;
    let t = props.thickness_m;
    write_snapshot(&args.out, "start", &a, t)?;
    if !args.quiet {
        eprintln!(
            "{} platelets, {:.0}–{:.0} nm × {} nm, cell {:.0} nm wide, e₀ = {}; {} mol/L, z = {}, \
             Debye length {:.3} nm; {} load steps",
            s.platelets,
            s.length_min_nm,
            s.length_max_nm,
            s.thickness_nm,
            s.width_nm,
            s.initial_void_ratio,
            cfg.fluid.salt_molar,
            cfg.fluid.valence,
            fluid.debye_length_m() * 1e9,
            schedule.len()
        );
    }
    let bar = if args.quiet {
        ProgressBar::hidden()
    } else {
        let b = ProgressBar::new_spinner();
        b.set_style(ProgressStyle::with_template("{spinner} [{elapsed_precise}] {msg}").unwrap());
        b
    };
    let mut records_so_far: Vec<StepRecord> = Vec::new();
    let out = args.out.clone();
    let quiet = args.quiet;
    let mut on_step = |r: &StepRecord, a: &Assembly| -> Result<(), porelab::error::Error> {
        records_so_far.push(r.clone());
        let io = |e: anyhow::Error| porelab::error::Error::Procedure(format!("{e:#}"));
        write_snapshot(&out, &format!("step_{:02}", r.index), a, t).map_err(io)?;
        write_steps_csv(&out, &records_so_far).map_err(io)?;
        let line = format!(
            "σ′ {:>7.1} kPa ({}): e {:.3}, a {:.3}, normals {:.1}° from the load, K₀ {:.3}, \
             contacts {} mech / {} ddl, k {} m², {} steps{}",
            r.target_stress_kpa,
            r.branch,
            r.void_ratio,
            r.fabric.fourier_anisotropy,
            r.fabric.mean_normal_angle_to_load_deg,
            r.k0,
            r.mechanical_contacts,
            r.double_layer_contacts,
            r.flow
                .map(|f| format!("{:.3e}", f.permeability_m2))
                .unwrap_or_else(|| "-".into()),
            r.relaxation_steps,
            if r.converged { "" } else { " (not converged)" }
        );
        // Without a terminal the bar is hidden and would swallow the line.
        match (quiet, bar.is_hidden()) {
            (true, _) => {}
            (false, true) => eprintln!("{line}"),
            (false, false) => bar.println(line),
        }
        Ok(())
    };
    let mut progress = |load: usize, step: usize, f: &porelab::clay::assembly::Forces| {
        if step.is_multiple_of(500) {
            bar.set_message(format!(
                "load step {}/{} ({:.0} kPa): relaxation step {step}, platen {:.1} kPa, unbalanced {:.2e}",
                load + 1,
                schedule.len(),
                schedule[load].0,
                f.platen_stress_pa * 1e-3,
                f.unbalanced_ratio
            ));
            bar.tick();
        }
        true
    };
    let records = consolidate(
        &mut a,
        &props,
        &schedule,
        &params,
        &mut on_step,
        &mut progress,
    )?;
    bar.finish_and_clear();
    let wall = t0.elapsed().as_secs_f64();
    let theory = ddl_curve(&fluid, &surface, cfg, &schedule)?;
    write_plots(&args.out, &records, &theory)?;
    let steps: usize = records.iter().map(|r| r.relaxation_steps).sum();
    let summary = serde_json::json!({
        "config_file": file,
        "config": cfg,
        "debye_length_m": fluid.debye_length_m(),
        "platelets": a.len(),
        "records": records,
        "ddl_theory": theory.iter().map(|(p, e)| serde_json::json!({"pressure_kpa": p, "void_ratio": e})).collect::<Vec<_>>(),
        "complete": records.len() == schedule.len(),
        "relaxation_steps": steps,
        "wall_time_s": wall,
        "platelet_steps_per_s": steps as f64 * a.len() as f64 / wall,
        "threads": rayon::current_num_threads(),
        "conventions": {
            "void_ratio": "(W H − Σ l t) / Σ l t, H the platen height, W the periodic width",
            "stress": "virial over all interactions, compression positive; K0 = σ_xx / σ_yy",
            "fabric": "length-weighted tensor of the platelet normals; fourier_anisotropy a = 2(F1 − F2), eigenvalue_difference F1 − F2",
            "mean_normal_angle_to_load_deg": "0 when every platelet lies perpendicular to the (vertical) load",
            "specific_surface_m2_g": "perimeter (both faces and ends) per solid mass, per unit depth",
            "permeability_m2": "vertical, flow solver on the one-cell-thick rasterised fabric between porous stones",
            "kozeny_carman_m2": "n³ / (3 τ² S_s² (1 − n)²), S_s perimeter per solid area, τ the flow's hydraulic tortuosity",
            "ddl_theory": "clay ddl void ratio of parallel platelets, e = 2 d / t (S = 2 / (ρ_s t))",
            "relaxation": "FIRE on density-scaled masses; equilibrium when Σ|F_net|/Σ|f| and the platen stress error are below the tolerance",
        },
    });
    write_atomic(
        &args.out.join("summary.json"),
        serde_json::to_string_pretty(&summary)?.as_bytes(),
    )?;
    if !args.quiet {
        eprintln!(
            "{} load steps, {steps} relaxation steps, {:.1} s ({:.3e} platelet-steps/s on {} threads); \
             results in {}",
            records.len(),
            wall,
            steps as f64 * a.len() as f64 / wall,
            rayon::current_num_threads(),
            args.out.display()
        );
    }
    Ok(())
}

/// The `clay ddl` void ratio of parallel platelets, e = 2 d / t, over the
/// stress range of the schedule (20 points per decade).
fn ddl_curve(
    fluid: &Electrolyte,
    surface: &Surface,
    cfg: &ClayConfig,
    schedule: &[(f64, &str)],
) -> Result<Vec<(f64, f64)>> {
    let lo = schedule.iter().map(|s| s.0).fold(f64::INFINITY, f64::min);
    let hi = schedule.iter().map(|s| s.0).fold(0.0, f64::max);
    let n = ((hi / lo).log10() * 20.0).ceil().max(1.0) as usize;
    (0..=n)
        .map(|k| {
            let p = lo * (hi / lo).powf(k as f64 / n as f64);
            let d = ddl::at_pressure(fluid, surface, p * 1e3)?.half_spacing_m;
            Ok((p, 2.0 * d / (cfg.sample.thickness_nm * 1e-9)))
        })
        .collect()
}

fn write_steps_csv(out: &Path, records: &[StepRecord]) -> Result<()> {
    let mut s = String::from(
        "index,branch,target_stress_kpa,void_ratio,porosity,platen_stress_kpa,vertical_stress_kpa,\
         horizontal_stress_kpa,shear_stress_kpa,k0,mechanical_contacts,double_layer_contacts,\
         fabric_xx,fabric_xy,fabric_yy,fabric_f1,fabric_f2,principal_direction_deg,\
         fourier_anisotropy,eigenvalue_difference,mean_normal_angle_to_load_deg,\
         specific_surface_m2_g,hydraulic_tortuosity,permeability_m2,hydraulic_conductivity_m_s,\
         kozeny_carman_m2,relaxation_steps,converged,unbalanced_ratio,flow_iterations,\
         flow_cells,relaxation_s,flow_s\n",
    );
    for r in records {
        let f = &r.fabric;
        let (tau, k, kk) = match r.flow {
            Some(x) => (
                x.hydraulic_tortuosity,
                x.permeability_m2,
                x.hydraulic_conductivity_m_s,
            ),
            None => (f64::NAN, f64::NAN, f64::NAN),
        };
        s.push_str(&format!(
            "{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{:e},{:e},{:e},{},{},{:e},{},{},{:.3},{:.3}\n",
            r.index,
            r.branch,
            r.target_stress_kpa,
            r.void_ratio,
            r.porosity,
            r.platen_stress_kpa,
            r.vertical_stress_kpa,
            r.horizontal_stress_kpa,
            r.shear_stress_kpa,
            r.k0,
            r.mechanical_contacts,
            r.double_layer_contacts,
            f.tensor[0],
            f.tensor[1],
            f.tensor[2],
            f.principal[0],
            f.principal[1],
            f.principal_direction_deg,
            f.fourier_anisotropy,
            f.eigenvalue_difference,
            f.mean_normal_angle_to_load_deg,
            r.specific_surface_m2_g,
            tau,
            k,
            kk,
            r.kozeny_carman_m2,
            r.relaxation_steps,
            r.converged,
            r.unbalanced_ratio,
            r.flow.map(|f| f.iterations).unwrap_or(0),
            r.flow.map(|f| f.cells).unwrap_or(0),
            r.relaxation_s,
            r.flow_s,
        ));
    }
    write_atomic(&out.join("steps.csv"), s.as_bytes())?;
    Ok(())
}

/// fabric_NAME.vtp (ParaView) and fabric_NAME.png of the assembly.
fn write_snapshot(out: &Path, name: &str, a: &Assembly, t: f64) -> Result<()> {
    let plates = a.platelets_si();
    write_atomic(
        &out.join(format!("fabric_{name}.vtp")),
        vtk::platelets_polydata(&plates, t).as_bytes(),
    )?;
    let (w, h) = (a.width, a.platen_y);
    let px = 900u32;
    let py = ((px as f64 * h / w).round() as u32).clamp(200, 2400);
    let path = out.join(format!("fabric_{name}.png"));
    let tmp = out.join(format!("fabric_{name}.partial.png"));
    {
        let root = BitMapBackend::new(&tmp, (px, py)).into_drawing_area();
        root.fill(&WHITE).map_err(|e| anyhow!("plot: {e}"))?;
        let sx = px as f64 / w;
        let sy = py as f64 / h;
        let map = |p: glam::DVec2| ((p.x * 1e9 * sx) as i32, (py as f64 - p.y * 1e9 * sy) as i32);
        for p in &plates {
            let d = 0.5 * p.length * p.axis();
            for image in [-1.0, 0.0, 1.0] {
                // The periodic copy, clipped to the cell (the backend would
                // clamp points outside it onto the edge).
                let shift = glam::DVec2::new(image * w * 1e-9, 0.0);
                let (a, b) = (p.centre - d + shift, p.centre + d + shift);
                let (mut t0, mut t1) = (0.0f64, 1.0f64);
                let dx = b.x - a.x;
                for (edge, inside_above) in [(0.0, true), (w * 1e-9, false)] {
                    if dx.abs() < 1e-30 {
                        if (a.x < edge) == inside_above {
                            t1 = -1.0;
                        }
                        continue;
                    }
                    let t = (edge - a.x) / dx;
                    if (dx > 0.0) == inside_above {
                        t0 = t0.max(t);
                    } else {
                        t1 = t1.min(t);
                    }
                }
                if t1 <= t0 {
                    continue;
                }
                let style = ShapeStyle::from(&plot::PALETTE[0]).stroke_width(2);
                root.draw(&PathElement::new(
                    vec![map(a + t0 * (b - a)), map(a + t1 * (b - a))],
                    style,
                ))
                .map_err(|e| anyhow!("plot: {e}"))?;
            }
        }
        root.present().map_err(|e| anyhow!("plot: {e}"))?;
    }
    std::fs::rename(&tmp, &path).with_context(|| format!("writing {}", path.display()))?;
    Ok(())
}

fn write_plots(out: &Path, records: &[StepRecord], theory: &[(f64, f64)]) -> Result<()> {
    let branch = |b: &str, f: &dyn Fn(&StepRecord) -> Option<(f64, f64)>| -> Vec<(f64, f64)> {
        records
            .iter()
            .filter(|r| r.branch == b)
            .filter_map(f)
            .collect()
    };
    let e_of = |r: &StepRecord| Some((r.target_stress_kpa, r.void_ratio));
    plot::draw(
        &out.join("e_log_stress.png"),
        &Chart {
            title: "Oedometer: void ratio against vertical effective stress".into(),
            x_label: "σ′ (kPa)".into(),
            y_label: "void ratio e".into(),
            log_x: true,
            series: vec![
                Series {
                    label: "DEM loading".into(),
                    points: branch("loading", &e_of),
                    style: Style::LinePoints,
                },
                Series {
                    label: "DEM unloading".into(),
                    points: branch("unloading", &e_of),
                    style: Style::LinePoints,
                },
                Series {
                    label: "clay ddl, parallel platelets (e = 2d/t)".into(),
                    points: theory.to_vec(),
                    style: Style::Line,
                },
            ],
        },
    )?;
    let k_of = |r: &StepRecord| {
        r.flow
            .filter(|f| f.permeability_m2 > 0.0)
            .map(|f| (f.permeability_m2.log10(), r.void_ratio))
    };
    let kc_of = |r: &StepRecord| Some((r.kozeny_carman_m2.log10(), r.void_ratio));
    plot::draw(
        &out.join("e_log_k.png"),
        &Chart {
            title: "Permeability against void ratio".into(),
            x_label: "log10 k (m²)".into(),
            y_label: "void ratio e".into(),
            log_x: false,
            series: vec![
                Series {
                    label: "flow solver, loading".into(),
                    points: branch("loading", &k_of),
                    style: Style::LinePoints,
                },
                Series {
                    label: "flow solver, unloading".into(),
                    points: branch("unloading", &k_of),
                    style: Style::LinePoints,
                },
                Series {
                    label: "Kozeny–Carman (C = 3, flow τ)".into(),
                    points: records.iter().filter_map(kc_of).collect(),
                    style: Style::Points,
                },
            ],
        },
    )?;
    plot::draw(
        &out.join("anisotropy.png"),
        &Chart {
            title: "Fabric anisotropy against vertical effective stress".into(),
            x_label: "σ′ (kPa)".into(),
            y_label: "anisotropy".into(),
            log_x: true,
            series: vec![
                Series {
                    label: "a = 2(F1 − F2), loading".into(),
                    points: branch("loading", &|r| {
                        Some((r.target_stress_kpa, r.fabric.fourier_anisotropy))
                    }),
                    style: Style::LinePoints,
                },
                Series {
                    label: "F1 − F2, loading".into(),
                    points: branch("loading", &|r| {
                        Some((r.target_stress_kpa, r.fabric.eigenvalue_difference))
                    }),
                    style: Style::LinePoints,
                },
                Series {
                    label: "a = 2(F1 − F2), unloading".into(),
                    points: branch("unloading", &|r| {
                        Some((r.target_stress_kpa, r.fabric.fourier_anisotropy))
                    }),
                    style: Style::Points,
                },
            ],
        },
    )?;
    Ok(())
}
