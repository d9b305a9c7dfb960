//! Particle size distributions from mass-based sieve curves.
//!
//! A sieve curve gives, for increasing diameters d₀ < d₁ < … < d_K, the mass
//! percentage passing P_k (P₀ = 0 at the smallest size, P_K = 100 at the
//! largest). Between sieves the curve is linear in log d, the convention of
//! the semi-logarithmic plots of geotechnical practice, so the mass density per
//! unit log-diameter is constant on each segment: dF_m = c_k d(ln d).
//!
//! Sampling draws particles by *number*. The number density of spheres is the
//! mass density divided by the mass of one sphere, dN ∝ d⁻³ dF_m, so on a
//! segment dN ∝ c_k d⁻⁴ dd, whose cumulative form and its inverse are
//! closed-form. Diameters are drawn by stratified sampling of the number CDF
//! (one draw in each of N equal-probability strata) and shuffled, so that the
//! sampled mass curve follows the requested one closely even for a few
//! thousand particles, and any prefix of the shuffled list is a random subset.

use crate::error::{Error, Result};
use crate::rng::Rng;
use serde::{Deserialize, Serialize};

/// A mass-based cumulative sieve curve.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SieveCurve {
    diameters_m: Vec<f64>,
    percent_passing: Vec<f64>,
}

impl SieveCurve {
    /// Builds and validates a curve. Diameters (m) must be positive and strictly
    /// increasing; percentages non-decreasing from exactly 0 to exactly 100, with every
    /// segment carrying mass or none (flat segments are allowed).
    pub fn new(diameters_m: Vec<f64>, percent_passing: Vec<f64>) -> Result<Self> {
        if diameters_m.len() != percent_passing.len() {
            return Err(Error::invalid(
                "psd",
                format!(
                    "{} diameters and {} percentages",
                    diameters_m.len(),
                    percent_passing.len()
                ),
                "the sieve curve needs one percentage passing per diameter",
            ));
        }
        if diameters_m.len() < 2 {
            return Err(Error::invalid(
                "psd.diameters",
                format!("{} point(s)", diameters_m.len()),
                "a sieve curve needs at least two points: the smallest size (0 % passing) and the largest (100 %)",
            ));
        }
        for (k, &d) in diameters_m.iter().enumerate() {
            if !(d.is_finite() && d > 0.0) {
                return Err(Error::invalid(
                    &format!("psd.diameters[{k}]"),
                    d,
                    "diameters must be finite and > 0",
                ));
            }
            if k > 0 && d <= diameters_m[k - 1] {
                return Err(Error::invalid(
                    &format!("psd.diameters[{k}]"),
                    d,
                    &format!(
                        "diameters must increase strictly; the previous one is {}",
                        diameters_m[k - 1]
                    ),
                ));
            }
        }
        for (k, &p) in percent_passing.iter().enumerate() {
            if !(p.is_finite() && (0.0..=100.0).contains(&p)) {
                return Err(Error::invalid(
                    &format!("psd.percent_passing[{k}]"),
                    p,
                    "percentages passing must lie in [0, 100]",
                ));
            }
            if k > 0 && p < percent_passing[k - 1] {
                return Err(Error::invalid(
                    &format!("psd.percent_passing[{k}]"),
                    p,
                    &format!(
                        "a cumulative curve cannot decrease; the previous value is {}",
                        percent_passing[k - 1]
                    ),
                ));
            }
        }
        if percent_passing[0] != 0.0 {
            return Err(Error::invalid(
                "psd.percent_passing[0]",
                percent_passing[0],
                "the first point must be the smallest particle size, with 0 % passing",
            ));
        }
        let last = percent_passing.len() - 1;
        if percent_passing[last] != 100.0 {
            return Err(Error::invalid(
                &format!("psd.percent_passing[{last}]"),
                percent_passing[last],
                "the last point must be the largest particle size, with 100 % passing",
            ));
        }
        Ok(SieveCurve {
            diameters_m,
            percent_passing,
        })
    }

