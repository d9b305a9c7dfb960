//! `porelab pack`: deposition and vibration of a sample, and its reports.

use crate::config::{explain, PackConfig, Resolved, QUICK_TOML};
use crate::plot::{draw, Chart, Series, Style};
use anyhow::{Context, Result};
use indicatif::{ProgressBar, ProgressStyle};
use porelab::dem::{Stepper, World};
use porelab::io::{packing::packing_csv, vtk, write_atomic};
use porelab::lab::{self, Phase};
use porelab::measure::MouldSample;
use porelab::psd::{sampled_passing_at, SizeStatistics};
use serde_json::json;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// Arguments of `porelab pack`.
#[derive(clap::Args)]
pub struct PackArgs {
    /// Experiment file (TOML); without it the built-in quick experiment runs.
    pub config: Option<PathBuf>,
    /// Output folder (created if missing).
    #[arg(long, default_value = "runs/pack")]
    pub out: PathBuf,
    /// Worker threads; 0 uses every core. Results do not depend on it.
    #[arg(long, default_value_t = 0)]
    pub threads: usize,
    /// Vibration time in seconds, overriding [vibration] duration_s.
    #[arg(long)]
    pub vibration_s: Option<f64>,
    /// Stop after the deposition: write the loose state only.
    #[arg(long)]
    pub loose_only: bool,
    /// No progress bars.
    #[arg(long)]
    pub quiet: bool,
}

fn bar(quiet: bool, len: u64, template: &str) -> ProgressBar {
    if quiet {
        return ProgressBar::hidden();
    }
    let b = ProgressBar::new(len);
    b.set_style(
        ProgressStyle::with_template(template)
            .unwrap()
            .progress_chars("=> "),
    );
    b
}

/// State of one prepared packing for the reports.
struct State {
    name: &'static str,
    z_top: f64,
    world: World,
}

impl State {
    fn sample(&self, radius: f64) -> MouldSample<'_> {
        MouldSample {
            pos: &self.world.particles.pos,
            radii: &self.world.particles.radius,
            radius,
            z_base: 0.0,
            z_top: self.z_top,
        }
    }
}

pub fn run(args: PackArgs) -> Result<()> {
    let (cfg, file) = match &args.config {
        Some(p) => (PackConfig::load(p)?, p.display().to_string()),
        None => (
            PackConfig::parse(QUICK_TOML, "built-in quick.toml")?,
            "built-in quick.toml".to_string(),
        ),
    };
    let mut cfg = cfg;
    if let Some(t) = args.vibration_s {
        cfg.vibration.duration_s = t;
    }
    let r = cfg.resolve(&file)?;
    crate::prepare_out_dir(&args.out)?;
    let pool = crate::thread_pool(args.threads)?;
    pool.install(|| pack(&args, &cfg, &r, &file))
}

