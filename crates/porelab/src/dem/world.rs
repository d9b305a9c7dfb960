//! The DEM world (state) and the [`Stepper`] that advances it (scratch only).
//!
//! Integration is velocity Verlet (kick–drift–kick) for translation and
//! rotation; spheres have isotropic inertia I = 2/5 m r², so no orientation is
//! needed. Tangential springs advance with the mid-step velocity; viscous
//! forces, which belong to the end of the step, use the predicted end-of-step
//! velocity v(t+Δt) ≈ v(t+Δt/2) + ½Δt a(t), which keeps the damped rebound
//! second-order accurate (with the half-step velocity alone a restitution of
//! 0.2 comes out 3 % low at 50 steps per contact). Each step:
//!
//! 1. v += ½Δt F/m, ω += ½Δt T/I, x += Δt v (and the same for the plate);
//!    the end-of-step velocity is predicted;
//! 2. the Verlet list is rebuilt if a sphere moved more than skin/2;
//! 3. pair forces, in parallel over fixed chunks of pairs, one evaluation per
//!    pair (the touching ones four at a time, `pair_forces.rs`), written
//!    to a per-pair buffer (F_ij = −F_ji exactly);
//! 4. in parallel per sphere: gather of its pair forces in a fixed order (the
//!    pair list's adjacency, so the sum does not depend on the thread count),
//!    gravity, wall contacts and the second half-kick.

use super::contact::{
    contact_force, rolling_torque, ContactKinematics, ContactModel, Hertz, LaneConstants, Law,
    Linear, PairConstants,
};
use super::lanes::{Row4, V3};
use super::neighbors::{remap_pairs, CellGrid, PairList, PairState, CHUNK, SECOND};
use super::pair_forces::{pair_forces_chunk, pair_forces_chunk_rolling, SphereMotion, SphereState};
use super::particles::{permute, Particles};
use super::timestep;
use super::walls::{
    contact_sphere_ceiling, contact_sphere_cylinder, contact_sphere_floor, contact_sphere_sides,
    MouldMotion, Plate, WallContact, Walls, WALL_SLOTS,
};
use crate::error::{Error, Result};
use crate::material::Solid;
use glam::DVec3;
use rayon::prelude::*;

/// Worlds with at least this many spheres are reordered into cell order at every
/// neighbour-list build (below it everything fits in cache and indices stay put).
pub const REORDER_MIN_SPHERES: usize = 1024;

/// Construction parameters of a [`World`].
#[derive(Clone, Debug, PartialEq)]
pub struct WorldParams {
    /// Particle materials; a sphere's `material` indexes this list.
    pub solids: Vec<Solid>,
    /// Material of the mould and plate (sphere–wall friction and restitution).
    pub wall_solid: Solid,
    /// Contact model.
    pub model: ContactModel,
    /// Gravity (m/s²).
    pub gravity: DVec3,
    /// Verlet skin as a fraction of the smallest radius added (default 0.4: a list
    /// survives a displacement of 0.2 r_min, tens to thousands of steps).
    pub skin_fraction: f64,
}

impl WorldParams {
    /// One particle solid, one wall solid, Hertz–Mindlin, standard gravity.
    pub fn new(solid: Solid, wall_solid: Solid) -> Self {
        WorldParams {
            solids: vec![solid],
            wall_solid,
            model: ContactModel::HertzMindlin,
            gravity: DVec3::new(0.0, 0.0, -crate::material::STANDARD_GRAVITY_M_S2),
            skin_fraction: 0.4,
        }
    }
}

/// Time-step limits of a world (s).
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct TimeStepLimits {
    /// Rayleigh time of the smallest sphere (Hertz model only; infinite otherwise).
    pub rayleigh_s: f64,
    /// Shortest contact duration at the reference impact speed.
    pub contact_s: f64,
    /// The automatic step.
    pub auto_s: f64,
    /// The largest step accepted.
    pub max_s: f64,
}

/// Particles, walls, contact history and time of a DEM simulation.
#[derive(Clone, Debug)]
pub struct World {
    /// The spheres.
    pub particles: Particles,
    /// Mould and plate.
    pub walls: Walls,
    /// Gravity (m/s²).
    pub gravity: DVec3,
    /// Simulated time (s).
    pub time: f64,
    /// Time step (s).
    pub dt: f64,
    params: WorldParams,
    skin: f64,
    pair_table: Vec<PairConstants>,
    /// `pair_table` as rows for the lanes ([`LaneConstants::row`]).
    pair_table_rows: Vec<Row4>,
    wall_table: Vec<PairConstants>,
    pairs: PairList,
    wall_state: Vec<[PairState; WALL_SLOTS]>,
    /// Bit s set when sphere i has history with wall slot s (the state is then
    /// read and written; otherwise it is known to be zero and not touched).
    wall_touch: Vec<u8>,
    rolling: bool,
    ref_pos: Vec<DVec3>,
    list_valid: bool,
}

