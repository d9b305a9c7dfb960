//! The `pack` experiment file (TOML). Keys carry their unit in the name; unknown
//! keys are errors; every value has a documented default (see `quick.toml`).
//! Conversion to SI happens here, once.

use anyhow::{anyhow, Context, Result};
use porelab::dem::{ContactModel, WorldParams};
use porelab::lab::{DepositionParams, SteadyCriterion, VibrationParams};
use porelab::material::Solid;
use porelab::psd::SieveCurve;
use serde::{Deserialize, Serialize};
use std::path::Path;

/// The built-in default experiment (also `examples/quick.toml`).
pub const QUICK_TOML: &str = include_str!("../../../examples/quick.toml");

/// A `porelab pack` experiment.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PackConfig {
    /// Seed of every random stream.
    #[serde(default = "default_seed")]
    pub seed: u64,
    /// The mould.
    pub mould: Mould,
    /// The sample to prepare.
    pub sample: Sample,
    /// The sieve curve.
    pub psd: Psd,
    /// Particle material.
    #[serde(default = "glass_beads")]
    pub particles: Material,
    /// Mould and plate material (sphere–wall friction and restitution).
    #[serde(default = "steel_wall")]
    pub wall: Material,
    /// Contact model.
    #[serde(default)]
    pub contact: Contact,
    /// Time stepping.
    #[serde(default)]
    pub time: Time,
    /// Deposition.
    #[serde(default)]
    pub deposition: Deposition,
    /// Vibration.
    #[serde(default)]
    pub vibration: Vibration,
    /// Output.
    #[serde(default)]
    pub output: Output,
}

fn default_seed() -> u64 {
    1
}

#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Mould {
    /// Inner diameter (mm).
    pub diameter_mm: f64,
}

#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Sample {
    /// Height of the loose sample to deposit (mm).
    pub height_mm: f64,
}

#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Psd {
    /// Sieve sizes (mm), increasing.
    pub diameters_mm: Vec<f64>,
    /// Mass percent passing each sieve, from 0 to 100.
    pub percent_passing: Vec<f64>,
}

#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Material {
    pub youngs_modulus_pa: f64,
    pub poisson_ratio: f64,
    pub density_kg_m3: f64,
    pub friction: f64,
    #[serde(default)]
    pub rolling_friction: f64,
    pub restitution: f64,
}

/// Glass beads with a softened modulus (see the README on stiffness scaling).
fn glass_beads() -> Material {
    Material {
        youngs_modulus_pa: 5e7,
        poisson_ratio: 0.22,
        density_kg_m3: 2500.0,
        friction: 0.3,
        rolling_friction: 0.0,
        restitution: 0.8,
    }
}

/// A steel mould against glass beads, softened like the beads.
fn steel_wall() -> Material {
    Material {
        youngs_modulus_pa: 5e7,
        poisson_ratio: 0.3,
        density_kg_m3: 7800.0,
        friction: 0.2,
        rolling_friction: 0.0,
        restitution: 0.8,
    }
}

impl Material {
    fn solid(&self) -> Solid {
        Solid {
            youngs_modulus_pa: self.youngs_modulus_pa,
            poisson_ratio: self.poisson_ratio,
            density_kg_m3: self.density_kg_m3,
            friction: self.friction,
            rolling_friction: self.rolling_friction,
            restitution: self.restitution,
        }
    }
}

#[derive(Clone, Debug, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Contact {
    /// "hertz_mindlin" (default) or "linear_spring_dashpot".
    #[serde(default = "hertz")]
    pub model: String,
    /// Linear model only (N/m).
    pub normal_stiffness_n_m: Option<f64>,
    /// Linear model only (N/m).
    pub tangential_stiffness_n_m: Option<f64>,
}

fn hertz() -> String {
    "hertz_mindlin".into()
}

#[derive(Clone, Debug, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Time {
    /// Time step (s); automatic when absent.
    pub time_step_s: Option<f64>,
}

#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Deposition {
    /// Settled thickness each layer aims at (mm); default 1.5 d_max.
    pub layer_thickness_mm: Option<f64>,
    /// Solid fraction of a layer's random starting arrangement.
    pub placement_solid_fraction: f64,
    /// Gap between a new layer and the bed (mm); default d_min / 4.
    pub drop_gap_mm: Option<f64>,
    /// RMS speed below which a layer is at rest (m/s); default 0.005 √(g d50).
    pub steady_speed_m_s: Option<f64>,
    /// Interval of the steadiness check (s).
    pub check_interval_s: f64,
    /// Longest settling time per layer (s).
    pub max_layer_time_s: f64,
}

impl Default for Deposition {
    fn default() -> Self {
        Deposition {
            layer_thickness_mm: None,
            placement_solid_fraction: 0.2,
            drop_gap_mm: None,
            steady_speed_m_s: None,
            check_interval_s: 2e-3,
            max_layer_time_s: 1.0,
        }
    }
}

