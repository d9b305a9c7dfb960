//! Contact laws between two spheres or a sphere and a wall.
//!
//! A law is composed of orthogonal parts:
//!
//! * **normal**: Hertz, f_n = 4/3 E* √R* δ^{3/2}, or a linear spring k_n δ;
//! * **normal damping**: f_d = c √(k m*) δ^q δ̇ with c from
//!   [`restitution`](super::restitution) so that a binary collision returns the
//!   requested restitution e (Tsuji et al. 1992 form for Hertz, q = 1/4);
//! * **tangential**: Mindlin spring with history, k_t = 8 G* √(R* δ) (or a
//!   constant k_t), the same damping form, and a Coulomb limit |f_t| ≤ μ f_n
//!   on the total (elastic + viscous) normal force, so that an impact in gross
//!   sliding transmits exactly μ times the normal impulse;
//! * **rolling** (optional): elastic–plastic spring–dashpot "EPSD2" (Wensrich &
//!   Katterfeld 2012), k_r = 2.25 k_n μ_r² R*², |M_r| ≤ μ_r R* f_n.
//!
//! The law is a type parameter of the force loop ([`Law`]), so the loop is
//! monomorphised; [`ContactModel`] is the enum the configuration selects.

use super::lanes::{Real, Row4, V3};
use super::restitution::{damping_for_restitution, ForceExponents, HERTZ, LINEAR};
use crate::material::{effective_shear_modulus, effective_youngs_modulus, Solid};
use glam::DVec3;
use serde::{Deserialize, Serialize};

/// The contact model, as chosen in a configuration.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "model", rename_all = "snake_case", deny_unknown_fields)]
pub enum ContactModel {
    /// Hertz normal force, Mindlin tangential spring with history.
    HertzMindlin,
    /// Linear spring–dashpot with constant stiffnesses.
    LinearSpringDashpot {
        /// Normal stiffness k_n (N/m).
        normal_stiffness_n_m: f64,
        /// Tangential stiffness k_t (N/m).
        tangential_stiffness_n_m: f64,
    },
}

impl ContactModel {
    /// Exponents of the normal law, for the restitution calibration.
    pub fn exponents(&self) -> ForceExponents {
        match self {
            ContactModel::HertzMindlin => HERTZ,
            ContactModel::LinearSpringDashpot { .. } => LINEAR,
        }
    }
}

/// Constants of one pair of solids.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PairConstants {
    /// Effective Young's modulus E* (Pa).
    pub e_star: f64,
    /// Effective shear modulus G* (Pa).
    pub g_star: f64,
    /// Sliding friction μ.
    pub friction: f64,
    /// Rolling friction μ_r.
    pub rolling_friction: f64,
    /// Dimensionless damping c of the restitution calibration.
    pub damping: f64,
    /// The restitution the damping reproduces.
    pub restitution: f64,
}

impl PairConstants {
    /// Constants of a particle–particle pair. Different solids take the mean of their
    /// friction, rolling friction and restitution coefficients.
    pub fn particle_particle(a: &Solid, b: &Solid, model: &ContactModel) -> Self {
        let e = 0.5 * (a.restitution + b.restitution);
        PairConstants {
            e_star: effective_youngs_modulus(a, b),
            g_star: effective_shear_modulus(a, b),
            friction: 0.5 * (a.friction + b.friction),
            rolling_friction: 0.5 * (a.rolling_friction + b.rolling_friction),
            damping: damping_for_restitution(model.exponents(), e),
            restitution: e,
        }
    }

    /// Constants of a particle–wall pair: friction and restitution are the wall's,
    /// which describes the sphere–wall pair.
    pub fn particle_wall(particle: &Solid, wall: &Solid, model: &ContactModel) -> Self {
        PairConstants {
            e_star: effective_youngs_modulus(particle, wall),
            g_star: effective_shear_modulus(particle, wall),
            friction: wall.friction,
            rolling_friction: wall.rolling_friction,
            damping: damping_for_restitution(model.exponents(), wall.restitution),
            restitution: wall.restitution,
        }
    }
}

