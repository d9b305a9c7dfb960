//! The SIMSOLS experiment end to end (`porelab run`): deposition → loose
//! sample → permeameter and streamlines; vibration → dense sample →
//! permeameter and streamlines; optionally a resolution study; one report that
//! sets the Table 1 quantities beside the paper's and beside the formulas
//! engineers use.
//!
//! [`RunConfig`] is a `pack` experiment with three more sections,
//! `[permeameter]`, `[streamlines]` and `[study]`. The stages are listed in
//! [`STAGES`]; each writes its own folder, and [`RunRecord`] (run.json) keeps
//! the configuration and the stages done, so that a run can resume after the
//! last finished stage and refuses to when the configuration changed.
//! [`Report::build`] turns the stages' summaries into the report.

use super::pack::PackConfig;
use crate::error::{Error, Result};
use crate::material::{Fluid, STANDARD_GRAVITY_M_S2};
use crate::models::{self, Prediction};
use crate::trace::TraceParams;
use serde::{Deserialize, Serialize};
use serde_json::Value;

/// `[permeameter]`: the flow stages.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PermeameterConfig {
    /// Cells per smallest sphere diameter.
    pub cells_per_diameter: f64,
    /// Pressure drop across the sample (Pa): SIMSOLS Table 1.
    pub pressure_drop_pa: f64,
    /// Fluid cells in each reservoir (default: the largest diameter, at least 8).
    pub reservoir_cells: Option<usize>,
    /// Steady criterion of the Stokes solve (its default when absent).
    pub tolerance: Option<f64>,
    /// Pore fluid density (kg/m³).
    pub fluid_density_kg_m3: f64,
    /// Pore fluid viscosity (Pa s).
    pub fluid_viscosity_pa_s: f64,
}

impl Default for PermeameterConfig {
    fn default() -> Self {
        let w = Fluid::water_20c();
        PermeameterConfig {
            cells_per_diameter: super::flow::DEFAULT_CELLS_PER_DIAMETER,
            pressure_drop_pa: super::flow::DEFAULT_PRESSURE_DROP_PA,
            reservoir_cells: None,
            tolerance: None,
            fluid_density_kg_m3: w.density_kg_m3,
            fluid_viscosity_pa_s: w.viscosity_pa_s,
        }
    }
}

impl PermeameterConfig {
    /// The pore fluid.
    pub fn fluid(&self) -> Fluid {
        Fluid {
            density_kg_m3: self.fluid_density_kg_m3,
            viscosity_pa_s: self.fluid_viscosity_pa_s,
        }
    }
}

/// `[study]`: the resolution study.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct StudyConfig {
    /// Run the permeameter of both states at three resolutions.
    pub resolution_study: bool,
    /// The three resolutions (cells per smallest diameter), increasing; the
    /// permeameter's own resolution is one of them or is added.
    pub cells_per_diameter: [f64; 3],
}

impl Default for StudyConfig {
    fn default() -> Self {
        StudyConfig {
            resolution_study: false,
            cells_per_diameter: [6.0, 8.0, 10.0],
        }
    }
}

/// A `porelab run` experiment.
#[derive(Clone, Debug, Serialize)]
pub struct RunConfig {
    /// Sample preparation.
    #[serde(flatten)]
    pub pack: PackConfig,
    /// The flow stages.
    pub permeameter: PermeameterConfig,
    /// The tracer.
    pub streamlines: TraceParams,
    /// The resolution study.
    pub study: StudyConfig,
}

/// Sections of a run configuration beyond those of `pack`.
const RUN_SECTIONS: [&str; 3] = ["permeameter", "streamlines", "study"];

impl RunConfig {
    /// Splits a parsed experiment file (as a JSON value) into the `pack`
    /// experiment and the run's own sections; unknown keys are errors in both.
    pub fn from_value(v: Value) -> Result<Self> {
        let Value::Object(mut map) = v else {
            return Err(Error::Procedure(
                "the experiment is not a table of keys".into(),
            ));
        };
        let mut take = |name: &str| {
            map.remove(name)
                .unwrap_or(Value::Object(Default::default()))
        };
        let section = |name: &str, v: Value| -> Result<Value> {
            if v.is_object() {
                Ok(v)
            } else {
                Err(Error::Key {
                    key: format!("[{name}]"),
                    message: "must be a table".into(),
                })
            }
        };
        let bad = |name: &str, e: serde_json::Error| Error::Key {
            key: format!("[{name}]"),
            message: e.to_string(),
        };
        let permeameter: PermeameterConfig =
            serde_json::from_value(section(RUN_SECTIONS[0], take(RUN_SECTIONS[0]))?)
                .map_err(|e| bad(RUN_SECTIONS[0], e))?;
        let streamlines: TraceParams =
            serde_json::from_value(section(RUN_SECTIONS[1], take(RUN_SECTIONS[1]))?)
                .map_err(|e| bad(RUN_SECTIONS[1], e))?;
        let study: StudyConfig =
            serde_json::from_value(section(RUN_SECTIONS[2], take(RUN_SECTIONS[2]))?)
                .map_err(|e| bad(RUN_SECTIONS[2], e))?;
        let pack: PackConfig = serde_json::from_value(Value::Object(map)).map_err(|e| {
            Error::Procedure(format!(
                "{e} (the sample preparation keys, as in `porelab pack`)"
            ))
        })?;
        let cfg = RunConfig {
            pack,
            permeameter,
            streamlines,
            study,
        };
        cfg.validate()?;
        Ok(cfg)
    }

