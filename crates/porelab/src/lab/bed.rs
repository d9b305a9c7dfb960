//! A poured bed: spheres placed at random in a tall column of the mould,
//! released at once and settled. Used by the benchmark, which needs a settled
//! bed quickly rather than a layer-by-layer sample.

use super::placement::place_growing;
use super::settle::{settle, SettleInfo, SteadyCriterion};
use crate::dem::{Stepper, World};
use crate::error::Result;
use crate::rng::{stream, Rng};

/// A bed to pour.
#[derive(Clone, Copy, Debug)]
pub struct BedSpec {
    /// Number of spheres.
    pub spheres: usize,
    /// Smallest radius (m); radii are uniform in [`r_lo`, `r_hi`].
    pub r_lo: f64,
    /// Largest radius (m).
    pub r_hi: f64,
    /// Mould radius (m).
    pub mould_radius: f64,
    /// Seed of the radii and start positions.
    pub seed: u64,
}

/// Pours the bed into the mould of `w` (time step set) and settles it.
pub fn pour_bed(
    w: &mut World,
    stepper: &mut Stepper,
    bed: &BedSpec,
    steady: &SteadyCriterion,
) -> Result<SettleInfo> {
    let BedSpec {
        spheres: n,
        r_lo,
        r_hi,
        mould_radius: radius,
        seed,
    } = *bed;
    let mut rng = Rng::new(seed, stream::BED << 32);
    let radii: Vec<f64> = (0..n).map(|_| rng.range(r_lo, r_hi)).collect();
    let volume: f64 = radii
        .iter()
        .map(|r| 4.0 / 3.0 * std::f64::consts::PI * r.powi(3))
        .sum();
    let height = volume / (std::f64::consts::PI * radius * radius * 0.25);
    let (pos, h) = place_growing(&radii, radius, 0.0, height, 0.01 * r_lo, &mut rng)?;
    for (p, r) in pos.iter().zip(&radii) {
        w.add_sphere(*p, *r, 0, 0);
    }
    let fall = (2.0 * h / w.gravity.length()).sqrt();
    let info = settle(w, stepper, 0, fall, steady, &mut |_, _| {});
    crate::interrupt::check()?;
    Ok(info)
}
