//! One streamline: dx/dt = u(x) from a seed on the inlet plane to the outlet
//! plane, by the embedded Runge–Kutta pair of Dormand & Prince (1980), RK5(4)
//! with the 5th-order solution propagated ("local extrapolation").
//!
//! **Error control.** After every step the difference of the 5th- and
//! 4th-order positions estimates the local error e; the step is accepted when
//! |e| ≤ ε h (ε = [`TraceParams::tolerance_cells`], h the cell edge), and the
//! next time step is Δt · clamp(0.9 (ε h / |e|)^{1/5}, 0.2, 5). A step is also
//! kept below [`TraceParams::max_step_cells`] cells of travel at the local
//! speed, so that it cannot jump over a pore throat.
//!
//! **Lengths.** Besides the position, the same stages integrate the arc length
//! s' = |u|, and the lengths of the projections onto the two planes that
//! contain the flow axis a, s_b' = (u_a² + u_b²)^{1/2} for each lateral axis b,
//! with the 5th-order weights: a quadrature of the same order as the path,
//! never taken shorter than the step's chord (one weight of the tableau is
//! negative, so the bare quadrature could be, by its error).
//!
//! **Ends.** A streamline ends when it crosses the outlet plane (the crossing
//! step is repeated with a shortened time step until the end point lies on the
//! plane within 1e-9 h), or is stopped and classified (see [`Fate`]): its speed
//! fell below the stall speed (at a wall when the point is inside the solid),
//! it grew longer than the limit, it went back against the flow by more than
//! the allowed distance or through the inlet plane, or it used up its steps.

use super::sampler::FieldView;
use glam::DVec3;
use serde::{Deserialize, Serialize};

/// How the seeds are laid on the inlet plane.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Seeding {
    /// A uniform square grid of points (SIMSOLS §3); every streamline stands
    /// for the same inlet area.
    Uniform,
    /// Seed density proportional to the local inlet flux; every streamline
    /// stands for the same volumetric flow.
    FluxWeighted,
}

/// Parameters of the tracer, with their defaults and why.
#[derive(Clone, Copy, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TraceParams {
    /// Seeds on the inlet plane (SIMSOLS: 30 000).
    pub seeds: usize,
    /// Uniform or flux-weighted seeding.
    pub seeding: Seeding,
    /// Local error per step, in cells (1e-3: far below the discretisation
    /// error of the field itself; halving it changes mean tortuosities by
    /// < 1e-4 on the test fields).
    pub tolerance_cells: f64,
    /// Longest step, in cells of travel (0.5: a step never crosses more than
    /// one lattice plane per axis).
    pub max_step_cells: f64,
    /// A streamline stalls below this fraction of the mean pore speed (1e-4:
    /// it would need 10⁴ times the mean travel time per unit length).
    pub stall_speed_fraction: f64,
    /// A streamline longer than this many sample lengths is stopped (10: ten
    /// times the straight path; tortuosities of soils are 1.1–2).
    pub max_length_factor: f64,
    /// A streamline that goes back against the flow by more than this
    /// fraction of the sample length is stopped as recirculating (0.25).
    pub max_backtrack_fraction: f64,
    /// A streamline slower than this many times the mean travel time
    /// L / (mean inlet speed) is stopped as stalled (100: it carries next to
    /// no flow, and on the way to a stagnation point it would creep forever).
    pub max_time_factor: f64,
    /// Most steps per streamline, per cell of sample length (100: a path at
    /// the longest step takes 2 per cell and tortuosity; 50 times that).
    pub max_steps_per_cell: f64,
}

impl Default for TraceParams {
    fn default() -> Self {
        TraceParams {
            seeds: 30_000,
            seeding: Seeding::Uniform,
            tolerance_cells: 1e-3,
            max_step_cells: 0.5,
            stall_speed_fraction: 1e-4,
            max_length_factor: 10.0,
            max_backtrack_fraction: 0.25,
            max_time_factor: 100.0,
            max_steps_per_cell: 100.0,
        }
    }
}

