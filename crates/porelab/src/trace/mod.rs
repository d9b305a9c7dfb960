//! Streamlines and their tortuosity (SIMSOLS §3, Figs. 10–12, Table 1).
//!
//! Seeds are laid on the inlet plane of the sample, either on a uniform grid
//! (as in the paper) or with a density proportional to the local inlet flux;
//! seeds in the solid are skipped and counted. Each seed is traced through the
//! staggered velocity field ([`sampler`]) by an adaptive Runge–Kutta
//! integrator ([`streamline`]) until it reaches the outlet plane, or is
//! stopped and classified ([`Fate`]); none is dropped silently. For every
//! streamline that reaches the outlet:
//!
//! * τ = ℓ / L, the path length ℓ over the sample length L;
//! * τ_b = ℓ_b / L for the projections onto the two planes that contain the
//!   flow axis (SIMSOLS' XY and ZY planes for their vertical Y axis);
//! * the travel time.
//!
//! The statistics ([`TraceReport`]) give mean, standard deviation, range and
//! a 30-bin histogram of each tortuosity, and the flux-weighted mean, in which
//! a streamline counts with the inlet flux it carries: with uniform seeding the
//! axial velocity at its seed, with flux-weighted seeding equally. The
//! flux-weighted mean is the one to compare with the volume-averaged hydraulic
//! tortuosity Σ|u| / Σ u_axis of the flow solve (Duda, Koza & Matyka 2011).
//!
//! Streamlines are independent: they are traced in parallel, in fixed chunks,
//! and collected in seed order, so the result is the same for any number of
//! threads.

pub mod sampler;
pub mod streamline;

pub use sampler::FieldView;
pub use streamline::{trace, Fate, Passage, Seeding, Streamline, TraceParams};

use crate::error::{Error, Result};
use glam::DVec3;
use rayon::prelude::*;
use serde::Serialize;

/// Bins of the tortuosity histograms (SIMSOLS Fig. 12).
pub const HISTOGRAM_BINS: usize = 30;

/// Candidate points per seed of flux-weighted seeding.
const FLUX_CANDIDATES_PER_SEED: usize = 16;

/// Streamlines per parallel chunk (between progress reports).
const CHUNK: usize = 512;

/// Sample-cell lengths traced per second on the reference machine (two
/// threads): `bench trace` 200³, 4493 streamlines/s over 200 cells, and the
/// default run's dense sample, 10 900 streamlines/s over 82 cells, both
/// about 9e5.
const CELLS_PER_SECOND_2_THREADS: f64 = 9e5;

/// Accepted steps per cell of sample length, for the memory of stored paths:
/// 2.5 in the default run's dense sample (21 281 streamlines), with margin.
const STEPS_PER_SAMPLE_CELL: f64 = 3.0;

/// Bytes per stored step: the point and speed in memory (32) and their
/// share of the streamlines.vtp being written (24).
const BYTES_PER_STORED_STEP: f64 = 56.0;

/// Memory and wall time of a trace, before it runs.
#[derive(Clone, Copy, Debug, Serialize)]
pub struct TraceEstimate {
    /// Streamlines (at most the seeds).
    pub streamlines: usize,
    /// Sample length in cells.
    pub sample_cells: f64,
    /// Memory of the stored paths (bytes).
    pub bytes: f64,
    /// Wall time (s) on the current thread count.
    pub seconds: f64,
}

impl TraceEstimate {
    /// Refuses the trace when its stored paths and `resident_bytes` more (a
    /// field still to be read) would not fit in memory; `what` names it.
    pub fn fits(&self, resident_bytes: f64, what: &str) -> Result<()> {
        crate::machine::fits_in_memory(
            self.bytes + resident_bytes,
            &format!("{what} with {} streamlines", self.streamlines),
            "trace fewer (--seeds, --streamlines or [streamlines] seeds)",
        )?;
        Ok(())
    }
}

