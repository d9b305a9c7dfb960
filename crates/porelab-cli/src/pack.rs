//! `porelab pack`: deposition and vibration of a sample, and its reports.

use crate::config::{in_file, QUICK_TOML};
use crate::plot::{draw, Chart, Series, Style};
use crate::progress::Progress;
use anyhow::{Context, Result};
use porelab::experiment::pack::{
    checkpoint, CheckpointStage, PackConfig, PackPlan, PackSummary, PackedState, Packing, Start,
};
use porelab::io::{packing::packing_csv, vtk, write_atomic};
use porelab::lab::{self, Phase};
use porelab::psd::sampled_passing_at;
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
    /// Continue an interrupted or killed run from its checkpoint
    /// (pack_checkpoint.bin in --out), with the same experiment.
    #[arg(long)]
    pub resume: bool,
    /// Wall-clock seconds between checkpoints (written whole at a settling
    /// check or a height record; also at every settled layer of the
    /// deposition, when it ends, and at once on Ctrl-C or SIGTERM); a killed
    /// run loses at most this much.
    #[arg(long, default_value_t = 600.0)]
    pub checkpoint_interval_s: f64,
    /// No progress bars.
    #[arg(long)]
    pub quiet: bool,
}

pub fn run(args: PackArgs) -> Result<()> {
    let (cfg, file) = match &args.config {
        Some(p) => (crate::config::load(p)?, p.display().to_string()),
        None => (
            crate::config::parse(QUICK_TOML, "built-in quick.toml")?,
            "built-in quick.toml".to_string(),
        ),
    };
    let mut cfg: PackConfig = cfg;
    if let Some(t) = args.vibration_s {
        cfg.vibration.duration_s = t;
    }
    if !(args.checkpoint_interval_s >= 0.0 && args.checkpoint_interval_s.is_finite()) {
        anyhow::bail!(
            "--checkpoint-interval-s {}: must be a number of seconds ≥ 0",
            args.checkpoint_interval_s
        );
    }
    crate::prepare_out_dir(&args.out)?;
    let pool = crate::thread_pool(args.threads)?;
    let ck = Checkpoints {
        resume: args.resume,
        interval_s: args.checkpoint_interval_s,
    };
    pool.install(|| execute(&cfg, &file, &args.out, args.quiet, args.loose_only, &ck).map(|_| ()))
}

/// The checkpoint a pack run writes in its output folder.
pub const CHECKPOINT: &str = "pack_checkpoint.bin";

/// How a pack run keeps checkpoints.
#[derive(Clone, Copy, Debug)]
pub struct Checkpoints {
    /// Continue from the checkpoint in the output folder.
    pub resume: bool,
    /// Wall-clock seconds between checkpoints.
    pub interval_s: f64,
}

impl Default for Checkpoints {
    fn default() -> Self {
        Checkpoints {
            resume: false,
            interval_s: 600.0,
        }
    }
}

/// Writes checkpoints when their interval has passed, or at once when a stop
/// is requested (the state handed over is whole: it is taken between two
/// stretches of steps); keeps the first write error for the end of the run,
/// and what the last checkpoint holds for the message of a stopped run.
struct CheckpointWriter {
    path: PathBuf,
    interval_s: f64,
    last: Instant,
    error: Option<anyhow::Error>,
    /// The stage and simulated time (s) of the last checkpoint written.
    holds: Option<(&'static str, f64)>,
}

impl CheckpointWriter {
    /// Writes the checkpoint `bytes()` of `stage` at simulated time `t_s` if
    /// it is due.
    fn offer(&mut self, stage: &'static str, t_s: f64, bytes: &dyn Fn() -> Vec<u8>) {
        let due =
            self.last.elapsed().as_secs_f64() >= self.interval_s || porelab::interrupt::requested();
        if due && self.error.is_none() {
            self.write(stage, t_s, &bytes());
        }
    }

    fn write(&mut self, stage: &'static str, t_s: f64, bytes: &[u8]) {
        self.error = write_atomic(&self.path, bytes)
            .with_context(|| format!("writing {}", self.path.display()))
            .err();
        if self.error.is_none() {
            self.holds = Some((stage, t_s));
        }
        self.last = Instant::now();
    }

