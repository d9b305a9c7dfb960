//! DEM spheres in the resolved fluid: one coupled step.
//!
//! Per fluid step Δt (the advective limit of [`BoxFluid::stable_dt`]):
//!
//! 1. the spheres enter the fluid at their DEM positions and velocities; the
//!    external force over the step is the buoyant weight (m − ρ_f V) g plus
//!    the mean contact force of the previous step (a predictor: a sphere
//!    resting on the bottom is not seen to accelerate through it);
//! 2. the fluid step with the spheres ([`Immersed::solve`]) gives the
//!    hydrodynamic force and torque F_h, T_h on each;
//! 3. the DEM advances Δt in n sub-steps (its own stable step) with F_h − ρ_f V g
//!    (the DEM adds m g itself) and T_h **held** over the fluid step, and the
//!    contacts. The fluid's momentum balance holds exactly: the DEM receives
//!    F_h Δt, the fluid lost it.
//!
//! No lubrication correction: a gap narrower than a cell is resolved only as
//! far as the grid resolves it, so the drainage force before a contact is
//! underestimated and the rebound is damped by the contact's restitution and
//! the resolved drag only (see `docs/findings.md`).

use super::fluid::{BoxFluid, StepInfo};
use super::immersed::{Body, Hydro, Immersed};
use crate::dem::{Stepper, World};
use crate::error::Result;
use glam::DVec3;

/// Fluid, spheres and their coupling.
pub struct Suspension {
    /// The fluid.
    pub fluid: BoxFluid,
    /// The spheres, walls and contacts.
    pub world: World,
    /// Fluid density (kg/m³).
    pub rho_f: f64,
    /// Longest DEM sub-step (s).
    pub dem_dt_max: f64,
    immersed: Immersed,
    stepper: Stepper,
    /// Mean contact force over the last step, by sphere id (N).
    contact: Vec<DVec3>,
    /// The fluid's action of the last step, by sphere id.
    hydro: Vec<Hydro>,
}

/// What one coupled step did.
#[derive(Clone, Copy, Debug, serde::Serialize)]
pub struct CoupledStep {
    /// The fluid step.
    pub fluid: StepInfo,
    /// DEM sub-steps.
    pub dem_substeps: usize,
}

impl Suspension {
    /// Couples `fluid` and `world` (whose gravity is the gravity of the
    /// experiment) for a fluid of density `rho_f` (kg/m³); the DEM sub-steps
    /// are at most `dem_dt_max` (s).
    pub fn new(fluid: BoxFluid, world: World, rho_f: f64, dem_dt_max: f64) -> Result<Self> {
        crate::error::require_positive("fluid density (kg/m³)", rho_f)?;
        crate::error::require_positive("DEM time step (s)", dem_dt_max)?;
        let n = world.particles.len();
        Ok(Suspension {
            fluid,
            world,
            rho_f,
            dem_dt_max,
            immersed: Immersed::new(Vec::new(), rho_f),
            stepper: Stepper::new(),
            contact: vec![DVec3::ZERO; n],
            hydro: vec![Hydro::default(); n],
        })
    }

    /// Simulated time (s).
    pub fn time(&self) -> f64 {
        self.fluid.time
    }

    /// The fluid's force and torque of the last step on the sphere with `id`.
    pub fn hydro(&self, id: usize) -> Hydro {
        self.hydro[id]
    }

    /// The next step length: the fluid's advective limit, with the spheres'
    /// speed in it, capped at `max_dt` (s).
    pub fn next_dt(&self, max_dt: f64) -> f64 {
        let h = self.fluid.h();
        let v = self.world.particles.max_speed();
        let dt = self.fluid.stable_dt();
        let by_spheres = if v > 0.0 {
            self.fluid.cfl() * h / v
        } else {
            f64::INFINITY
        };
        dt.min(by_spheres).min(max_dt)
    }

    /// Advances fluid and spheres by `dt` (s).
    pub fn step(&mut self, dt: f64) -> Result<CoupledStep> {
        let g = self.world.gravity;
        let p = &self.world.particles;
        self.immersed.bodies = (0..p.len())
            .map(|i| Body {
                pos: p.pos[i],
                vel: p.vel[i],
                omega: p.omega[i],
                radius: p.radius[i],
                mass: p.mass[i],
                held: false,
            })
            .collect();
        self.immersed.external = (0..p.len())
            .map(|i| {
                let buoyant = (p.mass[i] - self.rho_f * self.immersed.bodies[i].volume()) * g;
                (buoyant + self.contact[p.id[i] as usize], DVec3::ZERO)
            })
            .collect();
        let info = self.fluid.step(dt, DVec3::ZERO, &mut self.immersed)?;
        let p = &mut self.world.particles;
        for i in 0..p.len() {
            let hy = self.immersed.hydro[i];
            let buoyancy = -self.rho_f * self.immersed.bodies[i].volume() * g;
            p.external_force[i] = hy.force + buoyancy;
            p.external_torque[i] = hy.torque;
            self.hydro[p.id[i] as usize] = hy;
        }
        let substeps = (dt / self.dem_dt_max).ceil().max(1.0) as usize;
        self.world.dt = dt / substeps as f64;
        let mut contact = vec![DVec3::ZERO; self.contact.len()];
        for _ in 0..substeps {
            self.stepper.step(&mut self.world);
            let p = &self.world.particles;
            for i in 0..p.len() {
                contact[p.id[i] as usize] += p.force[i] - p.mass[i] * g - p.external_force[i];
            }
        }
        for c in &mut contact {
            *c /= substeps as f64;
        }
        self.contact = contact;
        Ok(CoupledStep {
            fluid: info,
            dem_substeps: substeps,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::super::ten_cate;
    use super::*;
    use crate::couple::fluid::FluidParams;

    #[test]
    #[ignore]
    fn ten_cate_probe() {
        let cpd: f64 = std::env::var("CPD").map(|s| s.parse().unwrap()).unwrap_or(6.0);
        let case: usize = std::env::var("CASE").map(|s| s.parse().unwrap()).unwrap_or(1);
        let oil = ten_cate::CASES[case];
        let mut s = ten_cate::setup(&oil, cpd, FluidParams::default()).unwrap();
        let clock = std::time::Instant::now();
        let mut vmax: f64 = 0.0;
        while s.time() < 4.0 {
            let dt = s.next_dt(0.01);
            let info = s.step(dt).unwrap();
            let p = &s.world.particles;
            vmax = vmax.max(-p.vel[0].z);
            if s.fluid.steps % 10 == 0 {
                eprintln!(
                    "t {:.3} z {:.4} vz {:.4} ({:+.1} %) {:?} {:.2} s/step",
                    s.time(),
                    p.pos[0].z,
                    p.vel[0].z,
                    100.0 * (vmax / oil.terminal_velocity_m_s - 1.0),
                    info,
                    clock.elapsed().as_secs_f64() / s.fluid.steps as f64
                );
            }
        }
    }
}
