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
//!   [`ddl`] at half-spacing h/2, tabulated once per chemistry (ln p on
//!   4096 nodes uniform in d from the minimum gap to the cutoff, linear
//!   interpolation: < 1e-4 relative, tested) and extended beyond the table by
//!   the weak-overlap decay e^{−κh}.
//! * Near a target's ends an element's weight falls linearly to zero over half
//!   an element, and the pressure is switched smoothly to zero over the last
//!   fifth of the cutoff: the forces are continuous, so an assembly can reach
//!   a true equilibrium.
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

/// Nodes of the uniform double-layer table.
const TABLE_NODES: usize = 4096;

/// The pressure law between facing platelet surfaces.
#[derive(Clone, Debug)]
pub struct SurfaceForces {
    /// Half-spacing of the first node (m) and node spacing (m): the table is
    /// uniform in d, so a lookup is one multiplication.
    d0: f64,
    dd: f64,
    /// ln p_DDL (Pa) at d0 + k dd.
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
        if cutoff_m <= min_gap_m {
            return Err(crate::error::Error::invalid(
                "cutoff_m",
                cutoff_m,
                "must exceed the minimum gap",
            ));
        }
        // Exact solution at pressures from 1e-9 × 2nkT up, log-spaced, then
        // resampled (ln p linear in d between exact nodes) onto a uniform d grid
        // from the minimum to the cutoff half-spacing.
        let scale = fluid.pressure_scale_pa();
        let n = 1600;
        let mut exact_d = Vec::with_capacity(n);
        let mut exact_ln_p = Vec::with_capacity(n);
        for k in 0..n {
            let p = scale * 10f64.powf(7.0 - 16.0 * k as f64 / (n - 1) as f64);
            exact_d.push(ddl::at_pressure(fluid, surface, p)?.half_spacing_m);
            exact_ln_p.push(p.ln());
        }
        let kappa = 1.0 / fluid.debye_length_m();
        let (d0, d1) = (0.5 * min_gap_m, 0.5 * cutoff_m);
        let dd = (d1 - d0) / (TABLE_NODES - 1) as f64;
        let last = n - 1;
        let table_ln_p = (0..TABLE_NODES)
            .map(|k| {
                let d = d0 + k as f64 * dd;
                if d <= exact_d[0] {
                    let s = (exact_ln_p[1] - exact_ln_p[0]) / (exact_d[1] - exact_d[0]);
                    exact_ln_p[0] + s * (d - exact_d[0])
                } else if d >= exact_d[last] {
                    exact_ln_p[last] - 2.0 * kappa * (d - exact_d[last])
                } else {
                    let k = exact_d.partition_point(|&x| x <= d) - 1;
                    let w = (d - exact_d[k]) / (exact_d[k + 1] - exact_d[k]);
                    exact_ln_p[k] + w * (exact_ln_p[k + 1] - exact_ln_p[k])
                }
            })
            .collect();
        Ok(SurfaceForces {
            d0,
            dd,
            table_ln_p,
            kappa,
            hamaker_j,
            thickness_m,
            min_gap_m,
            cutoff_m,
        })
    }

    /// Double-layer pressure (Pa) at clear gap `h` (m) and its derivative dp/dh
    /// (Pa/m).
    pub fn ddl_pressure_and_slope(&self, h: f64) -> (f64, f64) {
        let d = 0.5 * h.max(self.min_gap_m);
        let x = ((d - self.d0) / self.dd).max(0.0);
        let last = self.table_ln_p.len() - 1;
        if x >= last as f64 {
            let p = (self.table_ln_p[last]
                - 2.0 * self.kappa * (d - self.d0 - last as f64 * self.dd))
                .exp();
            return (p, -self.kappa * p);
        }
        let k = x as usize;
        let w = x - k as f64;
        let (a, b) = (self.table_ln_p[k], self.table_ln_p[k + 1]);
        let p = (a + w * (b - a)).exp();
        // d ln p / dh = (b − a) / dd × ½.
        (p, 0.5 * p * (b - a) / self.dd)
    }

    /// Double-layer pressure (Pa) at clear gap `h` (m).
    pub fn ddl_pressure(&self, h: f64) -> f64 {
        self.ddl_pressure_and_slope(h).0
    }

    /// Van der Waals pressure (Pa, negative: attraction) at clear gap `h` (m)
    /// and its derivative (Pa/m).
    pub fn vdw_pressure_and_slope(&self, h: f64) -> (f64, f64) {
        let clamped = h < self.min_gap_m;
        let h = h.max(self.min_gap_m);
        let t = self.thickness_m;
        let c = self.hamaker_j / (6.0 * std::f64::consts::PI);
        let p = -c * (h.powi(-3) - 2.0 * (h + t).powi(-3) + (h + 2.0 * t).powi(-3));
        let slope = if clamped {
            0.0
        } else {
            3.0 * c * (h.powi(-4) - 2.0 * (h + t).powi(-4) + (h + 2.0 * t).powi(-4))
        };
        (p, slope)
    }

    /// Van der Waals pressure (Pa, negative: attraction) at clear gap `h` (m).
    pub fn vdw_pressure(&self, h: f64) -> f64 {
        self.vdw_pressure_and_slope(h).0
    }

    /// Net pressure (Pa, positive: repulsion) at clear gap `h`; zero beyond the cutoff.
    pub fn pressure(&self, h: f64) -> f64 {
        self.pressure_and_slope(h).0
    }

    /// Net pressure (Pa) and its stiffness |dp/dh| (Pa/m) at clear gap `h`,
    /// switched smoothly to zero over the last fifth of the cutoff
    /// (S = 1 − smoothstep), so that no force jumps as a gap crosses it.
    #[inline]
    pub fn pressure_and_slope(&self, h: f64) -> (f64, f64) {
        if h > self.cutoff_m {
            return (0.0, 0.0);
        }
        let (p, s) = self.ddl_pressure_and_slope(h);
        let (q, r) = self.vdw_pressure_and_slope(h);
        let x = ((h - 0.8 * self.cutoff_m) / (0.2 * self.cutoff_m)).clamp(0.0, 1.0);
        let switch = 1.0 - x * x * (3.0 - 2.0 * x);
        (switch * (p + q), switch * (s + r).abs())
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

/// A platelet's midline as a segment: start point, unit axis, length (the
/// axis precomputed once per step, not per ray).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Segment {
    /// One end of the midline.
    pub start: DVec2,
    /// Unit vector along the axis.
    pub axis: DVec2,
    /// Length.
    pub length: f64,
    /// A platelet as long as the periodic width joins its images into an
    /// endless sheet: it has no ends to taper.
    pub endless: bool,
}

