//! `porelab couple`: DEM spheres settling through a resolved fluid, from a
//! TOML experiment (units in the key names, unknown keys rejected).

use crate::config::in_file;
use crate::plot::{self, Chart, Series, Style};
use crate::progress::Progress;
use anyhow::Result;
use porelab::couple::suspension::{CoupledStep, Suspension};
use porelab::experiment::couple::{
    BedMeasure, BedReport, CoupleConfig, CoupleRun, Record, CSV_HEADER,
};
use porelab::io::{vtk, write_atomic};
use porelab::voxel::VoxelGrid;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// The checkpoint, rewritten with every frame.
const CHECKPOINT: &str = "checkpoint.bin";

/// The default experiment (also `examples/settling_sphere.toml`).
pub const DEFAULT_TOML: &str = include_str!("../../../examples/settling_sphere.toml");

#[derive(clap::Args)]
pub struct CoupleArgs {
    /// Experiment file (TOML); without it the built-in default
    /// (examples/settling_sphere.toml, ten Cate et al.'s E2 at 6 cells per diameter).
    pub config: Option<PathBuf>,
    /// Output folder.
    #[arg(long, default_value = "runs/couple")]
    pub out: PathBuf,
    /// Simulated time (s), instead of the file's run.duration_s.
    #[arg(long = "duration-s")]
    pub duration_s: Option<f64>,
    /// Continue the run in --out from its last checkpoint (written with every
    /// frame); only run.duration_s (or --duration-s) may differ.
    #[arg(long)]
    pub resume: bool,
    /// Worker threads (0: all cores).
    #[arg(long, default_value_t = 0)]
    pub threads: usize,
    /// No progress display.
    #[arg(long)]
    pub quiet: bool,
}

/// Parses and checks an experiment; `file` names it in errors.
pub fn parse(text: &str, file: &str) -> Result<CoupleConfig> {
    let c: CoupleConfig = crate::config::parse(text, file)?;
    c.validate().map_err(in_file(file))?;
    Ok(c)
}

pub fn run(args: CoupleArgs) -> Result<()> {
    let (text, file) = crate::config::text_or_default(
        args.config.as_deref(),
        DEFAULT_TOML,
        "settling_sphere.toml",
    )?;
    run_text(args, &text, &file)
}

/// [`run`] on the experiment `text` (TOML, named `file` in messages) instead
/// of `args.config`.
pub fn run_text(args: CoupleArgs, text: &str, file: &str) -> Result<()> {
    let mut cfg = parse(text, file)?;
    if let Some(d) = args.duration_s {
        porelab::error::require_positive("--duration-s", d)?;
        cfg.run.duration_s = d;
    }
    let frames = args.out.join("frames");
    if !args.resume {
        crate::clear_outputs(
            &args.out,
            &[
                "summary.json",
                "particles.csv",
                "couple.pvd",
                "height.png",
                "velocity.png",
                "bed_profile.csv",
                "bed_profile.png",
                "dry_bed.vtp",
                CHECKPOINT,
            ],
            &[],
        )?;
        crate::clear_outputs(&frames, &[], &[("particles_", ".vtp"), ("fluid_", ".vti")])?;
    }
    crate::prepare_out_dir(&args.out)?;
    crate::prepare_out_dir(&frames)?;
    let pool = crate::thread_pool(args.threads)?;
    pool.install(|| run_config(&cfg, file, &args))
}