impl World {
    /// An empty world; validates the materials.
    pub fn new(params: WorldParams) -> Result<Self> {
        if params.solids.is_empty() {
            return Err(Error::invalid(
                "solids",
                "[]",
                "at least one particle material is needed",
            ));
        }
        for (k, s) in params.solids.iter().enumerate() {
            s.validate(
                if params.solids.len() == 1 {
                    "particles".into()
                } else {
                    format!("particles[{k}]")
                }
                .as_str(),
            )?;
        }
        params.wall_solid.validate("wall")?;
        if let ContactModel::LinearSpringDashpot {
            normal_stiffness_n_m,
            tangential_stiffness_n_m,
        } = params.model
        {
            crate::error::require_positive("contact.normal_stiffness_n_m", normal_stiffness_n_m)?;
            crate::error::require_positive(
                "contact.tangential_stiffness_n_m",
                tangential_stiffness_n_m,
            )?;
        }
        crate::error::require_range("skin_fraction", params.skin_fraction, 0.01, 2.0)?;
        let m = params.solids.len();
        let mut pair_table = Vec::with_capacity(m * m);
        for a in &params.solids {
            for b in &params.solids {
                pair_table.push(PairConstants::particle_particle(a, b, &params.model));
            }
        }
        let wall_table: Vec<PairConstants> = params
            .solids
            .iter()
            .map(|s| PairConstants::particle_wall(s, &params.wall_solid, &params.model))
            .collect();
        let rolling = pair_table
            .iter()
            .chain(&wall_table)
            .any(|pc| pc.rolling_friction > 0.0);
        Ok(World {
            particles: Particles::default(),
            walls: Walls::default(),
            gravity: params.gravity,
            time: 0.0,
            dt: 0.0,
            skin: f64::INFINITY,
            params,
            pair_table_rows: pair_table.iter().map(LaneConstants::row).collect(),
            pair_table,
            wall_table,
            pairs: PairList::default(),
            wall_state: Vec::new(),
            ref_pos: Vec::new(),
            list_valid: false,
            wall_touch: Vec::new(),
            rolling,
        })
    }

    /// The parameters the world was built with.
    pub fn params(&self) -> &WorldParams {
        &self.params
    }

    /// Adds a sphere at rest; returns its index.
    pub fn add_sphere(&mut self, pos: DVec3, radius: f64, material: u16, layer: u32) -> usize {
        let rho = self.params.solids[material as usize].density_kg_m3;
        self.wall_state.push([PairState::default(); WALL_SLOTS]);
        self.wall_touch.push(0);
        self.skin = self.skin.min(self.params.skin_fraction * radius);
        self.list_valid = false;
        self.particles.push(pos, radius, rho, material, layer)
    }

    /// Appends the whole state of the world as numbers, for a checkpoint:
    /// the time, every sphere in id order (radius, material, layer, position,
    /// velocity, angular velocity, force, torque and external force and
    /// torque), the plate, the mould's motion, and the contact state
    /// ([`Self::save_contacts`]). [`Self::restore_state`] continues the run
    /// bit for bit.
    pub fn save_state(&self, out: &mut Vec<f64>) {
        out.push(self.time);
        let p = &self.particles;
        out.push(p.len() as f64);
        let mut slot = Vec::new();
        p.slots_by_id(&mut slot);
        for &i in &slot {
            out.extend([p.radius[i], p.material[i] as f64, p.layer[i] as f64]);
            for v in p.motion_state(i) {
                out.extend_from_slice(&v.to_array());
            }
        }
        match self.walls.plate {
            Some(pl) => out.extend([
                1.0,
                pl.z,
                pl.vz,
                pl.mass,
                pl.applied_force_n,
                pl.contact_force_n,
            ]),
            None => out.push(0.0),
        }
        match self.walls.motion {
            MouldMotion::Static => out.push(0.0),
            MouldMotion::Sinusoid {
                amplitude_m,
                frequency_hz,
                start_s,
                cycles,
                ramp_cycles,
            } => out.extend([
                1.0,
                amplitude_m,
                frequency_hz,
                start_s,
                cycles as f64,
                ramp_cycles as f64,
            ]),
        }
        self.save_contacts(out);
    }

