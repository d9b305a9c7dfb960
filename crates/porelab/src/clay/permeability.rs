//! Permeability of a platelet fabric: the flow solver on the rasterised
//! microstructure, and Kozeny–Carman from porosity, specific surface and
//! tortuosity.
//!
//! The 2D assembly (x periodic, y up, base at y = 0, platen at H) becomes a
//! one-cell-thick periodic 3D grid: x across, the flat y axis (the depth), z
//! up. Cells of edge h (default the platelet thickness), the sample between
//! fluid reservoirs below and above it (porous stones: the base and the platen
//! let the water through), the flow vertical, as in an oedometer permeability
//! test. Every face gets the exact signed distance to the nearest platelet
//! (capsule of the platelet thickness, periodic images in x), so walls lie
//! where the platelets are, not on voxel boundaries (see
//! [`crate::flow::geometry`]). The multigrid coarsens in the (x, z) plane.
//!
//! Kozeny–Carman: k = n³ / (C τ² S_s² (1 − n)²) with S_s the platelet
//! perimeter per solid area (1/m), τ the hydraulic tortuosity and C = 3, the
//! constant that makes it exact for flow between parallel plates (slit of
//! aperture g between plates of thickness t: n g² / 12; tested).

use super::interaction::Platelet;
use crate::error::{Error, Result};
use crate::flow::geometry::{face_centre, FaceGeometry};
use crate::flow::permeameter::{FlowSetup, Mode};
use crate::voxel::VoxelGrid;
use glam::{DVec2, DVec3};
use rayon::prelude::*;

/// Kozeny–Carman constant of a 2D slit (k = n g²/12 between parallel plates).
pub const KOZENY_CARMAN_2D_SLIT: f64 = 3.0;

/// Kozeny–Carman permeability (m²) at porosity `n`, specific surface per solid
/// area `s_per_m` (1/m) and tortuosity `tau`, with constant `c`.
pub fn kozeny_carman(n: f64, s_per_m: f64, tau: f64, c: f64) -> f64 {
    n.powi(3) / (c * tau * tau * s_per_m * s_per_m * (1.0 - n).powi(2))
}

/// Distance from `p` to the segment [a, b].
#[inline]
fn segment_distance(p: DVec2, a: DVec2, b: DVec2) -> f64 {
    let d = b - a;
    let s = ((p - a).dot(d) / d.length_squared()).clamp(0.0, 1.0);
    p.distance(a + s * d)
}

/// The grid of [`flow_setup`] for a cell `width_m` × `height_m`: its
/// dimensions (x, 1, z) and cell edge (m).
pub fn flow_grid(
    width_m: f64,
    height_m: f64,
    voxel_m: f64,
    reservoir_cells: usize,
) -> Result<([usize; 3], f64)> {
    crate::error::require_positive("flow voxel size (m)", voxel_m)?;
    let round8 = |n: usize| n.div_ceil(8) * 8;
    let nx = round8((width_m / voxel_m).round().max(8.0) as usize);
    let h = width_m / nx as f64;
    let ns = (height_m / h).round().max(1.0) as usize;
    let nz = round8(ns + 2 * reservoir_cells.max(2));
    Ok(([nx, 1, nz], h))
}