fn run_config(cfg: &CoupleConfig, file: &str, args: &CoupleArgs) -> Result<()> {
    let clock = std::time::Instant::now();
    let est = cfg.estimate();
    porelab::machine::fits_in_memory(
        est.bytes,
        "the coupled fluid",
        "raise box.cell_size_m or shrink box.size_m",
    )
    .map_err(in_file(file))?;
    let n = cfg.dims();
    if !args.quiet {
        eprintln!(
            "{} sphere(s) in a {}×{}×{} box of {} mm cells ({:.1} cells per smallest diameter), \
             {:.2} GB; {}about {} steps, {}",
            cfg.sphere_count(),
            n[0],
            n[1],
            n[2],
            cfg.domain.cell_size_m * 1e3,
            est.cells_per_diameter,
            est.bytes / 1e9,
            if cfg.bed.is_some() {
                "until the bed is at rest, at most "
            } else {
                ""
            },
            est.steps,
            porelab::numerics::human_time(est.seconds)
        );
    }
    let (mut run, mut rows, mut frames, mut next_frame) = if args.resume {
        let path = args.out.join(CHECKPOINT);
        let bytes = std::fs::read(&path).map_err(|e| {
            anyhow::anyhow!(
                "--resume: cannot read {} ({e}); run without --resume",
                path.display()
            )
        })?;
        let (run, extra) = CoupleRun::resume(cfg, &bytes, &path.display().to_string())?;
        let frames: Vec<(f64, String, String)> = serde_json::from_value(extra["frames"].clone())?;
        let next_frame = extra["next_frame"].as_f64().unwrap_or(0.0);
        // The rows up to the checkpoint (a kill may have come between the
        // two files).
        let t = run.suspension.time();
        let text = std::fs::read_to_string(args.out.join("particles.csv"))?;
        let rows: Vec<Record> = text
            .lines()
            .skip(1)
            .filter_map(Record::parse)
            .filter(|r| r.time_s <= t)
            .collect();
        if !args.quiet {
            eprintln!("resuming at t = {t} s from {}", path.display());
        }
        (run, rows, frames, next_frame)
    } else {
        let run = CoupleRun::new(cfg).map_err(in_file(file))?;
        let rows = run.records();
        let mut frames = Vec::new();
        write_frame(&args.out, &run.suspension, cfg, &mut frames)?;
        (run, rows, frames, cfg.run.frame_interval_s)
    };
    let bar = Progress::bar(
        args.quiet,
        (cfg.run.duration_s * 1e3).round() as u64,
        "[{elapsed_precise}] {bar:30} {msg} (about {eta} left)",
        "couple",
        "ms",
    );
    // The rows so far and the state to continue from, with the frames
    // written and the time of the next.
    let keep = |run: &CoupleRun, rows: &[Record], frames: &[(f64, String, String)], next: f64| {
        write_csv(&args.out, rows)?;
        let extra = serde_json::json!({ "frames": frames, "next_frame": next });
        write_atomic(&args.out.join(CHECKPOINT), &run.checkpoint(extra))?;
        anyhow::Ok(())
    };
    while !run.done() {
        // Run-time failures keep their type: a numerical one exits 3. A stop
        // (checked before the step changes anything) keeps the run where it
        // stands.
        let (info, now) = match run.step() {
            Ok(step) => step,
            Err(e) if porelab::interrupt::requested() => {
                keep(&run, &rows, &frames, next_frame)?;
                return Err(anyhow::Error::from(e).context(format!(
                    "stopped: {} keeps the run to t = {:.4} s ({CHECKPOINT}); --resume continues it",
                    args.out.display(),
                    run.suspension.time()
                )));
            }
            Err(e) => return Err(e.into()),
        };
        rows.extend(now.iter().copied());
        let t = run.suspension.time();
        if t >= next_frame - 1e-9 || run.done() {
            write_frame(&args.out, &run.suspension, cfg, &mut frames)?;
            next_frame += cfg.run.frame_interval_s;
            keep(&run, &rows, &frames, next_frame)?;
        }
        bar.update((t * 1e3).round() as u64, progress_line(&now, &info));
    }
    bar.finish_and_clear();
    plots(&args.out, cfg, run.spheres().len(), &rows)?;
    let dry_world = run.measure_bed()?;
    if let Some(w) = &dry_world {
        write_spheres(&args.out.join("dry_bed.vtp"), w)?;
    }
    if let Some(bed) = &run.summary.bed {
        write_bed_profile(&args.out, bed)?;
    }
    let wall_s = clock.elapsed().as_secs_f64();
    let sm = &run.summary;
    let mut summary = serde_json::json!({
        "config": cfg,
        "wall_time_s": wall_s,
        "threads": rayon::current_num_threads(),
    });
    if let (Some(o), serde_json::Value::Object(m)) =
        (summary.as_object_mut(), serde_json::to_value(sm)?)
    {
        o.extend(m);
    }
    crate::provenance(&mut summary);
    write_atomic(
        &args.out.join("summary.json"),
        serde_json::to_string_pretty(&summary)?.as_bytes(),
    )?;
    if !args.quiet {
        let line = match &sm.reference {
            Some(r) => format!(
                "largest settling speed {:.4} m/s against {:.4} m/s ({:+.1} %, {})",
                r.simulated_m_s,
                r.terminal_velocity_m_s,
                100.0 * r.relative_error,
                r.source
            ),
            None if sm.largest_speed_m_s.len() == 1 => format!(
                "largest settling speed of sphere 0: {:.4} m/s",
                sm.largest_speed_m_s[0]
            ),
            None => {
                let (i, v) = sm.fastest();
                format!(
                    "largest speed of any sphere: {v:.4} m/s (sphere {i}, Re {:.2})",
                    sm.reynolds_number_of_largest_speed[i]
                )
            }
        };
        eprintln!("{line}");
        if let Some(b) = &sm.bed {
            let dry = b.dry.as_ref().map_or(String::new(), |d| {
                format!(
                    "; dry: {}; the fluid changes e by {:+.3}",
                    bed_line(d),
                    b.void_ratio_change.unwrap_or(f64::NAN)
                )
            });
            eprintln!(
                "settled bed in the fluid: {} after {:.2} s{dry}",
                bed_line(&b.wet),
                b.wet.time_s
            );
        }
        eprintln!(
            "{} steps in {} ({:.3} s per step); written to {}",
            sm.steps,
            porelab::numerics::human_time(wall_s),
            sm.seconds_per_step,
            args.out.display()
        );
    }
    if let Some(why) = sm.bed.as_ref().and_then(|b| b.not_at_rest()) {
        return Err(crate::NotConverged(format!(
            "{why}; the files are written (bed.*.at_rest in summary.json): raise run.duration_s"
        ))
        .into());
    }
    Ok(())
}