    /// Restores what [`Self::save_state`] wrote into a world built with the
    /// same parameters, walls and time step and holding no sphere yet.
    pub fn restore_state<'a>(&mut self, values: &mut impl Iterator<Item = &'a f64>) -> Result<()> {
        let bad = || Error::Procedure("the checkpoint's world does not fit this experiment".into());
        if !self.particles.is_empty() {
            return Err(bad());
        }
        let mut next = || values.next().copied().ok_or_else(bad);
        let time = next()?;
        let n = next()?;
        if !(n >= 0.0 && n < u32::MAX as f64 && n.fract() == 0.0) {
            return Err(bad());
        }
        let mut kinematics = Vec::with_capacity(n as usize);
        for _ in 0..n as usize {
            let (radius, material, layer) = (next()?, next()?, next()?);
            if !(radius > 0.0 && (material as usize) < self.params.solids.len() && layer >= 0.0) {
                return Err(bad());
            }
            let mut v = [DVec3::ZERO; 7];
            for x in v.iter_mut() {
                *x = DVec3::new(next()?, next()?, next()?);
            }
            self.add_sphere(v[0], radius, material as u16, layer as u32);
            kinematics.push(v);
        }
        for (i, v) in kinematics.into_iter().enumerate() {
            self.particles.set_motion_state(i, v);
        }
        self.walls.plate = match next()? != 0.0 {
            false => None,
            true => Some(Plate {
                z: next()?,
                vz: next()?,
                mass: next()?,
                applied_force_n: next()?,
                contact_force_n: next()?,
            }),
        };
        self.walls.motion = match next()? != 0.0 {
            false => MouldMotion::Static,
            true => MouldMotion::Sinusoid {
                amplitude_m: next()?,
                frequency_hz: next()?,
                start_s: next()?,
                cycles: next()? as u64,
                ramp_cycles: next()? as u64,
            },
        };
        self.time = time;
        self.restore_contacts(values)
    }

    /// Appends the contact state a continued run needs beyond the spheres'
    /// kinematics, as numbers: the storage order (ids), each sphere's wall
    /// springs and the neighbour list's reference position, and the pair
    /// list with its tangential springs and rolling torques. With it,
    /// [`Self::restore_contacts`] continues a run bit for bit.
    pub fn save_contacts(&self, out: &mut Vec<f64>) {
        let n = self.particles.len();
        out.push(n as f64);
        out.extend(self.particles.id.iter().map(|&i| i as f64));
        let valid = self.list_valid && self.ref_pos.len() == n;
        out.push(valid as u8 as f64);
        for k in 0..n {
            out.push(self.wall_touch[k] as f64);
            for st in &self.wall_state[k] {
                out.extend_from_slice(&st.shear.to_array());
                out.extend_from_slice(&st.roll.to_array());
            }
            let r = if valid { self.ref_pos[k] } else { DVec3::ZERO };
            out.extend_from_slice(&r.to_array());
        }
        let pl = &self.pairs;
        out.push(pl.ij.len() as f64);
        for (ij, sh) in pl.ij.iter().zip(&pl.shear) {
            out.extend([ij[0] as f64, ij[1] as f64]);
            out.extend_from_slice(&sh.to_array());
        }
        out.push(pl.roll.len() as f64);
        for r in &pl.roll {
            out.extend_from_slice(&r.to_array());
        }
    }

    /// Restores what [`Self::save_contacts`] wrote, into a world set up with
    /// the same spheres in id order (before its first step), from `values`.
    pub fn restore_contacts<'a>(
        &mut self,
        values: &mut impl Iterator<Item = &'a f64>,
    ) -> Result<()> {
        let bad = || {
            Error::Procedure(
                "the checkpoint's contacts do not fit this experiment's spheres".into(),
            )
        };
        let mut next = || values.next().copied().ok_or_else(bad);
        let n = self.particles.len();
        if next()? as usize != n {
            return Err(bad());
        }
        let mut perm = Vec::with_capacity(n);
        for _ in 0..n {
            let id = next()?;
            if id < 0.0 || id as usize >= n {
                return Err(bad());
            }
            perm.push(id as u32);
        }
        // The world was set up in id order: slot k takes sphere perm[k].
        if self
            .particles
            .id
            .iter()
            .enumerate()
            .any(|(k, &i)| i as usize != k)
        {
            return Err(bad());
        }
        self.particles.permute(&perm);
        let valid = next()? != 0.0;
        let v3 = |next: &mut dyn FnMut() -> Result<f64>| -> Result<DVec3> {
            Ok(DVec3::new(next()?, next()?, next()?))
        };
        self.ref_pos.clear();
        for k in 0..n {
            self.wall_touch[k] = next()? as u8;
            for st in self.wall_state[k].iter_mut() {
                st.shear = v3(&mut next)?;
                st.roll = v3(&mut next)?;
            }
            self.ref_pos.push(v3(&mut next)?);
        }
        let m = next()? as usize;
        let pl = &mut self.pairs;
        pl.ij.clear();
        pl.shear.clear();
        for _ in 0..m {
            let (i, j) = (next()?, next()?);
            if i as usize >= n || j as usize >= n {
                return Err(bad());
            }
            pl.ij.push([i as u32, j as u32]);
            pl.shear.push(v3(&mut next)?);
        }
        let rl = next()? as usize;
        pl.roll.clear();
        for _ in 0..rl {
            pl.roll.push(v3(&mut next)?);
        }
        pl.index(n);
        self.list_valid = valid;
        if !valid {
            self.ref_pos.clear();
        }
        Ok(())
    }

    /// Forces a rebuild of the neighbour list at the next step (after moving spheres by hand).
    pub fn invalidate_neighbors(&mut self) {
        self.list_valid = false;
    }

    /// Time-step limits for spheres of radius ≥ `r_min` (m) impacting at ≤ `v_ref` (m/s).
    pub fn time_step_limits(&self, r_min: f64, v_ref: f64) -> TimeStepLimits {
        let mut rayleigh = f64::INFINITY;
        let mut contact = f64::INFINITY;
        for (k, s) in self.params.solids.iter().enumerate() {
            let m = s.density_kg_m3 * 4.0 / 3.0 * std::f64::consts::PI * r_min.powi(3);
            let e_star_pp = self.pair_table[k * self.params.solids.len() + k].e_star;
            let e_star_w = self.wall_table[k].e_star;
            match self.params.model {
                ContactModel::HertzMindlin => {
                    rayleigh = rayleigh.min(timestep::rayleigh_time(r_min, s));
                    contact = contact
                        .min(timestep::hertz_contact_time(
                            e_star_pp,
                            0.5 * r_min,
                            0.5 * m,
                            v_ref,
                        ))
                        .min(timestep::hertz_contact_time(e_star_w, r_min, m, v_ref));
                }
                ContactModel::LinearSpringDashpot {
                    normal_stiffness_n_m,
                    ..
                } => {
                    contact =
                        contact.min(timestep::linear_contact_time(normal_stiffness_n_m, 0.5 * m));
                }
            }
        }
        let steps = match self.params.model {
            ContactModel::HertzMindlin => timestep::STEPS_PER_CONTACT,
            ContactModel::LinearSpringDashpot { .. } => timestep::STEPS_PER_CONTACT_LINEAR,
        };
        TimeStepLimits {
            rayleigh_s: rayleigh,
            contact_s: contact,
            auto_s: (timestep::SAFETY_RAYLEIGH * rayleigh).min(contact / steps),
            max_s: rayleigh.min(contact / timestep::MIN_STEPS_PER_CONTACT),
        }
    }

    /// Sets the time step: `requested` if given and stable, else the automatic one.
    pub fn set_time_step(
        &mut self,
        requested: Option<f64>,
        limits: &TimeStepLimits,
    ) -> Result<f64> {
        self.dt = match requested {
            None => limits.auto_s,
            Some(dt) => {
                crate::error::require_positive("time_step_s", dt)?;
                if dt > limits.max_s {
                    let reason = if limits.max_s == limits.rayleigh_s {
                        "the Rayleigh time of the smallest sphere".to_string()
                    } else {
                        format!(
                            "1/{} of the shortest contact duration",
                            timestep::MIN_STEPS_PER_CONTACT
                        )
                    };
                    return Err(Error::UnstableTimeStep {
                        dt_s: dt,
                        limit_s: limits.max_s,
                        reason,
                    });
                }
                dt
            }
        };
        Ok(self.dt)
    }

    /// Number of sphere–sphere contacts (overlapping pairs) in the current list.
    pub fn contact_count(&self) -> usize {
        let p = &self.particles;
        self.pairs
            .ij
            .iter()
            .filter(|[i, j]| {
                let (i, j) = (*i as usize, *j as usize);
                let s = p.radius[i] + p.radius[j];
                p.pos[i].distance_squared(p.pos[j]) < s * s
            })
            .count()
    }

    /// The overlaps of the current state as fractions of the radius: sphere
    /// pairs (δ / the smaller radius) and sphere–wall contacts (δ / r). A
    /// softened modulus shows here first: Hertz overlaps scale as E^(−2/3).
    pub fn overlaps(&self) -> Overlaps {
        let p = &self.particles;
        let mut o = Overlaps::default();
        let mut contacts = 0usize;
        for &[i, j] in &self.pairs.ij {
            let (i, j) = (i as usize, j as usize);
            let (ri, rj) = (p.radius[i], p.radius[j]);
            let delta = ri + rj - p.pos[i].distance(p.pos[j]);
            if delta > 0.0 {
                let f = delta / ri.min(rj);
                o.sphere_max = o.sphere_max.max(f);
                o.sphere_mean += f;
                contacts += 1;
            }
        }
        if contacts > 0 {
            o.sphere_mean /= contacts as f64;
        }
        let walls = WallsNow::of(self);
        for k in 0..p.len() {
            for (c, _) in walls
                .contacts(p.pos[k], p.radius[k], p.mass[k])
                .iter()
                .flatten()
            {
                o.wall_max = o.wall_max.max(c.delta / p.radius[k]);
            }
        }
        o
    }

    /// Number of pairs in the Verlet list.
    pub fn pair_count(&self) -> usize {
        self.pairs.ij.len()
    }
}

