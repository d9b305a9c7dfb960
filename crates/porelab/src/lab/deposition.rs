//! Layer-by-layer gravitational deposition into a cylindrical mould: the
//! loosest state, e_max (SIMSOLS §2.2).
//!
//! Each layer is a set of spheres drawn from the sieve curve, whose solid
//! volume would fill `layer_thickness_m` of the mould at the current packing
//! density. They are placed at random without overlap in a slab just above the
//! highest sphere of the bed (solid fraction `placement_solid_fraction` in the
//! slab), the arrangement rotated by 90° about the mould axis from that of the
//! previous layer, and released from rest. The next layer is added only when
//! the bed is steady ([`settle`](fn@super::settle)). Layers continue until the
//! free surface is within d50/4 of the target height; the last layer carries
//! just the volume still missing.

use super::placement::place_growing;
use super::settle::{settle, SettleInfo, SteadyCriterion};
use crate::dem::{Stepper, World};
use crate::error::{require_positive, require_range, Error, Result};
use crate::measure::{free_surface_height, MouldSample};
use crate::psd::SieveCurve;
use crate::rng::{stream, Rng};
use glam::DVec3;
use serde::{Deserialize, Serialize};
use std::f64::consts::PI;

/// Parameters of a deposition.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct DepositionParams {
    /// Inner diameter of the mould (m).
    pub mould_diameter_m: f64,
    /// Sample height to reach (m).
    pub target_height_m: f64,
    /// Settled thickness each layer aims at (m).
    pub layer_thickness_m: f64,
    /// Solid fraction of the random arrangement a layer starts from (–).
    pub placement_solid_fraction: f64,
    /// Clearance between a new layer and the highest sphere below it (m).
    pub drop_gap_m: f64,
    /// When a layer is at rest.
    pub steady: SteadyCriterion,
    /// Seed of the size and arrangement streams.
    pub seed: u64,
}

/// What one layer did.
#[derive(Clone, Copy, Debug, Serialize, Deserialize)]
pub struct LayerReport {
    /// Layer index, from 0 at the base.
    pub layer: u32,
    /// Spheres in this layer.
    pub spheres: usize,
    /// Spheres in the mould after this layer.
    pub total_spheres: usize,
    /// Height of the slab the layer was released from (m).
    pub release_height_m: f64,
    /// Settling of this layer.
    pub settle: SettleInfo,
    /// Free-surface height above the base after settling (m).
    pub surface_height_m: f64,
    /// Void ratio below the free surface after settling (–).
    pub void_ratio: f64,
}

/// Result of a deposition.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct DepositionReport {
    /// One entry per layer.
    pub layers: Vec<LayerReport>,
    /// Final free-surface height above the base (m).
    pub surface_height_m: f64,
}

impl DepositionReport {
    /// Layers that reached their time limit before coming to rest.
    pub fn layers_not_steady(&self) -> usize {
        self.layers.iter().filter(|l| !l.settle.steady).count()
    }
}

impl DepositionParams {
    /// Checks the parameters against the sieve curve.
    pub fn validate(&self, psd: &SieveCurve) -> Result<()> {
        require_positive("mould_diameter_m", self.mould_diameter_m)?;
        if self.mould_diameter_m < 2.0 * psd.d_max() {
            return Err(Error::invalid(
                "mould_diameter_m",
                self.mould_diameter_m,
                &format!(
                    "the mould must be at least twice as wide as the largest particle \
                     (diameter {} mm), i.e. at least {} mm",
                    crate::numerics::display(psd.d_max() * 1e3),
                    crate::numerics::display(2.0 * psd.d_max() * 1e3)
                ),
            ));
        }
        require_positive("target_height_m", self.target_height_m)?;
        if self.target_height_m < psd.d_max() {
            return Err(Error::invalid(
                "target_height_m",
                self.target_height_m,
                &format!(
                    "must be at least the largest particle diameter ({} mm)",
                    crate::numerics::display(psd.d_max() * 1e3)
                ),
            ));
        }
        require_positive("layer_thickness_m", self.layer_thickness_m)?;
        require_range(
            "placement_solid_fraction",
            self.placement_solid_fraction,
            0.01,
            0.3,
        )?;
        require_range("drop_gap_m", self.drop_gap_m, 0.0, 1.0)?;
        require_positive("steady_speed_m_s", self.steady.speed_tolerance_m_s)?;
        require_positive("check_interval_s", self.steady.check_interval_s)?;
        require_positive("max_layer_time_s", self.steady.max_time_s)?;
        Ok(())
    }

