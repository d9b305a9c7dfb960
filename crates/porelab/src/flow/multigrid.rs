//! Geometric multigrid for the cell-centred equation −∇²p + σ p = f on a
//! uniform grid: the pressure solver of the flow stage (σ = 0) and the
//! preconditioner of its viscous operator (σ ≥ 0, the wall terms).
//!
//! Discretisation: the 7-point Laplacian, (Σ_nb p_nb − 6 p) / h² = −f. Each
//! axis is periodic or closed (homogeneous Neumann, ∂p/∂n = 0, by mirror ghost
//! cells). Without σ a fully periodic or fully closed problem is singular: the
//! right-hand side is projected to zero mean and the solution returned with
//! zero mean. Coarse levels take the mean σ of their 8 children.
//!
//! V-cycles with red–black Gauss–Seidel smoothing (ν₁ = ν₂ = 2), trilinear (¾, ¼) prolongation, and coarsening
//! while every dimension stays even and ≥ 8 (an axis of one cell stays flat: a
//! 2D problem on a one-cell-thick grid coarsens in its plane). Restriction averages the 8 children
//! for [`Multigrid::solve`] (factor ≈ 0.11 per cycle); the preconditioner
//! hierarchy ([`Multigrid::with_sigmas`]) uses full weighting instead, the
//! transpose of the prolongation over 8, and post-sweeps in the reverse colour
//! order, which makes the cycle a symmetric
//! positive-definite operator (factor ≈ 0.25 on the Poisson problem). The
//! convergence factor per cycle is independent of the grid size (tested), so the
//! work to a given tolerance is O(N). The coarsest level is solved by conjugate
//! gradients to a 1e-10 relative residual; grids whose dimensions carry many
//! factors of two coarsen deepest and solve fastest.
//!
//! Red–black sweeps update one colour in parallel over z-planes; within a colour
//! the updates are independent, so the result does not depend on the thread count.

use super::stencil::Stencil;
use crate::numerics::Stored;
use rayon::prelude::*;

/// Boundary condition of one axis.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Boundary {
    /// p(x + L) = p(x).
    Periodic,
    /// ∂p/∂n = 0 at both ends.
    Closed,
}

/// Parameters of [`Multigrid::solve`].
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct MgParams {
    /// Stop when ‖r‖₂ ≤ rel_tolerance · ‖f‖₂.
    pub rel_tolerance: f64,
    /// Most V-cycles.
    pub max_cycles: usize,
}

impl Default for MgParams {
    /// 1e-10 relative residual, 100 cycles (a cycle reduces the residual ~10×).
    fn default() -> Self {
        MgParams {
            rel_tolerance: 1e-10,
            max_cycles: 100,
        }
    }
}

/// Outcome of a solve.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct MgInfo {
    /// V-cycles done.
    pub cycles: usize,
    /// Final ‖r‖₂ / ‖f‖₂.
    pub rel_residual: f64,
    /// Residual reduction factor of the last cycle.
    pub last_factor: f64,
    /// Whether the tolerance was met.
    pub converged: bool,
}

#[derive(Clone, Debug)]
struct Level {
    n: [usize; 3],
    h2: f64,
    p: Vec<f64>,
    f: Vec<f64>,
    r: Vec<f64>,
    stencil: Stencil,
}

/// The σ of one equation on one level, stored as 1 / (6 + h² σ) per cell in f32
/// (the periodic smoother multiplies by it); empty for the Poisson equation.
type Coefficients = Vec<f32>;

/// 6 + h²σ of cell m (the diagonal times h² with six neighbours).
#[inline(always)]
fn diagonal(coef: &[f32], m: usize) -> f64 {
    if coef.is_empty() {
        6.0
    } else {
        1.0 / coef[m] as f64
    }
}

/// 1 / (6 + h²σ) of cell m.
#[inline(always)]
fn inverse_diagonal(coef: &[f32], m: usize) -> f64 {
    if coef.is_empty() {
        1.0 / 6.0
    } else {
        coef[m] as f64
    }
}

/// Number of real neighbours of cell m (mirror ghosts at closed walls point to m).
#[inline(always)]
fn real_neighbours(m: usize, nb: &[usize; 6]) -> f64 {
    nb.iter().filter(|&&q| q != m).count() as f64
}

