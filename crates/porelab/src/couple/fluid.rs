//! Transient incompressible flow in a box on the MAC grid, semi-implicit:
//! the fluid solver of the coupled simulations.
//!
//! Each axis is periodic or bounded by no-slip walls at the outer cell faces
//! (face 0 of a bounded axis is the wall, the far wall is implicit; a wall
//! tangential to a component enters as the mirror ghost −u, which puts u = 0
//! on the wall). Velocities are in m/s, the pressure is kinematic, p/ρ (m²/s²).
//!
//! One step of length Δt (Kim & Moin 1985, incremental form of van Kan 1986):
//!
//! 1. advection N(u) = −∇·(u u) in conservative flux form, each face value
//!    reconstructed upwind with the van Leer limiter (TVD: bounded at any cell
//!    Reynolds number, second order where the field is smooth), extrapolated
//!    in time by Adams–Bashforth 2 (for a varying step,
//!    (1 + r/2) Nⁿ − (r/2) Nⁿ⁻¹ with r = Δtₙ/Δtₙ₋₁; Euler on the first step);
//! 2. Crank–Nicolson viscous terms: (I − ½νΔt∇²) û = uⁿ + Δt(N − ∇pⁿ + a) +
//!    ½νΔt∇²uⁿ, solved by conjugate gradients with the Jacobi preconditioner
//!    together with the velocities of the spheres moving rigidly inside the
//!    fluid ([`super::immersed`]). The operator is uniform and its condition
//!    number 1 + 12·½νΔt/h² stays small at the advective step (≈ 25 for the
//!    ten Cate E1 case at 12 cells per diameter), so a few tens of
//!    iterations converge it; multigrid would not pay here;
//! 3. projection: ∇²φ = ∇·û (multigrid), uⁿ⁺¹ = û − ∇φ, pⁿ⁺¹ = pⁿ + φ/Δt.
//!
//! The step is limited by advection only: Δt = CFL · h / |u|max (capped).
//! Every operation is per face or a deterministic chunked sum, so the result
//! does not depend on the thread count.

use super::immersed::Immersed;
use crate::error::{Error, Result};
use crate::flow::mac::MacField;
use crate::flow::multigrid::{Boundary, MgParams, Multigrid};
use crate::numerics::linear_index;
use glam::DVec3;
use rayon::prelude::*;

/// Parameters of the fluid march.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct FluidParams {
    /// Courant number of the advective step limit.
    pub cfl: f64,
    /// Longest step (s).
    pub max_dt_s: f64,
    /// Relative residual of the Helmholtz solves.
    pub helmholtz_tolerance: f64,
    /// Relative residual of the pressure Poisson solve.
    pub pressure_tolerance: f64,
}

impl Default for FluidParams {
    /// CFL 0.3, steps up to 1 s, residuals 1e-10 (Helmholtz) and 1e-8 (pressure).
    fn default() -> Self {
        FluidParams {
            cfl: 0.3,
            max_dt_s: 1.0,
            helmholtz_tolerance: 1e-10,
            pressure_tolerance: 1e-8,
        }
    }
}

/// What one step did.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct StepInfo {
    /// Step length (s).
    pub dt: f64,
    /// CG iterations of the coupled viscous solve.
    pub viscous_iterations: usize,
    /// V-cycles of the projection.
    pub pressure_cycles: usize,
}

/// The fluid in a box.
pub struct BoxFluid {
    /// Face velocities (m/s) and the grid; a face is indexed like the cell on
    /// its upper side.
    pub field: MacField,
    /// Kinematic pressure p/ρ at the cell centres (m²/s²).
    pub p: Vec<f64>,
    /// Kinematic viscosity (m²/s).
    pub nu: f64,
    /// Simulated time (s).
    pub time: f64,
    /// Steps done.
    pub steps: usize,
    params: FluidParams,
    mg: Multigrid,
    /// Advection of the previous step and that step's length.
    previous: Option<([Vec<f64>; 3], f64)>,
    /// Buffers of a step, kept between steps: this step's advection, the
    /// right-hand side and the provisional velocity.
    scratch: [[Vec<f64>; 3]; 3],
}

