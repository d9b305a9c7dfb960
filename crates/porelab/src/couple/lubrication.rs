//! The normal lubrication force of gaps narrower than a grid cell.
//!
//! A gap δ below one cell h is not resolved by the fluid grid. Below
//! δ_c = h the Stokes asymptote of two approaching surfaces is added,
//!
//! F = −6πμ R_e² v_n (1/δ − 1/δ_c),  δ ≥ δ_min,
//!
//! along the line of centres (sphere–wall: R_e = R; sphere–sphere:
//! R_e = R₁R₂/(R₁ + R₂)); it vanishes at δ_c, where the grid takes over
//! (Brändle de Motta et al. 2013 form). It acts at every DEM sub-step. The
//! floor δ_min is the surfaces' roughness, where the asperities touch and the
//! film stops thinning (Joseph et al. 2001); by default
//! [`DEFAULT_ROUGHNESS_M`] (1 µm, at most 10⁻² R_e), with which a steel
//! sphere's rebound off a wall follows Gondret et al. (2002) at St 50–90 and
//! neither a wall nor a sphere is rebounded from below St 10. The force
//! is explicit in the DEM step Δt, so δ_min is also kept above
//! 2 · 6πμR_e² Δt/m_e (m_e the mass, or the reduced mass of a pair): the
//! damping then takes at most half the normal velocity per sub-step, and a
//! roughness finer than the step resolves is not a source of instability.
//!
//! The sphere pairs are taken from a list of the pairs whose gap is below
//! 2h, built from a cell list when a sphere has moved h/2 since the last
//! build: no pair can come within a cell unseen, and the cost is O(N).

use crate::dem::World;
use glam::DVec3;
use std::f64::consts::PI;

/// The default roughness (m), at most 10⁻² R_e.
pub const DEFAULT_ROUGHNESS_M: f64 = 1e-6;

/// The lubrication force of every sphere of a world, with its pair list.
#[derive(Clone, Debug, Default)]
pub struct Lubrication {
    /// Pairs (by sphere id) whose gap was below the list's reach at the build.
    pairs: Vec<[u32; 2]>,
    /// Positions at the last build, by id (m).
    built_at: Vec<DVec3>,
    /// Sphere id → storage index in the world (scratch).
    slot: Vec<usize>,
    /// Force on each sphere, in the world's storage order (N).
    pub force: Vec<DVec3>,
    /// Roughness: the smallest gap the force sees (m); `None` for
    /// [`DEFAULT_ROUGHNESS_M`], at most 10⁻² R_e.
    pub roughness_m: Option<f64>,
}

/// Magnitude of the lubrication force along n (from the other surface
/// toward the sphere) for a normal approach speed `v_n` (m/s, negative when
/// closing), gap `gap` (m) floored at `floor` (m), cut-off `cutoff` (m) and
/// viscosity `mu` (Pa s).
#[inline]
pub fn normal_force(mu: f64, r_e: f64, gap: f64, floor: f64, cutoff: f64, v_n: f64) -> f64 {
    let gap = gap.max(floor);
    if gap >= cutoff {
        0.0
    } else {
        -6.0 * PI * mu * r_e * r_e * v_n * (1.0 / gap - 1.0 / cutoff)
    }
}

impl Lubrication {
    /// The pairs currently listed (by id), for the tests.
    pub fn pair_count(&self) -> usize {
        self.pairs.len()
    }

    /// Computes [`Self::force`] for the world now, at viscosity `mu` (Pa s)
    /// and cut-off `h` (m): gaps to the base, to the sides of a box mould,
    /// and between spheres.
    pub fn compute(&mut self, world: &World, mu: f64, h: f64) {
        let p = &world.particles;
        let n = p.len();
        self.force.clear();
        self.force.resize(n, DVec3::ZERO);
        if mu == 0.0 || n == 0 {
            return;
        }
        let f = &mut self.force;
        let walls = &world.walls;
        let rough = self.roughness_m;
        let stable = 2.0 * 6.0 * PI * mu * world.dt;
        let floor = |r_e: f64, m_e: f64| {
            rough
                .unwrap_or(DEFAULT_ROUGHNESS_M.min(1e-2 * r_e))
                .max(stable * r_e * r_e / m_e)
        };
        for (i, fi) in f.iter_mut().enumerate() {
            let (x, r, v) = (p.pos[i], p.radius[i], p.vel[i]);
            let lo = floor(r, p.mass[i]);
            if let Some(z0) = walls.base_z {
                fi.z += normal_force(mu, r, x.z - r - z0, lo, h, v.z);
            }
            if let Some(size) = walls.box_xy {
                for a in 0..2 {
                    // n along +a from the wall at 0, along −a from the wall at L.
                    fi[a] += normal_force(mu, r, x[a] - r, lo, h, v[a]);
                    fi[a] -= normal_force(mu, r, size[a] - x[a] - r, lo, h, -v[a]);
                }
            }
        }
        p.slots_by_id(&mut self.slot);
        let moved = self.built_at.len() != n
            || p.id
                .iter()
                .zip(&p.pos)
                .any(|(&id, &x)| x.distance_squared(self.built_at[id as usize]) > 0.25 * h * h);
        if moved {
            self.build(world, 2.0 * h);
        }
        let f = &mut self.force;
        for &[a, b] in &self.pairs {
            let (i, j) = (self.slot[a as usize], self.slot[b as usize]);
            let d = p.pos[i] - p.pos[j];
            let dist = d.length();
            let gap = dist - p.radius[i] - p.radius[j];
            if gap >= h || dist == 0.0 {
                continue;
            }
            let nrm = d / dist;
            let r_e = p.radius[i] * p.radius[j] / (p.radius[i] + p.radius[j]);
            let v_n = (p.vel[i] - p.vel[j]).dot(nrm);
            let m_e = p.mass[i] * p.mass[j] / (p.mass[i] + p.mass[j]);
            let fi = normal_force(mu, r_e, gap, floor(r_e, m_e), h, v_n) * nrm;
            f[i] += fi;
            f[j] -= fi;
        }
    }

