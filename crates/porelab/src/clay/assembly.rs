//! A 2D assembly of clay platelets between a rigid base and a servo-controlled
//! top platen, periodic across (x): the oedometer of the clay model.
//!
//! Internal units: lengths in nanometres, forces per unit depth in nN/m
//! (1e-9 N per metre of depth, i.e. pressures in Pa × nm), masses per unit
//! depth in the unit that makes the time unit 1 ns. The SI inputs are
//! converted at the boundary ([`Assembly::new`]) so that every quantity the
//! integrator touches is of order 1–10⁶.
//!
//! Forces on a platelet: mechanical contact with the others and with the base
//! and platen (capsules of the platelet thickness, linear normal stiffness
//! K_N per unit depth; between platelets also a tangential spring K_S on the
//! accumulated sliding, capped by Coulomb friction μ F_n; the walls are
//! frictionless), and the surface forces of [`interaction`](super::interaction)
//! (double layer + van der Waals, nearest facing platelet per element,
//! periodic images included). The pair loops are O(N²): a cell list comes
//! with the full assembly. Quasi-static: velocity
//! Verlet with local non-viscous damping (Cundall 1987: each force component is
//! reduced by α |F| against the velocity), α = 0.7.
//!
//! The platen is a free rigid body loaded by the target stress × width (a dead
//! load, the stress-controlled limit of a servo), with the same local damping;
//! a load step is in equilibrium when the mean unbalanced force on the
//! platelets is below `tolerance` × the mean interaction force and the stress
//! the platelets exert on the platen is within `tolerance` of its target.
//! Every pair interacts with the periodic images of its partner at −W, 0, +W.

use super::contact::{capsule_contact, ends};
use super::interaction::{surface_forces, Platelet, SurfaceForces};
use glam::DVec2;

/// Nanometres per metre.
const NM: f64 = 1e9;

/// Mechanical and inertial properties of the platelets.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct PlateletProps {
    /// Thickness (m).
    pub thickness_m: f64,
    /// Solid density (kg/m³).
    pub density_kg_m3: f64,
    /// Normal contact stiffness per unit depth (N/m per m, i.e. Pa). Choose it
    /// well above σ W / t (stress × cell width / thickness) so that the platen
    /// and base contacts overlap by a small fraction of t.
    pub normal_stiffness_pa: f64,
    /// Tangential contact stiffness per unit depth (Pa).
    pub shear_stiffness_pa: f64,
    /// Coulomb friction coefficient of platelet–platelet contacts.
    pub friction: f64,
}

/// The assembly, in internal units.
#[derive(Clone, Debug)]
pub struct Assembly {
    /// Centres (nm).
    pub pos: Vec<DVec2>,
    /// Axis angles (rad).
    pub angle: Vec<f64>,
    /// Velocities (nm/ns).
    pub vel: Vec<DVec2>,
    /// Angular velocities (1/ns).
    pub omega: Vec<f64>,
    /// Lengths (nm).
    pub length: Vec<f64>,
    mass: Vec<f64>,
    inertia: Vec<f64>,
    force: Vec<DVec2>,
    torque: Vec<f64>,
    /// Periodic width (nm).
    pub width: f64,
    /// Platen height (nm); the base is at y = 0.
    pub platen_y: f64,
    platen_v: f64,
    platen_mass: f64,
    thickness: f64,
    kn: f64,
    ks: f64,
    friction: f64,
    /// Tangential spring elongation (nm) of each platelet–platelet contact,
    /// keyed by (i, j, image); contacts that open are dropped.
    shear: std::collections::BTreeMap<(usize, usize, i8), f64>,
    law: SurfaceForces,
    segments: usize,
    /// Time step (ns).
    pub dt: f64,
    /// Stress the platelets exert on the platen in the last step (Pa).
    pub platen_stress_pa: f64,
}