/// The estimate for `seeds` streamlines through a sample `sample_cells`
/// long, storing their paths when `keep_points`.
pub fn estimate(seeds: usize, sample_cells: f64, keep_points: bool) -> TraceEstimate {
    let threads = rayon::current_num_threads().min(2) as f64;
    let work = seeds as f64 * sample_cells;
    TraceEstimate {
        streamlines: seeds,
        sample_cells,
        bytes: if keep_points {
            work * STEPS_PER_SAMPLE_CELL * BYTES_PER_STORED_STEP
        } else {
            0.0
        },
        seconds: work / (CELLS_PER_SECOND_2_THREADS * threads / 2.0),
    }
}

/// The seeds of a trace and what was skipped.
#[derive(Clone, Debug)]
pub struct SeedSet {
    /// Seed points on the inlet plane (m).
    pub points: Vec<DVec3>,
    /// Inlet flux share each seed stands for (before normalisation).
    pub weights: Vec<f64>,
    /// Grid points laid on the inlet plane.
    pub grid_points: usize,
    /// Of those, in the solid (or where the fluid does not enter the sample).
    pub in_solid: usize,
    /// Spacing of the seed grid along the two lateral axes (m).
    pub spacing_m: [f64; 2],
    /// Mean axial velocity at the open grid points (m/s): the speed scale.
    pub mean_inlet_speed_m_s: f64,
}

/// Lays the seeds on the inlet plane of `passage`: a grid over the bounding
/// rectangle of the open cells of the first sample plane.
pub fn seeds(field: &FieldView, passage: &Passage, params: &TraceParams) -> Result<SeedSet> {
    params.validate()?;
    let (a, lat) = (passage.axis, passage.lateral());
    let h = field.h;
    let n = field.dims;
    // Bounding rectangle of the open cells of the first sample plane.
    let k0 = ((passage.inlet_m - field.origin[a]) / h).round() as i64;
    let k0 = k0.rem_euclid(n[a] as i64) as usize;
    let mut lo = [usize::MAX; 2];
    let mut hi = [0usize; 2];
    for j in 0..n[lat[1]] {
        for i in 0..n[lat[0]] {
            let mut c = [0usize; 3];
            c[a] = k0;
            c[lat[0]] = i;
            c[lat[1]] = j;
            if field.solid[crate::numerics::linear_index(n, c)] < 0.5 {
                lo = [lo[0].min(i), lo[1].min(j)];
                hi = [hi[0].max(i + 1), hi[1].max(j + 1)];
            }
        }
    }
    if lo[0] == usize::MAX {
        return Err(Error::Procedure(
            "the inlet plane of the sample has no open cell: nothing to trace".into(),
        ));
    }
    let origin = [field.origin[lat[0]], field.origin[lat[1]]];
    let x0 = [origin[0] + lo[0] as f64 * h, origin[1] + lo[1] as f64 * h];
    let w = [(hi[0] - lo[0]) as f64 * h, (hi[1] - lo[1]) as f64 * h];
    let grid = |count: usize| {
        let nb = ((count as f64 * w[0] / w[1]).sqrt().round() as usize).max(1);
        let nc = ((count as f64 / nb as f64).round() as usize).max(1);
        let s = [w[0] / nb as f64, w[1] / nc as f64];
        let pts: Vec<DVec3> = (0..nb * nc)
            .map(|m| {
                let (i, j) = (m % nb, m / nb);
                let mut p = DVec3::ZERO;
                p[a] = passage.inlet_m;
                p[lat[0]] = x0[0] + (i as f64 + 0.5) * s[0];
                p[lat[1]] = x0[1] + (j as f64 + 0.5) * s[1];
                p
            })
            .collect();
        (pts, s)
    };
    // Open: the fluid half a cell inside the sample, entering it.
    let inflow = |p: &DVec3| -> f64 {
        let mut inside = *p;
        inside[a] += 0.5 * h;
        if field.solid_fraction(inside) >= 0.5 {
            return 0.0;
        }
        field.velocity(*p)[a].max(0.0)
    };
    let candidates = match params.seeding {
        Seeding::Uniform => params.seeds,
        Seeding::FluxWeighted => FLUX_CANDIDATES_PER_SEED * params.seeds,
    };
    let (pts, spacing) = grid(candidates);
    let flux: Vec<f64> = pts.par_iter().map(inflow).collect();
    let open = flux.iter().filter(|&&q| q > 0.0).count();
    if open == 0 {
        return Err(Error::Procedure(
            "no seed on the inlet plane lies in fluid entering the sample: nothing to trace".into(),
        ));
    }
    let mean_inlet_speed_m_s = flux.iter().sum::<f64>() / open as f64;
    let (points, weights) = match params.seeding {
        Seeding::Uniform => pts
            .iter()
            .zip(&flux)
            .filter(|(_, &q)| q > 0.0)
            .map(|(p, &q)| (*p, q))
            .unzip(),
        Seeding::FluxWeighted => {
            // Systematic sampling of the cumulative inlet flux: seed k where the
            // running sum passes (k + ½) / N of the total.
            let total: f64 = flux.iter().sum();
            let n_seeds = params.seeds;
            let mut out = (Vec::with_capacity(n_seeds), Vec::with_capacity(n_seeds));
            let mut run = 0.0;
            let mut k = 0usize;
            for (p, &q) in pts.iter().zip(&flux) {
                run += q;
                while k < n_seeds && (k as f64 + 0.5) / n_seeds as f64 * total <= run {
                    out.0.push(*p);
                    out.1.push(1.0);
                    k += 1;
                }
            }
            out
        }
    };
    Ok(SeedSet {
        points,
        weights,
        grid_points: pts.len(),
        in_solid: pts.len() - open,
        spacing_m: spacing,
        mean_inlet_speed_m_s,
    })
}

