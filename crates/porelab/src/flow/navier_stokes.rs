//! Steady Stokes flow through a voxel grid, driven by a body force in a
//! periodic box: permeability k = μ ⟨u⟩ / f with ⟨u⟩ the superficial (whole
//! domain) mean velocity along the forcing axis and f the force per unit volume
//! applied in the fluid.
//!
//! Pseudo-time projection on the MAC grid:
//!
//! 1. velocities in solid faces (face solid fraction ≥ ½) are forced to zero — the
//!    solid's velocity — before the provisional velocity is computed (Kalthoff,
//!    Schwarzer & Herrmann 1997, as in SIMSOLS);
//! 2. u* = u + Δτ (ν ∇²u + f/ρ) on the fluid faces, Δτ = 0.9 × the explicit limit
//!    h²/(6ν);
//! 3. u ← u* − G φ with ∇²φ = D u* (multigrid), which makes u discretely
//!    divergence free, the solid faces included (they are reset in step 1).
//!    The projection is incremental: the accumulated potential q = Σφ (= Δτ p/ρ)
//!    enters step 2 as −G q, so φ is only the change of one step and a 1e-3
//!    multigrid solve suffices; the final field is projected exactly.
//!
//! **Walls from the solid fraction.** In ∇²u a neighbour face that is solid is
//! replaced by a ghost value on the line through a wall at θ h from the fluid
//! face, u_ghost = u (θ − 1)/θ, with θ = 3/2 − φ_n from the neighbour's solid
//! fraction φ_n ∈ [½, 1]: a fully solid neighbour puts the wall half-way (the
//! mirror ghost u_ghost = −u of grid-aligned walls), a half-solid one puts it on
//! the neighbour itself. Without this the no-slip wall would sit at the solid
//! cell centres and a slit 16 cells wide would be 20 % too permeable.
//!
//! Steady state: every `check_every` iterations the relative change of ⟨u⟩ per
//! iteration, |Δ⟨u⟩| / (|⟨u⟩| · check_every), must fall below `tolerance`.

use super::mac::MacField;
use super::multigrid::{Boundary, MgParams, Multigrid};
use crate::error::{Error, Result};
use crate::material::Fluid;
use crate::voxel::VoxelGrid;

/// Parameters of the steady solver.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct StokesParams {
    /// Relative change of the mean velocity per iteration that counts as steady.
    pub tolerance: f64,
    /// Iterations between convergence checks.
    pub check_every: usize,
    /// Most iterations.
    pub max_iterations: usize,
    /// Fraction of the explicit viscous limit h²/(6ν) used as pseudo-time step.
    pub step_fraction: f64,
    /// Pressure-solver tolerance per (incremental) projection; the final field is
    /// projected with [`MgParams::default`].
    pub projection: MgParams,
}

impl Default for StokesParams {
    /// 1e-7 per iteration (the mean velocity then lies within about 1e-4 of its
    /// limit for the slowest pore mode), checks every 50 iterations.
    fn default() -> Self {
        StokesParams {
            tolerance: 1e-7,
            check_every: 50,
            max_iterations: 200_000,
            step_fraction: 0.9,
            projection: MgParams {
                rel_tolerance: 1e-3,
                max_cycles: 10,
            },
        }
    }
}

/// Result of a solve.
#[derive(Clone, Debug, serde::Serialize)]
pub struct StokesInfo {
    /// Iterations done.
    pub iterations: usize,
    /// Whether the steady criterion was met.
    pub converged: bool,
    /// Last relative change of the mean velocity per iteration.
    pub residual: f64,
    /// Superficial mean velocity along the forcing axis (m/s).
    pub mean_velocity_m_s: f64,
    /// Permeability k = μ ⟨u⟩ / f (m²).
    pub permeability_m2: f64,
    /// History: (iteration, mean velocity, relative change).
    pub history: Vec<(usize, f64, f64)>,
}

/// Face classification of a grid: which faces are solid, and the wall term of
/// each fluid face (Σ over solid neighbours of (g − 1), g = (θ − 1)/θ).
struct Faces {
    solid: [Vec<bool>; 3],
    wall: [Vec<f64>; 3],
}

