//! `porelab run`: the SIMSOLS experiment in one command, with resume and the
//! Table 1 report.

use crate::config::in_file;
use crate::trace::TraceSpec;
use anyhow::{anyhow, Context, Result};
use porelab::experiment::flow::FlowConfig;
use porelab::experiment::run::{Report, RunConfig, RunRecord, StateResult};
use porelab::io::packing::read_packing;
use porelab::io::write_atomic;
use serde_json::Value;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// The built-in default experiment (also `examples/run_default.toml`).
pub const DEFAULT_RUN_TOML: &str = include_str!("../../../examples/run_default.toml");

/// Arguments of `porelab run`.
#[derive(clap::Args)]
pub struct RunArgs {
    /// Experiment file (TOML): a `pack` experiment with [permeameter],
    /// [streamlines] and [study] sections; without it the built-in default.
    pub config: Option<PathBuf>,
    /// Output folder.
    #[arg(long, default_value = "runs/default")]
    pub out: PathBuf,
    /// Continue a run in --out from its last finished stage (refused when the
    /// configuration changed).
    #[arg(long)]
    pub resume: bool,
    /// Also run the permeameter at the [study] resolutions and extrapolate.
    #[arg(long)]
    pub resolution_study: bool,
    /// Worker threads; 0 uses every core. Results do not depend on it.
    #[arg(long, default_value_t = 0)]
    pub threads: usize,
    /// No progress display.
    #[arg(long)]
    pub quiet: bool,
}

/// Folders and files a run writes, removed before a fresh run into a folder
/// that holds an earlier one (so no result of another input survives).
const RUN_OUTPUTS: [&str; 7] = [
    "pack",
    "loose",
    "dense",
    "resolution",
    "report.md",
    "report.json",
    "run.json",
];

/// The record of this folder's run.
fn record_path(out: &Path) -> PathBuf {
    out.join("run.json")
}

fn write_record(out: &Path, r: &RunRecord) -> Result<()> {
    write_atomic(
        &record_path(out),
        (serde_json::to_string_pretty(r)? + "\n").as_bytes(),
    )?;
    Ok(())
}

pub fn run(args: RunArgs) -> Result<()> {
    let (text, file) = crate::config::text_or_default(
        args.config.as_deref(),
        DEFAULT_RUN_TOML,
        "run_default.toml",
    )?;
    let value: Value = crate::config::parse(&text, &file)?;
    let mut cfg = RunConfig::from_value(value).map_err(in_file(&file))?;
    if args.resolution_study {
        cfg.study.resolution_study = true;
    }
    cfg.pack.resolve().map_err(in_file(&file))?;
    let out = &args.out;
    let mut record = if args.resume {
        let path = record_path(out);
        if !path.exists() {
            return Err(anyhow!(
                "--resume: {} holds no run to resume (no run.json); run without --resume",
                out.display()
            ));
        }
        let mut r: RunRecord = serde_json::from_value(crate::config::read_json(&path)?)
            .with_context(|| format!("{}: not a porelab run record", path.display()))?;
        r.check_same_config(&cfg)
            .map_err(|e| anyhow!("--resume {}: {e}", out.display()))?;
        r
    } else {
        if record_path(out).exists() {
            for name in RUN_OUTPUTS {
                let p = out.join(name);
                if p.is_dir() {
                    std::fs::remove_dir_all(&p)
                        .with_context(|| format!("removing the earlier run's {}", p.display()))?;
                } else if p.exists() {
                    std::fs::remove_file(&p)
                        .with_context(|| format!("removing the earlier run's {}", p.display()))?;
                }
            }
        }
        RunRecord {
            porelab_version: env!("CARGO_PKG_VERSION").into(),
            config: cfg.to_value(),
            stages_completed: Vec::new(),
            command_lines: Vec::new(),
        }
    };
    crate::prepare_out_dir(out)?;
    record.command_lines.push(std::env::args().collect());
    write_record(out, &record)?;
    let pool = crate::thread_pool(args.threads)?;
    pool.install(|| stages(&cfg, &file, out, args.quiet, args.resume, &mut record))
}

/// The permeameter of `state` at `cells` cells per smallest diameter.
fn flow_config(cfg: &RunConfig, out: &Path, state: &str, cells: f64) -> FlowConfig {
    cfg.flow_config(out.join("pack").join(format!("packing_{state}.csv")), cells)
}

fn folder_of(cells: f64) -> String {
    format!("cells_{}", format!("{cells}").replace('.', "p"))
}