impl TraceParams {
    /// Checks every value; the names are the config keys.
    pub fn validate(&self) -> crate::Result<()> {
        use crate::error::{require_positive, require_range, Error};
        if self.seeds == 0 || self.seeds > 100_000_000 {
            return Err(Error::invalid(
                "trace.seeds",
                self.seeds,
                "must lie in 1..=100000000",
            ));
        }
        require_range("trace.tolerance_cells", self.tolerance_cells, 1e-9, 0.1)?;
        require_range("trace.max_step_cells", self.max_step_cells, 1e-3, 1.0)?;
        require_range(
            "trace.stall_speed_fraction",
            self.stall_speed_fraction,
            0.0,
            0.5,
        )?;
        require_range("trace.max_length_factor", self.max_length_factor, 1.0, 1e4)?;
        require_positive("trace.max_backtrack_fraction", self.max_backtrack_fraction)?;
        require_range("trace.max_time_factor", self.max_time_factor, 1.0, 1e9)?;
        require_range(
            "trace.max_steps_per_cell",
            self.max_steps_per_cell,
            1.0,
            1e6,
        )?;
        Ok(())
    }
}

/// How a streamline ended.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Fate {
    /// Reached the outlet plane: a complete path through the sample.
    Outlet,
    /// Speed below the stall speed in the pore space (a stagnation point), or
    /// slower than the travel-time limit.
    Stalled,
    /// Speed below the stall speed inside the solid: ran into a wall.
    Wall,
    /// Longer than the length limit.
    TooLong,
    /// Went back against the flow (a recirculation) or out through the inlet.
    Recirculating,
    /// Used up its steps.
    TooManySteps,
}

impl Fate {
    /// All fates, in report order.
    pub const ALL: [Fate; 6] = [
        Fate::Outlet,
        Fate::Stalled,
        Fate::Wall,
        Fate::TooLong,
        Fate::Recirculating,
        Fate::TooManySteps,
    ];

    /// The name used in files.
    pub fn name(self) -> &'static str {
        match self {
            Fate::Outlet => "outlet",
            Fate::Stalled => "stalled",
            Fate::Wall => "wall",
            Fate::TooLong => "too_long",
            Fate::Recirculating => "recirculating",
            Fate::TooManySteps => "too_many_steps",
        }
    }

    /// A small integer code (the order of [`Fate::ALL`]), for VTK arrays.
    pub fn code(self) -> i32 {
        Fate::ALL.iter().position(|f| *f == self).unwrap_or(0) as i32
    }
}

/// Where the streamlines start and end.
#[derive(Clone, Copy, Debug)]
pub struct Passage {
    /// Flow axis (0, 1, 2).
    pub axis: usize,
    /// Coordinate of the inlet plane along the axis (m).
    pub inlet_m: f64,
    /// Sample length (m): the outlet plane lies at inlet + length.
    pub length_m: f64,
    /// Speed scale of the stall criterion: the mean pore speed (m/s).
    pub reference_speed_m_s: f64,
}

impl Passage {
    /// The two lateral axes, in increasing order.
    pub fn lateral(&self) -> [usize; 2] {
        match self.axis {
            0 => [1, 2],
            1 => [0, 2],
            _ => [0, 1],
        }
    }
}

/// A traced streamline.
#[derive(Clone, Debug)]
pub struct Streamline {
    /// Seed on the inlet plane (m).
    pub seed: DVec3,
    /// Share of the inlet flux this streamline stands for (sums to 1 over the
    /// streamlines that reached the outlet).
    pub weight: f64,
    /// How it ended.
    pub fate: Fate,
    /// Length of the path (m).
    pub length_m: f64,
    /// Lengths of the projections onto the planes (axis, `lateral[0]`) and
    /// (axis, `lateral[1]`) (m).
    pub projected_length_m: [f64; 2],
    /// Travel time from the seed to the end (s).
    pub travel_time_s: f64,
    /// Accepted steps.
    pub steps: usize,
    /// Points of the path (unwrapped positions, m), the seed first.
    pub points: Vec<DVec3>,
    /// Speed at each point (m/s).
    pub speeds: Vec<f64>,
}