    /// Checks the run's own sections (the sample's are checked when resolved).
    pub fn validate(&self) -> Result<()> {
        let p = &self.permeameter;
        for (key, v) in [
            ("[permeameter] cells_per_diameter", p.cells_per_diameter),
            ("[permeameter] pressure_drop_pa", p.pressure_drop_pa),
            ("[permeameter] fluid_density_kg_m3", p.fluid_density_kg_m3),
            ("[permeameter] fluid_viscosity_pa_s", p.fluid_viscosity_pa_s),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return Err(Error::config(key, v, "must be a positive number"));
            }
        }
        if let Some(t) = p.tolerance {
            if !(t > 0.0 && t < 1.0) {
                return Err(Error::config(
                    "[permeameter] tolerance",
                    t,
                    "must lie in (0, 1)",
                ));
            }
        }
        self.streamlines.validate().map_err(|e| match e {
            Error::Invalid {
                name,
                value,
                allowed,
            } => Error::config(&name.replace("trace.", "[streamlines] "), value, &allowed),
            other => other,
        })?;
        let c = self.study.cells_per_diameter;
        if !(c[0] > 0.0 && c[0] < c[1] && c[1] < c[2] && c[2].is_finite()) {
            return Err(Error::config(
                "[study] cells_per_diameter",
                format!("{c:?}"),
                "three increasing positive resolutions",
            ));
        }
        Ok(())
    }

    /// The configuration as a JSON value, for run.json and the resume check.
    pub fn to_value(&self) -> Value {
        serde_json::to_value(self).expect("the configuration serialises")
    }

    /// The permeameter of a state: its packing file, at `cells` cells per
    /// smallest diameter, in the experiment's mould.
    pub fn flow_config(&self, packing: std::path::PathBuf, cells: f64) -> super::flow::FlowConfig {
        let p = &self.permeameter;
        let mut f = super::flow::FlowConfig::new(super::flow::FlowInput::Packing { path: packing });
        f.cells_per_diameter = cells;
        f.pressure_drop_pa = p.pressure_drop_pa;
        f.reservoir_cells = p.reservoir_cells;
        f.tolerance = p.tolerance;
        f.fluid = p.fluid();
        f.mould_diameter_m = Some(self.pack.mould.diameter_mm * 1e-3);
        f
    }

    /// The stages this experiment runs, in order.
    pub fn stages(&self) -> Vec<&'static str> {
        STAGES
            .iter()
            .copied()
            .filter(|s| self.study.resolution_study || !s.starts_with("study"))
            .collect()
    }

    /// The resolution study of a state, when it is run: the Richardson fit
    /// through the three `[study]` resolutions, the permeameter's own solve
    /// (`own_k`, m²) standing for the one it equals, `k_at(cells)` giving the
    /// others.
    pub fn resolution<E>(
        &self,
        own_k: f64,
        k_at: &mut dyn FnMut(f64) -> std::result::Result<f64, E>,
    ) -> std::result::Result<Option<Richardson>, E> {
        if !self.study.resolution_study {
            return Ok(None);
        }
        let own = self.permeameter.cells_per_diameter;
        let mut ks = [f64::NAN; 3];
        for (k, &c) in self.study.cells_per_diameter.iter().enumerate() {
            ks[k] = if (c - own).abs() <= 1e-9 * own {
                own_k
            } else {
                k_at(c)?
            };
        }
        Ok(Some(Richardson::fit(self.study.cells_per_diameter, ks)))
    }

    /// The resolutions of the study besides the permeameter's own.
    pub fn study_resolutions(&self) -> Vec<f64> {
        let own = self.permeameter.cells_per_diameter;
        self.study
            .cells_per_diameter
            .iter()
            .copied()
            .filter(|c| (c - own).abs() > 1e-9 * own)
            .collect()
    }
}

/// The stages in order; the resolution stages run only with the study.
pub const STAGES: [&str; 5] = [
    "pack",
    "flow_loose",
    "flow_dense",
    "study_loose",
    "study_dense",
];