/// A multigrid hierarchy for one grid shape (scratch memory; reusable across solves).
#[derive(Clone, Debug)]
pub struct Multigrid {
    /// Scratch memory per level, shared by all the equations of the hierarchy.
    levels: Vec<Level>,
    /// Per equation, its coefficients per level (one empty set: Poisson).
    coefficients: Vec<Vec<Coefficients>>,
    bc: [Boundary; 3],
    /// Full-weighting restriction (symmetric cycle) instead of averaging.
    symmetric: bool,
    /// Smoothing sweeps before and after each coarse correction.
    sweeps: usize,
}

#[inline]
fn idx(n: [usize; 3], i: usize, j: usize, k: usize) -> usize {
    crate::numerics::linear_index(n, [i, j, k])
}

/// Neighbour index along one axis, or `None` at a closed boundary.
#[inline]
fn step(i: usize, n: usize, up: bool, bc: Boundary) -> Option<usize> {
    match (up, bc) {
        (true, _) if i + 1 < n => Some(i + 1),
        (true, Boundary::Periodic) => Some(0),
        (false, _) if i > 0 => Some(i - 1),
        (false, Boundary::Periodic) => Some(n - 1),
        _ => None,
    }
}

impl Multigrid {
    /// Builds the hierarchy for an `n` grid of spacing `h` (m) with the given boundaries.
    pub fn new(n: [usize; 3], h: f64, bc: [Boundary; 3]) -> Self {
        let mut mg = Self::with_sigmas(n, h, bc, vec![Vec::new()]);
        mg.symmetric = false;
        mg
    }

    /// One hierarchy for several equations −∇²p + σ_k p = f on the same grid,
    /// σ_k ≥ 0 per cell (1/m²; an empty σ_k: none)
    /// (the velocity components of the Stokes preconditioner): they share the
    /// scratch memory, each keeps its σ_k in f32 on every level.
    /// [`Self::precondition_with`] picks the equation.
    pub fn with_sigmas(n: [usize; 3], h: f64, bc: [Boundary; 3], sigmas: Vec<Vec<f64>>) -> Self {
        let mut levels = Vec::new();
        let mut coefficients = vec![Vec::new(); sigmas.len()];
        let (mut n, mut h, mut sigmas) = (n, h, sigmas);
        loop {
            let len = n[0] * n[1] * n[2];
            // An axis of one cell (a 2D problem as a one-cell-thick grid) stays
            // flat; the others halve.
            let coarsen = n.iter().any(|&m| m > 1)
                && n.iter().all(|&m| m == 1 || (m.is_multiple_of(2) && m >= 8));
            let ratio = n.map(|m| if m == 1 { 1 } else { 2 });
            let nc = [n[0] / ratio[0], n[1] / ratio[1], n[2] / ratio[2]];
            let coarse_sigmas: Vec<Vec<f64>> = sigmas
                .iter()
                .map(|sigma| {
                    if !coarsen || sigma.is_empty() {
                        return Vec::new();
                    }
                    let mut c = vec![0.0; nc[0] * nc[1] * nc[2]];
                    let children = children(ratio);
                    for (m, x) in c.iter_mut().enumerate() {
                        let (i, j, k) = (m % nc[0], (m / nc[0]) % nc[1], m / (nc[0] * nc[1]));
                        *x = children
                            .iter()
                            .map(|&(di, dj, dk)| {
                                sigma[idx(
                                    n,
                                    ratio[0] * i + di,
                                    ratio[1] * j + dj,
                                    ratio[2] * k + dk,
                                )]
                            })
                            .sum::<f64>()
                            / children.len() as f64;
                    }
                    c
                })
                .collect();
            for (coef, sigma) in coefficients.iter_mut().zip(&sigmas) {
                coef.push(
                    sigma
                        .iter()
                        .map(|s| (1.0 / (6.0 + h * h * s)) as f32)
                        .collect(),
                );
            }
            levels.push(Level {
                n,
                h2: h * h,
                p: vec![0.0; len],
                f: vec![0.0; len],
                r: vec![0.0; len],
                stencil: Stencil::new(n, bc),
            });
            if coarsen {
                n = nc;
                h *= 2.0;
                sigmas = coarse_sigmas;
            } else {
                break;
            }
        }
        Multigrid {
            levels,
            coefficients,
            bc,
            symmetric: true,
            sweeps: 2,
        }
    }