/// Overlaps of a state, as fractions of the sphere radius.
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize)]
pub struct Overlaps {
    /// Largest sphere–sphere overlap / the smaller radius of the pair.
    pub sphere_max: f64,
    /// Mean over the sphere–sphere contacts.
    pub sphere_mean: f64,
    /// Largest sphere–wall overlap (base, mould, plate, sides) / radius.
    pub wall_max: f64,
}

/// Advances a [`World`]; holds only scratch memory and can be recreated at any time.
#[derive(Debug, Default)]
pub struct Stepper {
    grid: CellGrid,
    /// The spheres' motion at mid-step and predicted at the end of the step.
    motion: Vec<SphereMotion>,
    /// The spheres' centres and radii, packed for the contact search.
    centre_radius: Vec<Row4>,
    /// Per pair: force on the first sphere and n × F_t (the torques are r_i and r_j
    /// times it).
    pair_out: Vec<[DVec3; 2]>,
    /// Per pair, with rolling resistance only: rolling torque on the first sphere.
    roll_out: Vec<DVec3>,
    plate_fz: Vec<f64>,
    /// Number of neighbour-list builds so far (for diagnostics).
    pub rebuilds: u64,
    /// Wall-clock time spent in each stage of the step.
    pub timings: StepTimings,
}