fn stages(
    cfg: &RunConfig,
    file: &str,
    out: &Path,
    quiet: bool,
    resume: bool,
    record: &mut RunRecord,
) -> Result<()> {
    let start = Instant::now();
    let todo = cfg.stages();
    let spec = TraceSpec {
        params: cfg.streamlines,
        middle_band: 0.1,
    };
    for (k, &stage) in todo.iter().enumerate() {
        if record.done(stage) {
            let kept = format!("[{}/{}] {stage}: finished earlier, kept", k + 1, todo.len());
            crate::progress::line(quiet, "run", &kept);
            continue;
        }
        crate::progress::line(quiet, "run", &format!("[{}/{}] {stage}", k + 1, todo.len()));
        let t = Instant::now();
        match stage {
            "pack" => {
                {
                    // A pack cut short continues from its checkpoint.
                    let pack_out = out.join("pack");
                    let ck = crate::pack::Checkpoints {
                        resume: resume && pack_out.join(crate::pack::CHECKPOINT).is_file(),
                        ..Default::default()
                    };
                    crate::pack::execute(&cfg.pack, file, &pack_out, quiet, false, &ck)?
                };
            }
            "flow_loose" | "flow_dense" => {
                let state = &stage[5..];
                let fc = flow_config(cfg, out, state, cfg.permeameter.cells_per_diameter);
                let o = crate::flow::execute(&fc, &out.join(state), quiet, Some(&spec))
                    .with_context(|| format!("stage {stage}"))?;
                if !o.converged {
                    return Err(crate::NotConverged(format!(
                        "stage {stage}: the flow solver did not converge in {} iterations (residual {:.2e}); \
                         the finished stages are kept: raise [permeameter] tolerance or refine, then --resume",
                        o.iterations, o.residual
                    ))
                    .into());
                }
            }
            _ => {
                let state = &stage[6..];
                for c in cfg.study_resolutions() {
                    let fc = flow_config(cfg, out, state, c);
                    let dir = out.join("resolution").join(state).join(folder_of(c));
                    let o = crate::flow::execute(&fc, &dir, quiet, None)
                        .with_context(|| format!("stage {stage}"))?;
                    if !o.converged {
                        return Err(crate::NotConverged(format!(
                            "stage {stage}: the flow solver did not converge at {c} cells per diameter"
                        ))
                        .into());
                    }
                }
            }
        }
        record.stages_completed.push(stage.to_string());
        write_record(out, record)?;
        let done = format!("  {stage} done in {:.1} s", t.elapsed().as_secs_f64());
        crate::progress::line(quiet, "run", &done);
    }
    let report = build_report(cfg, out)?;
    write_report(cfg, file, out, &report, record)?;
    if !quiet {
        eprintln!(
            "porelab run: {} stages, {:.1} s; report in {}",
            todo.len(),
            start.elapsed().as_secs_f64(),
            out.join("report.md").display()
        );
    }
    print_summary(&report);
    Ok(())
}

fn build_report(cfg: &RunConfig, out: &Path) -> Result<Report> {
    let pack = crate::config::read_json(&out.join("pack").join("summary.json"))?;
    let fluid = cfg.permeameter.fluid();
    let mut states = Vec::new();
    for state in ["loose", "dense"] {
        let flow = crate::config::read_json(&out.join(state).join("summary.json"))?;
        let spheres = read_packing(&out.join("pack").join(format!("packing_{state}.csv")))?;
        let diameters: Vec<f64> = spheres.iter().map(|s| 2.0 * s.radius).collect();
        let resolution = cfg.resolution::<anyhow::Error>(
            flow["permeability_m2"].as_f64().unwrap_or(f64::NAN),
            &mut |c| {
                let s = crate::config::read_json(
                    &out.join("resolution")
                        .join(state)
                        .join(folder_of(c))
                        .join("summary.json"),
                )?;
                Ok(s["permeability_m2"].as_f64().unwrap_or(f64::NAN))
            },
        )?;
        let name: &'static str = if state == "loose" { "loose" } else { "dense" };
        states.push(
            StateResult::gather(name, &pack, &flow, &diameters, &fluid, resolution)
                .map_err(|e| anyhow!("{}: {e}", out.join(state).display()))?,
        );
    }
    let dense = states.pop().unwrap();
    let loose = states.pop().unwrap();
    Ok(Report::build(loose, dense))
}

/// Compact number: whole numbers as such, else 4 significant digits,
/// scientific outside 0.01 … 10⁴.
fn fmt(x: f64) -> String {
    if !x.is_finite() {
        return "—".into();
    }
    if x.fract() == 0.0 && x.abs() < 1e9 {
        return format!("{x:.0}");
    }
    let a = x.abs();
    if a != 0.0 && !(1e-2..1e4).contains(&a) {
        return format!("{x:.3e}");
    }
    let digits = if a == 0.0 {
        0
    } else {
        (3 - a.log10().floor() as i32).clamp(0, 6) as usize
    };
    format!("{x:.digits$}")
}