    /// One V-cycle from a zero guess: z ≈ A⁻¹ r, a symmetric positive-definite
    /// approximation of the inverse (the preconditioner of the Stokes solver).
    pub fn precondition(&mut self, r: &[f64], z: &mut [f64]) {
        self.precondition_with(0, r, z);
    }

    /// [`Self::precondition`] for equation `k` of [`Self::with_sigmas`].
    pub fn precondition_with<T: Stored>(&mut self, k: usize, r: &[T], z: &mut [T]) {
        let top = &mut self.levels[0];
        top.f.par_iter_mut().zip(r).for_each(|(f, r)| *f = r.get());
        top.p.iter_mut().for_each(|x| *x = 0.0);
        self.v_cycle(k, 0);
        z.par_iter_mut()
            .zip(&self.levels[0].p)
            .for_each(|(z, &p)| *z = T::put(p));
    }

    /// Number of levels.
    pub fn depth(&self) -> usize {
        self.levels.len()
    }

    /// Solves −∇²p = f; `p` holds the initial guess and receives the solution.
    pub fn solve(&mut self, f: &[f64], p: &mut [f64], params: &MgParams) -> MgInfo {
        // Periodic and closed boundaries only: the constant is free, so f must have
        // zero mean (its mean is the part no p can produce).
        let singular = self.coefficients[0][0].is_empty();
        let top = &mut self.levels[0];
        top.f.copy_from_slice(f);
        if singular {
            let mean = top.f.iter().sum::<f64>() / top.f.len() as f64;
            top.f.iter_mut().for_each(|x| *x -= mean);
        }
        top.p.copy_from_slice(p);
        let norm_f = top
            .f
            .iter()
            .map(|x| x * x)
            .sum::<f64>()
            .sqrt()
            .max(f64::MIN_POSITIVE);
        let mut info = MgInfo {
            cycles: 0,
            rel_residual: f64::INFINITY,
            last_factor: f64::NAN,
            converged: false,
        };
        let mut prev = residual(&mut self.levels[0], &self.coefficients[0][0]) / norm_f;
        info.rel_residual = prev;
        if prev <= params.rel_tolerance {
            info.converged = true;
        }
        while !info.converged && info.cycles < params.max_cycles {
            self.v_cycle(0, 0);
            info.cycles += 1;
            let r = residual(&mut self.levels[0], &self.coefficients[0][0]) / norm_f;
            info.last_factor = r / prev;
            info.rel_residual = r;
            prev = r;
            info.converged = r <= params.rel_tolerance;
        }
        let top = &mut self.levels[0];
        let mean = if singular {
            top.p.iter().sum::<f64>() / top.p.len() as f64
        } else {
            0.0
        };
        for (o, x) in p.iter_mut().zip(&top.p) {
            *o = x - mean;
        }
        info
    }

    /// A V-cycle of equation `k` from level `l` down.
    fn v_cycle(&mut self, k: usize, l: usize) {
        let bc = self.bc;
        let coef = &self.coefficients[k][l];
        if l + 1 == self.levels.len() {
            coarse_solve(&mut self.levels[l], coef);
            return;
        }
        for _ in 0..self.sweeps {
            smooth(&mut self.levels[l], coef, [0, 1]);
        }
        residual(&mut self.levels[l], coef);
        let (fine, coarse) = self.levels.split_at_mut(l + 1);
        let (fine, coarse) = (&fine[l], &mut coarse[0]);
        if self.symmetric {
            restrict_full_weighting(fine, coarse, bc);
        } else {
            restrict_average(fine, coarse);
        }
        coarse.p.iter_mut().for_each(|x| *x = 0.0);
        self.v_cycle(k, l + 1);
        let (fine, coarse) = self.levels.split_at_mut(l + 1);
        prolong_add(&coarse[0], &mut fine[l], bc);
        // The symmetric cycle sweeps the colours in reverse order after the
        // coarse correction (the adjoint of the pre-smoother).
        let post = if self.symmetric { [1, 0] } else { [0, 1] };
        let coef = &self.coefficients[k][l];
        for _ in 0..self.sweeps {
            smooth(&mut self.levels[l], coef, post);
        }
    }
}