/// The van Leer limited value at a face from the upwind-upwind, upwind and
/// downwind values: φ_U + ½ ψ(r) (φ_D − φ_U), r = (φ_U − φ_UU)/(φ_D − φ_U),
/// ψ(r) = (r + |r|)/(1 + |r|).
#[inline]
fn van_leer(uu: f64, u: f64, d: f64) -> f64 {
    let delta = d - u;
    if delta == 0.0 {
        return u;
    }
    let r = (u - uu) / delta;
    u + 0.5 * (r + r.abs()) / (1.0 + r.abs()) * delta
}

impl BoxFluid {
    /// A fluid at rest on `dims` cells of edge `h` (m); `periodic` per axis
    /// (else walls); viscosity `nu` (m²/s).
    pub fn new(
        dims: [usize; 3],
        h: f64,
        periodic: [bool; 3],
        nu: f64,
        params: FluidParams,
    ) -> Result<Self> {
        if dims.iter().any(|&n| n < 4) {
            return Err(Error::invalid(
                "fluid grid",
                format!("{}×{}×{}", dims[0], dims[1], dims[2]),
                "needs at least 4 cells along every axis",
            ));
        }
        crate::error::require_positive("cell size (m)", h)?;
        crate::error::require_positive("kinematic viscosity (m²/s)", nu)?;
        if !(params.cfl > 0.0 && params.cfl <= 1.0) {
            return Err(Error::invalid("cfl", params.cfl, "must lie in (0, 1]"));
        }
        let bc = periodic.map(|p| {
            if p {
                Boundary::Periodic
            } else {
                Boundary::Closed
            }
        });
        Ok(BoxFluid {
            field: MacField::zeros(dims, h, bc),
            p: vec![0.0; dims.iter().product()],
            nu,
            time: 0.0,
            steps: 0,
            params,
            mg: Multigrid::new(dims, h, bc),
            previous: None,
            scratch: Default::default(),
        })
    }

    /// Cells along x, y, z.
    pub fn dims(&self) -> [usize; 3] {
        self.field.dims
    }

    /// Cell edge (m).
    pub fn h(&self) -> f64 {
        self.field.h
    }

    fn periodic(&self, a: usize) -> bool {
        self.field.bc[a] == Boundary::Periodic
    }

    /// Whether face `c` of component `a` is an unknown (not a wall face).
    #[inline]
    pub fn is_active(&self, a: usize, c: [usize; 3]) -> bool {
        self.periodic(a) || c[a] > 0
    }

    /// Component `a`'s value `f` at face `c`, which may lie outside the grid:
    /// periodic axes wrap; across a wall normal to `a` the value is zero;
    /// across a wall tangential to `a` it is the mirror ghost −u.
    #[inline]
    fn at(&self, f: &[f64], a: usize, c: [isize; 3]) -> f64 {
        let n = self.field.dims;
        let mut c = c;
        let mut sign = 1.0;
        for b in 0..3 {
            let nb = n[b] as isize;
            if self.periodic(b) {
                c[b] = c[b].rem_euclid(nb);
            } else if b == a {
                if c[b] <= 0 || c[b] >= nb {
                    return 0.0;
                }
            } else if c[b] < 0 {
                c[b] = -1 - c[b];
                sign = -sign;
            } else if c[b] >= nb {
                c[b] = 2 * nb - 1 - c[b];
                sign = -sign;
            }
        }
        sign * f[linear_index(n, [c[0] as usize, c[1] as usize, c[2] as usize])]
    }

    /// −∇·(u u_a) at face `c` of component `a` (m/s²).
    fn advection_at(&self, u: &[Vec<f64>; 3], a: usize, c: [usize; 3]) -> f64 {
        let ci = c.map(|x| x as isize);
        let shift = |p: [isize; 3], b: usize, d: isize| {
            let mut q = p;
            q[b] += d;
            q
        };
        let mut s = 0.0;
        for b in 0..3 {
            // Flux through the control-volume face between `base` and base + e_b.
            let flux = |base: [isize; 3]| {
                let w = if b == a {
                    0.5 * (self.at(&u[a], a, base) + self.at(&u[a], a, shift(base, b, 1)))
                } else {
                    let top = shift(base, b, 1);
                    0.5 * (self.at(&u[b], b, top) + self.at(&u[b], b, shift(top, a, -1)))
                };
                let v = |d: isize| self.at(&u[a], a, shift(base, b, d));
                let phi = if w >= 0.0 {
                    van_leer(v(-1), v(0), v(1))
                } else {
                    van_leer(v(2), v(1), v(0))
                };
                w * phi
            };
            s += flux(ci) - flux(shift(ci, b, -1));
        }
        -s / self.field.h
    }