fn pack(args: &PackArgs, cfg: &PackConfig, r: &Resolved, file: &str) -> Result<()> {
    let t_start = Instant::now();
    let out = &args.out;
    let radius = 0.5 * r.deposition.mould_diameter_m;
    let mut world = World::new(r.world.clone()).map_err(|e| explain(e, file))?;
    lab::install_mould(&mut world, r.deposition.mould_diameter_m);
    let g = world.gravity.length();
    let v_ref = r
        .deposition
        .impact_speed_m_s(g)
        .max(2.0 * r.vibration.peak_table_speed_m_s())
        .max(0.1);
    let limits = world.time_step_limits(0.5 * r.psd.d_min(), v_ref);
    let dt = world
        .set_time_step(r.time_step_s, &limits)
        .map_err(|e| explain(e, file))?;
    let n_est = (std::f64::consts::PI * radius * radius * r.deposition.target_height_m * 0.6
        / r.psd.mean_particle_volume()) as u64;
    if !args.quiet {
        eprintln!(
            "porelab pack: {file} → {}\n  mould {} mm, sample {} mm, ≈{n_est} spheres, time step {dt:.3e} s (Rayleigh time {:.3e} s), {} threads",
            out.display(),
            r.deposition.mould_diameter_m * 1e3,
            r.deposition.target_height_m * 1e3,
            limits.rayleigh_s,
            rayon::current_num_threads()
        );
    }
    let mut stepper = Stepper::new();

    // Deposition.
    let t_dep = Instant::now();
    let pb = bar(
        args.quiet,
        (r.deposition.target_height_m * 1e6) as u64,
        "  deposition [{bar:40}] {pos}/{len} µm  {msg}  ({elapsed})",
    );
    let dep = lab::deposit(
        &mut world,
        &mut stepper,
        &r.psd,
        &r.deposition,
        &mut |w, l| {
            pb.set_position((l.surface_height_m * 1e6) as u64);
            pb.set_message(format!(
                "layer {} · {} spheres · e = {:.3} · t = {:.3} s{}",
                l.layer,
                w.particles.len(),
                l.void_ratio,
                w.time,
                if l.settle.steady { "" } else { " (not steady)" }
            ));
        },
    )
    .map_err(|e| explain(e, file))?;
    pb.finish();
    let deposition_wall_s = t_dep.elapsed().as_secs_f64();
    let deposition_time_s = world.time;
    let loose = State {
        name: "loose",
        z_top: dep.surface_height_m,
        world: world.clone(),
    };
    let diameters: Vec<f64> = loose
        .world
        .particles
        .radius
        .iter()
        .map(|r| 2.0 * r)
        .collect();
    write_packing(out, &loose)?;
    write_psd(out, r, &diameters)?;
    let mut summary = summary_json(cfg, r, &dep, None, &loose, None, &diameters, dt, &limits);
    summary["stages_completed"] = json!(["deposition"]);
    summary["wall_time_s"] = json!(t_start.elapsed().as_secs_f64());
    summary["stage_wall_time_s"] = json!({ "deposition": deposition_wall_s });
    write_json(out, &summary)?;
    write_profiles(out, r, &[&loose])?;
    if args.loose_only {
        if !args.quiet {
            eprintln!(
                "  loose: e = {:.4}, height {:.3} mm ({:.1} s)",
                loose.sample(radius).void_ratio(),
                loose.z_top * 1e3,
                deposition_wall_s
            );
        }
        return Ok(());
    }

    // Vibration.
    let t_vib = Instant::now();
    let total = r.vibration.duration_s + r.vibration.settle_after_s;
    let pb = bar(
        args.quiet,
        (total * 1e3).ceil() as u64,
        "  vibration  [{bar:40}] {pos}/{len} ms  {msg}  ({elapsed}, eta {eta})",
    );
    let t0 = world.time;
    let mut vib_start: Option<f64> = None;
    // The height record so far is rewritten every 30 s of wall time, so that a long
    // run that is interrupted keeps it.
    let mut partial: Vec<lab::HeightRecord> = Vec::new();
    let mut last_write = Instant::now();
    let mut write_error: Option<anyhow::Error> = None;
    let vib = lab::vibrate(
        &mut world,
        &mut stepper,
        radius,
        &r.vibration,
        &mut |w, phase, rec| {
            if phase != Phase::Preload && vib_start.is_none() {
                vib_start = Some(w.time);
            }
            let done = (vib_start.map(|s| w.time - s).unwrap_or(0.0) * 1e3) as u64;
            // Settling lasts until the sample is at rest, possibly past the planned time.
            pb.set_length(pb.length().unwrap_or(0).max(done));
            pb.set_position(done);
            pb.set_message(format!(
                "{:?} · height {:.4} mm · t = {:.3} s",
                phase,
                rec.sample_height_m * 1e3,
                w.time - t0
            ));
            partial.push(*rec);
            if last_write.elapsed().as_secs() >= 30 && write_error.is_none() {
                write_error =
                    write_text(&out.join("vibration.csv"), &vibration_csv(&partial)).err();
                last_write = Instant::now();
            }
        },
    )
    .map_err(|e| explain(e, file))?;
    pb.finish();
    if let Some(e) = write_error {
        return Err(e);
    }
    let vibration_wall_s = t_vib.elapsed().as_secs_f64();
    let dense = State {
        name: "dense",
        z_top: vib.height_final_m,
        world,
    };
    write_packing(out, &dense)?;
    write_vibration(out, &vib, r.vibration.frequency_hz)?;
    write_profiles(out, r, &[&loose, &dense])?;
    let mut summary = summary_json(
        cfg,
        r,
        &dep,
        Some(&vib),
        &loose,
        Some(&dense),
        &diameters,
        dt,
        &limits,
    );
    summary["stages_completed"] = json!(["deposition", "vibration"]);
    summary["simulated_time_s"] = json!(dense.world.time);
    summary["deposition_simulated_time_s"] = json!(deposition_time_s);
    summary["wall_time_s"] = json!(t_start.elapsed().as_secs_f64());
    summary["stage_wall_time_s"] =
        json!({ "deposition": deposition_wall_s, "vibration": vibration_wall_s });
    write_json(out, &summary)?;
    if !args.quiet {
        eprintln!(
            "  e_max = {:.4} (height {:.3} mm), e_min = {:.4} (height {:.3} mm), {} spheres, {:.1} s",
            summary["void_ratio_loose"].as_f64().unwrap_or(f64::NAN),
            loose.z_top * 1e3,
            summary["void_ratio_dense"].as_f64().unwrap_or(f64::NAN),
            dense.z_top * 1e3,
            dense.world.particles.len(),
            t_start.elapsed().as_secs_f64()
        );
    }
    Ok(())
}