    /// Highest speed a released sphere can reach (m/s), for the time step: free fall
    /// from the top of a slab of two layer thicknesses at the placement density.
    pub fn impact_speed_m_s(&self, g: f64) -> f64 {
        let slab = self.layer_thickness_m * 0.6 / self.placement_solid_fraction;
        (2.0 * g * (slab + self.drop_gap_m)).sqrt()
    }
}

/// An endless, reproducible stream of diameters from a sieve curve, drawn in
/// stratified blocks.
struct SizeStream<'a> {
    psd: &'a SieveCurve,
    seed: u64,
    block: u64,
    buffer: Vec<f64>,
    next: usize,
    block_len: usize,
}

impl SizeStream<'_> {
    fn next_diameter(&mut self) -> f64 {
        if self.next == self.buffer.len() {
            self.fill(self.block);
            self.block += 1;
            self.next = 0;
        }
        self.next += 1;
        self.buffer[self.next - 1]
    }

    fn fill(&mut self, block: u64) {
        let mut rng = Rng::new(self.seed, stream::PSD << 32 | block);
        self.buffer = self.psd.sample(self.block_len, &mut rng);
    }
}

/// Where a deposition stands between two layers: what a continued run needs
/// besides the world ([`World::save_state`]).
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct DepositionState {
    /// Index of the next layer.
    pub next_layer: u32,
    /// Free-surface height above the base (m).
    pub surface_height_m: f64,
    /// Solid fraction below the free surface (–), for the next layer's volume.
    pub solid_fraction: f64,
    /// Blocks of the size stream drawn so far.
    pub size_blocks: u64,
    /// Diameters taken from the last block.
    pub size_taken: usize,
    /// The layers so far.
    pub layers: Vec<LayerReport>,
}

impl DepositionState {
    /// An empty mould.
    pub fn start() -> Self {
        DepositionState {
            next_layer: 0,
            surface_height_m: 0.0,
            solid_fraction: 0.6,
            size_blocks: 0,
            size_taken: 0,
            layers: Vec::new(),
        }
    }
}

/// Deposits layers into the mould of `w` (base at z = 0, cylinder installed) until
/// the target height is reached. `w` must have its time step set. `on_layer` is
/// called after each layer has settled.
pub fn deposit(
    w: &mut World,
    stepper: &mut Stepper,
    psd: &SieveCurve,
    p: &DepositionParams,
    on_layer: &mut dyn FnMut(&World, &LayerReport),
) -> Result<DepositionReport> {
    deposit_from(
        w,
        stepper,
        psd,
        p,
        DepositionState::start(),
        on_layer,
        &mut |_, _| {},
    )
}

