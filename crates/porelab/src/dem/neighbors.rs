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

/// History of one contact.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct PairState {
    /// Tangential spring displacement (m).
    pub shear: DVec3,
    /// Rolling-resistance torque (N m).
    pub roll: DVec3,
}

/// The Verlet list: candidate pairs and their contact history, with the
/// adjacency that lets each sphere gather its pair forces in parallel.
/// History is stored as seen from the first sphere of the pair.
#[derive(Clone, Debug, Default)]
pub struct PairList {
    /// Pairs (i, j), i < j, sorted.
    pub ij: Vec<[u32; 2]>,
    /// Tangential spring of each pair (m).
    pub shear: Vec<DVec3>,
    /// Rolling torque of each pair (N m); empty when no pair has rolling friction,
    /// so that the force loop does not stream it.
    pub roll: Vec<DVec3>,
    /// The pairs of sphere i: `adjacent[adjacent_start[i]..adjacent_start[i + 1]]`.
    pub adjacent_start: Vec<u32>,
    /// Pair indices grouped by sphere: for each sphere those where it is the
    /// first, then those where it is the second, flagged with [`SECOND`],
    /// each in increasing pair order (the order in which its forces are summed).
    pub adjacent: Vec<u32>,
}

/// Flag of an entry of [`PairList::adjacent`] where the sphere is the second of the pair.
pub const SECOND: u32 = 1 << 31;

impl PairList {
    /// Rebuilds the adjacency of `ij` for `n` spheres (a counting sort, O(N + pairs)).
    pub(crate) fn index(&mut self, n: usize) {
        assert!(self.ij.len() < SECOND as usize, "too many pairs");
        // Per sphere: where its pairs as first, then as second, are written.
        let mut first = vec![0u32; n + 1];
        let mut second = vec![0u32; n + 1];
        for &[i, j] in &self.ij {
            first[i as usize + 1] += 1;
            second[j as usize + 1] += 1;
        }
        self.adjacent_start.clear();
        self.adjacent_start.resize(n + 1, 0);
        for k in 0..n {
            self.adjacent_start[k + 1] = self.adjacent_start[k] + first[k + 1] + second[k + 1];
            second[k] = self.adjacent_start[k] + first[k + 1];
            first[k] = self.adjacent_start[k];
        }
        self.adjacent.clear();
        self.adjacent.resize(2 * self.ij.len(), 0);
        for (k, &[i, j]) in self.ij.iter().enumerate() {
            let (i, j) = (i as usize, j as usize);
            self.adjacent[first[i] as usize] = k as u32;
            self.adjacent[second[j] as usize] = k as u32 | SECOND;
            first[i] += 1;
            second[j] += 1;
        }
    }
}

/// Work items of the parallel loops: fixed, independent of the thread count.
pub const CHUNK: usize = 512;

/// Geometry of a uniform cell grid over the bounding box of the spheres.
#[derive(Clone, Copy, Debug)]
struct Grid {
    lo: DVec3,
    inv_h: f64,
    dims: [usize; 3],
}

impl Grid {
    /// Cell edge 2 r_max + skin, coarsened until there are at most 4 cells per
    /// sphere (a sparse cloud falling in a tall column would otherwise need many
    /// empty cells).
    fn new(pos: &[DVec3], radius: &[f64], skin: f64) -> Self {
        let n = pos.len();
        let r_max = radius.iter().cloned().fold(0.0, f64::max);
        let (lo, hi) = pos.iter().fold(
            (DVec3::splat(f64::INFINITY), DVec3::splat(f64::NEG_INFINITY)),
            |(lo, hi), p| (lo.min(*p), hi.max(*p)),
        );
        let extent = (hi - lo).max(DVec3::splat(1e-12));
        let mut h = 2.0 * r_max + skin;
        let cells_for = |h: f64| {
            let d = (extent / h).floor() + DVec3::ONE;
            d.x * d.y * d.z
        };
        while cells_for(h) > (4 * n + 64) as f64 {
            h *= 1.25;
        }
        Grid {
            lo,
            inv_h: 1.0 / h,
            dims: [
                (extent.x / h) as usize + 1,
                (extent.y / h) as usize + 1,
                (extent.z / h) as usize + 1,
            ],
        }
    }

    #[inline]
    fn coord(&self, p: DVec3) -> [usize; 3] {
        let c = (p - self.lo) * self.inv_h;
        [
            (c.x as usize).min(self.dims[0] - 1),
            (c.y as usize).min(self.dims[1] - 1),
            (c.z as usize).min(self.dims[2] - 1),
        ]
    }

    #[inline]
    fn linear(&self, c: [usize; 3]) -> usize {
        c[0] + self.dims[0] * (c[1] + self.dims[1] * c[2])
    }

    fn n_cells(&self) -> usize {
        self.dims[0] * self.dims[1] * self.dims[2]
    }
}

/// Scratch memory of the cell grid.
#[derive(Clone, Debug, Default)]
pub struct CellGrid {
    cell_start: Vec<u32>,
    sorted: Vec<u32>,
    cell_of: Vec<u32>,
}