    /// A single size (monodisperse spheres of diameter d, m).
    pub fn monodisperse(d: f64) -> Result<Self> {
        Self::new(vec![d * (1.0 - 1e-9), d], vec![0.0, 100.0])
    }

    /// Sieve diameters (m).
    pub fn diameters_m(&self) -> &[f64] {
        &self.diameters_m
    }

    /// Mass percentages passing at the sieve diameters.
    pub fn percent_passing(&self) -> &[f64] {
        &self.percent_passing
    }

    /// Smallest diameter (m).
    pub fn d_min(&self) -> f64 {
        self.diameters_m[0]
    }

    /// Largest diameter (m).
    pub fn d_max(&self) -> f64 {
        *self.diameters_m.last().unwrap()
    }

    /// Mass percent passing at diameter `d` (m), log-linear between sieves.
    pub fn passing_at(&self, d: f64) -> f64 {
        interpolate_log(&self.diameters_m, &self.percent_passing, d)
    }

    /// Diameter below which `percent` of the mass passes (d10, d50, d60: percent = 10, 50, 60).
    pub fn diameter_at(&self, percent: f64) -> f64 {
        diameter_at_percent(&self.diameters_m, &self.percent_passing, percent)
    }

    /// Number-weighted probability of each segment and its normalising constant.
    fn segment_number_weights(&self) -> Vec<f64> {
        // Segment k carries mass fraction m_k = (P_{k+1} − P_k)/100 spread uniformly in
        // ln d, c_k = m_k / ln(d_{k+1}/d_k). Its number weight is
        // c_k ∫ d⁻⁴ dd = c_k (d_k⁻³ − d_{k+1}⁻³) / 3.
        self.diameters_m
            .windows(2)
            .zip(self.percent_passing.windows(2))
            .map(|(d, p)| {
                let m = (p[1] - p[0]) / 100.0;
                if m == 0.0 {
                    0.0
                } else {
                    let c = m / (d[1] / d[0]).ln();
                    c * (d[0].powi(-3) - d[1].powi(-3)) / 3.0
                }
            })
            .collect()
    }

    /// Inverse of the number CDF: the diameter (m) with number fraction `u` ∈ [0, 1) below it.
    pub fn diameter_at_number_fraction(&self, u: f64) -> f64 {
        let w = self.segment_number_weights();
        let total: f64 = w.iter().sum();
        let mut target = u.clamp(0.0, 1.0) * total;
        for (k, &wk) in w.iter().enumerate() {
            if wk > 0.0 && (target <= wk || k == w.len() - 1) {
                // Within the segment: (d_k⁻³ − d⁻³)/(d_k⁻³ − d_{k+1}⁻³) = target / w_k.
                let (a, b) = (self.diameters_m[k], self.diameters_m[k + 1]);
                let f = (target / wk).clamp(0.0, 1.0);
                let inv3 = a.powi(-3) - f * (a.powi(-3) - b.powi(-3));
                return inv3.powf(-1.0 / 3.0);
            }
            target -= wk;
        }
        self.d_max()
    }

    /// Draws `n` diameters (m) by stratified sampling of the number distribution,
    /// shuffled with the given generator.
    pub fn sample(&self, n: usize, rng: &mut Rng) -> Vec<f64> {
        let mut d: Vec<f64> = (0..n)
            .map(|i| self.diameter_at_number_fraction((i as f64 + rng.uniform()) / n as f64))
            .collect();
        rng.shuffle(&mut d);
        d
    }

    /// Mean sphere volume (m³) of the number distribution, for estimating particle counts.
    pub fn mean_particle_volume(&self) -> f64 {
        // Integrate by the midpoint rule on 4000 number strata: converges to < 1e-6.
        let n = 4000;
        (0..n)
            .map(|i| {
                let d = self.diameter_at_number_fraction((i as f64 + 0.5) / n as f64);
                std::f64::consts::PI / 6.0 * d.powi(3)
            })
            .sum::<f64>()
            / n as f64
    }
}

