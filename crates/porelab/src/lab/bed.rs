//! A poured bed: spheres placed at random in a tall column of the mould,
//! released at once and settled. Used by the benchmark, which needs a settled
//! bed quickly rather than a layer-by-layer sample.

use super::placement::place_growing;
use super::settle::{settle, SettleInfo, SteadyCriterion};
use crate::dem::{Stepper, World};
use crate::error::Result;
use crate::rng::{stream, Rng};

/// Pours `n` spheres with radii uniform in [`r_lo`, `r_hi`] (m) into the mould of
/// radius `radius` (m) of `w` (time step set) and settles them.
pub fn pour_bed(
    w: &mut World,
    stepper: &mut Stepper,
    n: usize,
    r_lo: f64,
    r_hi: f64,
    radius: f64,
    seed: u64,
    steady: &SteadyCriterion,
) -> Result<SettleInfo> {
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
    Ok(settle(w, stepper, 0, fall, steady, &mut |_, _| {}))
}