/// run.json: what a run folder holds.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RunRecord {
    /// porelab version that wrote it.
    pub porelab_version: String,
    /// The configuration.
    pub config: Value,
    /// Stages finished, in order.
    pub stages_completed: Vec<String>,
    /// Every command line that worked on this folder.
    pub command_lines: Vec<Vec<String>>,
}

impl RunRecord {
    /// Refuses to resume with a configuration different from the recorded
    /// one, naming the keys that differ.
    /// The `[study]` section is the exception: adding or changing the
    /// resolution study keeps the sample and flow stages, and the study
    /// stages done with another `[study]` are dropped to run again.
    pub fn check_same_config(&mut self, cfg: &RunConfig) -> Result<()> {
        let now = cfg.to_value();
        let without_study = |v: &Value| {
            let mut v = v.clone();
            if let Some(o) = v.as_object_mut() {
                o.remove("study");
            }
            v
        };
        let (old, new) = (without_study(&self.config), without_study(&now));
        if old != new {
            let mut diffs = Vec::new();
            diff_keys("", &old, &new, &mut diffs);
            return Err(Error::Procedure(format!(
                "the configuration changed since the finished stages were written ({}): \
                 run without --resume to start again, or restore the configuration",
                diffs.join(", ")
            )));
        }
        if self.config.get("study") != now.get("study") {
            self.stages_completed.retain(|s| !s.starts_with("study"));
            self.config = now;
        }
        Ok(())
    }

    /// Whether `stage` is done.
    pub fn done(&self, stage: &str) -> bool {
        self.stages_completed.iter().any(|s| s == stage)
    }
}

/// The keys where `a` and `b` differ, as dotted paths (`psd.d50_mm: 1 → 2`).
pub(crate) fn diff_keys(path: &str, a: &Value, b: &Value, out: &mut Vec<String>) {
    match (a, b) {
        (Value::Object(x), Value::Object(y)) => {
            let keys: std::collections::BTreeSet<&String> = x.keys().chain(y.keys()).collect();
            for k in keys {
                let p = if path.is_empty() {
                    k.clone()
                } else {
                    format!("{path}.{k}")
                };
                match (x.get(k), y.get(k)) {
                    (Some(u), Some(v)) => diff_keys(&p, u, v, out),
                    _ => out.push(p),
                }
            }
        }
        _ if a != b => out.push(format!("{path}: {a} → {b}")),
        _ => {}
    }
}

/// Richardson extrapolation of k(h) = k∞ + C h^p through three resolutions.
#[derive(Clone, Debug, Serialize)]
pub struct Richardson {
    /// Cells per smallest diameter of the three solves.
    pub cells_per_diameter: [f64; 3],
    /// Their permeabilities (m²).
    pub permeability_m2: [f64; 3],
    /// Observed order p; None when the differences do not shrink as the
    /// grid is refined.
    pub observed_order: Option<f64>,
    /// Whether the solves are in the asymptotic range: an observed order
    /// between 1 and 3 (the scheme is second order). Only then are k∞ and
    /// the errors given.
    pub asymptotic: bool,
    /// Extrapolated permeability k∞ (m²).
    pub extrapolated_permeability_m2: Option<f64>,
    /// Discretisation error of each solve, k / k∞ − 1.
    pub relative_error: Option<[f64; 3]>,
    /// Grid convergence index of the finest solve (Roache 1994, safety factor
    /// 1.25): 1.25 |k₃ − k₂| / k₃ / (r^p − 1), r = h₂ / h₃.
    pub gci_finest: Option<f64>,
}

impl Richardson {
    /// Fits k = k∞ + C h^p to three solves at increasing resolution
    /// `cells` (h ∝ 1 / cells); the order is found by bisection on
    /// (k₁ − k₂) / (k₂ − k₃) = (h₁^p − h₂^p) / (h₂^p − h₃^p), p in [0.25, 8].
    pub fn fit(cells: [f64; 3], k: [f64; 3]) -> Self {
        let h = cells.map(|c| 1.0 / c);
        let (d12, d23) = (k[0] - k[1], k[1] - k[2]);
        let mut out = Richardson {
            cells_per_diameter: cells,
            permeability_m2: k,
            observed_order: None,
            asymptotic: false,
            extrapolated_permeability_m2: None,
            relative_error: None,
            gci_finest: None,
        };
        if d23 == 0.0 || d12 / d23 <= 0.0 {
            return out;
        }
        let target = d12 / d23;
        let g = |p: f64| (h[0].powf(p) - h[1].powf(p)) / (h[1].powf(p) - h[2].powf(p)) - target;
        let (mut lo, mut hi) = (0.25, 8.0);
        if g(lo) * g(hi) > 0.0 {
            return out;
        }
        for _ in 0..200 {
            let mid = 0.5 * (lo + hi);
            if g(lo) * g(mid) <= 0.0 {
                hi = mid;
            } else {
                lo = mid;
            }
        }
        let p = 0.5 * (lo + hi);
        out.observed_order = Some(p);
        if !(1.0..=3.0).contains(&p) {
            return out;
        }
        out.asymptotic = true;
        let c = d12 / (h[0].powf(p) - h[1].powf(p));
        let k_inf = k[2] - c * h[2].powf(p);
        let r = h[1] / h[2];
        out.extrapolated_permeability_m2 = Some(k_inf);
        out.relative_error = Some(k.map(|x| x / k_inf - 1.0));
        out.gci_finest = Some(1.25 * (d23 / k[2]).abs() / (r.powf(p) - 1.0));
        out
    }
}

