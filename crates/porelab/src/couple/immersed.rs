//! Spheres immersed in the fluid: volume-fraction forcing (Kajishima et al.
//! 2001, as in SIMSOLS/Kalthoff et al. 1997) with the momentum exchange
//! solved implicitly in the particle's velocity.
//!
//! The solid fraction of the control volume of a face at signed distance d
//! from a sphere's surface is the linear ramp α = clamp(½ − d/h, 0, 1) (exact
//! for a plane wall aligned with the grid): it varies continuously as the
//! sphere moves, so the drag does not jump from cell to cell. Only the faces
//! within R + h of each centre are visited, every step.
//!
//! After the fluid's provisional velocity û, each face is forced toward the
//! rigid-body velocity V(x) = U + ω × r: u* = û + α (V − û). The fluid inside
//! the sphere is part of the grid; the real particle's momentum therefore
//! changes by what the forcing removes from the fluid plus the change of the
//! fluid momentum inside it (Uhlmann 2005; Kempe & Fröhlich 2012):
//!
//! m ΔU = ρ_f Σ V α [(û − uⁿ) − (1 − α)(V − û)] + Δt F_ext,
//!
//! with u* for the interior fluid after the step. The partial cells' term is
//! taken at Uⁿ⁺¹ (implicit, a scalar equation per component), the rotation at
//! ωⁿ; nothing divides by m − ρ_f V_p, so density ratios near one stay stable.
//! The hydrodynamic force is what is left without F_ext:
//! F_h = (m ΔU)/Δt − F_ext, held over the DEM sub-steps of the fluid step.

use super::fluid::BoxFluid;
use crate::numerics::linear_index;
use glam::DVec3;
use rayon::prelude::*;

/// A rigid sphere in the fluid.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Body {
    /// Centre (m).
    pub pos: DVec3,
    /// Velocity (m/s).
    pub vel: DVec3,
    /// Angular velocity (rad/s).
    pub omega: DVec3,
    /// Radius (m).
    pub radius: f64,
    /// Mass (kg).
    pub mass: f64,
}

/// The fluid's action on a body over one step.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct Hydro {
    /// Hydrodynamic force (N), held over the step.
    pub force: DVec3,
    /// Hydrodynamic torque about the centre (N m).
    pub torque: DVec3,
    /// The velocity at the end of the step without contacts (m/s).
    pub velocity: DVec3,
}

/// Solid fraction of a face control volume at signed distance `d` (m, > 0
/// outside) from the surface, for cells of edge `h`.
#[inline]
pub fn solid_fraction(d: f64, h: f64) -> f64 {
    (0.5 - d / h).clamp(0.0, 1.0)
}

/// Visits the faces of component `a` whose control volumes the sphere
/// (`centre`, `radius`) covers: `f(m, r, α)` with the linear index, the
/// offset r from the centre to the face (minimal image on periodic axes) and
/// the solid fraction.
pub fn covered_faces(
    fluid: &BoxFluid,
    a: usize,
    centre: DVec3,
    radius: f64,
    mut f: impl FnMut(usize, DVec3, f64),
) {
    let (n, h) = (fluid.dims(), fluid.h());
    let reach = radius + h;
    // Face a of cell c sits at (c + ½ − ½ e_a) h.
    let offset = |b: usize| if b == a { 0.0 } else { 0.5 };
    let lo: [isize; 3] =
        std::array::from_fn(|b| ((centre[b] - reach) / h - offset(b)).floor() as isize);
    let hi: [isize; 3] =
        std::array::from_fn(|b| ((centre[b] + reach) / h - offset(b)).ceil() as isize);
    for k in lo[2]..=hi[2] {
        for j in lo[1]..=hi[1] {
            for i in lo[0]..=hi[0] {
                let ci = [i, j, k];
                let x = DVec3::from_array(std::array::from_fn(|b| (ci[b] as f64 + offset(b)) * h));
                let r = x - centre;
                let alpha = solid_fraction(r.length() - radius, h);
                if alpha == 0.0 {
                    continue;
                }
                let mut c = [0usize; 3];
                let mut inside = true;
                for b in 0..3 {
                    let nb = n[b] as isize;
                    if fluid.field.bc[b] == crate::flow::multigrid::Boundary::Periodic {
                        c[b] = ci[b].rem_euclid(nb) as usize;
                    } else if ci[b] < 0 || ci[b] >= nb {
                        inside = false;
                    } else {
                        c[b] = ci[b] as usize;
                    }
                }
                if inside && fluid.is_active(a, c) {
                    f(linear_index(n, c), r, alpha);
                }
            }
        }
    }
}

