//! `porelab rev`: the representative elementary volume (SIMSOLS §2.4).

use crate::config::in_file;
use crate::plot::{draw, Chart, Series, Style};
use crate::progress::Progress;
use anyhow::{anyhow, Context, Result};
use porelab::experiment::rev::{
    cube_point, cube_rule, emax_point, emax_rule, slice_study, CubePoint, CubeSides, CubeSource,
    EmaxPoint, RevConfig, RevRecord, RevRule, SampleState, SliceStudy,
};
use porelab::io::packing::read_packing;
use porelab::io::write_atomic;
use porelab::measure::MouldSample;
use serde_json::Value;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// Which parts of the study run.
#[derive(Clone, Copy, Debug, PartialEq, clap::ValueEnum)]
pub enum Part {
    /// (a) Void ratio per slice along the height.
    Slices,
    /// (b) Maximum void ratio against mould diameter / d_min.
    Emax,
    /// (c) Permeability against the edge of a central cube.
    Cubes,
}

impl Part {
    /// The part named `name` as on the command line (`slices`, `emax`,
    /// `cubes`), or an error that lists them.
    pub fn named(name: &str) -> Result<Part> {
        <Part as clap::ValueEnum>::from_str(name, false).map_err(|_| {
            let names: Vec<String> = <Part as clap::ValueEnum>::value_variants()
                .iter()
                .filter_map(clap::ValueEnum::to_possible_value)
                .map(|v| format!("\"{}\"", v.get_name()))
                .collect();
            anyhow!(
                "only: {name:?} is not a part of the study; the parts are {}",
                names.join(", ")
            )
        })
    }
}

/// Arguments of `porelab rev`.
#[derive(clap::Args)]
pub struct RevArgs {
    /// Experiment file (TOML): a `pack` experiment with a [rev] section; without
    /// it the built-in quick experiment with the [rev] defaults.
    pub config: Option<PathBuf>,
    /// Output folder.
    #[arg(long, default_value = "runs/rev")]
    pub out: PathBuf,
    /// Run only these parts (comma separated; default all).
    #[arg(long, value_enum, value_delimiter = ',')]
    pub only: Option<Vec<Part>>,
    /// Continue the study in --out: keep its finished reference sample (or
    /// continue it from its checkpoint), moulds and cubes. Refused when the
    /// sample preparation changed; moulds and cubes added to [rev] run alone.
    #[arg(long)]
    pub resume: bool,
    /// Worker threads; 0 uses every core. Results do not depend on it.
    #[arg(long, default_value_t = 0)]
    pub threads: usize,
    /// No progress display.
    #[arg(long)]
    pub quiet: bool,
}

/// The record of this folder's study.
const RECORD: &str = "rev_record.json";

fn write_record(out: &Path, r: &RevRecord) -> Result<()> {
    write_atomic(
        &out.join(RECORD),
        (serde_json::to_string_pretty(r)? + "\n").as_bytes(),
    )?;
    Ok(())
}

/// The study's record: the one in `out` for `--resume` (taken up for `cfg`),
/// else a new one, after the outputs of an earlier study are removed.
fn record_for(args: &RevArgs, cfg: &RevConfig) -> Result<RevRecord> {
    let out = &args.out;
    let path = out.join(RECORD);
    if !args.resume {
        crate::clear_outputs(
            out,
            &[
                "rev.json",
                RECORD,
                "slices.csv",
                "slices.png",
                "emax.csv",
                "emax.png",
                "cubes.csv",
                "cubes.png",
            ],
            &[],
        )?;
        return Ok(RevRecord::new(cfg));
    }
    if !path.is_file() {
        return Err(anyhow!(
            "--resume: {} holds no study to resume (no {RECORD}); run without --resume",
            out.display()
        ));
    }
    let mut r: RevRecord = serde_json::from_value(crate::config::read_json(&path)?)
        .with_context(|| format!("{}: not a porelab rev record", path.display()))?;
    let note = r
        .resume_with(cfg)
        .map_err(|e| anyhow!("--resume {}: {e}", out.display()))?;
    if let (Some(note), false) = (note, args.quiet) {
        eprintln!("  --resume: {note}");
    }
    Ok(r)
}