#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Vibration {
    /// Table frequency (Hz).
    pub frequency_hz: f64,
    /// Peak-to-peak table displacement (mm).
    pub double_amplitude_mm: f64,
    /// Surcharge under the plate (kPa).
    pub surcharge_kpa: f64,
    /// Plate mass (kg); default: a dead weight giving the surcharge.
    pub plate_mass_kg: Option<f64>,
    /// Vibration time (s).
    pub duration_s: f64,
    /// Settling after the table stops (s).
    pub settle_after_s: f64,
    /// Height sampling interval (s); default 1/(20 f).
    pub record_interval_s: Option<f64>,
    /// Longest settling under the plate before vibration (s).
    pub preload_max_time_s: f64,
}

impl Default for Vibration {
    fn default() -> Self {
        Vibration {
            frequency_hz: 60.0,
            double_amplitude_mm: 0.33,
            surcharge_kpa: 14.0,
            plate_mass_kg: None,
            duration_s: 2.0,
            settle_after_s: 0.1,
            record_interval_s: None,
            preload_max_time_s: 0.5,
        }
    }
}

#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Output {
    /// Slice thickness of the void-ratio profile (mm).
    pub slice_thickness_mm: f64,
    /// Number of annuli of the radial porosity profile.
    pub radial_bins: usize,
}

impl Default for Output {
    fn default() -> Self {
        Output {
            slice_thickness_mm: 2.0,
            radial_bins: 12,
        }
    }
}

/// Everything the procedures need, in SI.
pub struct Resolved {
    pub psd: SieveCurve,
    pub world: WorldParams,
    pub time_step_s: Option<f64>,
    pub deposition: DepositionParams,
    pub vibration: VibrationParams,
    pub slice_thickness_m: f64,
    pub radial_bins: usize,
}

/// Config keys of the library's parameter names, and the factor from the key's
/// unit to SI, so that a library error can name the key the user typed.
const KEYS: &[(&str, &str, f64)] = &[
    ("mould_diameter_m", "[mould] diameter_mm", 1e-3),
    ("target_height_m", "[sample] height_mm", 1e-3),
    ("layer_thickness_m", "[deposition] layer_thickness_mm", 1e-3),
    (
        "placement_solid_fraction",
        "[deposition] placement_solid_fraction",
        1.0,
    ),
    ("drop_gap_m", "[deposition] drop_gap_mm", 1e-3),
    ("steady_speed_m_s", "[deposition] steady_speed_m_s", 1.0),
    ("check_interval_s", "[deposition] check_interval_s", 1.0),
    ("max_layer_time_s", "[deposition] max_layer_time_s", 1.0),
    ("frequency_hz", "[vibration] frequency_hz", 1.0),
    (
        "double_amplitude_m",
        "[vibration] double_amplitude_mm",
        1e-3,
    ),
    ("surcharge_pa", "[vibration] surcharge_kpa", 1e3),
    ("plate_mass_kg", "[vibration] plate_mass_kg", 1.0),
    ("duration_s", "[vibration] duration_s", 1.0),
    ("settle_after_s", "[vibration] settle_after_s", 1.0),
    ("record_interval_s", "[vibration] record_interval_s", 1.0),
    ("time_step_s", "[time] time_step_s", 1.0),
];

/// Rewrites a library error in terms of the config file and key.
pub fn explain(e: porelab::Error, file: &str) -> anyhow::Error {
    if let porelab::Error::Invalid {
        name,
        value,
        allowed,
    } = &e
    {
        if let Some((_, key, f)) = KEYS.iter().find(|(n, _, _)| n == name) {
            let shown = value
                .parse::<f64>()
                .map(|v| (v / f).to_string())
                .unwrap_or(value.clone());
            return anyhow!("{file}: {key} = {shown}: {allowed}");
        }
        let key = match name.split_once('.') {
            Some((section, k)) => format!("[{section}] {k}"),
            None => name.clone(),
        };
        return anyhow!("{file}: {key} = {value}: {allowed}");
    }
    if let porelab::Error::UnstableTimeStep { .. } = e {
        return anyhow!("{file}: [time] time_step_s: {e}");
    }
    anyhow!("{file}: {e}")
}

impl PackConfig {
    /// Parses a config text; `name` is used in messages.
    pub fn parse(text: &str, name: &str) -> Result<Self> {
        toml::from_str(text).map_err(|e| anyhow!("{name}: {e}"))
    }

    /// Reads a config file.
    pub fn load(path: &Path) -> Result<Self> {
        let text = std::fs::read_to_string(path)
            .with_context(|| format!("cannot read {}", path.display()))?;
        Self::parse(&text, &path.display().to_string())
    }