/// [`deposit`] continued from `from` (the world holding the layers it
/// names). `at_rest` is called after each layer that settled (before the
/// stop check): the world and the state there are where
/// a continued run can start.
pub fn deposit_from(
    w: &mut World,
    stepper: &mut Stepper,
    psd: &SieveCurve,
    p: &DepositionParams,
    from: DepositionState,
    on_layer: &mut dyn FnMut(&World, &LayerReport),
    at_rest: &mut dyn FnMut(&World, &DepositionState),
) -> Result<DepositionReport> {
    p.validate(psd)?;
    let radius = 0.5 * p.mould_diameter_m;
    let area = PI * radius * radius;
    let g = w.gravity.length();
    let d50 = psd.diameter_at(50.0);
    // One stratified block holds the spheres of the whole sample at φ = 0.6, so the
    // sample as a whole follows the curve closely.
    let block_len =
        ((area * p.target_height_m * 0.6 / psd.mean_particle_volume()).ceil() as usize).max(16);
    let mut sizes = SizeStream {
        psd,
        seed: p.seed,
        block: from.size_blocks,
        buffer: Vec::new(),
        next: from.size_taken,
        block_len,
    };
    if from.size_blocks > 0 {
        sizes.fill(from.size_blocks - 1);
    }
    let mut layers = from.layers;
    let mut surface = from.surface_height_m;
    let mut solid_fraction = from.solid_fraction;
    for layer in from.next_layer.. {
        let missing = (p.target_height_m - surface) * area * solid_fraction;
        // Stop within a quarter of d50 of the target: a last layer of a few spheres
        // would only roughen the surface.
        if surface >= p.target_height_m - 0.25 * d50 || missing < 0.5 * psd.mean_particle_volume() {
            break;
        }
        if layer > 100_000 {
            return Err(Error::Procedure(
                "deposition did not reach the target height".into(),
            ));
        }
        let volume = (p.layer_thickness_m * area * solid_fraction).min(missing);
        let mut radii = Vec::new();
        let mut v = 0.0;
        while v < volume {
            let d = sizes.next_diameter();
            radii.push(0.5 * d);
            v += PI / 6.0 * d.powi(3);
        }
        let z0 = w.particles.highest_point().max(0.0) + p.drop_gap_m;
        let gap = 0.01 * psd.d_min();
        let r_big = radii.iter().cloned().fold(0.0, f64::max);
        let height = (v / (area * p.placement_solid_fraction)).max(2.02 * (r_big + gap));
        let mut rng = Rng::new(p.seed, stream::LAYER << 32 | layer as u64);
        let (pos, release_height) = place_growing(&radii, radius, z0, height, gap, &mut rng)?;
        // Quarter turn about the axis per layer: (x, y) → (−y, x), k times.
        let first = w.particles.len();
        for (c, &r) in pos.iter().zip(&radii) {
            let q = match layer % 4 {
                0 => *c,
                1 => DVec3::new(-c.y, c.x, c.z),
                2 => DVec3::new(-c.x, -c.y, c.z),
                _ => DVec3::new(c.y, -c.x, c.z),
            };
            w.add_sphere(q, r, 0, layer);
        }
        let fall_time = (2.0 * (release_height + p.drop_gap_m) / g).sqrt();
        let info = settle(w, stepper, first, fall_time, &p.steady, &mut |_, _| {});
        crate::interrupt::check()?;
        let part = &w.particles;
        surface = free_surface_height(&part.pos, &part.radius, radius, 0.25 * d50, 0.0);
        let sample = MouldSample {
            pos: &part.pos,
            radii: &part.radius,
            radius,
            z_base: 0.0,
            z_top: surface,
        };
        let e = sample.void_ratio();
        solid_fraction = 1.0 / (1.0 + e);
        let report = LayerReport {
            layer,
            spheres: radii.len(),
            total_spheres: part.len(),
            release_height_m: release_height,
            settle: info,
            surface_height_m: surface,
            void_ratio: e,
        };
        on_layer(w, &report);
        layers.push(report);
        // A stop request cuts the settling short: only a whole layer is a
        // place to continue from.
        if info.steady || info.time_s >= p.steady.max_time_s {
            at_rest(
                w,
                &DepositionState {
                    next_layer: layer + 1,
                    surface_height_m: surface,
                    solid_fraction,
                    size_blocks: sizes.block,
                    size_taken: sizes.next,
                    layers: layers.clone(),
                },
            );
        }
    }
    Ok(DepositionReport {
        layers,
        surface_height_m: surface,
    })
}