/// A histogram over equal bins from `lo` to `hi`.
#[derive(Clone, Debug, Serialize)]
pub struct Histogram {
    /// Lower edge of the first bin.
    pub lo: f64,
    /// Upper edge of the last bin.
    pub hi: f64,
    /// Count per bin.
    pub counts: Vec<usize>,
}

impl Histogram {
    fn of(values: &[f64], lo: f64, hi: f64, bins: usize) -> Self {
        let mut counts = vec![0; bins];
        for &v in values {
            let b = (((v - lo) / (hi - lo)) * bins as f64).floor();
            counts[(b.max(0.0) as usize).min(bins - 1)] += 1;
        }
        Histogram { lo, hi, counts }
    }

    /// Centre of bin `b`.
    pub fn centre(&self, b: usize) -> f64 {
        self.lo + (b as f64 + 0.5) * (self.hi - self.lo) / self.counts.len() as f64
    }
}

/// Statistics of one tortuosity over the streamlines that reached the outlet.
#[derive(Clone, Debug, Serialize)]
pub struct Distribution {
    /// Arithmetic mean.
    pub mean: f64,
    /// Standard deviation (population).
    pub std_dev: f64,
    /// Smallest value.
    pub min: f64,
    /// Largest value.
    pub max: f64,
    /// Mean weighted by the inlet flux of each streamline.
    pub flux_weighted_mean: f64,
    /// Histogram (common range for the 3D and projected tortuosities).
    pub histogram: Histogram,
}

impl Distribution {
    fn of(values: &[f64], weights: &[f64], lo: f64, hi: f64) -> Self {
        let n = values.len() as f64;
        let mean = values.iter().sum::<f64>() / n;
        let var = values.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / n;
        let wsum: f64 = weights.iter().sum();
        Distribution {
            mean,
            std_dev: var.sqrt(),
            min: values.iter().cloned().fold(f64::INFINITY, f64::min),
            max: values.iter().cloned().fold(f64::NEG_INFINITY, f64::max),
            flux_weighted_mean: values.iter().zip(weights).map(|(v, w)| v * w).sum::<f64>() / wsum,
            histogram: Histogram::of(values, lo, hi, HISTOGRAM_BINS),
        }
    }
}

/// Streamline counts by how they ended.
#[derive(Clone, Debug, Default, Serialize)]
pub struct FateCounts {
    /// Reached the outlet.
    pub outlet: usize,
    /// Stalled in the pore space.
    pub stalled: usize,
    /// Ran into a wall.
    pub wall: usize,
    /// Longer than the limit.
    pub too_long: usize,
    /// Went back against the flow.
    pub recirculating: usize,
    /// Used up their steps.
    pub too_many_steps: usize,
}

