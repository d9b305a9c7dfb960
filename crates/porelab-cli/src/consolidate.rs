//! `porelab clay consolidate`: the DEM oedometer test of a platelet assembly,
//! from a TOML experiment (units in the key names, unknown keys rejected).

use crate::config::in_file;
use crate::plot::{self, Chart, Series, Style};
use crate::progress::Progress;
use anyhow::{anyhow, Context, Result};
use plotters::prelude::*;
use porelab::clay::assembly::Assembly;
use porelab::clay::assembly::Forces;
use porelab::clay::oedometer::{consolidate, Branch, Relaxing, StepRecord};
use porelab::experiment::clay::{
    checkpoint, ddl_curve, prepare, resume, ClayConfig, ClaySummary, Prepared, Resumed,
};
use porelab::io::{vtk, write_atomic};
use std::path::{Path, PathBuf};

/// The default experiment (also `examples/clay_na_1e-3.toml`).
pub const DEFAULT_TOML: &str = include_str!("../../../examples/clay_na_1e-3.toml");

/// The default of `--checkpoint-interval-s` (s of wall time).
pub const CHECKPOINT_INTERVAL_S: f64 = 60.0;

#[derive(clap::Args)]
pub struct ConsolidateArgs {
    /// Experiment file (TOML); without it the built-in default (examples/clay_na_1e-3.toml).
    pub config: Option<PathBuf>,
    /// Output folder.
    #[arg(long, default_value = "runs/clay")]
    pub out: PathBuf,
    /// Worker threads (0: all cores).
    #[arg(long, default_value_t = 0)]
    pub threads: usize,
    /// Continue the test from its checkpoint (consolidate_checkpoint.bin in
    /// --out): after a stop, inside the load step it stopped in; or with load
    /// steps added to the experiment.
    #[arg(long)]
    pub resume: bool,
    /// Wall-clock seconds between checkpoints inside a load step (one is
    /// written after every finished step, and at once on Ctrl-C or SIGTERM);
    /// a killed test loses at most this much.
    #[arg(long, default_value_t = CHECKPOINT_INTERVAL_S)]
    pub checkpoint_interval_s: f64,
    /// No progress display.
    #[arg(long)]
    pub quiet: bool,
}

/// The checkpoint `clay consolidate` writes after every finished load step.
pub const CHECKPOINT: &str = "consolidate_checkpoint.bin";

/// Parses and checks an experiment; `file` names it in errors.
pub fn parse(text: &str, file: &str) -> Result<ClayConfig> {
    let c: ClayConfig = crate::config::parse(text, file)?;
    c.validate().map_err(in_file(file))?;
    Ok(c)
}

pub fn run(args: ConsolidateArgs) -> Result<()> {
    let (text, file) =
        crate::config::text_or_default(args.config.as_deref(), DEFAULT_TOML, "clay_na_1e-3.toml")?;
    run_text(args, &text, &file)
}

/// [`run`] on the experiment `text` (TOML, named `file` in messages) instead
/// of `args.config`.
pub fn run_text(args: ConsolidateArgs, text: &str, file: &str) -> Result<()> {
    if !(args.checkpoint_interval_s >= 0.0 && args.checkpoint_interval_s.is_finite()) {
        anyhow::bail!(
            "--checkpoint-interval-s {}: must be a number of seconds ≥ 0",
            args.checkpoint_interval_s
        );
    }
    let cfg = parse(text, file)?;
    let resumed = if args.resume {
        let path = args.out.join(CHECKPOINT);
        let bytes = std::fs::read(&path).map_err(|e| {
            anyhow!(
                "--resume: cannot read {} ({e}); run without --resume",
                path.display()
            )
        })?;
        Some(resume(&cfg, &bytes, &path.display().to_string()).map_err(in_file(file))?)
    } else {
        crate::clear_outputs(
            &args.out,
            &[
                "summary.json",
                "steps.csv",
                SERIES,
                "e_log_stress.png",
                "e_log_k.png",
                "anisotropy.png",
                CHECKPOINT,
            ],
            &[("fabric_", ".vtp"), ("fabric_", ".png")],
        )?;
        None
    };
    crate::prepare_out_dir(&args.out)?;
    let pool = crate::thread_pool(args.threads)?;
    pool.install(|| run_config(&cfg, file, &args, resumed))
}

