//! Surface forces between two 2D clay platelets: double-layer repulsion and van
//! der Waals attraction, integrated over the facing sides.
//!
//! A platelet is a rigid rectangle of length l and thickness t (its midline a
//! segment of length l). The interaction is integrated along every platelet's
//! midline in `segments` equal elements: from the centre p of each element the
//! line along the normal, to either side, meets the midline of the *nearest*
//! platelet there (farther ones are screened) at q, a distance s away; the
//! local clear gap is h = s − t (the two half-thicknesses), and the local
//! pressure P(h) = p_DDL(h) + p_vdW(h) acts on the element (area ds per unit
//! depth) along the line p–q, pushing the two apart. Both forces of an element
//! lie on the same line, so each element conserves linear and angular momentum
//! exactly. Every gap is integrated from both of its faces with half weight,
//! which makes the law symmetric.
//!
//! As the angle between the platelets grows, fewer elements find a partner and
//! the gaps grow toward the open ends: the force falls and its point of action
//! moves toward the closer ends (tested). Parallel, fully facing platelets get
//! F / l = P(h) exactly.
//!
//! * Double layer: p_DDL(h) from the exact plate–plate solution of
//!   [`ddl`] at half-spacing h/2, tabulated once per chemistry
//!   (log p against d, 1200 points, monotone, linear interpolation: < 1e-4
//!   relative, tested) and extended beyond the table by the weak-overlap decay
//!   e^{−κh}.
//! * Van der Waals between plates of thickness t (Hamaker constant A):
//!   p_vdW = −(A / 6π) [1/h³ − 2/(h + t)³ + 1/(h + 2t)³], gaps below `min_gap_m`
//!   evaluated at the minimum gap (the hydration / Stern layer the continuum
//!   theory does not resolve).

use super::ddl::{self, Electrolyte, Surface};
use crate::error::{require_positive, Result};
use glam::DVec2;

/// A platelet's pose and size.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Platelet {
    /// Centre (m).
    pub centre: DVec2,
    /// Angle of the long axis from x (rad).
    pub angle: f64,
    /// Length (m).
    pub length: f64,
}

impl Platelet {
    /// Unit vector along the long axis.
    pub fn axis(&self) -> DVec2 {
        DVec2::new(self.angle.cos(), self.angle.sin())
    }
}

/// The pressure law between facing platelet surfaces.
#[derive(Clone, Debug)]
pub struct SurfaceForces {
    /// Half-spacing d (m), increasing.
    table_d: Vec<f64>,
    /// ln p_DDL (Pa) at `table_d`.
    table_ln_p: Vec<f64>,
    /// κ (1/m), for the decay beyond the table.
    kappa: f64,
    /// Hamaker constant (J).
    pub hamaker_j: f64,
    /// Platelet thickness t (m).
    pub thickness_m: f64,
    /// Smallest gap at which the laws are evaluated (m).
    pub min_gap_m: f64,
    /// Largest gap that interacts (m).
    pub cutoff_m: f64,
}

impl SurfaceForces {
    /// Tabulates the double layer of `fluid` and `surface` and sets the van der
    /// Waals law. `cutoff_m` bounds the interaction range (a few Debye lengths).
    pub fn new(
        fluid: &Electrolyte,
        surface: &Surface,
        hamaker_j: f64,
        thickness_m: f64,
        min_gap_m: f64,
        cutoff_m: f64,
    ) -> Result<Self> {
        fluid.validate()?;
        require_positive("thickness_m", thickness_m)?;
        require_positive("min_gap_m", min_gap_m)?;
        require_positive("cutoff_m", cutoff_m)?;
        if hamaker_j < 0.0 || !hamaker_j.is_finite() {
            return Err(crate::error::Error::invalid(
                "hamaker_j",
                hamaker_j,
                "must be ≥ 0 (J), of order 2e-20",
            ));
        }
        // Pressures from 1e-6 × 2nkT to the pressure at the minimum gap, log-spaced.
        let scale = fluid.pressure_scale_pa();
        let mut table_d = Vec::new();
        let mut table_ln_p = Vec::new();
        let n = 1200;
        for k in 0..n {
            let p = scale * 10f64.powf(-6.0 + 12.0 * k as f64 / (n - 1) as f64);
            let pt = ddl::at_pressure(fluid, surface, p)?;
            table_d.push(pt.half_spacing_m);
            table_ln_p.push(p.ln());
        }
        // Increasing d.
        table_d.reverse();
        table_ln_p.reverse();
        Ok(SurfaceForces {
            table_d,
            table_ln_p,
            kappa: 1.0 / fluid.debye_length_m(),
            hamaker_j,
            thickness_m,
            min_gap_m,
            cutoff_m,
        })
    }