impl Segment {
    /// The midline of `p`.
    pub fn of(p: &Platelet) -> Self {
        let axis = p.axis();
        Segment {
            start: p.centre - 0.5 * p.length * axis,
            axis,
            length: p.length,
            endless: false,
        }
    }

    /// The midline shifted by `d`.
    pub fn shifted(&self, d: DVec2) -> Self {
        Segment {
            start: self.start + d,
            ..*self
        }
    }
}

/// Where the line p + s n meets the midline of `b`: (s, point, position along
/// b from its start), if it does.
#[inline]
fn hit(p: DVec2, n: DVec2, b: &Segment) -> Option<(f64, DVec2, f64)> {
    let tb = b.axis;
    // s n − r t_b = b0 − p, r ∈ [0, l_b].
    let det = -n.x * tb.y + n.y * tb.x;
    if det.abs() < 1e-12 {
        return None; // B parallel to the ray
    }
    let rhs = b.start - p;
    let r = (n.x * rhs.y - n.y * rhs.x) / det;
    if !(0.0..=b.length).contains(&r) {
        return None;
    }
    let s = (rhs.x * -tb.y + tb.x * rhs.y) / det;
    Some((s, p + s * n, r))
}

/// Weight of an element whose ray meets a target at `r` from its start (length
/// `l`): 1 except within half an element `ds` of the target's ends, where it
/// falls linearly to 0 — the force stays continuous as an end passes.
#[inline]
fn end_weight(r: f64, l: f64, ds: f64) -> f64 {
    (2.0 * r.min(l - r) / ds).clamp(0.0, 1.0)
}

