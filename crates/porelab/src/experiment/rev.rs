//! The representative elementary volume (SIMSOLS §2.4, Figs. 6 and 8):
//!
//! * (a) the void ratio per slice along the height, for several slice
//!   thicknesses (SIMSOLS: 2 and 4 mm), of the loose and the dense sample;
//! * (b) the maximum void ratio against the mould diameter over the smallest
//!   particle diameter, one deposition per mould;
//! * (c) the permeability of cubes cut from the centre of a sample, against
//!   their edge, with sealed or periodic sides.
//!
//! Each study ends with the size the data suggest and the rule used
//! ([`RevRule`]): the smallest size from which every larger size stays within
//! a tolerance of the largest one.

use super::pack::PackConfig;
use crate::error::{Error, Result};
use crate::voxel::VoxelGrid;
use glam::DVec3;
use serde::{Deserialize, Serialize};
use serde_json::Value;

/// Sides of the sub-volume cubes in the permeameter.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum CubeSides {
    /// Sealed sides around the cube (walls on the grid's seams): wall
    /// friction included.
    Sealed,
    /// The cube's lateral faces joined periodically: no wall, but the pore
    /// space does not match across the faces.
    Periodic,
}

/// Which prepared state the cubes are cut from.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SampleState {
    /// After deposition.
    Loose,
    /// After vibration.
    Dense,
}

/// `[rev]`: the three studies.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RevStudy {
    /// (a) Slice thicknesses of the void-ratio profiles (mm).
    pub slice_thicknesses_mm: Vec<f64>,
    /// (b) Mould diameters over the smallest particle diameter, one deposition each.
    pub mould_ratios: Vec<f64>,
    /// (b) Tolerance of the e_max rule (relative).
    pub void_ratio_tolerance: f64,
    /// (c) Cube edges in units of d50 of the sample.
    pub cube_edges_d50: Vec<f64>,
    /// (c) Sealed or periodic cube sides.
    pub cube_sides: CubeSides,
    /// (c) The state the cubes are cut from.
    pub cube_state: SampleState,
    /// (c) Cells per smallest particle diameter of the cube permeameters.
    pub cells_per_diameter: f64,
    /// (c) Tolerance of the permeability rule (relative).
    pub permeability_tolerance: f64,
}

impl Default for RevStudy {
    fn default() -> Self {
        RevStudy {
            slice_thicknesses_mm: vec![2.0, 4.0],
            mould_ratios: vec![8.0, 12.0, 16.0, 24.0],
            void_ratio_tolerance: 0.02,
            cube_edges_d50: vec![2.0, 3.0, 4.0, 5.0, 6.0],
            cube_sides: CubeSides::Sealed,
            cube_state: SampleState::Dense,
            cells_per_diameter: 6.0,
            permeability_tolerance: 0.1,
        }
    }
}

/// A `porelab rev` experiment: a `pack` experiment and its `[rev]` section.
#[derive(Clone, Debug, Serialize)]
pub struct RevConfig {
    /// Sample preparation (the reference mould for (a) and (c)).
    #[serde(flatten)]
    pub pack: PackConfig,
    /// The studies.
    pub rev: RevStudy,
}

impl RevConfig {
    /// Splits a parsed experiment file into the `pack` experiment and `[rev]`;
    /// unknown keys are errors in both.
    pub fn from_value(v: Value) -> Result<Self> {
        let Value::Object(mut map) = v else {
            return Err(Error::Procedure(
                "the experiment is not a table of keys".into(),
            ));
        };
        let rev = map
            .remove("rev")
            .unwrap_or(Value::Object(Default::default()));
        let rev: RevStudy = serde_json::from_value(rev).map_err(|e| Error::Key {
            key: "[rev]".into(),
            message: e.to_string(),
        })?;
        let pack: PackConfig = serde_json::from_value(Value::Object(map)).map_err(|e| {
            Error::Procedure(format!(
                "{e} (the sample preparation keys, as in `porelab pack`)"
            ))
        })?;
        let cfg = RevConfig { pack, rev };
        cfg.validate()?;
        Ok(cfg)
    }