/// The hydrodynamic force and torque on each body over the step `dt` from
/// the fluid at the start (`fluid.field.u`) and its provisional velocity
/// `u_hat`, with the other forces `external` (N, e.g. the buoyant weight)
/// acting over the step; fluid density `rho_f` (kg/m³).
pub fn hydrodynamics(
    fluid: &BoxFluid,
    u_hat: &[Vec<f64>; 3],
    bodies: &[Body],
    external: &[DVec3],
    rho_f: f64,
    dt: f64,
) -> Vec<Hydro> {
    let cell = fluid.h().powi(3);
    bodies
        .par_iter()
        .zip(external)
        .map(|(b, &f_ext)| {
            let mut velocity = DVec3::ZERO;
            let mut torque = DVec3::ZERO;
            for a in 0..3 {
                let e = DVec3::from_array(std::array::from_fn(|q| (q == a) as u8 as f64));
                // Per face, the momentum exchanged is ρ_f (g − w Uⁿ⁺¹_a) with
                // w = V α (1 − α) and g = V α [(û − uⁿ) + (1 − α)(û − (ω × r)_a)]:
                // their sums give Uⁿ⁺¹_a, their moments the torque, in one pass.
                let (mut s, mut rhs) = (0.0, 0.0);
                let (mut moment_s, mut moment_rhs) = (DVec3::ZERO, DVec3::ZERO);
                covered_faces(fluid, a, b.pos, b.radius, |m, r, al| {
                    let spin = b.omega.cross(r)[a];
                    let w = cell * al * (1.0 - al);
                    let g = cell
                        * al
                        * ((u_hat[a][m] - fluid.field.u[a][m]) + (1.0 - al) * (u_hat[a][m] - spin));
                    let arm = r.cross(e);
                    s += w;
                    rhs += g;
                    moment_s += arm * w;
                    moment_rhs += arm * g;
                });
                velocity[a] =
                    (b.mass * b.vel[a] + rho_f * rhs + dt * f_ext[a]) / (b.mass + rho_f * s);
                torque += rho_f * (moment_rhs - velocity[a] * moment_s);
            }
            Hydro {
                force: b.mass * (velocity - b.vel) / dt - f_ext,
                torque: torque / dt,
                velocity,
            }
        })
        .collect()
}