    /// [`Self::advection_at`] at face `m` three or more faces from every
    /// boundary, where its stencil (two faces each way) neither wraps nor
    /// meets a wall: the same sums in the same order on direct indices, so
    /// the same value to the last bit.
    #[inline]
    fn advection_inner(&self, u: &[Vec<f64>; 3], a: usize, m: usize) -> f64 {
        let n = self.field.dims;
        let stride = [1, n[0], n[0] * n[1]];
        let mut s = 0.0;
        for (b, &sb) in stride.iter().enumerate() {
            let flux = |base: usize| {
                let w = if b == a {
                    0.5 * (u[a][base] + u[a][base + sb])
                } else {
                    let top = base + sb;
                    0.5 * (u[b][top] + u[b][top - stride[a]])
                };
                let phi = if w >= 0.0 {
                    van_leer(u[a][base - sb], u[a][base], u[a][base + sb])
                } else {
                    van_leer(u[a][base + 2 * sb], u[a][base + sb], u[a][base])
                };
                w * phi
            };
            s += flux(m) - flux(m - sb);
        }
        -s / self.field.h
    }

    /// ∇²x of component `a` at face `c` (1/m² × the unit of x).
    #[inline]
    pub(crate) fn laplacian_at(&self, x: &[f64], a: usize, c: [usize; 3], m: usize) -> f64 {
        let n = self.field.dims;
        if (0..3).all(|b| c[b] >= 1 && c[b] + 1 < n[b]) {
            // Interior: no wrap, no mirror; a lower neighbour on face 0 of a
            // bounded axis is the wall face, which holds 0 as `at` returns.
            // The same sums in the same order as below.
            let (sy, sz) = (n[0], n[0] * n[1]);
            let mut s = -6.0 * x[m];
            s += x[m - 1] + x[m + 1];
            s += x[m - sy] + x[m + sy];
            s += x[m - sz] + x[m + sz];
            return s / (self.field.h * self.field.h);
        }
        let ci = c.map(|v| v as isize);
        let mut s = -6.0 * x[m];
        for b in 0..3 {
            let mut lo = ci;
            lo[b] -= 1;
            let mut hi = ci;
            hi[b] += 1;
            s += self.at(x, a, lo) + self.at(x, a, hi);
        }
        s / (self.field.h * self.field.h)
    }

    /// Sets every face of component `a` in `out` to `f(c, m)`, in parallel
    /// over z-planes; inactive (wall) faces get 0.
    fn per_face_into(
        &self,
        a: usize,
        out: &mut [f64],
        f: impl Fn([usize; 3], usize) -> f64 + Sync,
    ) {
        let n = self.field.dims;
        out.par_chunks_mut(n[0] * n[1])
            .enumerate()
            .for_each(|(k, plane)| {
                for (q, o) in plane.iter_mut().enumerate() {
                    let c = [q % n[0], q / n[0], k];
                    *o = if self.is_active(a, c) {
                        f(c, linear_index(n, c))
                    } else {
                        0.0
                    };
                }
            });
    }

    /// The advective step limit, CFL · h / |u|max, capped at `max_dt_s`.
    pub fn stable_dt(&self) -> f64 {
        let umax = self
            .field
            .u
            .iter()
            .flat_map(|c| c.iter())
            .fold(0.0f64, |m, v| m.max(v.abs()));
        if umax > 0.0 {
            (self.params.cfl * self.field.h / umax).min(self.params.max_dt_s)
        } else {
            self.params.max_dt_s
        }
    }