/// Conjugate gradients on the coarsest level for A p = f with A = −∇²_h + σ
/// (symmetric positive semi-definite; without σ, f is given zero mean, so CG stays
/// in the range of A).
fn coarse_solve(l: &mut Level, coef: &[f32]) {
    let n = l.n;
    let len = l.p.len();
    let apply = |x: &[f64], out: &mut [f64]| {
        for k in 0..n[2] {
            for j in 0..n[1] {
                l.stencil.row(j, k, 0, 1, |_, m, nb| {
                    let s: f64 = nb.iter().map(|&q| x[q]).sum();
                    out[m] = (diagonal(coef, m) * x[m] - s) / l.h2;
                });
            }
        }
    };
    let mean = if coef.is_empty() {
        l.f.iter().sum::<f64>() / len as f64
    } else {
        0.0
    };
    let b: Vec<f64> = l.f.iter().map(|x| x - mean).collect();
    let mut x = vec![0.0; len];
    let mut r = b.clone();
    let mut d = r.clone();
    let mut ad = vec![0.0; len];
    let dot = |a: &[f64], b: &[f64]| a.iter().zip(b).map(|(x, y)| x * y).sum::<f64>();
    let mut rr = dot(&r, &r);
    let stop = 1e-20 * rr;
    for _ in 0..(10 * (n[0] + n[1] + n[2])).max(50) {
        if rr <= stop || rr == 0.0 {
            break;
        }
        apply(&d, &mut ad);
        let alpha = rr / dot(&d, &ad);
        for m in 0..len {
            x[m] += alpha * d[m];
            r[m] -= alpha * ad[m];
        }
        let rr_new = dot(&r, &r);
        let beta = rr_new / rr;
        rr = rr_new;
        for m in 0..len {
            d[m] = r[m] + beta * d[m];
        }
    }
    l.p.copy_from_slice(&x);
}

/// One red–black Gauss–Seidel sweep, colours in the given order.
fn smooth(l: &mut Level, coef: &[f32], order: [usize; 2]) {
    let n = l.n;
    for colour in order {
        // Cells of one colour depend only on the other colour, which nobody writes
        // during this colour's sweep.
        let p_ptr = SharedMut(l.p.as_mut_ptr());
        let (f, stencil) = (&l.f, &l.stencil);
        let h2 = l.h2;
        let update = |k: usize| {
            let p_ptr = &p_ptr;
            // SAFETY: element-wise raw access only (no shared slice over memory that
            // other threads write): within one colour every write touches a distinct
            // cell of that colour, and every read a cell of the other colour, which no
            // thread writes during this sweep (an odd periodic z-axis, whose end
            // planes are same-colour neighbours, is swept by one thread in
            // order). All indices are < plane · n[2].
            let read = |m: usize| unsafe { *p_ptr.0.add(m) };
            // The six neighbours summed in stencil order, ghosts included.
            let all_six = |nb: &[usize; 6]| {
                read(nb[0]) + read(nb[1]) + read(nb[2]) + read(nb[3]) + read(nb[4]) + read(nb[5])
            };
            for j in 0..n[1] {
                let i0 = (j + k + colour) % 2;
                if stencil.periodic {
                    stencil.row(j, k, i0, 2, |_, m, nb| {
                        let s = all_six(&nb);
                        let v = (s + h2 * f[m]) * inverse_diagonal(coef, m);
                        unsafe { *p_ptr.0.add(m) = v };
                    });
                } else {
                    // Away from the closed walls all six neighbours are real:
                    // the same sum and quotient as below with c = 6, without
                    // looking for ghosts (bit for bit: 0 + x = x).
                    let inner = stencil.row_inside(j, k);
                    let last = n[0] - 1;
                    stencil.row(j, k, i0, 2, |i, m, nb| {
                        let v = if inner && i > 0 && i < last {
                            let s = all_six(&nb);
                            (s + h2 * f[m]) / diagonal(coef, m)
                        } else {
                            // Ghost entries (q = m) are excluded: exact Gauss–Seidel.
                            let s: f64 =
                                nb.iter().map(|&q| if q == m { 0.0 } else { read(q) }).sum();
                            let c = real_neighbours(m, &nb);
                            // c real neighbours + h²σ = c − 6 + (6 + h²σ).
                            (s + h2 * f[m]) / (c - 6.0 + diagonal(coef, m))
                        };
                        unsafe { *p_ptr.0.add(m) = v };
                    });
                }
            }
        };
        // An odd periodic z-axis is not two-coloured: its first and last
        // planes are neighbours of the same colour, and they must be updated
        // in a fixed order (a race between threads otherwise).
        if stencil.wraps_z() && n[2] % 2 == 1 {
            (0..n[2]).for_each(update);
        } else {
            (0..n[2]).into_par_iter().for_each(update);
        }
    }
}