/// SIMSOLS Table 1 (Roubtsova & Chekired), one state.
#[derive(Clone, Copy, Debug, Serialize)]
pub struct PaperState {
    /// Void ratio.
    pub void_ratio: f64,
    /// Sample height (m).
    pub height_m: f64,
    /// Pressure drop (Pa).
    pub pressure_drop_pa: f64,
    /// Average seepage velocity (m/s).
    pub seepage_velocity_m_s: f64,
    /// Hydraulic conductivity by their Eq. (1) (m/s).
    pub hydraulic_conductivity_m_s: f64,
    /// Number of streamlines.
    pub streamlines: f64,
    /// Mean streamline length, XY and ZY projections (m).
    pub projected_length_m: [f64; 2],
    /// Mean streamline length in 3D (m).
    pub length_m: f64,
    /// Mean tortuosity, XY and ZY projections.
    pub projected_tortuosity: [f64; 2],
    /// Mean tortuosity in 3D.
    pub tortuosity: f64,
    /// "Ratio of average tortuosity to 2D projection (%)".
    pub excess_percent: f64,
}

/// The paper's loose (e_max) and dense (e_min) columns.
pub const SIMSOLS_TABLE_1: [PaperState; 2] = [
    PaperState {
        void_ratio: 0.68,
        height_m: 16.7e-3,
        pressure_drop_pa: 40.0,
        seepage_velocity_m_s: 6.5e-4,
        hydraulic_conductivity_m_s: 1.8e-3,
        streamlines: 30_322.0,
        projected_length_m: [17.14e-3, 17.14e-3],
        length_m: 17.53e-3,
        projected_tortuosity: [1.01, 1.01],
        tortuosity: 1.04,
        excess_percent: 2.21,
    },
    PaperState {
        void_ratio: 0.55,
        height_m: 15.4e-3,
        pressure_drop_pa: 40.0,
        seepage_velocity_m_s: 5.9e-4,
        hydraulic_conductivity_m_s: 2.255e-3,
        streamlines: 30_011.0,
        projected_length_m: [15.70e-3, 15.70e-3],
        length_m: 15.91e-3,
        projected_tortuosity: [1.006, 1.006],
        tortuosity: 1.019,
        excess_percent: 1.28,
    },
];

/// What one state measured, gathered from the stages' summaries.
#[derive(Clone, Debug, Serialize)]
pub struct StateResult {
    /// "loose" or "dense".
    pub state: &'static str,
    /// Void ratio of the sample (pack convention: base to sample top).
    pub void_ratio: f64,
    /// Sample height of the pack stage (m).
    pub height_m: f64,
    /// Sample length of the permeameter (m), lowest to highest sphere point.
    pub flow_sample_length_m: f64,
    /// Porosity of the permeameter's sample.
    pub flow_porosity: f64,
    /// Pressure drop across the sample (Pa).
    pub pressure_drop_pa: f64,
    /// Mean pore (seepage) velocity q / n (m/s).
    pub seepage_velocity_m_s: f64,
    /// Darcy velocity q (m/s).
    pub darcy_velocity_m_s: f64,
    /// Permeability k (m²).
    pub permeability_m2: f64,
    /// Darcy K = k ρ g / μ (m/s).
    pub hydraulic_conductivity_m_s: f64,
    /// SIMSOLS convention K_s = ⟨v⟩ s ρ g / Δp = K / n (m/s).
    pub hydraulic_conductivity_seepage_convention_m_s: f64,
    /// Reynolds number of the permeameter.
    pub reynolds_number: f64,
    /// Volume-averaged hydraulic tortuosity Σ|u| / Σ u_axis.
    pub hydraulic_tortuosity: f64,
    /// Cells per smallest sphere diameter, and the cell edge (m).
    pub cells_per_smallest_diameter: f64,
    /// Cell edge (m).
    pub voxel_size_m: f64,
    /// Streamlines traced, and those that reached the outlet.
    pub streamlines: usize,
    /// Of them, reached the outlet.
    pub streamlines_at_outlet: usize,
    /// The planes of the two projections (SIMSOLS' XY and ZY).
    pub projection_planes: [String; 2],
    /// Mean streamline length in the two projections (m).
    pub projected_length_m: [f64; 2],
    /// Mean streamline length in 3D (m).
    pub length_m: f64,
    /// Mean tortuosity in the two projections.
    pub projected_tortuosity: [f64; 2],
    /// Mean tortuosity in 3D.
    pub tortuosity: f64,
    /// Flux-weighted mean tortuosity in 3D.
    pub tortuosity_flux_weighted: f64,
    /// 100 (τ̄ / τ̄_b − 1) for the two projections.
    pub excess_percent: [f64; 2],
    /// Sampled d10 (m).
    pub d10_m: f64,
    /// Sauter mean diameter d32 = Σd³ / Σd² of the sample (m).
    pub d32_m: f64,
    /// Uniformity coefficient d60 / d10.
    pub uniformity_coefficient: f64,
    /// Specific surface per unit solid volume, 6 / d32 (1/m).
    pub specific_surface_per_m: f64,
    /// The formulas' predictions at this state's void ratio.
    pub models: Vec<Prediction>,
    /// The resolution study, when run.
    pub resolution: Option<Richardson>,
}