/// The flow setup of platelets `plates` (SI, thickness `thickness_m`) in a
/// periodic cell of width `width_m` between y = 0 and `height_m`, on cells close
/// to `voxel_m` (the width holds a whole number of cells, a multiple of 8),
/// with `reservoir_cells` of fluid below and above.
pub fn flow_setup(
    plates: &[Platelet],
    thickness_m: f64,
    width_m: f64,
    height_m: f64,
    voxel_m: f64,
    reservoir_cells: usize,
) -> Result<FlowSetup> {
    let ([nx, _, nz], h) = flow_grid(width_m, height_m, voxel_m, reservoir_cells)?;
    let nr = reservoir_cells.max(2);
    let ns = (height_m / h).round().max(1.0) as usize;
    if (nx * nz) as f64 > 2e8 {
        return Err(Error::invalid(
            "flow voxel size",
            format!("{voxel_m:e} m"),
            "gives more than 2e8 cells; use coarser cells",
        ));
    }
    let dims = [nx, 1, nz];
    let origin = DVec3::new(0.0, 0.0, -(nr as f64) * h);
    let r = 0.5 * thickness_m;
    let far = 4.0 * h;
    // Signed distance (m) at the point of each face (a = 0, 1, 2) and cell centres.
    let distance = |offset: DVec3| -> Vec<f32> {
        let mut d = vec![far as f32; nx * nz];
        d.par_chunks_mut(nx).enumerate().for_each(|(k, row)| {
            let z = origin.z + (k as f64 + 0.5) * h + offset.z;
            for p in plates {
                let t = p.axis() * (0.5 * p.length);
                let (lo, hi) = (
                    p.centre.y - t.y.abs() - r - far,
                    p.centre.y + t.y.abs() + r + far,
                );
                if z < lo || z > hi {
                    continue;
                }
                for image in [-1.0, 0.0, 1.0] {
                    let c = p.centre + DVec2::new(image * width_m, 0.0);
                    let (a, b) = (c - t, c + t);
                    let x0 = c.x - t.x.abs() - r - far;
                    let x1 = c.x + t.x.abs() + r + far;
                    let i0 = ((x0 - offset.x) / h - 0.5).floor().max(0.0) as usize;
                    let i1 = (((x1 - offset.x) / h + 0.5).ceil().max(0.0) as usize).min(nx);
                    for (i, out) in row.iter_mut().enumerate().take(i1).skip(i0) {
                        let x = (i as f64 + 0.5) * h + offset.x;
                        let s = (segment_distance(DVec2::new(x, z), a, b) - r) as f32;
                        *out = out.min(s);
                    }
                }
            }
        });
        d
    };
    let off = |a: usize| face_centre([0, 0, 0], a, h) - DVec3::splat(0.5 * h);
    let d: [Vec<f32>; 3] = std::array::from_fn(|a| distance(off(a)));
    let geo = FaceGeometry::from_distances(dims, h, &d);
    let mut grid = VoxelGrid::new(dims, h, origin);
    // Cell centres coincide with the flat axis's faces.
    grid.solid = d[1]
        .iter()
        .map(|&x| if x <= 0.0 { 1.0 } else { 0.0 })
        .collect();
    let solid_area: f64 = plates.iter().map(|p| p.length * thickness_m).sum();
    Ok(FlowSetup {
        geo,
        grid,
        axis: 2,
        mode: Mode::Permeameter,
        sample_planes: [nr, nr + ns],
        area_m2: width_m * h,
        porosity: 1.0 - solid_area / (width_m * height_m),
        reynolds_length: (0.0, "square root of the permeability"),
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::flow::stokes::StokesParams;
    use crate::material::Fluid;

    /// Vertical platelets (t = 1 nm) 10 nm apart, longer than the sample so
    /// that its band is fully developed slit flow: k = n g² / 12 with g = 9 nm,
    /// n = g / (g + t) — within 3 % at h = 0.5 nm (18 cells across the gap;
    /// the exact-distance walls are second order), tortuosity 1 (1e-6), and
    /// Kozeny–Carman with C = 3, the measured τ and S_s = 2 / t (in the band
    /// the platelets are endless slabs) equal to the slit law (1e-6).
    #[test]
    fn parallel_vertical_platelets_are_slits() {
        let (t, g, w) = (1e-9, 9e-9, 40e-9);
        let height = 40e-9;
        let plates: Vec<Platelet> = (0..4)
            .map(|k| Platelet {
                centre: DVec2::new((k as f64 + 0.5) * 10e-9, 0.5 * height),
                angle: std::f64::consts::FRAC_PI_2,
                length: height + 20e-9,
            })
            .collect();
        let setup = flow_setup(&plates, t, w, height, 0.5e-9, 12).unwrap();
        let (_, info, m) = setup
            .solve_stokes(
                &Fluid::water_20c(),
                1.0,
                &StokesParams::default(),
                &mut |_| {},
            )
            .unwrap();
        assert!(info.converged);
        let n = g / (g + t);
        let slit = n * g * g / 12.0;
        eprintln!(
            "slit: k {:.4e} vs {slit:.4e} ({:+.2} %), τ {}, {} iterations",
            m.permeability_m2,
            100.0 * (m.permeability_m2 / slit - 1.0),
            m.hydraulic_tortuosity,
            info.iterations
        );
        assert!((m.permeability_m2 / slit - 1.0).abs() < 0.03);
        assert!((m.hydraulic_tortuosity - 1.0).abs() < 1e-6);
        let kc = kozeny_carman(n, 2.0 / t, m.hydraulic_tortuosity, KOZENY_CARMAN_2D_SLIT);
        assert!((kc / slit - 1.0).abs() < 1e-6, "{kc} vs {slit}");
    }
}