fn run_config(
    cfg: &ClayConfig,
    file: &str,
    args: &ConsolidateArgs,
    resumed: Option<Resumed>,
) -> Result<()> {
    let t0 = std::time::Instant::now();
    let (prepared, records_so_far, from, wall_before) = match resumed {
        Some(r) => (r.prepared, r.records, r.from, r.wall_s),
        None => (
            prepare(cfg).map_err(in_file(file))?,
            Vec::new(),
            Relaxing::default(),
            0.0,
        ),
    };
    let first = from.load;
    let est = prepared.estimate(first).map_err(in_file(file))?;
    let Prepared {
        fluid,
        surface,
        props,
        assembly: mut a,
        schedule,
        params,
    } = prepared;
    let s = &cfg.sample;
    let t = props.thickness_m;
    if let Some(w) = fluid.theory_warning() {
        eprintln!("warning: {w}");
    }
    // The dispersed start (a continued test wrote it when it began).
    if !args.resume {
        write_snapshot(&args.out, "start", &a, t)?;
        write_series(&args.out, &[])?;
    }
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
        eprintln!(
            "  largest flow grid {:.3e} cells ({:.2} GB); wall time {}between {} and {}",
            est.flow_cells,
            est.bytes / 1e9,
            if first > 0 {
                "of the remaining steps "
            } else {
                ""
            },
            porelab::numerics::human_time(est.seconds[0]),
            porelab::numerics::human_time(est.seconds[1])
        );
        if args.resume {
            eprintln!(
                "  resumed after load step {first} of {}{} ({} of wall time before)",
                schedule.len(),
                match (from.steps, from.ended) {
                    (0, _) => String::new(),
                    (n, None) => format!(", in step {} at relaxation step {n}", first + 1),
                    (n, Some(_)) => format!(", step {} relaxed ({n} steps)", first + 1),
                },
                porelab::numerics::human_time(wall_before)
            );
        }
    }
    let bar = Progress::bar(
        args.quiet,
        schedule.len() as u64,
        "{spinner} [{elapsed_precise}] [{bar:20}] {pos}/{len} load steps · {msg}",
        "consolidation",
        "load steps",
    );
    bar.set_position(first as u64);
    let out = args.out.clone();
    // The finished records, shared by the step's writer and the checkpoints
    // taken inside a step; where the last checkpoint stands.
    let records = std::cell::RefCell::new(records_so_far);
    let holds = std::cell::Cell::new(from);
    let wall = || wall_before + t0.elapsed().as_secs_f64();
    let mut on_step = |r: &StepRecord, a: &Assembly| -> Result<(), porelab::error::Error> {
        let mut records = records.borrow_mut();
        records.push(r.clone());
        let io = |e: anyhow::Error| porelab::error::Error::Procedure(format!("{e:#}"));
        write_snapshot(&out, &step_snapshot(r.index), a, t).map_err(io)?;
        write_series(&out, &records).map_err(io)?;
        write_steps_csv(&out, &records).map_err(io)?;
        write_atomic(
            &out.join(CHECKPOINT),
            &checkpoint(cfg, a, &records, None, wall()),
        )?;
        holds.set(Relaxing {
            load: records.len(),
            ..Relaxing::default()
        });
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
        bar.println(line);
        let next = match schedule.get(records.len()) {
            Some((kpa, _)) => format!(
                "load step {}/{} ({kpa} kPa)",
                records.len() + 1,
                schedule.len()
            ),
            None => "the last load step done".into(),
        };
        bar.update(records.len() as u64, next);
        Ok(())
    };
    let mut last_checkpoint = std::time::Instant::now();
    let mut checkpoint_error = None;
    let mut progress = |a: &Assembly, at: &Relaxing, f: &Forces, stopping: bool| {
        if at.steps.is_multiple_of(500) {
            bar.set_message(format!(
                "load step {}/{} ({:.0} kPa): relaxation step {}, platen {:.1} kPa, unbalanced {:.2e}",
                at.load + 1,
                schedule.len(),
                schedule[at.load].0,
                at.steps,
                f.platen_stress_pa * 1e-3,
                f.unbalanced_ratio
            ));
            bar.tick();
        }
        // Inside a load step: at a stop, at the end of the relaxation (the
        // flow solve follows), and every --checkpoint-interval-s.
        if stopping
            || at.ended.is_some()
            || last_checkpoint.elapsed().as_secs_f64() >= args.checkpoint_interval_s
        {
            let bytes = checkpoint(cfg, a, &records.borrow(), Some(*at), wall());
            match write_atomic(&out.join(CHECKPOINT), &bytes) {
                Ok(()) => holds.set(*at),
                Err(e) => {
                    checkpoint_error = Some(e);
                    return false;
                }
            }
            last_checkpoint = std::time::Instant::now();
        }
        true
    };
    let outcome = consolidate(
        &mut a,
        &props,
        &schedule,
        from,
        &params,
        &mut on_step,
        &mut progress,
    );
    bar.finish_and_clear();
    if let Some(e) = checkpoint_error {
        return Err(e.into());
    }
    if let Err(e) = outcome {
        let e = anyhow::Error::from(e);
        let at = holds.get();
        return Err(match porelab::interrupt::requested() {
            true => e.context(format!(
                "stopped: {} keeps the finished load steps ({} of {}){} ({CHECKPOINT}); --resume \
                 continues the test",
                args.out.display(),
                at.load,
                schedule.len(),
                match (at.steps, at.ended) {
                    (0, _) => String::new(),
                    (n, None) => format!(" and step {} at relaxation step {n}", at.load + 1),
                    (n, Some(_)) => format!(" and step {} relaxed ({n} steps)", at.load + 1),
                }
            )),
            false => e,
        });
    }
    let records = records.into_inner();
    let wall = wall_before + t0.elapsed().as_secs_f64();
    let theory = ddl_curve(&fluid, &surface, cfg, &schedule)?;
    write_plots(&args.out, &records, &theory)?;
    let steps: usize = records.iter().map(|r| r.relaxation_steps).sum();
    let n_records = records.len();
    let summary = ClaySummary::new(file, cfg, &fluid, records, schedule.len(), &theory, wall);
    // Through a Value, so that the keys are sorted as they always were.
    write_atomic(
        &args.out.join("summary.json"),
        serde_json::to_string_pretty(&{
            let mut v = serde_json::to_value(&summary)?;
            crate::provenance(&mut v);
            v
        })?
        .as_bytes(),
    )?;
    if !args.quiet {
        eprintln!(
            "{} load steps, {steps} relaxation steps, {:.1} s ({:.3e} platelet-steps/s on {} threads); \
             results in {}",
            n_records,
            wall,
            steps as f64 * a.len() as f64 / wall,
            rayon::current_num_threads(),
            args.out.display()
        );
    }
    if !summary.all_in_equilibrium {
        return Err(crate::NotConverged(format!(
            "{} of {} load steps did not reach equilibrium within loading.max_steps_per_load = {} \
             (see steps.csv, column converged); the files are written, with all_in_equilibrium = false",
            summary.records.len() - summary.steps_in_equilibrium,
            summary.records.len(),
            cfg.loading.max_steps_per_load
        ))
        .into());
    }
    Ok(())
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
/// consolidation.pvd, the snapshots as a ParaView time series: time 0 the
/// dispersed start, time k the assembly after the k-th load step.
fn write_series(out: &Path, records: &[StepRecord]) -> Result<()> {
    let files: Vec<(f64, String)> = std::iter::once((0.0, "start".to_string()))
        .chain(
            records
                .iter()
                .map(|r| ((r.index + 1) as f64, step_snapshot(r.index))),
        )
        .map(|(k, name)| (k, format!("fabric_{name}.vtp")))
        .collect();
    let entries: Vec<(f64, usize, &str)> = files.iter().map(|(k, f)| (*k, 0, f.as_str())).collect();
    write_atomic(&out.join(SERIES), vtk::collection(&entries).as_bytes())?;
    Ok(())
}

