//! `porelab trace FLOW_DIR` and `porelab flow --streamlines N`: streamlines
//! through a solved flow field, their tortuosity, and its distribution.

use crate::plot::{self, Chart, Series, Style};
use crate::progress::Progress;
use anyhow::{anyhow, Context, Result};
use porelab::io::flow_field;
use porelab::io::vtk::Polylines;
use porelab::io::write_atomic;
use porelab::trace::{
    self, Fate, FieldView, Passage, Seeding, Streamline, TraceParams, TraceReport,
};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// Seeding of the inlet plane.
#[derive(Clone, Copy, Debug, clap::ValueEnum)]
pub enum SeedingArg {
    /// A uniform grid of seeds (SIMSOLS).
    Uniform,
    /// Seed density proportional to the local inlet flux.
    FluxWeighted,
}

/// Tracer options shared by `trace` and `flow --streamlines`.
#[derive(clap::Args, Clone, Debug)]
pub struct TraceOptions {
    /// How the seeds are laid on the inlet plane.
    #[arg(long, value_enum, default_value = "uniform")]
    pub seeding: SeedingArg,
    /// Local error per Runge–Kutta step, in cells.
    #[arg(long, default_value_t = 1e-3)]
    pub trace_tolerance_cells: f64,
    /// Fraction of the seed region's width, about its middle, whose streamlines
    /// the projection pictures show (SIMSOLS Figs. 10–11).
    #[arg(long, default_value_t = 0.1)]
    pub middle_band: f64,
}

/// What to trace and how to picture it.
#[derive(Clone, Copy, Debug)]
pub struct TraceSpec {
    /// The tracer's parameters.
    pub params: TraceParams,
    /// Width of the middle band of the projection pictures (fraction).
    pub middle_band: f64,
}

/// Checks a middle-band fraction.
pub fn check_band(band: f64) -> Result<()> {
    if band > 0.0 && band <= 1.0 {
        Ok(())
    } else {
        Err(anyhow!("--middle-band {band}: must lie in (0, 1]"))
    }
}

impl TraceOptions {
    /// The tracer's parameters for `seeds` seeds and the pictures, checked.
    pub fn spec(&self, seeds: usize) -> Result<TraceSpec> {
        Ok(TraceSpec {
            params: self.params(seeds)?,
            middle_band: self.middle_band,
        })
    }

    /// The tracer's parameters for `seeds` seeds, checked.
    pub fn params(&self, seeds: usize) -> Result<TraceParams> {
        let p = TraceParams {
            seeds,
            seeding: match self.seeding {
                SeedingArg::Uniform => Seeding::Uniform,
                SeedingArg::FluxWeighted => Seeding::FluxWeighted,
            },
            tolerance_cells: self.trace_tolerance_cells,
            ..TraceParams::default()
        };
        p.validate().map_err(|e| {
            anyhow!(
                "{}",
                e.to_string()
                    .replace("trace.seeds", "--seeds / --streamlines")
                    .replace("trace.tolerance_cells", "--trace-tolerance-cells")
            )
        })?;
        check_band(self.middle_band)?;
        Ok(p)
    }
}

/// The files `trace` writes.
pub const TRACE_OUTPUTS: [&str; 6] = [
    "trace.json",
    "streamlines.csv",
    "streamlines.vtp",
    "tortuosity_histogram.png",
    "streamlines_xz.png",
    "streamlines_yz.png",
];

/// Arguments of `porelab trace`.
#[derive(clap::Args)]
pub struct TraceArgs {
    /// A finished `porelab flow` output folder (holds flow_field.bin).
    pub flow_dir: PathBuf,
    /// Seeds on the inlet plane.
    #[arg(long, default_value_t = 30_000)]
    pub seeds: usize,
    #[command(flatten)]
    pub options: TraceOptions,
    /// Output folder (default: FLOW_DIR).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Worker threads; 0 uses every core. Results do not depend on it.
    #[arg(long, default_value_t = 0)]
    pub threads: usize,
    /// No progress display.
    #[arg(long)]
    pub quiet: bool,
}

