//! Sphere storage, structure of arrays: one vector per field, indexed by particle.

use glam::DVec3;
use std::f64::consts::PI;

/// The spheres of a DEM world.
#[derive(Clone, Debug, Default)]
pub struct Particles {
    /// Centre position (m).
    pub pos: Vec<DVec3>,
    /// Velocity (m/s).
    pub vel: Vec<DVec3>,
    /// Angular velocity (rad/s).
    pub omega: Vec<DVec3>,
    /// Total force of the last force evaluation (N).
    pub force: Vec<DVec3>,
    /// Total torque of the last force evaluation (N m).
    pub torque: Vec<DVec3>,
    /// Force from outside the DEM, e.g. the fluid's (N), added every step.
    pub external_force: Vec<DVec3>,
    /// Torque from outside the DEM (N m), added every step.
    pub external_torque: Vec<DVec3>,
    /// Radius (m).
    pub radius: Vec<f64>,
    /// Mass (kg).
    pub mass: Vec<f64>,
    /// 1 / mass (1/kg).
    pub inv_mass: Vec<f64>,
    /// 1 / moment of inertia, I = 2/5 m r² (1/(kg m²)).
    pub inv_inertia: Vec<f64>,
    /// Index of the solid material in the world's material table.
    pub material: Vec<u16>,
    /// Deposition layer index (0 for particles not placed by a layer).
    pub layer: Vec<u32>,
    /// Stable identity: the order in which the sphere was added. The world reorders
    /// its spheres in space for cache locality; `id` recovers the input order.
    pub id: Vec<u32>,
}

/// The motion fields of sphere `$i` of `$p` in checkpoint order, as one
/// array: read as a value, or assigned to as a whole.
macro_rules! motion_fields {
    ($p:expr, $i:expr) => {
        [
            $p.pos[$i],
            $p.vel[$i],
            $p.omega[$i],
            $p.force[$i],
            $p.torque[$i],
            $p.external_force[$i],
            $p.external_torque[$i],
        ]
    };
}

impl Particles {
    /// Number of spheres.
    pub fn len(&self) -> usize {
        self.pos.len()
    }

    /// True when there are no spheres.
    pub fn is_empty(&self) -> bool {
        self.pos.is_empty()
    }

    /// Adds a sphere at rest and returns its index.
    pub fn push(
        &mut self,
        pos: DVec3,
        radius: f64,
        density: f64,
        material: u16,
        layer: u32,
    ) -> usize {
        let mass = density * 4.0 / 3.0 * PI * radius.powi(3);
        self.pos.push(pos);
        self.vel.push(DVec3::ZERO);
        self.omega.push(DVec3::ZERO);
        self.force.push(DVec3::ZERO);
        self.torque.push(DVec3::ZERO);
        self.external_force.push(DVec3::ZERO);
        self.external_torque.push(DVec3::ZERO);
        self.radius.push(radius);
        self.mass.push(mass);
        self.inv_mass.push(1.0 / mass);
        self.inv_inertia.push(1.0 / (0.4 * mass * radius * radius));
        self.material.push(material);
        self.layer.push(layer);
        self.id.push(self.id.len() as u32);
        self.len() - 1
    }

    /// What a continued run needs of sphere `i`'s motion: position,
    /// velocity, angular velocity, the last force and torque, and the
    /// external force and torque, in that order.
    pub fn motion_state(&self, i: usize) -> [DVec3; 7] {
        motion_fields!(self, i)
    }

    /// Sets what [`Self::motion_state`] returns.
    pub fn set_motion_state(&mut self, i: usize, s: [DVec3; 7]) {
        motion_fields!(self, i) = s;
    }

    /// Fills `slot` with the storage index of each sphere by id:
    /// `slot[id[i]] = i` (the inverse of `id`).
    pub fn slots_by_id(&self, slot: &mut Vec<usize>) {
        slot.clear();
        slot.resize(self.len(), 0);
        for (i, &id) in self.id.iter().enumerate() {
            slot[id as usize] = i;
        }
    }

    /// Reorders every field: sphere `k` of the result is sphere `perm[k]` of `self`.
    pub fn permute(&mut self, perm: &[u32]) {
        permute(&mut self.pos, perm);
        permute(&mut self.vel, perm);
        permute(&mut self.omega, perm);
        permute(&mut self.force, perm);
        permute(&mut self.torque, perm);
        permute(&mut self.external_force, perm);
        permute(&mut self.external_torque, perm);
        permute(&mut self.radius, perm);
        permute(&mut self.mass, perm);
        permute(&mut self.inv_mass, perm);
        permute(&mut self.inv_inertia, perm);
        permute(&mut self.material, perm);
        permute(&mut self.layer, perm);
        permute(&mut self.id, perm);
    }

    /// A copy in input order (sorted by `id`), for output.
    pub fn in_input_order(&self) -> Particles {
        let mut perm: Vec<u32> = (0..self.len() as u32).collect();
        perm.sort_by_key(|&k| self.id[k as usize]);
        let mut p = self.clone();
        p.permute(&perm);
        p
    }

    /// Total translational + rotational kinetic energy (J).
    pub fn kinetic_energy(&self) -> f64 {
        (0..self.len())
            .map(|i| {
                0.5 * self.mass[i] * self.vel[i].length_squared()
                    + 0.5 / self.inv_inertia[i] * self.omega[i].length_squared()
            })
            .sum()
    }

    /// Total linear momentum (kg m/s).
    pub fn momentum(&self) -> DVec3 {
        (0..self.len()).map(|i| self.mass[i] * self.vel[i]).sum()
    }

    /// Largest speed (m/s).
    pub fn max_speed(&self) -> f64 {
        self.vel.iter().map(|v| v.length()).fold(0.0, f64::max)
    }

    /// Height of the highest sphere surface point, max(z + r) (m); −∞ when empty.
    pub fn highest_point(&self) -> f64 {
        self.pos
            .iter()
            .zip(&self.radius)
            .map(|(p, r)| p.z + r)
            .fold(f64::NEG_INFINITY, f64::max)
    }

    /// Total solid volume (m³).
    pub fn solid_volume(&self) -> f64 {
        self.radius.iter().map(|r| 4.0 / 3.0 * PI * r.powi(3)).sum()
    }
}

/// Reorders `v`: element `k` of the result is element `perm[k]` of `v`.
pub fn permute<T: Copy>(v: &mut Vec<T>, perm: &[u32]) {
    let old = std::mem::take(v);
    v.extend(perm.iter().map(|&k| old[k as usize]));
}