/// One surface-force element of platelet A that meets a target platelet.
#[derive(Clone, Copy, Debug)]
pub struct ElementHit {
    /// Index of the target (as given to [`element_hits`]).
    pub target: usize,
    /// Element centre on A's midline.
    pub p: DVec2,
    /// Where the element's normal line meets the target's midline.
    pub q: DVec2,
    /// Force on A (half the element's pressure × its length, along q → p);
    /// the target gets −force at q.
    pub force: DVec2,
    /// Half the element's |dp/dh| × its length: its stiffness.
    pub stiffness: f64,
}

/// The interacting elements of platelet `a` against `n_targets` candidates
/// `target(k)`: each of A's `segments` elements looks along its normal to both
/// sides and interacts only with the *nearest* candidate it meets there (a
/// farther platelet's double layer is screened by the nearer one). Lengths are
/// in units of `unit_m` metres (1 for SI, 1e-9 for nanometres); forces come out
/// in Pa × unit per unit depth (N/m for SI, nN/m for nm) and stiffnesses in
/// Pa. Every gap is seen from both of its faces, so each element carries half
/// (for two parallel platelets the two halves make F / l = P(h)).
#[inline]
pub fn element_hits(
    a: &Platelet,
    n_targets: usize,
    target: impl Fn(usize) -> Segment,
    law: &SurfaceForces,
    segments: usize,
    unit_m: f64,
    mut emit: impl FnMut(ElementHit),
) {
    let ta = a.axis();
    let na = DVec2::new(-ta.y, ta.x);
    let ds = a.length / segments as f64;
    let t = law.thickness_m / unit_m;
    let cutoff = law.cutoff_m / unit_m;
    for k in 0..segments {
        let p = a.centre + ((k as f64 + 0.5) * ds - 0.5 * a.length) * ta;
        for side in [1.0, -1.0] {
            let n = side * na;
            let mut best: Option<(f64, DVec2, usize, f64)> = None;
            for j in 0..n_targets {
                if let Some((s, q, r)) = hit(p, n, &target(j)) {
                    if s > 0.0 && best.is_none_or(|b| s < b.0) {
                        best = Some((s, q, j, r));
                    }
                }
            }
            let Some((s, q, j, r)) = best else { continue };
            let h = s - t;
            if h > cutoff {
                continue;
            }
            let b = target(j);
            let w = if b.endless {
                0.5 * ds
            } else {
                0.5 * ds * end_weight(r, b.length, ds)
            };
            let (pressure, slope) = law.pressure_and_slope(h * unit_m);
            emit(ElementHit {
                target: j,
                p,
                q,
                force: -w * pressure * n,
                stiffness: w * slope * unit_m,
            });
        }
    }
}

/// Surface forces (N/m) and torques (N m/m) on every platelet of `plates`,
/// the elements of the first `active` casting the rays (the rest are targets
/// only: periodic images, whose forces the caller adds to their originals);
/// see [`element_hits`].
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
        // Candidates: platelets whose midline can come within reach of A's.
        let near: Vec<usize> = (0..plates.len())
            .filter(|&j| {
                j != i
                    && plates[j].centre.distance(a.centre)
                        <= 0.5 * (a.length + plates[j].length) + reach
            })
            .collect();
        element_hits(
            a,
            near.len(),
            |k| Segment::of(&plates[near[k]]),
            law,
            segments,
            1.0,
            |e| {
                let j = near[e.target];
                force[i] += e.force;
                torque[i] += (e.p - a.centre).perp_dot(e.force);
                force[j] -= e.force;
                torque[j] += (e.q - plates[j].centre).perp_dot(-e.force);
            },
        );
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