/// Log-linear interpolation of a cumulative curve, clamped to [0, 100].
fn interpolate_log(d: &[f64], p: &[f64], x: f64) -> f64 {
    if x <= d[0] {
        return 0.0;
    }
    if x >= d[d.len() - 1] {
        return 100.0;
    }
    let k = d.partition_point(|&v| v <= x) - 1;
    let t = (x / d[k]).ln() / (d[k + 1] / d[k]).ln();
    p[k] + t * (p[k + 1] - p[k])
}

/// Inverse of [`interpolate_log`]: the diameter at which the curve reaches `percent`.
fn diameter_at_percent(d: &[f64], p: &[f64], percent: f64) -> f64 {
    if percent <= p[0] {
        return d[0];
    }
    for k in 0..d.len() - 1 {
        if percent <= p[k + 1] && p[k + 1] > p[k] {
            let t = (percent - p[k]) / (p[k + 1] - p[k]);
            return d[k] * (d[k + 1] / d[k]).powf(t);
        }
    }
    d[d.len() - 1]
}

/// Size statistics of a set of spheres (mass-weighted), as a sieve analysis reports them.
#[derive(Clone, Copy, Debug, Serialize)]
pub struct SizeStatistics {
    /// Diameter with 10 % of the mass finer (m).
    pub d10_m: f64,
    /// Median diameter by mass (m).
    pub d50_m: f64,
    /// Diameter with 60 % of the mass finer (m).
    pub d60_m: f64,
    /// Uniformity coefficient C_u = d60 / d10 (–).
    pub uniformity_coefficient: f64,
    /// Smallest diameter (m).
    pub d_min_m: f64,
    /// Largest diameter (m).
    pub d_max_m: f64,
}

impl SizeStatistics {
    /// Statistics of a sieve curve.
    pub fn of_curve(c: &SieveCurve) -> Self {
        let (d10, d50, d60) = (
            c.diameter_at(10.0),
            c.diameter_at(50.0),
            c.diameter_at(60.0),
        );
        SizeStatistics {
            d10_m: d10,
            d50_m: d50,
            d60_m: d60,
            uniformity_coefficient: d60 / d10,
            d_min_m: c.d_min(),
            d_max_m: c.d_max(),
        }
    }

    /// Statistics of the spheres actually sampled (diameters in m).
    pub fn of_diameters(diameters: &[f64]) -> Self {
        let (ds, pass) = mass_passing_curve(diameters);
        let at = |q: f64| diameter_at_percent(&ds, &pass, q);
        SizeStatistics {
            d10_m: at(10.0),
            d50_m: at(50.0),
            d60_m: at(60.0),
            uniformity_coefficient: at(60.0) / at(10.0),
            d_min_m: ds[0],
            d_max_m: *ds.last().unwrap(),
        }
    }
}

/// The mass percent passing curve of a set of spheres: sorted diameters and, for each,
/// the percentage of the total mass in spheres of that diameter or smaller.
pub fn mass_passing_curve(diameters: &[f64]) -> (Vec<f64>, Vec<f64>) {
    let mut d = diameters.to_vec();
    d.sort_by(f64::total_cmp);
    let total: f64 = d.iter().map(|x| x.powi(3)).sum();
    let mut acc = 0.0;
    let p = d
        .iter()
        .map(|x| {
            acc += x.powi(3);
            100.0 * acc / total
        })
        .collect();
    (d, p)
}

/// Mass percent of `diameters` at or below `size`.
pub fn sampled_passing_at(diameters: &[f64], size: f64) -> f64 {
    let total: f64 = diameters.iter().map(|x| x.powi(3)).sum();
    let below: f64 = diameters
        .iter()
        .filter(|&&x| x <= size)
        .map(|x| x.powi(3))
        .sum();
    100.0 * below / total
}

#[cfg(test)]
mod tests {
    use super::*;

    fn beads() -> SieveCurve {
        SieveCurve::new(
            vec![0.623e-3, 0.8e-3, 1.0e-3, 1.25e-3, 1.6e-3, 2.0e-3],
            vec![0.0, 15.0, 40.0, 70.0, 90.0, 100.0],
        )
        .unwrap()
    }

