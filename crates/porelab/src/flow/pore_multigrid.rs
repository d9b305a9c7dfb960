//! Multigrid for the Laplacian of a pore network: cells joined by faces of
//! given conductance, the operator of the Darcy part of the Stokes solver's
//! Schur-complement preconditioner.
//!
//! (L x)_m = Σ_faces c_f (x_m − x_nb), with c_f ≥ 0 (m⁻² · m² … any unit; zero
//! on a face that carries no flow, so the pore space is whatever the
//! conductances connect). The grid is periodic on every axis; face a of cell m
//! joins m to its lower neighbour along a, as on the MAC grid.
//!
//! **Coarsening by aggregation**: 2 × 2 × 2 cells become one (an odd axis
//! leaves a last aggregate one cell thick; an axis of one cell stays flat).
//! Interpolation is piecewise constant (P), restriction its transpose (Pᵀ,
//! the sum over the aggregate), and the coarse conductance of a coarse face is
//! half the sum of the fine conductances that cross it: the Galerkin operator
//! PᵀLP halved, which equals rediscretisation on the coarse grid when c is
//! constant (the classical remedy for the too-stiff piecewise-constant coarse
//! operator). A coarse face conducts only through the fine faces under it, so
//! a solid wall that spans a coarse face stays closed on the coarse level,
//! and a throat stays as narrow as it is on the fine grid.
//!
//! **W-cycle**: each coarse level below the second is visited twice (the
//! second visit solves for the residual the first left); with aggregation the
//! V-cycle's factor degrades with every level (0.64 at 32³, 0.83 at 64³ on the
//! uniform Poisson problem), the W-cycle's does not, and in 3D it costs 4/3 of
//! the finest level's work against the V-cycle's 8/7.
//!
//! **Smoothing**: damped Jacobi (ω = ⅔; the eigenvalues of D⁻¹L lie in [0, 2]),
//! the same sweeps before and after the coarse correction, so that the cycle
//! is a symmetric positive semi-definite operator, independent of the thread
//! count (each sweep reads only the previous iterate). The coarsest level
//! (≤ 512 cells) is solved directly, by the Cholesky factor of its matrix
//! (made once, dense, f64) with a regularisation of 10⁻⁴
//! of its mean diagonal, which keeps the cycle finite on the constants of each
//! connected pore cluster (the null space of L). The cycle is then one fixed
//! linear operator (an iterative coarse solve to a tolerance is not quite),
//! and its coarsest visits cost two triangular solves each.
//!
//! Storage is f32: the cycle is a preconditioner, its accuracy is a few
//! digits per cycle, and halving its bytes halves its time.

use super::stencil::Stencil;
use crate::numerics::Stored;
use rayon::prelude::*;
use std::ops::{Add, Mul, Sub};

/// Damping of the Jacobi smoother.
const JACOBI_WEIGHT: f32 = 2.0 / 3.0;
/// Coarsening stops at this many cells or fewer.
const COARSEST_CELLS: usize = 512;

#[derive(Clone, Debug)]
struct Level {
    n: [usize; 3],
    /// Conductance of face a of cell m (between m and its lower neighbour).
    /// A cell's diagonal, the sum of its six, is summed where it is needed
    /// (from values the stencil reads anyway; 4 bytes per cell less).
    cond: [Vec<f32>; 3],
    x: Vec<f32>,
    /// The right-hand side; empty on the finest level, whose right-hand side
    /// is the caller's (4 bytes per cell less).
    f: Vec<f32>,
    /// The residual, and the buffer each Jacobi sweep writes; on the finest
    /// level lent by the caller for the cycle.
    r: Vec<f32>,
    /// The first visit's result while the W-cycle visits a second time (empty
    /// on the finest and the coarsest level).
    first: Vec<f32>,
    /// The coarsest level's L + ε as its Cholesky factor C (L + ε = C Cᵀ, C
    /// lower triangular, row-major, len × len), empty on the others.
    cholesky: Vec<f64>,
    /// The coarsest level's triangular-solve scratch (len), empty on the others.
    solve: Vec<f64>,
    /// The coarsest level's regularisation, 10⁻⁴ of its mean diagonal.
    eps: f64,
    stencil: Stencil,
}

