//! DEM spheres in the resolved fluid: one coupled step.
//!
//! Per fluid step Δt (the advective limit of [`BoxFluid::stable_dt`]):
//!
//! 1. the spheres enter the fluid at their DEM positions and velocities; the
//!    external force over the step is the buoyant weight (m − ρ_f V) g plus
//!    the mean contact force of the previous step (a predictor: a sphere
//!    resting on the bottom is not seen to accelerate through it);
//! 2. the fluid step with the spheres (`Immersed::solve`) gives the
//!    hydrodynamic force and torque F_h, T_h on each;
//! 3. the DEM advances Δt in n sub-steps (its own stable step) with F_h − ρ_f V g
//!    (the DEM adds m g itself) and T_h **held** over the fluid step, and the
//!    contacts. The fluid's momentum balance holds exactly: the DEM receives
//!    F_h Δt, the fluid lost it;
//! 4. the fluid inside each sphere takes the sphere's final velocity (the
//!    contact impulse changes the whole sphere, its fluid too) before the
//!    projection, so that the pressure sees a sphere stopped by a wall as
//!    stopped.
//!
//! **Lubrication.** A gap narrower than a cell gets the normal lubrication
//! force of [`super::lubrication`] at every DEM sub-step (sphere–base,
//! sphere–side and sphere–sphere). It also damps a sphere resting on a wall,
//! whose contact would otherwise oscillate against the held fluid force.

