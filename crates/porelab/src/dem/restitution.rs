//! Viscous damping that reproduces a prescribed coefficient of restitution.
//!
//! A binary collision with a normal force f = k δ^p + c √(k m*) δ^q δ̇ (Hertz:
//! p = 3/2, q = 1/4, the Tsuji et al. 1992 form; linear spring–dashpot: p = 1,
//! q = 0) becomes, in the units δ = X x, t = T τ with X, T chosen so that the
//! impact speed is 1, the one-parameter problem
//!
//! x'' = −x^p − c x^q x',   x(0) = 0, x'(0) = 1,   f clamped at ≥ 0,
//!
//! whose rebound speed −x'(τ_end) *is* the restitution e(c), independent of
//! the impact velocity and of the material. The closed forms in common use
//! (β = ln e / √(ln² e + π²) with a √(5/6) factor) are exact only for the
//! unclamped linear model; for Hertz they miss the target by several percent
//! at low e. Here e(c) is integrated with classical RK4 and inverted by
//! bisection, so a collision returns the restitution that was asked for.

/// Force-law exponents of the dimensionless collision problem.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ForceExponents {
    /// Elastic exponent p: f_el = k δ^p.
    pub elastic: f64,
    /// Damping exponent q: f_damp = c √(k m*) δ^q δ̇.
    pub damping: f64,
}

/// Hertz with Tsuji damping.
pub const HERTZ: ForceExponents = ForceExponents {
    elastic: 1.5,
    damping: 0.25,
};
/// Linear spring–dashpot.
pub const LINEAR: ForceExponents = ForceExponents {
    elastic: 1.0,
    damping: 0.0,
};

/// Restitution of the dimensionless collision with damping coefficient `c`.
pub fn restitution_for_damping(exp: ForceExponents, c: f64) -> f64 {
    // Step 2e-4 in units of the contact time (~3): RK4 error far below 1e-7.
    let h = 2e-4;
    let acc = |x: f64, v: f64| {
        if x <= 0.0 {
            0.0
        } else {
            (-x.powf(exp.elastic) - c * x.powf(exp.damping) * v).min(0.0)
        }
    };
    let (mut x, mut v) = (0.0f64, 1.0f64);
    for _ in 0..2_000_000 {
        let (k1x, k1v) = (v, acc(x, v));
        let (k2x, k2v) = (v + 0.5 * h * k1v, acc(x + 0.5 * h * k1x, v + 0.5 * h * k1v));
        let (k3x, k3v) = (v + 0.5 * h * k2v, acc(x + 0.5 * h * k2x, v + 0.5 * h * k2v));
        let (k4x, k4v) = (v + h * k3v, acc(x + h * k3x, v + h * k3v));
        let xn = x + h / 6.0 * (k1x + 2.0 * k2x + 2.0 * k3x + k4x);
        let vn = v + h / 6.0 * (k1v + 2.0 * k2v + 2.0 * k3v + k4v);
        if xn <= 0.0 && vn < 0.0 {
            // Separation: the force vanishes at x = 0, so the speed there is final.
            return -vn;
        }
        (x, v) = (xn, vn);
        if v < 0.0 && acc(x, v) == 0.0 {
            // The clamped force is zero from here on: free flight out of contact.
            return -v;
        }
    }
    0.0
}

/// Dimensionless damping coefficient c that gives restitution `e` ∈ (0, 1].
pub fn damping_for_restitution(exp: ForceExponents, e: f64) -> f64 {
    if e >= 1.0 {
        return 0.0;
    }
    let (mut lo, mut hi) = (0.0f64, 1.0f64);
    while restitution_for_damping(exp, hi) > e {
        hi *= 2.0;
    }
    for _ in 0..48 {
        let mid = 0.5 * (lo + hi);
        if restitution_for_damping(exp, mid) > e {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    0.5 * (lo + hi)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Linear spring–dashpot without the clamp has the closed form
    /// e = exp(−ζπ/√(1−ζ²)), ζ = c/2. With the clamp (no attraction) the rebound is
    /// slightly faster, so the closed form is a lower bound that the solution must
    /// respect and approach for light damping.
    #[test]
    fn linear_light_damping_matches_closed_form() {
        let c = 0.05;
        let zeta: f64 = c / 2.0;
        let closed = (-zeta * std::f64::consts::PI / (1.0 - zeta * zeta).sqrt()).exp();
        let e = restitution_for_damping(LINEAR, c);
        assert!(e >= closed - 1e-9 && e - closed < 2e-3, "{e} vs {closed}");
    }

    #[test]
    fn inversion_round_trips() {
        for e in [0.1, 0.3, 0.5, 0.7, 0.9, 0.99] {
            for exp in [HERTZ, LINEAR] {
                let c = damping_for_restitution(exp, e);
                assert!((restitution_for_damping(exp, c) - e).abs() < 1e-9);
            }
        }
        assert_eq!(damping_for_restitution(HERTZ, 1.0), 0.0);
        assert!((restitution_for_damping(HERTZ, 0.0) - 1.0).abs() < 1e-9);
    }
}
