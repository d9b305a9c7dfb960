//! Void ratio of a sample in a cylindrical mould: global, per horizontal slice,
//! per radial shell, and the free-surface height of an unloaded sample.
//!
//! e = V_voids / V_solids of the mould volume between the base and the sample
//! top, with every sphere counted exactly by its part inside that volume
//! ([`volume`](super::volume)). Porosity n = e / (1 + e).

use super::volume::{sphere_volume_in_cylinder_slab, sphere_volume_in_slab};
use glam::DVec3;
use serde::Serialize;
use std::f64::consts::PI;

/// Spheres in a cylindrical mould of radius `radius` about the z axis.
#[derive(Clone, Copy, Debug)]
pub struct MouldSample<'a> {
    /// Sphere centres (m).
    pub pos: &'a [DVec3],
    /// Sphere radii (m).
    pub radii: &'a [f64],
    /// Inner mould radius (m).
    pub radius: f64,
    /// Height of the mould base (m).
    pub z_base: f64,
    /// Height of the sample top (plate or free surface) (m).
    pub z_top: f64,
}

/// One horizontal slice of a profile.
#[derive(Clone, Copy, Debug, Serialize, serde::Deserialize)]
pub struct Slice {
    /// Lower face above the base (m).
    pub z_lo_m: f64,
    /// Upper face above the base (m).
    pub z_hi_m: f64,
    /// Solid volume fraction (–).
    pub solid_fraction: f64,
    /// Void ratio (–).
    pub void_ratio: f64,
}

/// One annulus of a radial profile.
#[derive(Clone, Copy, Debug, Serialize)]
pub struct Shell {
    /// Inner radius (m).
    pub r_lo_m: f64,
    /// Outer radius (m).
    pub r_hi_m: f64,
    /// Porosity (–).
    pub porosity: f64,
}

/// e = (V − V_s)/V_s of `solid` (m³) in `total` (m³); infinite without solid.
pub(super) fn void_ratio_of(solid: f64, total: f64) -> f64 {
    if solid > 0.0 {
        (total - solid) / solid
    } else {
        f64::INFINITY
    }
}

/// The profile of slices `thickness` (m) thick from `z_base` to `z_top`, each
/// with its solid volume `solid(a, b)` in `area` (m²) × (b − a): the last slice
/// ends at the top, and a remainder thinner than half a slice joins the slice
/// below (a sliver under the top would report the top's roughness, not the
/// sample). Heights are given above `z_base`.
pub(super) fn slice_profile_by(
    z_base: f64,
    z_top: f64,
    thickness: f64,
    area: f64,
    solid: impl Fn(f64, f64) -> f64,
) -> Vec<Slice> {
    let mut out = Vec::new();
    let mut a = z_base;
    while a < z_top - 1e-12 * thickness {
        let mut b = (a + thickness).min(z_top);
        if z_top - b < 0.5 * thickness {
            b = z_top;
        }
        let vs = solid(a, b);
        let vt = area * (b - a);
        out.push(Slice {
            z_lo_m: a - z_base,
            z_hi_m: b - z_base,
            solid_fraction: vs / vt,
            void_ratio: void_ratio_of(vs, vt),
        });
        a = b;
    }
    out
}