/// Wall-clock seconds spent per stage of [`Stepper::step`].
#[derive(Clone, Copy, Debug, Default, serde::Serialize)]
pub struct StepTimings {
    /// Half-kick and drift.
    pub kick_drift_s: f64,
    /// Neighbour-list builds (with reordering).
    pub neighbors_s: f64,
    /// Sphere–sphere contact forces.
    pub pair_forces_s: f64,
    /// Force gathering, walls, second half-kick.
    pub gather_walls_kick_s: f64,
}

impl Stepper {
    /// A stepper with empty scratch memory.
    pub fn new() -> Self {
        Self::default()
    }

    /// Advances `w` by `n` steps.
    pub fn run(&mut self, w: &mut World, n: u64) {
        for _ in 0..n {
            self.step(w);
        }
    }

    /// Advances `w` by one time step.
    pub fn step(&mut self, w: &mut World) {
        assert!(
            w.dt > 0.0,
            "World::set_time_step must be called before stepping"
        );
        let t0 = std::time::Instant::now();
        let max_disp2 = self.kick_drift(w);
        w.time += w.dt;
        let t1 = std::time::Instant::now();
        self.timings.kick_drift_s += (t1 - t0).as_secs_f64();
        let half_skin = 0.5 * w.skin;
        if !w.list_valid || max_disp2 > half_skin * half_skin {
            if w.particles.len() >= REORDER_MIN_SPHERES {
                let perm = self
                    .grid
                    .cell_order(&w.particles.pos, &w.particles.radius, w.skin);
                w.particles.permute(&perm);
                permute(&mut w.wall_state, &perm);
                permute(&mut w.wall_touch, &perm);
                remap_pairs(&mut w.pairs, &perm);
                // This step's motion (with the predicted end-of-step velocities)
                // follows the spheres.
                permute(&mut self.motion, &perm);
                permute(&mut self.centre_radius, &perm);
            }
            if w.rolling && w.pairs.roll.len() != w.pairs.ij.len() {
                w.pairs.roll.resize(w.pairs.ij.len(), DVec3::ZERO);
            }
            self.grid
                .rebuild(&w.particles.pos, &w.particles.radius, w.skin, &mut w.pairs);
            w.ref_pos.clone_from(&w.particles.pos);
            w.list_valid = true;
            self.rebuilds += 1;
        }
        self.timings.neighbors_s += t1.elapsed().as_secs_f64();
        match w.params.model {
            ContactModel::HertzMindlin => self.forces_and_kick(w, Hertz),
            ContactModel::LinearSpringDashpot {
                normal_stiffness_n_m,
                tangential_stiffness_n_m,
            } => self.forces_and_kick(
                w,
                Linear {
                    kn: normal_stiffness_n_m,
                    kt: tangential_stiffness_n_m,
                },
            ),
        }
    }

    /// Steps 3–5 with the law as a type parameter (monomorphised hot loops).
    fn forces_and_kick<L: Law>(&mut self, w: &mut World, law: L) {
        let t0 = std::time::Instant::now();
        self.pair_forces(w, law);
        let t1 = std::time::Instant::now();
        // Rolling resistance is a type-level switch, so the gather's test compiles out.
        if w.rolling {
            self.walls_and_kick::<L, true>(w, law);
        } else {
            self.walls_and_kick::<L, false>(w, law);
        }
        self.timings.pair_forces_s += (t1 - t0).as_secs_f64();
        self.timings.gather_walls_kick_s += t1.elapsed().as_secs_f64();
    }

    /// First half-kick and drift; returns the largest squared displacement since the
    /// last neighbour-list build.
    fn kick_drift(&mut self, w: &mut World) -> f64 {
        let dt = w.dt;
        let h = 0.5 * dt;
        let p = &mut w.particles;
        let (force, torque, inv_mass, inv_inertia, radius, mass) = (
            &p.force,
            &p.torque,
            &p.inv_mass,
            &p.inv_inertia,
            &p.radius,
            &p.mass,
        );
        let ref_pos = &w.ref_pos;
        let valid = w.list_valid && ref_pos.len() == p.pos.len();
        self.motion.resize(p.len(), SphereMotion::default());
        self.centre_radius.resize(p.len(), Row4::default());
        let max_disp2 = p
            .pos
            .par_chunks_mut(CHUNK)
            .zip(p.vel.par_chunks_mut(CHUNK))
            .zip(p.omega.par_chunks_mut(CHUNK))
            .zip(self.motion.par_chunks_mut(CHUNK))
            .zip(self.centre_radius.par_chunks_mut(CHUNK))
            .enumerate()
            .map(|(c, ((((pos, vel), omega), motion), centre_radius))| {
                let mut max_d2 = 0.0f64;
                for k in 0..pos.len() {
                    let i = c * CHUNK + k;
                    let dv = h * inv_mass[i] * force[i];
                    let dw = h * inv_inertia[i] * torque[i];
                    vel[k] += dv;
                    omega[k] += dw;
                    let (vel_end, omega_end) = (vel[k] + dv, omega[k] + dw);
                    let (r, m) = (radius[i], mass[i]);
                    motion[k] = SphereMotion::new(vel[k], vel_end, omega[k], omega_end, r, m);
                    pos[k] += dt * vel[k];
                    centre_radius[k] = Row4::new(pos[k], r);
                    if valid {
                        max_d2 = max_d2.max(pos[k].distance_squared(ref_pos[i]));
                    }
                }
                max_d2
            })
            .reduce(|| 0.0, f64::max);
        if let Some(pl) = w.walls.plate.as_mut() {
            pl.vz += h * plate_acceleration(pl, w.gravity.z);
            pl.z += dt * pl.vz;
        }
        max_disp2
    }

