//! Transient incompressible Navier–Stokes flow on the periodic MAC grid, inertia
//! kept (the SIMSOLS solver), marched to steady state.
//!
//! One step of length Δt (incremental pressure correction, Chorin 1968 / van Kan
//! 1986):
//!
//! 1. velocities in solid faces are forced to the solid's velocity, zero, before
//!    the provisional velocity is computed (Kalthoff, Schwarzer & Herrmann 1997);
//! 2. u* = uⁿ + Δt (−∇·(u u) + ν ∇²u + f/ρ) − G qⁿ on the fluid faces, with the
//!    advection in conservative central form (second order) and the viscous
//!    term with the ghost walls of [`FaceGeometry`];
//! 3. ∇²φ = D u* (multigrid), uⁿ⁺¹ = u* − G φ, qⁿ⁺¹ = qⁿ + φ; q = Δt p/ρ is the
//!    accumulated potential, so φ only removes the divergence of one step's
//!    change and a 1e-3 multigrid solve suffices; the final field is projected
//!    exactly. The old pressure in step 2 removes the O(Δt) splitting error of a
//!    plain projection from the steady drag.
//!
//! Δt = 0.9 × min(2h²/(ν λ), h/(2|u|max), 2ν/|u|²max) with λ the Gershgorin bound
//! of the viscous stencil (diagonal + 6), re-evaluated every step.
//!
//! **Steady criterion**: every `check_every` steps the relative change of the
//! superficial velocity per step, |Δ⟨u⟩| / (|⟨u⟩| · check_every), must fall
//! below `tolerance`.

use super::geometry::{coords, down, is_solid_face, up, FaceGeometry};
use super::mac::MacField;
use super::multigrid::{Boundary, MgParams, Multigrid};
use super::solution::{chunked_sum, FlowField, HistoryRow, SolveInfo};
use crate::error::{Error, Result};
use crate::material::Fluid;
use rayon::prelude::*;

/// Parameters of the transient march.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct TransientParams {
    /// Relative change of the flux per step that counts as steady.
    pub tolerance: f64,
    /// Steps between checks.
    pub check_every: usize,
    /// Most steps.
    pub max_steps: usize,
    /// Whether the advection term is kept (false: unsteady Stokes).
    pub inertia: bool,
}

impl Default for TransientParams {
    /// 1e-7 per step, checked every 50 steps, inertia on.
    fn default() -> Self {
        TransientParams {
            tolerance: 1e-7,
            check_every: 50,
            max_steps: 500_000,
            inertia: true,
        }
    }
}

/// −∇·(u u_a) at face a of cell c (conservative central differences).
#[inline]
fn advection(u: &[Vec<f64>; 3], n: [usize; 3], c: [usize; 3], m: usize, a: usize, h: f64) -> f64 {
    let ua = &u[a];
    let mut s = 0.0;
    for (b, ub) in u.iter().enumerate() {
        let (lo, hi) = (down(n, c, b), up(n, c, b));
        if b == a {
            // Cell-centre values of u_a at c and c − e_a.
            let u_hi = 0.5 * (ua[m] + ua[hi]);
            let u_lo = 0.5 * (ua[lo] + ua[m]);
            s += u_hi * u_hi - u_lo * u_lo;
        } else {
            // Edge values at c − ½e_a ± ½e_b.
            let ca = down(n, c, a);
            let cb_up = coords(n, hi);
            let ub_hi = 0.5 * (ub[hi] + ub[down(n, cb_up, a)]);
            let ub_lo = 0.5 * (ub[m] + ub[ca]);
            s += ub_hi * 0.5 * (ua[m] + ua[hi]) - ub_lo * 0.5 * (ua[m] + ua[lo]);
        }
    }
    -s / h
}