    /// Checks the `[rev]` section.
    pub fn validate(&self) -> Result<()> {
        let r = &self.rev;
        let increasing = |key: &str, v: &[f64]| -> Result<()> {
            let ok = !v.is_empty()
                && v.iter().all(|x| x.is_finite() && *x > 0.0)
                && v.windows(2).all(|w| w[0] < w[1]);
            if ok {
                Ok(())
            } else {
                Err(Error::config(
                    key,
                    format!("{v:?}"),
                    "a list of increasing positive numbers",
                ))
            }
        };
        increasing("[rev] slice_thicknesses_mm", &r.slice_thicknesses_mm)?;
        increasing("[rev] mould_ratios", &r.mould_ratios)?;
        increasing("[rev] cube_edges_d50", &r.cube_edges_d50)?;
        for (key, v) in [
            ("[rev] void_ratio_tolerance", r.void_ratio_tolerance),
            ("[rev] permeability_tolerance", r.permeability_tolerance),
            ("[rev] cells_per_diameter", r.cells_per_diameter),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return Err(Error::config(key, v, "must be a positive number"));
            }
        }
        Ok(())
    }
}

/// The rule that picks a representative size, and what it found.
#[derive(Clone, Debug, Serialize)]
pub struct RevRule {
    /// The rule in words.
    pub rule: String,
    /// The suggested size (in the study's unit), or None when even the
    /// second-largest size is off: the REV is larger than the sizes tried.
    pub size: Option<f64>,
}

/// The smallest size from which every larger size's value lies within
/// `tolerance` (relative) of the value at the largest size.
pub fn suggest(sizes: &[f64], values: &[f64], tolerance: f64, unit: &str) -> RevRule {
    let reference = values.last().copied().unwrap_or(f64::NAN);
    let mut size = None;
    for k in (0..sizes.len()).rev() {
        if (values[k] / reference - 1.0).abs() <= tolerance {
            size = Some(sizes[k]);
        } else {
            break;
        }
    }
    // The largest size trivially matches itself: it alone proves nothing.
    if sizes.len() < 2 || size == sizes.last().copied() {
        size = None;
    }
    let largest = sizes.last().copied().unwrap_or(f64::NAN);
    RevRule {
        rule: format!(
            "the smallest {unit} from which every larger one stays within ±{:.0} % of the value at the largest ({})",
            100.0 * tolerance,
            if largest.fract() == 0.0 {
                format!("{largest:.0}")
            } else {
                format!("{largest:.3}")
            }
        ),
        size,
    }
}

/// A cube of edge `edge_m` centred at `centre` (m), rasterised from the
/// spheres with cells of `h` (m; the edge rounded to whole cells).
pub fn central_cube(pos: &[DVec3], radii: &[f64], centre: DVec3, edge_m: f64, h: f64) -> VoxelGrid {
    let n = ((edge_m / h).round() as usize).max(2);
    let half = 0.5 * n as f64 * h;
    let mut g = VoxelGrid::new([n; 3], h, centre - DVec3::splat(half));
    let lo = g.origin;
    let hi = lo + DVec3::splat(n as f64 * h);
    // Only spheres that reach the cube.
    let (p, r): (Vec<DVec3>, Vec<f64>) = pos
        .iter()
        .zip(radii)
        .filter(|(c, &r)| c.clamp(lo, hi).distance_squared(**c) < r * r)
        .map(|(c, &r)| (*c, r))
        .unzip();
    g.rasterize_spheres(&p, &r, [false; 3], 4);
    g
}

/// (a) The void-ratio profile of one state at one slice thickness, and the
/// void ratio of the sample from the base up to each slice top.
#[derive(Clone, Debug, Serialize)]
pub struct SliceStudy {
    /// "loose" or "dense".
    pub state: &'static str,
    /// Slice thickness (mm).
    pub thickness_mm: f64,
    /// The slices, base up.
    pub slices: Vec<crate::measure::void_ratio::Slice>,
    /// Heights of the slice tops (mm).
    pub cumulative_heights_mm: Vec<f64>,
    /// Void ratio between the base and each slice top.
    pub cumulative_void_ratio: Vec<f64>,
    /// The height from which that void ratio stays within the tolerance of
    /// the whole sample's.
    pub height_rule: RevRule,
}

