//! A solved flow field and what is measured on it.

use super::geometry::{up, FaceGeometry};
pub use crate::numerics::chunked_sum;
use crate::numerics::{coords, linear_index};
use rayon::prelude::*;

/// Face velocities (m/s) and cell pressures (Pa) on a periodic MAC grid.
#[derive(Clone, Debug, PartialEq)]
pub struct FlowField {
    /// Cells along x, y, z.
    pub dims: [usize; 3],
    /// Cell edge (m).
    pub h: f64,
    /// u, v, w at the faces (face a of cell c between c − e_a and c).
    pub u: [Vec<f64>; 3],
    /// Pressure at the cell centres, periodic part (Pa).
    pub p: Vec<f64>,
}

/// Convergence record of a solve: one row per iteration.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct HistoryRow {
    /// Iteration (or time step).
    pub iteration: usize,
    /// Superficial mean velocity along the flow axis (m/s).
    pub flux_m_s: f64,
    /// The solver's residual measure (relative).
    pub residual: f64,
}

/// How a solve ended.
#[derive(Clone, Debug, serde::Serialize)]
pub struct SolveInfo {
    /// Iterations (or time steps) done.
    pub iterations: usize,
    /// Whether the steady criterion was met.
    pub converged: bool,
    /// Last residual (relative).
    pub residual: f64,
    /// Last relative flux change over the criterion's window.
    pub flux_change: f64,
    /// The record.
    pub history: Vec<HistoryRow>,
}

impl FlowField {
    /// A field at rest.
    pub fn zeros(dims: [usize; 3], h: f64) -> Self {
        let len = dims[0] * dims[1] * dims[2];
        FlowField {
            dims,
            h,
            u: std::array::from_fn(|_| vec![0.0; len]),
            p: vec![0.0; len],
        }
    }

    /// Number of cells.
    pub fn len(&self) -> usize {
        self.p.len()
    }

    /// True for a grid without cells.
    pub fn is_empty(&self) -> bool {
        self.p.is_empty()
    }

    /// Superficial mean velocity along `axis` over the whole box (m/s): the
    /// volumetric flux through any cross-section over its area.
    pub fn superficial_velocity(&self, axis: usize) -> f64 {
        let u = &self.u[axis];
        chunked_sum(u.len(), |m| [u[m]])[0] / self.len() as f64
    }

    /// Cell-centred velocity of cell `m`: the mean of its two faces per axis.
    #[inline]
    pub fn cell_velocity(&self, m: usize) -> [f64; 3] {
        crate::flow::geometry::cell_velocity(self.dims, &self.u, m)
    }

    /// Hydraulic tortuosity Σ|u| / Σ u_axis over the cell-centred velocities of
    /// the cell planes `planes` normal to `axis` (1 for straight streamlines).
    pub fn hydraulic_tortuosity(&self, axis: usize, planes: std::ops::Range<usize>) -> f64 {
        let [speed, along] = chunked_sum(self.len(), |m| {
            if !planes.contains(&coords(self.dims, m)[axis]) {
                return [0.0, 0.0];
            }
            let v = self.cell_velocity(m);
            [(v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt(), v[axis]]
        });
        speed / along
    }

    /// Largest cell-centred speed (m/s).
    pub fn max_speed(&self) -> f64 {
        (0..self.len())
            .into_par_iter()
            .map(|m| {
                let v = self.cell_velocity(m);
                (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt()
            })
            .reduce(|| 0.0, f64::max)
    }

    /// Mean pressure over the open cells (at least one fluid face) of plane `k`
    /// normal to `axis` (Pa).
    pub fn plane_pressure(&self, geo: &FaceGeometry, axis: usize, k: usize) -> f64 {
        let n = self.dims;
        // The other two axes, the faster one inner: the plane's cells in
        // index order.
        let [b, c] = match axis {
            0 => [1, 2],
            1 => [0, 2],
            _ => [0, 1],
        };
        let (mut s, mut count) = (0.0, 0usize);
        for qc in 0..n[c] {
            for qb in 0..n[b] {
                let mut q = [0; 3];
                (q[axis], q[b], q[c]) = (k, qb, qc);
                let m = linear_index(n, q);
                let open = (0..3).any(|a| !geo.is_solid(a, m) || !geo.is_solid(a, up(n, q, a)));
                if open {
                    s += self.p[m];
                    count += 1;
                }
            }
        }
        if count == 0 {
            0.0
        } else {
            s / count as f64
        }
    }
}