fn classify(grid: &VoxelGrid) -> Faces {
    let n = grid.dims;
    let len = grid.len();
    let idx = |c: [usize; 3]| c[0] + n[0] * (c[1] + n[1] * c[2]);
    let wrap = |c: [usize; 3], a: usize, d: isize| -> [usize; 3] {
        let mut q = c;
        q[a] = ((c[a] as isize + d).rem_euclid(n[a] as isize)) as usize;
        q
    };
    // Face a at cell c lies between c − e_a and c.
    let phi_face = |a: usize, c: [usize; 3]| -> f64 {
        0.5 * (grid.solid[idx(c)] as f64 + grid.solid[idx(wrap(c, a, -1))] as f64)
    };
    let mut solid = [vec![false; len], vec![false; len], vec![false; len]];
    let mut phi = [vec![0.0; len], vec![0.0; len], vec![0.0; len]];
    for k in 0..n[2] {
        for j in 0..n[1] {
            for i in 0..n[0] {
                let c = [i, j, k];
                for a in 0..3 {
                    let f = phi_face(a, c);
                    phi[a][idx(c)] = f;
                    solid[a][idx(c)] = f >= 0.5;
                }
            }
        }
    }
    let mut wall = [vec![0.0; len], vec![0.0; len], vec![0.0; len]];
    for k in 0..n[2] {
        for j in 0..n[1] {
            for i in 0..n[0] {
                let c = [i, j, k];
                for a in 0..3 {
                    if solid[a][idx(c)] {
                        continue;
                    }
                    let mut w = 0.0;
                    for b in 0..3 {
                        for d in [-1, 1] {
                            let m = idx(wrap(c, b, d));
                            if solid[a][m] {
                                let theta = (1.5 - phi[a][m]).clamp(0.5, 1.0);
                                w += (theta - 1.0) / theta - 1.0;
                            }
                        }
                    }
                    wall[a][idx(c)] = w;
                }
            }
        }
    }
    Faces { solid, wall }
}

/// Solves steady Stokes flow in the periodic box `grid`, driven by the body force
/// `force_n_m3` (N/m³) along `axis` (0, 1, 2) in the fluid.
pub fn solve_periodic(
    grid: &VoxelGrid,
    axis: usize,
    fluid: &Fluid,
    force_n_m3: f64,
    params: &StokesParams,
    on_check: &mut dyn FnMut(usize, f64, f64),
) -> Result<(MacField, StokesInfo)> {
    fluid.validate()?;
    crate::error::require_positive("body_force_n_m3", force_n_m3)?;
    if axis > 2 {
        return Err(Error::invalid(
            "axis",
            axis,
            "must be 0 (x), 1 (y) or 2 (z)",
        ));
    }
    let n = grid.dims;
    let h = grid.voxel_size;
    let bc = [Boundary::Periodic; 3];
    let faces = classify(grid);
    if faces.solid[axis].iter().all(|&s| s) {
        return Err(Error::Procedure(
            "the grid has no fluid face along the flow axis".into(),
        ));
    }
    let nu = fluid.kinematic_viscosity_m2_s();
    let dtau = params.step_fraction * h * h / (6.0 * nu);
    let accel = force_n_m3 / fluid.density_kg_m3;
    let mut field = MacField::zeros(n, h, bc);
    // Accumulated projection potential q = Δτ p / ρ: the old pressure gradient enters
    // the provisional step (incremental projection), so each projection only removes
    // the divergence of one step's change and an inexact solve suffices.
    let mut q = vec![0.0; grid.len()];
    let mut mg = Multigrid::new(n, h, bc);
    let mut next = field.u.clone();
    let idx = |i: usize, j: usize, k: usize| i + n[0] * (j + n[1] * k);
    let mut info = StokesInfo {
        iterations: 0,
        converged: false,
        residual: f64::INFINITY,
        mean_velocity_m_s: 0.0,
        permeability_m2: 0.0,
        history: Vec::new(),
    };
    let mut last_mean = 0.0;
    while info.iterations < params.max_iterations {
        for (a, out) in next.iter_mut().enumerate() {
            let (u, solid, wall) = (&field.u[a], &faces.solid[a], &faces.wall[a]);
            for k in 0..n[2] {
                let (kd, ku) = ((k + n[2] - 1) % n[2], (k + 1) % n[2]);
                for j in 0..n[1] {
                    let (jd, ju) = ((j + n[1] - 1) % n[1], (j + 1) % n[1]);
                    for i in 0..n[0] {
                        let m = idx(i, j, k);
                        if solid[m] {
                            out[m] = 0.0;
                            continue;
                        }
                        let (id, iu) = ((i + n[0] - 1) % n[0], (i + 1) % n[0]);
                        let mut s = 0.0;
                        let mut count = 0.0;
                        for q in [
                            idx(id, j, k),
                            idx(iu, j, k),
                            idx(i, jd, k),
                            idx(i, ju, k),
                            idx(i, j, kd),
                            idx(i, j, ku),
                        ] {
                            if !solid[q] {
                                s += u[q];
                                count += 1.0;
                            }
                        }
                        let lap = (s - count * u[m] + wall[m] * u[m]) / (h * h);
                        let f = if a == axis { accel } else { 0.0 };
                        let lower = [idx(id, j, k), idx(i, jd, k), idx(i, j, kd)][a];
                        let grad_q = (q[m] - q[lower]) / h;
                        out[m] = u[m] + dtau * (nu * lap + f) - grad_q;
                    }
                }
            }
        }
        std::mem::swap(&mut field.u, &mut next);
        let (phi, _) = field.project(&mut mg, &params.projection);
        for (q, p) in q.iter_mut().zip(&phi) {
            *q += p;
        }
        info.iterations += 1;
        if info.iterations.is_multiple_of(params.check_every) {
            // Superficial mean over fluid faces (solid faces carry no flow).
            let mean = field.u[axis]
                .iter()
                .zip(&faces.solid[axis])
                .map(|(u, &s)| if s { 0.0 } else { *u })
                .sum::<f64>()
                / grid.len() as f64;
            let change = ((mean - last_mean) / mean).abs() / params.check_every as f64;
            last_mean = mean;
            info.history.push((info.iterations, mean, change));
            on_check(info.iterations, mean, change);
            info.residual = change;
            info.mean_velocity_m_s = mean;
            if change < params.tolerance {
                info.converged = true;
                break;
            }
        }
    }
    // A final exact projection, so that the reported flux is divergence free.
    field.project(&mut mg, &MgParams::default());
    for a in 0..3 {
        for (u, &s) in field.u[a].iter_mut().zip(&faces.solid[a]) {
            if s {
                *u = 0.0;
            }
        }
    }
    info.permeability_m2 = fluid.viscosity_pa_s * info.mean_velocity_m_s / force_n_m3;
    Ok((field, info))
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::DVec3;

    /// Plane Poiseuille flow between grid-aligned walls H = N h apart (periodic
    /// box of N + 2 cells, two solid rows): k = (H/L) H²/12 on the whole box.
    /// The MAC scheme with mirror ghosts has the exact discrete solution
    /// u_j = U(y_j) + f h²/(8μ); its flux Σ u_j h adds the midpoint-rule error
    /// f H h²/(24 μ), so k_MAC = k (1 + 2/N²) (+0.78 % at N = 16). The issue asks for
    /// 1 % against H²/12; against the discrete value only the solver's error is left.
    #[test]
    fn plane_slit_permeability_is_h2_over_12() {
        let nf = 16;
        let nz = nf + 2;
        let h = 1e-5;
        let mut g = VoxelGrid::new([4, 4, nz], h, DVec3::ZERO);
        for k in [0, nz - 1] {
            for j in 0..4 {
                for i in 0..4 {
                    let m = g.index(i, j, k);
                    g.solid[m] = 1.0;
                }
            }
        }
        let fluid = Fluid::water_20c();
        let (_, info) = solve_periodic(
            &g,
            0,
            &fluid,
            100.0,
            &StokesParams::default(),
            &mut |_, _, _| {},
        )
        .unwrap();
        assert!(
            info.converged,
            "{} iterations, residual {}",
            info.iterations, info.residual
        );
        let big_h = nf as f64 * h;
        let k_exact = big_h * big_h / 12.0 * (nf as f64 / nz as f64);
        let k_mac = k_exact * (1.0 + 2.0 / (nf * nf) as f64);
        let err = info.permeability_m2 / k_exact - 1.0;
        let err_mac = info.permeability_m2 / k_mac - 1.0;
        eprintln!(
            "slit N = {nf}: k/k_exact − 1 = {err:+.4e}, k/k_MAC − 1 = {err_mac:+.3e}, {} iterations",
            info.iterations
        );
        assert!(err.abs() < 0.01, "{err}");
        assert!(err_mac.abs() < 1e-4, "{err_mac}");
    }
}