/// (a) The slice study of `sample` (a state's spheres in their mould) at
/// slices of `thickness_mm`.
pub fn slice_study(
    state: &'static str,
    sample: &crate::measure::MouldSample,
    thickness_mm: f64,
    tolerance: f64,
) -> SliceStudy {
    let slices = sample.slice_profile(thickness_mm * 1e-3);
    let heights: Vec<f64> = slices.iter().map(|sl| sl.z_hi_m).collect();
    let cumulative: Vec<f64> = heights
        .iter()
        .map(|&z| {
            crate::measure::MouldSample {
                z_top: z,
                ..*sample
            }
            .void_ratio()
        })
        .collect();
    let heights_mm: Vec<f64> = heights.iter().map(|z| z * 1e3).collect();
    let height_rule = suggest(
        &heights_mm,
        &cumulative,
        tolerance,
        "sample height (mm, from the base up)",
    );
    SliceStudy {
        state,
        thickness_mm,
        slices,
        cumulative_heights_mm: heights_mm,
        cumulative_void_ratio: cumulative,
        height_rule,
    }
}

/// (c) The rule over the cubes that were run and converged: a cube not
/// run, or whose solve did not converge, is no evidence.
pub fn cube_rule(points: &[CubePoint], tolerance: f64) -> RevRule {
    let valid: Vec<&CubePoint> = points
        .iter()
        .filter(|p| p.converged && p.permeability_m2.is_some())
        .collect();
    suggest(
        &valid.iter().map(|p| p.edge_d50).collect::<Vec<_>>(),
        &valid
            .iter()
            .map(|p| p.permeability_m2.unwrap_or(f64::NAN))
            .collect::<Vec<_>>(),
        tolerance,
        "cube edge (d50)",
    )
}

/// (b) The rule over the moulds whose deposition came to rest.
pub fn emax_rule(points: &[EmaxPoint], tolerance: f64) -> RevRule {
    let valid: Vec<&EmaxPoint> = points.iter().filter(|p| p.layers_not_steady == 0).collect();
    suggest(
        &valid.iter().map(|p| p.mould_ratio).collect::<Vec<_>>(),
        &valid.iter().map(|p| p.void_ratio).collect::<Vec<_>>(),
        tolerance,
        "mould diameter / d_min",
    )
}

/// (b) One mould of the e_max study.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct EmaxPoint {
    /// Mould diameter over the smallest particle diameter.
    pub mould_ratio: f64,
    /// Mould diameter (mm).
    pub mould_diameter_mm: f64,
    /// Spheres deposited.
    pub spheres: usize,
    /// e_max of the whole sample.
    pub void_ratio: f64,
    /// e_max without one d_max at the top and the base.
    pub void_ratio_interior: Option<f64>,
    /// Layers that reached their time limit before they settled (0: the
    /// sample is at rest and its e_max a measurement).
    pub layers_not_steady: usize,
    /// Wall time of the deposition (s).
    pub wall_s: f64,
}

/// The deposition of `pack` into a mould of `ratio` × d_min (no vibration)
/// and that mould's diameter (m).
fn emax_packing(pack: &PackConfig, ratio: f64) -> Result<(super::pack::Packing, f64)> {
    let mut pc = pack.clone();
    let d = ratio * pc.resolve()?.psd.d_min();
    pc.mould.diameter_mm = d * 1e3;
    pc.vibration.duration_s = 0.0;
    pc.vibration.settle_after_s = 0.0;
    Ok((super::pack::Packing::new(pc.resolve()?)?, d))
}

/// Spheres and wall time of the whole e_max study (deposition only), before
/// it runs: the sum over the moulds; refuses a mould whose spheres would not
/// fit in memory.
pub fn emax_estimate(pack: &PackConfig, ratios: &[f64]) -> Result<(f64, f64)> {
    let mut total = (0.0, 0.0);
    for &ratio in ratios {
        let (packing, _) = emax_packing(pack, ratio)?;
        let e = packing.checked_estimate(&format!("[rev] mould_ratios = {ratio}"))?;
        total.0 += e.spheres;
        total.1 += e.wall_s;
    }
    Ok(total)
}

/// Deposits the sample of `pack` into a mould of `ratio` × d_min and
/// measures its e_max; `hooks` see the deposition as it goes.
pub fn emax_point(
    pack: &PackConfig,
    ratio: f64,
    hooks: crate::lab::DepositionHooks,
) -> Result<EmaxPoint> {
    let (mut packing, d) = emax_packing(pack, ratio)?;
    let dep = packing.deposit_from(crate::lab::DepositionState::start(), hooks)?;
    let s = dep.loose.sample(0.5 * d);
    Ok(EmaxPoint {
        mould_ratio: ratio,
        mould_diameter_mm: d * 1e3,
        spheres: dep.loose.world.particles.len(),
        void_ratio: s.void_ratio(),
        void_ratio_interior: super::pack::interior_void_ratio(&s, packing.plan.psd.d_max()),
        layers_not_steady: dep.report.layers_not_steady(),
        wall_s: dep.wall_s,
    })
}