    fn pair_forces<L: Law>(&mut self, w: &mut World, law: L) {
        let n_pairs = w.pairs.ij.len();
        self.pair_out.resize(n_pairs, [DVec3::ZERO; 2]);
        let p = &w.particles;
        let st = SphereState {
            centre_radius: &self.centre_radius,
            motion: &self.motion,
            omega: &p.omega,
            material: &p.material,
            table: &w.pair_table,
            table_rows: &w.pair_table_rows,
            n_mat: w.params.solids.len(),
            dt: w.dt,
        };
        let pairs = &mut w.pairs;
        if w.rolling {
            self.roll_out.resize(n_pairs, DVec3::ZERO);
            pairs
                .ij
                .par_chunks(CHUNK)
                .zip(pairs.shear.par_chunks_mut(CHUNK))
                .zip(pairs.roll.par_chunks_mut(CHUNK))
                .zip(self.pair_out.par_chunks_mut(CHUNK))
                .zip(self.roll_out.par_chunks_mut(CHUNK))
                .for_each(|((((ij, shear), roll), out), roll_out)| {
                    pair_forces_chunk_rolling(law, &st, ij, (shear, roll), (out, roll_out))
                });
        } else {
            pairs
                .ij
                .par_chunks(CHUNK)
                .zip(pairs.shear.par_chunks_mut(CHUNK))
                .zip(self.pair_out.par_chunks_mut(CHUNK))
                .for_each(|((ij, shear), out)| pair_forces_chunk(law, &st, ij, shear, out));
        }
    }