#[cfg(test)]
mod duct_tests {
    use super::*;
    use glam::DVec3;

    /// Mean velocity of a square duct of side a at Re → 0 (Shah & London 1978, series
    /// solution): ū = 0.0351443 G a² / μ, G the pressure gradient (here the body
    /// force). Issue #3: within 2 % at 16 cells across, and the error must fall at
    /// second order: from 8 to 16 cells by a factor 4 (±25 %).
    fn duct_error(nf: usize) -> f64 {
        let n = nf + 2;
        let h = 1e-5;
        let mut g = VoxelGrid::new([4, n, n], h, DVec3::ZERO);
        for k in 0..n {
            for j in 0..n {
                if j == 0 || k == 0 || j == n - 1 || k == n - 1 {
                    for i in 0..4 {
                        let m = g.index(i, j, k);
                        g.solid[m] = 1.0;
                    }
                }
            }
        }
        let fluid = Fluid::water_20c();
        let force = 100.0;
        let (_, info) = solve_periodic(
            &g,
            0,
            &fluid,
            force,
            &StokesParams::default(),
            &mut |_, _, _| {},
        )
        .unwrap();
        assert!(info.converged);
        let a = nf as f64 * h;
        let u_duct = info.mean_velocity_m_s * (n * n) as f64 / (nf * nf) as f64;
        let want = 0.0351443 * force * a * a / fluid.viscosity_pa_s;
        let err = u_duct / want - 1.0;
        eprintln!(
            "square duct {nf} cells: ū/ū_exact − 1 = {err:+.4e} ({} iterations)",
            info.iterations
        );
        err
    }

    #[test]
    fn square_duct_mean_velocity_converges_at_second_order() {
        let (e8, e16) = (duct_error(8), duct_error(16));
        assert!(e16.abs() < 0.02, "{e16}");
        let ratio = e8 / e16;
        assert!(
            (3.0..5.0).contains(&ratio),
            "convergence ratio {ratio} ({e8}, {e16})"
        );
    }
}