impl FateCounts {
    fn add(&mut self, f: Fate) {
        match f {
            Fate::Outlet => self.outlet += 1,
            Fate::Stalled => self.stalled += 1,
            Fate::Wall => self.wall += 1,
            Fate::TooLong => self.too_long += 1,
            Fate::Recirculating => self.recirculating += 1,
            Fate::TooManySteps => self.too_many_steps += 1,
        }
    }
}

/// What a trace measured.
#[derive(Clone, Debug, Serialize)]
pub struct TraceReport {
    /// The tracer's parameters.
    pub params: TraceParams,
    /// Flow axis ("x", "y" or "z").
    pub axis: &'static str,
    /// The planes of the two projections, e.g. ["xz", "yz"] for flow along z.
    pub projection_planes: [String; 2],
    /// Sample length L (m).
    pub sample_length_m: f64,
    /// Grid points laid on the inlet plane.
    pub seed_grid_points: usize,
    /// Grid points in the solid, skipped.
    pub seeds_in_solid: usize,
    /// Spacing of the seed grid (m).
    pub seed_spacing_m: [f64; 2],
    /// Streamlines traced.
    pub streamlines: usize,
    /// How they ended.
    pub fates: FateCounts,
    /// Share of the seeded inlet flux carried by the streamlines that did not
    /// reach the outlet.
    pub unfinished_flux_share: f64,
    /// τ = ℓ / L over the streamlines that reached the outlet (None if none did).
    pub tortuosity: Option<Distribution>,
    /// τ of the two projections.
    pub projected_tortuosity: Option<[Distribution; 2]>,
    /// Mean path length (m).
    pub mean_length_m: f64,
    /// Mean projected path lengths (m).
    pub mean_projected_length_m: [f64; 2],
    /// By how much the mean 3D tortuosity exceeds the mean projected one, in
    /// percent: 100 (τ̄ / τ̄_b − 1) (SIMSOLS Table 1, "ratio of average
    /// tortuosity to 2D projection").
    pub excess_3d_over_projected_percent: [f64; 2],
    /// Mean travel time from inlet to outlet (s).
    pub mean_travel_time_s: f64,
    /// Mean inlet speed of the open seed points (m/s), the stall speed scale.
    pub mean_inlet_speed_m_s: f64,
    /// Wall time of the tracing (s).
    pub wall_time_s: f64,
}

/// Traces every seed of `seeds` and gathers the statistics. `keep_points`
/// stores the paths; `on_progress(done, total)` is called between chunks,
/// and a stop request ([`crate::interrupt`]) ends the tracing there.
pub fn trace_all(
    field: &FieldView,
    passage: &Passage,
    params: &TraceParams,
    seeds: &SeedSet,
    keep_points: bool,
    on_progress: &mut dyn FnMut(usize, usize),
) -> Result<(Vec<Streamline>, TraceReport)> {
    let start = std::time::Instant::now();
    let passage = Passage {
        reference_speed_m_s: seeds.mean_inlet_speed_m_s,
        ..*passage
    };
    let total = seeds.points.len();
    let mut lines: Vec<Streamline> = Vec::with_capacity(total);
    for c in 0..total.div_ceil(CHUNK) {
        let range = c * CHUNK..((c + 1) * CHUNK).min(total);
        let chunk: Vec<Streamline> = range
            .into_par_iter()
            .map(|k| {
                trace(
                    field,
                    &passage,
                    params,
                    seeds.points[k],
                    seeds.weights[k],
                    keep_points,
                )
            })
            .collect();
        lines.extend(chunk);
        on_progress(lines.len(), total);
        crate::interrupt::check()?;
    }
    let all: f64 = lines.iter().map(|l| l.weight).sum();
    // Flux shares over the streamlines that reached the outlet.
    let wsum: f64 = lines
        .iter()
        .filter(|l| l.fate == Fate::Outlet)
        .map(|l| l.weight)
        .sum();
    for l in &mut lines {
        l.weight = if l.fate == Fate::Outlet && wsum > 0.0 {
            l.weight / wsum
        } else {
            0.0
        };
    }
    let mut report = report(
        &passage,
        params,
        seeds,
        &lines,
        start.elapsed().as_secs_f64(),
    );
    report.unfinished_flux_share = if all > 0.0 { 1.0 - wsum / all } else { 0.0 };
    Ok((lines, report))
}

