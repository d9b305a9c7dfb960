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
//! work to a given tolerance is O(N). The coarsest level is solved by
//! Jacobi-preconditioned conjugate gradients to a 1e-10 relative residual
//! (the solid faces' penalty makes its diagonal vary a thousandfold); grids
//! whose dimensions carry many factors of two coarsen deepest and solve
//! fastest.
//!
//! Red–black sweeps update one colour in parallel over z-planes; within a colour
//! the updates are independent, so the result does not depend on the thread count.
//! The two sweeps of each side of the cycle go in one pass over the planes
//! (a wavefront, [`wavefront`]), the post-sweeps with the prolongation of
//! the coarse correction in front: one stream of the level for what were
//! three, with every cell's arithmetic that of the passes one after another.
//!
//! Storage: every level keeps its z-planes and y-rows in natural order but
//! splits each x-row into its even-x cells followed by its odd-x cells
//! ([`place`]). The cells of one colour in a row are then one contiguous run
//! whose x-neighbours are the other half of the row (shifted by at most one)
//! and whose y- and z-neighbours are the same half of the neighbouring rows,
//! so the sweeps and the residual stream contiguous slices (vector loads, half
//! the bytes of a stride-2 sweep over natural storage). Callers see natural
//! order: the hierarchy converts on the way in and out. Every cell's
//! arithmetic, and every sum's order, is that of the natural storage, bit for
//! bit. No level stores its residual: the restriction computes it plane by
//! plane as it sums it onto the coarse grid (8 bytes per cell and one write
//! and read of r less per level and cycle).

use super::geometry::is_solid_face;
use super::stencil::Stencil;
use crate::numerics::{dot_run, Stored};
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

