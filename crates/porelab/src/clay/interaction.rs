//! Surface forces between 2D clay platelets: double-layer repulsion and van
//! der Waals attraction, integrated over the facing sides — as the gradient of
//! an interaction energy, so that they are conservative.
//!
//! A platelet is a rigid rectangle of length l and thickness t (its midline a
//! segment of length l). Every platelet's midline is cut into equal elements
//! (length ds); the element at p sees a target platelet B where the
//! perpendicular from p meets B's midline, at the clear gap h = |N| − t
//! (N = n_B·(p − c_B), the two half-thicknesses removed), and on each side of
//! its platelet only the nearest target (a farther double layer is screened by
//! the nearer platelet). Its energy is a Derjaguin sum,
//! E = ½ ds cos²α τ Φ(h), with Φ(h) = ∫_h^∞ P dh′ the interaction energy per
//! unit area of parallel plates, P = p_DDL + p_vdW, α the angle between the
//! platelets (cos²α: the element's share facing B, smooth and zero edge-on)
//! and τ a taper at B's ends; every gap is seen from both of its faces, hence
//! the ½. A platelet's ends are small faces too: each edge (area t, normal
//! along the axis) facing a target's face adds t sin²α τ Φ(h) at the capsule
//! gap — without it nothing kept an edge off a face, and edge-to-face contacts
//! formed freely at any stress (the edges repel with the face law: a pH above
//! the edges' point of zero charge). The forces and torques on both platelets
//! are the exact derivatives
//! of E (see [`element_hits`]): the normal pressure, a tangential force at
//! the ends (overlapping repulsive platelets push each other apart along
//! their length, as the overlap area costs energy) and an aligning couple.
//! Why the energy: a force law that is not a gradient (e.g. the pressure
//! along each element's normal, with no end force) does net work around
//! closed paths, and an assembly under it never comes to rest — the random
//! fabrics here kept moving at the step cap forever.
//!
//! Parallel, fully facing platelets get F / l = P(h) exactly; as the angle
//! between two platelets hinged at one end grows, the force falls and its point
//! of action moves toward the closer ends (tested); forces are the gradient of
//! the energy to 2e-5 (tested).
//!
//! * Double layer: p_DDL(h) from the exact plate–plate solution of
//!   [`ddl`] at half-spacing h/2, tabulated once per chemistry (ln p on
//!   4096 nodes uniform in d from the minimum gap to the cutoff, linear
//!   interpolation: < 1e-4 relative, tested) and extended beyond the table by
//!   the weak-overlap decay e^{−κh}; Φ integrated from it by Simpson's rule and
//!   interpolated as a cubic Hermite spline with dΦ/dh = −P at the nodes.
//! * Within half an element of a target's ends τ falls to zero as a
//!   smoothstep, and the nearest target screens the second nearest by
//!   cos²α τ S(Δh / t) (S a smoothstep over one platelet thickness of gap
//!   difference): E, the forces and their slopes stay continuous as an end
//!   passes, as targets swap order and as a platelet turns edge-on. The
//!   pressure is switched smoothly to zero over the last fifth of the cutoff.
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
    /// Interaction energy per unit area Φ(h) = ∫_h^cutoff P dh (J/m²) at
    /// clear gaps `min_gap_m` + k `energy_dh`: the potential of the forces.
    /// (Φ, P) at the nodes: cubic Hermite interpolation with dΦ/dh = −P.
    table_energy: Vec<[f64; 2]>,
    energy_dh: f64,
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
        let mut law = SurfaceForces {
            d0,
            dd,
            table_ln_p,
            kappa,
            table_energy: Vec::new(),
            energy_dh: (cutoff_m - min_gap_m) / (TABLE_NODES - 1) as f64,
            hamaker_j,
            thickness_m,
            min_gap_m,
            cutoff_m,
        };
        // Φ by Simpson's rule on each interval, accumulated from the cutoff in.
        let h = |k: f64| min_gap_m + k * law.energy_dh;
        let mut energy = vec![[0.0, 0.0]; TABLE_NODES];
        for k in (0..TABLE_NODES - 1).rev() {
            let (a, b) = (h(k as f64), h(k as f64 + 1.0));
            let pa = law.pressure(a);
            let simpson =
                (pa + 4.0 * law.pressure(0.5 * (a + b)) + law.pressure(b)) * (b - a) / 6.0;
            energy[k] = [energy[k + 1][0] + simpson, pa];
        }
        law.table_energy = energy;
        Ok(law)
    }

    /// The strongest net attraction between facing platelets, max(0, −min P)
    /// (Pa): attracting platelets press on their contacts with it whatever
    /// the load.
    pub fn max_attraction_pa(&self) -> f64 {
        self.table_energy.iter().fold(0.0, |m, &[_, p]| m.max(-p))
    }

    /// Interaction energy per unit area Φ(h) (J/m²) at clear gap `h` (m), the
    /// potential of [`pressure`](Self::pressure): P = −dΦ/dh; zero beyond the
    /// cutoff, continued linearly (constant pressure) below the minimum gap.
    pub fn energy(&self, h: f64) -> f64 {
        if h >= self.cutoff_m {
            return 0.0;
        }
        let [phi0, p0] = self.table_energy[0];
        if h <= self.min_gap_m {
            return phi0 + p0 * (self.min_gap_m - h);
        }
        let x = (h - self.min_gap_m) / self.energy_dh;
        let k = (x as usize).min(self.table_energy.len() - 2);
        let w = x - k as f64;
        let ([a, pa], [b, pb]) = (self.table_energy[k], self.table_energy[k + 1]);
        // Hermite basis on [0, 1]; the slopes −P scaled by the node spacing.
        let (w2, w3) = (w * w, w * w * w);
        let dh = self.energy_dh;
        (2.0 * w3 - 3.0 * w2 + 1.0) * a
            + (w3 - 2.0 * w2 + w) * (-pa * dh)
            + (-2.0 * w3 + 3.0 * w2) * b
            + (w3 - w2) * (-pb * dh)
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

/// Where the perpendicular from `p` meets the midline of `b`: the signed
/// distance N = n_B·(p − c_B) along b's normal and the position r of the foot
/// along b from its start, if the foot lies on b.
#[inline]
fn foot(p: DVec2, b: &Segment) -> Option<(f64, f64)> {
    let d = p - b.start;
    let r = b.axis.dot(d);
    if !(0.0..=b.length).contains(&r) {
        return None;
    }
    Some((b.axis.perp().dot(d), r))
}

/// Taper of an element whose foot lies on a target at `r` from its start
/// (length `l`): 1 except within half an element `ds` of the target's ends,
/// where it falls to 0 as a smoothstep (value and slope continuous, so the
/// forces, which contain the slope, are continuous too); and d taper / dr.
#[inline]
fn end_taper(r: f64, l: f64, ds: f64) -> (f64, f64) {
    let (d, sign) = if r < l - r { (r, 1.0) } else { (l - r, -1.0) };
    let x = 2.0 * d / ds;
    if x >= 1.0 {
        return (1.0, 0.0);
    }
    let x = x.max(0.0);
    (
        x * x * (3.0 - 2.0 * x),
        sign * 6.0 * x * (1.0 - x) * 2.0 / ds,
    )
}

/// One surface-force element of platelet A interacting with a target platelet.
#[derive(Clone, Copy, Debug)]
pub struct ElementHit {
    /// Index of the target (as given to [`element_hits`]).
    pub target: usize,
    /// The element's centre: the force on A and its reaction on the target
    /// both act here (on the target: on the point of its rigid frame there).
    pub point: DVec2,
    /// Force on A; the target gets −force.
    pub force: DVec2,
    /// Couple on A from the alignment term; the target gets −couple.
    pub couple: f64,
    /// Stiffness of the element (|d force / d gap| and the end terms): the
    /// density scaling of the relaxation.
    pub stiffness: f64,
    /// Rotational stiffness of the couple (per radian).
    pub couple_stiffness: f64,
    /// The element's share of the interaction energy.
    pub energy: f64,
}

/// A target seen by an element: clear gap, signed normal distance, foot
/// position, target index.
#[derive(Clone, Copy)]
struct Seen {
    h: f64,
    normal_distance: f64,
    r: f64,
    target: usize,
}

/// The interacting elements of platelet `a` against `n_targets` candidates
/// `target(k)`: a Derjaguin sum over A's `segments` elements (length ds).
/// An element at p sees a target B when the perpendicular from p meets B's
/// midline, at the clear gap h = |N| − t (N = n_B·(p − c_B)); on each side of
/// A only the nearest target counts (a farther double layer is screened by the
/// nearer platelet). The element's energy is
/// E = ½ ds [c₁ τ₁ Φ(h₁) + (1 − c₁ τ₁ S) c₂ τ₂ Φ(h₂)]: Φ the energy per area
/// of [`SurfaceForces::energy`], c = cos²α = (t_A·t_B)² the alignment (smooth,
/// zero for a platelet edge-on to A), τ the end taper of the target,
/// S = smoothstep((h₂ − h₁) / t) — the second nearest shows through the
/// nearest's end, past an edge-on nearest and when both are at the same gap,
/// so E is continuous and smooth; every gap is seen from both of its
/// faces, hence the ½. The forces are the exact gradient of E with respect to
/// both bodies' positions and angles: with δp the rigid-body displacements of
/// A and of the target at p, δN = n_B·(δp_A − δp_B) and δr = t_B·(δp_A − δp_B),
/// so the force on A at p is −(∂E/∂h sgn N n_B + ∂E/∂r t_B), the target gets
/// its opposite at p, and the alignment term adds opposite couples: momentum
/// and angular momentum are conserved, and the forces are conservative, so an
/// assembly can come to rest in a minimum of its energy. For two parallel,
/// fully facing platelets F / l = P(h). Lengths are in units of `unit_m` metres
/// (1 for SI, 1e-9 for nanometres); forces come out in Pa × unit per unit depth
/// (N/m for SI, nN/m for nm), stiffnesses in Pa, energies in Pa × unit².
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
    let na = ta.perp();
    let ds = a.length / segments as f64;
    let t = law.thickness_m / unit_m;
    let cutoff = law.cutoff_m / unit_m;
    let half = 0.5 * ds;
    // Pressure (in units), its stiffness and the energy per area at a gap.
    let at = |h: f64| {
        let (p, slope) = law.pressure_and_slope(h * unit_m);
        (p, slope * unit_m, law.energy(h * unit_m) / unit_m)
    };
    for k in 0..segments {
        let p = a.centre + ((k as f64 + 0.5) * ds - 0.5 * a.length) * ta;
        // The nearest two on each side of A.
        let mut seen: [[Option<Seen>; 2]; 2] = [[None; 2]; 2];
        for j in 0..n_targets {
            let b = target(j);
            let Some((nd, r)) = foot(p, &b) else {
                continue;
            };
            let h = nd.abs() - t;
            if h > cutoff {
                continue;
            }
            // The foot p − N n_B lies on A's side `side`.
            let side = (na.dot(-nd * b.axis.perp()) < 0.0) as usize;
            let s = Seen {
                h,
                normal_distance: nd,
                r,
                target: j,
            };
            let [first, second] = &mut seen[side];
            if first.is_none_or(|f| h < f.h) {
                *second = *first;
                *first = Some(s);
            } else if second.is_none_or(|f| h < f.h) {
                *second = Some(s);
            }
        }
        for [first, second] in seen {
            let Some(s1) = first else { continue };
            let b1 = target(s1.target);
            let (tau1, dtau1) = taper(&s1, &b1, ds);
            let c1 = alignment(ta, b1.axis);
            let (p1, k1, phi1) = at(s1.h);
            // The nearest screens the second by c₁ τ₁ S(Δh / t): fully when it
            // faces A and lies a platelet thickness nearer; not at all past its
            // end, edge-on, or at the same gap (then both face A).
            let (mut x2, mut screen, mut dscreen, mut stiff2) = (0.0, 0.0, 0.0, 0.0);
            if let Some(s2) = second {
                let b2 = target(s2.target);
                let (tau2, dtau2) = taper(&s2, &b2, ds);
                let c2 = alignment(ta, b2.axis);
                let (p2, k2, phi2) = at(s2.h);
                let (sm, dsm) = smoothstep((s2.h - s1.h) / t);
                (screen, dscreen) = (sm, dsm / t);
                let open = 1.0 - c1 * tau1 * screen;
                x2 = half * c2 * tau2 * phi2;
                stiff2 = 6.0 * x2.abs() / (t * t);
                if open > 0.0 && x2 != 0.0 {
                    let end2 = end_stiffness(tau2, phi2, p2, ds);
                    emit(gradient(
                        p,
                        ta,
                        &s2,
                        &b2,
                        [
                            -half * open * c2 * tau2 * p2 - x2 * c1 * tau1 * dscreen,
                            half * open * c2 * dtau2 * phi2,
                            half * open * tau2 * phi2,
                        ],
                        half * (open * (c2 * tau2 * k2 + end2)) + stiff2,
                        open * x2,
                    ));
                }
            }
            let end1 = end_stiffness(tau1, phi1, p1, ds);
            emit(gradient(
                p,
                ta,
                &s1,
                &b1,
                [
                    -half * c1 * tau1 * p1 + x2 * c1 * tau1 * dscreen,
                    half * c1 * dtau1 * phi1 - x2 * c1 * dtau1 * screen,
                    half * tau1 * phi1 - x2 * tau1 * screen,
                ],
                half * (c1 * tau1 * k1 + end1) + stiff2,
                half * c1 * tau1 * phi1,
            ));
        }
    }
    // The edges: each end of A, a face of area t whose normal is A's axis,
    // facing the targets in front of it with weight sin²α = 1 − c, at the
    // capsule gap h = |N| − t; E = t (1 − c) τ Φ(h), summed over the targets
    // (an edge is small: no screening).
    for (edge, outward) in [
        (a.centre - 0.5 * a.length * ta, -ta),
        (a.centre + 0.5 * a.length * ta, ta),
    ] {
        for j in 0..n_targets {
            let b = target(j);
            let Some((nd, r)) = foot(edge, &b) else {
                continue;
            };
            let h = nd.abs() - t;
            if h > cutoff || outward.dot(-nd * b.axis.perp()) <= 0.0 {
                continue;
            }
            let s = Seen {
                h,
                normal_distance: nd,
                r,
                target: j,
            };
            let (tau, dtau) = taper(&s, &b, ds);
            let facing = 1.0 - alignment(ta, b.axis);
            let (p, k, phi) = at(h);
            let end = end_stiffness(tau, phi, p, ds);
            emit(gradient(
                edge,
                ta,
                &s,
                &b,
                [
                    -t * facing * tau * p,
                    t * facing * dtau * phi,
                    -t * tau * phi,
                ],
                t * (facing * tau * k + end),
                t * facing * tau * phi,
            ));
        }
    }
}