    /// Double-layer pressure (Pa) at clear gap `h` (m).
    pub fn ddl_pressure(&self, h: f64) -> f64 {
        let d = 0.5 * h.max(self.min_gap_m);
        let (td, tp) = (&self.table_d, &self.table_ln_p);
        if d <= td[0] {
            // Closer than the table: extrapolate its first interval.
            let s = (tp[1] - tp[0]) / (td[1] - td[0]);
            return (tp[0] + s * (d - td[0])).exp();
        }
        let last = td.len() - 1;
        if d >= td[last] {
            return (tp[last] - 2.0 * self.kappa * (d - td[last])).exp();
        }
        let k = td.partition_point(|&x| x <= d) - 1;
        let w = (d - td[k]) / (td[k + 1] - td[k]);
        (tp[k] + w * (tp[k + 1] - tp[k])).exp()
    }

    /// Van der Waals pressure (Pa, negative: attraction) at clear gap `h` (m).
    pub fn vdw_pressure(&self, h: f64) -> f64 {
        let h = h.max(self.min_gap_m);
        let t = self.thickness_m;
        -self.hamaker_j / (6.0 * std::f64::consts::PI)
            * (h.powi(-3) - 2.0 * (h + t).powi(-3) + (h + 2.0 * t).powi(-3))
    }

    /// Net pressure (Pa, positive: repulsion) at clear gap `h`; zero beyond the cutoff.
    pub fn pressure(&self, h: f64) -> f64 {
        if h > self.cutoff_m {
            0.0
        } else {
            self.ddl_pressure(h) + self.vdw_pressure(h)
        }
    }
}

/// Forces (N per m of depth) and torques (N m per m) on A and B.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct PairForce {
    /// Force on A.
    pub force_a: DVec2,
    /// Torque on A about its centre.
    pub torque_a: f64,
    /// Force on B.
    pub force_b: DVec2,
    /// Torque on B about its centre.
    pub torque_b: f64,
}

/// Where the line p + s n meets the midline of `b`: (s, point), if it does.
#[inline]
fn hit(p: DVec2, n: DVec2, b: &Platelet) -> Option<(f64, DVec2)> {
    let tb = b.axis();
    // s n − r t_b = b0 − p, r ∈ [0, l_b].
    let det = -n.x * tb.y + n.y * tb.x;
    if det.abs() < 1e-12 {
        return None; // B parallel to the ray
    }
    let rhs = b.centre - 0.5 * b.length * tb - p;
    let s = (rhs.x * -tb.y + tb.x * rhs.y) / det;
    let r = (n.x * rhs.y - n.y * rhs.x) / det;
    (0.0..=b.length).contains(&r).then(|| (s, p + s * n))
}

/// Surface forces (N/m) and torques (N m/m) on every platelet of `plates`,
/// the elements of the first `active` casting the rays (the rest are targets
/// only: periodic images, whose forces the caller adds to their originals).
///
/// Each of the `segments` elements of every platelet looks along its normal to
/// both sides and interacts only with the *nearest* platelet it meets there: a
/// farther platelet's double layer is screened by the nearer one, so summing
/// pairs would overcount it. The element's pressure acts on it and, reversed,
/// on the point it meets, both on the same line; every gap is seen from both
/// of its faces, so each element carries half (for two parallel platelets the
/// two halves make F / l = P(h)).
pub fn surface_forces(
    plates: &[Platelet],
    active: usize,
    law: &SurfaceForces,
    segments: usize,
    force: &mut [DVec2],
    torque: &mut [f64],
) {
    let reach = law.cutoff_m + law.thickness_m;
    for (i, a) in plates.iter().enumerate().take(active) {
        let ta = a.axis();
        let na = DVec2::new(-ta.y, ta.x);
        let ds = a.length / segments as f64;
        // Candidates: platelets whose midline can come within reach of A's.
        let near: Vec<usize> = (0..plates.len())
            .filter(|&j| {
                j != i
                    && plates[j].centre.distance(a.centre)
                        <= 0.5 * (a.length + plates[j].length) + reach
            })
            .collect();
        for k in 0..segments {
            let p = a.centre + ((k as f64 + 0.5) * ds - 0.5 * a.length) * ta;
            for side in [1.0, -1.0] {
                let n = side * na;
                let mut best: Option<(f64, DVec2, usize)> = None;
                for &j in &near {
                    if let Some((s, q)) = hit(p, n, &plates[j]) {
                        if s > 0.0 && best.is_none_or(|b| s < b.0) {
                            best = Some((s, q, j));
                        }
                    }
                }
                let Some((s, q, j)) = best else { continue };
                let h = s - law.thickness_m;
                if h > law.cutoff_m {
                    continue;
                }
                // Half the element's pressure, pushing A away from B.
                let f = -0.5 * law.pressure(h) * ds * n;
                force[i] += f;
                torque[i] += (p - a.centre).perp_dot(f);
                force[j] -= f;
                torque[j] += (q - plates[j].centre).perp_dot(-f);
            }
        }
    }
}