struct SharedMut(*mut f64);
unsafe impl Sync for SharedMut {}
unsafe impl Send for SharedMut {}

/// r = f + ∇²p − σ p; returns ‖r‖₂.
fn residual(l: &mut Level, coef: &[f32]) -> f64 {
    let n = l.n;
    let plane = n[0] * n[1];
    let (p, f, h2) = (&l.p, &l.f, l.h2);
    let stencil = &l.stencil;
    let sums: Vec<f64> =
        l.r.par_chunks_mut(plane)
            .enumerate()
            .map(|(k, r)| {
                let mut s2 = 0.0;
                for j in 0..n[1] {
                    stencil.row(j, k, 0, 1, |i, m, nb| {
                        let s: f64 = nb.iter().map(|&q| p[q]).sum();
                        let v = f[m] + (s - diagonal(coef, m) * p[m]) / h2;
                        r[i + n[0] * j] = v;
                        s2 += v * v;
                    });
                }
                s2
            })
            .collect();
    sums.iter().sum::<f64>().sqrt()
}

/// Fine cells that receive coarse cell `c` in the 1D prolongation, with their
/// weights: the transpose of [`prolong_add`]'s (¾, ¼) rule; each set sums to 2.
fn restriction_stencil(c: usize, nf: usize, b: Boundary) -> [(usize, f64); 4] {
    if nf == 1 {
        // A flat axis: the one cell, with the same total weight 2.
        return [(0, 0.5); 4];
    }
    let x = 2 * c;
    match b {
        Boundary::Periodic => [
            ((x + nf - 1) % nf, 0.25),
            (x, 0.75),
            (x + 1, 0.75),
            ((x + 2) % nf, 0.25),
        ],
        // At a closed wall the outermost fine cell takes the coarse cell's full weight.
        Boundary::Closed => {
            let lo = if x == 0 { (x, 0.25) } else { (x - 1, 0.25) };
            let hi = if x + 2 >= nf {
                (x + 1, 0.25)
            } else {
                (x + 2, 0.25)
            };
            [lo, (x, 0.75), (x + 1, 0.75), hi]
        }
    }
}

/// Offsets of the fine children of a coarse cell for coarsening `ratio` (1 or
/// 2 per axis).
fn children(ratio: [usize; 3]) -> Vec<(usize, usize, usize)> {
    let mut v = Vec::with_capacity(8);
    for dk in 0..ratio[2] {
        for dj in 0..ratio[1] {
            for di in 0..ratio[0] {
                v.push((di, dj, dk));
            }
        }
    }
    v
}

/// Coarse right-hand side = mean of the fine residuals of the children (8, or
/// 4 with a flat axis).
fn restrict_average(fine: &Level, coarse: &mut Level) {
    let (nf, nc) = (fine.n, coarse.n);
    let ratio = [0, 1, 2].map(|a| nf[a] / nc[a]);
    let children = children(ratio);
    let w = 1.0 / children.len() as f64;
    let plane = nc[0] * nc[1];
    coarse
        .f
        .par_chunks_mut(plane)
        .enumerate()
        .for_each(|(k, f)| {
            for j in 0..nc[1] {
                for i in 0..nc[0] {
                    let mut s = 0.0;
                    for &(di, dj, dk) in &children {
                        s += fine.r
                            [idx(nf, ratio[0] * i + di, ratio[1] * j + dj, ratio[2] * k + dk)];
                    }
                    f[i + nc[0] * j] = w * s;
                }
            }
        });
}