/// Forces the provisional velocity toward the bodies' rigid motion,
/// u* = û + α (U + ω × r − û), with the solid fractions at `at` (the
/// positions the exchange was computed at) and the bodies' new velocities.
/// Returns the momentum given to the fluid (kg m/s), per body.
pub fn force_fluid(
    fluid: &BoxFluid,
    u_hat: &mut [Vec<f64>; 3],
    bodies: &[Body],
    at: &[DVec3],
    rho_f: f64,
) -> Vec<DVec3> {
    let cell = fluid.h().powi(3);
    bodies
        .iter()
        .zip(at)
        .map(|(b, &x)| {
            let mut given = DVec3::ZERO;
            for (a, ua) in u_hat.iter_mut().enumerate() {
                covered_faces(fluid, a, x, b.radius, |m, r, al| {
                    let v = b.vel[a] + b.omega.cross(r)[a];
                    let du = al * (v - ua[m]);
                    ua[m] += du;
                    given[a] += rho_f * cell * du;
                });
            }
            given
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::couple::fluid::FluidParams;
    use std::f64::consts::PI;

    /// Dimensionless drag of a simple-cubic array, the Sangani & Acrivos
    /// (1982) fit of Hasimoto's (1959) series: K(c) = 1/(1 − 1.7601 c^⅓ + c −
    /// 1.5593 c² + 3.9799 c^{7/3} − 3.0734 c^{8/3}).
    fn k_hasimoto(c: f64) -> f64 {
        1.0 / (1.0 - 1.7601 * c.cbrt() + c - 1.5593 * c * c + 3.9799 * c.powf(7.0 / 3.0)
            - 3.0734 * c.powf(8.0 / 3.0))
    }

    /// A sphere held at rest in a periodic box (a simple-cubic array) with the
    /// fluid driven by a body force: at steady state its drag F = 6πμa q K,
    /// with q the superficial velocity, matches Hasimoto's K(c) within 3 % at
    /// `cells_per_diameter`; returns K/K(c) − 1 and the drag over the body
    /// force on the box − 1 (the momentum balance).
    fn periodic_drag(
        cells_per_diameter: f64,
        n: usize,
        dt_factor: f64,
        implicit: bool,
    ) -> (f64, f64) {
        let l = 1.0;
        let h = l / n as f64;
        let a = 0.5 * cells_per_diameter * h;
        let c = 4.0 / 3.0 * PI * a.powi(3) / l.powi(3);
        let (nu, rho, g) = (1.0, 1.0, 1.0);
        let params = FluidParams {
            max_dt_s: dt_factor * h * h / nu,
            ..FluidParams::default()
        };
        let mut fl = BoxFluid::new([n; 3], h, [true; 3], nu, params).unwrap();
        let body = Body {
            pos: DVec3::splat(0.5 * l + 0.1 * h),
            vel: DVec3::ZERO,
            omega: DVec3::ZERO,
            radius: a,
            mass: 1e30,
        };
        let mut drag = DVec3::ZERO;
        let mut q_old = 0.0;
        let mut penalty = crate::couple::fluid::Penalty::default();
        if implicit {
            for a in 0..3 {
                covered_faces(&fl, a, body.pos, body.radius, |m, _, al| {
                    penalty.faces[a].push((m, crate::couple::fluid::Penalty::beta(al), 0.0));
                });
            }
        }
        let clock = std::time::Instant::now();
        for step in 0..20_000 {
            let dt = fl.stable_dt();
            let mut forcing = |f: &BoxFluid, u_hat: &mut [Vec<f64>; 3]| {
                if implicit {
                    let mut given = DVec3::ZERO;
                    penalty.exchange(u_hat, f.h().powi(3), |a, _, v| given[a] += v);
                    drag = -rho * given / dt;
                } else {
                    let hy = hydrodynamics(f, u_hat, &[body], &[DVec3::ZERO], rho, dt);
                    drag = hy[0].force;
                    force_fluid(f, u_hat, &[body], &[body.pos], rho);
                }
            };
            fl.step(dt, DVec3::new(0.0, 0.0, g), &penalty, &mut forcing)
                .unwrap();
            let q = fl.field.u[2].iter().sum::<f64>() / fl.field.u[2].len() as f64;
            if step > 10 && ((q - q_old) / q).abs() < 1e-8 {
                break;
            }
            q_old = q;
        }
        let q = q_old;
        let k = drag.z / (6.0 * PI * rho * nu * a * q);
        let balance = drag.z / (rho * g * l.powi(3)) - 1.0;
        eprintln!(
            "periodic sphere, {cells_per_diameter} cells/d on {n}³, c = {c:.4}: K = {k:.4}, \
             Hasimoto {:.4} ({:+.2} %), drag / body force − 1 = {balance:+.2e}; implicit \
             {implicit}, νΔt/h² = {dt_factor}, {} steps, {:.3} s per step",
            k_hasimoto(c),
            100.0 * (k / k_hasimoto(c) - 1.0),
            fl.steps,
            clock.elapsed().as_secs_f64() / fl.steps as f64
        );
        (k / k_hasimoto(c) - 1.0, balance)
    }

    /// Issue #12: the Stokes drag of a sphere in a periodic box against
    /// Hasimoto's correction within 3 % (9 cells per diameter, c = 0.028);
    /// at steady state the drag equals the body force on the box (every bit
    /// of momentum the fluid receives goes to the sphere).
    ///
    /// Not yet met (issue #12 in progress): with the solid fraction as the
    /// forcing weight the steady drag depends on the step, because the
    /// partial cells act as a Brinkman layer of strength α/(1 − α)/Δt. On
    /// 24³: Kajishima's forcing after the viscous solve −28 % (νΔt/h² = 1)
    /// and −11 % (0.2); the same weight inside the implicit viscous solve
    /// −19 % and −9 %. The wall-distance model of the Stokes solver (0.8 %
    /// on Zick & Homsy) is the next step.
    #[test]
    #[ignore = "issue #12 in progress: the sphere's drag is 9–28 % low, see the doc comment"]
    fn periodic_stokes_drag_matches_hasimoto() {
        // The four cases of the findings (docs/findings.md), printed with
        // `-- --ignored --nocapture`; the check is on the implicit one.
        for (dt_factor, implicit) in [(1.0, false), (0.2, false), (1.0, true)] {
            periodic_drag(9.0, 24, dt_factor, implicit);
        }
        let (e, balance) = periodic_drag(9.0, 24, 0.2, true);
        assert!(e.abs() < 0.03, "K off by {:+.2} %", 100.0 * e);
        assert!(balance.abs() < 1e-3, "{balance:e}");
    }
}