/// The surface forces between platelets A and B alone ([`surface_forces`] for
/// the pair).
pub fn pair_force(a: &Platelet, b: &Platelet, law: &SurfaceForces, segments: usize) -> PairForce {
    let mut f = [DVec2::ZERO; 2];
    let mut t = [0.0; 2];
    surface_forces(&[*a, *b], 2, law, segments, &mut f, &mut t);
    PairForce {
        force_a: f[0],
        torque_a: t[0],
        force_b: f[1],
        torque_b: t[1],
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn law() -> SurfaceForces {
        SurfaceForces::new(
            &Electrolyte::nacl(1e-3),
            &Surface::ConstantCharge { charge_c_m2: 0.121 },
            2.2e-20,
            1e-9,
            0.2e-9,
            60e-9,
        )
        .unwrap()
    }

    /// The table reproduces the exact double layer between its nodes (1e-4).
    #[test]
    fn tabulated_pressure_matches_the_exact_solution() {
        let l = law();
        let f = Electrolyte::nacl(1e-3);
        let s = Surface::ConstantCharge { charge_c_m2: 0.121 };
        for p in [3.7e2, 2.1e3, 4.4e4, 6.3e5, 3.3e6] {
            let d = ddl::at_pressure(&f, &s, p).unwrap().half_spacing_m;
            let q = l.ddl_pressure(2.0 * d);
            assert!((q / p - 1.0).abs() < 1e-4, "{p}: {q}");
        }
    }

    /// Issue #4: two parallel platelets, fully facing: the force per unit length
    /// equals the plate pressure at every gap (1e-9), and pushes them apart.
    #[test]
    fn parallel_pair_force_per_length_is_the_plate_pressure() {
        let l = law();
        for h in [0.5e-9, 1.5e-9, 3e-9, 8e-9, 20e-9, 40e-9] {
            let a = Platelet {
                centre: DVec2::ZERO,
                angle: 0.0,
                length: 200e-9,
            };
            let b = Platelet {
                centre: DVec2::new(0.0, h + 1e-9),
                angle: 0.0,
                length: 200e-9,
            };
            let f = pair_force(&a, &b, &l, 40);
            let per_length = f.force_b.y / 200e-9;
            assert!(
                (per_length / l.pressure(h) - 1.0).abs() < 1e-9,
                "h {h}: {per_length}"
            );
            assert!(f.force_a.x.abs() < 1e-12 * f.force_a.y.abs());
            assert!(f.torque_a.abs() < 1e-9 * f.force_b.y.abs() * 200e-9);
        }
    }

    /// A third platelet behind the second is screened: with three parallel,
    /// equally spaced platelets the outer ones feel only their neighbour
    /// (F / l = P(h), 1e-9) and the middle one nothing.
    #[test]
    fn farther_platelets_are_screened() {
        let l = law();
        let h = 5e-9;
        let plates: Vec<Platelet> = (0..3)
            .map(|k| Platelet {
                centre: DVec2::new(0.0, k as f64 * (h + 1e-9)),
                angle: 0.0,
                length: 200e-9,
            })
            .collect();
        let mut f = [DVec2::ZERO; 3];
        let mut t = [0.0; 3];
        surface_forces(&plates, 3, &l, 40, &mut f, &mut t);
        assert!((f[2].y / 200e-9 / l.pressure(h) - 1.0).abs() < 1e-9);
        assert!((f[0].y / 200e-9 / -l.pressure(h) - 1.0).abs() < 1e-9);
        assert!(f[1].length() < 1e-9 * f[2].length());
    }

    /// Issue #4: an inclined pair — B hinged at the closest end of a parallel pair
    /// and opened by α: the force falls as α grows and its point of action on A
    /// moves toward the closer ends; forces sum to zero and torques about the
    /// origin sum to zero (to rounding).
    #[test]
    fn inclined_pair_force_falls_and_moves_to_the_close_ends() {
        let l = law();
        let len = 200e-9;
        let a = Platelet {
            centre: DVec2::ZERO,
            angle: 0.0,
            length: len,
        };
        let mut last_force = f64::INFINITY;
        let mut last_x = f64::INFINITY;
        for alpha_deg in [0.0f64, 1.0, 2.0, 4.0, 8.0] {
            let alpha = alpha_deg.to_radians();
            // B's left end sits 3 nm (clear) above A's left end.
            let end = DVec2::new(-0.5 * len, 3e-9 + 1e-9);
            let tb = DVec2::new(alpha.cos(), alpha.sin());
            let b = Platelet {
                centre: end + 0.5 * len * tb,
                angle: alpha,
                length: len,
            };
            let f = pair_force(&a, &b, &l, 400);
            let total = (f.force_a + f.force_b).length();
            let torque = f.torque_a
                + f.torque_b
                + a.centre.perp_dot(f.force_a)
                + b.centre.perp_dot(f.force_b);
            assert!(total < 1e-9 * f.force_a.length());
            assert!(torque.abs() < 1e-9 * f.force_a.length() * len, "{torque}");
            // Point of action on A along its axis: τ = x F_y.
            let fy = -f.force_a.y;
            let x = f.torque_a / f.force_a.y;
            eprintln!(
                "α = {alpha_deg}°: force {fy:.4e} N/m, acts at x = {:.2} nm",
                x * 1e9
            );
            assert!(fy < last_force);
            assert!(x < last_x + 1e-12);
            last_force = fy;
            last_x = x;
        }
    }
}