/// Marches the flow in the periodic grid `geo` to steady state; `force` (N/m³)
/// acts on the fluid faces of `axis`. `on_check` sees every check's row.
pub fn solve(
    geo: &FaceGeometry,
    axis: usize,
    fluid: &Fluid,
    force: &[f64],
    params: &TransientParams,
    on_check: &mut dyn FnMut(&HistoryRow),
) -> Result<(FlowField, SolveInfo)> {
    fluid.validate()?;
    if axis > 2 {
        return Err(Error::invalid(
            "axis",
            axis,
            "must be 0 (x), 1 (y) or 2 (z)",
        ));
    }
    let (n, h, len) = (geo.dims, geo.h, geo.len());
    if force.len() != len {
        return Err(Error::invalid(
            "force",
            force.len(),
            &format!("one value per face: {len}"),
        ));
    }
    let nu = fluid.kinematic_viscosity_m2_s();
    let rho = fluid.density_kg_m3;
    // Diagonal of the viscous stencil (× 1/h²) per fluid face: fluid neighbours + wall.
    let diag = &geo.diagonal;
    let lambda = diag
        .iter()
        .flat_map(|d| d.iter())
        .fold(6.0f64, |x, &d| x.max(d as f64))
        + 6.0;
    let dt_viscous = 0.9 * 2.0 * h * h / (nu * lambda);
    let mut dt = dt_viscous;
    let bc = [Boundary::Periodic; 3];
    let mut field = MacField::zeros(n, h, bc);
    let mut q = vec![0.0; len];
    let mut mg = Multigrid::new(n, h, bc);
    let mut next = field.u.clone();
    let projection = MgParams {
        rel_tolerance: 1e-3,
        max_cycles: 10,
    };
    let mut info = SolveInfo {
        iterations: 0,
        converged: false,
        residual: f64::INFINITY,
        flux_change: f64::INFINITY,
        history: Vec::new(),
    };
    let superficial = |u: &[f64], diag: &[f32]| {
        chunked_sum(len, |m| [if is_solid_face(diag[m]) { 0.0 } else { u[m] }])[0] / len as f64
    };
    let mut last = 0.0;
    while info.iterations < params.max_steps {
        crate::interrupt::check()?;
        for a in 0..3 {
            let u = &field.u;
            let wall_diag = &diag[a];
            next[a].par_iter_mut().enumerate().for_each(|(m, out)| {
                if is_solid_face(wall_diag[m]) {
                    *out = 0.0;
                    return;
                }
                let c = coords(n, m);
                let ua = &u[a];
                let mut s = 0.0;
                for b in 0..3 {
                    for nb in [down(n, c, b), up(n, c, b)] {
                        if !is_solid_face(wall_diag[nb]) {
                            s += ua[nb];
                        }
                    }
                }
                let lap = (s - wall_diag[m] as f64 * ua[m]) / (h * h);
                let adv = if params.inertia {
                    advection(u, n, c, m, a, h)
                } else {
                    0.0
                };
                let f = if a == axis { force[m] / rho } else { 0.0 };
                let grad_q = (q[m] - q[down(n, c, a)]) / h;
                *out = ua[m] + dt * (nu * lap + adv + f) - grad_q;
            });
        }
        std::mem::swap(&mut field.u, &mut next);
        let (phi, _) = field.project(&mut mg, &projection);
        q.par_iter_mut().zip(&phi).for_each(|(q, p)| *q += p);
        info.iterations += 1;
        if params.inertia {
            // Advective limits from the current speed; q = Δt p/ρ scales with the step.
            let umax = (0..3)
                .map(|a| {
                    field.u[a]
                        .par_iter()
                        .map(|u| u.abs())
                        .reduce(|| 0.0, f64::max)
                })
                .fold(0.0, f64::max);
            let limit = if umax > 0.0 {
                dt_viscous
                    .min(0.9 * 0.5 * h / umax)
                    .min(0.9 * 2.0 * nu / (umax * umax))
            } else {
                dt_viscous
            };
            if (limit - dt).abs() > 1e-3 * dt {
                let s = limit / dt;
                q.par_iter_mut().for_each(|x| *x *= s);
                dt = limit;
            }
        }
        if info.iterations.is_multiple_of(params.check_every) {
            let mean = superficial(&field.u[axis], &geo.diagonal[axis]);
            let change = ((mean - last) / mean).abs() / params.check_every as f64;
            last = mean;
            let row = HistoryRow {
                iteration: info.iterations,
                flux_m_s: mean,
                residual: change,
            };
            on_check(&row);
            info.history.push(row);
            info.residual = change;
            info.flux_change = change * params.check_every as f64;
            if !mean.is_finite() {
                return Err(Error::Numerical {
                    solver: "transient Navier–Stokes".into(),
                    iteration: info.iterations,
                    quantity: "the mean velocity".into(),
                    value: format!("{mean}"),
                    cause: format!(
                        "the flow diverged with steps of {dt:.3e} s: lower the drive (Reynolds number) \
                         or use the steady Stokes solver"
                    ),
                });
            }
            if change < params.tolerance {
                info.converged = true;
                break;
            }
        }
    }
    field.project(&mut mg, &MgParams::default());
    let mut out = FlowField::zeros(n, h);
    for a in 0..3 {
        out.u[a]
            .par_iter_mut()
            .zip(&field.u[a])
            .zip(&geo.diagonal[a])
            .for_each(|((o, &u), &d)| *o = if is_solid_face(d) { 0.0 } else { u });
    }
    out.p = q.iter().map(|q| q * rho / dt).collect();
    Ok((out, info))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::flow::geometry::face_distances_spheres;
    use crate::flow::stokes;
    use glam::DVec3;
    use std::f64::consts::PI;

    fn sc_geometry(n: usize, l: f64) -> FaceGeometry {
        let a = l * (3.0 * 0.027 / (4.0 * PI)).cbrt();
        let h = l / n as f64;
        let d = face_distances_spheres(
            [n; 3],
            h,
            DVec3::ZERO,
            &[DVec3::splat(0.5 * l)],
            &[a],
            [true; 3],
            None,
        );
        FaceGeometry::from_distances([n; 3], h, &d)
    }

    /// Issue #3: the steady-Stokes fast path must agree with the transient solver at
    /// low Reynolds number. SC array c = 0.027 (16³, L = 1 mm, water), body force
    /// 1 N/m³: Re = ρ⟨u⟩d/μ ≈ 1e-4. The transient march with inertia (tolerance 1e-8
    /// per step, i.e. within ~1e-6 of its limit) and MINRES (1e-8) agree within 1e-4.
    /// At a 100 times larger force (Re ≈ 5) inertia must lower the apparent
    /// permeability (inertial drag, the onset of Forchheimer flow).
    #[test]
    fn transient_solver_agrees_with_stokes_at_low_reynolds_number() {
        let geo = sc_geometry(16, 1e-3);
        let fluid = Fluid::water_20c();
        let k_of = |force: f64, tolerance: f64| {
            let f = vec![force; geo.len()];
            let params = TransientParams {
                tolerance,
                ..TransientParams::default()
            };
            let (field, info) = solve(&geo, 2, &fluid, &f, &params, &mut |_| {}).unwrap();
            assert!(info.converged);
            let u = field.superficial_velocity(2);
            (fluid.viscosity_pa_s * u / force, u, info.iterations)
        };
        let (k_low, u_low, steps) = k_of(1.0, 1e-8);
        let f = vec![1.0; geo.len()];
        let params = stokes::StokesParams {
            tolerance: 1e-8,
            flux_tolerance: 1e-8,
            ..Default::default()
        };
        let (field, _) =
            stokes::solve(&geo, 2, fluid.viscosity_pa_s, &f, &params, &mut |_| {}).unwrap();
        let k_stokes = fluid.viscosity_pa_s * field.superficial_velocity(2) / 1.0;
        let diff = k_low / k_stokes - 1.0;
        let re_low = fluid.density_kg_m3 * u_low * 0.37e-3 / fluid.viscosity_pa_s;
        let (k_high, u_high, _) = k_of(100.0, 1e-6);
        let re_high = fluid.density_kg_m3 * u_high * 0.37e-3 / fluid.viscosity_pa_s;
        eprintln!(
            "transient vs Stokes: Re {re_low:.1e}, k/k_Stokes − 1 = {diff:+.2e} ({steps} steps); \
             Re {re_high:.1}: k/k_Stokes − 1 = {:+.3e}",
            k_high / k_stokes - 1.0
        );
        assert!(diff.abs() < 1e-4, "{diff}");
        assert!(k_high / k_stokes - 1.0 < -1e-3);
    }
}