/// (c) One cube of the permeability study.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct CubePoint {
    /// Edge in d50.
    pub edge_d50: f64,
    /// Edge (mm).
    pub edge_mm: f64,
    /// Cells of the cube.
    pub cells: usize,
    /// Porosity of the cube's cells (NaN when the cube was not cut).
    #[serde(deserialize_with = "crate::io::nan_if_null")]
    pub porosity: f64,
    /// Permeability (m²); None when the cube was not run.
    pub permeability_m2: Option<f64>,
    /// Whether the solve converged.
    pub converged: bool,
    /// Why a cube was skipped or what is special about it.
    pub note: String,
}

/// The sample a cube study cuts from: its spheres, mould and height.
pub struct CubeSource<'a> {
    /// Sphere centres (m).
    pub pos: &'a [DVec3],
    /// Sphere radii (m).
    pub radii: &'a [f64],
    /// Mould diameter (m).
    pub mould_diameter_m: f64,
    /// Sample height (m), base at z = 0.
    pub height_m: f64,
    /// d50 of the sample (m).
    pub d50_m: f64,
}

/// Fluid cells of each reservoir of a cube's permeameter.
const CUBE_RESERVOIR_CELLS: usize = 8;

/// Refuses, before any work, a cube study whose largest cube that fits in the
/// sample (mould's inscribed square, sample height) would not fit in memory;
/// the sizes come from the sieve curve of `plan` (d50 by mass, the smallest
/// diameter for the cells).
pub fn cubes_fit(plan: &super::pack::PackPlan, study: &RevStudy) -> Result<()> {
    let h = plan.psd.d_min() / study.cells_per_diameter;
    let d50 = plan.psd.diameter_at(50.0);
    let d = &plan.deposition;
    let room = (d.mould_diameter_m / std::f64::consts::SQRT_2).min(d.target_height_m);
    let Some(l) = study
        .cube_edges_d50
        .iter()
        .map(|e| e * d50)
        .filter(|&l| l <= room)
        .reduce(f64::max)
    else {
        return Ok(());
    };
    // As central_cube lays it out.
    let n = (l / h).round().max(2.0);
    let cells = n * n * (n + 2.0 * CUBE_RESERVOIR_CELLS as f64);
    crate::machine::fits_in_memory(
        cells
            * crate::flow::permeameter::stokes_bytes_per_cell(
                crate::flow::stokes::StokesParams::default().storage(),
            ),
        &format!("the largest cube ({:.2} mm, {cells:.3e} cells)", l * 1e3),
        "lower [rev] cells_per_diameter or the largest of cube_edges_d50",
    )?;
    Ok(())
}