fn write_report(
    cfg: &RunConfig,
    file: &str,
    out: &Path,
    report: &Report,
    record: &RunRecord,
) -> Result<()> {
    let json = serde_json::json!({
        "porelab_version": env!("CARGO_PKG_VERSION"),
        "command_line": std::env::args().collect::<Vec<_>>(),
        "command_lines": record.command_lines,
        "config_file": file,
        "config": cfg,
        "report": report,
    });
    write_atomic(
        &out.join("report.json"),
        (serde_json::to_string_pretty(&json)? + "\n").as_bytes(),
    )?;
    let [l, d] = &report.states;
    let mut md = String::new();
    writeln!(
        md,
        "# porelab run — the SIMSOLS experiment\n\nporelab {}; experiment `{file}`. Loose sample after \
         deposition (e_max), dense after vibration (e_min); the permeameter at Δp = {} Pa with \
         water at ρ = {} kg/m³, μ = {} Pa s; {} seeds per state on a uniform inlet grid.\n",
        env!("CARGO_PKG_VERSION"),
        fmt(cfg.permeameter.pressure_drop_pa),
        cfg.permeameter.fluid_density_kg_m3,
        cfg.permeameter.fluid_viscosity_pa_s,
        cfg.streamlines.seeds
    )
    .unwrap();
    writeln!(
        md,
        "Grid: {} cells per smallest bead diameter ({} mm cells). The flow solves are steady \
         Stokes; Reynolds numbers {} (loose) and {} (dense).\n",
        fmt(l.cells_per_smallest_diameter),
        fmt(l.voxel_size_m * 1e3),
        fmt(l.reynolds_number),
        fmt(d.reynolds_number)
    )
    .unwrap();
    md.push_str("## Table 1\n\n| quantity | unit | porelab loose | porelab dense | SIMSOLS loose | SIMSOLS dense |\n|---|---|---|---|---|---|\n");
    let mut foot = Vec::new();
    for r in &report.table_1 {
        let (pl, pd) = match (r.simsols, r.simsols_recomputed) {
            (Some(p), Some(q)) => {
                foot.push(format!(
                    "{}: the paper prints {} / {}; from its own inputs {} / {}.",
                    r.quantity,
                    fmt(p[0]),
                    fmt(p[1]),
                    fmt(q[0]),
                    fmt(q[1])
                ));
                (
                    format!("{} ({}\\*)", fmt(p[0]), fmt(q[0])),
                    format!("{} ({}\\*)", fmt(p[1]), fmt(q[1])),
                )
            }
            (Some(p), None) => (fmt(p[0]), fmt(p[1])),
            _ => ("—".into(), "—".into()),
        };
        writeln!(
            md,
            "| {} | {} | {} | {} | {pl} | {pd} |",
            r.quantity,
            r.unit,
            fmt(r.porelab[0]),
            fmt(r.porelab[1])
        )
        .unwrap();
    }
    md.push_str("\n\\* recomputed from the paper's own numbers: ");
    md.push_str(&report.paper_inconsistencies.join(" "));
    md.push_str(
        "\n\nThe projection planes contain the flow axis (z here, Y in SIMSOLS): xz stands for \
         their XY, yz for their ZY. K_s is the paper's convention (mean pore velocity); the \
         Darcy K uses the superficial velocity, K = n K_s.\n\n",
    );
    md.push_str("## Definitions\n\n");
    for r in &report.table_1 {
        writeln!(md, "- **{}**: {}", r.quantity, r.note).unwrap();
    }
    md.push_str("\n## Formulas engineers use\n\n| state | d10 (mm) | d32 (mm) | Cu | e | porelab K (m/s) | model | K (m/s) | model / porelab | in its validity range |\n|---|---|---|---|---|---|---|---|---|---|\n");
    for s in &report.states {
        for m in &s.models {
            writeln!(
                md,
                "| {} | {} | {} | {} | {} | {} | {} | {} | {} | {} |",
                s.state,
                fmt(s.d10_m * 1e3),
                fmt(s.d32_m * 1e3),
                fmt(s.uniformity_coefficient),
                fmt(s.void_ratio),
                fmt(s.hydraulic_conductivity_m_s),
                m.model,
                fmt(m.hydraulic_conductivity_m_s),
                fmt(m.hydraulic_conductivity_m_s / s.hydraulic_conductivity_m_s),
                if m.within_validity { "yes" } else { "no" }
            )
            .unwrap();
        }
    }
    md.push_str("\nKozeny–Carman: k = d32² n³ / (180 (1 − n)²) (Carman 1937); Hazen: K (cm/s) = d10(mm)² (Hazen 1911); Chapuis (2004): K (cm/s) = 2.4622 [d10(mm)² e³ / (1 + e)]^0.7825. All with the Darcy convention, the sample's sampled d10 and d32 and its void ratio.\n\n");
    md.push_str("## Resolution\n\n");
    let mut any = false;
    for s in &report.states {
        if let Some(r) = &s.resolution {
            any = true;
            let cells = r.cells_per_diameter.map(fmt).join(", ");
            let ks = r.permeability_m2.map(fmt).join(", ");
            match (r.observed_order, r.extrapolated_permeability_m2, r.relative_error) {
                (Some(p), None, _) => writeln!(
                    md,
                    "- {}: k = {ks} m² at {cells} cells per smallest diameter; observed order {:.2}, \
                     outside 1–3 for a second-order scheme: not yet in the asymptotic range, no \
                     extrapolation (refine the [study] resolutions).",
                    s.state, p
                )
                .unwrap(),
                (Some(p), Some(k), Some(_)) => writeln!(
                    md,
                    "- {}: k = {ks} m² at {cells} cells per smallest diameter; observed order {:.2}; \
                     Richardson k∞ = {} m² (K∞ = {} m/s Darcy); the run's grid ({} cells, k = {} m²) \
                     is {:+.1} % from it (GCI of the finest {:.1} %).",
                    s.state,
                    p,
                    fmt(k),
                    fmt(k * s.hydraulic_conductivity_m_s / s.permeability_m2),
                    fmt(s.cells_per_smallest_diameter),
                    fmt(s.permeability_m2),
                    100.0 * (s.permeability_m2 / k - 1.0),
                    100.0 * r.gci_finest.unwrap_or(f64::NAN)
                )
                .unwrap(),
                _ => writeln!(
                    md,
                    "- {}: k = {ks} m² at {cells} cells per smallest diameter: the differences do not \
                     shrink as the grid is refined, so not in the asymptotic range; no extrapolation.",
                    s.state
                )
                .unwrap(),
            }
        }
    }
    if !any {
        md.push_str("Not run (`--resolution-study` or `[study] resolution_study = true` runs the permeameter at three resolutions and extrapolates). On the quick sample, 8 cells per smallest diameter were measured +14 % above the extrapolated k (docs/flow.md).\n");
    }
    md.push_str("\n## Streamlines\n\n");
    for s in &report.states {
        writeln!(
            md,
            "- {}: {} of {} reached the outlet; mean τ {} (flux-weighted {}, volume-averaged {}).",
            s.state,
            s.streamlines_at_outlet,
            s.streamlines,
            fmt(s.tortuosity),
            fmt(s.tortuosity_flux_weighted),
            fmt(s.hydraulic_tortuosity)
        )
        .unwrap();
    }
    md.push_str("\n## Plots\n\n");
    for (title, path) in [
        ("Sample height during vibration", "pack/vibration.png"),
        ("Void ratio per slice", "pack/void_ratio_profile.png"),
        (
            "Tortuosity distribution, loose",
            "loose/tortuosity_histogram.png",
        ),
        (
            "Tortuosity distribution, dense",
            "dense/tortuosity_histogram.png",
        ),
        ("Streamlines, loose, xz", "loose/streamlines_xz.png"),
        ("Streamlines, loose, yz", "loose/streamlines_yz.png"),
        ("Streamlines, dense, xz", "dense/streamlines_xz.png"),
        ("Streamlines, dense, yz", "dense/streamlines_yz.png"),
    ] {
        writeln!(md, "### {title}\n\n![{title}]({path})\n").unwrap();
    }
    write_atomic(&out.join("report.md"), md.as_bytes())?;
    Ok(())
}

fn print_summary(r: &Report) {
    let [l, d] = &r.states;
    println!(
        "e_max {:.4}, e_min {:.4}; K (Darcy) {:.3e} / {:.3e} m/s, K_s (SIMSOLS) {:.3e} / {:.3e} m/s; \
         tortuosity 3D {:.4} / {:.4}",
        l.void_ratio,
        d.void_ratio,
        l.hydraulic_conductivity_m_s,
        d.hydraulic_conductivity_m_s,
        l.hydraulic_conductivity_seepage_convention_m_s,
        d.hydraulic_conductivity_seepage_convention_m_s,
        l.tortuosity,
        d.tortuosity
    );
}