/// The progress line: sphere 0 alone, or the mean height and the fastest
/// of many; the step and its solver iterations.
fn progress_line(now: &[Record], info: &CoupledStep) -> String {
    let f = &info.fluid;
    let step = format!(
        "step {:.1e} s (CG {}, V-cycles {})",
        f.dt, f.viscous_iterations, f.pressure_cycles
    );
    if now.len() == 1 {
        return format!(
            "t {:.3} s, sphere 0 at z {:.4} m, v_z {:+.4} m/s, {step}",
            now[0].time_s, now[0].position_m[2], now[0].velocity_m_s[2]
        );
    }
    let z = now.iter().map(|r| r.position_m[2]).sum::<f64>() / now.len() as f64;
    let v = now
        .iter()
        .map(|r| glam::DVec3::from_array(r.velocity_m_s).length())
        .fold(0.0, f64::max);
    format!(
        "t {:.3} s, {} spheres, mean z {z:.4} m, fastest {v:.4} m/s, {step}",
        now[0].time_s,
        now.len()
    )
}

/// A bed's void ratio, that of its core (if thick enough) and its surface.
fn bed_line(m: &BedMeasure) -> String {
    let core = m
        .core_void_ratio
        .map_or("no core: thinner than three diameters".into(), |e| {
            format!("{e:.3} in the core")
        });
    format!(
        "e = {:.3} ({core}), surface at {:.2} mm",
        m.void_ratio,
        m.surface_height_m * 1e3
    )
}

/// bed_profile.csv: the void ratio per slice of the bed in the fluid and,
/// if deposited, dry.
fn write_bed_profile(out: &Path, bed: &BedReport) -> Result<()> {
    let mut text = String::from("bed,z_lo_m,z_hi_m,solid_fraction,void_ratio\n");
    for (name, m) in bed.beds() {
        for s in &m.profile {
            writeln!(
                text,
                "{name},{:e},{:e},{:e},{:e}",
                s.z_lo_m, s.z_hi_m, s.solid_fraction, s.void_ratio
            )?;
        }
    }
    write_atomic(&out.join("bed_profile.csv"), text.as_bytes())?;
    let series = bed
        .beds()
        .map(|(name, m)| Series {
            label: if name == "wet" { "in the fluid" } else { "dry" }.into(),
            points: m
                .profile
                .iter()
                .map(|s| (s.void_ratio, 0.5 * (s.z_lo_m + s.z_hi_m) * 1e3))
                .collect(),
            style: Style::Line,
        })
        .collect();
    plot::draw(
        &out.join("bed_profile.png"),
        &Chart {
            title: "Void ratio of the settled bed".into(),
            x_label: "void ratio e".into(),
            y_label: "height (mm)".into(),
            log_x: false,
            series,
        },
    )?;
    Ok(())
}

/// The spheres of `world` as a ParaView point set (radius, id).
fn write_spheres(path: &Path, world: &porelab::dem::World) -> Result<()> {
    let p = world.particles.in_input_order();
    let vtp = vtk::polydata_points(
        &p.pos,
        &[
            vtk::PointArray::Scalar("radius", &p.radius),
            vtk::PointArray::Int("id", &p.id),
        ],
    );
    write_atomic(path, vtp.as_bytes())?;
    Ok(())
}

fn write_csv(out: &Path, rows: &[Record]) -> Result<()> {
    let mut text = String::with_capacity(200 * rows.len() + 100);
    text.push_str(CSV_HEADER);
    text.push('\n');
    for r in rows {
        text.push_str(&r.csv());
        text.push('\n');
    }
    write_atomic(&out.join("particles.csv"), text.as_bytes())?;
    Ok(())
}