impl Level {
    fn new(n: [usize; 3], mut cond: [Vec<f32>; 3]) -> Self {
        // A face of a one-cell-thick periodic axis joins a cell to itself: it
        // carries nothing.
        for a in 0..3 {
            if n[a] == 1 {
                cond[a].fill(0.0);
            }
        }
        let stencil = Stencil::periodic(n);
        let len = n[0] * n[1] * n[2];
        Level {
            n,
            cond,
            x: vec![0.0; len],
            f: vec![0.0; len],
            r: vec![0.0; len],
            first: Vec::new(),
            cholesky: Vec::new(),
            solve: Vec::new(),
            eps: 0.0,
            stencil,
        }
    }

    fn len(&self) -> usize {
        self.x.len()
    }

    /// Makes this (coarsest) level's ε, 10⁻⁴ of its mean diagonal, and the
    /// Cholesky factor of its L + ε: L assembled densely from the stencil
    /// (−c between the two cells of each face, their sum on the diagonal),
    /// symmetric positive definite for ε > 0. Nothing to factor when no face
    /// conducts (ε = 0: the solve returns zero).
    fn factor(&mut self) {
        let (len, n) = (self.len(), self.n);
        let mut a = vec![0.0f64; len * len];
        for k in 0..n[2] {
            for j in 0..n[1] {
                self.stencil.row(j, k, 0, 1, |_, m, nb| {
                    for (&q, &cf) in nb.iter().zip(&self.faces_at(m, &nb)) {
                        a[m * len + m] += cf as f64;
                        a[m * len + q] -= cf as f64;
                    }
                });
            }
        }
        let trace: f64 = (0..len).map(|m| a[m * len + m]).sum();
        self.eps = 1e-4 * trace / len as f64;
        if self.eps == 0.0 {
            return;
        }
        for m in 0..len {
            a[m * len + m] += self.eps;
        }
        // In place, row by row: C_ij = (A_ij − Σ_{k<j} C_ik C_jk) / C_jj.
        for i in 0..len {
            for j in 0..=i {
                let (ri, rj) = (&a[i * len..i * len + j], &a[j * len..j * len + j]);
                let s = a[i * len + j] - ri.iter().zip(rj).map(|(x, y)| x * y).sum::<f64>();
                a[i * len + j] = if i == j { s.sqrt() } else { s / a[j * len + j] };
            }
        }
        self.cholesky = a;
        self.solve = vec![0.0; len];
    }

    /// The conductances of the faces between cell m and its neighbours nb,
    /// in stencil order [−x, +x, −y, +y, −z, +z]: face a of m toward its
    /// lower neighbour, face a of the upper one toward m.
    #[inline(always)]
    fn faces_at(&self, m: usize, nb: &[usize; 6]) -> [f32; 6] {
        let c = &self.cond;
        [
            c[0][m],
            c[0][nb[1]],
            c[1][m],
            c[1][nb[3]],
            c[2][m],
            c[2][nb[5]],
        ]
    }

    /// D_m, the sum of the six conductances of cell m with neighbours nb; 0
    /// for a cell no face joins.
    #[inline(always)]
    fn diagonal_at(&self, m: usize, nb: &[usize; 6]) -> f32 {
        let c = self.faces_at(m, nb);
        c[0] + c[1] + c[2] + c[3] + c[4] + c[5]
    }

    /// (L x)_m at cell m with neighbours nb, in the precision of x (f32 in the
    /// cycle).
    #[inline(always)]
    fn apply_at<T>(&self, x: &[T], m: usize, nb: &[usize; 6]) -> T
    where
        T: Copy + From<f32> + Add<Output = T> + Sub<Output = T> + Mul<Output = T>,
    {
        let f = self.faces_at(m, nb);
        let c = |q: usize| T::from(f[q]);
        let xm = x[m];
        c(0) * (xm - x[nb[0]])
            + c(1) * (xm - x[nb[1]])
            + c(2) * (xm - x[nb[2]])
            + c(3) * (xm - x[nb[3]])
            + c(4) * (xm - x[nb[4]])
            + c(5) * (xm - x[nb[5]])
    }