pub fn run(args: TraceArgs) -> Result<()> {
    let spec = args.options.spec(args.seeds)?;
    let path = args.flow_dir.join("flow_field.bin");
    // The field and the paths must fit before the field is read.
    flow_field::trace_estimate(&path, args.seeds).map_err(|e| anyhow!("{e}"))?;
    let field = flow_field::read(&path).map_err(|e| anyhow!("{e}"))?;
    let out = args.out.clone().unwrap_or(args.flow_dir.clone());
    crate::clear_outputs(&out, &TRACE_OUTPUTS, &[("streamlines_", ".png")])?;
    crate::prepare_out_dir(&out)?;
    let pool = crate::thread_pool(args.threads)?;
    pool.install(|| {
        let (view, passage) = field
            .view()
            .map_err(|e| anyhow!("{}: {e}", path.display()))?;
        let rep = trace_and_write(&view, &passage, &spec, &out, args.quiet)?;
        print_line(&rep);
        // The volume average of the same solve, side by side; a field that
        // is not the steady one gives no valid streamlines.
        if let Ok(s) = crate::config::read_json(&args.flow_dir.join("summary.json")) {
            if let Some(t) = s["hydraulic_tortuosity"].as_f64() {
                println!("volume-averaged hydraulic tortuosity of the flow solve {t:.4}");
            }
            if s["converged"] == false {
                return Err(crate::NotConverged(format!(
                    "the flow in {} did not converge: these streamlines run through a field that \
                     is not the steady one (trace.json is written)",
                    args.flow_dir.display()
                ))
                .into());
            }
        }
        Ok(())
    })
}

/// One line of results, for the terminal.
pub fn print_line(r: &TraceReport) {
    match (&r.tortuosity, &r.projected_tortuosity) {
        (Some(t), Some(p)) => println!(
            "streamlines {} of {} at the outlet; tortuosity 3D {:.4} ± {:.4} (flux-weighted {:.4}), \
             {} {:.4}, {} {:.4}; 3D exceeds the projections by {:.2} % / {:.2} %",
            r.fates.outlet,
            r.streamlines,
            t.mean,
            t.std_dev,
            t.flux_weighted_mean,
            r.projection_planes[0],
            p[0].mean,
            r.projection_planes[1],
            p[1].mean,
            r.excess_3d_over_projected_percent[0],
            r.excess_3d_over_projected_percent[1]
        ),
        _ => println!(
            "streamlines: none of {} reached the outlet ({:?})",
            r.streamlines, r.fates
        ),
    }
}

/// Seeds, traces and writes streamlines.vtp, streamlines.csv, trace.json and
/// the pictures under `out`.
pub fn trace_and_write(
    view: &FieldView,
    passage: &Passage,
    spec: &TraceSpec,
    out: &Path,
    quiet: bool,
) -> Result<TraceReport> {
    let params = &spec.params;
    let seeds = trace::seeds(view, passage, params).map_err(|e| anyhow!("{e}"))?;
    let bar = Progress::bar(
        quiet,
        seeds.points.len() as u64,
        "  streamlines [{bar:40}] {pos}/{len} ({elapsed}, eta {eta})",
        "streamlines",
        "",
    );
    let est = trace::estimate(seeds.points.len(), passage.length_m / view.h, true);
    est.fits(0.0, "the trace")?;
    if !quiet {
        eprintln!(
            "  tracing {} streamlines ({} of {} seed grid points in the solid skipped): \
             about {}, {:.2} GB",
            seeds.points.len(),
            seeds.in_solid,
            seeds.grid_points,
            porelab::numerics::human_time(est.seconds),
            est.bytes / 1e9
        );
    }
    let (lines, report) = trace::trace_all(view, passage, params, &seeds, true, &mut |d, _| {
        bar.set_position(d as u64)
    })?;
    bar.finish_and_clear();
    write_outputs(out, passage, &lines, &report, spec.middle_band)?;
    Ok(report)
}

