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

/// Stiffnesses and damping of a contact at overlap δ.
#[derive(Clone, Copy, Debug)]
pub struct LawTerms {
    /// Elastic normal force (N).
    pub fn_elastic: f64,
    /// Normal damping coefficient (N s/m).
    pub gamma_n: f64,
    /// Tangential stiffness (N/m).
    pub kt: f64,
    /// Tangential damping coefficient (N s/m).
    pub gamma_t: f64,
    /// Normal contact stiffness for the rolling spring (N/m).
    pub kn: f64,
}

/// A normal + tangential contact law evaluated in the force loop.
pub trait Law: Sync + Send + Copy {
    /// Terms at overlap `delta` (m) for effective radius `r_eff` (m) and mass `m_eff` (kg).
    fn terms(&self, pc: &PairConstants, r_eff: f64, m_eff: f64, delta: f64) -> LawTerms;
}

/// Hertz–Mindlin.
#[derive(Clone, Copy, Debug)]
pub struct Hertz;

impl Law for Hertz {
    #[inline(always)]
    fn terms(&self, pc: &PairConstants, r_eff: f64, m_eff: f64, delta: f64) -> LawTerms {
        let sqrt_rd = (r_eff * delta).sqrt();
        let sn = 2.0 * pc.e_star * sqrt_rd; // dF_n/dδ
        let st = 8.0 * pc.g_star * sqrt_rd;
        // γ_n = c √(k m*) δ^{1/4} with k = 4/3 E* √R*, i.e. c √(2/3 S_n m*).
        LawTerms {
            fn_elastic: 2.0 / 3.0 * sn * delta,
            gamma_n: pc.damping * (2.0 / 3.0 * sn * m_eff).sqrt(),
            kt: st,
            gamma_t: pc.damping * (2.0 / 3.0 * st * m_eff).sqrt(),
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
    fn terms(&self, pc: &PairConstants, _r_eff: f64, m_eff: f64, delta: f64) -> LawTerms {
        LawTerms {
            fn_elastic: self.kn * delta,
            gamma_n: pc.damping * (self.kn * m_eff).sqrt(),
            kt: self.kt,
            gamma_t: pc.damping * (self.kt * m_eff).sqrt(),
            kn: self.kn,
        }
    }
}

/// Geometry and kinematics of one contact, seen from body i.
#[derive(Clone, Copy, Debug)]
pub struct ContactKinematics {
    /// Unit normal from i towards j (or towards the wall).
    pub n: DVec3,
    /// Overlap δ > 0 (m).
    pub delta: f64,
    /// Effective radius R* (m).
    pub r_eff: f64,
    /// Effective mass m* (kg).
    pub m_eff: f64,
    /// Velocity of i relative to j at the contact point at mid-step, t + Δt/2 (m/s):
    /// advances the tangential spring (midpoint rule).
    pub v_rel: DVec3,
    /// The same relative velocity predicted at the end of the step, t + Δt (m/s):
    /// sets the viscous forces, which act at t + Δt, to second order.
    pub v_rel_end: DVec3,
    /// Angular velocity of i relative to j (rad/s), for rolling resistance.
    pub w_rel: DVec3,
}

/// Result of one contact evaluation: what acts on body i.
#[derive(Clone, Copy, Debug, Default)]
pub struct ContactForce {
    /// Total force on i (N); j receives the opposite.
    pub force: DVec3,
    /// Tangential part of `force` (N), for the torque arms.
    pub tangential: DVec3,
    /// Rolling-resistance torque on i (N m); j receives the opposite.
    pub rolling_torque: DVec3,
}

/// Evaluates a contact and advances its tangential spring `shear` (m) and rolling
/// torque `roll` (N m) over the time step `dt` (s).
#[inline(always)]
pub fn contact_force<L: Law>(
    law: L,
    pc: &PairConstants,
    k: &ContactKinematics,
    dt: f64,
    shear: &mut DVec3,
    roll: &mut DVec3,
) -> ContactForce {
    let n = k.n;
    let t = law.terms(pc, k.r_eff, k.m_eff, k.delta);
    let vn = k.v_rel_end.dot(n); // > 0 when approaching
    let fn_total = (t.fn_elastic + t.gamma_n * vn).max(0.0);

    // Tangential spring: rotate the history onto the current tangent plane,
    // keeping its length, then add the tangential displacement of this step.
    let vt_mid = k.v_rel - k.v_rel.dot(n) * n;
    let vt = k.v_rel_end - vn * n;
    let old_len2 = shear.length_squared();
    let mut s = *shear - shear.dot(n) * n;
    let new_len2 = s.length_squared();
    if new_len2 > 0.0 {
        s *= (old_len2 / new_len2).sqrt();
    }
    s += vt_mid * dt;
    let mut ft = -t.kt * s - t.gamma_t * vt;
    let limit = pc.friction * fn_total;
    let ft_len2 = ft.length_squared();
    if ft_len2 > limit * limit {
        // Gross sliding: cap at μ f_n and keep the spring consistent with the cap.
        ft *= limit / ft_len2.sqrt();
        s = -(ft + t.gamma_t * vt) / t.kt;
    }
    *shear = s;

    let mut rolling_torque = DVec3::ZERO;
    if pc.rolling_friction > 0.0 {
        let kr = 2.25 * t.kn * (pc.rolling_friction * k.r_eff).powi(2);
        let wt = k.w_rel - k.w_rel.dot(n) * n;
        let mut m = *roll - roll.dot(n) * n;
        m -= kr * wt * dt;
        let m_lim = pc.rolling_friction * k.r_eff * fn_total;
        let len = m.length();
        if len > m_lim {
            m *= m_lim / len;
        }
        *roll = m;
        rolling_torque = m;
    }
    ContactForce {
        force: -fn_total * n + ft,
        tangential: ft,
        rolling_torque,
    }
}