    /// Per cell, by `MODE`, for the right-hand side `f`: the residual f − L x
    /// ([`RESIDUAL`]), the damped Jacobi update x + ω D⁻¹ (f − L x)
    /// ([`JACOBI`]), or as the cycle's output, with 0 on the cells no face
    /// joins, that update ([`JACOBI_OUT`]) or x ([`OUT`], after a
    /// coarsest-level solve). It reads x only, so the sweep is independent of
    /// the thread count. A row's
    /// cells between its two ends have their x-neighbours next to them:
    /// contiguous slices, a vectorised loop; the ends (which wrap) take the
    /// stencil's tables. Same arithmetic in both.
    fn residual_map<const MODE: u8, F: Stored, O: Stored>(&self, f: &[F], out: &mut [O]) {
        let n = self.n;
        let plane = n[0] * n[1];
        // x + ω (f − L x) / D, with D = 0 (no face) leaving x, or 0 for the output.
        let update = |x: f32, res: f32, d: f32| -> O {
            O::put(match MODE {
                RESIDUAL => res,
                JACOBI_OUT | OUT if d <= 0.0 => 0.0,
                OUT => x,
                _ => {
                    let inv_d = if d > 0.0 { 1.0 / d } else { 0.0 };
                    x + JACOBI_WEIGHT * inv_d * res
                }
            } as f64)
        };
        let (x, c) = (&self.x, &self.cond);
        out.par_chunks_mut(plane)
            .with_min_len(planes_per_task(plane))
            .enumerate()
            .for_each(|(k, o)| {
                for j in 0..n[1] {
                    let (base, [ym, yp, zm, zp]) = self.stencil.row_starts(j, k);
                    let len = n[0].saturating_sub(2);
                    if len > 0 {
                        // Cells 1 … n − 2 of the row starting at `start`.
                        fn run(a: &[f32], start: usize, len: usize) -> &[f32] {
                            &a[start + 1..start + 1 + len]
                        }
                        let r = |a, start| run(a, start, len);
                        let (xc, xp) = (r(x, base), r(x, base + 1));
                        let xm = &x[base..base + len];
                        let (xym, xyp, xzm, xzp) = (r(x, ym), r(x, yp), r(x, zm), r(x, zp));
                        let (c0, c0p) = (r(&c[0], base), r(&c[0], base + 1));
                        let (c1, c1p) = (r(&c[1], base), r(&c[1], yp));
                        let (c2, c2p) = (r(&c[2], base), r(&c[2], zp));
                        let f = &f[base + 1..base + 1 + len];
                        let o = &mut o[j * n[0] + 1..j * n[0] + 1 + len];
                        for t in 0..len {
                            let xt = xc[t];
                            let lx = c0[t] * (xt - xm[t])
                                + c0p[t] * (xt - xp[t])
                                + c1[t] * (xt - xym[t])
                                + c1p[t] * (xt - xyp[t])
                                + c2[t] * (xt - xzm[t])
                                + c2p[t] * (xt - xzp[t]);
                            let d = c0[t] + c0p[t] + c1[t] + c1p[t] + c2[t] + c2p[t];
                            o[t] = update(xt, f[t].get() as f32 - lx, d);
                        }
                    }
                    // The two end cells (one on a row of one cell).
                    let step = (n[0] - 1).max(1);
                    self.stencil.row(j, k, 0, step, |i, m, nb| {
                        let res = f[m].get() as f32 - self.apply_at(x, m, &nb);
                        o[i + n[0] * j] = update(x[m], res, self.diagonal_at(m, &nb));
                    });
                }
            });
    }