/// One level's fields, stored as `S` (f64, or f32 under the Stokes solver's
/// f32 storage); every sum and product is f64.
#[derive(Clone, Debug)]
struct Level<S> {
    n: [usize; 3],
    h2: f64,
    p: Vec<S>,
    f: Vec<S>,
    /// The residual planes of the finer level while it is restricted onto
    /// this one ([`restrict_by_blocks`]); empty until the first cycle.
    scratch: Vec<f64>,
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

/// 6 + h²σ of a face with viscous diagonal d: d, or `solid` for a solid face.
#[inline(always)]
fn face_diagonal(d: f32, solid: f64) -> f64 {
    if is_solid_face(d) {
        solid
    } else {
        d as f64
    }
}

/// Number of real neighbours of cell m (mirror ghosts at closed walls point to m).
#[inline(always)]
fn real_neighbours(m: usize, nb: &[usize; 6]) -> f64 {
    nb.iter().filter(|&&q| q != m).count() as f64
}

/// A multigrid hierarchy for one grid shape (scratch memory; reusable across solves).
#[derive(Clone, Debug)]
pub struct Multigrid<S = f64> {
    /// Scratch memory per level, shared by all the equations of the hierarchy.
    levels: Vec<Level<S>>,
    /// Per equation, its coefficients per level (one empty set: Poisson).
    coefficients: Vec<Vec<Coefficients>>,
    /// Per equation of [`Self::with_face_diagonals`], 6 + h²σ of a solid
    /// face: its finest level's coefficients are not kept but made from the
    /// diagonal lent to each cycle.
    solid: Vec<Option<f64>>,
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

/// Where cell x = i of a row of `n0` cells is stored within the row: the
/// even-x cells first, then the odd-x cells.
#[inline(always)]
fn place(i: usize, n0: usize) -> usize {
    if i.is_multiple_of(2) {
        i / 2
    } else {
        n0.div_ceil(2) + i / 2
    }
}

/// Copies a natural-order field into split storage (`to_split`) or back,
/// converting each value; in parallel over z-planes.
fn permute_rows<S: Copy + Sync, D: Send>(
    n: [usize; 3],
    src: &[S],
    dst: &mut [D],
    to_split: bool,
    convert: impl Fn(S) -> D + Sync,
) {
    let (n0, plane) = (n[0], n[0] * n[1]);
    dst.par_chunks_mut(plane)
        .zip(src.par_chunks(plane))
        .for_each(|(d, s)| {
            for (d, s) in d.chunks_mut(n0).zip(s.chunks(n0)) {
                permute_row(s, d, to_split, &convert);
            }
        });
}

/// [`permute_rows`] for one row.
#[inline(always)]
fn permute_row<S: Copy, D>(s: &[S], d: &mut [D], to_split: bool, convert: &impl Fn(S) -> D) {
    let half = s.len().div_ceil(2);
    if to_split {
        let (even, odd) = d.split_at_mut(half);
        let pairs = s.chunks_exact(2);
        if let [last] = pairs.remainder() {
            even[half - 1] = convert(*last);
        }
        for ((e, o), x) in even.iter_mut().zip(odd.iter_mut()).zip(pairs) {
            (*e, *o) = (convert(x[0]), convert(x[1]));
        }
    } else {
        let (even, odd) = s.split_at(half);
        let mut pairs = d.chunks_exact_mut(2);
        for ((e, o), x) in even.iter().zip(odd).zip(&mut pairs) {
            (x[0], x[1]) = (convert(*e), convert(*o));
        }
        if let [last] = pairs.into_remainder() {
            *last = convert(even[half - 1]);
        }
    }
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

impl Multigrid<f64> {
    /// Builds the hierarchy for an `n` grid of spacing `h` (m) with the given boundaries.
    pub fn new(n: [usize; 3], h: f64, bc: [Boundary; 3]) -> Self {
        let mut mg = Self::with_sigmas(n, h, bc, vec![Vec::new()]);
        mg.symmetric = false;
        mg
    }

    /// One V-cycle from a zero guess: z ≈ A⁻¹ r, a symmetric positive-definite
    /// approximation of the inverse (the preconditioner of the Stokes solver).
    pub fn precondition(&mut self, r: &[f64], z: &mut [f64]) {
        self.precondition_with(0, r, z);
    }

    /// Solves −∇²p = f; `p` holds the initial guess and receives the solution.
    pub fn solve(&mut self, f: &[f64], p: &mut [f64], params: &MgParams) -> MgInfo {
        // Periodic and closed boundaries only: the constant is free, so f must have
        // zero mean (its mean is the part no p can produce).
        let singular = self.coefficients[0][0].is_empty();
        let top = &mut self.levels[0];
        // Sums in order, one term after another (serial: the transient
        // solvers' results are those of this order, bit for bit).
        let mean_of = |x: &[f64]| x.iter().sum::<f64>() / x.len() as f64;
        let mean = if singular { mean_of(f) } else { 0.0 };
        let centred = |x: f64| if singular { x - mean } else { x };
        permute_rows(top.n, f, &mut top.f, true, centred);
        permute_rows(top.n, p, &mut top.p, true, |x| x);
        let norm = f
            .iter()
            .map(|&x| centred(x) * centred(x))
            .sum::<f64>()
            .sqrt();
        let norm_f = norm.max(f64::MIN_POSITIVE);
        let mut info = MgInfo {
            cycles: 0,
            rel_residual: f64::INFINITY,
            last_factor: f64::NAN,
            converged: false,
        };
        // From a zero guess the residual is f itself (no residual pass).
        let mut prev = if p.par_iter().all(|&x| x == 0.0) {
            norm / norm_f
        } else {
            residual_norm(&self.levels[0], &self.coefficients[0][0]) / norm_f
        };
        info.rel_residual = prev;
        if prev <= params.rel_tolerance {
            info.converged = true;
        }
        while !info.converged && info.cycles < params.max_cycles {
            self.v_cycle(0, 0);
            info.cycles += 1;
            let r = residual_norm(&self.levels[0], &self.coefficients[0][0]) / norm_f;
            info.last_factor = r / prev;
            info.rel_residual = r;
            prev = r;
            info.converged = r <= params.rel_tolerance;
        }
        let top = &self.levels[0];
        permute_rows(top.n, &top.p, p, false, |x| x);
        if singular {
            let mean = mean_of(p);
            p.par_iter_mut().for_each(|x| *x -= mean);
        }
        info
    }
}

impl<S: Stored> Multigrid<S> {
    /// One hierarchy for several equations −∇²p + σ_k p = f on the same grid,
    /// σ_k ≥ 0 per cell (1/m²; an empty σ_k: none)
    /// (the velocity components of the Stokes preconditioner): they share the
    /// scratch memory (fields stored as `S`), each keeps its σ_k in f32 on
    /// every level.
    /// [`Self::precondition_with`] picks the equation.
    pub fn with_sigmas(n: [usize; 3], h: f64, bc: [Boundary; 3], sigmas: Vec<Vec<f64>>) -> Self {
        let solid = vec![None; sigmas.len()];
        Self::build(n, h, bc, sigmas, solid)
    }

    /// The hierarchy of the velocity components of a periodic face grid (the
    /// Stokes preconditioner): equation k has 6 + h²σ = `diagonals[k]` (the
    /// viscous diagonal, [`super::geometry::FaceGeometry::diagonal`]) on its
    /// fluid faces and 6 + `solid_penalty` on its solid ones. The finest level
    /// makes its coefficients from the diagonal lent to
    /// [`Self::precondition_faces`], in a buffer the caller lends as well
    /// (one for all the equations, and for whatever else it does between
    /// cycles), instead of keeping them per equation.
    pub fn with_face_diagonals(
        n: [usize; 3],
        h: f64,
        diagonals: &[&[f32]],
        solid_penalty: f64,
    ) -> Self {
        let solid = 6.0 + solid_penalty;
        let sigmas = diagonals
            .iter()
            .map(|d| {
                d.iter()
                    .map(|&d| (face_diagonal(d, solid) - 6.0) / (h * h))
                    .collect()
            })
            .collect();
        let solid = vec![Some(solid); diagonals.len()];
        Self::build(n, h, [Boundary::Periodic; 3], sigmas, solid)
    }

    fn build(
        n: [usize; 3],
        h: f64,
        bc: [Boundary; 3],
        sigmas: Vec<Vec<f64>>,
        solid: Vec<Option<f64>>,
    ) -> Self {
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
            for ((coef, sigma), solid) in coefficients.iter_mut().zip(&sigmas).zip(&solid) {
                if levels.is_empty() && solid.is_some() {
                    // Made from the lent diagonal.
                    coef.push(Vec::new());
                    continue;
                }
                let mut c = vec![0.0f32; sigma.len()];
                permute_rows(n, sigma, &mut c, true, |s| (1.0 / (6.0 + h * h * s)) as f32);
                coef.push(c);
            }
            levels.push(Level {
                n,
                h2: h * h,
                p: vec![S::default(); len],
                f: vec![S::default(); len],
                scratch: Vec::new(),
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
            solid,
            bc,
            symmetric: true,
            sweeps: 2,
        }
    }

    /// [`Multigrid::precondition`] for equation `k` of [`Self::with_sigmas`].
    pub fn precondition_with<T: Stored>(&mut self, k: usize, r: &[T], z: &mut [T]) {
        assert!(
            self.solid[k].is_none(),
            "equation {k} is one of face diagonals: precondition_faces"
        );
        self.cycle_from_zero(k, r, z);
    }

    /// z = scale · M r for equation `k` of [`Self::with_face_diagonals`],
    /// whose viscous diagonal is `diagonal`: one V-cycle from a zero guess
    /// ([`Multigrid::precondition`]), zero on the solid faces, which are no
    /// unknowns (written in the pass that takes the cycle's result out of
    /// split storage). `work` holds the finest level's coefficients during
    /// the cycle (resized to one f32 per cell; its values are overwritten).
    /// Returns ⟨r, z⟩, summed in that pass in a fixed order.
    pub fn precondition_faces<T: Stored>(
        &mut self,
        k: usize,
        diagonal: &[f32],
        work: &mut Vec<f32>,
        scale: f64,
        r: &[T],
        z: &mut [T],
    ) -> f64 {
        let n = self.levels[0].n;
        let solid = self.solid[k].expect("an equation of face diagonals");
        assert_eq!(diagonal.len(), n[0] * n[1] * n[2], "one diagonal per face");
        work.resize(diagonal.len(), 0.0);
        // 1/d in f32 is the f64 quotient rounded to f32, bit for bit (double
        // rounding is exact for a quotient of f32 values: 53 ≥ 2·24 + 2
        // bits), at the f32 divider's rate; d and the solid diagonal are f32
        // values.
        debug_assert_eq!(solid as f32 as f64, solid);
        permute_rows(n, diagonal, work, true, |d| {
            1.0 / face_diagonal(d, solid) as f32
        });
        std::mem::swap(&mut self.coefficients[k][0], work);
        self.cycle(k, r);
        std::mem::swap(&mut self.coefficients[k][0], work);
        let top = &self.levels[0];
        let (n0, plane) = (n[0], n[0] * n[1]);
        let sums: Vec<f64> = z
            .par_chunks_mut(plane)
            .zip(top.p.par_chunks(plane))
            .zip(diagonal.par_chunks(plane))
            .zip(r.par_chunks(plane))
            .map(|(((z, p), d), r)| {
                let rows = z.chunks_mut(n0).zip(p.chunks(n0)).zip(d.chunks(n0));
                let mut sum = 0.0;
                for (((z, p), d), r) in rows.zip(r.chunks(n0)) {
                    permute_row(p, z, false, &|x: S| T::put(scale * x.get()));
                    for (z, &d) in z.iter_mut().zip(d) {
                        if is_solid_face(d) {
                            *z = T::put(0.0);
                        }
                    }
                    sum += dot_run(r, z);
                }
                sum
            })
            .collect();
        sums.iter().sum()
    }

    /// One V-cycle of equation `k` from a zero guess.
    fn cycle_from_zero<T: Stored>(&mut self, k: usize, r: &[T], z: &mut [T]) {
        self.cycle(k, r);
        let top = &self.levels[0];
        permute_rows(top.n, &top.p, z, false, |x| T::put(x.get()));
    }

    /// One V-cycle of equation `k` from a zero guess, its result left in the
    /// finest level's p (split storage).
    fn cycle<T: Stored>(&mut self, k: usize, r: &[T]) {
        let top = &mut self.levels[0];
        permute_rows(top.n, r, &mut top.f, true, |x| S::put(x.get()));
        top.p.fill(S::default());
        self.v_cycle(k, 0);
    }

    /// Number of levels.
    pub fn depth(&self) -> usize {
        self.levels.len()
    }

    /// A V-cycle of equation `k` from level `l` down.
    fn v_cycle(&mut self, k: usize, l: usize) {
        let bc = self.bc;
        let coef = &self.coefficients[k][l];
        if l + 1 == self.levels.len() {
            coarse_solve(&mut self.levels[l], coef);
            return;
        }
        smooth(&mut self.levels[l], coef, [0, 1], self.sweeps, None);
        let (fine, coarse) = self.levels.split_at_mut(l + 1);
        let (fine, coarse) = (&fine[l], &mut coarse[0]);
        if self.symmetric {
            restrict_full_weighting(fine, coef, coarse, bc);
        } else {
            restrict_average(fine, coef, coarse);
        }
        coarse.p.fill(S::default());
        self.v_cycle(k, l + 1);
        // The coarse correction, prolonged plane by plane in the pass of the
        // post-smoothing; the symmetric cycle sweeps the colours in reverse
        // order after it (the adjoint of the pre-smoother).
        let (fine, coarse) = self.levels.split_at_mut(l + 1);
        let (fine, coarse) = (&mut fine[l], &coarse[0]);
        let nf = fine.n;
        let prolong = |k: usize, p: &mut [S]| prolong_plane(coarse, nf, bc, k, p);
        let post = if self.symmetric { [1, 0] } else { [0, 1] };
        let coef = &self.coefficients[k][l];
        smooth(fine, coef, post, self.sweeps, Some(&prolong));
    }
}

/// Jacobi-preconditioned conjugate gradients on the coarsest level for
/// A p = f with A = −∇²_h + σ (symmetric positive semi-definite; without σ,
/// f is given zero mean and the preconditioner is a constant, so CG stays in
/// the range of A).
fn coarse_solve<S: Stored>(l: &mut Level<S>, coef: &[f32]) {
    let n = l.n;
    let len = l.p.len();
    // In natural order (the coefficients stay in split storage).
    let apply = |x: &[f64], out: &mut [f64]| {
        for k in 0..n[2] {
            for j in 0..n[1] {
                l.stencil.row(j, k, 0, 1, |i, m, nb| {
                    let s: f64 = nb.iter().map(|&q| x[q]).sum();
                    let c = m - i + place(i, n[0]);
                    out[m] = (diagonal(coef, c) * x[m] - s) / l.h2;
                });
            }
        }
    };
    let mut f = vec![0.0; len];
    permute_rows(n, &l.f, &mut f, false, S::get);
    let mean = if coef.is_empty() {
        f.iter().sum::<f64>() / len as f64
    } else {
        0.0
    };
    // r = f − mean, from a zero guess.
    let mut r = f;
    r.iter_mut().for_each(|x| *x -= mean);
    // Jacobi-preconditioned: the solid penalty makes the diagonal vary a
    // thousandfold, which plain CG pays for in iterations.
    let inv_diag: Vec<f64> = (0..len)
        .map(|m| {
            let i = m % n[0];
            l.h2 * inverse_diagonal(coef, m - i + place(i, n[0]))
        })
        .collect();
    let mut x = vec![0.0; len];
    let mut z: Vec<f64> = r.iter().zip(&inv_diag).map(|(r, w)| r * w).collect();
    let mut d = z.clone();
    let mut ad = vec![0.0; len];
    let dot = |a: &[f64], b: &[f64]| a.iter().zip(b).map(|(x, y)| x * y).sum::<f64>();
    let mut rz = dot(&r, &z);
    let mut rr = dot(&r, &r);
    let stop = 1e-20 * rr;
    for _ in 0..(10 * (n[0] + n[1] + n[2])).max(50) {
        if rr <= stop || rz == 0.0 {
            break;
        }
        apply(&d, &mut ad);
        let alpha = rz / dot(&d, &ad);
        rr = 0.0;
        for m in 0..len {
            x[m] += alpha * d[m];
            r[m] -= alpha * ad[m];
            z[m] = r[m] * inv_diag[m];
            rr += r[m] * r[m];
        }
        let rz_new = dot(&r, &z);
        let beta = rz_new / rz;
        rz = rz_new;
        for m in 0..len {
            d[m] = z[m] + beta * d[m];
        }
    }
    permute_rows(n, &x, &mut l.p, true, S::put);
}

/// The cells of one x-parity of a row whose two x-neighbours are real and
/// unwrapped: positions `start..start + len` of that half of the row (the end
/// cells are left to the general update).
#[inline(always)]
fn interior_run(parity: usize, n0: usize) -> (usize, usize) {
    if parity == 0 {
        (1, (n0 / 2).saturating_sub(1))
    } else {
        (0, (n0 - 1) / 2)
    }
}

/// Cells of one x-parity in a row of `n0`.
#[inline(always)]
fn half_len(parity: usize, n0: usize) -> usize {
    if parity == 0 {
        n0.div_ceil(2)
    } else {
        n0 / 2
    }
}

/// Cells per block of a run (the stack copy of a row that is its own
/// neighbour across a flat axis).
const BLOCK: usize = 64;

/// `out[t] = cell(t, s_t)` over a run, s_t the sum of the six neighbours in
/// stencil order [−x, +x, −y, +y, −z, +z], left to right as the general
/// update sums them: contiguous slices, so the loop is vectorised. The
/// arithmetic is the storage's own: f64 for f64, f32 (eight lanes) for an
/// f32 hierarchy, whose values are f32 anyway.
#[inline(always)]
fn stencil_run<S: Stored, O: Stored>(out: &mut [O], nb: [&[S]; 6], cell: impl Fn(usize, S) -> S) {
    let n = out.len();
    let [xm, xp, ym, yp, zm, zp] = nb;
    let (xm, xp, ym, yp, zm, zp) = (&xm[..n], &xp[..n], &ym[..n], &yp[..n], &zm[..n], &zp[..n]);
    for t in 0..n {
        let s = xm[t] + xp[t] + ym[t] + yp[t] + zm[t] + zp[t];
        out[t] = O::put(cell(t, s).get());
    }
}

/// Gauss–Seidel over a run of one colour, in place: out[t] = scale(t, s_t +
/// h² f[t]). `rows` are the run's y- and z-neighbours (−y, +y, −z, +z);
/// `None` where a flat axis makes the row its own neighbour, which then
/// reads its values from before the update, as the cell-by-cell sweep does.
#[inline(always)]
fn relax_run<S: Stored>(
    out: &mut [S],
    x: [&[S]; 2],
    rows: [Option<&[S]>; 4],
    f: &[S],
    h2: S,
    scale: impl Fn(usize, S) -> S,
) {
    let len = out.len();
    let flat = rows.iter().any(Option::is_none);
    let mut copy = [S::default(); BLOCK];
    let mut t0 = 0;
    while t0 < len {
        let b = BLOCK.min(len - t0);
        let block = t0..t0 + b;
        if flat {
            copy[..b].copy_from_slice(&out[block.clone()]);
        }
        let row = |q: usize| match rows[q] {
            Some(r) => &r[block.clone()],
            None => &copy[..b],
        };
        let nb = [
            &x[0][block.clone()],
            &x[1][block.clone()],
            row(0),
            row(1),
            row(2),
            row(3),
        ];
        let fb = &f[block.clone()];
        stencil_run(&mut out[block], nb, |t, s| scale(t0 + t, s + h2 * fb[t]));
        t0 += b;
    }
}

/// A stage of a [`wavefront`] pass that works on one plane, given its index
/// and its values.
type PlaneStage<'a, S> = dyn Fn(usize, &mut [S]) + Sync + 'a;

/// `sweeps` red–black Gauss–Seidel sweeps, colours in the given order, in
/// one [`wavefront`] pass over the planes: stage q of plane k is one colour
/// of one sweep, which reads the other colour of planes k − 1 … k + 1. With
/// `first`, `first(k, plane k)` runs on each plane before its sweeps (the
/// coarse-grid correction: the prolongation, in the same pass), and the
/// result is that of `first` on every plane and then the sweeps one after
/// another, bit for bit, for any thread count.
fn smooth<S: Stored>(
    l: &mut Level<S>,
    coef: &[f32],
    order: [usize; 2],
    sweeps: usize,
    first: Option<&PlaneStage<'_, S>>,
) {
    let n = l.n;
    let (n0, he) = (n[0], n[0].div_ceil(2));
    {
        let p_ptr = SharedMut(l.p.as_mut_ptr());
        let (f, stencil) = (&l.f, &l.stencil);
        let h2 = l.h2;
        let update = |k: usize, colour: usize| {
            let p_ptr = &p_ptr;
            // SAFETY: element-wise raw access and slices over disjoint memory only.
            // Every write touches a cell of the colour being updated in plane k;
            // every read a cell of the other colour in planes k − 1 … k + 1
            // (or the cell itself across a flat axis), which no thread writes
            // at the same time: in the first phase below a block writes
            // planes k0 … k1 − 1 and reads k0 − 1 … k1, but at its ends only
            // stage 0 runs, which writes one colour and reads the other,
            // which no stage of the first phase writes there; in the second
            // a boundary's stages write planes s − Q + 1 … s + Q − 2 and read
            // one plane more each way, and blocks of 2Q − 1 planes or more
            // keep two boundaries that far apart. An odd periodic z-axis,
            // whose end planes are same-colour neighbours, runs serially.
            // A run's own cells are the one mutable slice; its x-neighbours (the
            // other half of its row) and its y- and z-neighbours (the same half
            // of the neighbouring rows, which hold the other colour) are shared
            // slices; a row that is its own neighbour (a flat axis) is not
            // sliced twice. All indices are < plane · n[2].
            let read = |m: usize| unsafe { (*p_ptr.0.add(m)).get() };
            let slice = |at: usize, len: usize| unsafe {
                std::slice::from_raw_parts(p_ptr.0.add(at) as *const S, len)
            };
            // The six neighbours summed in stencil order, ghosts included.
            let all_six = |nb: &[usize; 6]| {
                read(nb[0]) + read(nb[1]) + read(nb[2]) + read(nb[3]) + read(nb[4]) + read(nb[5])
            };
            let last = n0 - 1;
            // One cell, any boundary.
            let cell = |inner: bool, i: usize, m: usize, nb: [usize; 6]| {
                let fm = f[m].get();
                let v = if stencil.periodic {
                    (all_six(&nb) + h2 * fm) * inverse_diagonal(coef, m)
                } else if inner && i > 0 && i < last {
                    // Away from the closed walls all six neighbours are real:
                    // the same sum and quotient as below with c = 6, without
                    // looking for ghosts (bit for bit: 0 + x = x).
                    (all_six(&nb) + h2 * fm) / diagonal(coef, m)
                } else {
                    // Ghost entries (q = m) are excluded: exact Gauss–Seidel.
                    let s: f64 = nb.iter().map(|&q| if q == m { 0.0 } else { read(q) }).sum();
                    let c = real_neighbours(m, &nb);
                    // c real neighbours + h²σ = c − 6 + (6 + h²σ).
                    (s + h2 * fm) / (c - 6.0 + diagonal(coef, m))
                };
                unsafe { *p_ptr.0.add(m) = S::put(v) };
            };
            for j in 0..n[1] {
                // The x-parity of this colour's cells in row j.
                let parity = (j + k + colour) % 2;
                let inner = stencil.periodic || stencil.row_inside(j, k);
                let (start, len) = if inner {
                    interior_run(parity, n0)
                } else {
                    (0, 0)
                };
                if len > 0 {
                    let (base, rows) = stencil.row_starts(j, k);
                    let own = base + parity * he + start;
                    let other = base + (1 - parity) * he;
                    let out = unsafe { std::slice::from_raw_parts_mut(p_ptr.0.add(own), len) };
                    let x = [slice(other, len), slice(other + 1, len)];
                    let row =
                        |q: usize| (rows[q] != base).then(|| slice(rows[q] - base + own, len));
                    let rows = [row(0), row(1), row(2), row(3)];
                    let fr = &f[own..own + len];
                    // In the storage's precision (f64: the same operations as
                    // the general update, bit for bit).
                    let (h2s, one) = (S::put(h2), S::put(1.0));
                    let c = |t: usize| S::put(coef[own + t] as f64);
                    match (stencil.periodic, coef.is_empty()) {
                        (true, true) => {
                            let sixth = S::put(1.0 / 6.0);
                            relax_run(out, x, rows, fr, h2s, |_, v| v * sixth)
                        }
                        (true, false) => relax_run(out, x, rows, fr, h2s, |t, v| v * c(t)),
                        (false, true) => {
                            let six = S::put(6.0);
                            relax_run(out, x, rows, fr, h2s, |_, v| v / six)
                        }
                        (false, false) => relax_run(out, x, rows, fr, h2s, |t, v| v / (one / c(t))),
                    }
                }
                for r in (0..start).chain(start + len..half_len(parity, n0)) {
                    stencil.row_mapped(
                        j,
                        k,
                        2 * r + parity,
                        n0,
                        |i| place(i, n0),
                        |i, m, nb| cell(inner, i, m, nb),
                    );
                }
            }
        };
        let plane = n0 * n[1];
        let op = |q: usize, k: usize| match (first, q) {
            (Some(first), 0) => {
                let p_ptr = &p_ptr;
                // SAFETY: plane k alone, which no other stage touches now (the
                // wavefront runs a stage that writes plane k apart from every
                // stage that reads or writes it).
                let p = unsafe { std::slice::from_raw_parts_mut(p_ptr.0.add(k * plane), plane) };
                first(k, p)
            }
            (Some(_), q) => update(k, order[(q - 1) % 2]),
            (None, q) => update(k, order[q % 2]),
        };
        wavefront(
            n[2],
            stencil.wraps_z(),
            2 * sweeps + first.is_some() as usize,
            op,
        );
    }
}

/// Runs `op(q, k)` for the stages q = 0 … Q − 1 of every plane k of a level
/// with `n2` planes: stage q of plane k may read and write planes k − 1 …
/// k + 1 as stage q − 1 left them, and must run before stage q + 1 touches
/// them; stage 0 writes plane k alone, or writes one colour and reads the
/// other (red–black); stages of the same q on different planes must not
/// depend on each other (true of one colour, which reads only the other).
///
/// The pass is a wavefront: at step t, stage q of plane t − q for q = 0, 1,
/// …, all stages of a few neighbouring planes while they are in cache (two
/// sweeps stream the level once instead of twice). The planes are cut into
/// blocks of at least 2Q − 1 planes, in parallel: each block first runs the
/// trapezoid that needs nothing from its neighbours (stage q on its planes
/// k0 + q … k1 − 1 − q; at its ends only stage 0 runs), then, in parallel
/// over the block boundaries s, the stages left around each (stage q on
/// planes s − q … s + q − 1, stage by stage), which write planes s − Q + 1 …
/// s + Q − 2 and read one more each way: blocks of 2Q − 1 planes keep two
/// boundaries apart. Every stage of every plane then sees what the stages
/// one after another over all planes would, whatever the blocks, hence the
/// thread count. A periodic z-axis (`wraps`) too short for one block, or odd
/// (its end planes are neighbours of the same colour, which need a fixed
/// order), runs the stages one after another, serially.
fn wavefront(n2: usize, wraps: bool, stages: usize, op: impl Fn(usize, usize) + Sync) {
    let span = 2 * stages - 1;
    if wraps && (n2 % 2 == 1 || n2 < span) {
        for q in 0..stages {
            for k in 0..n2 {
                op(q, k);
            }
        }
        return;
    }
    let blocks = (2 * rayon::current_num_threads()).min(n2 / span).max(1);
    let start = |b: usize| b * n2 / blocks;
    (0..blocks).into_par_iter().for_each(|b| {
        let (k0, k1) = (start(b), start(b + 1));
        // A closed end of the z-axis is no block boundary.
        let lo = |q: usize| if b == 0 && !wraps { 0 } else { k0 + q };
        let hi = |q: usize| {
            if b + 1 == blocks && !wraps {
                k1 - 1
            } else {
                k1 - 1 - q
            }
        };
        for t in k0..k1 + stages - 1 {
            for q in 0..stages.min(t + 1) {
                let k = t - q;
                if (lo(q)..=hi(q)).contains(&k) {
                    op(q, k);
                }
            }
        }
    });
    let first = if wraps { 0 } else { 1 };
    (first..blocks).into_par_iter().for_each(|b| {
        let s = start(b);
        for q in 1..stages {
            for d in 0..2 * q {
                op(q, (s + n2 + d - q) % n2);
            }
        }
    });
}

struct SharedMut<S>(*mut S);
unsafe impl<S> Sync for SharedMut<S> {}
unsafe impl<S> Send for SharedMut<S> {}

/// r = f + ∇²p − σ p of plane k into `out` (the plane's rows in split
/// order). No level stores r: the restrictions and the norm consume it plane
/// by plane.
fn residual_plane<S: Stored>(l: &Level<S>, coef: &[f32], k: usize, out: &mut [f64]) {
    for (j, row_out) in out.chunks_mut(l.n[0]).enumerate() {
        residual_row(l, coef, j, k, row_out);
    }
}

/// Row j of plane k of [`residual_plane`] into `out` (the row's n0 values in
/// split order).
fn residual_row<S: Stored>(l: &Level<S>, coef: &[f32], j: usize, k: usize, out: &mut [f64]) {
    let n0 = l.n[0];
    let he = n0.div_ceil(2);
    let (p, f, h2) = (&l.p, &l.f, l.h2);
    let stencil = &l.stencil;
    let inner = stencil.periodic || stencil.row_inside(j, k);
    let (base, rows) = stencil.row_starts(j, k);
    for parity in 0..2 {
        let (start, len) = if inner {
            interior_run(parity, n0)
        } else {
            (0, 0)
        };
        if len > 0 {
            let own = base + parity * he + start;
            let other = base + (1 - parity) * he;
            let run = &mut out[own - base..][..len];
            let nb = [
                &p[other..other + len],
                &p[other + 1..other + 1 + len],
                &p[rows[0] - base + own..][..len],
                &p[rows[1] - base + own..][..len],
                &p[rows[2] - base + own..][..len],
                &p[rows[3] - base + own..][..len],
            ];
            let (pc, fc) = (&p[own..own + len], &f[own..own + len]);
            // In the storage's precision, as the smoother.
            let (h2s, one, six) = (S::put(h2), S::put(1.0), S::put(6.0));
            if coef.is_empty() {
                stencil_run(run, nb, |t, s| fc[t] + (s - six * pc[t]) / h2s);
            } else {
                let c = &coef[own..own + len];
                stencil_run(run, nb, |t, s| {
                    fc[t] + (s - (one / S::put(c[t] as f64)) * pc[t]) / h2s
                });
            }
        }
        for q in (0..half_len(parity, n0)).filter(|q| !(start..start + len).contains(q)) {
            stencil.row_mapped(
                j,
                k,
                2 * q + parity,
                n0,
                |i| place(i, n0),
                |_, m, nb| {
                    let s: f64 = nb.iter().map(|&q| p[q].get()).sum();
                    out[m - base] = f[m].get() + (s - diagonal(coef, m) * p[m].get()) / h2;
                },
            );
        }
    }
}

/// ‖r‖₂ of the level, r = f + ∇²p − σ p, each row's squares summed in
/// natural order (even cell c, then odd cell c), rows then planes in order.
fn residual_norm<S: Stored>(l: &Level<S>, coef: &[f32]) -> f64 {
    let n = l.n;
    let (n0, he) = (n[0], n[0].div_ceil(2));
    let squares = |out: &[f64]| {
        let (even, odd) = out.split_at(he);
        let mut s2 = 0.0;
        for (c, e) in even.iter().enumerate() {
            s2 += e * e;
            if let Some(o) = odd.get(c) {
                s2 += o * o;
            }
        }
        s2
    };
    let sums: Vec<f64> = (0..n[2])
        .into_par_iter()
        .map_init(
            || vec![0.0; n0 * n[1]],
            |out, k| {
                residual_plane(l, coef, k, out);
                out.chunks(n0).map(squares).fold(0.0, |s2, r| s2 + r)
            },
        )
        .collect();
    sums.iter().sum::<f64>().sqrt()
}

/// Fine cells that receive coarse cell `c` in the 1D prolongation, with their
/// weights: the transpose of [`prolong_plane`]'s (¾, ¼) rule; each set sums to 2.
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

/// The planes that one block of coarse planes restricts from, each computed
/// once from one fine residual plane while the block needs it and held in
/// scratch memory of the coarse level: at most four at a time (full
/// weighting reads fine planes 2k − 1 … 2k + 2 for coarse plane k, of which
/// plane k + 1 shares two), each `plane` values, with `temp` beside them for
/// the computation of one.
struct ResidualPlanes<'a> {
    held: [Option<usize>; 4],
    store: &'a mut [f64],
    plane: usize,
}

impl<'a> ResidualPlanes<'a> {
    /// Four held planes of `plane` values, then the temporary space, in `store`.
    fn new(store: &'a mut [f64], plane: usize) -> Self {
        ResidualPlanes {
            held: [None; 4],
            store,
            plane,
        }
    }

    /// Makes the planes of fine planes `need` (at most four) available,
    /// computing those not held, `fill(kk, plane of kk, temp)`, over ones no
    /// longer needed.
    fn hold(&mut self, need: &[usize], mut fill: impl FnMut(usize, &mut [f64], &mut [f64])) {
        for &kk in need {
            if self.held.contains(&Some(kk)) {
                continue;
            }
            let slot = (0..4)
                .find(|&s| self.held[s].is_none_or(|t| !need.contains(&t)))
                .expect("at most four planes needed at once");
            let (planes, temp) = self.store.split_at_mut(4 * self.plane);
            fill(kk, &mut planes[slot * self.plane..][..self.plane], temp);
            self.held[slot] = Some(kk);
        }
    }

    /// Row j (of `n0` values) of the held plane of fine plane kk.
    fn row(&self, kk: usize, j: usize, n0: usize) -> &[f64] {
        let slot = self.held.iter().position(|&t| t == Some(kk)).expect("held");
        &self.store[slot * self.plane + n0 * j..][..n0]
    }
}

/// Runs `restrict(k, coarse plane k's f, planes)` over the coarse planes in
/// parallel blocks, each with its [`ResidualPlanes`] of `plane` values and
/// `temp` more in the coarse level's scratch (grown once, kept across
/// cycles). The fine residual is never stored whole, and the values do not
/// depend on the blocks.
fn restrict_by_blocks<S: Stored>(
    coarse: &mut Level<S>,
    plane: usize,
    temp: usize,
    restrict: impl Fn(usize, &mut [S], &mut ResidualPlanes) + Sync,
) {
    let nc = coarse.n;
    let plane_c = nc[0] * nc[1];
    let per_block_store = 4 * plane + temp;
    let blocks = (2 * rayon::current_num_threads()).clamp(1, nc[2]);
    let per_block = nc[2].div_ceil(blocks);
    let blocks = nc[2].div_ceil(per_block);
    if coarse.scratch.len() < blocks * per_block_store {
        coarse.scratch.resize(blocks * per_block_store, 0.0);
    }
    coarse
        .f
        .par_chunks_mut(per_block * plane_c)
        .zip(coarse.scratch.par_chunks_mut(per_block_store))
        .enumerate()
        .for_each(|(block, (planes, store))| {
            let mut residual = ResidualPlanes::new(store, plane);
            for (dk, f) in planes.chunks_mut(plane_c).enumerate() {
                restrict(block * per_block + dk, f, &mut residual);
            }
        });
}

/// Coarse right-hand side = mean of the fine residuals of the children (8, or
/// 4 with a flat axis), summed in the children's order (x fastest). A coarse
/// row accumulates its fine rows: the x-children of coarse cell i are the
/// fine row's even and odd cells i, two contiguous runs.
fn restrict_average<S: Stored>(fine: &Level<S>, coef: &[f32], coarse: &mut Level<S>) {
    let (nf, nc) = (fine.n, coarse.n);
    let ratio = [0, 1, 2].map(|a| nf[a] / nc[a]);
    let w = 1.0 / (ratio[0] * ratio[1] * ratio[2]) as f64;
    let half = nf[0].div_ceil(2);
    restrict_by_blocks(coarse, nf[0] * nf[1], 0, |k, f, residual| {
        let planes = [ratio[2] * k, ratio[2] * k + 1];
        let need = &planes[..ratio[2]];
        residual.hold(need, |kk, out, _| residual_plane(fine, coef, kk, out));
        let mut acc = vec![0.0; nc[0]];
        for j in 0..nc[1] {
            acc.fill(0.0);
            for &kk in need {
                for dj in 0..ratio[1] {
                    let row = residual.row(kk, ratio[1] * j + dj, nf[0]);
                    if ratio[0] == 2 {
                        let (even, odd) = row.split_at(half);
                        for ((a, e), o) in acc.iter_mut().zip(even).zip(odd) {
                            *a += e;
                            *a += o;
                        }
                    } else {
                        acc[0] += row[0];
                    }
                }
            }
            for (i, a) in acc.iter().enumerate() {
                f[place(i, nc[0]) + nc[0] * j] = S::put(w * a);
            }
        }
    });
}

/// Coarse right-hand side = full weighting of the fine residual, Pᵀ r / 8,
/// one axis at a time (the 1D weights of [`restriction_stencil`], ¼ ¾ ¾ ¼):
/// each fine residual row is restricted along x as it is computed, each
/// fine plane's x-restricted rows along y into a coarse-sized plane (held
/// while two coarse planes need it), and four such planes along z: 3.5
/// multiply–adds per fine cell where the 64-term stencil takes 8. Inside a
/// row the x-terms of coarse cell i (fine cells 2i − 1 … 2i + 2) are
/// contiguous runs of the fine row's two halves; the end cells take the
/// general stencil.
fn restrict_full_weighting<S: Stored>(
    fine: &Level<S>,
    coef: &[f32],
    coarse: &mut Level<S>,
    bc: [Boundary; 3],
) {
    let (nf, nc) = (fine.n, coarse.n);
    let half = nf[0].div_ceil(2);
    // Coarse cells whose x-stencil is 2i − 1, 2i, 2i + 1, 2i + 2 unwrapped.
    let inner = if nf[0] > 1 { 1..nc[0] - 1 } else { 0..0 };
    let restrict_row = |row: &[f64], out: &mut [f64]| {
        let r = inner.clone();
        // A flat x-axis has no inner cells (and no run to offset).
        if !r.is_empty() {
            let (even, odd) = row.split_at(half);
            let lanes = out[r.clone()]
                .iter_mut()
                .zip(&odd[r.start - 1..r.end - 1])
                .zip(&even[r.clone()])
                .zip(&odd[r.clone()])
                .zip(&even[r.start + 1..r.end + 1]);
            for ((((a, xm), x0), x1), xp) in lanes {
                *a = 0.25 * xm + 0.75 * x0 + 0.75 * x1 + 0.25 * xp;
            }
        }
        for i in (0..nc[0]).filter(|i| !inner.contains(i)) {
            out[i] = restriction_stencil(i, nf[0], bc[0])
                .iter()
                .map(|&(ii, wi)| wi * row[place(ii, nf[0])])
                .sum();
        }
    };
    // The x- and y-restriction of fine plane kk into `out` (nc0 × nc1, natural x).
    let restrict_plane = |kk: usize, out: &mut [f64], temp: &mut [f64]| {
        let (x_rows, row) = temp.split_at_mut(nc[0] * nf[1]);
        for (jj, x_row) in x_rows.chunks_mut(nc[0]).enumerate() {
            residual_row(fine, coef, jj, kk, &mut row[..nf[0]]);
            restrict_row(&row[..nf[0]], x_row);
        }
        for (j, out) in out.chunks_mut(nc[0]).enumerate() {
            out.fill(0.0);
            for (jj, wj) in restriction_stencil(j, nf[1], bc[1]) {
                let x_row = &x_rows[nc[0] * jj..][..nc[0]];
                out.iter_mut().zip(x_row).for_each(|(o, x)| *o += wj * x);
            }
        }
    };
    let plane = nc[0] * nc[1];
    restrict_by_blocks(coarse, plane, nc[0] * nf[1] + nf[0], |k, f, planes| {
        let sk = restriction_stencil(k, nf[2], bc[2]);
        planes.hold(&sk.map(|(kk, _)| kk), restrict_plane);
        for j in 0..nc[1] {
            let f_row = &mut f[nc[0] * j..][..nc[0]];
            let [(r0, w0), (r1, w1), (r2, w2), (r3, w3)] =
                sk.map(|(kk, wk)| (planes.row(kk, j, nc[0]), 0.125 * wk));
            for i in 0..nc[0] {
                // Natural x in the coarse row's split storage.
                let a = w0 * r0[i] + w1 * r1[i] + w2 * r2[i] + w3 * r3[i];
                f_row[place(i, nc[0])] = S::put(a);
            }
        }
    });
}

/// Plane `k` of fine p (`p`) += trilinear interpolation of the coarse
/// correction (weights ¾ and ¼ per axis from the two nearest coarse cells; at
/// a closed wall the nearer one is used), one axis at a time: per fine row,
/// the two coarse planes of fine plane k along z in its two coarse rows,
/// those along y into one coarse row (copied to natural order), then along x, the
/// fine row's even cells 2c from coarse cells c and c − 1, its odd cells
/// 2c + 1 from c and c + 1 (contiguous runs, the end cells the general
/// rule): 5 multiply–adds per fine cell where the 8-term stencil takes 8.
/// [`smooth`] runs it plane by plane as the first stage of the
/// post-smoothing pass.
fn prolong_plane<S: Stored>(
    coarse: &Level<S>,
    nf: [usize; 3],
    bc: [Boundary; 3],
    k: usize,
    p: &mut [S],
) {
    let nc = coarse.n;
    let (half, plane_c) = (nf[0].div_ceil(2), nc[0] * nc[1]);
    // The two coarse cells of fine cell x along an axis: its parent, and the
    // neighbour on the side of x (the parent again at a closed wall).
    let pair = |x: usize, n: usize, b: Boundary| -> (usize, usize) {
        let c = x / 2;
        let other = if x.is_multiple_of(2) {
            step(c, n, false, b)
        } else {
            step(c, n, true, b)
        };
        (c, other.unwrap_or(c))
    };
    // The two coarse planes of fine plane k (split storage, as the coarse level).
    let (kc, ko) = pair(k, nc[2], bc[2]);
    let near = &coarse.p[kc * plane_c..][..plane_c];
    let far = &coarse.p[ko * plane_c..][..plane_c];
    let (mut y_split, mut y) = (vec![0.0; nc[0]], vec![0.0; nc[0]]);
    for (j, out) in p.chunks_mut(nf[0]).enumerate() {
        // z, then y: the coarse row at fine row j, in natural order (each
        // row's z-interpolation is redone for the two fine rows that use
        // it, instead of holding a coarse plane per call).
        let (jc, jo) = pair(j, nc[1], bc[1]);
        let rows = |c: usize| {
            let at = c * nc[0]..(c + 1) * nc[0];
            near[at.clone()].iter().zip(&far[at])
        };
        let (zc, zo) = (rows(jc), rows(jo));
        for ((y, (ac, bc)), (ao, bo)) in y_split.iter_mut().zip(zc).zip(zo) {
            let (zc, zo) = (
                0.75 * ac.get() + 0.25 * bc.get(),
                0.75 * ao.get() + 0.25 * bo.get(),
            );
            *y = 0.75 * zc + 0.25 * zo;
        }
        permute_row(&y_split, &mut y, false, &|x| x);
        // x: into the fine row's halves.
        let (even, odd) = out.split_at_mut(half);
        if nf[0] > 1 {
            let r = 1..half;
            let lanes = even[r.clone()]
                .iter_mut()
                .zip(&y[r.clone()])
                .zip(&y[r.start - 1..r.end - 1]);
            for ((x, c), cm) in lanes {
                *x = S::put(x.get() + (0.75 * c + 0.25 * cm));
            }
            let r = 0..nc[0] - 1;
            let lanes = odd[r.clone()]
                .iter_mut()
                .zip(&y[r.clone()])
                .zip(&y[r.start + 1..r.end + 1]);
            for ((x, c), cp) in lanes {
                *x = S::put(x.get() + (0.75 * c + 0.25 * cp));
            }
        }
        // The end cells: the first even one and the last odd one.
        let ends = [0, 2 * (nf[0] / 2).max(1) - 1];
        for i in ends.into_iter().filter(|&i| i < nf[0]) {
            let (ic, io) = pair(i, nc[0], bc[0]);
            let x = if i.is_multiple_of(2) {
                &mut even[i / 2]
            } else {
                &mut odd[i / 2]
            };
            *x = S::put(x.get() + (0.75 * y[ic] + 0.25 * y[io]));
        }
    }
}

/// Fine p += the prolonged coarse correction, all planes ([`prolong_plane`];
/// the V-cycle runs it inside its post-smoothing pass instead).
#[cfg(test)]
fn prolong_add<S: Stored>(coarse: &Level<S>, fine: &mut Level<S>, bc: [Boundary; 3]) {
    let nf = fine.n;
    fine.p
        .par_chunks_mut(nf[0] * nf[1])
        .enumerate()
        .for_each(|(k, p)| prolong_plane(coarse, nf, bc, k, p));
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::TAU;

    /// A pool of `threads` threads.
    fn pool(threads: usize) -> rayon::ThreadPool {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap()
    }

    /// σ uniform in [0, 3) (empty without σ), then p and f uniform in
    /// [−1, 1), for an `n` grid.
    fn random_fields(
        n: [usize; 3],
        with_sigma: bool,
        rng: &mut crate::rng::Rng,
    ) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
        let len = n[0] * n[1] * n[2];
        let sigma = if with_sigma {
            (0..len).map(|_| rng.range(0.0, 3.0)).collect()
        } else {
            Vec::new()
        };
        let p = (0..len).map(|_| rng.range(-1.0, 1.0)).collect();
        let f = (0..len).map(|_| rng.range(-1.0, 1.0)).collect();
        (sigma, p, f)
    }

    /// The split storage is only a storage: one red–black sweep and one
    /// residual on it equal, to rounding (1e-13 relative), the textbook
    /// Gauss–Seidel on natural order, p ← (Σ_real p_nb + h² f) / (c + h² σ)
    /// with c the real neighbours, red cells first, and the residual
    /// r = f + ∇²p − σp. Grids with periodic and
    /// closed axes, σ and none, a flat y-axis, a flat x-axis (rows of one cell),
    /// rows of six cells and an odd periodic z-axis; the same bits for 1, 2
    /// and 5 threads.
    #[test]
    fn split_storage_sweep_and_residual_equal_natural_gauss_seidel() {
        use crate::rng::Rng;
        let (p_, c_) = (Boundary::Periodic, Boundary::Closed);
        let cases = [
            ([8, 6, 4], [p_, p_, p_], true),
            ([8, 8, 6], [c_, p_, c_], false),
            ([6, 4, 8], [c_, c_, c_], true),
            ([8, 1, 6], [p_, p_, c_], true),
            ([1, 8, 8], [p_, p_, p_], true),
            ([8, 6, 5], [p_, p_, p_], true),
            ([8, 8, 16], [p_, c_, p_], true),
        ];
        for (case, (n, bc, with_sigma)) in cases.into_iter().enumerate() {
            let len = n[0] * n[1] * n[2];
            let h = 0.5;
            let (sigma, p0, f) = random_fields(n, with_sigma, &mut Rng::new(7, case as u64));
            let mut mg = Multigrid::with_sigmas(n, h, bc, vec![sigma.clone()]);
            let l = &mut mg.levels[0];
            permute_rows(n, &p0, &mut l.p, true, |x| x);
            permute_rows(n, &f, &mut l.f, true, |x| x);
            // The sweep stores σ in f32: the reference uses the same values.
            let s32 = |m: usize| {
                if with_sigma {
                    (1.0 / (6.0 + h * h * sigma[m])) as f32 as f64
                } else {
                    1.0 / 6.0
                }
            };
            let stencil = Stencil::new(n, bc);
            let mut nat = p0.clone();
            for colour in 0..2 {
                for k in 0..n[2] {
                    for j in 0..n[1] {
                        stencil.row(j, k, 0, 1, |i, m, nb| {
                            if (i + j + k) % 2 != colour {
                                return;
                            }
                            // A closed wall's ghost is the cell itself and drops out;
                            // so does a flat axis's, except on a fully periodic grid,
                            // whose sweep reads the cell's own value there.
                            let real: Vec<usize> = nb
                                .iter()
                                .copied()
                                .filter(|&q| stencil.periodic || q != m)
                                .collect();
                            let s: f64 = real.iter().map(|&q| nat[q]).sum();
                            let diag = 1.0 / s32(m) - 6.0 + real.len() as f64;
                            nat[m] = (s + h * h * f[m]) / diag;
                        });
                    }
                }
            }
            let coef = mg.coefficients[0][0].clone();
            // The wavefront's blocks follow the thread count; the sweep must not.
            let mut by_threads = Vec::new();
            for threads in [1, 2, 5] {
                let mut l = mg.levels[0].clone();
                pool(threads).install(|| smooth(&mut l, &coef, [0, 1], 1, None));
                by_threads.push(l.p);
            }
            assert!(
                by_threads.iter().all(|p| p == &by_threads[0]),
                "case {case}: the sweep depends on the thread count"
            );
            let l = &mut mg.levels[0];
            smooth(l, &coef, [0, 1], 1, None);
            let mut split_res = vec![0.0; len];
            let plane = n[0] * n[1];
            for (k, out) in split_res.chunks_mut(plane).enumerate() {
                residual_plane(l, &coef, k, out);
            }
            let (mut swept, mut res) = (vec![0.0; len], vec![0.0; len]);
            permute_rows(n, &l.p, &mut swept, false, |x| x);
            permute_rows(n, &split_res, &mut res, false, |x| x);
            for m in 0..len {
                assert!(
                    (swept[m] - nat[m]).abs() <= 1e-13 * nat[m].abs().max(1.0),
                    "case {case}, cell {m}: {} against {}",
                    swept[m],
                    nat[m]
                );
            }
            // r = f + ∇²p − σp on the swept field, natural order.
            for k in 0..n[2] {
                for j in 0..n[1] {
                    stencil.row(j, k, 0, 1, |_, m, nb| {
                        let lap: f64 = nb.iter().map(|&q| nat[q] - nat[m]).sum::<f64>() / (h * h);
                        let sig = (1.0 / s32(m) - 6.0) / (h * h);
                        let want = f[m] + lap - sig * nat[m];
                        assert!(
                            (res[m] - want).abs() <= 1e-12 * want.abs().max(1.0),
                            "case {case}, residual of cell {m}: {} against {want}",
                            res[m]
                        );
                    });
                }
            }
        }
    }

    /// Sweeps in one pass are the sweeps one after another, bit for bit:
    /// 1, 2 and 3 sweeps in both colour orders, on z-axes that give the pass
    /// many blocks, one block, one wrapping block and none (the serial
    /// fallback: too short, or odd and periodic), periodic and closed, with
    /// σ and without, a flat y-axis; 1, 2, 3 and 8 threads.
    #[test]
    fn sweeps_in_one_pass_equal_sweeps_one_after_another() {
        use crate::rng::Rng;
        let (p_, c_) = (Boundary::Periodic, Boundary::Closed);
        let cases = [
            ([8, 6, 40], [p_, p_, p_], true),
            ([6, 4, 30], [p_, c_, c_], true),
            ([8, 6, 14], [c_, p_, p_], false),
            ([8, 4, 7], [p_, p_, c_], true),
            ([8, 6, 6], [p_, p_, p_], true),
            ([8, 6, 21], [p_, p_, p_], true),
            ([8, 1, 24], [p_, p_, c_], true),
            ([7, 5, 16], [p_, p_, p_], true),
        ];
        for (case, (n, bc, with_sigma)) in cases.into_iter().enumerate() {
            let (sigma, p0, f) = random_fields(n, with_sigma, &mut Rng::new(11, case as u64));
            let mut mg = Multigrid::with_sigmas(n, 0.5, bc, vec![sigma]);
            let coef = mg.coefficients[0][0].clone();
            let l = &mut mg.levels[0];
            permute_rows(n, &p0, &mut l.p, true, |x| x);
            permute_rows(n, &f, &mut l.f, true, |x| x);
            for order in [[0, 1], [1, 0]] {
                for sweeps in 1..=3 {
                    let mut one_by_one = mg.levels[0].clone();
                    pool(1).install(|| {
                        for _ in 0..sweeps {
                            smooth(&mut one_by_one, &coef, order, 1, None);
                        }
                    });
                    for threads in [1, 2, 3, 8] {
                        let mut fused = mg.levels[0].clone();
                        pool(threads).install(|| smooth(&mut fused, &coef, order, sweeps, None));
                        assert!(
                            fused.p == one_by_one.p,
                            "case {case} ({n:?}), order {order:?}, {sweeps} sweeps, \
                             {threads} threads: not the sweeps one after another"
                        );
                    }
                }
            }
        }
    }

    /// The preconditioner's cycle is symmetric only if its restriction is the
    /// transpose of its prolongation over 8 (over 4 with a flat axis, which
    /// neither halves nor interpolates): ⟨R r, c⟩ = ⟨r, P c⟩ / 8 for random
    /// fine r and coarse c (to rounding), on periodic, closed, mixed and flat
    /// grids, with the same bits for any thread count (the separable
    /// restriction's blocks follow the threads).
    #[test]
    fn full_weighting_is_the_transpose_of_the_prolongation_over_8() {
        use crate::rng::Rng;
        let (p_, c_) = (Boundary::Periodic, Boundary::Closed);
        let cases = [
            ([16, 8, 8], [p_, p_, p_]),
            ([8, 16, 8], [c_, c_, c_]),
            ([16, 8, 16], [c_, p_, c_]),
            ([8, 1, 16], [p_, p_, c_]),
            ([1, 8, 8], [p_, c_, p_]),
        ];
        for (case, (n, bc)) in cases.into_iter().enumerate() {
            let (sigma, r, _) = random_fields(n, true, &mut Rng::new(5, case as u64));
            let mut mg = Multigrid::with_sigmas(n, 0.5, bc, vec![sigma]);
            assert!(mg.symmetric, "case {case}: the preconditioner's hierarchy");
            let coef = mg.coefficients[0][0].clone();
            let (fine, coarse) = mg.levels.split_at_mut(1);
            let (fine, coarse) = (&mut fine[0], &mut coarse[0]);
            // p = 0: the residual is f = r.
            fine.p.fill(0.0);
            fine.f.copy_from_slice(&r);
            let mut by_threads = Vec::new();
            for threads in [1, 2, 3, 8] {
                pool(threads).install(|| restrict_full_weighting(fine, &coef, coarse, bc));
                by_threads.push(coarse.f.clone());
            }
            assert!(
                by_threads.iter().all(|f| f == &by_threads[0]),
                "case {case}: the restriction depends on the thread count"
            );
            let rr = by_threads.swap_remove(0);
            let mut rng = Rng::new(6, case as u64);
            coarse.p.iter_mut().for_each(|c| *c = rng.range(-1.0, 1.0));
            prolong_add(coarse, fine, bc);
            let lhs: f64 = rr.iter().zip(&coarse.p).map(|(a, b)| a * b).sum();
            let halved = n.iter().filter(|&&n| n > 1).count() as i32;
            let rhs: f64 =
                r.iter().zip(&fine.p).map(|(a, b)| a * b).sum::<f64>() / 2f64.powi(halved);
            assert!(
                (lhs - rhs).abs() <= 1e-12 * rhs.abs().max(1.0),
                "case {case}: <R r, c> = {lhs} against <r, P c>/8 = {rhs}"
            );
        }
    }

    /// The coarse-grid correction prolonged inside the post-smoothing pass is
    /// the prolongation over the whole level and then the sweeps, bit for
    /// bit: many blocks, one wrapping block, the serial fallback, closed and
    /// periodic axes, a flat y-axis; 1, 2 and 3 sweeps; 1, 2, 3 and 8 threads.
    #[test]
    fn prolongation_in_the_smoothing_pass_equals_prolongation_then_sweeps() {
        use crate::rng::Rng;
        let (p_, c_) = (Boundary::Periodic, Boundary::Closed);
        let cases = [
            ([8, 8, 40], [p_, p_, p_]),
            ([16, 8, 30], [p_, c_, c_]),
            ([8, 8, 18], [c_, p_, p_]),
            ([8, 8, 8], [p_, p_, p_]),
            ([8, 1, 24], [p_, p_, c_]),
        ];
        for (case, (n, bc)) in cases.into_iter().enumerate() {
            let len = n[0] * n[1] * n[2];
            let mut rng = Rng::new(13, case as u64);
            let sigma: Vec<f64> = (0..len).map(|_| rng.range(0.0, 3.0)).collect();
            let mut mg = Multigrid::with_sigmas(n, 0.5, bc, vec![sigma]);
            assert!(mg.depth() >= 2, "case {case}: {n:?} must coarsen");
            let coef = mg.coefficients[0][0].clone();
            for l in &mut mg.levels[..2] {
                let m = l.p.len();
                l.p = (0..m).map(|_| rng.range(-1.0, 1.0)).collect();
                l.f = (0..m).map(|_| rng.range(-1.0, 1.0)).collect();
            }
            let coarse = mg.levels[1].clone();
            for sweeps in 1..=3 {
                let mut apart = mg.levels[0].clone();
                pool(1).install(|| {
                    prolong_add(&coarse, &mut apart, bc);
                    smooth(&mut apart, &coef, [1, 0], sweeps, None);
                });
                for threads in [1, 2, 3, 8] {
                    let mut fused = mg.levels[0].clone();
                    let prolong = |k: usize, p: &mut [f64]| prolong_plane(&coarse, n, bc, k, p);
                    pool(threads)
                        .install(|| smooth(&mut fused, &coef, [1, 0], sweeps, Some(&prolong)));
                    assert!(
                        fused.p == apart.p,
                        "case {case} ({n:?}), {sweeps} sweeps, {threads} threads: \
                         not the prolongation and then the sweeps"
                    );
                }
            }
        }
    }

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

    /// A hierarchy of face diagonals is the hierarchy of their σ = (d − 6)/h²
    /// (σ = penalty/h² on a solid face, d = 0), whose finest level makes its
    /// 1/(6 + h²σ) from the lent diagonal at each cycle instead of keeping
    /// it: one V-cycle of each agrees to the f32 rounding of those values
    /// (1e-6 relative to the largest value) on the fluid faces, scaled as
    /// asked, and is zero on the solid ones, on a periodic 16 × 8 × 16 grid
    /// with a third of the faces solid, f64 and f32 storage alike.
    #[test]
    fn a_lent_face_diagonal_cycles_as_its_stored_sigma() {
        use crate::rng::Rng;
        let n = [16, 8, 16];
        let (len, h, penalty) = (16 * 8 * 16, 1e-3, 1e3);
        let mut rng = Rng::new(3, 1);
        let d: Vec<f32> = (0..len)
            .map(|_| {
                if rng.uniform() < 0.33 {
                    0.0
                } else {
                    rng.range(6.0, 9.0) as f32
                }
            })
            .collect();
        let sigma: Vec<f64> = d
            .iter()
            .map(|&d| {
                if d == 0.0 {
                    penalty / (h * h)
                } else {
                    (d as f64 - 6.0) / (h * h)
                }
            })
            .collect();
        let r: Vec<f64> = (0..len).map(|_| rng.range(-1.0, 1.0)).collect();
        let bc = [Boundary::Periodic; 3];
        let mut stored = Multigrid::<f64>::with_sigmas(n, h, bc, vec![sigma]);
        let mut lent = Multigrid::<f64>::with_face_diagonals(n, h, &[&d], penalty);
        let mut lent32 = Multigrid::<f32>::with_face_diagonals(n, h, &[&d], penalty);
        assert!(stored.depth() >= 2 && stored.depth() == lent.depth());
        let (mut z0, mut z1) = (vec![0.0; len], vec![0.0; len]);
        stored.precondition_with(0, &r, &mut z0);
        let mut work = Vec::new();
        lent.precondition_faces(0, &d, &mut work, 2.0, &r, &mut z1);
        let r32: Vec<f32> = r.iter().map(|&x| x as f32).collect();
        let mut z2 = vec![0.0f32; len];
        lent32.precondition_faces(0, &d, &mut work, 1.0, &r32, &mut z2);
        let scale = z0.iter().fold(0.0f64, |a, z| a.max(z.abs()));
        assert!(scale > 0.0);
        for m in 0..len {
            let fluid = if d[m] == 0.0 { 0.0 } else { 1.0 };
            // Unscaled, so that the tolerance is that of the cycle itself.
            for (what, z) in [("f64", z1[m] / 2.0), ("f32", z2[m] as f64)] {
                let want = fluid * z0[m];
                assert!(
                    (z - want).abs() <= 1e-6 * scale,
                    "{what}, cell {m}: {z} against {want}"
                );
            }
        }
    }
}