impl Streamline {
    /// Tortuosity of the path: length over sample length.
    pub fn tortuosity(&self, sample_length_m: f64) -> f64 {
        self.length_m / sample_length_m
    }
}

// Dormand–Prince RK5(4) tableau (the field is steady, so the nodes c_i are
// not needed).
const A: [[f64; 6]; 7] = [
    [0.0; 6],
    [1.0 / 5.0, 0.0, 0.0, 0.0, 0.0, 0.0],
    [3.0 / 40.0, 9.0 / 40.0, 0.0, 0.0, 0.0, 0.0],
    [44.0 / 45.0, -56.0 / 15.0, 32.0 / 9.0, 0.0, 0.0, 0.0],
    [
        19372.0 / 6561.0,
        -25360.0 / 2187.0,
        64448.0 / 6561.0,
        -212.0 / 729.0,
        0.0,
        0.0,
    ],
    [
        9017.0 / 3168.0,
        -355.0 / 33.0,
        46732.0 / 5247.0,
        49.0 / 176.0,
        -5103.0 / 18656.0,
        0.0,
    ],
    [
        35.0 / 384.0,
        0.0,
        500.0 / 1113.0,
        125.0 / 192.0,
        -2187.0 / 6784.0,
        11.0 / 84.0,
    ],
];
/// 5th-order weights (the last row of A; the 7th stage has weight 0).
const B5: [f64; 7] = [
    35.0 / 384.0,
    0.0,
    500.0 / 1113.0,
    125.0 / 192.0,
    -2187.0 / 6784.0,
    11.0 / 84.0,
    0.0,
];
/// 4th-order weights.
const B4: [f64; 7] = [
    5179.0 / 57600.0,
    0.0,
    7571.0 / 16695.0,
    393.0 / 640.0,
    -92097.0 / 339200.0,
    187.0 / 2100.0,
    1.0 / 40.0,
];

/// The result of one trial step from `x` over `dt`, given k₁ = u(x).
struct Trial {
    x: DVec3,
    /// u at the new point (k₇, the next step's k₁).
    u_end: DVec3,
    /// Position error estimate (m).
    error: f64,
    /// Increments of the 3D and the two projected lengths (m).
    ds: [f64; 3],
}

fn trial(f: &FieldView, x: DVec3, k1: DVec3, dt: f64, axis: usize, lat: [usize; 2]) -> Trial {
    let mut k = [DVec3::ZERO; 7];
    k[0] = k1;
    for s in 1..6 {
        let mut y = x;
        for (j, kj) in k.iter().enumerate().take(s) {
            y += dt * A[s][j] * *kj;
        }
        k[s] = f.velocity_outside_solid(y);
    }
    let mut x5 = x;
    for (j, kj) in k.iter().enumerate().take(6) {
        x5 += dt * B5[j] * *kj;
    }
    k[6] = f.velocity_outside_solid(x5);
    let mut err = DVec3::ZERO;
    let mut ds = [0.0; 3];
    for j in 0..7 {
        err += dt * (B5[j] - B4[j]) * k[j];
        if B5[j] != 0.0 {
            let v = k[j];
            let w = dt * B5[j];
            ds[0] += w * v.length();
            ds[1] += w * v[axis].hypot(v[lat[0]]);
            ds[2] += w * v[axis].hypot(v[lat[1]]);
        }
    }
    // The tableau has a negative weight, so the quadrature can fall short of
    // the chord by its error; an arc is never shorter than its chord.
    let d = x5 - x;
    ds[0] = ds[0].max(d.length());
    ds[1] = ds[1].max(d[axis].hypot(d[lat[0]]));
    ds[2] = ds[2].max(d[axis].hypot(d[lat[1]]));
    Trial {
        x: x5,
        u_end: k[6],
        error: err.length(),
        ds,
    }
}