    /// One damped Jacobi sweep, x ← x + ω D⁻¹ (f − L x), written through `r`'s
    /// storage.
    fn jacobi<F: Stored>(&mut self, f: &[F]) {
        let mut out = std::mem::take(&mut self.r);
        self.residual_map::<JACOBI, F, f32>(f, &mut out);
        self.r = std::mem::replace(&mut self.x, out);
    }

    /// r = f − L x.
    fn residual<F: Stored>(&mut self, f: &[F]) {
        let mut out = std::mem::take(&mut self.r);
        self.residual_map::<RESIDUAL, F, f32>(f, &mut out);
        self.r = out;
    }

    /// [`Self::residual`] for the level's own right-hand side.
    fn own_residual(&mut self) {
        let f = std::mem::take(&mut self.f);
        self.residual(&f);
        self.f = f;
    }
}

/// [`Level::residual_map`]'s modes.
const RESIDUAL: u8 = 0;
const JACOBI: u8 = 1;
const JACOBI_OUT: u8 = 2;
const OUT: u8 = 3;

/// z-planes per parallel task: the coarse levels are too small to share out
/// plane by plane (the split does not change what each plane computes).
fn planes_per_task(plane: usize) -> usize {
    (16_384 / plane.max(1)).max(1)
}

/// Aggregate (coarse cell) of fine coordinate `i` along an axis of `nf` cells.
#[inline]
fn aggregate(i: usize, nf: usize) -> usize {
    if nf == 1 {
        0
    } else {
        i / 2
    }
}

fn coarse_dims(n: [usize; 3]) -> [usize; 3] {
    n.map(|m| m.div_ceil(2))
}

/// The coarse conductances: half the sum of the fine faces between different
/// aggregates, each coarse z-plane from its own fine planes in parallel (in
/// index order, the same sums for any thread count).
fn coarsen(fine: &Level) -> [Vec<f32>; 3] {
    let (nf, nc) = (fine.n, coarse_dims(fine.n));
    let plane = nc[0] * nc[1];
    std::array::from_fn(|a| {
        let mut c = vec![0.0f32; plane * nc[2]];
        c.par_chunks_mut(plane).enumerate().for_each(|(kc, c)| {
            for k in children(kc, nf[2]) {
                for j in 0..nf[1] {
                    let row = nf[0] * (j + nf[1] * k);
                    let jc = aggregate(j, nf[1]);
                    for i in 0..nf[0] {
                        let v = fine.cond[a][row + i];
                        let f = [i, j, k];
                        // The face joins two aggregates when its cell is the
                        // first of an aggregate along a: its lower neighbour
                        // (wrapped) is in another one, unless the axis has
                        // only one aggregate (two cells or one).
                        let crosses = nf[a] > 2 && f[a] % 2 == 0;
                        if v != 0.0 && crosses {
                            c[aggregate(i, nf[0]) + nc[0] * jc] += 0.5 * v;
                        }
                    }
                }
            }
        });
        c
    })
}

/// A multigrid hierarchy over one set of face conductances.
#[derive(Clone, Debug)]
pub struct PoreMultigrid {
    levels: Vec<Level>,
    sweeps: usize,
}

impl PoreMultigrid {
    /// Builds the hierarchy for an `n` periodic grid with conductance
    /// `cond[a][m]` on face a of cell m.
    pub fn new(n: [usize; 3], cond: [Vec<f32>; 3]) -> Self {
        let mut levels = vec![Level::new(n, cond)];
        loop {
            let top = levels.last().expect("one level");
            let nc = coarse_dims(top.n);
            if top.len() <= COARSEST_CELLS || nc == top.n {
                break;
            }
            let cond = coarsen(top);
            levels.push(Level::new(nc, cond));
        }
        let depth = levels.len();
        levels[0].f = Vec::new();
        levels[0].r = Vec::new();
        for l in levels.iter_mut().take(depth.saturating_sub(1)).skip(1) {
            l.first = vec![0.0; l.len()];
        }
        levels.last_mut().expect("one level").factor();
        PoreMultigrid { levels, sweeps: 2 }
    }

    /// Number of levels.
    pub fn depth(&self) -> usize {
        self.levels.len()
    }