    fn walls_and_kick<L: Law, const ROLLING: bool>(&mut self, w: &mut World, law: L) {
        let n = w.particles.len();
        self.plate_fz.clear();
        self.plate_fz.resize(n, 0.0);
        let walls_now = WallsNow::of(w);
        let dt = w.dt;
        let h = 0.5 * dt;
        let g = w.gravity;
        let table = &w.wall_table;
        let motion = &self.motion;
        let (pair_out, roll_out) = (&self.pair_out, &self.roll_out);
        let pairs = &w.pairs;
        let p = &mut w.particles;
        let (ext_force, ext_torque) = (&p.external_force, &p.external_torque);
        let (pos, radius, mass, inv_mass, inv_inertia, material) = (
            &p.pos,
            &p.radius,
            &p.mass,
            &p.inv_mass,
            &p.inv_inertia,
            &p.material,
        );
        p.vel
            .par_chunks_mut(CHUNK)
            .zip(p.omega.par_chunks_mut(CHUNK))
            .zip(p.force.par_chunks_mut(CHUNK))
            .zip(p.torque.par_chunks_mut(CHUNK))
            .zip(w.wall_state.par_chunks_mut(CHUNK))
            .zip(w.wall_touch.par_chunks_mut(CHUNK))
            .zip(self.plate_fz.par_chunks_mut(CHUNK))
            .enumerate()
            .for_each(
                |(c, ((((((vel, omega), force), torque), wall_state), wall_touch), plate_fz))| {
                    for k in 0..vel.len() {
                        let i = c * CHUNK + k;
                        let (x, r, m) = (pos[i], radius[i], mass[i]);
                        // Gather the pair forces in a fixed order: pairs where i is first,
                        // then pairs where i is second (force and rolling torque reversed:
                        // x + (−y) is x − y, bit for bit). One loop over both keeps the
                        // branch mispredicted at its end to one per sphere.
                        let mut f = m * g + ext_force[i];
                        let mut t = ext_torque[i];
                        let adjacent =
                            pairs.adjacent_start[i] as usize..pairs.adjacent_start[i + 1] as usize;
                        for &e in &pairs.adjacent[adjacent] {
                            let q = (e & !SECOND) as usize;
                            let sign = ((e & SECOND) as u64) << 32;
                            let o = &pair_out[q];
                            f += with_sign_flipped(o[0], sign);
                            t += r * o[1];
                            if ROLLING {
                                t += with_sign_flipped(roll_out[q], sign);
                            }
                        }
                        // Most spheres are far from every wall and have no wall history.
                        if wall_touch[k] != 0 || walls_now.near(x, r) {
                            let walls = walls_now.contacts(x, r, m);
                            let pc = &table[material[i] as usize];
                            for (slot, contact) in walls.iter().enumerate() {
                                let bit = 1u8 << slot;
                                match contact {
                                    None => {
                                        if wall_touch[k] & bit != 0 {
                                            wall_state[k][slot] = PairState::default();
                                            wall_touch[k] &= !bit;
                                        }
                                    }
                                    Some((wc, m_eff)) => {
                                        let st = &mut wall_state[k][slot];
                                        wall_touch[k] |= bit;
                                        let kin = ContactKinematics {
                                            n: wc.n.into(),
                                            delta: wc.delta,
                                            r_eff: r,
                                            m_eff: *m_eff,
                                            v_rel: (vel[k] + (r * omega[k]).cross(wc.n)
                                                - wc.wall_velocity)
                                                .into(),
                                            v_rel_end: (motion[i].vel_end()
                                                + motion[i].r_omega_end().cross(wc.n)
                                                - wc.wall_velocity)
                                                .into(),
                                        };
                                        let mut shear = V3::from(st.shear);
                                        let cf = contact_force(
                                            law,
                                            &LaneConstants::from(pc),
                                            &kin,
                                            dt,
                                            &mut shear,
                                        );
                                        st.shear = shear.into();
                                        let (force, ft) =
                                            (DVec3::from(cf.force), DVec3::from(cf.tangential));
                                        let m_roll = rolling_torque(
                                            pc,
                                            wc.n,
                                            r,
                                            cf.kn,
                                            cf.normal,
                                            omega[k],
                                            dt,
                                            &mut st.roll,
                                        );
                                        f += force;
                                        t += r * wc.n.cross(ft) + m_roll;
                                        if slot == 2 {
                                            plate_fz[k] = -force.z;
                                        }
                                    }
                                }
                            }
                        }
                        force[k] = f;
                        torque[k] = t;
                        vel[k] += h * inv_mass[i] * f;
                        omega[k] += h * inv_inertia[i] * t;
                    }
                },
            );
        if let Some(pl) = w.walls.plate.as_mut() {
            let partial: Vec<f64> = self
                .plate_fz
                .par_chunks(CHUNK)
                .map(|c| c.iter().sum())
                .collect();
            pl.contact_force_n = partial.iter().sum();
            pl.vz += h * plate_acceleration(pl, g.z);
        }
    }
}

/// The walls at one instant: where each is and how fast the moving ones go.
#[derive(Clone, Copy, Debug)]
struct WallsNow {
    base: Option<f64>,
    cylinder: Option<f64>,
    plate: Option<super::walls::Plate>,
    sides: Option<[f64; 2]>,
    /// Velocity of the shaken walls (m/s).
    u_dot: f64,
}

impl WallsNow {
    fn of(w: &World) -> Self {
        let (u, u_dot) = w.walls.motion.at(w.time);
        WallsNow {
            base: w.walls.base_z.map(|z| z + u),
            cylinder: w.walls.cylinder_radius,
            plate: w.walls.plate,
            sides: w.walls.box_xy,
            u_dot,
        }
    }

    /// False when a sphere at `x` of radius `r` touches no wall, so that
    /// [`Self::contacts`] would find none: the contact functions' own tests,
    /// written with the same operations (true may still mean no contact).
    #[inline(always)]
    fn near(&self, x: DVec3, r: f64) -> bool {
        self.base.is_some_and(|z| r - (x.z - z) > 0.0)
            || self
                .cylinder
                .is_some_and(|rc| x.x * x.x + x.y * x.y > (rc - r) * (rc - r))
            || self.plate.is_some_and(|pl| r - (pl.z - x.z) > 0.0)
            || self
                .sides
                .is_some_and(|l| x.x < r || x.y < r || x.x > l[0] - r || x.y > l[1] - r)
    }

    /// The contact of a sphere at `x` of radius `r` and mass `m` with each wall
    /// slot, with the effective mass of the pair.
    #[inline(always)]
    fn contacts(&self, x: DVec3, r: f64, m: f64) -> [Option<(WallContact, f64)>; WALL_SLOTS] {
        let u_dot = self.u_dot;
        [
            self.base
                .and_then(|z| contact_sphere_floor(x, r, z, u_dot))
                .map(|c| (c, m)),
            self.cylinder
                .and_then(|rc| contact_sphere_cylinder(x, r, rc, u_dot))
                .map(|c| (c, m)),
            self.plate.and_then(|pl| {
                contact_sphere_ceiling(x, r, pl.z, pl.vz).map(|c| (c, m * pl.mass / (m + pl.mass)))
            }),
            self.sides
                .and_then(|l| contact_sphere_sides(x, r, 0, l[0], u_dot))
                .map(|c| (c, m)),
            self.sides
                .and_then(|l| contact_sphere_sides(x, r, 1, l[1], u_dot))
                .map(|c| (c, m)),
        ]
    }
}