fn num(v: &Value, path: &[&str]) -> Result<f64> {
    let mut x = v;
    for k in path {
        x = x
            .get(k)
            .ok_or_else(|| Error::Procedure(format!("a stage summary lacks {}", path.join("."))))?;
    }
    x.as_f64()
        .ok_or_else(|| Error::Procedure(format!("{} is not a number", path.join("."))))
}

impl StateResult {
    /// Gathers a state from the pack summary, its flow summary (with the
    /// `streamlines` trace report) and the sphere diameters of its packing.
    pub fn gather(
        state: &'static str,
        pack: &Value,
        flow: &Value,
        diameters: &[f64],
        fluid: &Fluid,
        resolution: Option<Richardson>,
    ) -> Result<Self> {
        let (e, h) = match state {
            "loose" => (
                num(pack, &["void_ratio_loose"])?,
                num(pack, &["height_loose_m"])?,
            ),
            _ => (
                num(pack, &["void_ratio_dense"])?,
                num(pack, &["height_dense_m"])?,
            ),
        };
        let t = flow.get("streamlines").ok_or_else(|| {
            Error::Procedure(format!("the {state} flow summary has no streamlines"))
        })?;
        let planes = t["projection_planes"]
            .as_array()
            .map(|a| [0, 1].map(|k| a.get(k).and_then(|x| x.as_str()).unwrap_or("?").to_string()))
            .unwrap_or_else(|| ["?".into(), "?".into()]);
        let lens = |k: usize| -> Result<f64> {
            t["mean_projected_length_m"][k]
                .as_f64()
                .ok_or_else(|| Error::Procedure("no projected lengths".into()))
        };
        let taus = |k: usize| -> Result<f64> {
            t["projected_tortuosity"][k]["mean"]
                .as_f64()
                .ok_or_else(|| Error::Procedure("no projected tortuosity".into()))
        };
        let d10 = num(pack, &["d10_m"])?;
        let cu = num(pack, &["uniformity_coefficient"])?;
        let d32 = diameters.iter().map(|d| d.powi(3)).sum::<f64>()
            / diameters.iter().map(|d| d * d).sum::<f64>();
        Ok(StateResult {
            state,
            void_ratio: e,
            height_m: h,
            flow_sample_length_m: num(flow, &["sample_length_m"])?,
            flow_porosity: num(flow, &["porosity"])?,
            pressure_drop_pa: num(flow, &["pressure_drop_pa"])?,
            seepage_velocity_m_s: num(flow, &["mean_pore_velocity_m_s"])?,
            darcy_velocity_m_s: num(flow, &["darcy_velocity_m_s"])?,
            permeability_m2: num(flow, &["permeability_m2"])?,
            hydraulic_conductivity_m_s: num(flow, &["hydraulic_conductivity_m_s"])?,
            hydraulic_conductivity_seepage_convention_m_s: num(
                flow,
                &["hydraulic_conductivity_seepage_convention_m_s"],
            )?,
            reynolds_number: num(flow, &["reynolds_number"])?,
            hydraulic_tortuosity: num(flow, &["hydraulic_tortuosity"])?,
            cells_per_smallest_diameter: num(flow, &["input", "cells_per_smallest_diameter"])?,
            voxel_size_m: num(flow, &["grid", "voxel_size_m"])?,
            streamlines: num(t, &["streamlines"])? as usize,
            streamlines_at_outlet: num(t, &["fates", "outlet"])? as usize,
            projection_planes: planes,
            projected_length_m: [lens(0)?, lens(1)?],
            length_m: num(t, &["mean_length_m"])?,
            projected_tortuosity: [taus(0)?, taus(1)?],
            tortuosity: num(t, &["tortuosity", "mean"])?,
            tortuosity_flux_weighted: num(t, &["tortuosity", "flux_weighted_mean"])?,
            excess_percent: [0, 1].map(|k| {
                t["excess_3d_over_projected_percent"][k]
                    .as_f64()
                    .unwrap_or(f64::NAN)
            }),
            d10_m: d10,
            d32_m: d32,
            uniformity_coefficient: cu,
            specific_surface_per_m: 6.0 / d32,
            models: models::all(d10, d32, cu, e, fluid),
            resolution,
        })
    }
}