    /// Cells of the finest level.
    pub fn len(&self) -> usize {
        self.levels[0].len()
    }

    /// Whether the grid has no cells.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Whether cell m is joined to any neighbour.
    pub fn connected(&self, m: usize) -> bool {
        let top = &self.levels[0];
        let [i, j, k] = crate::numerics::coords(top.n, m);
        let mut d = 0.0;
        top.stencil
            .row(j, k, i, top.n[0], |_, m, nb| d = top.diagonal_at(m, &nb));
        d > 0.0
    }

    /// One W-cycle from a zero guess: z ≈ L⁺ r, symmetric positive
    /// semi-definite; zero on cells no face joins. The last sweep writes z.
    /// Allocates the finest level's work vector for the call; a caller that
    /// cycles often lends one ([`Self::precondition_in`]).
    pub fn precondition<T: Stored>(&mut self, r: &[T], z: &mut [T]) {
        self.precondition_in(r, z, &mut Vec::new());
    }

    /// [`Self::precondition`] with the finest level's work vector in `work`
    /// (resized to one f32 per cell; its values are overwritten), which the
    /// caller may share with other work between cycles.
    pub fn precondition_in<T: Stored>(&mut self, r: &[T], z: &mut [T], work: &mut Vec<f32>) {
        let len = self.len();
        assert_eq!(r.len(), len, "one right-hand side per cell");
        work.resize(len, 0.0);
        std::mem::swap(&mut self.levels[0].r, work);
        self.cycle_from_zero(r, z);
        std::mem::swap(&mut self.levels[0].r, work);
    }

    fn cycle_from_zero<T: Stored>(&mut self, r: &[T], z: &mut [T]) {
        self.levels[0].x.fill(0.0);
        let post_sweeps = if self.correct(0, r) { self.sweeps } else { 0 };
        let top = &mut self.levels[0];
        for _ in 1..post_sweeps {
            top.jacobi(r);
        }
        if post_sweeps > 0 {
            top.residual_map::<JACOBI_OUT, T, T>(r, z);
        } else {
            top.residual_map::<OUT, T, T>(r, z);
        }
    }

    /// One cycle on coarse level l for its f from its x.
    fn cycle(&mut self, l: usize) {
        let f = std::mem::take(&mut self.levels[l].f);
        if self.correct(l, &f) {
            for _ in 0..self.sweeps {
                self.levels[l].jacobi(&f);
            }
        }
        self.levels[l].f = f;
    }

    /// Level l's pre-sweeps and coarse-grid correction for the right-hand side
    /// `f`, true: its post-sweeps are due; or on the coarsest level its solve,
    /// false.
    fn correct<F: Stored>(&mut self, l: usize, f: &[F]) -> bool {
        if l + 1 == self.levels.len() {
            coarse_solve(&mut self.levels[l], f);
            return false;
        }
        for _ in 0..self.sweeps {
            self.levels[l].jacobi(f);
        }
        self.levels[l].residual(f);
        let (fine, coarse) = self.levels.split_at_mut(l + 1);
        let (fine, coarse) = (&fine[l], &mut coarse[0]);
        restrict_sum(fine, coarse);
        coarse.x.fill(0.0);
        self.cycle(l + 1);
        if l + 2 < self.levels.len() {
            // The W-cycle's second visit: the coarse problem again from the first
            // visit's result.
            let coarse = &mut self.levels[l + 1];
            coarse.own_residual();
            std::mem::swap(&mut coarse.f, &mut coarse.r);
            std::mem::swap(&mut coarse.x, &mut coarse.first);
            coarse.x.fill(0.0);
            self.cycle(l + 1);
            let coarse = &mut self.levels[l + 1];
            let first = &coarse.first;
            coarse
                .x
                .par_iter_mut()
                .zip(first)
                .for_each(|(x, k)| *x += k);
            std::mem::swap(&mut coarse.f, &mut coarse.r);
        }
        let (fine, coarse) = self.levels.split_at_mut(l + 1);
        prolong_add(&coarse[0], &mut fine[l]);
        true
    }
}