/// The document of trace.json: the report, what its quantities mean, and the
/// provenance.
pub fn trace_document(r: &TraceReport) -> serde_json::Value {
    let mut json = serde_json::json!({
        "trace": r,
        "conventions": {
            "tortuosity": "path length / sample length L, for the streamlines that reached the outlet",
            "projection_planes": "the two planes that contain the flow axis; SIMSOLS calls them XY and ZY for their vertical Y axis",
            "tortuosity_projection_1, _2 (vtp)": "the projections onto projection_planes[0] and [1]",
            "flux_weighted_mean": "weighted by the inlet flux each streamline carries (the axial velocity at its seed with uniform seeding); comparable with the volume-averaged hydraulic tortuosity of the flow solve",
            "fate": Fate::ALL.iter().map(|f| format!("{} = {}", f.code(), f.name())).collect::<Vec<_>>(),
            "histogram": "30 equal bins from lo to hi, common to the 3D and projected tortuosities",
        },
    });
    crate::provenance(&mut json);
    json
}

fn write_outputs(
    out: &Path,
    passage: &Passage,
    lines: &[Streamline],
    r: &TraceReport,
    band: f64,
) -> Result<()> {
    let len = passage.length_m;
    let planes = &r.projection_planes;
    // streamlines.csv
    let mut csv = format!(
        "index,seed_x_m,seed_y_m,seed_z_m,fate,length_m,length_{0}_m,length_{1}_m,tortuosity,\
         tortuosity_{0},tortuosity_{1},travel_time_s,flux_share,steps,end_x_m,end_y_m,end_z_m\n",
        planes[0], planes[1]
    );
    for (k, l) in lines.iter().enumerate() {
        let e = l.points.last().copied().unwrap_or(l.seed);
        writeln!(
            csv,
            "{k},{:e},{:e},{:e},{},{:e},{:e},{:e},{},{},{},{:e},{:e},{},{:e},{:e},{:e}",
            l.seed.x,
            l.seed.y,
            l.seed.z,
            l.fate.name(),
            l.length_m,
            l.projected_length_m[0],
            l.projected_length_m[1],
            l.length_m / len,
            l.projected_length_m[0] / len,
            l.projected_length_m[1] / len,
            l.travel_time_s,
            l.weight,
            l.steps,
            e.x,
            e.y,
            e.z
        )
        .unwrap();
    }
    write_atomic(&out.join("streamlines.csv"), csv.as_bytes())?;
    // streamlines.vtp
    let per_line = |f: &dyn Fn(&Streamline) -> f64| lines.iter().map(f).collect::<Vec<f64>>();
    let vtp = Polylines {
        paths: lines.iter().map(|l| l.points.as_slice()).collect(),
        point_scalars: vec![(
            "speed_m_s",
            lines
                .iter()
                .flat_map(|l| l.speeds.iter().map(|&s| s as f32))
                .collect(),
        )],
        cell_scalars: vec![
            ("tortuosity", per_line(&|l| l.length_m / len)),
            (
                "tortuosity_projection_1",
                per_line(&|l| l.projected_length_m[0] / len),
            ),
            (
                "tortuosity_projection_2",
                per_line(&|l| l.projected_length_m[1] / len),
            ),
            ("travel_time_s", per_line(&|l| l.travel_time_s)),
            ("flux_share", per_line(&|l| l.weight)),
        ],
        cell_ints: vec![("fate", lines.iter().map(|l| l.fate.code()).collect())],
    };
    write_atomic(&out.join("streamlines.vtp"), &vtp.encode())?;
    // trace.json
    let json = trace_document(r);
    write_atomic(
        &out.join("trace.json"),
        (serde_json::to_string_pretty(&json)? + "\n").as_bytes(),
    )?;
    // Pictures.
    if let (Some(t), Some(p)) = (&r.tortuosity, &r.projected_tortuosity) {
        let hist = |d: &trace::Distribution, label: String| Series {
            label,
            points: d
                .histogram
                .counts
                .iter()
                .enumerate()
                .map(|(b, &c)| (d.histogram.centre(b), c as f64 / r.fates.outlet as f64))
                .collect(),
            style: Style::LinePoints,
        };
        plot::draw(
            &out.join("tortuosity_histogram.png"),
            &Chart {
                title: format!(
                    "Streamline tortuosity ({} streamlines, 30 bins)",
                    r.fates.outlet
                ),
                x_label: "tortuosity (path length / sample length)".into(),
                y_label: "fraction of streamlines".into(),
                log_x: false,
                series: vec![
                    hist(t, format!("3D, mean {:.3}", t.mean)),
                    hist(
                        &p[0],
                        format!("{} projection, mean {:.3}", planes[0], p[0].mean),
                    ),
                    hist(
                        &p[1],
                        format!("{} projection, mean {:.3}", planes[1], p[1].mean),
                    ),
                ],
            },
        )?;
        let lat = passage.lateral();
        for b in 0..2 {
            // Projection onto the plane (axis, lat[b]): the streamlines whose
            // seeds lie in the middle band of the other lateral axis.
            let normal = lat[1 - b];
            let (lo, hi) = lines
                .iter()
                .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, c), l| {
                    (a.min(l.seed[normal]), c.max(l.seed[normal]))
                });
            let mid = 0.5 * (lo + hi);
            let half = 0.5 * band * (hi - lo).max(0.0);
            let picked: Vec<&Streamline> = lines
                .iter()
                .filter(|l| l.fate == Fate::Outlet && (l.seed[normal] - mid).abs() <= half + 1e-12)
                .collect();
            let step = picked.len().div_ceil(MAX_DRAWN).max(1);
            let paths: Vec<Vec<(f64, f64)>> = picked
                .iter()
                .step_by(step)
                .map(|l| {
                    l.points
                        .iter()
                        .map(|q| (q[lat[b]] * 1e3, q[passage.axis] * 1e3))
                        .collect()
                })
                .collect();
            let names = ["x", "y", "z"];
            plot::draw_paths(
                &out.join(format!("streamlines_{}.png", planes[b])),
                &format!(
                    "Streamlines projected on {} ({} of {} in the middle {:.0} % of {})",
                    planes[b],
                    paths.len(),
                    picked.len(),
                    100.0 * band,
                    names[normal]
                ),
                &format!("{} (mm)", names[lat[b]]),
                &format!("{} (mm), flow upward", names[passage.axis]),
                &paths,
            )?;
        }
    }
    Ok(())
}

/// Most paths drawn in one projection picture.
const MAX_DRAWN: usize = 600;

/// Writes flow_field.bin for a solved setup.
pub fn write_field(
    out: &Path,
    setup: &porelab::flow::permeameter::FlowSetup,
    field: &porelab::flow::solution::FlowField,
) -> Result<()> {
    let g = &setup.grid;
    let header = flow_field::FieldHeader {
        version: flow_field::VERSION,
        dims: g.dims,
        voxel_size_m: g.voxel_size,
        origin_m: g.origin.to_array(),
        axis: setup.axis,
        sample_planes: setup.sample_planes,
        mode: serde_json::to_value(setup.mode)?
            .as_str()
            .unwrap_or("unknown")
            .to_string(),
        sealed_axes: setup.geo.sealed,
        arrays: vec![],
    };
    let path = out.join("flow_field.bin");
    write_atomic(
        &path,
        &flow_field::encode(&header, &g.solid, [&field.u[0], &field.u[1], &field.u[2]]),
    )
    .with_context(|| format!("writing {}", path.display()))
}