fn report(
    passage: &Passage,
    params: &TraceParams,
    seeds: &SeedSet,
    lines: &[Streamline],
    wall_time_s: f64,
) -> TraceReport {
    let names = ["x", "y", "z"];
    let lat = passage.lateral();
    let plane = |b: usize| {
        let (p, q) = if b < passage.axis {
            (b, passage.axis)
        } else {
            (passage.axis, b)
        };
        format!("{}{}", names[p], names[q])
    };
    let mut fates = FateCounts::default();
    for l in lines {
        fates.add(l.fate);
    }
    let done: Vec<&Streamline> = lines.iter().filter(|l| l.fate == Fate::Outlet).collect();
    let len = passage.length_m;
    let tau: Vec<f64> = done.iter().map(|l| l.length_m / len).collect();
    let tau_p: [Vec<f64>; 2] =
        std::array::from_fn(|b| done.iter().map(|l| l.projected_length_m[b] / len).collect());
    let w: Vec<f64> = done.iter().map(|l| l.weight).collect();
    let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len() as f64;
    let (tortuosity, projected) = if done.is_empty() {
        (None, None)
    } else {
        let all = tau.iter().chain(&tau_p[0]).chain(&tau_p[1]);
        let lo = all.clone().cloned().fold(f64::INFINITY, f64::min);
        let hi = all.cloned().fold(f64::NEG_INFINITY, f64::max);
        let (lo, hi) = if hi > lo {
            (lo, hi)
        } else {
            (lo - 1e-6, hi + 1e-6)
        };
        (
            Some(Distribution::of(&tau, &w, lo, hi)),
            Some([
                Distribution::of(&tau_p[0], &w, lo, hi),
                Distribution::of(&tau_p[1], &w, lo, hi),
            ]),
        )
    };
    let nan_if_empty = |x: f64| if done.is_empty() { f64::NAN } else { x };
    let mean_tau = nan_if_empty(mean(&tau));
    TraceReport {
        params: *params,
        axis: names[passage.axis],
        projection_planes: [plane(lat[0]), plane(lat[1])],
        sample_length_m: len,
        seed_grid_points: seeds.grid_points,
        seeds_in_solid: seeds.in_solid,
        seed_spacing_m: seeds.spacing_m,
        streamlines: lines.len(),
        fates,
        unfinished_flux_share: 0.0,
        tortuosity,
        projected_tortuosity: projected,
        mean_length_m: mean_tau * len,
        mean_projected_length_m: std::array::from_fn(|b| nan_if_empty(mean(&tau_p[b])) * len),
        excess_3d_over_projected_percent: std::array::from_fn(|b| {
            100.0 * (mean_tau / nan_if_empty(mean(&tau_p[b])) - 1.0)
        }),
        mean_travel_time_s: nan_if_empty(
            done.iter().map(|l| l.travel_time_s).sum::<f64>() / done.len() as f64,
        ),
        mean_inlet_speed_m_s: seeds.mean_inlet_speed_m_s,
        wall_time_s,
    }
}

/// The field view and the passage of a solved flow setup: seeds on the inlet
/// face of the sample, the outlet on its far face.
pub fn passage_of<'a>(
    setup: &'a crate::flow::permeameter::FlowSetup,
    field: &'a crate::flow::solution::FlowField,
) -> Result<(FieldView<'a>, Passage)> {
    let g = &setup.grid;
    let view = FieldView::new(
        g.dims,
        g.voxel_size,
        g.origin,
        [&field.u[0], &field.u[1], &field.u[2]],
        &g.solid,
    )?
    .with_sealed(setup.geo.sealed);
    let a = setup.axis;
    Ok((
        view,
        Passage {
            axis: a,
            inlet_m: g.origin[a] + setup.sample_planes[0] as f64 * g.voxel_size,
            length_m: setup.sample_length_m(),
            reference_speed_m_s: 0.0,
        },
    ))
}