    /// Validates and converts to SI.
    pub fn resolve(&self, file: &str) -> Result<Resolved> {
        let psd_mm = SieveCurve::new(
            self.psd.diameters_mm.clone(),
            self.psd.percent_passing.clone(),
        )
        .map_err(|e| match e {
            porelab::Error::Invalid {
                name,
                value,
                allowed,
            } => {
                let key = name
                    .replace("psd.diameters", "[psd] diameters_mm")
                    .replace("psd.percent_passing", "[psd] percent_passing");
                anyhow!("{file}: {key} = {value}: {allowed}")
            }
            other => anyhow!("{file}: {other}"),
        })?;
        let psd = SieveCurve::new(
            psd_mm.diameters_m().iter().map(|d| d * 1e-3).collect(),
            psd_mm.percent_passing().to_vec(),
        )
        .map_err(|e| explain(e, file))?;
        let model = match self.contact.model.as_str() {
            "hertz_mindlin" => {
                if self.contact.normal_stiffness_n_m.is_some() || self.contact.tangential_stiffness_n_m.is_some() {
                    return Err(anyhow!(
                        "{file}: [contact] normal_stiffness_n_m / tangential_stiffness_n_m apply only to model = \"linear_spring_dashpot\""
                    ));
                }
                ContactModel::HertzMindlin
            }
            "linear_spring_dashpot" => ContactModel::LinearSpringDashpot {
                normal_stiffness_n_m: self.contact.normal_stiffness_n_m.ok_or_else(|| {
                    anyhow!("{file}: [contact] normal_stiffness_n_m is required by the linear_spring_dashpot model")
                })?,
                tangential_stiffness_n_m: self.contact.tangential_stiffness_n_m.ok_or_else(|| {
                    anyhow!("{file}: [contact] tangential_stiffness_n_m is required by the linear_spring_dashpot model")
                })?,
            },
            other => {
                return Err(anyhow!(
                    "{file}: [contact] model = \"{other}\": allowed are \"hertz_mindlin\" and \"linear_spring_dashpot\""
                ))
            }
        };
        let mut world = WorldParams::new(self.particles.solid(), self.wall.solid());
        world.model = model;
        self.particles
            .solid()
            .validate("particles")
            .map_err(|e| explain(e, file))?;
        self.wall
            .solid()
            .validate("wall")
            .map_err(|e| explain(e, file))?;

        let g = porelab::dem::STANDARD_GRAVITY;
        let d = &self.deposition;
        let deposition = DepositionParams {
            mould_diameter_m: self.mould.diameter_mm * 1e-3,
            target_height_m: self.sample.height_mm * 1e-3,
            layer_thickness_m: d
                .layer_thickness_mm
                .map(|t| t * 1e-3)
                .unwrap_or(1.5 * psd.d_max()),
            placement_solid_fraction: d.placement_solid_fraction,
            drop_gap_m: d
                .drop_gap_mm
                .map(|t| t * 1e-3)
                .unwrap_or(0.25 * psd.d_min()),
            steady: SteadyCriterion {
                speed_tolerance_m_s: d
                    .steady_speed_m_s
                    .unwrap_or(0.005 * (g * psd.diameter_at(50.0)).sqrt()),
                check_interval_s: d.check_interval_s,
                max_time_s: d.max_layer_time_s,
            },
            seed: self.seed,
        };
        deposition.validate(&psd).map_err(|e| explain(e, file))?;
        let v = &self.vibration;
        let vibration = VibrationParams {
            frequency_hz: v.frequency_hz,
            double_amplitude_m: v.double_amplitude_mm * 1e-3,
            surcharge_pa: v.surcharge_kpa * 1e3,
            plate_mass_kg: v.plate_mass_kg,
            duration_s: v.duration_s,
            settle_after_s: v.settle_after_s,
            record_interval_s: v
                .record_interval_s
                .unwrap_or(1.0 / (20.0 * v.frequency_hz.max(1e-3))),
            preload: SteadyCriterion {
                max_time_s: v.preload_max_time_s,
                ..deposition.steady
            },
        };
        vibration.validate().map_err(|e| explain(e, file))?;
        if !(self.output.slice_thickness_mm.is_finite() && self.output.slice_thickness_mm > 0.0) {
            return Err(anyhow!(
                "{file}: [output] slice_thickness_mm = {}: must be > 0",
                self.output.slice_thickness_mm
            ));
        }
        if !(1..=1000).contains(&self.output.radial_bins) {
            return Err(anyhow!(
                "{file}: [output] radial_bins = {}: must lie in 1..=1000",
                self.output.radial_bins
            ));
        }
        Ok(Resolved {
            psd,
            world,
            time_step_s: self.time.time_step_s,
            deposition,
            vibration,
            slice_thickness_m: self.output.slice_thickness_mm * 1e-3,
            radial_bins: self.output.radial_bins,
        })
    }
}