    /// Lists the pairs with a gap below `reach` (m) from a cell list of
    /// cells no smaller than the largest diameter plus `reach`; the pairs
    /// are in a fixed order (by the lower id, then the higher).
    fn build(&mut self, world: &World, reach: f64) {
        let p = &world.particles;
        let n = p.len();
        self.built_at.resize(n, DVec3::ZERO);
        for (&id, &x) in p.id.iter().zip(&p.pos) {
            self.built_at[id as usize] = x;
        }
        let pos = &self.built_at;
        let mut radius = vec![0.0; n];
        for (&id, &r) in p.id.iter().zip(&p.radius) {
            radius[id as usize] = r;
        }
        let r_max = radius.iter().cloned().fold(0.0, f64::max);
        let cell = 2.0 * r_max + reach;
        let lo = pos
            .iter()
            .fold(DVec3::splat(f64::INFINITY), |a, &b| a.min(b));
        let hi = pos
            .iter()
            .fold(DVec3::splat(f64::NEG_INFINITY), |a, &b| a.max(b));
        let dims = ((hi - lo) / cell).floor().as_uvec3() + glam::UVec3::ONE;
        let key = |x: DVec3| -> [usize; 3] {
            let c = ((x - lo) / cell).floor();
            [c.x as usize, c.y as usize, c.z as usize]
        };
        let [nx, ny, nz] = [dims.x as usize, dims.y as usize, dims.z as usize];
        let flat = |c: [usize; 3]| (c[2] * ny + c[1]) * nx + c[0];
        // Counting sort of the ids by cell.
        let mut start = vec![0u32; nx * ny * nz + 1];
        for &x in pos {
            start[flat(key(x)) + 1] += 1;
        }
        for k in 0..nx * ny * nz {
            start[k + 1] += start[k];
        }
        let mut fill = start.clone();
        let mut members = vec![0u32; n];
        for (id, &x) in pos.iter().enumerate() {
            let c = flat(key(x));
            members[fill[c] as usize] = id as u32;
            fill[c] += 1;
        }
        self.pairs.clear();
        for (a, &x) in pos.iter().enumerate() {
            let c = key(x);
            let range = |k: usize, m: usize| k.saturating_sub(1)..=(k + 1).min(m - 1);
            for cz in range(c[2], nz) {
                for cy in range(c[1], ny) {
                    for cx in range(c[0], nx) {
                        let q = flat([cx, cy, cz]);
                        for &b in &members[start[q] as usize..start[q + 1] as usize] {
                            let b = b as usize;
                            if b > a && x.distance(pos[b]) - radius[a] - radius[b] < reach {
                                self.pairs.push([a as u32, b as u32]);
                            }
                        }
                    }
                }
            }
        }
        self.pairs.sort_unstable();
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::dem::WorldParams;
    use crate::material::Solid;
    use crate::rng::Rng;

    /// The cell list finds exactly the pairs an all-pairs search finds, and
    /// the forces are equal and opposite.
    #[test]
    fn the_pair_list_equals_the_all_pairs_search() {
        let mut w = World::new(WorldParams::new(Solid::glass(), Solid::glass())).unwrap();
        let mut rng = Rng::new(7, 0);
        let h = 2e-4;
        for _ in 0..300 {
            let x = DVec3::new(rng.uniform(), rng.uniform(), rng.uniform()) * 0.012;
            w.add_sphere(x, rng.range(5e-4, 8e-4), 0, 0);
        }
        for v in w.particles.vel.iter_mut() {
            *v = DVec3::new(
                rng.uniform() - 0.5,
                rng.uniform() - 0.5,
                rng.uniform() - 0.5,
            );
        }
        let mut lub = Lubrication::default();
        lub.compute(&w, 0.1, h);
        let p = &w.particles;
        let mut expected = 0;
        let mut want = vec![DVec3::ZERO; p.len()];
        for i in 0..p.len() {
            for j in i + 1..p.len() {
                let d = p.pos[i] - p.pos[j];
                let gap = d.length() - p.radius[i] - p.radius[j];
                expected += (gap < 2.0 * h) as usize;
                let nrm = d.normalize();
                let r_e = p.radius[i] * p.radius[j] / (p.radius[i] + p.radius[j]);
                let v_n = (p.vel[i] - p.vel[j]).dot(nrm);
                let fi =
                    normal_force(0.1, r_e, gap, DEFAULT_ROUGHNESS_M.min(1e-2 * r_e), h, v_n) * nrm;
                want[i] += fi;
                want[j] -= fi;
            }
        }
        assert!(expected > 0);
        assert_eq!(lub.pair_count(), expected);
        let total: DVec3 = lub.force.iter().sum();
        let scale = lub.force.iter().map(|f| f.length()).fold(0.0, f64::max);
        assert!(scale > 0.0);
        assert!(total.length() < 1e-12 * scale * p.len() as f64, "{total}");
        for (g, w) in lub.force.iter().zip(&want) {
            assert!((*g - *w).length() <= 1e-12 * scale, "{g} against {w}");
        }
    }
}