/// The snapshot name of load step `index` (0-based).
fn step_snapshot(index: usize) -> String {
    format!("step_{index:02}")
}

/// The snapshots' time series for ParaView.
const SERIES: &str = "consolidation.pvd";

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
    let branch = |b: Branch, f: &dyn Fn(&StepRecord) -> Option<(f64, f64)>| -> Vec<(f64, f64)> {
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
                    points: branch(Branch::Loading, &e_of),
                    style: Style::LinePoints,
                },
                Series {
                    label: "DEM unloading".into(),
                    points: branch(Branch::Unloading, &e_of),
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
                    points: branch(Branch::Loading, &k_of),
                    style: Style::LinePoints,
                },
                Series {
                    label: "flow solver, unloading".into(),
                    points: branch(Branch::Unloading, &k_of),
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
                    points: branch(Branch::Loading, &|r| {
                        Some((r.target_stress_kpa, r.fabric.fourier_anisotropy))
                    }),
                    style: Style::LinePoints,
                },
                Series {
                    label: "F1 − F2, loading".into(),
                    points: branch(Branch::Loading, &|r| {
                        Some((r.target_stress_kpa, r.fabric.eigenvalue_difference))
                    }),
                    style: Style::LinePoints,
                },
                Series {
                    label: "a = 2(F1 − F2), unloading".into(),
                    points: branch(Branch::Unloading, &|r| {
                        Some((r.target_stress_kpa, r.fabric.fourier_anisotropy))
                    }),
                    style: Style::Points,
                },
            ],
        },
    )?;
    Ok(())
}