pub fn run(args: RevArgs) -> Result<()> {
    let (text, file) = crate::config::text_or_default(
        args.config.as_deref(),
        crate::config::QUICK_TOML,
        "quick.toml",
    )?;
    let value: Value = crate::config::parse(&text, &file)?;
    let cfg = RevConfig::from_value(value).map_err(in_file(&file))?;
    let plan = cfg.pack.resolve().map_err(in_file(&file))?;
    let parts = args
        .only
        .clone()
        .unwrap_or(vec![Part::Slices, Part::Emax, Part::Cubes]);
    let d_min = plan.psd.d_min();
    let d_max = plan.psd.d_max();
    for &ratio in &cfg.rev.mould_ratios {
        if parts.contains(&Part::Emax) && ratio * d_min < 2.0 * d_max {
            return Err(anyhow!(
                "{file}: [rev] mould_ratios: {ratio} gives a {:.3} mm mould, narrower than twice the \
                 largest particle ({:.3} mm); the smallest allowed ratio is {:.2}",
                ratio * d_min * 1e3,
                2.0 * d_max * 1e3,
                2.0 * d_max / d_min
            ));
        }
    }
    // What the studies need, before any work: refuse what cannot fit.
    if parts.contains(&Part::Emax) {
        let (spheres, secs) =
            porelab::experiment::rev::emax_estimate(&cfg.pack, &cfg.rev.mould_ratios)
                .map_err(in_file(&file))?;
        if !args.quiet {
            eprintln!(
                "  e_max study: {} moulds, about {spheres:.0} spheres in all, about {} (at {:.0e} \
                 particle-steps/s)",
                cfg.rev.mould_ratios.len(),
                porelab::numerics::human_time(secs),
                porelab::experiment::pack::assumed_particle_steps_per_s()
            );
        }
    }
    if parts.contains(&Part::Cubes) {
        porelab::experiment::rev::cubes_fit(&plan, &cfg.rev).map_err(in_file(&file))?;
    }
    let out = &args.out;
    let mut record = record_for(&args, &cfg)?;
    crate::prepare_out_dir(out)?;
    record.command_lines.push(std::env::args().collect());
    write_record(out, &record)?;
    let record = &mut record;
    let pool = crate::thread_pool(args.threads)?;
    let stopped = |e: anyhow::Error| {
        if porelab::interrupt::requested() {
            e.context(format!(
                "stopped: {} keeps the finished parts ({RECORD}); --resume continues the study",
                out.display()
            ))
        } else {
            e
        }
    };
    pool.install(|| -> Result<()> {
        let mut summary = serde_json::json!({ "config_file": file, "config": cfg });
        crate::provenance(&mut summary);
        let pack_out = out.join("pack");
        let reference_kept = record.reference_done && pack_out.join("summary.json").is_file();
        if (parts.contains(&Part::Slices) || parts.contains(&Part::Cubes)) && !reference_kept {
            let said = format!(
                "porelab rev: the reference sample ({file}) → {}",
                pack_out.display()
            );
            crate::progress::line(args.quiet, "rev", &said);
            // A reference sample cut short continues from its checkpoint.
            let ck = crate::pack::Checkpoints {
                resume: args.resume && pack_out.join(crate::pack::CHECKPOINT).is_file(),
                ..Default::default()
            };
            crate::pack::execute(&cfg.pack, &file, &pack_out, args.quiet, false, &ck)?;
            record.reference_done = true;
            write_record(out, record)?;
        } else if reference_kept && !args.quiet {
            eprintln!(
                "porelab rev: the reference sample in {}: finished earlier, kept",
                pack_out.display()
            );
        }
        if parts.contains(&Part::Slices) {
            let s = slices(&cfg, out)?;
            summary["slices"] = serde_json::to_value(&s)?;
        }
        // What did not reach its criterion: said on the last line, exit 4.
        let mut invalid = Vec::new();
        if parts.contains(&Part::Emax) {
            let (points, rule) = emax(&cfg, &file, out, args.quiet, record)?;
            for p in points.iter().filter(|p| p.layers_not_steady > 0) {
                invalid.push(format!(
                    "the deposition in the {} mm mould did not come to rest ({} layers at their time limit)",
                    p.mould_diameter_mm, p.layers_not_steady
                ));
            }
            summary["e_max"] = serde_json::json!({ "points": points, "rule": rule });
        }
        if parts.contains(&Part::Cubes) {
            let (points, rule) = cubes(&cfg, out, args.quiet, record)?;
            for p in points.iter().filter(|p| p.permeability_m2.is_some() && !p.converged) {
                invalid.push(format!("the {} d50 cube did not converge", p.edge_d50));
            }
            summary["cubes"] = serde_json::json!({
                "sides": cfg.rev.cube_sides,
                "state": cfg.rev.cube_state,
                "points": points,
                "rule": rule,
            });
        }
        crate::pack::write_text(
            &out.join("rev.json"),
            &(serde_json::to_string_pretty(&summary)? + "\n"),
        )?;
        let show = |label: String, r: &Value| {
            println!(
                "{label}: {} — {}",
                r["size"]
                    .as_f64()
                    .map_or("not reached".into(), |s| format!("{s}")),
                r["rule"].as_str().unwrap_or("")
            )
        };
        if let Value::Array(a) = &summary["slices"] {
            for st in a {
                show(
                    format!(
                        "height ({}, {} mm slices)",
                        st["state"].as_str().unwrap_or("?"),
                        st["thickness_mm"]
                    ),
                    &st["height_rule"],
                );
            }
        }
        for (key, label) in [("e_max", "mould"), ("cubes", "cube")] {
            if let Some(r) = summary[key].get("rule") {
                show(label.to_string(), r);
            }
        }
        if !invalid.is_empty() {
            return Err(crate::NotConverged(format!(
                "{}; the files are written, and the rules use only the valid points",
                invalid.join("; ")
            ))
            .into());
        }
        Ok(())
    })
    .map_err(stopped)
}

