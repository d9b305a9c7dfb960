//! `porelab couple`: DEM spheres settling through a resolved fluid, from a
//! TOML experiment (units in the key names, unknown keys rejected).

use crate::config::in_file;
use crate::plot::{self, Chart, Series, Style};
use anyhow::{anyhow, Result};
use indicatif::{ProgressBar, ProgressStyle};
use porelab::couple::suspension::Suspension;
use porelab::experiment::couple::{CoupleConfig, Record, CSV_HEADER};
use porelab::io::{vtk, write_atomic};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// The default experiment (also `examples/settling_sphere.toml`).
pub const DEFAULT_TOML: &str = include_str!("../../../examples/settling_sphere.toml");

#[derive(clap::Args)]
pub struct CoupleArgs {
    /// Experiment file (TOML); without it the built-in default
    /// (examples/settling_sphere.toml, ten Cate et al.'s E2 at 6 cells per diameter).
    config: Option<PathBuf>,
    /// Output folder.
    #[arg(long, default_value = "runs/couple")]
    out: PathBuf,
    /// Simulated time (s), instead of the file's run.duration_s.
    #[arg(long = "duration-s")]
    duration_s: Option<f64>,
    /// Worker threads (0: all cores).
    #[arg(long, default_value_t = 0)]
    threads: usize,
    /// No progress display.
    #[arg(long)]
    quiet: bool,
}

/// Parses and checks an experiment; `file` names it in errors.
pub fn parse(text: &str, file: &str) -> Result<CoupleConfig> {
    let c: CoupleConfig = crate::config::parse(text, file)?;
    c.validate().map_err(in_file(file))?;
    Ok(c)
}

pub fn run(args: CoupleArgs) -> Result<()> {
    crate::clear_outputs(
        &args.out,
        &[
            "summary.json",
            "particles.csv",
            "couple.pvd",
            "height.png",
            "velocity.png",
        ],
        &[],
    )?;
    let frames = args.out.join("frames");
    crate::clear_outputs(&frames, &[], &[("particles_", ".vtp"), ("fluid_", ".vti")])?;
    let (text, file) = crate::config::text_or_default(
        args.config.as_deref(),
        DEFAULT_TOML,
        "settling_sphere.toml",
    )?;
    let mut cfg = parse(&text, &file)?;
    if let Some(d) = args.duration_s {
        porelab::error::require_positive("--duration-s", d)?;
        cfg.run.duration_s = d;
    }
    crate::prepare_out_dir(&frames)?;
    let pool = crate::thread_pool(args.threads)?;
    pool.install(|| run_config(&cfg, &file, &args))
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
             {:.2} GB; at least {} steps, about {} or more",
            cfg.sphere.len(),
            n[0],
            n[1],
            n[2],
            cfg.domain.cell_size_m * 1e3,
            est.cells_per_diameter,
            est.bytes / 1e9,
            est.steps,
            porelab::numerics::human_time(est.seconds)
        );
    }
    let mut s = cfg.setup().map_err(in_file(file))?;
    let bar = if args.quiet {
        ProgressBar::hidden()
    } else {
        let b = ProgressBar::new((cfg.run.duration_s * 1e3).round() as u64);
        b.set_style(
            ProgressStyle::with_template("[{elapsed_precise}] {bar:30} {msg} (about {eta} left)")
                .unwrap(),
        );
        b
    };
    let mut rows: Vec<Record> = CoupleConfig::records(&s);
    let mut frames: Vec<(f64, String, String)> = Vec::new();
    write_frame(&args.out, &s, cfg, &mut frames)?;
    let mut next_frame = cfg.run.frame_interval_s;
    let mut steps = 0usize;
    let mut dem_substeps = 0usize;
    let mut fluid_s = 0.0;
    let mut max_speed: Vec<f64> = vec![0.0; cfg.sphere.len()];
    while s.time() < cfg.run.duration_s * (1.0 - 1e-12) {
        let dt = s
            .next_dt(cfg.run.max_dt_s)
            .min(cfg.run.duration_s - s.time());
        let t0 = std::time::Instant::now();
        let info = s.step(dt).map_err(in_file(file))?;
        fluid_s += t0.elapsed().as_secs_f64();
        steps += 1;
        dem_substeps += info.dem_substeps;
        let now = CoupleConfig::records(&s);
        for (m, r) in max_speed.iter_mut().zip(&now) {
            let v = r.velocity_m_s;
            *m = m.max((v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt());
        }
        check_side_walls(cfg, &now)?;
        rows.extend(now.iter().copied());
        if s.time() >= next_frame - 1e-9 || s.time() >= cfg.run.duration_s * (1.0 - 1e-12) {
            write_frame(&args.out, &s, cfg, &mut frames)?;
            write_csv(&args.out, &rows)?;
            next_frame += cfg.run.frame_interval_s;
        }
        let r0 = &now[0];
        bar.set_position((s.time() * 1e3).round() as u64);
        bar.set_message(format!(
            "t {:.3} s, sphere 0 at z {:.4} m, v_z {:+.4} m/s, step {:.1e} s",
            s.time(),
            r0.position_m[2],
            r0.velocity_m_s[2],
            dt
        ));
    }
    bar.finish_and_clear();
    write_csv(&args.out, &rows)?;
    plots(&args.out, cfg, &rows)?;
    let wall_s = clock.elapsed().as_secs_f64();
    let reference = cfg.reference.as_ref().map(|r| {
        serde_json::json!({
            "source": r.source,
            "terminal_velocity_m_s": r.terminal_velocity_m_s,
            "simulated_m_s": max_speed[0],
            "relative_error": max_speed[0] / r.terminal_velocity_m_s - 1.0,
        })
    });
    let nu = cfg.fluid.viscosity_pa_s / cfg.fluid.density_kg_m3;
    let mut summary = serde_json::json!({
        "config": cfg,
        "grid": n,
        "cells_per_diameter": est.cells_per_diameter,
        "steps": steps,
        "dem_substeps": dem_substeps,
        "simulated_time_s": s.time(),
        "largest_speed_m_s": max_speed,
        "reynolds_number_of_largest_speed": max_speed.iter().zip(&cfg.sphere)
            .map(|(v, sp)| v * sp.diameter_m / nu).collect::<Vec<_>>(),
        "reference": reference,
        "wall_time_s": wall_s,
        "seconds_per_step": fluid_s / steps.max(1) as f64,
        "seconds_per_simulated_second": fluid_s / s.time().max(1e-300),
        "threads": rayon::current_num_threads(),
        "lubrication": "none: gaps below a cell are resolved only as far as the grid resolves them",
        "force_coupling": "hydrodynamic force and torque held over the DEM sub-steps of each fluid step",
    });
    crate::provenance(&mut summary);
    write_atomic(
        &args.out.join("summary.json"),
        serde_json::to_string_pretty(&summary)?.as_bytes(),
    )?;
    if !args.quiet {
        let line = match &cfg.reference {
            Some(r) => format!(
                "largest settling speed {:.4} m/s against {:.4} m/s measured ({:+.1} %, {})",
                max_speed[0],
                r.terminal_velocity_m_s,
                100.0 * (max_speed[0] / r.terminal_velocity_m_s - 1.0),
                r.source
            ),
            None => format!(
                "largest settling speed of sphere 0: {:.4} m/s",
                max_speed[0]
            ),
        };
        eprintln!("{line}");
        eprintln!(
            "{steps} steps in {} ({:.3} s per step); written to {}",
            porelab::numerics::human_time(wall_s),
            fluid_s / steps.max(1) as f64,
            args.out.display()
        );
    }
    Ok(())
}