/// The permeameter (Δp = 40 Pa, water at 20 °C, steady Stokes) on the cube of
/// edge `edge_d50` d50 cut from the centre of `src`; a cube that does not fit
/// in the sample is reported and not run, one without a connected pore path
/// has k = 0; `on_iteration` sees the solve's iterations.
pub fn cube_point(
    src: &CubeSource,
    study: &RevStudy,
    edge_d50: f64,
    on_iteration: &mut dyn FnMut(&crate::flow::solution::HistoryRow),
) -> Result<CubePoint> {
    let d_min = 2.0 * src.radii.iter().cloned().fold(f64::INFINITY, f64::min);
    let h = d_min / study.cells_per_diameter;
    let l = edge_d50 * src.d50_m;
    let mut p = CubePoint {
        edge_d50,
        edge_mm: l * 1e3,
        cells: 0,
        porosity: f64::NAN,
        permeability_m2: None,
        converged: false,
        note: String::new(),
    };
    let square = src.mould_diameter_m / std::f64::consts::SQRT_2;
    if l > square || l > src.height_m {
        p.note = format!(
            "larger than the sample (the mould's inscribed square {:.2} mm, height {:.2} mm)",
            square * 1e3,
            src.height_m * 1e3
        );
        return Ok(p);
    }
    let centre = DVec3::new(0.0, 0.0, 0.5 * src.height_m);
    let grid = central_cube(src.pos, src.radii, centre, l, h);
    p.cells = grid.len();
    p.porosity = grid.porosity();
    use crate::flow::permeameter::Sides;
    let sides = match study.cube_sides {
        CubeSides::Periodic => Sides::Periodic,
        CubeSides::Sealed => Sides::Sealed,
    };
    let setup = crate::flow::permeameter::FlowSetup::image_permeameter(
        &grid,
        2,
        CUBE_RESERVOIR_CELLS,
        sides,
    )?;
    if setup.check_connected().is_err() {
        p.permeability_m2 = Some(0.0);
        p.converged = true;
        p.note = "no connected pore path at this resolution: k = 0".into();
        return Ok(p);
    }
    let (_, info, m) = setup.solve_stokes(
        &crate::material::Fluid::water_20c(),
        super::flow::DEFAULT_PRESSURE_DROP_PA,
        &crate::flow::stokes::StokesParams::default(),
        on_iteration,
    )?;
    p.permeability_m2 = Some(m.permeability_m2);
    p.converged = info.converged;
    if !info.converged {
        p.note = "the solver did not converge".into();
    }
    Ok(p)
}

/// `rev_record.json`: what a `porelab rev` folder has finished, for
/// `--resume`. Every point is kept while the inputs it was computed from are
/// the same: the sample preparation for all of them (another one is
/// refused), the ratio for a mould, and the edge with the cube settings
/// (state, sides, cells per diameter) for a cube. So a study can be
/// continued after a stop, and extended by more moulds or cubes.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RevRecord {
    /// porelab version that wrote it.
    pub porelab_version: String,
    /// The sample preparation (every part of the study depends on it).
    pub pack: Value,
    /// The reference sample in `pack/` is finished.
    pub reference_done: bool,
    /// (b) The moulds finished.
    pub e_max_points: Vec<EmaxPoint>,
    /// (c) The cube settings the finished cubes were made with.
    pub cube_settings: Value,
    /// (c) The cubes finished.
    pub cube_points: Vec<CubePoint>,
    /// Every command line that worked on this folder.
    pub command_lines: Vec<Vec<String>>,
}

/// What a cube's point depends on besides the sample and its edge.
fn cube_settings(r: &RevStudy) -> Value {
    serde_json::json!({
        "cube_sides": r.cube_sides,
        "cube_state": r.cube_state,
        "cells_per_diameter": r.cells_per_diameter,
    })
}

impl RevRecord {
    /// The record of a study of `cfg` that has finished nothing yet.
    pub fn new(cfg: &RevConfig) -> Self {
        RevRecord {
            porelab_version: env!("CARGO_PKG_VERSION").into(),
            pack: serde_json::to_value(&cfg.pack).unwrap_or(Value::Null),
            reference_done: false,
            e_max_points: Vec::new(),
            cube_settings: cube_settings(&cfg.rev),
            cube_points: Vec::new(),
            command_lines: Vec::new(),
        }
    }

    /// Takes up `cfg` for a resumed study. Refuses another sample
    /// preparation, naming the keys that differ; forgets the cubes made
    /// with other cube settings and says so (Some(message)).
    pub fn resume_with(&mut self, cfg: &RevConfig) -> Result<Option<String>> {
        let pack = serde_json::to_value(&cfg.pack).unwrap_or(Value::Null);
        if pack != self.pack {
            let mut diffs = Vec::new();
            super::run::diff_keys("", &self.pack, &pack, &mut diffs);
            return Err(Error::Procedure(format!(
                "the sample preparation changed since the finished parts were made ({}): \
                 run without --resume to start again, or restore it",
                diffs.join(", ")
            )));
        }
        let settings = cube_settings(&cfg.rev);
        let mut note = None;
        if settings != self.cube_settings {
            if !self.cube_points.is_empty() {
                let mut diffs = Vec::new();
                super::run::diff_keys("rev", &self.cube_settings, &settings, &mut diffs);
                note = Some(format!(
                    "the {} finished cubes are made again: {}",
                    self.cube_points.len(),
                    diffs.join(", ")
                ));
            }
            self.cube_points.clear();
            self.cube_settings = settings;
        }
        Ok(note)
    }