/// The point `kept` finds in the record, or a new one from `make`, added to
/// the record's list `points` and written at once (so a stop keeps it); with
/// what a progress line adds for it (", finished earlier, kept" or nothing).
fn kept_or_made<T: Clone>(
    out: &Path,
    record: &mut RevRecord,
    kept: impl FnOnce(&RevRecord) -> Option<&T>,
    points: fn(&mut RevRecord) -> &mut Vec<T>,
    make: impl FnOnce() -> Result<T>,
) -> Result<(T, &'static str)> {
    if let Some(p) = kept(record) {
        return Ok((p.clone(), ", finished earlier, kept"));
    }
    let p = make()?;
    points(record).push(p.clone());
    write_record(out, record)?;
    Ok((p, ""))
}

/// (a): slice profiles and the cumulative void ratio from the base up.
fn slices(cfg: &RevConfig, out: &Path) -> Result<Vec<SliceStudy>> {
    let pack = crate::config::read_json(&out.join("pack").join("summary.json"))?;
    let radius = 0.5e-3 * cfg.pack.mould.diameter_mm;
    let mut studies = Vec::new();
    let mut csv =
        String::from("state,slice_thickness_mm,z_bottom_m,z_top_m,solid_fraction,void_ratio\n");
    let mut series = Vec::new();
    for state in ["loose", "dense"] {
        let spheres = read_packing(&out.join("pack").join(format!("packing_{state}.csv")))?;
        let pos: Vec<_> = spheres.iter().map(|s| s.pos).collect();
        let radii: Vec<f64> = spheres.iter().map(|s| s.radius).collect();
        let z_top = pack[format!("height_{state}_m")]
            .as_f64()
            .ok_or_else(|| anyhow!("the pack summary lacks height_{state}_m"))?;
        let sample = MouldSample {
            pos: &pos,
            radii: &radii,
            radius,
            z_base: 0.0,
            z_top,
        };
        for &t in &cfg.rev.slice_thicknesses_mm {
            let prof = sample.slice_profile(t * 1e-3);
            for sl in &prof {
                writeln!(
                    csv,
                    "{state},{t},{},{},{},{}",
                    sl.z_lo_m, sl.z_hi_m, sl.solid_fraction, sl.void_ratio
                )
                .unwrap();
            }
            series.push(Series {
                label: format!("{state}, {t} mm slices"),
                points: prof
                    .iter()
                    .map(|sl| (sl.void_ratio, 0.5e3 * (sl.z_lo_m + sl.z_hi_m)))
                    .collect(),
                style: Style::LinePoints,
            });
            studies.push(slice_study(state, &sample, t, cfg.rev.void_ratio_tolerance));
        }
    }
    crate::pack::write_text(&out.join("slices.csv"), &csv)?;
    draw(
        &out.join("slices.png"),
        &Chart {
            title: "Void ratio per slice (SIMSOLS Fig. 8)".into(),
            x_label: "void ratio e".into(),
            y_label: "height of the slice centre above the base (mm)".into(),
            log_x: false,
            series,
        },
    )?;
    Ok(studies)
}