/// The constants of [`PairConstants`] that the force loop reads, one per lane.
#[derive(Clone, Copy, Debug)]
pub struct LaneConstants<S> {
    /// Effective Young's modulus E* (Pa).
    pub e_star: S,
    /// Effective shear modulus G* (Pa).
    pub g_star: S,
    /// Sliding friction μ.
    pub friction: S,
    /// Dimensionless damping c of the restitution calibration.
    pub damping: S,
}

impl From<&PairConstants> for LaneConstants<f64> {
    #[inline(always)]
    fn from(pc: &PairConstants) -> Self {
        LaneConstants {
            e_star: pc.e_star,
            g_star: pc.g_star,
            friction: pc.friction,
            damping: pc.damping,
        }
    }
}

impl LaneConstants<f64> {
    /// (E*, G*, μ, c) of `pc`, in one row, for loading into lanes.
    pub fn row(pc: &PairConstants) -> Row4 {
        let c = LaneConstants::from(pc);
        Row4([c.e_star, c.g_star, c.friction, c.damping])
    }
}

/// Stiffnesses and damping of a contact at overlap δ.
#[derive(Clone, Copy, Debug)]
pub struct LawTerms<S> {
    /// Elastic normal force (N).
    pub fn_elastic: S,
    /// Normal damping coefficient (N s/m).
    pub gamma_n: S,
    /// Tangential stiffness (N/m).
    pub kt: S,
    /// Tangential damping coefficient (N s/m).
    pub gamma_t: S,
    /// Normal contact stiffness for the rolling spring (N/m).
    pub kn: S,
}

/// A normal + tangential contact law evaluated in the force loop, for one
/// contact (`S = f64`) or several side by side (four AVX lanes).
pub trait Law: Sync + Send + Copy {
    /// Terms at overlap `delta` (m) for effective radius `r_eff` (m) and mass `m_eff` (kg).
    fn terms<S: Real>(&self, pc: &LaneConstants<S>, r_eff: S, m_eff: S, delta: S) -> LawTerms<S>;
}

/// Hertz–Mindlin.
#[derive(Clone, Copy, Debug)]
pub struct Hertz;

impl Law for Hertz {
    #[inline(always)]
    fn terms<S: Real>(&self, pc: &LaneConstants<S>, r_eff: S, m_eff: S, delta: S) -> LawTerms<S> {
        let sqrt_rd = (r_eff * delta).sqrt();
        let sn = S::splat(2.0) * pc.e_star * sqrt_rd; // dF_n/dδ
        let st = S::splat(8.0) * pc.g_star * sqrt_rd;
        let two_thirds = S::splat(2.0 / 3.0);
        // γ_n = c √(k m*) δ^{1/4} with k = 4/3 E* √R*, i.e. c √(2/3 S_n m*).
        LawTerms {
            fn_elastic: two_thirds * sn * delta,
            gamma_n: pc.damping * (two_thirds * sn * m_eff).sqrt(),
            kt: st,
            gamma_t: pc.damping * (two_thirds * st * m_eff).sqrt(),
            kn: sn,
        }
    }
}

/// Linear spring–dashpot.
#[derive(Clone, Copy, Debug)]
pub struct Linear {
    /// Normal stiffness (N/m).
    pub kn: f64,
    /// Tangential stiffness (N/m).
    pub kt: f64,
}

impl Law for Linear {
    #[inline(always)]
    fn terms<S: Real>(&self, pc: &LaneConstants<S>, _r_eff: S, m_eff: S, delta: S) -> LawTerms<S> {
        let (kn, kt) = (S::splat(self.kn), S::splat(self.kt));
        LawTerms {
            fn_elastic: kn * delta,
            gamma_n: pc.damping * (kn * m_eff).sqrt(),
            kt,
            gamma_t: pc.damping * (kt * m_eff).sqrt(),
            kn,
        }
    }
}

/// Geometry and kinematics of one contact (or one per lane), seen from body i.
#[derive(Clone, Copy, Debug)]
pub struct ContactKinematics<S> {
    /// Unit normal from i towards j (or towards the wall).
    pub n: V3<S>,
    /// Overlap δ > 0 (m).
    pub delta: S,
    /// Effective radius R* (m).
    pub r_eff: S,
    /// Effective mass m* (kg).
    pub m_eff: S,
    /// Velocity of i relative to j at the contact point at mid-step, t + Δt/2 (m/s):
    /// advances the tangential spring (midpoint rule).
    pub v_rel: V3<S>,
    /// The same relative velocity predicted at the end of the step, t + Δt (m/s):
    /// sets the viscous forces, which act at t + Δt, to second order.
    pub v_rel_end: V3<S>,
}