    /// The finished mould of `ratio`.
    pub fn e_max_point(&self, ratio: f64) -> Option<&EmaxPoint> {
        self.e_max_points.iter().find(|p| p.mould_ratio == ratio)
    }

    /// The finished cube of `edge_d50`.
    pub fn cube_point(&self, edge_d50: f64) -> Option<&CubePoint> {
        self.cube_points.iter().find(|p| p.edge_d50 == edge_d50)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The rule: 1.3, 1.12, 1.04, 1.02, 1.0 at sizes 2…6 with ±5 % picks 4;
    /// a series still drifting at its second-largest size picks none.
    #[test]
    fn the_rule_picks_the_first_stable_size() {
        let sizes = [2.0, 3.0, 4.0, 5.0, 6.0];
        let r = suggest(&sizes, &[1.3, 1.12, 1.04, 1.02, 1.0], 0.05, "edge");
        assert_eq!(r.size, Some(4.0));
        let r = suggest(&sizes, &[1.3, 1.2, 1.15, 1.1, 1.0], 0.05, "edge");
        assert_eq!(r.size, None);
    }

    /// A cube cut through one sphere of radius 3 cells, centred on it: its
    /// solid volume is the sphere's, 4/3 π r³, within 1 %.
    #[test]
    fn central_cube_holds_the_sphere() {
        let h = 1e-4;
        let g = central_cube(
            &[DVec3::ZERO, DVec3::splat(1.0)],
            &[3e-4, 1e-4],
            DVec3::ZERO,
            1e-3,
            h,
        );
        assert_eq!(g.dims, [10, 10, 10]);
        let solid: f64 = g.solid.iter().map(|&s| s as f64).sum::<f64>() * h * h * h;
        let exact = 4.0 / 3.0 * std::f64::consts::PI * 27e-12;
        assert!((solid / exact - 1.0).abs() < 0.01, "{}", solid / exact);
    }

    /// A record keeps its points through JSON (a cube not cut, porosity NaN,
    /// included), refuses another sample preparation naming the key, and
    /// forgets only the cubes when a cube setting changes.
    #[test]
    fn a_record_keeps_what_its_inputs_still_give() {
        let cfg = RevConfig::from_value(serde_json::json!({
            "mould": {"diameter_mm": 12.0},
            "sample": {"height_mm": 8.0},
            "psd": {"diameters_mm": [0.8, 1.6], "percent_passing": [0.0, 100.0]},
        }))
        .unwrap();
        let mut r = RevRecord::new(&cfg);
        r.e_max_points.push(EmaxPoint {
            mould_ratio: 8.0,
            mould_diameter_mm: 4.0,
            spheres: 100,
            void_ratio: 0.7,
            void_ratio_interior: None,
            layers_not_steady: 0,
            wall_s: 1.0,
        });
        r.cube_points.push(CubePoint {
            edge_d50: 9.0,
            edge_mm: 9.0,
            cells: 0,
            porosity: f64::NAN,
            permeability_m2: None,
            converged: false,
            note: "larger than the sample".into(),
        });
        let text = serde_json::to_string(&r).unwrap();
        let mut back: RevRecord = serde_json::from_str(&text).unwrap();
        assert!(back.cube_point(9.0).unwrap().porosity.is_nan());
        assert_eq!(back.e_max_point(8.0).unwrap().spheres, 100);
        assert!(back.e_max_point(12.0).is_none());

        // More moulds and cubes: everything kept.
        let mut more = cfg.clone();
        more.rev.mould_ratios.push(32.0);
        more.rev.cube_edges_d50.push(9.0);
        assert!(back.resume_with(&more).unwrap().is_none());
        assert_eq!((back.e_max_points.len(), back.cube_points.len()), (1, 1));

        // Other cube sides: the cubes go, the moulds stay.
        let mut sides = cfg.clone();
        sides.rev.cube_sides = CubeSides::Periodic;
        let note = back.resume_with(&sides).unwrap().unwrap();
        assert!(note.contains("rev.cube_sides"), "{note}");
        assert_eq!((back.e_max_points.len(), back.cube_points.len()), (1, 0));

        // Another sample: refused, with the key.
        let mut seed = cfg.clone();
        seed.pack.seed += 1;
        let e = back.resume_with(&seed).unwrap_err().to_string();
        assert!(e.contains("seed"), "{e}");
    }
}