/// Traces the streamline from `seed` through `field` between the planes of
/// `passage`. `keep_points` stores the path (for output); without it only the
/// measures are kept.
pub fn trace(
    field: &FieldView,
    passage: &Passage,
    params: &TraceParams,
    seed: DVec3,
    weight: f64,
    keep_points: bool,
) -> Streamline {
    let axis = passage.axis;
    let lat = passage.lateral();
    let h = field.h;
    let tol = params.tolerance_cells * h;
    let max_step = params.max_step_cells * h;
    let outlet = passage.inlet_m + passage.length_m;
    let stall = params.stall_speed_fraction * passage.reference_speed_m_s;
    let max_length = params.max_length_factor * passage.length_m;
    let max_back = params.max_backtrack_fraction * passage.length_m;
    let max_time = params.max_time_factor * passage.length_m / passage.reference_speed_m_s;
    let max_steps = (params.max_steps_per_cell * passage.length_m / h).ceil() as usize;

    let mut line = Streamline {
        seed,
        weight,
        fate: Fate::TooManySteps,
        length_m: 0.0,
        projected_length_m: [0.0; 2],
        travel_time_s: 0.0,
        steps: 0,
        points: Vec::new(),
        speeds: Vec::new(),
    };
    let mut x = seed;
    let mut u = field.velocity_outside_solid(x);
    if keep_points {
        line.points.push(x);
        line.speeds.push(u.length());
    }
    let mut furthest = x[axis];
    let mut dt = 0.1 * h / u.length().max(stall).max(1e-300);
    let mut trials = 0usize;
    while line.steps < max_steps && trials < 10 * max_steps {
        trials += 1;
        let speed = u.length();
        if speed <= stall || speed == 0.0 || line.travel_time_s > max_time {
            line.fate = if field.solid_fraction(x) > 0.5 {
                Fate::Wall
            } else {
                Fate::Stalled
            };
            return line;
        }
        dt = dt.min(max_step / speed);
        let t = trial(field, x, u, dt, axis, lat);
        if t.error > tol {
            let factor = (0.9 * (tol / t.error).powf(0.2)).clamp(0.2, 1.0);
            dt *= factor;
            continue;
        }
        let mut t = t;
        let mut step_dt = dt;
        let crosses = t.x[axis] >= outlet;
        if crosses {
            // Shorten the step until its end lies on the outlet plane: secant
            // iterations on the axial coordinate of the end point.
            let (mut lo, mut z_lo) = (0.0, x[axis]);
            let (mut hi, mut z_hi) = (dt, t.x[axis]);
            for _ in 0..60 {
                if (t.x[axis] - outlet).abs() <= 1e-9 * h {
                    break;
                }
                let mut s = lo + (hi - lo) * (outlet - z_lo) / (z_hi - z_lo);
                if !(s > lo && s < hi) {
                    s = 0.5 * (lo + hi);
                }
                t = trial(field, x, u, s, axis, lat);
                step_dt = s;
                if t.x[axis] >= outlet {
                    hi = s;
                    z_hi = t.x[axis];
                } else {
                    lo = s;
                    z_lo = t.x[axis];
                }
            }
        }
        x = t.x;
        u = t.u_end;
        line.steps += 1;
        line.travel_time_s += step_dt;
        line.length_m += t.ds[0];
        line.projected_length_m[0] += t.ds[1];
        line.projected_length_m[1] += t.ds[2];
        if keep_points {
            line.points.push(x);
            line.speeds.push(u.length());
        }
        if crosses {
            line.fate = Fate::Outlet;
            return line;
        }
        furthest = furthest.max(x[axis]);
        if furthest - x[axis] > max_back || x[axis] < passage.inlet_m - 0.5 * h {
            line.fate = Fate::Recirculating;
            return line;
        }
        if line.length_m > max_length {
            line.fate = Fate::TooLong;
            return line;
        }
        let err_ratio = (t.error / tol).max(1e-10);
        dt *= (0.9 * err_ratio.powf(-0.2)).clamp(0.2, 5.0);
    }
    line
}