fn write_text(path: &Path, text: &str) -> Result<()> {
    write_atomic(path, text.as_bytes()).with_context(|| format!("writing {}", path.display()))
}

fn write_json(out: &Path, v: &serde_json::Value) -> Result<()> {
    write_text(
        &out.join("summary.json"),
        &(serde_json::to_string_pretty(v)? + "\n"),
    )
}

fn write_packing(out: &Path, s: &State) -> Result<()> {
    let p = &s.world.particles.in_input_order();
    write_text(
        &out.join(format!("packing_{}.csv", s.name)),
        &packing_csv(&p.pos, &p.radius, &p.layer),
    )?;
    let vtp = vtk::polydata_points(
        &p.pos,
        &[
            vtk::PointArray::Scalar("radius", &p.radius),
            vtk::PointArray::Vector("velocity", &p.vel),
            vtk::PointArray::Int("layer", &p.layer),
        ],
    );
    write_text(&out.join(format!("packing_{}.vtp", s.name)), &vtp)
}

fn write_psd(out: &Path, r: &Resolved, diameters: &[f64]) -> Result<()> {
    let (d0, d1) = (r.psd.d_min(), r.psd.d_max());
    let mut sizes: Vec<f64> = (0..=60)
        .map(|k| d0 * (d1 / d0).powf(k as f64 / 60.0))
        .collect();
    sizes.extend_from_slice(r.psd.diameters_m());
    sizes.sort_by(f64::total_cmp);
    sizes.dedup();
    let mut csv = String::from("diameter_m,percent_passing_requested,percent_passing_sampled\n");
    for &d in &sizes {
        writeln!(
            csv,
            "{d},{},{}",
            r.psd.passing_at(d),
            sampled_passing_at(diameters, d)
        )
        .unwrap();
    }
    write_text(&out.join("psd.csv"), &csv)?;
    draw(
        &out.join("psd.png"),
        &Chart {
            title: "Particle size distribution (mass % passing)".into(),
            x_label: "diameter (mm)".into(),
            y_label: "percent passing (%)".into(),
            log_x: true,
            series: vec![
                Series {
                    label: "requested sieve curve".into(),
                    points: r
                        .psd
                        .diameters_m()
                        .iter()
                        .zip(r.psd.percent_passing())
                        .map(|(d, p)| (d * 1e3, *p))
                        .collect(),
                    style: Style::LinePoints,
                },
                Series {
                    label: format!("sampled ({} spheres)", diameters.len()),
                    points: sizes
                        .iter()
                        .map(|&d| (d * 1e3, sampled_passing_at(diameters, d)))
                        .collect(),
                    style: Style::Line,
                },
            ],
        },
    )
}

/// The height record as CSV.
fn vibration_csv(record: &[lab::HeightRecord]) -> String {
    let mut csv = String::from("time_s,sample_height_m,plate_z_m,table_displacement_m\n");
    for h in record {
        writeln!(
            csv,
            "{},{},{},{}",
            h.time_s, h.sample_height_m, h.plate_z_m, h.table_displacement_m
        )
        .unwrap();
    }
    csv
}

/// A curve of (x, y) points.
type Curve = Vec<(f64, f64)>;