impl MouldSample<'_> {
    /// Solid volume inside the mould between heights `a` and `b` (m³).
    pub fn solid_volume_between(&self, a: f64, b: f64) -> f64 {
        self.pos
            .iter()
            .zip(self.radii)
            .filter(|(p, r)| p.z + **r > a && p.z - **r < b)
            .map(|(p, r)| sphere_volume_in_cylinder_slab(*p, *r, self.radius, a, b))
            .sum()
    }

    /// Total mould volume below the top (m³).
    pub fn total_volume(&self) -> f64 {
        PI * self.radius * self.radius * (self.z_top - self.z_base)
    }

    /// Void ratio of the whole sample.
    pub fn void_ratio(&self) -> f64 {
        void_ratio_of(
            self.solid_volume_between(self.z_base, self.z_top),
            self.total_volume(),
        )
    }

    /// Void ratio per slice of thickness `thickness` (m) from the base up. The last
    /// slice ends at the top: a remainder thinner than half a slice joins the slice
    /// below (a sliver under the top would report the top's roughness, not the sample).
    pub fn slice_profile(&self, thickness: f64) -> Vec<Slice> {
        let area = PI * self.radius * self.radius;
        slice_profile_by(self.z_base, self.z_top, thickness, area, |a, b| {
            self.solid_volume_between(a, b)
        })
    }

    /// Porosity in `bins` annuli of equal width from the axis to the wall, over the
    /// full sample height.
    pub fn radial_profile(&self, bins: usize) -> Vec<Shell> {
        let w = self.radius / bins as f64;
        let mut solid = vec![0.0; bins];
        for (p, &r) in self.pos.iter().zip(self.radii) {
            if p.z + r <= self.z_base || p.z - r >= self.z_top {
                continue;
            }
            let d = (p.x * p.x + p.y * p.y).sqrt();
            let first = ((d - r) / w).floor().max(0.0) as usize;
            let last = (((d + r) / w).floor() as usize).min(bins - 1);
            let in_disc = |rad: f64| {
                if rad <= 0.0 {
                    0.0
                } else if rad >= d + r {
                    sphere_volume_in_slab(p.z, r, self.z_base, self.z_top)
                } else {
                    sphere_volume_in_cylinder_slab(*p, r, rad, self.z_base, self.z_top)
                }
            };
            let mut below = in_disc(first as f64 * w);
            for (k, s) in solid.iter_mut().enumerate().take(last + 1).skip(first) {
                let upto = in_disc((k + 1) as f64 * w);
                *s += upto - below;
                below = upto;
            }
        }
        let h = self.z_top - self.z_base;
        solid
            .iter()
            .enumerate()
            .map(|(k, &vs)| {
                let (r0, r1) = (k as f64 * w, (k + 1) as f64 * w);
                let vt = PI * (r1 * r1 - r0 * r0) * h;
                Shell {
                    r_lo_m: r0,
                    r_hi_m: r1,
                    porosity: 1.0 - vs / vt,
                }
            })
            .collect()
    }
}

/// Mean height of the free surface of spheres in a mould of radius `radius` (m),
/// as a profilometer sees it: on a square grid of points with spacing `spacing`
/// (m) inside the mould, the height of the highest sphere surface above each
/// point, z_c + √(r² − s²) for horizontal distance s < r; points where no sphere
/// lies count with `z_base`.
pub fn free_surface_height(
    pos: &[DVec3],
    radii: &[f64],
    radius: f64,
    spacing: f64,
    z_base: f64,
) -> f64 {
    free_surface_height_over(
        pos,
        radii,
        ([-radius, -radius], [2.0 * radius, 2.0 * radius]),
        spacing,
        z_base,
        |x, y| x * x + y * y <= radius * radius,
    )
}

