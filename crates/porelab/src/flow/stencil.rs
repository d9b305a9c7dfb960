//! Neighbour tables of the 7-point stencil on a uniform grid, the inner loop of
//! every flow kernel.
//!
//! Along each axis a cell's lower and upper neighbour coordinates are looked up
//! in small tables: wrapped on a periodic axis, the cell itself on a closed one
//! (the mirror ghost of a homogeneous Neumann wall: its contribution
//! p_ghost − p = 0 drops out of the Laplacian). Kernels then read six neighbours
//! per cell with no branches.

use super::multigrid::Boundary;

/// Neighbour tables of one grid shape.
#[derive(Clone, Debug)]
pub struct Stencil {
    /// Cells along x, y, z.
    pub n: [usize; 3],
    lo: [Vec<usize>; 3],
    hi: [Vec<usize>; 3],
    /// Every axis periodic: every cell has six real neighbours.
    pub periodic: bool,
}

impl Stencil {
    /// Tables for an `n` grid with the given boundaries.
    pub fn new(n: [usize; 3], bc: [Boundary; 3]) -> Self {
        let table = |a: usize, up: bool| -> Vec<usize> {
            (0..n[a])
                .map(|i| match (up, bc[a]) {
                    (true, _) if i + 1 < n[a] => i + 1,
                    (true, Boundary::Periodic) => 0,
                    (false, _) if i > 0 => i - 1,
                    (false, Boundary::Periodic) => n[a] - 1,
                    _ => i,
                })
                .collect()
        };
        Stencil {
            n,
            lo: std::array::from_fn(|a| table(a, false)),
            hi: std::array::from_fn(|a| table(a, true)),
            periodic: bc.iter().all(|&b| b == Boundary::Periodic),
        }
    }

    /// Whether row `j` of z-plane `k` has real neighbours in y and z (no
    /// closed wall next to it; along x only its two end cells can have one).
    pub fn row_inside(&self, j: usize, k: usize) -> bool {
        self.lo[1][j] != j && self.hi[1][j] != j && self.lo[2][k] != k && self.hi[2][k] != k
    }

    /// Whether the z-axis is periodic (its first plane's lower neighbour is the last).
    pub fn wraps_z(&self) -> bool {
        self.n[2] > 1 && self.lo[2][0] == self.n[2] - 1
    }

    /// A periodic grid.
    pub fn periodic(n: [usize; 3]) -> Self {
        Self::new(n, [Boundary::Periodic; 3])
    }

    /// Calls `f(i, j, m, nb)` for the cells of z-plane `k` in row `j` with
    /// i = i0, i0 + step, …, where m is the cell index and nb the indices of its
    /// neighbours [−x, +x, −y, +y, −z, +z].
    #[inline(always)]
    pub fn row(
        &self,
        j: usize,
        k: usize,
        i0: usize,
        step: usize,
        f: impl FnMut(usize, usize, [usize; 6]),
    ) {
        self.row_mapped(j, k, i0, step, |i| i, f)
    }

    /// [`Self::row`] for a storage whose rows are permuted: cell x = i of a row
    /// is stored at the row's start + `place(i)` (the multigrid's even/odd split).
    #[inline(always)]
    pub fn row_mapped(
        &self,
        j: usize,
        k: usize,
        i0: usize,
        step: usize,
        place: impl Fn(usize) -> usize,
        mut f: impl FnMut(usize, usize, [usize; 6]),
    ) {
        let (base, [ym, yp, zm, zp]) = self.row_starts(j, k);
        let (lo0, hi0) = (&self.lo[0], &self.hi[0]);
        let mut i = i0;
        while i < self.n[0] {
            let x = place(i);
            f(
                i,
                base + x,
                [
                    base + place(lo0[i]),
                    base + place(hi0[i]),
                    ym + x,
                    yp + x,
                    zm + x,
                    zp + x,
                ],
            );
            i += step;
        }
    }

    /// Start of row `j` of z-plane `k` and of its four neighbour rows
    /// [−y, +y, −z, +z] (a closed wall's ghost row is the row itself).
    #[inline(always)]
    pub fn row_starts(&self, j: usize, k: usize) -> (usize, [usize; 4]) {
        let n = self.n;
        let plane = n[0] * n[1];
        (
            k * plane + j * n[0],
            [
                k * plane + self.lo[1][j] * n[0],
                k * plane + self.hi[1][j] * n[0],
                self.lo[2][k] * plane + j * n[0],
                self.hi[2][k] * plane + j * n[0],
            ],
        )
    }
}

/// Calls `cell(i, il, ir)` for the cells i of a periodic row of `n` cells,
/// il and ir its lower and upper neighbours: the two end cells by themselves
/// and the interior as one run without wrapping, which the compiler can
/// vectorise once `cell` is inlined.
#[inline(always)]
pub fn periodic_row(n: usize, mut cell: impl FnMut(usize, usize, usize)) {
    match n {
        0 => {}
        1 => cell(0, 0, 0),
        _ => {
            cell(0, n - 1, 1);
            for i in 1..n - 1 {
                cell(i, i - 1, i + 1);
            }
            cell(n - 1, n - 2, 0);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A periodic row visits each cell once, in order, with its wrapped
    /// neighbours, for rows of 0 to 5 cells.
    #[test]
    fn periodic_row_visits_every_cell_with_its_wrapped_neighbours() {
        for n in 0..6 {
            let mut seen = Vec::new();
            periodic_row(n, |i, il, ir| seen.push((i, il, ir)));
            let want: Vec<_> = (0..n).map(|i| (i, (i + n - 1) % n, (i + 1) % n)).collect();
            assert_eq!(seen, want, "row of {n}");
        }
    }
}