/// (b): one deposition per mould diameter (those in `record` kept).
fn emax(
    cfg: &RevConfig,
    file: &str,
    out: &Path,
    quiet: bool,
    record: &mut RevRecord,
) -> Result<(Vec<EmaxPoint>, RevRule)> {
    let mut points = Vec::new();
    let mut csv =
        String::from("mould_ratio,mould_diameter_mm,spheres,void_ratio,void_ratio_interior\n");
    for &ratio in &cfg.rev.mould_ratios {
        let (p, kept_note) = kept_or_made(
            out,
            record,
            |r| r.e_max_point(ratio),
            |r| &mut r.e_max_points,
            || {
                let template = "  {spinner} [{elapsed_precise}] e_max: {msg}";
                let bar = Progress::spinner(quiet, template, "e_max");
                let say = |m: String| {
                    bar.set_message(format!("D/d_min = {ratio}: {m}"));
                    bar.tick();
                };
                let hooks = porelab::lab::DepositionHooks {
                    on_layer: &mut |w, l| say(crate::pack::layer_message(w, l)),
                    resumable: &mut |w, check, state| {
                        if let Some(c) = check {
                            say(crate::pack::settling_message(w, &state(), c))
                        }
                    },
                };
                let p = emax_point(&cfg.pack, ratio, hooks).map_err(in_file(file));
                bar.finish_and_clear();
                p
            },
        )?;
        let said = format!(
            "  e_max: mould {:.2} mm (D/d_min = {ratio}): {} spheres, e = {:.4} ({:.1} s){kept_note}",
            p.mould_diameter_mm, p.spheres, p.void_ratio, p.wall_s
        );
        crate::progress::line(quiet, "rev", &said);
        writeln!(
            csv,
            "{ratio},{},{},{},{}",
            p.mould_diameter_mm,
            p.spheres,
            p.void_ratio,
            p.void_ratio_interior
                .map_or(String::new(), |x| x.to_string())
        )
        .unwrap();
        points.push(p);
        // Written after every mould: an interrupted study keeps the finished ones.
        crate::pack::write_text(&out.join("emax.csv"), &csv)?;
    }
    let rule = emax_rule(&points, cfg.rev.void_ratio_tolerance);
    draw(
        &out.join("emax.png"),
        &Chart {
            title: "Maximum void ratio against mould size (SIMSOLS Fig. 6)".into(),
            x_label: "mould diameter / smallest particle diameter".into(),
            y_label: "e_max".into(),
            log_x: false,
            series: vec![
                Series {
                    label: "whole sample".into(),
                    points: points
                        .iter()
                        .map(|p| (p.mould_ratio, p.void_ratio))
                        .collect(),
                    style: Style::LinePoints,
                },
                Series {
                    label: "without one d_max at top and base".into(),
                    points: points
                        .iter()
                        .filter_map(|p| p.void_ratio_interior.map(|e| (p.mould_ratio, e)))
                        .collect(),
                    style: Style::LinePoints,
                },
            ],
        },
    )?;
    Ok((points, rule))
}