    /// (I − κ∇²) x of every component into `out` (the viscous operator of
    /// the Crank–Nicolson step, κ = ½νΔt), 0 on the wall faces.
    ///
    /// The hot loop of the viscous CG: row by row, the interior faces of a
    /// row (no wrap, no mirror) by the direct stencil, with the sums of
    /// [`Self::laplacian_at`] in its order, so that the result is the same to
    /// the last bit.
    pub(crate) fn viscous_apply(&self, kappa: f64, x: &[Vec<f64>; 3], out: &mut [Vec<f64>; 3]) {
        let n = self.field.dims;
        let (sy, sz) = (n[0], n[0] * n[1]);
        let h2 = self.field.h * self.field.h;
        for (a, o) in out.iter_mut().enumerate() {
            let xa = &x[a];
            o.par_chunks_mut(sz).enumerate().for_each(|(k, plane)| {
                for (j, row) in plane.chunks_mut(sy).enumerate() {
                    let base = linear_index(n, [0, j, k]);
                    let inner = j >= 1 && j + 1 < n[1] && k >= 1 && k + 1 < n[2];
                    for (i, v) in row.iter_mut().enumerate() {
                        let c = [i, j, k];
                        let m = base + i;
                        *v = if !self.is_active(a, c) {
                            0.0
                        } else if inner && i >= 1 && i + 1 < n[0] {
                            let mut s = -6.0 * xa[m];
                            s += xa[m - 1] + xa[m + 1];
                            s += xa[m - sy] + xa[m + sy];
                            s += xa[m - sz] + xa[m + sz];
                            xa[m] - kappa * (s / h2)
                        } else {
                            xa[m] - kappa * self.laplacian_at(xa, a, c, m)
                        };
                    }
                }
            });
        }
    }

    /// (I − κ∇²) x at one face `c` (linear index `m`) of component `a`.
    #[inline]
    pub(crate) fn viscous_apply_at(
        &self,
        kappa: f64,
        x: &[f64],
        a: usize,
        c: [usize; 3],
        m: usize,
    ) -> f64 {
        x[m] - kappa * self.laplacian_at(x, a, c, m)
    }

    /// Diagonal of [`Self::viscous_apply`]: 1 + κ/h² (6 + one per tangential
    /// wall ghost −x); 0 on the wall faces.
    pub(crate) fn viscous_diagonal(&self, kappa: f64, out: &mut [Vec<f64>; 3]) {
        let n = self.field.dims;
        let h2 = self.field.h * self.field.h;
        let len = self.field.u[0].len();
        for (a, o) in out.iter_mut().enumerate() {
            o.resize(len, 0.0);
            self.per_face_into(a, o, |c, _| {
                let ghosts = (0..3)
                    .filter(|&b| b != a && !self.periodic(b) && (c[b] == 0 || c[b] + 1 == n[b]))
                    .count() as f64;
                1.0 + kappa / h2 * (6.0 + ghosts)
            });
        }
    }

    /// This step's advection N into `adv` and the right-hand side of the
    /// Crank–Nicolson step per component, uⁿ + Δt(N − ∇pⁿ + a) + κ∇²uⁿ, into
    /// `rhs`.
    fn provisional_rhs(
        &self,
        dt: f64,
        accel: DVec3,
        adv: &mut [Vec<f64>; 3],
        rhs: &mut [Vec<f64>; 3],
    ) {
        let n = self.field.dims;
        let h = self.field.h;
        let u = &self.field.u;
        let len = u[0].len();
        for (a, v) in adv.iter_mut().enumerate() {
            v.resize(len, 0.0);
            self.per_face_into(a, v, |c, m| {
                if (0..3).all(|b| c[b] >= 3 && c[b] + 3 <= n[b]) {
                    self.advection_inner(u, a, m)
                } else {
                    self.advection_at(u, a, c)
                }
            });
        }
        let (c_now, c_old) = match &self.previous {
            Some((_, dt_old)) => {
                let r = dt / dt_old;
                (1.0 + 0.5 * r, -0.5 * r)
            }
            None => (1.0, 0.0),
        };
        let kappa = 0.5 * self.nu * dt;
        for (a, r) in rhs.iter_mut().enumerate() {
            let old = self.previous.as_ref().map(|(o, _)| &o[a]);
            let adv = &adv[a];
            r.resize(len, 0.0);
            self.per_face_into(a, r, |c, m| {
                // An active face has its lower cell in the grid or, on a
                // periodic axis, wrapped.
                let mut d = c;
                d[a] = if c[a] > 0 { c[a] - 1 } else { n[a] - 1 };
                let grad = (self.p[m] - self.p[linear_index(n, d)]) / h;
                let nl = c_now * adv[m] + old.map_or(0.0, |o| c_old * o[m]);
                u[a][m] + dt * (nl - grad + accel[a]) + kappa * self.laplacian_at(&u[a], a, c, m)
            });
        }
    }