/// One row of the Table 1 comparison.
#[derive(Clone, Debug, Serialize)]
pub struct Row {
    /// The quantity, as SIMSOLS names it.
    pub quantity: String,
    /// Its unit.
    pub unit: &'static str,
    /// porelab: loose, dense.
    pub porelab: [f64; 2],
    /// SIMSOLS Table 1: loose, dense (None where the paper has no value).
    pub simsols: Option<[f64; 2]>,
    /// The same quantity recomputed from the paper's own inputs, where it
    /// disagrees with the value it prints.
    pub simsols_recomputed: Option<[f64; 2]>,
    /// How the number is defined here.
    pub note: String,
}

/// The report of a run.
#[derive(Clone, Debug, Serialize)]
pub struct Report {
    /// porelab version.
    pub porelab_version: &'static str,
    /// The loose and dense states.
    pub states: [StateResult; 2],
    /// SIMSOLS Table 1 beside porelab's.
    pub table_1: Vec<Row>,
    /// Where the paper's numbers disagree with its own Eq. (1) or its own
    /// lengths, said in words.
    pub paper_inconsistencies: Vec<String>,
}

impl Report {
    /// The report of the two states.
    pub fn build(loose: StateResult, dense: StateResult) -> Self {
        let p = SIMSOLS_TABLE_1;
        let s = [&loose, &dense];
        let both = |f: &dyn Fn(&StateResult) -> f64| [f(s[0]), f(s[1])];
        let paper = |f: &dyn Fn(&PaperState) -> f64| Some([f(&p[0]), f(&p[1])]);
        let rho_g = Fluid::water_20c().density_kg_m3 * STANDARD_GRAVITY_M_S2;
        // Eq. (1) on the paper's own ⟨v⟩, s and Δp; tortuosities and their
        // excess from the paper's own lengths and heights.
        let eq1 = p.map(|q| q.seepage_velocity_m_s * q.height_m * rho_g / q.pressure_drop_pa);
        let tau3 = p.map(|q| q.length_m / q.height_m);
        let tau_xy = p.map(|q| q.projected_length_m[0] / q.height_m);
        let excess = p.map(|q| 100.0 * (q.length_m / q.projected_length_m[0] - 1.0));
        let off = |printed: f64, recomputed: f64| (recomputed / printed - 1.0).abs() > 0.01;
        let recomputed = |printed: [f64; 2], r: [f64; 2]| {
            (off(printed[0], r[0]) || off(printed[1], r[1])).then_some(r)
        };
        let planes = &loose.projection_planes;
        let table_1 = vec![
            Row {
                quantity: "Void ratio".into(),
                unit: "–",
                porelab: both(&|x| x.void_ratio),
                simsols: paper(&|q| q.void_ratio),
                simsols_recomputed: None,
                note: "e_max after deposition, e_min after vibration; base to sample top".into(),
            },
            Row {
                quantity: "Sample height".into(),
                unit: "mm",
                porelab: both(&|x| x.height_m * 1e3),
                simsols: paper(&|q| q.height_m * 1e3),
                simsols_recomputed: None,
                note: "mean free surface (loose), plate underside (dense)".into(),
            },
            Row {
                quantity: "Permeameter sample length s".into(),
                unit: "mm",
                porelab: both(&|x| x.flow_sample_length_m * 1e3),
                simsols: None,
                simsols_recomputed: None,
                note: "lowest to highest bead point, whole cells: the s of Eq. (1)".into(),
            },
            Row {
                quantity: "Pressure drop".into(),
                unit: "Pa",
                porelab: both(&|x| x.pressure_drop_pa),
                simsols: paper(&|q| q.pressure_drop_pa),
                simsols_recomputed: None,
                note: "between the sample's inlet and outlet faces".into(),
            },
            Row {
                quantity: "Average seepage velocity through the sample".into(),
                unit: "m/s",
                porelab: both(&|x| x.seepage_velocity_m_s),
                simsols: paper(&|q| q.seepage_velocity_m_s),
                simsols_recomputed: None,
                note: "⟨v⟩ = q / n, the mean pore velocity".into(),
            },
            Row {
                quantity: "Hydraulic conductivity, SIMSOLS Eq. (1)".into(),
                unit: "m/s",
                porelab: both(&|x| x.hydraulic_conductivity_seepage_convention_m_s),
                simsols: paper(&|q| q.hydraulic_conductivity_m_s),
                simsols_recomputed: recomputed(
                    [p[0].hydraulic_conductivity_m_s, p[1].hydraulic_conductivity_m_s],
                    eq1,
                ),
                note: "K_s = ⟨v⟩ s ρ g / Δp = K / n (the paper's convention)".into(),
            },
            Row {
                quantity: "Hydraulic conductivity, Darcy".into(),
                unit: "m/s",
                porelab: both(&|x| x.hydraulic_conductivity_m_s),
                simsols: None,
                simsols_recomputed: None,
                note: "K = k ρ g / μ = q s ρ g / Δp, q = Q / A the superficial velocity".into(),
            },
            Row {
                quantity: "Number of streamlines".into(),
                unit: "–",
                porelab: both(&|x| x.streamlines_at_outlet as f64),
                simsols: paper(&|q| q.streamlines),
                simsols_recomputed: None,
                note: "that reached the outlet (the rest are counted in report.json)".into(),
            },
            Row {
                quantity: format!("Average length of streamlines, {} projection (SIMSOLS XY)", planes[0]),
                unit: "mm",
                porelab: both(&|x| x.projected_length_m[0] * 1e3),
                simsols: paper(&|q| q.projected_length_m[0] * 1e3),
                simsols_recomputed: None,
                note: "projection onto a plane that contains the flow axis".into(),
            },
            Row {
                quantity: format!("Average length of streamlines, {} projection (SIMSOLS ZY)", planes[1]),
                unit: "mm",
                porelab: both(&|x| x.projected_length_m[1] * 1e3),
                simsols: paper(&|q| q.projected_length_m[1] * 1e3),
                simsols_recomputed: None,
                note: "the other plane that contains the flow axis".into(),
            },
            Row {
                quantity: "Average length of streamlines in 3D".into(),
                unit: "mm",
                porelab: both(&|x| x.length_m * 1e3),
                simsols: paper(&|q| q.length_m * 1e3),
                simsols_recomputed: None,
                note: "inlet face to outlet face".into(),
            },
            Row {
                quantity: format!("Average tortuosity, {} projection", planes[0]),
                unit: "–",
                porelab: both(&|x| x.projected_tortuosity[0]),
                simsols: paper(&|q| q.projected_tortuosity[0]),
                simsols_recomputed: recomputed([p[0].projected_tortuosity[0], p[1].projected_tortuosity[0]], tau_xy),
                note: "projected length / sample length".into(),
            },
            Row {
                quantity: format!("Average tortuosity, {} projection", planes[1]),
                unit: "–",
                porelab: both(&|x| x.projected_tortuosity[1]),
                simsols: paper(&|q| q.projected_tortuosity[1]),
                simsols_recomputed: recomputed([p[0].projected_tortuosity[1], p[1].projected_tortuosity[1]], tau_xy),
                note: "projected length / sample length".into(),
            },
            Row {
                quantity: "Average tortuosity in 3D".into(),
                unit: "–",
                porelab: both(&|x| x.tortuosity),
                simsols: paper(&|q| q.tortuosity),
                simsols_recomputed: recomputed([p[0].tortuosity, p[1].tortuosity], tau3),
                note: "length / sample length; flux-weighted and volume-averaged below".into(),
            },
            Row {
                quantity: format!("3D over projected tortuosity, {}", planes[0]),
                unit: "%",
                porelab: both(&|x| x.excess_percent[0]),
                simsols: paper(&|q| q.excess_percent),
                simsols_recomputed: recomputed([p[0].excess_percent, p[1].excess_percent], excess),
                note: "100 (τ̄ / τ̄_projected − 1)".into(),
            },
            Row {
                quantity: format!("3D over projected tortuosity, {}", planes[1]),
                unit: "%",
                porelab: both(&|x| x.excess_percent[1]),
                simsols: paper(&|q| q.excess_percent),
                simsols_recomputed: recomputed([p[0].excess_percent, p[1].excess_percent], excess),
                note: "100 (τ̄ / τ̄_projected − 1)".into(),
            },
            Row {
                quantity: "Flux-weighted tortuosity in 3D".into(),
                unit: "–",
                porelab: both(&|x| x.tortuosity_flux_weighted),
                simsols: None,
                simsols_recomputed: None,
                note: "each streamline weighted by the inlet flux it carries".into(),
            },
            Row {
                quantity: "Volume-averaged hydraulic tortuosity".into(),
                unit: "–",
                porelab: both(&|x| x.hydraulic_tortuosity),
                simsols: None,
                simsols_recomputed: None,
                note: "Σ|u| / Σ u_axis (Duda, Koza & Matyka 2011); equals the flux-weighted streamline mean in theory".into(),
            },
        ];
        let mut notes = Vec::new();
        let pct = |a: f64, b: f64| 100.0 * (a / b - 1.0);
        notes.push(format!(
            "Eq. (1), K = ⟨v⟩ s ρ g / Δp, on the paper's own ⟨v⟩, s and Δp gives {:.3e} m/s (loose) and \
             {:.3e} m/s (dense) with water at 20 °C, against the printed {:.3e} and {:.3e} m/s \
             ({:+.0} % and {:+.1} %).",
            eq1[0],
            eq1[1],
            p[0].hydraulic_conductivity_m_s,
            p[1].hydraulic_conductivity_m_s,
            pct(p[0].hydraulic_conductivity_m_s, eq1[0]),
            pct(p[1].hydraulic_conductivity_m_s, eq1[1])
        ));
        notes.push(format!(
            "The paper's mean lengths over its sample heights give tortuosities of {:.3} (3D) and {:.3} \
             (projections) loose and {:.3} and {:.3} dense, against the printed {} / {} and {} / {}; \
             its lengths give a 3D excess of {:.2} % and {:.2} % over the projections, against the \
             printed {} % and {} %.",
            tau3[0],
            tau_xy[0],
            tau3[1],
            tau_xy[1],
            p[0].tortuosity,
            p[0].projected_tortuosity[0],
            p[1].tortuosity,
            p[1].projected_tortuosity[0],
            excess[0],
            excess[1],
            p[0].excess_percent,
            p[1].excess_percent
        ));
        Report {
            porelab_version: env!("CARGO_PKG_VERSION"),
            states: [loose, dense],
            table_1,
            paper_inconsistencies: notes,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Richardson on an exact k = 2 + 3 h² at 6, 8 and 10 cells: order 2 and
    /// k∞ = 2 to 1e-9; a non-monotonic triple, and one whose order lies
    /// outside 1–3, give no extrapolation.
    #[test]
    fn richardson_recovers_order_and_limit() {
        let k = |c: f64| 2.0 + 3.0 / (c * c);
        let r = Richardson::fit([6.0, 8.0, 10.0], [k(6.0), k(8.0), k(10.0)]);
        assert!((r.observed_order.unwrap() - 2.0).abs() < 1e-9);
        assert!((r.extrapolated_permeability_m2.unwrap() - 2.0).abs() < 1e-9);
        let e = r.relative_error.unwrap();
        assert!((e[2] - 0.015).abs() < 1e-9, "{e:?}");
        let bad = Richardson::fit([6.0, 8.0, 10.0], [1.0, 1.2, 1.1]);
        assert!(bad.observed_order.is_none() && bad.extrapolated_permeability_m2.is_none());
        let slow = Richardson::fit([6.0, 8.0, 10.0], [k(6.0) + 0.5, k(8.0) + 0.1, k(10.0)]);
        assert!(!slow.asymptotic && slow.extrapolated_permeability_m2.is_none());
    }

    /// The run sections split from the sample's; unknown keys are refused in
    /// either, naming the section.
    #[test]
    fn run_config_splits_and_refuses_unknown_keys() {
        let base = serde_json::json!({
            "mould": {"diameter_mm": 10.0},
            "sample": {"height_mm": 5.0},
            "psd": {"diameters_mm": [0.8, 1.0], "percent_passing": [0.0, 100.0]},
            "permeameter": {"cells_per_diameter": 5.0},
            "streamlines": {"seeds": 100},
        });
        let cfg = RunConfig::from_value(base.clone()).unwrap();
        assert_eq!(cfg.permeameter.cells_per_diameter, 5.0);
        assert_eq!(cfg.streamlines.seeds, 100);
        assert!(!cfg.study.resolution_study);
        let mut bad = base.clone();
        bad["sample"]["height_cm"] = serde_json::json!(1.0);
        let e = RunConfig::from_value(bad).unwrap_err().to_string();
        assert!(e.contains("height_cm"), "{e}");
        let mut bad = base.clone();
        bad["permeameter"]["cells"] = serde_json::json!(1.0);
        let e = RunConfig::from_value(bad).unwrap_err().to_string();
        assert!(e.contains("[permeameter]") && e.contains("cells"), "{e}");
        let mut bad = base;
        bad["streamlines"]["seeds"] = serde_json::json!(0);
        let e = RunConfig::from_value(bad).unwrap_err().to_string();
        assert!(e.contains("[streamlines] seeds"), "{e}");
    }
}
