//! The staggered Marker-and-Cell grid (Harlow & Welch 1965): pressure at cell
//! centres, each velocity component at the centres of the cell faces normal to
//! it. Component a of face i sits between cells i − e_a and i; on a closed axis
//! face 0 is the wall (zero normal velocity) and the far wall is implicit.
//!
//! The discrete divergence D and gradient G are built so that D G equals the
//! 7-point Laplacian of [`multigrid`](super::multigrid) with the same boundary
//! conditions; the projection u ← u − G φ with ∇²φ = D u therefore leaves a
//! velocity field whose discrete divergence is zero to the solver tolerance.

use super::multigrid::{Boundary, MgInfo, MgParams, Multigrid};
use rayon::prelude::*;

/// Face velocities on a MAC grid.
#[derive(Clone, Debug, PartialEq)]
pub struct MacField {
    /// Cells along x, y, z.
    pub dims: [usize; 3],
    /// Cell edge (m).
    pub h: f64,
    /// Boundary of each axis.
    pub bc: [Boundary; 3],
    /// u, v, w at the faces, indexed like the cell on the upper side of the face.
    pub u: [Vec<f64>; 3],
}

impl MacField {
    /// A field at rest.
    pub fn zeros(dims: [usize; 3], h: f64, bc: [Boundary; 3]) -> Self {
        let len = dims[0] * dims[1] * dims[2];
        MacField {
            dims,
            h,
            bc,
            u: [vec![0.0; len], vec![0.0; len], vec![0.0; len]],
        }
    }

    #[inline]
    fn index(&self, c: [usize; 3]) -> usize {
        crate::numerics::linear_index(self.dims, c)
    }

    /// Cell `c` moved by one along axis `a` upward, or `None` past a closed wall.
    #[inline]
    fn up(&self, c: [usize; 3], a: usize) -> Option<[usize; 3]> {
        let mut d = c;
        if c[a] + 1 < self.dims[a] {
            d[a] += 1;
            Some(d)
        } else if self.bc[a] == Boundary::Periodic {
            d[a] = 0;
            Some(d)
        } else {
            None
        }
    }

    /// Cell `c` moved by one along axis `a` downward, or `None` past a closed wall.
    #[inline]
    fn down(&self, c: [usize; 3], a: usize) -> Option<[usize; 3]> {
        let mut d = c;
        if c[a] > 0 {
            d[a] -= 1;
            Some(d)
        } else if self.bc[a] == Boundary::Periodic {
            d[a] = self.dims[a] - 1;
            Some(d)
        } else {
            None
        }
    }

    /// Discrete divergence D u per cell (1/s), in parallel over cells.
    pub fn divergence(&self) -> Vec<f64> {
        (0..self.u[0].len())
            .into_par_iter()
            .map(|m| {
                let c = crate::numerics::coords(self.dims, m);
                (0..3)
                    .map(|a| {
                        let lower = if c[a] == 0 && self.bc[a] == Boundary::Closed {
                            0.0
                        } else {
                            self.u[a][m]
                        };
                        let upper = self.up(c, a).map_or(0.0, |d| self.u[a][self.index(d)]);
                        (upper - lower) / self.h
                    })
                    .sum()
            })
            .collect()
    }

    /// u ← u − G p; wall faces stay at zero. In parallel over z-planes.
    pub fn subtract_gradient(&mut self, p: &[f64]) {
        let n = self.dims;
        let plane = n[0] * n[1];
        for a in 0..3 {
            let mut ua = std::mem::take(&mut self.u[a]);
            let field = &*self;
            ua.par_chunks_mut(plane).enumerate().for_each(|(k, chunk)| {
                for (q, u) in chunk.iter_mut().enumerate() {
                    let c = [q % n[0], q / n[0], k];
                    let m = k * plane + q;
                    match field.down(c, a) {
                        Some(d) => *u -= (p[m] - p[field.index(d)]) / field.h,
                        None => *u = 0.0,
                    }
                }
            });
            self.u[a] = ua;
        }
    }

    /// Projects onto discretely divergence-free fields: solves −∇²φ = −D u with
    /// `mg` (built for the same grid) and applies u ← u − G φ. Returns φ and the
    /// solver's report.
    pub fn project(&mut self, mg: &mut Multigrid, params: &MgParams) -> (Vec<f64>, MgInfo) {
        let f: Vec<f64> = self.divergence().iter().map(|d| -d).collect();
        let mut phi = vec![0.0; f.len()];
        let info = mg.solve(&f, &mut phi, params);
        self.subtract_gradient(&phi);
        (phi, info)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::Rng;

    /// A random field on a grid periodic in x, y and closed in z, projected: the
    /// divergence drops from O(1/h) to the multigrid tolerance (1e-10 relative), and
    /// the wall faces carry no flow.
    #[test]
    fn projection_leaves_a_divergence_free_field() {
        let dims = [16, 16, 32];
        let bc = [Boundary::Periodic, Boundary::Periodic, Boundary::Closed];
        let mut f = MacField::zeros(dims, 0.1, bc);
        let mut rng = Rng::new(9, 0);
        for a in 0..3 {
            for x in f.u[a].iter_mut() {
                *x = rng.range(-1.0, 1.0);
            }
        }
        let before = f.divergence().iter().map(|d| d * d).sum::<f64>().sqrt();
        let mut mg = Multigrid::new(dims, 0.1, bc);
        let (_, info) = f.project(&mut mg, &MgParams::default());
        assert!(info.converged, "{info:?}");
        let after = f.divergence().iter().map(|d| d * d).sum::<f64>().sqrt();
        assert!(after < 1e-9 * before, "‖D u‖ {before} → {after}");
        for j in 0..16 {
            for i in 0..16 {
                assert_eq!(f.u[2][i + 16 * j], 0.0);
            }
        }
    }
}