/// The DEM has no side walls: a sphere that reaches one stops the run.
fn check_side_walls(cfg: &CoupleConfig, now: &[Record]) -> Result<()> {
    for (r, sp) in now.iter().zip(&cfg.sphere) {
        let rad = 0.5 * sp.diameter_m;
        for a in 0..2 {
            let x = r.position_m[a];
            if x < rad || x > cfg.domain.size_m[a] - rad {
                return Err(anyhow!(
                    "sphere {} touched a side wall of the box at t = {:.3} s: the side walls \
                     are not DEM walls yet; place the spheres farther from them",
                    r.id,
                    r.time_s
                ));
            }
        }
        if r.position_m[2] > cfg.domain.size_m[2] - rad {
            return Err(anyhow!(
                "sphere {} touched the lid of the box at t = {:.3} s",
                r.id,
                r.time_s
            ));
        }
    }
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
    for m in 0..len {
        let c = porelab::numerics::coords(n, m);
        for a in 0..3 {
            let lower = fluid.field.u[a][m];
            let mut cu = c;
            cu[a] += 1;
            let upper = if cu[a] < n[a] {
                fluid.field.u[a][porelab::numerics::linear_index(n, cu)]
            } else {
                0.0
            };
            velocity[3 * m + a] = (0.5 * (lower + upper)) as f32;
        }
    }
    // 1 where a cell centre lies inside a sphere.
    let mut solid = vec![0f32; len];
    let h = fluid.h();
    for (x, r) in p.pos.iter().zip(&p.radius) {
        let lo = |a: usize| (((x[a] - r) / h - 0.5).floor().max(0.0)) as usize;
        let hi = |a: usize| ((((x[a] + r) / h - 0.5).ceil()) as usize).min(n[a] - 1);
        for k in lo(2)..=hi(2) {
            for j in lo(1)..=hi(1) {
                for i in lo(0)..=hi(0) {
                    let c = glam::DVec3::new(i as f64 + 0.5, j as f64 + 0.5, k as f64 + 0.5) * h;
                    if c.distance(*x) <= *r {
                        solid[porelab::numerics::linear_index(n, [i, j, k])] = 1.0;
                    }
                }
            }
        }
    }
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
                values: &solid,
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
    let mut pvd = String::from(
        "<?xml version=\"1.0\"?>\n<VTKFile type=\"Collection\" version=\"1.0\" byte_order=\"LittleEndian\">\n<Collection>\n",
    );
    for (t, pa, fl) in frames.iter() {
        writeln!(pvd, "<DataSet timestep=\"{t}\" part=\"0\" file=\"{pa}\"/>")?;
        writeln!(pvd, "<DataSet timestep=\"{t}\" part=\"1\" file=\"{fl}\"/>")?;
    }
    pvd.push_str("</Collection>\n</VTKFile>\n");
    write_atomic(&out.join("couple.pvd"), pvd.as_bytes())?;
    Ok(())
}

/// height.png and velocity.png: the centre height and the vertical velocity
/// of up to six spheres against time (SIMSOLS Fig. 5, ten Cate Fig. 4).
fn plots(out: &Path, cfg: &CoupleConfig, rows: &[Record]) -> Result<()> {
    let tracked = cfg.sphere.len().min(6);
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
            label: format!("measured terminal velocity ({})", re.source),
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