impl CellGrid {
    /// Counting sort of the spheres by cell (z slowest, x fastest).
    fn bin(&mut self, pos: &[DVec3], g: &Grid) {
        let n = pos.len();
        self.cell_of.clear();
        self.cell_of
            .extend(pos.iter().map(|&p| g.linear(g.coord(p)) as u32));
        self.cell_start.clear();
        self.cell_start.resize(g.n_cells() + 1, 0);
        for &c in &self.cell_of {
            self.cell_start[c as usize + 1] += 1;
        }
        for c in 0..g.n_cells() {
            self.cell_start[c + 1] += self.cell_start[c];
        }
        self.sorted.clear();
        self.sorted.resize(n, 0);
        let mut fill = self.cell_start.clone();
        for (i, &c) in self.cell_of.iter().enumerate() {
            self.sorted[fill[c as usize] as usize] = i as u32;
            fill[c as usize] += 1;
        }
    }

    /// The spheres in cell order: a permutation `perm` with sphere k of the new
    /// order being sphere `perm[k]` of the old one. Neighbours in space become
    /// neighbours in memory, which is what keeps the force loops in cache.
    pub fn cell_order(&mut self, pos: &[DVec3], radius: &[f64], skin: f64) -> Vec<u32> {
        if pos.is_empty() {
            return Vec::new();
        }
        let g = Grid::new(pos, radius, skin);
        self.bin(pos, &g);
        self.sorted.clone()
    }

    /// Builds the candidate pair list for spheres at `pos` with radii `radius` and
    /// the given skin (m), replacing `pairs` and carrying over its history.
    pub fn rebuild(&mut self, pos: &[DVec3], radius: &[f64], skin: f64, pairs: &mut PairList) {
        let n = pos.len();
        if n == 0 {
            pairs.ij.clear();
            pairs.shear.clear();
            pairs.roll.clear();
            pairs.index(0);
            return;
        }
        let g = Grid::new(pos, radius, skin);
        self.bin(pos, &g);
        let (cell_start, sorted, dims) = (&self.cell_start, &self.sorted, g.dims);
        let chunks: Vec<Vec<[u32; 2]>> = (0..n)
            .collect::<Vec<_>>()
            .par_chunks(CHUNK)
            .map(|ids| {
                let mut out = Vec::new();
                let mut js: Vec<u32> = Vec::new();
                for &i in ids {
                    let (pi, ri) = (pos[i], radius[i]);
                    let c = g.coord(pi);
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
        let from = match_pairs(&pairs.ij, &new_ij);
        pairs.shear = carry(&pairs.shear, &from);
        if !pairs.roll.is_empty() {
            pairs.roll = carry(&pairs.roll, &from);
        }
        pairs.ij = new_ij;
        pairs.index(n);
    }
}

/// Renames the spheres of a pair list after a reordering (`perm[k]` is the old
/// index of new sphere k). A pair whose order flips has its history negated: the
/// spring and the rolling torque are stored as seen from the first sphere.
pub fn remap_pairs(pairs: &mut PairList, perm: &[u32]) {
    let mut inv = vec![0u32; perm.len()];
    for (k, &old) in perm.iter().enumerate() {
        inv[old as usize] = k as u32;
    }
    // (new pair, old index, flipped)
    let mut v: Vec<([u32; 2], u32, bool)> = pairs
        .ij
        .iter()
        .enumerate()
        .map(|(k, &[i, j])| {
            let (a, b) = (inv[i as usize], inv[j as usize]);
            if a < b {
                ([a, b], k as u32, false)
            } else {
                ([b, a], k as u32, true)
            }
        })
        .collect();
    v.sort_unstable_by_key(|p| p.0);
    let take = |h: &[DVec3]| -> Vec<DVec3> {
        v.iter()
            .map(|&(_, k, flip)| if flip { -h[k as usize] } else { h[k as usize] })
            .collect()
    };
    pairs.shear = take(&pairs.shear);
    if !pairs.roll.is_empty() {
        pairs.roll = take(&pairs.roll);
    }
    pairs.ij = v.iter().map(|p| p.0).collect();
}

/// For each pair of `new_ij`, the index of the same pair in `old_ij` (both sorted).
pub fn match_pairs(old_ij: &[[u32; 2]], new_ij: &[[u32; 2]]) -> Vec<Option<u32>> {
    crate::numerics::match_sorted(old_ij, new_ij)
}

/// History carried to a new list: the old value of a matched pair, zero for new pairs.
pub fn carry(old: &[DVec3], from: &[Option<u32>]) -> Vec<DVec3> {
    from.iter()
        .map(|f| f.map_or(DVec3::ZERO, |k| old[k as usize]))
        .collect()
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
        let old = [[0, 1], [0, 3], [2, 5]];
        let new = [[0, 1], [0, 2], [2, 5], [3, 4]];
        let from = match_pairs(&old, &new);
        assert_eq!(from, vec![Some(0), None, Some(2), None]);
        let h = carry(&[DVec3::X, DVec3::Y, DVec3::Z], &from);
        assert_eq!(h, vec![DVec3::X, DVec3::ZERO, DVec3::Z, DVec3::ZERO]);
    }

    #[test]
    fn remapping_flips_history_with_the_pair() {
        let mut p = PairList {
            ij: vec![[0, 1], [1, 2]],
            shear: vec![DVec3::X, DVec3::Y],
            ..Default::default()
        };
        // New order: old 2, old 0, old 1  → old pair (0,1) = new (1,2); old (1,2) = new (2,0) → (0,2) flipped.
        remap_pairs(&mut p, &[2, 0, 1]);
        assert_eq!(p.ij, vec![[0, 2], [1, 2]]);
        assert_eq!(p.shear, vec![-DVec3::Y, DVec3::X]);
    }
}
