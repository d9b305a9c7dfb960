//! Neighbour search: a uniform cell grid builds a Verlet list of sphere pairs
//! closer than r_i + r_j + skin; the list stays valid until some sphere has
//! moved more than skin/2 since it was built. The grid's cell edge is
//! 2 r_max + skin, so only the 27 surrounding cells are searched; for the size
//! ratios of sands (d_max/d_min ≤ 4–5) that keeps the work per sphere bounded
//! and the build O(N).
//!
//! Pairs are kept sorted by (i, j) with i < j, so that the contact history of
//! the old list is carried to the new one by a linear merge, and so that the
//! list, and everything computed from it, does not depend on the thread count.

use glam::DVec3;
use rayon::prelude::*;

/// History of one contact pair.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct PairState {
    /// Tangential spring displacement (m).
    pub shear: DVec3,
    /// Rolling-resistance torque (N m).
    pub roll: DVec3,
}

/// The Verlet list: candidate pairs and their contact history.
#[derive(Clone, Debug, Default)]
pub struct PairList {
    /// Pairs (i, j), i < j, sorted.
    pub ij: Vec<[u32; 2]>,
    /// History, one entry per pair.
    pub state: Vec<PairState>,
}

/// Work items of the parallel loops: fixed, independent of the thread count.
pub const CHUNK: usize = 512;

/// Scratch memory of the cell grid.
#[derive(Clone, Debug, Default)]
pub struct CellGrid {
    cell_start: Vec<u32>,
    sorted: Vec<u32>,
    cell_of: Vec<u32>,
}

impl CellGrid {
    /// Builds the candidate pair list for spheres at `pos` with radii `radius` and
    /// the given skin (m), replacing `pairs` and carrying over its history.
    pub fn rebuild(&mut self, pos: &[DVec3], radius: &[f64], skin: f64, pairs: &mut PairList) {
        let n = pos.len();
        if n == 0 {
            pairs.ij.clear();
            pairs.state.clear();
            return;
        }
        let r_max = radius.iter().cloned().fold(0.0, f64::max);
        let (lo, hi) = pos.iter().fold(
            (DVec3::splat(f64::INFINITY), DVec3::splat(f64::NEG_INFINITY)),
            |(lo, hi), p| (lo.min(*p), hi.max(*p)),
        );
        let extent = (hi - lo).max(DVec3::splat(1e-12));
        let mut h = 2.0 * r_max + skin;
        // A sparse cloud (spheres falling in a tall column) would need many empty
        // cells: coarsen the grid until it has at most 4 cells per sphere.
        let cells_for = |h: f64| {
            let d = (extent / h).floor() + DVec3::ONE;
            d.x * d.y * d.z
        };
        while cells_for(h) > (4 * n + 64) as f64 {
            h *= 1.25;
        }
        let dims = [
            (extent.x / h) as usize + 1,
            (extent.y / h) as usize + 1,
            (extent.z / h) as usize + 1,
        ];
        let inv_h = 1.0 / h;
        let coord = |p: DVec3| -> [usize; 3] {
            let c = (p - lo) * inv_h;
            [
                (c.x as usize).min(dims[0] - 1),
                (c.y as usize).min(dims[1] - 1),
                (c.z as usize).min(dims[2] - 1),
            ]
        };
        let n_cells = dims[0] * dims[1] * dims[2];

        // Counting sort of the spheres by cell.
        self.cell_of.clear();
        self.cell_of.extend(pos.iter().map(|&p| {
            let c = coord(p);
            (c[0] + dims[0] * (c[1] + dims[1] * c[2])) as u32
        }));
        self.cell_start.clear();
        self.cell_start.resize(n_cells + 1, 0);
        for &c in &self.cell_of {
            self.cell_start[c as usize + 1] += 1;
        }
        for c in 0..n_cells {
            self.cell_start[c + 1] += self.cell_start[c];
        }
        self.sorted.clear();
        self.sorted.resize(n, 0);
        let mut fill = self.cell_start.clone();
        for (i, &c) in self.cell_of.iter().enumerate() {
            self.sorted[fill[c as usize] as usize] = i as u32;
            fill[c as usize] += 1;
        }

        let (cell_start, sorted) = (&self.cell_start, &self.sorted);
        let chunks: Vec<Vec<[u32; 2]>> = (0..n)
            .collect::<Vec<_>>()
            .par_chunks(CHUNK)
            .map(|ids| {
                let mut out = Vec::new();
                let mut js: Vec<u32> = Vec::new();
                for &i in ids {
                    let (pi, ri) = (pos[i], radius[i]);
                    let c = coord(pi);
                    js.clear();
                    for cz in c[2].saturating_sub(1)..=(c[2] + 1).min(dims[2] - 1) {
                        for cy in c[1].saturating_sub(1)..=(c[1] + 1).min(dims[1] - 1) {
                            let row = dims[0] * (cy + dims[1] * cz);
                            let x0 = row + c[0].saturating_sub(1);
                            let x1 = row + (c[0] + 1).min(dims[0] - 1);
                            let (a, b) = (cell_start[x0] as usize, cell_start[x1 + 1] as usize);
                            for &j in &sorted[a..b] {
                                if (j as usize) > i {
                                    let reach = ri + radius[j as usize] + skin;
                                    if pi.distance_squared(pos[j as usize]) < reach * reach {
                                        js.push(j);
                                    }
                                }
                            }
                        }
                    }
                    js.sort_unstable();
                    out.extend(js.iter().map(|&j| [i as u32, j]));
                }
                out
            })
            .collect();
        let new_ij: Vec<[u32; 2]> = chunks.concat();
        pairs.state = carry_history(&pairs.ij, &pairs.state, &new_ij);
        pairs.ij = new_ij;
    }
}

