//! Time-step limits of explicit DEM.
//!
//! * Rayleigh time (Li et al. 2005): t_R = π r √(ρ/G) / (0.1631 ν + 0.8766), the
//!   time a Rayleigh wave takes to cross a sphere; for Hertz contacts the step
//!   is a fraction of the smallest sphere's t_R.
//! * Hertz contact time of an impact at speed v (Johnson 1985):
//!   δ_max = (15 m* v² / (16 E* √R*))^{2/5}, t_c = 2.9432 δ_max / v.
//! * Linear spring: contact duration π √(m*/k_n).
//!
//! The automatic step is `SAFETY_RAYLEIGH` t_R (0.2, the customary choice in
//! EDEM and LIGGGHTS practice that keeps several tens of steps per contact)
//! and never more than 1/20 of the contact duration at the reference speed
//! (1/100 for the linear law). A
//! user step above t_R or above 1/10 of the contact duration is rejected as
//! unstable: beyond those limits contacts are resolved by too few steps and
//! energy is no longer conserved.

use crate::material::Solid;
use std::f64::consts::PI;

/// Fraction of the Rayleigh time used by the automatic step.
pub const SAFETY_RAYLEIGH: f64 = 0.2;
/// Steps per contact duration of the automatic step (Hertz): with the predicted
/// end-of-step velocity in the damping, 20 steps keep the restitution within
/// about 1 % down to e = 0.2.
pub const STEPS_PER_CONTACT: f64 = 20.0;
/// Steps per contact duration of the automatic step (linear spring–dashpot). The
/// linear law's viscous force jumps to c v at first touch; that discontinuity makes
/// the rebound speed first-order in Δt with a sign set by where in a step the touch
/// falls, and 100 steps per contact keep it within 1 % for e ≥ 0.2.
pub const STEPS_PER_CONTACT_LINEAR: f64 = 100.0;
/// Fewest steps per contact duration accepted from a user.
pub const MIN_STEPS_PER_CONTACT: f64 = 10.0;

/// Rayleigh time of a sphere of radius `r` (m) of `solid` (s).
pub fn rayleigh_time(r: f64, solid: &Solid) -> f64 {
    PI * r * (solid.density_kg_m3 / solid.shear_modulus_pa()).sqrt()
        / (0.1631 * solid.poisson_ratio + 0.8766)
}

/// Maximum overlap of a Hertz impact (m) for effective modulus `e_star` (Pa),
/// radius `r_eff` (m), mass `m_eff` (kg) and approach speed `v` (m/s).
pub fn hertz_max_overlap(e_star: f64, r_eff: f64, m_eff: f64, v: f64) -> f64 {
    (15.0 * m_eff * v * v / (16.0 * e_star * r_eff.sqrt())).powf(0.4)
}

/// Duration of an undamped Hertz impact (s).
pub fn hertz_contact_time(e_star: f64, r_eff: f64, m_eff: f64, v: f64) -> f64 {
    2.9432 * hertz_max_overlap(e_star, r_eff, m_eff, v) / v
}

/// Duration of an undamped linear-spring contact (s).
pub fn linear_contact_time(kn: f64, m_eff: f64) -> f64 {
    PI * (m_eff / kn).sqrt()
}