/// (c): the permeameter on cubes cut from the centre of the sample (those
/// in `record` kept).
fn cubes(
    cfg: &RevConfig,
    out: &Path,
    quiet: bool,
    record: &mut RevRecord,
) -> Result<(Vec<CubePoint>, RevRule)> {
    let state = match cfg.rev.cube_state {
        SampleState::Loose => "loose",
        SampleState::Dense => "dense",
    };
    let pack = crate::config::read_json(&out.join("pack").join("summary.json"))?;
    let spheres = read_packing(&out.join("pack").join(format!("packing_{state}.csv")))?;
    let pos: Vec<_> = spheres.iter().map(|s| s.pos).collect();
    let radii: Vec<f64> = spheres.iter().map(|s| s.radius).collect();
    let d50 = pack["d50_m"]
        .as_f64()
        .ok_or_else(|| anyhow!("the pack summary lacks d50_m"))?;
    let src = CubeSource {
        pos: &pos,
        radii: &radii,
        mould_diameter_m: 1e-3 * cfg.pack.mould.diameter_mm,
        height_m: pack[format!("height_{state}_m")].as_f64().unwrap_or(0.0),
        d50_m: d50,
    };
    let periodic = cfg.rev.cube_sides == CubeSides::Periodic;
    let mut points = Vec::new();
    let mut csv = String::from("edge_d50,edge_mm,cells,porosity,permeability_m2,converged,note\n");
    for &edge in &cfg.rev.cube_edges_d50 {
        let l = edge * d50;
        let (p, kept_note) = kept_or_made(
            out,
            record,
            |r| r.cube_point(edge),
            |r| &mut r.cube_points,
            || {
                let template = "  {spinner} [{elapsed_precise}] cube {msg}";
                let bar = Progress::spinner(quiet, template, "cube");
                let p = cube_point(&src, &cfg.rev, edge, &mut |r| {
                    bar.set_message(format!(
                        "{edge} d50: iteration {}, residual {:.2e}",
                        r.iteration, r.residual
                    ));
                    bar.tick();
                });
                bar.finish_and_clear();
                Ok(p?)
            },
        )?;
        let said = format!(
            "  cube {edge} d50 ({:.2} mm): {}{kept_note}",
            l * 1e3,
            p.permeability_m2.map_or(p.note.clone(), |k| format!(
                "k = {k:.4e} m², porosity {:.4}",
                p.porosity
            ))
        );
        crate::progress::line(quiet, "rev", &said);
        writeln!(
            csv,
            "{},{},{},{},{},{},\"{}\"",
            p.edge_d50,
            p.edge_mm,
            p.cells,
            p.porosity,
            p.permeability_m2
                .map_or(String::new(), |k| format!("{k:e}")),
            p.converged,
            p.note
        )
        .unwrap();
        points.push(p);
        crate::pack::write_text(&out.join("cubes.csv"), &csv)?;
    }
    let rule = cube_rule(&points, cfg.rev.permeability_tolerance);
    let done: Vec<&CubePoint> = points
        .iter()
        .filter(|p| p.converged && p.permeability_m2.is_some())
        .collect();
    draw(
        &out.join("cubes.png"),
        &Chart {
            title: format!(
                "Permeability of central cubes ({state} sample, {} sides)",
                if periodic { "periodic" } else { "sealed" }
            ),
            x_label: "cube edge / d50".into(),
            y_label: "k (1e-9 m²)".into(),
            log_x: false,
            series: vec![Series {
                label: format!("{} cells per smallest diameter", cfg.rev.cells_per_diameter),
                points: done
                    .iter()
                    .map(|p| (p.edge_d50, p.permeability_m2.unwrap_or(f64::NAN) * 1e9))
                    .collect(),
                style: Style::LinePoints,
            }],
        },
    )?;
    Ok((points, rule))
}