/// Coarse f = Pᵀ r: the sum of the fine residuals of each aggregate.
fn restrict_sum(fine: &Level, coarse: &mut Level) {
    let (nf, nc) = (fine.n, coarse.n);
    let plane = nc[0] * nc[1];
    coarse
        .f
        .par_chunks_mut(plane)
        .with_min_len(planes_per_task(plane))
        .enumerate()
        .for_each(|(kc, f)| {
            f.fill(0.0);
            let ks = children(kc, nf[2]);
            for k in ks {
                for j in 0..nf[1] {
                    let jc = aggregate(j, nf[1]);
                    let row = nf[0] * (j + nf[1] * k);
                    for i in 0..nf[0] {
                        f[aggregate(i, nf[0]) + nc[0] * jc] += fine.r[row + i];
                    }
                }
            }
        });
}

/// Fine cells along an axis of `nf` cells that aggregate into coarse cell `c`.
fn children(c: usize, nf: usize) -> std::ops::Range<usize> {
    if nf == 1 {
        0..1
    } else {
        2 * c..(2 * c + 2).min(nf)
    }
}

/// Fine x += P x_coarse (the coarse value on every cell of its aggregate).
fn prolong_add(coarse: &Level, fine: &mut Level) {
    let (nf, nc) = (fine.n, coarse.n);
    let plane = nf[0] * nf[1];
    fine.x
        .par_chunks_mut(plane)
        .with_min_len(planes_per_task(plane))
        .enumerate()
        .for_each(|(k, x)| {
            let kc = aggregate(k, nf[2]);
            for j in 0..nf[1] {
                let row = nc[0] * (aggregate(j, nf[1]) + nc[1] * kc);
                for i in 0..nf[0] {
                    x[i + nf[0] * j] += coarse.x[row + aggregate(i, nf[0])];
                }
            }
        });
}