/// c = cos² α = (t_A·t_B)²: the alignment factor of the energy (smooth, zero
/// edge-on).
#[inline]
fn alignment(ta: DVec2, tb: DVec2) -> f64 {
    ta.dot(tb).powi(2)
}

/// Smoothstep S(x) = 3x² − 2x³ on [0, 1] (0 below, 1 above) and dS/dx.
#[inline]
fn smoothstep(x: f64) -> (f64, f64) {
    let x = x.clamp(0.0, 1.0);
    (x * x * (3.0 - 2.0 * x), 6.0 * x * (1.0 - x))
}

/// End taper of a seen target (none for an endless sheet).
#[inline]
fn taper(s: &Seen, b: &Segment, ds: f64) -> (f64, f64) {
    if b.endless {
        (1.0, 0.0)
    } else {
        end_taper(s.r, b.length, ds)
    }
}

/// The element hit of an element at `p` (platelet axis `ta`) seeing `s` on
/// target `b`, from the derivatives of its energy terms [∂E/∂h, ∂E/∂r, ∂E/∂c]
/// (gap, foot position, alignment c = cos²(θ_B − θ_A)): the force on A at p is
/// −(∂E/∂h sgn N n_B + ∂E/∂r t_B) and the couple on A −∂E/∂c ∂c/∂θ_A, with
/// ∂c/∂θ_A = 2 cos sin(θ_B − θ_A); the target gets the opposites.
#[inline]
fn gradient(
    p: DVec2,
    ta: DVec2,
    s: &Seen,
    b: &Segment,
    [de_dh, de_dr, de_dc]: [f64; 3],
    stiffness: f64,
    energy: f64,
) -> ElementHit {
    let tb = b.axis;
    let (cos, sin) = (ta.dot(tb), ta.perp_dot(tb));
    ElementHit {
        target: s.target,
        point: p,
        force: -(de_dh * s.normal_distance.signum() * tb.perp() + de_dr * tb),
        couple: -de_dc * 2.0 * cos * sin,
        stiffness,
        couple_stiffness: 2.0 * de_dc.abs(),
        energy,
    }
}