/// History for `new_ij` taken from the matching pairs of `old_ij` (both sorted);
/// new pairs start with none.
pub fn carry_history(
    old_ij: &[[u32; 2]],
    old_state: &[PairState],
    new_ij: &[[u32; 2]],
) -> Vec<PairState> {
    let mut out = vec![PairState::default(); new_ij.len()];
    let mut k = 0;
    for (m, p) in new_ij.iter().enumerate() {
        while k < old_ij.len() && old_ij[k] < *p {
            k += 1;
        }
        if k < old_ij.len() && old_ij[k] == *p {
            out[m] = old_state[k];
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::Rng;

    /// The grid finds exactly the pairs a brute-force O(N²) search finds, for a
    /// size ratio of 4.
    #[test]
    fn grid_matches_brute_force() {
        let mut rng = Rng::new(1, 0);
        let n = 1500;
        let pos: Vec<DVec3> = (0..n)
            .map(|_| DVec3::new(rng.uniform(), rng.uniform(), 3.0 * rng.uniform()) * 0.02)
            .collect();
        let radius: Vec<f64> = (0..n).map(|_| rng.range(0.25e-3, 1.0e-3)).collect();
        let skin = 0.1e-3;
        let mut pairs = PairList::default();
        CellGrid::default().rebuild(&pos, &radius, skin, &mut pairs);
        let mut brute = Vec::new();
        for i in 0..n {
            for j in i + 1..n {
                let reach = radius[i] + radius[j] + skin;
                if pos[i].distance_squared(pos[j]) < reach * reach {
                    brute.push([i as u32, j as u32]);
                }
            }
        }
        assert!(!brute.is_empty());
        assert_eq!(pairs.ij, brute);
    }

    #[test]
    fn history_follows_its_pair() {
        let a = PairState {
            shear: DVec3::X,
            roll: DVec3::Y,
        };
        let old = [[0, 1], [0, 3], [2, 5]];
        let st = [a, PairState::default(), a * 2.0];
        let new = [[0, 1], [0, 2], [2, 5], [3, 4]];
        let out = carry_history(&old, &st, &new);
        assert_eq!(
            out,
            vec![a, PairState::default(), a * 2.0, PairState::default()]
        );
    }

    impl std::ops::Mul<f64> for PairState {
        type Output = PairState;
        fn mul(self, s: f64) -> PairState {
            PairState {
                shear: self.shear * s,
                roll: self.roll * s,
            }
        }
    }
}