/// The coarsest level's (L + εD̄) x = f, with ε D̄ = 10⁻⁴ of the mean
/// diagonal, by its Cholesky factor C: C y = f forward, then Cᵀ x = y
/// backward (each row of C read contiguously), in f64.
fn coarse_solve<F: Stored>(l: &mut Level, f: &[F]) {
    if l.eps == 0.0 {
        l.x.fill(0.0);
        return;
    }
    let len = l.len();
    let (c, y) = (&l.cholesky, &mut l.solve);
    for i in 0..len {
        let row = &c[i * len..i * len + i];
        let s: f64 = row.iter().zip(&y[..i]).map(|(c, y)| c * y).sum();
        y[i] = (f[i].get() as f32 as f64 - s) / c[i * len + i];
    }
    // Cᵀ x = y, x over y: x_i = y_i / C_ii, then y_k −= C_ik x_i for k < i.
    for i in (0..len).rev() {
        let xi = y[i] / c[i * len + i];
        y[i] = xi;
        for (yk, cik) in y[..i].iter_mut().zip(&c[i * len..i * len + i]) {
            *yk -= cik * xi;
        }
    }
    for (o, v) in l.x.iter_mut().zip(y.iter()) {
        *o = *v as f32;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::Rng;

    fn dot(a: &[f64], b: &[f64]) -> f64 {
        a.iter().zip(b).map(|(x, y)| x * y).sum()
    }

    /// L x in f64 on the finest level.
    fn apply(mg: &PoreMultigrid, x: &[f64]) -> Vec<f64> {
        let l = &mg.levels[0];
        let xs: Vec<f32> = x.iter().map(|&v| v as f32).collect();
        let mut out = vec![0.0; x.len()];
        for k in 0..l.n[2] {
            for j in 0..l.n[1] {
                l.stencil.row(j, k, 0, 1, |_, m, nb| {
                    out[m] = l.apply_at(&xs, m, &nb) as f64
                });
            }
        }
        out
    }

    /// Random conductances on an odd, uneven grid with a fifth of the faces closed.
    fn random_network(n: [usize; 3], seed: u64) -> PoreMultigrid {
        let mut rng = Rng::new(seed, 0);
        let len = n[0] * n[1] * n[2];
        let cond = std::array::from_fn(|_| {
            (0..len)
                .map(|_| {
                    if rng.uniform() < 0.2 {
                        0.0
                    } else {
                        rng.range(0.01, 100.0) as f32
                    }
                })
                .collect()
        });
        PoreMultigrid::new(n, cond)
    }

    /// The coarsest level's direct solve, on a one-level network of 448 cells
    /// (conductances over four decades, a fifth of the faces closed): the
    /// Cholesky factor reproduces L + ε (C Cᵀ against the stencil's L applied
    /// in f64 to each unit vector, 1e-12 of the largest entry), and the
    /// solution of (L + ε) x = f leaves a residual within the rounding of x
    /// to f32 (‖(L + ε) x − f‖∞ ≤ 1e-6 ‖L + ε‖∞ ‖x‖∞; a wrong solve leaves
    /// one of the order of ‖f‖).
    #[test]
    fn coarsest_level_is_solved_directly() {
        let mut mg = random_network([8, 8, 7], 11);
        assert_eq!(mg.depth(), 1, "one level, the coarsest");
        let l = &mut mg.levels[0];
        let len = l.len();
        let column = |l: &Level, j: usize| -> Vec<f64> {
            let mut e = vec![0.0f64; len];
            e[j] = 1.0;
            let mut out = vec![0.0; len];
            for k in 0..l.n[2] {
                for jj in 0..l.n[1] {
                    l.stencil.row(jj, k, 0, 1, |_, m, nb| {
                        out[m] = l.apply_at(&e, m, &nb) + l.eps * e[m];
                    });
                }
            }
            out
        };
        let a: Vec<Vec<f64>> = (0..len).map(|j| column(l, j)).collect();
        let largest = a.iter().flatten().fold(0.0f64, |m, v| m.max(v.abs()));
        let c = &l.cholesky;
        for i in 0..len {
            for j in 0..len {
                let cct: f64 = (0..=i.min(j))
                    .map(|k| c[i * len + k] * c[j * len + k])
                    .sum();
                assert!(
                    (cct - a[j][i]).abs() <= 1e-12 * largest,
                    "C Cᵀ ({i}, {j}) = {cct} against {}",
                    a[j][i]
                );
            }
        }
        let mut rng = Rng::new(5, 0);
        let f: Vec<f32> = (0..len).map(|_| rng.range(-1.0, 1.0) as f32).collect();
        coarse_solve(l, &f);
        let x: Vec<f64> = l.x.iter().map(|&v| v as f64).collect();
        let norm_a = (0..len)
            .map(|i| (0..len).map(|j| a[j][i].abs()).sum::<f64>())
            .fold(0.0, f64::max);
        let norm_x = x.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        let residual = (0..len)
            .map(|i| ((0..len).map(|j| a[j][i] * x[j]).sum::<f64>() - f[i] as f64).abs())
            .fold(0.0, f64::max);
        assert!(
            residual <= 1e-6 * norm_a * norm_x,
            "residual {residual:e} against ‖A‖ ‖x‖ = {:e}",
            norm_a * norm_x
        );
    }

    /// The cycle is the preconditioner of a symmetric Krylov method: it must be
    /// symmetric, ⟨V a, b⟩ = ⟨a, V b⟩ (to f32 rounding, 1e-5 relative), and
    /// positive semi-definite, on conductances spanning four decades and an
    /// odd grid whose last aggregates are one cell thick.
    #[test]
    fn cycle_is_symmetric_and_positive() {
        let n = [13, 10, 9];
        let mut mg = random_network(n, 3);
        assert!(mg.depth() >= 2);
        let len = mg.len();
        let mut rng = Rng::new(5, 0);
        let a: Vec<f64> = (0..len).map(|_| rng.uniform() - 0.5).collect();
        let b: Vec<f64> = (0..len).map(|_| rng.uniform() - 0.5).collect();
        let (mut va, mut vb) = (vec![0.0; len], vec![0.0; len]);
        mg.precondition(&a, &mut va);
        mg.precondition(&b, &mut vb);
        let (ab, ba) = (dot(&va, &b), dot(&a, &vb));
        let scale = dot(&va, &va).sqrt() * dot(&b, &b).sqrt();
        assert!((ab - ba).abs() < 1e-5 * scale, "⟨Va,b⟩ {ab} ⟨a,Vb⟩ {ba}");
        assert!(dot(&va, &a) > 0.0 && dot(&vb, &b) > 0.0);
    }

    /// As a solver (x ← x + W(f − L x)) on the uniform periodic Poisson problem the
    /// cycle must reduce the residual of a zero-mean right-hand side by a factor
    /// below 0.45 per cycle (measured 0.39–0.41), at 32³ and 64³ alike, within
    /// 0.05 (one level more at 64³; a factor that grew with the levels, as the
    /// aggregation V-cycle's does, 0.64 → 0.83, would make the Stokes
    /// iterations grow with the grid).
    #[test]
    fn cycle_contracts_at_a_rate_independent_of_the_grid() {
        let mut factors = Vec::new();
        for n in [32usize, 64] {
            let len = n * n * n;
            let mut mg = PoreMultigrid::new([n; 3], std::array::from_fn(|_| vec![1.0; len]));
            let mut rng = Rng::new(9, 0);
            let mut f: Vec<f64> = (0..len).map(|_| rng.uniform() - 0.5).collect();
            let mean = f.iter().sum::<f64>() / len as f64;
            f.iter_mut().for_each(|x| *x -= mean);
            let mut x = vec![0.0; len];
            let mut z = vec![0.0; len];
            let norm = |v: &[f64]| dot(v, v).sqrt();
            let mut r = f.clone();
            let mut last = norm(&r);
            let mut factor = 0.0f64;
            for cycle in 0..8 {
                mg.precondition(&r, &mut z);
                x.iter_mut().zip(&z).for_each(|(x, z)| *x += z);
                let lx = apply(&mg, &x);
                r = f.iter().zip(&lx).map(|(f, l)| f - l).collect();
                let now = norm(&r);
                if cycle >= 3 {
                    factor = factor.max(now / last);
                }
                last = now;
            }
            eprintln!(
                "pore multigrid {n}³: {} levels, factor {factor:.3}",
                mg.depth()
            );
            factors.push(factor);
        }
        assert!(factors.iter().all(|&q| q < 0.45), "{factors:?}");
        assert!(factors[1] < factors[0] + 0.05, "{factors:?}");
    }

    /// A wall that spans whole coarse faces stays closed on every level: a
    /// right-hand side in one of two slabs cut apart by two solid planes
    /// leaves the other slab exactly at zero.
    #[test]
    fn coarse_levels_keep_a_wall_closed() {
        let n = [16, 16, 32];
        let len = n[0] * n[1] * n[2];
        let mut cond: [Vec<f32>; 3] = std::array::from_fn(|_| vec![1.0; len]);
        for (m, c) in cond[2].iter_mut().enumerate() {
            let k = m / (n[0] * n[1]);
            if k == 0 || k == 16 {
                *c = 0.0;
            }
        }
        let mut mg = PoreMultigrid::new(n, cond);
        assert!(mg.depth() >= 3);
        let mut r = vec![0.0f64; len];
        r[3 + n[0] * (4 + n[1] * 5)] = 1.0;
        r[9 + n[0] * (12 + n[1] * 11)] = -1.0;
        let mut z = vec![0.0f64; len];
        mg.precondition(&r, &mut z);
        let lower_slab = (0..len).filter(|&m| m / (n[0] * n[1]) < 16);
        let upper_slab = (0..len).filter(|&m| m / (n[0] * n[1]) >= 16);
        assert!(lower_slab.map(|m| z[m].abs()).fold(0.0, f64::max) > 0.0);
        assert_eq!(upper_slab.map(|m| z[m].abs()).fold(0.0, f64::max), 0.0);
    }
}