/// [`free_surface_height`] over the points of the rectangle `(origin, edges)`
/// (m) on which `inside` holds.
pub fn free_surface_height_over(
    pos: &[DVec3],
    radii: &[f64],
    (origin, edge): ([f64; 2], [f64; 2]),
    spacing: f64,
    z_base: f64,
    inside: impl Fn(f64, f64) -> bool,
) -> f64 {
    let [nx, ny] = edge.map(|l| (l / spacing).ceil() as usize);
    let mut top = vec![z_base; nx * ny];
    for (p, &r) in pos.iter().zip(radii) {
        let i0 = (((p.x - r - origin[0]) / spacing).floor().max(0.0)) as usize;
        let i1 = ((((p.x + r - origin[0]) / spacing).ceil()) as usize).min(nx - 1);
        let j0 = (((p.y - r - origin[1]) / spacing).floor().max(0.0)) as usize;
        let j1 = ((((p.y + r - origin[1]) / spacing).ceil()) as usize).min(ny - 1);
        for j in j0..=j1 {
            let y = origin[1] + (j as f64 + 0.5) * spacing;
            for i in i0..=i1 {
                let x = origin[0] + (i as f64 + 0.5) * spacing;
                let s2 = (x - p.x).powi(2) + (y - p.y).powi(2);
                if s2 < r * r {
                    let h = p.z + (r * r - s2).sqrt();
                    let t = &mut top[j * nx + i];
                    *t = t.max(h);
                }
            }
        }
    }
    let (mut sum, mut count) = (0.0, 0usize);
    for j in 0..ny {
        let y = origin[1] + (j as f64 + 0.5) * spacing;
        for i in 0..nx {
            let x = origin[0] + (i as f64 + 0.5) * spacing;
            if inside(x, y) {
                sum += top[j * nx + i];
                count += 1;
            }
        }
    }
    sum / count.max(1) as f64
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A simple-cubic lattice of touching spheres has solid fraction π/6, e = 6/π − 1
    /// (counted in a box-aligned interior; here in a large mould so that the wall
    /// cut is a small boundary term, checked against the exact lattice value within 1 %).
    #[test]
    fn simple_cubic_lattice_void_ratio() {
        let (r, a) = (0.5f64, 1.0f64);
        let big_r = 30.0;
        let mut pos = Vec::new();
        for i in -40..=40 {
            for j in -40..=40 {
                for k in 0..10 {
                    let p = DVec3::new(i as f64 * a, j as f64 * a, r + k as f64 * a);
                    if (p.x * p.x + p.y * p.y).sqrt() < big_r + r {
                        pos.push(p);
                    }
                }
            }
        }
        let radii = vec![r; pos.len()];
        let s = MouldSample {
            pos: &pos,
            radii: &radii,
            radius: big_r,
            z_base: 0.0,
            z_top: 10.0,
        };
        let e = s.void_ratio();
        let want = 6.0 / std::f64::consts::PI - 1.0;
        assert!((e / want - 1.0).abs() < 0.01, "{e} vs {want}");
        // Slices of one lattice period hold exactly one layer: the same value.
        for sl in s.slice_profile(1.0) {
            assert!((sl.void_ratio / e - 1.0).abs() < 1e-9);
        }
        // The radial profile sums back to the solid volume.
        let shells = s.radial_profile(12);
        let vs: f64 = shells
            .iter()
            .map(|sh| (1.0 - sh.porosity) * PI * (sh.r_hi_m.powi(2) - sh.r_lo_m.powi(2)) * 10.0)
            .sum();
        let vs_direct = s.solid_volume_between(0.0, 10.0);
        assert!((vs / vs_direct - 1.0).abs() < 1e-9, "{vs} vs {vs_direct}");
    }

    #[test]
    fn free_surface_of_a_flat_layer() {
        // Touching spheres on a square lattice: the mean profile height of one cell is
        // z_c + mean over the unit cell of √(r² − s²) (covered part) — bounded by
        // z_c + r and z_c, and close to z_c + 2r/3 · π/4·… ; check the bounds and symmetry.
        let r: f64 = 0.5;
        let mut pos = Vec::new();
        for i in -30..=30 {
            for j in -30..=30 {
                pos.push(DVec3::new(i as f64, j as f64, r));
            }
        }
        let radii = vec![r; pos.len()];
        let h = free_surface_height(&pos, &radii, 20.0, 0.05, 0.0);
        // Mean of √(r² − s²) over the unit square cell, covered fraction π/4, equals
        // (2π/3 r³) / 1 = 0.2618 for r = 0.5; uncovered points count 0.
        let want = r + 2.0 * std::f64::consts::PI / 3.0 * r.powi(3)
            - (1.0 - std::f64::consts::PI / 4.0) * r;
        assert!((h - want).abs() < 0.01, "{h} vs {want}");
    }
}