/// Stiffness (per unit element weight) of the end-taper terms of a target at
/// taper `tau` (zero away from its ends): |Φ| |τ''| + |P| |τ'| with the
/// smoothstep bounds |τ'| ≤ 3/ds, |τ''| ≤ 12/ds².
#[inline]
fn end_stiffness(tau: f64, phi: f64, p: f64, ds: f64) -> f64 {
    if tau < 1.0 {
        phi.abs() * 12.0 / (ds * ds) + p.abs() * 3.0 / ds
    } else {
        0.0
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
                torque[i] += (e.point - a.centre).perp_dot(e.force) + e.couple;
                force[j] -= e.force;
                torque[j] += (e.point - plates[j].centre).perp_dot(-e.force) - e.couple;
            },
        );
    }
}

/// Surface-force energy (J/m) of `plates`, the potential of
/// [`surface_forces`] (same arguments).
pub fn surface_energy(
    plates: &[Platelet],
    active: usize,
    law: &SurfaceForces,
    segments: usize,
) -> f64 {
    let mut energy = 0.0;
    for a in plates.iter().take(active) {
        let others: Vec<&Platelet> = plates.iter().filter(|p| !std::ptr::eq(*p, a)).collect();
        element_hits(
            a,
            others.len(),
            |k| Segment::of(others[k]),
            law,
            segments,
            1.0,
            |e| energy += e.energy,
        );
    }
    energy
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

/// Surface forces of a z:z salt at `molar` (25 °C), σ = 0.121 C/m², A = 2.2e-20 J,
/// t = 1 nm, minimum gap 0.5 nm, cutoff 5 Debye lengths: the tests' chemistry.
#[cfg(test)]
pub(crate) fn test_law(molar: f64, valence: u32) -> SurfaceForces {
    let fluid = Electrolyte {
        valence,
        ..Electrolyte::nacl(molar)
    };
    SurfaceForces::new(
        &fluid,
        &Surface::ConstantCharge { charge_c_m2: 0.121 },
        2.2e-20,
        1e-9,
        0.5e-9,
        5.0 * fluid.debye_length_m(),
    )
    .unwrap()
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

    /// A platelet edge-on to another's face is repelled by its edge: the end
    /// of A perpendicular above the middle of B, at clear gaps 0.5–40 nm:
    /// the force is t P(h) along A's axis (1e-9), with no torque on A.
    #[test]
    fn an_edge_facing_a_face_feels_the_plate_pressure_on_its_area() {
        let l = law();
        let b = Platelet {
            centre: DVec2::ZERO,
            angle: 0.0,
            length: 200e-9,
        };
        for h in [0.5e-9, 1.5e-9, 3e-9, 8e-9, 20e-9, 40e-9] {
            let a = Platelet {
                centre: DVec2::new(3e-9, 1e-9 + h + 50e-9),
                angle: std::f64::consts::FRAC_PI_2,
                length: 100e-9,
            };
            let f = pair_force(&a, &b, &l, 20);
            let want = 1e-9 * l.pressure(h);
            assert!(
                (f.force_a.y / want - 1.0).abs() < 1e-9,
                "h {h}: {:?} vs {want}",
                f.force_a
            );
            assert!(f.force_a.x.abs() < 1e-9 * want);
            assert!(f.torque_a.abs() < 1e-9 * want * 100e-9);
        }
    }

    /// The contacts' stress scale: Ca 1e-3 mol/L at a 0.5 nm minimum gap
    /// attracts most at the minimum gap (van der Waals 8.7 MPa over a double
    /// layer of 3.9 MPa), so its strongest attraction is −P(0.5 nm); Na 1e-3
    /// repels there and attracts only far out, weakly.
    #[test]
    fn strongest_attraction_sets_the_contact_stress_scale() {
        let (na, ca) = (test_law(1e-3, 1), test_law(1e-3, 2));
        eprintln!(
            "Na: P(0.5 nm) {:.3e}, max attraction {:.3e}; Ca: {:.3e}, {:.3e} Pa",
            na.pressure(0.5e-9),
            na.max_attraction_pa(),
            ca.pressure(0.5e-9),
            ca.max_attraction_pa()
        );
        assert!(ca.pressure(0.5e-9) < -4e6);
        assert!((ca.max_attraction_pa() / -ca.pressure(0.5e-9) - 1.0).abs() < 1e-9);
        assert!(na.pressure(0.5e-9) > 0.0 && na.max_attraction_pa() < 1e-3 * na.pressure(0.5e-9));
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

    /// The surface forces are the gradient of the surface energy: three
    /// platelets, inclined and partly overlapping so that elements see the ends
    /// (taper) and past them to the third, an edge facing a face; then the
    /// third brought to within a
    /// screening length of the second's gap (partial screening), and turned
    /// near edge-on; the forces and torques on each against central
    /// differences of the energy (step 1e-13 m, 1e-7 rad), to 1e-4 of the
    /// largest force (measured ≤ 2e-5: the energy table's Hermite interpolation).
    #[test]
    fn surface_forces_are_the_gradient_of_the_energy() {
        let l = law();
        let plate = |x: f64, y: f64, angle: f64, length: f64| Platelet {
            centre: DVec2::new(x * 1e-9, y * 1e-9),
            angle,
            length: length * 1e-9,
        };
        let a = plate(0.0, 0.0, 0.0, 100.0);
        let b = plate(61.3, 4.1, 0.07, 80.0);
        for c in [
            plate(20.2, 9.3, -0.05, 90.0),
            plate(20.2, 3.9, 0.09, 90.0),
            plate(20.2, 9.3, 1.45, 90.0),
        ] {
            let plates = [a, b, c];
            let mut f = [DVec2::ZERO; 3];
            let mut t = [0.0; 3];
            surface_forces(&plates, 3, &l, 17, &mut f, &mut t);
            let scale = f.iter().map(|f| f.length()).fold(0.0, f64::max);
            let energy = |k: usize, dof: usize, step: f64| {
                let mut p = plates;
                match dof {
                    0 => p[k].centre.x += step,
                    1 => p[k].centre.y += step,
                    _ => p[k].angle += step,
                }
                surface_energy(&p, 3, &l, 17)
            };
            for k in 0..3 {
                let (hx, ha) = (1e-13, 1e-7);
                let gx = -(energy(k, 0, hx) - energy(k, 0, -hx)) / (2.0 * hx);
                let gy = -(energy(k, 1, hx) - energy(k, 1, -hx)) / (2.0 * hx);
                let ga = -(energy(k, 2, ha) - energy(k, 2, -ha)) / (2.0 * ha);
                let err = [f[k].x - gx, f[k].y - gy, (t[k] - ga) / 100e-9].map(|e| e.abs() / scale);
                eprintln!("{k}: F {:?} τ {:.4e}: relative errors {err:?}", f[k], t[k]);
                assert!(err.iter().all(|&e| e < 1e-4), "platelet {k}: {err:?}");
            }
        }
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