use super::fluid::{BoxFluid, StepInfo};
use super::immersed::{Body, Hydro, Immersed};
use super::lubrication::Lubrication;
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
    /// Dynamic viscosity for the lubrication force (Pa s); 0 disables it.
    pub lubrication_viscosity_pa_s: f64,
    immersed: Immersed,
    stepper: Stepper,
    /// Mean contact force over the last step, by sphere id (N).
    contact: Vec<DVec3>,
    /// The fluid's action of the last step, by sphere id.
    hydro: Vec<Hydro>,
    /// Each sphere's displacement over the last step / Δt, by id (m/s).
    velocity: Vec<DVec3>,
    /// The lubrication force and its pair list (its `roughness_m` is the
    /// surfaces' roughness).
    pub lubrication: Lubrication,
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
        let world_velocity = world.particles.in_input_order().vel;
        let mu = fluid.nu * rho_f;
        Ok(Suspension {
            fluid,
            world,
            rho_f,
            dem_dt_max,
            lubrication_viscosity_pa_s: mu,
            immersed: Immersed::new(Vec::new(), rho_f),
            stepper: Stepper::new(),
            contact: vec![DVec3::ZERO; n],
            hydro: vec![Hydro::default(); n],
            velocity: world_velocity,
            lubrication: Lubrication::default(),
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

    /// The state a continued run needs, as numbers: the fluid's
    /// ([`BoxFluid::save_state`]), the DEM time, and per sphere in id order
    /// its position, velocity, spin, last force and torque, external force
    /// and torque, mean contact force, velocity over the step and the
    /// fluid's action (39 numbers), then the DEM's contact state
    /// ([`World::save_contacts`]: its storage order and the tangential
    /// springs), so that a continued run is the uninterrupted one.
    pub fn save_state(&self) -> Vec<f64> {
        let mut out = Vec::new();
        self.fluid.save_state(&mut out);
        out.push(self.world.time);
        let p = &self.world.particles;
        let mut slot = Vec::new();
        p.slots_by_id(&mut slot);
        for (id, &i) in slot.iter().enumerate() {
            let hy = self.hydro[id];
            for v in p.motion_state(i).into_iter().chain([
                self.contact[id],
                self.velocity[id],
                hy.force,
                hy.torque,
                hy.velocity,
                hy.omega,
            ]) {
                out.extend_from_slice(&v.to_array());
            }
        }
        self.world.save_contacts(&mut out);
        out
    }

    /// Restores what [`Self::save_state`] wrote into a suspension set up
    /// from the same experiment.
    pub fn restore_state(&mut self, values: &[f64]) -> Result<()> {
        let mut it = values.iter();
        self.fluid.restore_state(&mut it)?;
        let n = self.world.particles.len();
        let other = || {
            crate::error::Error::Procedure(
                "the checkpoint's spheres do not fit: it was written for another experiment".into(),
            )
        };
        let kinematics: Vec<f64> = it.by_ref().take(1 + 39 * n).copied().collect();
        if kinematics.len() != 1 + 39 * n {
            return Err(other());
        }
        self.world.restore_contacts(&mut it)?;
        if it.next().is_some() {
            return Err(other());
        }
        self.world.time = kinematics[0];
        let v = |i: usize, k: usize| {
            let b = 1 + 39 * i + 3 * k;
            DVec3::new(kinematics[b], kinematics[b + 1], kinematics[b + 2])
        };
        let p = &mut self.world.particles;
        let mut slot = Vec::new();
        p.slots_by_id(&mut slot);
        for (id, &i) in slot.iter().enumerate() {
            p.set_motion_state(i, std::array::from_fn(|k| v(id, k)));
            self.contact[id] = v(id, 7);
            self.velocity[id] = v(id, 8);
            self.hydro[id] = Hydro {
                force: v(id, 9),
                torque: v(id, 10),
                velocity: v(id, 11),
                omega: v(id, 12),
            };
        }
        Ok(())
    }

    /// The velocity of the sphere with `id` over the last step: its
    /// displacement / Δt (m/s). The fluid sees the spheres move with it: the
    /// DEM's instantaneous velocity of a sphere resting on a wall oscillates
    /// with its contact, tens of times per fluid step, and sampling it would
    /// feed that oscillation back through the held force.
    pub fn velocity(&self, id: usize) -> DVec3 {
        self.velocity[id]
    }

    /// The next step length: the fluid's advective limit, with the spheres'
    /// speed in it, capped at `max_dt` (s).
    pub fn next_dt(&self, max_dt: f64) -> f64 {
        let h = self.fluid.h();
        let v = self.velocity.iter().map(|v| v.length()).fold(0.0, f64::max);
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
                vel: self.velocity[p.id[i] as usize],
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
        let (mu, h) = (self.lubrication_viscosity_pa_s, self.fluid.h());
        let (world, stepper, hydro, velocity, lub, rho_f, dem_dt_max) = (
            &mut self.world,
            &mut self.stepper,
            &mut self.hydro,
            &mut self.velocity,
            &mut self.lubrication,
            self.rho_f,
            self.dem_dt_max,
        );
        let mut contact = vec![DVec3::ZERO; self.contact.len()];
        let mut substeps = 0;
        let info =
            self.fluid
                .step_with(dt, DVec3::ZERO, &mut self.immersed, |u_hat, immersed| {
                    let p = &mut world.particles;
                    // The held force by id (the DEM may reorder its spheres).
                    let mut held = vec![DVec3::ZERO; p.len()];
                    for i in 0..p.len() {
                        let hy = immersed.hydro[i];
                        let buoyancy = -rho_f * immersed.bodies[i].volume() * g;
                        held[p.id[i] as usize] = hy.force + buoyancy;
                        p.external_torque[i] = hy.torque;
                        hydro[p.id[i] as usize] = hy;
                    }
                    substeps = (dt / dem_dt_max).ceil().max(1.0) as usize;
                    world.dt = dt / substeps as f64;
                    // The DEM keeps its order over the fluid step: the spheres'
                    // order may change only when it rebuilds its lists, so map
                    // by id.
                    let ids: Vec<u32> = world.particles.id.clone();
                    let start: Vec<DVec3> = world.particles.pos.clone();
                    for _ in 0..substeps {
                        lub.compute(world, mu, h);
                        let p = &mut world.particles;
                        for i in 0..p.len() {
                            p.external_force[i] = held[p.id[i] as usize] + lub.force[i];
                        }
                        stepper.step(world);
                        let p = &world.particles;
                        for i in 0..p.len() {
                            contact[p.id[i] as usize] +=
                                p.force[i] - p.mass[i] * g - p.external_force[i];
                        }
                    }
                    let p = &world.particles;
                    let mut slot = Vec::new();
                    p.slots_by_id(&mut slot);
                    let motion: Vec<(DVec3, DVec3)> = ids
                        .iter()
                        .zip(&start)
                        .map(|(&id, &x0)| {
                            let i = slot[id as usize];
                            let v = (p.pos[i] - x0) / dt;
                            velocity[id as usize] = v;
                            (v, p.omega[i])
                        })
                        .collect();
                    immersed.set_rigid(u_hat, &motion);
                    Ok(())
                })?;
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
    use crate::couple::fluid::FluidParams;

    /// The ten Cate cases at any resolution, printed (not a check: the CI
    /// check is `porelab couple` on E2, tests/couple_cli.rs; these figures
    /// are in docs/verification.md):
    /// `CPD=6 CASE=0 cargo test --release -p porelab --lib ten_cate_cases -- --ignored --nocapture`
    /// (CASE 0–3 for E1–E4, CPD cells per diameter: 6, 7.5, 9, 12 or 15;
    /// T_END the simulated time, 4 s; MAX_DT the longest step, 0.01 s;
    /// WIDTH_M the box's width, 0.1 m; HEIGHT_M its height, 0.16 m, the
    /// release height staying 0.1275 m).
    #[test]
    #[ignore = "minutes per case; a documented command"]
    fn ten_cate_cases() {
        let cpd: f64 = std::env::var("CPD").map_or(6.0, |s| s.parse().unwrap());
        let case: usize = std::env::var("CASE").map_or(1, |s| s.parse().unwrap());
        let t_end: f64 = std::env::var("T_END").map_or(4.0, |s| s.parse().unwrap());
        let oil = ten_cate::CASES[case];
        let width: f64 =
            std::env::var("WIDTH_M").map_or(ten_cate::BOX_M[0], |s| s.parse().unwrap());
        let height: f64 =
            std::env::var("HEIGHT_M").map_or(ten_cate::BOX_M[2], |s| s.parse().unwrap());
        let box_m = [width, width, height];
        let mut s = ten_cate::setup_in(&oil, cpd, FluidParams::default(), box_m).unwrap();
        let clock = std::time::Instant::now();
        let mut vmax: f64 = 0.0;
        let max_dt: f64 = std::env::var("MAX_DT").map_or(0.01, |s| s.parse().unwrap());
        while s.time() < t_end {
            let dt = s.next_dt(max_dt);
            let info = s.step(dt).unwrap();
            vmax = vmax.max(-s.velocity(0).z);
            if s.fluid.steps.is_multiple_of(10) {
                eprintln!(
                    "t {:.3} z {:.4} vz {:.4} ({:+.1} %) {:?} {:.2} s/step",
                    s.time(),
                    s.world.particles.pos[0].z,
                    s.velocity(0).z,
                    100.0 * (vmax / oil.terminal_velocity_m_s - 1.0),
                    info,
                    clock.elapsed().as_secs_f64() / s.fluid.steps as f64
                );
            }
        }
    }
}