/// Coarse right-hand side = full weighting of the fine residual, Pᵀ r / 8.
fn restrict_full_weighting(fine: &Level, coarse: &mut Level, bc: [Boundary; 3]) {
    let (nf, nc) = (fine.n, coarse.n);
    let plane = nc[0] * nc[1];
    coarse
        .f
        .par_chunks_mut(plane)
        .enumerate()
        .for_each(|(k, f)| {
            let sk = restriction_stencil(k, nf[2], bc[2]);
            for j in 0..nc[1] {
                let sj = restriction_stencil(j, nf[1], bc[1]);
                for i in 0..nc[0] {
                    let si = restriction_stencil(i, nf[0], bc[0]);
                    let mut s = 0.0;
                    for &(kk, wk) in &sk {
                        for &(jj, wj) in &sj {
                            let row = idx(nf, 0, jj, kk);
                            for &(ii, wi) in &si {
                                s += wk * wj * wi * fine.r[row + ii];
                            }
                        }
                    }
                    f[i + nc[0] * j] = 0.125 * s;
                }
            }
        });
}

/// Fine p += trilinear interpolation of the coarse correction (weights ¾ and ¼ per
/// axis from the two nearest coarse cells; at a closed wall the nearer one is used).
fn prolong_add(coarse: &Level, fine: &mut Level, bc: [Boundary; 3]) {
    let (nf, nc) = (fine.n, coarse.n);
    let plane = nf[0] * nf[1];
    let cp = &coarse.p;
    fine.p.par_chunks_mut(plane).enumerate().for_each(|(k, p)| {
        let pair = |x: usize, n: usize, b: Boundary| -> (usize, usize) {
            let c = x / 2;
            let other = if x.is_multiple_of(2) {
                step(c, n, false, b)
            } else {
                step(c, n, true, b)
            };
            (c, other.unwrap_or(c))
        };
        let (kc, ko) = pair(k, nc[2], bc[2]);
        for j in 0..nf[1] {
            let (jc, jo) = pair(j, nc[1], bc[1]);
            for i in 0..nf[0] {
                let (ic, io) = pair(i, nc[0], bc[0]);
                let mut v = 0.0;
                for (wk, kk) in [(0.75, kc), (0.25, ko)] {
                    for (wj, jj) in [(0.75, jc), (0.25, jo)] {
                        for (wi, ii) in [(0.75, ic), (0.25, io)] {
                            v += wk * wj * wi * cp[idx(nc, ii, jj, kk)];
                        }
                    }
                }
                p[i + nf[0] * j] += v;
            }
        }
    });
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::TAU;

    /// −∇²p = 3 (2π)² sin 2πx sin 2πy sin 2πz on the periodic unit cube has
    /// p = sin 2πx sin 2πy sin 2πz. The 7-point scheme is second order: the error
    /// falls 4× per refinement (±10 %). The multigrid must converge at a rate that
    /// does not depend on the grid: cycles to 1e-10 differ by at most 1 between
    /// 32³ and 64³, and each cycle reduces the residual at least 5×.
    #[test]
    fn periodic_manufactured_solution_converges_at_second_order_with_grid_independent_cycles() {
        let mut errors = Vec::new();
        let mut cycles = Vec::new();
        for n in [32usize, 64] {
            let h = 1.0 / n as f64;
            let at = |i: usize| (i as f64 + 0.5) * h;
            let mut f = vec![0.0; n * n * n];
            let mut exact = vec![0.0; n * n * n];
            for k in 0..n {
                for j in 0..n {
                    for i in 0..n {
                        let s = (TAU * at(i)).sin() * (TAU * at(j)).sin() * (TAU * at(k)).sin();
                        exact[idx([n; 3], i, j, k)] = s;
                        f[idx([n; 3], i, j, k)] = 3.0 * TAU * TAU * s;
                    }
                }
            }
            let mut mg = Multigrid::new([n; 3], h, [Boundary::Periodic; 3]);
            let mut p = vec![0.0; n * n * n];
            let info = mg.solve(&f, &mut p, &MgParams::default());
            assert!(info.converged, "{n}: {info:?}");
            assert!(info.last_factor < 0.2, "{n}: {info:?}");
            let err = p
                .iter()
                .zip(&exact)
                .map(|(a, b)| (a - b).abs())
                .fold(0.0, f64::max);
            eprintln!(
                "multigrid {n}³: {} cycles, last factor {:.3}, max error {err:.3e}",
                info.cycles, info.last_factor
            );
            errors.push(err);
            cycles.push(info.cycles);
        }
        let ratio = errors[0] / errors[1];
        assert!((3.6..4.4).contains(&ratio), "error ratio {ratio}");
        assert!(cycles[1] <= cycles[0] + 1, "cycles {cycles:?}");
    }

    /// A 2D problem on a one-cell-thick grid (x, z; y flat): −∇²p = 2 (2π)²
    /// sin 2πx sin 2πz. The hierarchy coarsens in the plane only; second order
    /// (error ratio 4 ± 10 %), cycles to 1e-10 differ by at most 1 between 64²
    /// and 128² and each cycle reduces the residual at least 4× (measured 0.19).
    #[test]
    fn flat_axis_two_dimensional_problem_coarsens_in_its_plane() {
        let mut errors = Vec::new();
        let mut cycles = Vec::new();
        for n in [64usize, 128] {
            let h = 1.0 / n as f64;
            let dims = [n, 1, n];
            let at = |i: usize| (i as f64 + 0.5) * h;
            let mut f = vec![0.0; n * n];
            let mut exact = vec![0.0; n * n];
            for k in 0..n {
                for i in 0..n {
                    let s = (TAU * at(i)).sin() * (TAU * at(k)).sin();
                    exact[idx(dims, i, 0, k)] = s;
                    f[idx(dims, i, 0, k)] = 2.0 * TAU * TAU * s;
                }
            }
            let mut mg = Multigrid::new(dims, h, [Boundary::Periodic; 3]);
            assert!(mg.levels.len() >= 4, "{} levels", mg.levels.len());
            let mut p = vec![0.0; n * n];
            let info = mg.solve(&f, &mut p, &MgParams::default());
            assert!(info.converged && info.last_factor < 0.25, "{n}: {info:?}");
            let err = p
                .iter()
                .zip(&exact)
                .map(|(a, b)| (a - b).abs())
                .fold(0.0, f64::max);
            eprintln!(
                "multigrid {n}² (flat y): {} cycles, last factor {:.3}, max error {err:.3e}",
                info.cycles, info.last_factor
            );
            errors.push(err);
            cycles.push(info.cycles);
        }
        let ratio = errors[0] / errors[1];
        assert!((3.6..4.4).contains(&ratio), "error ratio {ratio}");
        assert!(cycles[1] <= cycles[0] + 1, "cycles {cycles:?}");
    }

    /// Closed (Neumann) walls in z, periodic in x and y: p = cos(πz) with
    /// −∇²p = π² cos(πz) satisfies ∂p/∂z = 0 at z = 0 and 1; second order again.
    #[test]
    fn closed_walls_manufactured_solution() {
        let mut errors = Vec::new();
        for n in [32usize, 64] {
            let h = 1.0 / n as f64;
            let dims = [8, 8, n];
            let len = 64 * n;
            let mut f = vec![0.0; len];
            let mut exact = vec![0.0; len];
            for k in 0..n {
                let z = (k as f64 + 0.5) * h;
                for m in 0..64 {
                    f[m + 64 * k] = std::f64::consts::PI.powi(2) * (std::f64::consts::PI * z).cos();
                    exact[m + 64 * k] = (std::f64::consts::PI * z).cos();
                }
            }
            let mut mg = Multigrid::new(
                dims,
                h,
                [Boundary::Periodic, Boundary::Periodic, Boundary::Closed],
            );
            let mut p = vec![0.0; len];
            let info = mg.solve(&f, &mut p, &MgParams::default());
            assert!(info.converged, "{info:?}");
            let err = p
                .iter()
                .zip(&exact)
                .map(|(a, b)| (a - b).abs())
                .fold(0.0, f64::max);
            errors.push(err);
        }
        let ratio = errors[0] / errors[1];
        assert!(
            (3.5..4.5).contains(&ratio),
            "error ratio {ratio} ({errors:?})"
        );
    }
}