    /// The sampled mass curve must follow the requested one. Stratified draws (one
    /// per 1/N of the number distribution) leave an error of order one sphere's mass
    /// share at each sieve, here below 0.01 percentage points, so a 0.1-point band
    /// catches any error of the number/mass conversion (which would shift d50 by tens
    /// of percent) and any bias of the inverse CDF.
    #[test]
    fn sampled_curve_matches_requested_curve() {
        let c = beads();
        let d = c.sample(20_000, &mut Rng::new(11, 0));
        for (&size, &p) in c.diameters_m().iter().zip(c.percent_passing()) {
            let got = sampled_passing_at(&d, size);
            eprintln!("sieve {size:e} m: requested {p} %, sampled {got:.3} %");
            assert!(
                (got - p).abs() < 0.1,
                "at {size}: requested {p} %, sampled {got} %"
            );
        }
        // And between sieves, where the log-linear interpolation applies.
        for size in [0.7e-3, 0.9e-3, 1.1e-3, 1.4e-3, 1.8e-3] {
            let (got, want) = (sampled_passing_at(&d, size), c.passing_at(size));
            assert!((got - want).abs() < 0.1, "at {size}: {want} vs {got}");
        }
        let s = SizeStatistics::of_diameters(&d);
        let r = SizeStatistics::of_curve(&c);
        assert!((s.d50_m / r.d50_m - 1.0).abs() < 0.01);
        assert!((s.uniformity_coefficient / r.uniformity_coefficient - 1.0).abs() < 0.02);
    }

    /// Number fractions differ from mass fractions: for two equal-mass classes of
    /// diameters 1 and 2, the small class holds 8/9 of the particles (mass ∝ d³).
    #[test]
    fn number_fraction_weights_small_particles() {
        let c =
            SieveCurve::new(vec![1.0, 1.0001, 2.0, 2.0002], vec![0.0, 50.0, 50.0, 100.0]).unwrap();
        let d = c.sample(90_000, &mut Rng::new(5, 0));
        let small = d.iter().filter(|&&x| x < 1.5).count() as f64 / d.len() as f64;
        assert!((small - 8.0 / 9.0).abs() < 1e-3, "{small}");
    }

    #[test]
    fn d_x_interpolates_log_linearly() {
        let c = beads();
        // 40 % at 1.0 mm and 70 % at 1.25 mm: 50 % lies a third of the way in log d.
        let want = 1.0e-3 * (1.25f64).powf(1.0 / 3.0);
        assert!((c.diameter_at(50.0) - want).abs() < 1e-12);
        assert!((c.passing_at(c.diameter_at(60.0)) - 60.0).abs() < 1e-9);
    }

    #[test]
    fn bad_curves_are_rejected_with_the_offending_point() {
        let e = SieveCurve::new(vec![1e-3, 2e-3], vec![0.0]).unwrap_err();
        assert!(e
            .to_string()
            .contains("one percentage passing per diameter"));
        let e = SieveCurve::new(vec![1e-3, 0.9e-3], vec![0.0, 100.0]).unwrap_err();
        assert!(e.to_string().contains("psd.diameters[1]"), "{e}");
        let e = SieveCurve::new(vec![1e-3, 2e-3, 3e-3], vec![0.0, 60.0, 50.0]).unwrap_err();
        assert!(e.to_string().contains("psd.percent_passing[2]"), "{e}");
        let e = SieveCurve::new(vec![-1e-3, 2e-3], vec![0.0, 100.0]).unwrap_err();
        assert!(e.to_string().contains("> 0"), "{e}");
        let e = SieveCurve::new(vec![1e-3, 2e-3], vec![5.0, 100.0]).unwrap_err();
        assert!(e.to_string().contains("0 % passing"), "{e}");
        let e = SieveCurve::new(vec![], vec![]).unwrap_err();
        assert!(e.to_string().contains("at least two"), "{e}");
    }
}