    /// The error of a run stopped by a request, saying where its checkpoint
    /// stands and how to continue.
    fn stopped(&self, e: anyhow::Error) -> anyhow::Error {
        match (porelab::interrupt::requested(), self.holds) {
            (true, Some((stage, t))) => e.context(format!(
                "stopped: {} holds the run at t = {t:.4} s simulated ({stage}); --resume continues it",
                self.path.display()
            )),
            _ => e,
        }
    }
}

/// The files `pack` writes.
pub const PACK_OUTPUTS: [&str; 13] = [
    "summary.json",
    "packing_loose.csv",
    "packing_loose.vtp",
    "packing_dense.csv",
    "packing_dense.vtp",
    "vibration.csv",
    "vibration.png",
    "void_ratio_profile.csv",
    "void_ratio_profile.png",
    "radial_porosity.csv",
    "radial_porosity.png",
    "psd.csv",
    "psd.png",
];

/// Runs the pack experiment `cfg` (its file named `file` in messages) and
/// writes every output under `out`; `loose_only` stops after the deposition.
pub fn execute(
    cfg: &PackConfig,
    file: &str,
    out: &Path,
    quiet: bool,
    loose_only: bool,
    checkpoints: &Checkpoints,
) -> Result<PackSummary> {
    let outcome = execute_states(cfg, file, out, quiet, loose_only, checkpoints)?;
    at_rest(outcome.summary)
}

/// A finished pack run: its summary and the prepared states.
pub struct PackOutcome {
    /// The summary (as summary.json).
    pub summary: PackSummary,
    /// The loose sample (e_max).
    pub loose: PackedState,
    /// The dense sample (e_min); none with `loose_only`.
    pub dense: Option<PackedState>,
}

/// [`execute`] without its equilibrium verdict (see [`PackSummary::not_at_rest`]),
/// returning the states as well.
pub fn execute_states(
    cfg: &PackConfig,
    file: &str,
    out: &Path,
    quiet: bool,
    loose_only: bool,
    checkpoints: &Checkpoints,
) -> Result<PackOutcome> {
    let plan = cfg.resolve().map_err(in_file(file))?;
    let ck_path = out.join(CHECKPOINT);
    let resumed = if checkpoints.resume {
        let bytes = std::fs::read(&ck_path).map_err(|e| {
            anyhow::anyhow!(
                "--resume: cannot read {} ({e}); run without --resume",
                ck_path.display()
            )
        })?;
        let name = ck_path.display().to_string();
        Some(Packing::resume(cfg, &bytes, &name).map_err(in_file(file))?)
    } else {
        crate::clear_outputs(out, &[&PACK_OUTPUTS[..], &[CHECKPOINT]].concat(), &[])?;
        None
    };
    crate::prepare_out_dir(out)?;
    let t_start = Instant::now();
    // The stage to continue, and the run's wall time before this invocation.
    let holds = resumed.as_ref().map(|(p, start, _)| match start {
        Start::Deposition(_) => ("deposition", p.world.time),
        Start::Vibration { .. } => ("vibration", p.world.time),
    });
    let (mut packing, start, wall_before) = match resumed {
        Some(r) => r,
        None => (
            Packing::new(plan).map_err(in_file(file))?,
            Start::Deposition(lab::DepositionState::start()),
            0.0,
        ),
    };
    let mut writer = CheckpointWriter {
        path: ck_path,
        interval_s: checkpoints.interval_s,
        last: Instant::now(),
        error: None,
        holds,
    };
    let elapsed = |t: &Instant| wall_before + t.elapsed().as_secs_f64();
    let r = packing.plan.clone();
    let radius = packing.mould_radius_m();
    // Spheres, memory and time before any work: refuse what cannot fit.
    let est = packing.checked_estimate(file)?;
    if !quiet {
        eprintln!(
            "porelab pack: {file} → {}\n  mould {} mm, sample {} mm, ≈{} spheres, time step {:.3e} s (Rayleigh time {:.3e} s), {} threads",
            out.display(),
            r.deposition.mould_diameter_m * 1e3,
            r.deposition.target_height_m * 1e3,
            packing.spheres_estimate(),
            packing.dt,
            packing.limits.rayleigh_s,
            rayon::current_num_threads()
        );
        eprintln!(
            "  about {:.2} s simulated ({:.1e} steps), memory ≈ {:.2} GB, wall time ≈ {} (at {:.0e} particle-steps/s)",
            est.simulated_s,
            est.steps,
            est.bytes / 1e9,
            porelab::numerics::human_time(est.wall_s),
            porelab::experiment::pack::assumed_particle_steps_per_s()
        );
        if checkpoints.resume {
            eprintln!(
                "  resumed at t = {:.4} s simulated ({} spheres), after {} of wall time",
                packing.world.time,
                packing.world.particles.len(),
                porelab::numerics::human_time(wall_before)
            );
        }
    }

    // The vibration's state and its wall time before this invocation, when
    // a checkpoint of the vibration is continued.
    let (dep, vib_from) = match start {
        Start::Deposition(from) => {
            let pb = Progress::bar(
                quiet,
                (r.deposition.target_height_m * 1e6) as u64,
                "  deposition [{bar:40}] {pos}/{len} µm  {msg}  ({elapsed})",
                "deposition",
                "µm",
            );
            // The bar: the surface so far (m).
            let report =
                |surface_m: f64, message: String| pb.update((surface_m * 1e6) as u64, message);
            let hooks = lab::DepositionHooks {
                on_layer: &mut |w, l| report(l.surface_height_m, layer_message(w, l)),
                // Every layer at rest is a checkpoint; a settling layer is
                // one every interval and where a stop lands.
                resumable: &mut |w, check, state| {
                    let st = state();
                    let bytes = |state| {
                        let stage = CheckpointStage::Deposition {
                            state,
                            wall_s: elapsed(&t_start),
                        };
                        checkpoint(cfg, stage, w, None)
                    };
                    match check {
                        None => writer.write("deposition", w.time, &bytes(st)),
                        Some(c) => {
                            report(st.surface_height_m, settling_message(w, &st, c));
                            writer.offer("deposition", w.time, &|| bytes(st.clone()))
                        }
                    }
                },
            };
            let mut dep = packing
                .deposit_from(from, hooks)
                .map_err(in_file(file))
                .map_err(|e| writer.stopped(e))?;
            pb.finish();
            dep.wall_s += wall_before;
            (dep, None)
        }
        Start::Vibration { deposited, state } => {
            let before = wall_before - deposited.wall_s;
            (*deposited, Some((state, before)))
        }
    };
    let loose = &dep.loose;
    let diameters = loose.diameters();
    write_packing(out, loose)?;
    write_psd(out, &r, &diameters)?;
    let summary = packing.summary(cfg, &dep, None, elapsed(&t_start));
    write_json(out, &summary)?;
    write_profiles(out, &r, &[loose])?;
    if loose_only {
        if !quiet {
            eprintln!(
                "  loose: e = {:.4}, height {:.3} mm ({:.1} s)",
                loose.sample(radius).void_ratio(),
                loose.z_top * 1e3,
                dep.wall_s
            );
        }
        remove_checkpoint(&writer.path)?;
        return Ok(PackOutcome {
            summary,
            loose: dep.loose,
            dense: None,
        });
    }

    // Vibration, from its start (the deposition's end is a checkpoint) or
    // from the checkpoint's moment.
    let (vib_state, vib_wall_before) = match vib_from {
        Some(from) => from,
        None => {
            let stage = CheckpointStage::vibration(&dep, None, elapsed(&t_start));
            let bytes = checkpoint(cfg, stage, &packing.world, Some(&loose.world));
            writer.write("vibration", packing.world.time, &bytes);
            (None, 0.0)
        }
    };
    let total = r.vibration.planned_time_s();
    let pb = Progress::bar(
        quiet,
        (total * 1e3).ceil() as u64,
        "  vibration  [{bar:40}] {pos}/{len} ms  {msg}  ({elapsed}, eta {eta})",
        "vibration",
        "ms",
    );
    let t0 = vib_state
        .as_ref()
        .map_or(packing.world.time, |st| st.start_s);
    let mut vib_start: Option<f64> = match packing.world.walls.motion {
        porelab::dem::MouldMotion::Sinusoid { start_s, .. } => Some(start_s),
        porelab::dem::MouldMotion::Static => vib_state
            .as_ref()
            .and_then(|st| st.after_table)
            .map(|a| a.table_start_s),
    };
    // The height record so far is rewritten every 30 s of wall time, so that a long
    // run that is interrupted keeps it.
    let mut partial: Vec<lab::HeightRecord> = vib_state
        .as_ref()
        .map_or(Vec::new(), |st| st.record.clone());
    let mut last_write = Instant::now();
    let mut write_error: Option<anyhow::Error> = None;
    let vib = packing
        .vibrate_from(
            vib_state,
            &mut |w, phase, rec| {
                if phase != Phase::Preload && vib_start.is_none() {
                    vib_start = Some(w.time);
                }
                let done = (vib_start.map(|s| w.time - s).unwrap_or(0.0) * 1e3) as u64;
                // Settling lasts until the sample is at rest, possibly past the planned time.
                pb.set_length(pb.length().unwrap_or(0).max(done));
                let message = format!(
                    "{:?} · height {:.4} mm · t = {:.3} s",
                    phase,
                    rec.sample_height_m * 1e3,
                    w.time - t0
                );
                pb.update(done, message);
                partial.push(*rec);
                if last_write.elapsed().as_secs() >= 30 && write_error.is_none() {
                    write_error =
                        write_text(&out.join("vibration.csv"), &vibration_csv(&partial)).err();
                    last_write = Instant::now();
                }
            },
            &mut |w, state| {
                writer.offer("vibration", w.time, &|| {
                    let stage = CheckpointStage::vibration(&dep, Some(state()), elapsed(&t_start));
                    checkpoint(cfg, stage, w, Some(&dep.loose.world))
                })
            },
        )
        .map_err(in_file(file))
        .map_err(|e| writer.stopped(e))
        .map(|mut v| {
            v.wall_s += vib_wall_before;
            v
        })?;
    pb.finish();
    if let Some(e) = write_error.or(writer.error.take()) {
        return Err(e);
    }
    let dense = &vib.dense;
    write_packing(out, dense)?;
    write_vibration(out, &vib.report, r.vibration.frequency_hz)?;
    write_profiles(out, &r, &[loose, dense])?;
    let summary = packing.summary(cfg, &dep, Some(&vib), elapsed(&t_start));
    write_json(out, &summary)?;
    remove_checkpoint(&writer.path)?;
    if !quiet {
        let d = summary.dense.as_ref();
        eprintln!(
            "  e_max = {:.4} (height {:.3} mm), e_min = {:.4} (height {:.3} mm), {} spheres, {:.1} s",
            summary.void_ratio_loose,
            loose.z_top * 1e3,
            d.map_or(f64::NAN, |d| d.void_ratio_dense),
            dense.z_top * 1e3,
            dense.world.particles.len(),
            elapsed(&t_start)
        );
        if let Some(d) = d {
            let o = d.overlaps_dense;
            eprintln!(
                "  overlaps in the dense state: spheres ≤ {:.2} % of the radius (mean {:.2} %), walls ≤ {:.2} %",
                100.0 * o.sphere_max,
                100.0 * o.sphere_mean,
                100.0 * o.wall_max
            );
            eprintln!(
                "  densest state passed while vibrating: e = {:.4} (plate at {:.3} mm)",
                d.void_ratio_lowest_during_vibration,
                d.vibration.height_lowest_during_vibration_m * 1e3
            );
            if let Some(u) = r.vibration.unload_to_pa {
                eprintln!(
                    "  e_min read unloaded to {:.3} kPa; under the full surcharge it was {:.4} (height {:.3} mm)",
                    u * 1e-3,
                    d.void_ratio_under_surcharge_after_vibration,
                    d.vibration.height_under_surcharge_m * 1e3
                );
            }
        }
        if let Some(w) = summary.too_soft() {
            eprintln!("  warning: {w}");
        }
    }
    Ok(PackOutcome {
        summary,
        loose: dep.loose,
        dense: Some(vib.dense),
    })
}

/// The progress line of a layer at rest.
pub(crate) fn layer_message(w: &porelab::dem::World, l: &lab::LayerReport) -> String {
    format!(
        "layer {} · {} spheres · e = {:.3} · t = {:.3} s{}",
        l.layer,
        w.particles.len(),
        l.void_ratio,
        w.time,
        if l.settle.steady { "" } else { " (not steady)" }
    )
}

/// The progress line of a check of the settling layer of `st`.
pub(crate) fn settling_message(
    w: &porelab::dem::World,
    st: &lab::DepositionState,
    c: &lab::SettleCheck,
) -> String {
    format!(
        "layer {} settling · {} spheres · {:.3} s since release · rms speed {:.1e} m/s",
        st.next_layer,
        w.particles.len(),
        c.spent_s,
        c.rms_speed_m_s
    )
}

/// A finished run needs no checkpoint.
fn remove_checkpoint(path: &Path) -> Result<()> {
    match std::fs::remove_file(path) {
        Err(e) if e.kind() != std::io::ErrorKind::NotFound => {
            Err(e).with_context(|| format!("removing {}", path.display()))
        }
        _ => Ok(()),
    }
}

/// The summary, or — when a deposited layer or the final settling reached its
/// time limit before the sample came to rest — the out-of-equilibrium exit
/// (status 4), after every file is written.
fn at_rest(summary: PackSummary) -> Result<PackSummary> {
    match summary.not_at_rest() {
        Some(why) => Err(crate::NotConverged(format!(
            "{why}; the files are written (layers_not_steady in summary.json): raise the time limits"
        ))
        .into()),
        None => Ok(summary),
    }
}

/// Writes `text` to `path` whole or not at all.
pub fn write_text(path: &Path, text: &str) -> Result<()> {
    write_atomic(path, text.as_bytes()).with_context(|| format!("writing {}", path.display()))
}

fn write_json(out: &Path, summary: &PackSummary) -> Result<()> {
    // Through a Value, so that the keys are sorted as they always were.
    let mut v = serde_json::to_value(summary)?;
    crate::provenance(&mut v);
    write_text(
        &out.join("summary.json"),
        &(serde_json::to_string_pretty(&v)? + "\n"),
    )
}

fn write_packing(out: &Path, s: &PackedState) -> Result<()> {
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

fn write_psd(out: &Path, r: &PackPlan, diameters: &[f64]) -> Result<()> {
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

fn write_profiles(out: &Path, r: &PackPlan, states: &[&PackedState]) -> Result<()> {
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