/// Mean and lowest sample height (mm) over consecutive windows of `window_s`, at
/// the window centres.
fn windowed(record: &[lab::HeightRecord], window_s: f64) -> (Curve, Curve) {
    let (mut mean, mut low) = (Vec::new(), Vec::new());
    let mut k = 0;
    while k < record.len() {
        let w = (record[k].time_s / window_s).floor();
        let start = k;
        while k < record.len() && (record[k].time_s / window_s).floor() == w {
            k += 1;
        }
        let h: Vec<f64> = record[start..k]
            .iter()
            .map(|r| 1e3 * r.sample_height_m)
            .collect();
        let t = (w + 0.5) * window_s;
        mean.push((t, h.iter().sum::<f64>() / h.len() as f64));
        low.push((t, h.iter().cloned().fold(f64::INFINITY, f64::min)));
    }
    (mean, low)
}

fn write_vibration(out: &Path, vib: &lab::VibrationReport, frequency_hz: f64) -> Result<()> {
    // Windows of five table cycles average out the plate's bouncing orbit.
    let window_s = 5.0 / frequency_hz;
    let (mean, low) = windowed(&vib.record, window_s);
    write_text(&out.join("vibration.csv"), &vibration_csv(&vib.record))?;
    draw(
        &out.join("vibration.png"),
        &Chart {
            title: "Sample height during and after vibration".into(),
            x_label: "time since the plate was laid (s)".into(),
            y_label: "sample height (mm)".into(),
            log_x: false,
            series: vec![
                Series {
                    label: "plate underside above the base".into(),
                    points: vib
                        .record
                        .iter()
                        .map(|h| (h.time_s, h.sample_height_m * 1e3))
                        .collect(),
                    style: Style::Line,
                },
                Series {
                    label: "mean over 5 table cycles".into(),
                    points: mean,
                    style: Style::Line,
                },
                Series {
                    label: "lowest over 5 table cycles".into(),
                    points: low,
                    style: Style::Line,
                },
            ],
        },
    )
}

fn write_profiles(out: &Path, r: &Resolved, states: &[&State]) -> Result<()> {
    let radius = 0.5 * r.deposition.mould_diameter_m;
    let mut slices = String::from("state,z_bottom_m,z_top_m,solid_fraction,void_ratio\n");
    let mut shells = String::from("state,r_inner_m,r_outer_m,porosity\n");
    let mut slice_series = Vec::new();
    let mut shell_series = Vec::new();
    for s in states {
        let sample = s.sample(radius);
        let prof = sample.slice_profile(r.slice_thickness_m);
        for sl in &prof {
            writeln!(
                slices,
                "{},{},{},{},{}",
                s.name, sl.z_lo_m, sl.z_hi_m, sl.solid_fraction, sl.void_ratio
            )
            .unwrap();
        }
        slice_series.push(Series {
            label: format!("{} (e = {:.3})", s.name, sample.void_ratio()),
            points: prof
                .iter()
                .map(|sl| (sl.void_ratio, 0.5e3 * (sl.z_lo_m + sl.z_hi_m)))
                .collect(),
            style: Style::LinePoints,
        });
        let rad = sample.radial_profile(r.radial_bins);
        for sh in &rad {
            writeln!(
                shells,
                "{},{},{},{}",
                s.name, sh.r_lo_m, sh.r_hi_m, sh.porosity
            )
            .unwrap();
        }
        shell_series.push(Series {
            label: s.name.to_string(),
            points: rad
                .iter()
                .map(|sh| (0.5e3 * (sh.r_lo_m + sh.r_hi_m), sh.porosity))
                .collect(),
            style: Style::LinePoints,
        });
    }
    write_text(&out.join("void_ratio_profile.csv"), &slices)?;
    write_text(&out.join("radial_porosity.csv"), &shells)?;
    draw(
        &out.join("void_ratio_profile.png"),
        &Chart {
            title: format!("Void ratio per {} mm slice", r.slice_thickness_m * 1e3),
            x_label: "void ratio e".into(),
            y_label: "height of slice centre above base (mm)".into(),
            log_x: false,
            series: slice_series,
        },
    )?;
    draw(
        &out.join("radial_porosity.png"),
        &Chart {
            title: "Radial porosity profile (whole sample height)".into(),
            x_label: "distance from the mould axis (mm)".into(),
            y_label: "porosity n".into(),
            log_x: false,
            series: shell_series,
        },
    )
}