    /// Advances by `dt` (s) under the uniform acceleration `accel` (m/s²)
    /// with the spheres of `immersed` moving rigidly inside the fluid: the
    /// viscous solve is coupled with their velocities (`Immersed::solve`).
    pub fn step(&mut self, dt: f64, accel: DVec3, immersed: &mut Immersed) -> Result<StepInfo> {
        self.step_with(dt, accel, immersed, |_, _| Ok(()))
    }

    /// [`Self::step`] with `before_projection(û, immersed)` called on the
    /// provisional velocity after the coupled solve (the DEM moves the
    /// spheres there and puts their final velocities into their faces).
    pub fn step_with(
        &mut self,
        dt: f64,
        accel: DVec3,
        immersed: &mut Immersed,
        before_projection: impl FnOnce(&mut [Vec<f64>; 3], &mut Immersed) -> Result<()>,
    ) -> Result<StepInfo> {
        crate::error::require_positive("time step (s)", dt)?;
        let kappa = 0.5 * self.nu * dt;
        let [mut adv, mut rhs, mut new_u] = std::mem::take(&mut self.scratch);
        self.provisional_rhs(dt, accel, &mut adv, &mut rhs);
        for (n, u) in new_u.iter_mut().zip(&self.field.u) {
            n.clone_from(u);
        }
        let viscous_iterations = immersed.solve(self, kappa, dt, &rhs, &mut new_u)?;
        before_projection(&mut new_u, immersed)?;
        if let Some(bad) = new_u.iter().flat_map(|c| c.iter()).find(|v| !v.is_finite()) {
            return Err(Error::Numerical {
                solver: "coupled fluid".into(),
                iteration: self.steps,
                quantity: "provisional velocity (m/s)".into(),
                value: bad.to_string(),
                cause: "the step is too long for the flow: lower the CFL number".into(),
            });
        }
        std::mem::swap(&mut self.field.u, &mut new_u);
        let (phi, info) = self.field.project(
            &mut self.mg,
            &MgParams {
                rel_tolerance: self.params.pressure_tolerance,
                max_cycles: 200,
            },
        );
        self.p
            .par_iter_mut()
            .zip(&phi)
            .for_each(|(p, f)| *p += f / dt);
        // The previous advection's buffers take the next step's.
        let spare = match self.previous.take() {
            Some((old, _)) => old,
            None => Default::default(),
        };
        self.previous = Some((adv, dt));
        self.scratch = [spare, rhs, new_u];
        self.time += dt;
        self.steps += 1;
        Ok(StepInfo {
            dt,
            viscous_iterations,
            pressure_cycles: info.cycles,
        })
    }

    /// Cell-centred velocity of cell `m` (m/s): the mean of its two faces
    /// per axis (the wall faces are 0).
    pub fn cell_velocity(&self, m: usize) -> [f64; 3] {
        crate::flow::geometry::cell_velocity(self.field.dims, &self.field.u, m)
    }

    /// The state a continued march needs, appended to `out`: time, steps,
    /// the previous step's length (0 before the first), the face velocities,
    /// the pressure and the previous advection.
    pub fn save_state(&self, out: &mut Vec<f64>) {
        out.push(self.time);
        out.push(self.steps as f64);
        out.push(self.previous.as_ref().map_or(0.0, |p| p.1));
        for u in &self.field.u {
            out.extend_from_slice(u);
        }
        out.extend_from_slice(&self.p);
        if let Some((adv, _)) = &self.previous {
            for a in adv {
                out.extend_from_slice(a);
            }
        }
    }