/// `v` with the sign bits of its components flipped by `sign` (0, or the
/// sign bit of an f64): `v` or exactly −v.
#[inline(always)]
fn with_sign_flipped(v: DVec3, sign: u64) -> DVec3 {
    let flip = |x: f64| f64::from_bits(x.to_bits() ^ sign);
    DVec3::new(flip(v.x), flip(v.y), flip(v.z))
}

/// Vertical acceleration of the plate (m/s²) under its weight, the applied load and
/// the spheres' force.
fn plate_acceleration(pl: &super::walls::Plate, gz: f64) -> f64 {
    (pl.contact_force_n - pl.applied_force_n) / pl.mass + gz
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::material::Solid;

    /// The overlaps are read off the geometry: two spheres of 1 and 0.5 mm
    /// whose centres are 1.49 mm apart overlap by 0.01 mm, 2 % of the smaller
    /// radius; the small one 0.4995 mm above the base overlaps it by 0.1 % of
    /// its radius, the large one reaches 0.003 mm into the mould of radius 5 mm
    /// (0.3 %).
    #[test]
    fn overlaps_are_fractions_of_the_radius() {
        let mut w = World::new(WorldParams::new(Solid::glass(), Solid::glass())).unwrap();
        crate::lab::install_mould(&mut w, 0.01);
        w.add_sphere(DVec3::new(-4.003e-3, 0.0, 2e-3), 1e-3, 0, 0);
        w.add_sphere(DVec3::new(-4.003e-3 + 1.49e-3, 0.0, 2e-3), 0.5e-3, 0, 0);
        w.add_sphere(DVec3::new(0.0, 0.0, 0.4995e-3), 0.5e-3, 0, 0);
        let lim = w.time_step_limits(0.5e-3, 0.5);
        w.set_time_step(None, &lim).unwrap();
        Stepper::new().step(&mut w);
        // The first step drifts under gravity alone (no force yet): nothing
        // moves measurably, and the list is built.
        let o = w.overlaps();
        assert!((o.sphere_max - 0.02).abs() < 1e-6, "{o:?}");
        assert!((o.sphere_mean - 0.02).abs() < 1e-6, "{o:?}");
        assert!((o.wall_max - 0.003).abs() < 1e-6, "{o:?}");
    }

    /// The step that reorders the spheres in space (a list rebuild with at
    /// least `REORDER_MIN_SPHERES`) evaluates every contact with each sphere's
    /// own predicted end-of-step velocity: 1100 moving, touching spheres
    /// added in a shuffled order end their first step bit for bit where the
    /// same spheres added in the order the world sorts them into (which it
    /// keeps) end it.
    #[test]
    fn reordering_keeps_each_sphere_its_own_motion() {
        let mut rng = crate::rng::Rng::new(3, 0);
        let mut spheres: Vec<(DVec3, DVec3, DVec3)> = Vec::new();
        for k in 0..1100 {
            let (a, b, c) = ((k % 11) as f64, ((k / 11) % 10) as f64, (k / 110) as f64);
            let mut v = |s: f64| DVec3::new(rng.range(-s, s), rng.range(-s, s), rng.range(-s, s));
            let x = 0.98e-3 * DVec3::new(a, b, c) + v(5e-6);
            spheres.push((x, v(0.05), v(50.0)));
        }
        for k in (1..spheres.len()).rev() {
            spheres.swap(k, rng.below(k + 1));
        }
        let step_once = |order: &[usize]| {
            let mut params = WorldParams::new(Solid::glass(), Solid::glass());
            params.gravity = DVec3::ZERO;
            let mut w = World::new(params).unwrap();
            for &k in order {
                let (x, v, omega) = spheres[k];
                let i = w.add_sphere(x, 0.5e-3, 0, k as u32);
                (w.particles.vel[i], w.particles.omega[i]) = (v, omega);
            }
            let lim = w.time_step_limits(0.5e-3, 0.5);
            w.set_time_step(None, &lim).unwrap();
            // The first step drifts, sorts, and evaluates the contacts.
            Stepper::new().step(&mut w);
            w
        };
        let shuffled: Vec<usize> = (0..spheres.len()).collect();
        let a = step_once(&shuffled);
        let sorted: Vec<usize> = a.particles.layer.iter().map(|&l| l as usize).collect();
        assert_ne!(sorted, shuffled, "the world did not reorder the spheres");
        let b = step_once(&sorted);
        assert_eq!(
            b.particles.layer, a.particles.layer,
            "the sorted order moved"
        );
        assert!(a.contact_count() > 2000, "{} contacts", a.contact_count());
        let (p, q) = (&a.particles, &b.particles);
        for (what, x, y) in [
            ("positions", &p.pos, &q.pos),
            ("velocities", &p.vel, &q.vel),
            ("angular velocities", &p.omega, &q.omega),
            ("forces", &p.force, &q.force),
            ("torques", &p.torque, &q.torque),
        ] {
            let differ = x.iter().zip(y).filter(|(u, v)| u != v).count();
            assert_eq!(differ, 0, "{differ} of {} {what} differ", x.len());
        }
    }
}