/// Writes frames/particles_NNNN.vtp and frames/fluid_NNNN.vti, then the
/// collection couple.pvd with every frame so far.
fn write_frame(
    out: &Path,
    s: &Suspension,
    cfg: &CoupleConfig,
    frames: &mut Vec<(f64, String, String)>,
) -> Result<()> {
    let k = frames.len();
    let p = s.world.particles.in_input_order();
    let radius: Vec<f64> = p.radius.clone();
    let ids: Vec<u32> = p.id.clone();
    let force: Vec<glam::DVec3> = (0..p.len()).map(|i| s.hydro(i).force).collect();
    let vtp = vtk::polydata_points(
        &p.pos,
        &[
            vtk::PointArray::Scalar("radius", &radius),
            vtk::PointArray::Vector("velocity_m_s", &p.vel),
            vtk::PointArray::Vector("hydrodynamic_force_n", &force),
            vtk::PointArray::Int("id", &ids),
        ],
    );
    let particles = format!("frames/particles_{k:04}.vtp");
    write_atomic(&out.join(&particles), vtp.as_bytes())?;
    let fluid = &s.fluid;
    let n = fluid.dims();
    let len = n[0] * n[1] * n[2];
    let mut velocity = vec![0f32; 3 * len];
    for (m, v) in velocity.chunks_exact_mut(3).enumerate() {
        let c = fluid.cell_velocity(m);
        for a in 0..3 {
            v[a] = c[a] as f32;
        }
    }
    let mut grid = VoxelGrid::new(n, fluid.h(), glam::DVec3::ZERO);
    grid.rasterize_spheres(&p.pos, &p.radius, [false; 3], 2);
    let rho = cfg.fluid.density_kg_m3;
    let pressure: Vec<f32> = fluid.p.iter().map(|&p| (rho * p) as f32).collect();
    let vti = vtk::image_data_cells(
        n,
        fluid.h(),
        [0.0; 3],
        &[
            vtk::CellArray {
                name: "solid_fraction",
                components: 1,
                values: &grid.solid,
            },
            vtk::CellArray {
                name: "pressure_pa",
                components: 1,
                values: &pressure,
            },
            vtk::CellArray {
                name: "velocity_m_s",
                components: 3,
                values: &velocity,
            },
        ],
    );
    let fluid_name = format!("frames/fluid_{k:04}.vti");
    write_atomic(&out.join(&fluid_name), &vti)?;
    frames.push((s.time(), particles, fluid_name));
    let entries: Vec<(f64, usize, &str)> = frames
        .iter()
        .flat_map(|(t, pa, fl)| [(*t, 0, pa.as_str()), (*t, 1, fl.as_str())])
        .collect();
    write_atomic(
        &out.join("couple.pvd"),
        vtk::collection(&entries).as_bytes(),
    )?;
    Ok(())
}

/// height.png and velocity.png: the centre height and the vertical velocity
/// of up to six spheres against time (SIMSOLS Fig. 5, ten Cate Fig. 4).
fn plots(out: &Path, cfg: &CoupleConfig, spheres: usize, rows: &[Record]) -> Result<()> {
    let tracked = spheres.min(6);
    let series = |f: &dyn Fn(&Record) -> f64| -> Vec<Series> {
        (0..tracked)
            .map(|id| Series {
                label: format!("sphere {id}"),
                points: rows
                    .iter()
                    .filter(|r| r.id == id)
                    .map(|r| (r.time_s, f(r)))
                    .collect(),
                style: Style::Line,
            })
            .collect()
    };
    plot::draw(
        &out.join("height.png"),
        &Chart {
            title: "Height of the sphere centre".into(),
            x_label: "time (s)".into(),
            y_label: "z (m)".into(),
            log_x: false,
            series: series(&|r| r.position_m[2]),
        },
    )?;
    let mut v = series(&|r| r.velocity_m_s[2]);
    if let Some(re) = &cfg.reference {
        let t_end = rows.last().map_or(1.0, |r| r.time_s);
        v.push(Series {
            label: format!("reference terminal velocity ({})", re.source),
            points: vec![
                (0.0, -re.terminal_velocity_m_s),
                (t_end, -re.terminal_velocity_m_s),
            ],
            style: Style::Line,
        });
    }
    plot::draw(
        &out.join("velocity.png"),
        &Chart {
            title: "Vertical velocity of the sphere".into(),
            x_label: "time (s)".into(),
            y_label: "v_z (m/s)".into(),
            log_x: false,
            series: v,
        },
    )?;
    Ok(())
}