    /// Restores what [`Self::save_state`] wrote, from `values` (advanced
    /// past it).
    pub fn restore_state(&mut self, values: &mut std::slice::Iter<f64>) -> Result<()> {
        let short = || Error::Procedure("the checkpoint ends early".into());
        let mut next = || values.next().copied().ok_or_else(short);
        self.time = next()?;
        self.steps = next()? as usize;
        let dt_old = next()?;
        let len = self.p.len();
        let mut read = |v: &mut Vec<f64>| -> Result<()> {
            for x in v.iter_mut().take(len) {
                *x = values.next().copied().ok_or_else(short)?;
            }
            Ok(())
        };
        for u in &mut self.field.u {
            read(u)?;
        }
        read(&mut self.p)?;
        self.previous = if dt_old > 0.0 {
            let mut adv: [Vec<f64>; 3] = std::array::from_fn(|_| vec![0.0; len]);
            for a in &mut adv {
                read(a)?;
            }
            Some((adv, dt_old))
        } else {
            None
        };
        Ok(())
    }

    /// Courant number of the step limit.
    pub fn cfl(&self) -> f64 {
        self.params.cfl
    }

    /// Relative residual of the viscous solves.
    pub fn viscous_tolerance(&self) -> f64 {
        self.params.helmholtz_tolerance
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::numerics::coords;
    use std::f64::consts::PI;

    /// Sets face values of component `a` from `f(x, y, z)` at the face centres.
    fn set(fl: &mut BoxFluid, a: usize, f: impl Fn(DVec3) -> f64) {
        let (n, h) = (fl.dims(), fl.h());
        for m in 0..fl.field.u[a].len() {
            let c = coords(n, m);
            if !fl.is_active(a, c) {
                continue;
            }
            let mut x = DVec3::new(c[0] as f64 + 0.5, c[1] as f64 + 0.5, c[2] as f64 + 0.5) * h;
            x[a] -= 0.5 * h;
            fl.field.u[a][m] = f(x);
        }
    }

    /// The Taylor–Green vortex u = U sin kx cos ky, v = −U cos kx sin ky, an
    /// exact solution of the Navier–Stokes equations whose amplitude decays as
    /// exp(−2νk²t): after one e-folding at Re = UL/ν = 10 the amplitude is
    /// within 0.5 % of exp(−1) on 32² cells, and the field stays divergence
    /// free.
    #[test]
    fn taylor_green_vortex_decays_at_the_viscous_rate() {
        let n = 32;
        let l = 1.0;
        let h = l / n as f64;
        let k = 2.0 * PI / l;
        let nu = 0.1;
        let mut fl = BoxFluid::new([n, n, 4], h, [true; 3], nu, FluidParams::default()).unwrap();
        set(&mut fl, 0, |x| (k * x.x).sin() * (k * x.y).cos());
        set(&mut fl, 1, |x| -(k * x.x).cos() * (k * x.y).sin());
        let t_end = 1.0 / (2.0 * nu * k * k);
        while fl.time < t_end - 1e-12 {
            let dt = fl.stable_dt().min(t_end - fl.time).min(t_end / 40.0);
            fl.step(dt, DVec3::ZERO, &mut Immersed::none()).unwrap();
        }
        let m = crate::numerics::linear_index([n, n, 4], [n / 4, 0, 0]);
        // u at (x = n/4 h, y = h/2): sin(π/2) cos(k h/2).
        let amplitude = fl.field.u[0][m] / (k * 0.5 * h).cos();
        let err = amplitude / (-1.0f64).exp() - 1.0;
        assert!(err.abs() < 5e-3, "amplitude {amplitude}, error {err:e}");
        let div = fl
            .field
            .divergence()
            .iter()
            .fold(0.0f64, |a, d| a.max(d.abs()));
        assert!(div * h < 1e-7, "divergence {div}");
    }

    /// Plane Poiseuille flow between walls at z = 0 and H driven by a body
    /// force g: from rest, the profile follows the series solution
    /// u = g/(2ν) z (H − z) − Σ_odd 4gH²/(νπ³n³) sin(nπz/H) e^{−n²π²νt/H²}
    /// (within 1 % of the centre-line velocity at t = 0.05 H²/ν) and reaches
    /// the parabola (within 0.5 % on 16 cells), with steps 10× beyond the
    /// explicit viscous limit h²/(6ν).
    #[test]
    fn channel_flow_starts_up_and_reaches_the_parabola() {
        let nz = 16;
        let height = 1.0;
        let h = height / nz as f64;
        let (nu, g) = (1.0, 1.0);
        let params = FluidParams {
            max_dt_s: 10.0 * h * h / (6.0 * nu),
            ..FluidParams::default()
        };
        let mut fl = BoxFluid::new([4, 4, nz], h, [true, true, false], nu, params).unwrap();
        let exact = |z: f64, t: f64| {
            let mut u = g / (2.0 * nu) * z * (height - z);
            for j in 0..200 {
                let n = (2 * j + 1) as f64;
                u -= 4.0 * g * height * height / (nu * PI.powi(3) * n.powi(3))
                    * (n * PI * z / height).sin()
                    * (-n * n * PI * PI * nu * t / (height * height)).exp();
            }
            u
        };
        let centre = g * height * height / (8.0 * nu);
        let profile_error = |fl: &BoxFluid, t: f64| {
            (0..nz)
                .map(|k| {
                    let z = (k as f64 + 0.5) * h;
                    (fl.field.u[0][linear_index([4, 4, nz], [0, 0, k])] - exact(z, t)).abs()
                })
                .fold(0.0f64, f64::max)
                / centre
        };
        let t1 = 0.05 * height * height / nu;
        let dt1 = t1 / 50.0;
        while fl.time < t1 - 1e-12 {
            fl.step(dt1, DVec3::new(g, 0.0, 0.0), &mut Immersed::none())
                .unwrap();
        }
        let e1 = profile_error(&fl, fl.time);
        assert!(
            e1 < 0.01,
            "start-up profile off by {e1:e} of the centre velocity"
        );
        while fl.time < 3.0 * height * height / nu {
            let dt = fl.stable_dt();
            fl.step(dt, DVec3::new(g, 0.0, 0.0), &mut Immersed::none())
                .unwrap();
        }
        let e2 = profile_error(&fl, 1e9);
        assert!(
            e2 < 5e-3,
            "steady profile off by {e2:e} of the centre velocity"
        );
        // No flow through the walls, none across the channel.
        assert!(fl.field.u[2].iter().all(|w| w.abs() < 1e-12));
    }

    /// A top-hat of v carried by a uniform u at a cell Reynolds number of
    /// 1e8 stays within its bounds (TVD advection; central differences
    /// overshoot by tens of percent) and moves at the right speed; the
    /// momentum of the periodic box is conserved to round-off.
    #[test]
    fn advection_stays_bounded_at_high_cell_reynolds_number() {
        let n = 32;
        let h = 1.0 / n as f64;
        let mut fl = BoxFluid::new([n, 4, 4], h, [true; 3], 1e-8, FluidParams::default()).unwrap();
        set(&mut fl, 0, |_| 1.0);
        set(
            &mut fl,
            1,
            |x| if x.x > 0.25 && x.x < 0.5 { 1.0 } else { 0.0 },
        );
        let momentum = |fl: &BoxFluid| -> [f64; 3] {
            std::array::from_fn(|a| fl.field.u[a].iter().sum::<f64>())
        };
        let p0 = momentum(&fl);
        while fl.time < 0.25 - 1e-12 {
            let dt = fl.stable_dt().min(0.25 - fl.time);
            fl.step(dt, DVec3::ZERO, &mut Immersed::none()).unwrap();
        }
        let v = &fl.field.u[1];
        let (lo, hi) = v
            .iter()
            .fold((f64::MAX, f64::MIN), |(l, u), &x| (l.min(x), u.max(x)));
        assert!(lo > -1e-3 && hi < 1.0 + 1e-3, "v in [{lo}, {hi}]");
        // The hat's centre of mass moved by u t = 0.25.
        let (mut s, mut sx) = (0.0, 0.0);
        for (i, &vi) in v.iter().take(n).enumerate() {
            s += vi;
            sx += vi * (i as f64 + 0.5) * h;
        }
        let centre = sx / s;
        assert!((centre - 0.625).abs() < 0.5 * h, "centre {centre}");
        let p1 = momentum(&fl);
        for a in 0..3 {
            assert!(
                (p1[a] - p0[a]).abs() < 1e-9 * (1.0 + p0[a].abs()),
                "{a}: {p0:?} → {p1:?}"
            );
        }
    }
}