/// Result of one contact evaluation: what acts on body i.
#[derive(Clone, Copy, Debug)]
pub struct ContactForce<S> {
    /// Normal plus tangential force on i (N); j receives the opposite.
    pub force: V3<S>,
    /// Tangential part of `force` (N), for the torque arms.
    pub tangential: V3<S>,
    /// Normal force, elastic plus viscous, ≥ 0 (N): the Coulomb and rolling limits.
    pub normal: S,
    /// Normal contact stiffness (N/m), for the rolling spring.
    pub kn: S,
}

/// Evaluates a contact (or one per lane) and advances its tangential spring
/// `shear` (m) over the time step `dt` (s).
#[inline(always)]
pub fn contact_force<S: Real, L: Law>(
    law: L,
    pc: &LaneConstants<S>,
    k: &ContactKinematics<S>,
    dt: S,
    shear: &mut V3<S>,
) -> ContactForce<S> {
    let n = k.n;
    let t = law.terms(pc, k.r_eff, k.m_eff, k.delta);
    let vn = k.v_rel_end.dot(n); // > 0 when approaching
    let fn_total = (t.fn_elastic + t.gamma_n * vn).max(S::splat(0.0));

    // Tangential spring: rotate the history onto the current tangent plane,
    // keeping its length, then add the tangential displacement of this step.
    let vt_mid = k.v_rel - n.scale(k.v_rel.dot(n));
    let vt = k.v_rel_end - n.scale(vn);
    let old_len2 = shear.length_squared();
    let s = *shear - n.scale(shear.dot(n));
    let new_len2 = s.length_squared();
    let zero = S::splat(0.0);
    let s = V3::select(new_len2.gt(zero), s.scale((old_len2 / new_len2).sqrt()), s);
    let s = s + vt_mid.scale(dt);
    let ft = s.scale(-t.kt) - vt.scale(t.gamma_t);
    let limit = pc.friction * fn_total;
    let ft_len2 = ft.length_squared();
    // Gross sliding: cap at μ f_n and keep the spring consistent with the cap.
    let sliding = ft_len2.gt(limit * limit);
    let (ft, s) = if S::any(sliding) {
        let ft_cap = ft.scale(limit / ft_len2.sqrt());
        let s_cap = (-(ft_cap + vt.scale(t.gamma_t))).div_by(t.kt);
        (
            V3::select(sliding, ft_cap, ft),
            V3::select(sliding, s_cap, s),
        )
    } else {
        (ft, s)
    };
    *shear = s;
    ContactForce {
        force: n.scale(-fn_total) + ft,
        tangential: ft,
        normal: fn_total,
        kn: t.kn,
    }
}

/// Advances the rolling torque `roll` (N m) of a contact with normal `n`,
/// effective radius `r_eff` (m), normal stiffness `kn` (N/m) and normal force
/// `normal` (N) under the relative angular velocity `w_rel` (rad/s) over `dt`
/// (s), and returns it: EPSD2, k_r = 2.25 k_n μ_r² R*², |M_r| ≤ μ_r R* f_n.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
pub fn rolling_torque(
    pc: &PairConstants,
    n: DVec3,
    r_eff: f64,
    kn: f64,
    normal: f64,
    w_rel: DVec3,
    dt: f64,
    roll: &mut DVec3,
) -> DVec3 {
    if pc.rolling_friction <= 0.0 {
        return DVec3::ZERO;
    }
    let kr = 2.25 * kn * (pc.rolling_friction * r_eff).powi(2);
    let wt = w_rel - w_rel.dot(n) * n;
    let mut m = *roll - roll.dot(n) * n;
    m -= kr * wt * dt;
    let m_lim = pc.rolling_friction * r_eff * normal;
    let len = m.length();
    if len > m_lim {
        m *= m_lim / len;
    }
    *roll = m;
    m
}
