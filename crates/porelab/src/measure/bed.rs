//! A bed of spheres resting in a rectangular box from the origin: its free
//! surface and its void ratio, whole and per horizontal slice.
//!
//! The spheres lie inside the box's sides, so a slab z ∈ [a, b] holds
//! V_s = Σ V_sphere∩slab (exact caps, [`super::volume`]) of solid in
//! L_x L_y (b − a) of box, and e = (V − V_s)/V_s.

use super::void_ratio::{free_surface_height_over, slice_profile_by, void_ratio_of, Slice};
use super::volume::sphere_volume_in_slab;
use glam::DVec3;

/// Spheres in a box of edges `size_xy` from the origin, on a base at z = 0.
#[derive(Clone, Copy, Debug)]
pub struct BoxBed<'a> {
    /// Centres (m).
    pub pos: &'a [DVec3],
    /// Radii (m).
    pub radii: &'a [f64],
    /// Edges along x and y (m).
    pub size_xy: [f64; 2],
}

impl BoxBed<'_> {
    /// Mean height of the free surface seen from above on a grid of
    /// `spacing` (m) ([`super::free_surface_height`] for a box).
    pub fn surface_height(&self, spacing: f64) -> f64 {
        free_surface_height_over(
            self.pos,
            self.radii,
            ([0.0, 0.0], self.size_xy),
            spacing,
            0.0,
            |_, _| true,
        )
    }

    /// Solid volume between heights `a` < `b` (m³).
    pub fn solid_volume_between(&self, a: f64, b: f64) -> f64 {
        self.pos
            .iter()
            .zip(self.radii)
            .map(|(p, &r)| sphere_volume_in_slab(p.z, r, a, b))
            .sum()
    }

    /// Void ratio between heights `a` < `b`.
    pub fn void_ratio_between(&self, a: f64, b: f64) -> f64 {
        let area = self.size_xy[0] * self.size_xy[1];
        void_ratio_of(self.solid_volume_between(a, b), area * (b - a))
    }

    /// Void ratio per slice of `thickness` (m) from the base to `z_top`; a
    /// remainder thinner than half a slice joins the slice below.
    pub fn slice_profile(&self, thickness: f64, z_top: f64) -> Vec<Slice> {
        let area = self.size_xy[0] * self.size_xy[1];
        slice_profile_by(0.0, z_top, thickness, area, |a, b| {
            self.solid_volume_between(a, b)
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::PI;

    /// Two simple-cubic layers of spheres of radius r in cells of 2r: solid
    /// fraction π/6 and e = 6/π − 1 in every slab of whole layers; seen from
    /// above, a cell shows the top sphere over π r² (mean height 3r + 2r/3)
    /// and the base at its corners, so the surface averages (π/4)(11/3) r.
    #[test]
    fn a_simple_cubic_layer_has_the_closed_form_void_ratio_and_surface() {
        let r = 1.0;
        let mut pos = Vec::new();
        for k in 0..2 {
            for j in 0..4 {
                for i in 0..5 {
                    pos.push(DVec3::new(
                        (2 * i + 1) as f64 * r,
                        (2 * j + 1) as f64 * r,
                        (2 * k + 1) as f64 * r,
                    ));
                }
            }
        }
        let radii = vec![r; pos.len()];
        let bed = BoxBed {
            pos: &pos,
            radii: &radii,
            size_xy: [10.0, 8.0],
        };
        let e = bed.void_ratio_between(0.0, 4.0);
        assert!((e - (6.0 / PI - 1.0)).abs() < 1e-12, "{e}");
        let slices = bed.slice_profile(2.0, 4.0);
        assert_eq!(slices.len(), 2);
        for s in &slices {
            assert!((s.solid_fraction - PI / 6.0).abs() < 1e-12);
        }
        let top = bed.surface_height(0.01);
        let want = PI / 4.0 * (11.0 / 3.0) * r;
        assert!((top - want).abs() < 2e-3, "{top} against {want}");
    }
}