impl Assembly {
    /// An assembly of platelets at `pos` (m), `angle`, `length` (m), in a
    /// periodic cell of width `width_m`, platen at `platen_m`, with surface
    /// forces `law` (SI) integrated over `segments` elements per platelet.
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        pos: &[DVec2],
        angle: &[f64],
        length: &[f64],
        props: &PlateletProps,
        width_m: f64,
        platen_m: f64,
        law: SurfaceForces,
        segments: usize,
    ) -> Self {
        let t = props.thickness_m * NM;
        // Mass per unit depth in units where force (nN/m) / mass = nm/ns²:
        // kg/m × (m/s²) = N/m → 1 nN/m = 1e-9 N/m; 1 nm/ns² = 1e9 m/s².
        // m_int = m_SI × 1e9 / 1e-9 = m_SI × 1e18.
        let mass: Vec<f64> = length
            .iter()
            .map(|l| props.density_kg_m3 * l * props.thickness_m * 1e18)
            .collect();
        let inertia: Vec<f64> = mass
            .iter()
            .zip(length)
            .map(|(m, l)| m * ((l * NM).powi(2) + t * t) / 12.0)
            .collect();
        // K_N per unit contact length: Pa → nN/m per nm = Pa (1 Pa = 1 nN/m / nm).
        // Normal stiffness per unit depth: Pa = (nN/m) / nm.
        let kn = props.normal_stiffness_pa;
        let m_min = mass.iter().cloned().fold(f64::INFINITY, f64::min);
        let l_max = length.iter().cloned().fold(0.0, f64::max) * NM;
        // Stiffness of the surface forces at the minimum gap: l |dP/dh| (h in nm).
        let h0 = law.min_gap_m;
        let dp = (law.pressure(h0) - law.pressure(h0 + 0.05e-9)).abs() / 0.05;
        let k_max = kn.max(l_max * dp);
        let dt = 0.1 * (m_min / k_max).sqrt();
        let n = pos.len();
        Assembly {
            pos: pos.iter().map(|p| *p * NM).collect(),
            angle: angle.to_vec(),
            vel: vec![DVec2::ZERO; n],
            omega: vec![0.0; n],
            length: length.iter().map(|l| l * NM).collect(),
            mass: mass.clone(),
            inertia,
            force: vec![DVec2::ZERO; n],
            torque: vec![0.0; n],
            width: width_m * NM,
            platen_y: platen_m * NM,
            platen_v: 0.0,
            platen_mass: mass.iter().sum::<f64>() / mass.len().max(1) as f64,
            thickness: t,
            kn,
            ks: props.shear_stiffness_pa,
            friction: props.friction,
            shear: Default::default(),
            law,
            segments,
            dt,
            platen_stress_pa: 0.0,
        }
    }

    fn platelet(&self, i: usize, shift: f64) -> Platelet {
        Platelet {
            centre: (self.pos[i] + DVec2::new(shift, 0.0)) / NM,
            angle: self.angle[i],
            length: self.length[i] / NM,
        }
    }

    /// Largest current stiffness (Pa = nN/m per nm): K_N where platelets touch,
    /// l |dP/dh| of the surface forces at each pair's smallest gap.
    fn stiffness(&self) -> f64 {
        let n = self.pos.len();
        let mut k: f64 = 0.0;
        for i in 0..n {
            for j in i + 1..n {
                for image in [-1.0, 0.0, 1.0] {
                    let b = Platelet {
                        centre: self.pos[j] + DVec2::new(image * self.width, 0.0),
                        angle: self.angle[j],
                        length: self.length[j],
                    };
                    let a = Platelet {
                        centre: self.pos[i],
                        angle: self.angle[i],
                        length: self.length[i],
                    };
                    let (a0, a1) = ends(&a);
                    let (b0, b1) = ends(&b);
                    let (pa, pb) = super::contact::closest_points(a0, a1, b0, b1);
                    let h = pa.distance(pb) - self.thickness;
                    if h <= 0.0 {
                        k = k.max(self.kn);
                        continue;
                    }
                    if h > self.law.cutoff_m * NM {
                        continue;
                    }
                    let (p0, p1) = (
                        self.law.pressure(h / NM),
                        self.law.pressure((h + 0.01) / NM),
                    );
                    let l = self.length[i].min(self.length[j]);
                    k = k.max(l * (p0 - p1).abs() / 0.01);
                }
            }
        }
        k.max(f64::MIN_POSITIVE)
    }

    /// Forces and torques; returns the mean magnitude of the interaction forces.
    fn forces(&mut self) -> f64 {
        let n = self.pos.len();
        self.force.iter_mut().for_each(|f| *f = DVec2::ZERO);
        self.torque.iter_mut().for_each(|t| *t = 0.0);
        let mut sum_contact = 0.0;
        let mut count = 0usize;
        // Surface forces: the platelets (SI) and their images at ±W as targets.
        let mut plates: Vec<Platelet> = (0..n).map(|i| self.platelet(i, 0.0)).collect();
        let mut origin: Vec<usize> = (0..n).collect();
        for image in [-1.0, 1.0] {
            for i in 0..n {
                plates.push(self.platelet(i, image * self.width));
                origin.push(i);
            }
        }
        let mut f = vec![DVec2::ZERO; plates.len()];
        let mut t = vec![0.0; plates.len()];
        surface_forces(&plates, n, &self.law, self.segments, &mut f, &mut t);
        for (k, &i) in origin.iter().enumerate() {
            // SI N/m and N m/m → nN/m and nN nm/m.
            self.force[i] += f[k] * NM;
            self.torque[i] += t[k] * NM * NM;
        }
        for fi in &self.force {
            if fi.length() > 0.0 {
                sum_contact += fi.length();
                count += 1;
            }
        }
        let reach = self.thickness;
        let mut shear = std::collections::BTreeMap::new();
        for i in 0..n {
            for j in i + 1..n {
                for (im, image) in [(-1i8, -1.0), (0, 0.0), (1, 1.0)] {
                    let shift = image * self.width;
                    let d = self.pos[j] + DVec2::new(shift, 0.0) - self.pos[i];
                    if d.length() > 0.5 * (self.length[i] + self.length[j]) + reach {
                        continue;
                    }
                    // Mechanical contact, in nm: F = K_N δ per unit depth.
                    let ai = Platelet {
                        centre: self.pos[i],
                        angle: self.angle[i],
                        length: self.length[i],
                    };
                    let bj = Platelet {
                        centre: self.pos[j] + DVec2::new(shift, 0.0),
                        angle: self.angle[j],
                        length: self.length[j],
                    };
                    if let Some(c) = capsule_contact(&ai, &bj, self.thickness) {
                        // Normal spring, plus a tangential spring on the relative
                        // sliding at the contact point, capped by Coulomb's μ F_n.
                        let fn_ = self.kn * c.overlap;
                        let t = c.normal.perp();
                        let (ri, rj) = (c.point - ai.centre, c.point - bj.centre);
                        let vi = self.vel[i] + self.omega[i] * ri.perp();
                        let vj = self.vel[j] + self.omega[j] * rj.perp();
                        let old = self.shear.get(&(i, j, im)).copied().unwrap_or(0.0);
                        let cap = self.friction * fn_ / self.ks.max(f64::MIN_POSITIVE);
                        let xi = (old + (vj - vi).dot(t) * self.dt).clamp(-cap, cap);
                        shear.insert((i, j, im), xi);
                        // Force on B; A gets the opposite.
                        let f = fn_ * c.normal - self.ks * xi * t;
                        self.force[i] -= f;
                        self.force[j] += f;
                        self.torque[i] -= (c.point - ai.centre).perp_dot(f);
                        self.torque[j] += (c.point - bj.centre).perp_dot(f);
                        sum_contact += f.length();
                        count += 1;
                    }
                }
            }
        }
        self.shear = shear;
        // Base (y = 0) and platen: capsule ends against the planes.
        let mut platen_force = 0.0;
        for i in 0..n {
            let (e0, e1) = ends(&Platelet {
                centre: self.pos[i],
                angle: self.angle[i],
                length: self.length[i],
            });
            for e in [e0, e1] {
                let r = 0.5 * self.thickness;
                let below = r - e.y;
                if below > 0.0 {
                    let f = DVec2::new(0.0, self.kn * below);
                    self.force[i] += f;
                    self.torque[i] += (e - self.pos[i]).perp_dot(f);
                    sum_contact += f.length();
                    count += 1;
                }
                let above = e.y + r - self.platen_y;
                if above > 0.0 {
                    let f = DVec2::new(0.0, -self.kn * above);
                    self.force[i] += f;
                    self.torque[i] += (e - self.pos[i]).perp_dot(f);
                    platen_force -= f.y;
                    sum_contact += f.length();
                    count += 1;
                }
            }
        }
        // nN/m over nm → Pa.
        self.platen_stress_pa = platen_force / self.width;
        if count > 0 {
            sum_contact / count as f64
        } else {
            0.0
        }
    }

    /// Relaxes to equilibrium under the platen stress `target_pa` (Pa): returns
    /// the steps taken, or None if `max_steps` did not suffice.
    pub fn relax(&mut self, target_pa: f64, tolerance: f64, max_steps: usize) -> Option<usize> {
        let alpha = 0.7;
        let n = self.pos.len();
        let damp = |f: f64, v: f64| f - alpha * f.abs() * v.signum();
        let m_min = self.mass.iter().cloned().fold(f64::INFINITY, f64::min);
        for step in 0..max_steps {
            // Quasi-static: the step follows the current stiffness (0.1 of the
            // smallest platelet's period), re-evaluated every 100 steps.
            if step % 100 == 0 {
                self.dt = 0.1 * (m_min / self.stiffness().max(self.kn)).sqrt();
            }
            let mean_force = self.forces();
            let mut unbalanced = 0.0;
            for i in 0..n {
                let f = self.force[i];
                unbalanced += f.length();
                let f = DVec2::new(damp(f.x, self.vel[i].x), damp(f.y, self.vel[i].y));
                let t = damp(self.torque[i], self.omega[i]);
                self.vel[i] += self.dt * f / self.mass[i];
                self.omega[i] += self.dt * t / self.inertia[i];
                self.pos[i] += self.dt * self.vel[i];
                self.angle[i] += self.dt * self.omega[i];
                self.pos[i].x = self.pos[i].x.rem_euclid(self.width);
            }
            // The platen: dead load σ W (nN/m) down, the platelets' push up.
            let fp = damp(
                (self.platen_stress_pa - target_pa) * self.width,
                self.platen_v,
            );
            self.platen_v += self.dt * fp / self.platen_mass;
            self.platen_y += self.dt * self.platen_v;
            let err = (self.platen_stress_pa - target_pa) / target_pa;
            let ratio = unbalanced / (n as f64 * mean_force.max(f64::MIN_POSITIVE));
            if step % 20000 == 0 && std::env::var_os("CLAYDBG").is_some() {
                eprintln!(
                    "step {step}: dt {:.3e} ratio {ratio:.3e} err {err:.3e} platen {:.3}",
                    self.dt, self.platen_y
                );
            }
            if step > 100 && ratio < tolerance && err.abs() < tolerance {
                return Some(step);
            }
        }
        None
    }

    /// Void ratio between the midplanes of the lowest and the highest platelet:
    /// half of each of those two platelets and all the others are inside the band,
    /// e = (W Δy − solid) / solid.
    pub fn void_ratio_between_midplanes(&self) -> f64 {
        let (lo, hi) = self
            .pos
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), p| {
                (a.min(p.y), b.max(p.y))
            });
        let n = self.pos.len() as f64;
        let solid: f64 =
            self.length.iter().map(|l| l * self.thickness).sum::<f64>() * (n - 1.0) / n;
        let total = self.width * (hi - lo);
        (total - solid) / solid
    }

    /// Number of platelets.
    pub fn len(&self) -> usize {
        self.pos.len()
    }

    /// True without platelets.
    pub fn is_empty(&self) -> bool {
        self.pos.is_empty()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::clay::ddl::{self, Electrolyte, Surface};

    /// Montmorillonite-like platelets, 1 nm thick, stiff contacts.
    fn props() -> PlateletProps {
        PlateletProps {
            thickness_m: 1e-9,
            density_kg_m3: 2700.0,
            normal_stiffness_pa: 1e9,
            shear_stiffness_pa: 5e8,
            friction: 0.3,
        }
    }

    /// Two touching platelets, the upper one sliding at constant speed: the
    /// tangential force grows as K_S × the sliding distance until it reaches
    /// μ F_n, then stays there (1e-9), opposing the sliding.
    #[test]
    fn tangential_spring_is_capped_by_coulomb_friction() {
        let law = SurfaceForces::new(
            &Electrolyte::nacl(1e-1),
            &Surface::ConstantCharge { charge_c_m2: 0.121 },
            0.0,
            1e-9,
            0.2e-9,
            1e-12,
        )
        .unwrap();
        let props = props();
        // Overlap 0.1 nm, far from the periodic edges.
        let pos = [DVec2::new(500e-9, 10e-9), DVec2::new(520e-9, 10.9e-9)];
        let mut a = Assembly::new(&pos, &[0.0; 2], &[100e-9; 2], &props, 1e-6, 1e-6, law, 8);
        a.vel[1] = DVec2::new(0.1, 0.0); // nm/ns
        let fn_ = 1e9 * 0.1;
        let mut last = 0.0;
        for k in 1..=2000 {
            a.forces();
            let ft = a.force[1].x;
            let want = -(5e8 * 0.1 * a.dt * k as f64).min(0.3 * fn_);
            assert!((ft - want).abs() <= 1e-9 * fn_, "step {k}: {ft} vs {want}");
            assert!(ft <= last + 1e-12);
            last = ft;
        }
        assert!((last + 0.3 * fn_).abs() < 1e-9 * fn_);
    }

    /// Issue #4: a stack of parallel platelets loaded in the oedometer reproduces
    /// the `clay ddl` void ratio at each pressure: platelets spanning the periodic
    /// width (200 nm), t = 1 nm, 1e-3 mol/L NaCl, σ = 0.121 C/m², no van der Waals,
    /// K_N = 1e9 Pa, loaded 20 → 200 → 1000 kPa from 19.5 nm spacing; e between
    /// the midplanes of the end platelets against e = 2d/t (the ddl void ratio
    /// with S = 2/(ρ_s t) and G_s ρ_w = ρ_s), within 3 %.
    #[test]
    fn parallel_stack_reproduces_the_double_layer_void_ratio() {
        let fluid = Electrolyte::nacl(1e-3);
        let surface = Surface::ConstantCharge { charge_c_m2: 0.121 };
        let law = SurfaceForces::new(&fluid, &surface, 0.0, 1e-9, 0.2e-9, 80e-9).unwrap();
        let props = props();
        let n = 6;
        let w = 200e-9;
        let pos: Vec<DVec2> = (0..n)
            .map(|k| DVec2::new(100e-9, 0.5e-9 + k as f64 * 19.5e-9))
            .collect();
        let mut a = Assembly::new(
            &pos,
            &vec![0.0; n],
            &vec![w; n],
            &props,
            w,
            0.5e-9 + (n as f64 - 1.0) * 19.5e-9 + 0.5e-9,
            law,
            40,
        );
        for p_kpa in [20.0, 200.0, 1000.0] {
            let steps = a.relax(p_kpa * 1e3, 1e-3, 400_000);
            let e = a.void_ratio_between_midplanes();
            let d = ddl::at_pressure(&fluid, &surface, p_kpa * 1e3)
                .unwrap()
                .half_spacing_m;
            let want = 2.0 * d / 1e-9;
            eprintln!("{p_kpa} kPa: e = {e:.4} (ddl {want:.4}), {steps:?} steps");
            assert!(steps.is_some());
            assert!((e / want - 1.0).abs() < 0.03, "{e} vs {want}");
            // The base and platen contacts stay shallow (K_N ≫ σ W / t).
            assert!(a.pos.iter().all(|p| p.y > 0.3), "{:?}", a.pos);
        }
    }
}