/// Void ratio between d_max above the base and d_max below the top, the sample
/// without its boundary layers (SIMSOLS §2.4 reports both); `None` for samples
/// thinner than 4 d_max.
fn interior_void_ratio(s: &MouldSample, d_max: f64) -> Option<f64> {
    let (a, b) = (s.z_base + d_max, s.z_top - d_max);
    (s.z_top - s.z_base > 4.0 * d_max).then(|| {
        let vs = s.solid_volume_between(a, b);
        let vt = std::f64::consts::PI * s.radius * s.radius * (b - a);
        (vt - vs) / vs
    })
}

#[allow(clippy::too_many_arguments)]
fn summary_json(
    cfg: &PackConfig,
    r: &Resolved,
    dep: &lab::DepositionReport,
    vib: Option<&lab::VibrationReport>,
    loose: &State,
    dense: Option<&State>,
    diameters: &[f64],
    dt: f64,
    limits: &porelab::dem::TimeStepLimits,
) -> serde_json::Value {
    let radius = 0.5 * r.deposition.mould_diameter_m;
    let sampled = SizeStatistics::of_diameters(diameters);
    let requested = SizeStatistics::of_curve(&r.psd);
    let ls = loose.sample(radius);
    let e_loose = ls.void_ratio();
    let coordination =
        |s: &State| 2.0 * s.world.contact_count() as f64 / s.world.particles.len() as f64;
    let mut v = json!({
        "n_particles": diameters.len(),
        "void_ratio_loose": e_loose,
        "void_ratio_loose_interior": interior_void_ratio(&ls, r.psd.d_max()),
        "porosity_loose": e_loose / (1.0 + e_loose),
        "height_loose_m": loose.z_top,
        "coordination_number_loose": coordination(loose),
        "container_diameter_m": r.deposition.mould_diameter_m,
        "d10_m": sampled.d10_m,
        "d50_m": sampled.d50_m,
        "d60_m": sampled.d60_m,
        "uniformity_coefficient": sampled.uniformity_coefficient,
        "size_statistics_requested": requested,
        "size_statistics_sampled": sampled,
        "time_step_s": dt,
        "time_step_limits_s": limits,
        "simulated_time_s": loose.world.time,
        "layers": dep.layers,
        "layers_not_steady": dep.layers.iter().filter(|l| !l.settle.steady).count(),
        "conventions": {
            "void_ratio": "V_voids / V_solids of the mould volume between the base and the sample top; spheres counted exactly by their part inside",
            "height_loose_m": "mean free-surface height seen from above on a grid of d50/4 spacing",
            "height_dense_m": "underside of the surcharge plate after vibration and settling",
            "void_ratio_*_interior": "between d_max above the base and d_max below the top",
            "void_ratio_under_surcharge_before_vibration": "below the plate after it settled under the surcharge, before vibration: the loose state with the dense state's top convention",
            "coordination_number": "2 × sphere–sphere contacts / spheres (wall contacts excluded)",
            "d10_m, d50_m, d60_m": "of the sampled spheres, by mass"
        },
        "config": cfg,
        "resolved": { "deposition": r.deposition, "vibration": r.vibration },
    });
    if let (Some(vib), Some(dense)) = (vib, dense) {
        let ds = dense.sample(radius);
        let e = ds.void_ratio();
        v["void_ratio_dense"] = json!(e);
        v["void_ratio_dense_interior"] = json!(interior_void_ratio(&ds, r.psd.d_max()));
        v["porosity_dense"] = json!(e / (1.0 + e));
        v["height_dense_m"] = json!(dense.z_top);
        v["coordination_number_dense"] = json!(coordination(dense));
        v["relative_density_change"] = json!((e_loose - e) / e_loose);
        let before = MouldSample {
            z_top: vib.height_before_m,
            ..ls
        };
        v["void_ratio_under_surcharge_before_vibration"] = json!(before.void_ratio());
        v["vibration"] = json!({
            "cycles": vib.cycles,
            "plate_mass_kg": vib.plate_mass_kg,
            "preload": vib.preload,
            "settle_after": vib.settle_after,
            "height_before_m": vib.height_before_m,
            "height_end_of_vibration_m": vib.height_end_of_vibration_m,
            "height_final_m": vib.height_final_m,
        });
    }
    v
}
