//! The velocity and the solid fraction at any point of a periodic MAC grid.
//!
//! Each velocity component is interpolated trilinearly on its own staggered
//! lattice: component a of cell c sits at the centre of the cell's lower face
//! normal to a, x = o + (c + ½ − ½ e_a) h. Solid faces carry the solid's
//! velocity, zero (the solvers force it), so the interpolated velocity falls to
//! zero at the walls of the discrete problem. Trilinear interpolation
//! reproduces any field that is linear in each coordinate exactly, and is
//! continuous everywhere (its derivative jumps across lattice planes, which
//! the adaptive integrator handles by shortening its steps there).
//!
//! The solid fraction is interpolated from the cell centres,
//! x = o + (c + ½) h; a point is inside the solid where it exceeds ½. Every
//! index is taken modulo the grid: positions may be unwrapped (a streamline
//! through a periodic cell keeps going past the box). Across a sealed seam
//! ([`crate::flow::geometry::FaceGeometry::sealed`]) a node stands for the
//! wall, as a layer of solid cells there would: velocity zero, solid
//! fraction one.

use crate::error::{Error, Result};
use glam::DVec3;

/// Two neighbouring lattice nodes along one axis and the weight of the upper.
#[derive(Clone, Copy, Debug)]
struct Bracket {
    i: [usize; 2],
    f: f64,
    /// Whether each node lies across a sealed seam from the point.
    across: [bool; 2],
}

/// A read-only view of a solved flow field on its grid.
#[derive(Clone, Copy, Debug)]
pub struct FieldView<'a> {
    /// Cells along x, y, z.
    pub dims: [usize; 3],
    /// Cell edge (m).
    pub h: f64,
    /// Lower corner of the grid (m).
    pub origin: DVec3,
    /// Face velocities u, v, w (m/s), indexed like the cell above the face.
    pub u: [&'a [f64]; 3],
    /// Solid fraction of every cell, in [0, 1].
    pub solid: &'a [f32],
    /// Axes whose periodic seam is a wall (none from [`Self::new`]).
    pub sealed: [bool; 3],
}

impl<'a> FieldView<'a> {
    /// Checks that the arrays match the dimensions.
    pub fn new(
        dims: [usize; 3],
        h: f64,
        origin: DVec3,
        u: [&'a [f64]; 3],
        solid: &'a [f32],
    ) -> Result<Self> {
        crate::error::require_positive("cell size (m)", h)?;
        let len = dims[0] * dims[1] * dims[2];
        if len == 0 || u.iter().any(|c| c.len() != len) || solid.len() != len {
            return Err(Error::invalid(
                "flow field",
                format!("{}×{}×{} cells", dims[0], dims[1], dims[2]),
                "every velocity component and the solid fraction need one value per cell",
            ));
        }
        Ok(FieldView {
            dims,
            h,
            origin,
            u,
            solid,
            sealed: [false; 3],
        })
    }

    /// The same view with walls on the seams of the `sealed` axes.
    pub fn with_sealed(self, sealed: [bool; 3]) -> Self {
        FieldView { sealed, ..self }
    }

    /// The two lattice nodes (periodic) around the point at cell coordinate
    /// `q` along `axis` on the lattice shifted by `shift` cells (node k at
    /// k + shift), and the weight of the upper one; with `SEALED`, which of
    /// them lie across a sealed seam (in another period of the box than the
    /// point).
    #[inline(always)]
    fn bracket<const SEALED: bool>(&self, q: f64, shift: f64, axis: usize) -> Bracket {
        let xi = q - shift;
        let f = xi.floor();
        let n = self.dims[axis];
        let k = f as i64;
        let i0 = if k >= 0 && (k as usize) < n {
            k as usize
        } else {
            k.rem_euclid(n as i64) as usize
        };
        let i1 = if i0 + 1 == n { 0 } else { i0 + 1 };
        let across = if SEALED && self.sealed[axis] {
            let period = |x: f64| (x / n as f64).floor();
            let own = period(q);
            [f, f + 1.0].map(|node| period(node + shift) != own)
        } else {
            [false; 2]
        };
        Bracket {
            i: [i0, i1],
            f: xi - f,
            across,
        }
    }

    /// The brackets of `p` along each axis on the face lattice (index 0: the
    /// nodes on cell faces normal to the axis) and on the centre lattice (1).
    #[inline(always)]
    fn brackets<const SEALED: bool>(&self, p: DVec3) -> [[Bracket; 2]; 3] {
        let q = (p - self.origin) / self.h;
        std::array::from_fn(|a| {
            [
                self.bracket::<SEALED>(q[a], 0.0, a),
                self.bracket::<SEALED>(q[a], 0.5, a),
            ]
        })
    }

    /// The value of `v` at node (i, j, k) of the brackets `b`, `wall` at a
    /// node across a sealed seam.
    #[inline(always)]
    fn node<T: Copy + Into<f64>, const SEALED: bool>(
        &self,
        v: &[T],
        b: &[Bracket; 3],
        n: [usize; 3],
        wall: f64,
    ) -> f64 {
        if SEALED && (b[0].across[n[0]] || b[1].across[n[1]] || b[2].across[n[2]]) {
            wall
        } else {
            let (nx, ny) = (self.dims[0], self.dims[1]);
            v[(b[2].i[n[2]] * ny + b[1].i[n[1]]) * nx + b[0].i[n[0]]].into()
        }
    }

    /// Trilinear interpolation of `v` between the nodes of `b` (x, y, z),
    /// `wall` at nodes across a sealed seam.
    #[inline(always)]
    fn gather<T: Copy + Into<f64>, const SEALED: bool>(
        &self,
        v: &[T],
        b: [Bracket; 3],
        wall: f64,
    ) -> f64 {
        let [bx, by, bz] = b;
        let mut s = 0.0;
        for (z, wz) in [(0, 1.0 - bz.f), (1, bz.f)] {
            for (y, wy) in [(0, 1.0 - by.f), (1, by.f)] {
                let lo = self.node::<T, SEALED>(v, &b, [0, y, z], wall);
                let hi = self.node::<T, SEALED>(v, &b, [1, y, z], wall);
                s += wz * wy * ((1.0 - bx.f) * lo + bx.f * hi);
            }
        }
        s
    }

    #[inline(always)]
    fn velocity_at<const SEALED: bool>(&self, br: &[[Bracket; 2]; 3]) -> DVec3 {
        DVec3::new(
            self.gather::<_, SEALED>(self.u[0], [br[0][0], br[1][1], br[2][1]], 0.0),
            self.gather::<_, SEALED>(self.u[1], [br[0][1], br[1][0], br[2][1]], 0.0),
            self.gather::<_, SEALED>(self.u[2], [br[0][1], br[1][1], br[2][0]], 0.0),
        )
    }

    /// Whether any seam is sealed: the samplers below dispatch on it once,
    /// so that a view without one pays nothing for them.
    #[inline(always)]
    fn any_sealed(&self) -> bool {
        self.sealed.contains(&true)
    }

    /// Velocity at `p` (m/s).
    #[inline]
    pub fn velocity(&self, p: DVec3) -> DVec3 {
        if self.any_sealed() {
            self.velocity_at::<true>(&self.brackets::<true>(p))
        } else {
            self.velocity_at::<false>(&self.brackets::<false>(p))
        }
    }

    /// Solid fraction at `p`, interpolated from the cell centres.
    #[inline]
    pub fn solid_fraction(&self, p: DVec3) -> f64 {
        if self.any_sealed() {
            self.solid_fraction_at::<true>(&self.brackets::<true>(p))
        } else {
            self.solid_fraction_at::<false>(&self.brackets::<false>(p))
        }
    }

    #[inline(always)]
    fn solid_fraction_at<const SEALED: bool>(&self, br: &[[Bracket; 2]; 3]) -> f64 {
        self.gather::<_, SEALED>(self.solid, [br[0][1], br[1][1], br[2][1]], 1.0)
    }

    /// Gradient of the interpolated solid fraction at `p` (1/m).
    #[cfg(test)]
    fn solid_gradient(&self, p: DVec3) -> DVec3 {
        self.solid_gradient_at::<true>(&self.brackets::<true>(p))
    }

    fn solid_gradient_at<const SEALED: bool>(&self, br: &[[Bracket; 2]; 3]) -> DVec3 {
        let b = [br[0][1], br[1][1], br[2][1]];
        let [bx, by, bz] = b;
        let mut g = DVec3::ZERO;
        for (z, wz, dz) in [(0, 1.0 - bz.f, -1.0), (1, bz.f, 1.0)] {
            for (y, wy, dy) in [(0, 1.0 - by.f, -1.0), (1, by.f, 1.0)] {
                let lo = self.node::<f32, SEALED>(self.solid, &b, [0, y, z], 1.0);
                let hi = self.node::<f32, SEALED>(self.solid, &b, [1, y, z], 1.0);
                g.x += wz * wy * (hi - lo);
                let x_mix = (1.0 - bx.f) * lo + bx.f * hi;
                g.y += wz * dy * x_mix;
                g.z += dz * wy * x_mix;
            }
        }
        g / self.h
    }

    /// Velocity at `p` (m/s) that does not enter the solid: inside the
    /// interpolated solid (solid fraction above ½) the component along the
    /// inward normal −∇φ/|∇φ| is removed, so a path meets the wall's
    /// φ = ½ surface and slides along it. The staggered field vanishes on
    /// the solid velocity faces, which for exact (sphere) walls lie up to a
    /// cell inside the solid: without this a path near a wall drifts into
    /// the solid and stalls there.
    #[inline]
    pub fn velocity_outside_solid(&self, p: DVec3) -> DVec3 {
        if self.any_sealed() {
            self.velocity_outside_solid_in::<true>(p)
        } else {
            self.velocity_outside_solid_in::<false>(p)
        }
    }

    #[inline(always)]
    fn velocity_outside_solid_in<const SEALED: bool>(&self, p: DVec3) -> DVec3 {
        let br = self.brackets::<SEALED>(p);
        let u = self.velocity_at::<SEALED>(&br);
        if self.solid_fraction_at::<SEALED>(&br) <= 0.5 {
            return u;
        }
        let g = self.solid_gradient_at::<SEALED>(&br);
        let norm = g.length();
        if norm == 0.0 {
            return u;
        }
        let inward = u.dot(g) / norm;
        if inward > 0.0 {
            u - inward * g / norm
        } else {
            u
        }
    }

    /// Extent of the grid along each axis (m).
    pub fn extent(&self) -> DVec3 {
        DVec3::new(
            self.dims[0] as f64,
            self.dims[1] as f64,
            self.dims[2] as f64,
        ) * self.h
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A field linear in every coordinate is reproduced exactly by trilinear
    /// interpolation on each staggered lattice (1e-12), away from the periodic
    /// seam; the solid fraction at a cell centre is the cell's own value.
    #[test]
    fn linear_fields_are_interpolated_exactly() {
        let dims = [6, 5, 7];
        let h = 0.1;
        let origin = DVec3::new(-0.2, 0.3, 1.0);
        let len = dims[0] * dims[1] * dims[2];
        let field = |x: DVec3| DVec3::new(1.0 + 2.0 * x.y - x.z, 0.5 * x.x + x.z, -x.x + 3.0 * x.y);
        let mut u: [Vec<f64>; 3] = std::array::from_fn(|_| vec![0.0; len]);
        let mut solid = vec![0.0f32; len];
        for m in 0..len {
            let c = crate::flow::geometry::coords(dims, m);
            for a in 0..3 {
                let mut x = origin + (DVec3::new(c[0] as f64, c[1] as f64, c[2] as f64) + 0.5) * h;
                x[a] -= 0.5 * h;
                u[a][m] = field(x)[a];
            }
            solid[m] = (m % 3) as f32 * 0.5;
        }
        let view = FieldView::new(dims, h, origin, [&u[0], &u[1], &u[2]], &solid).unwrap();
        for p in [
            DVec3::new(0.05, 0.52, 1.3),
            DVec3::new(0.11, 0.61, 1.41),
            DVec3::new(-0.05, 0.55, 1.52),
        ] {
            let err = (view.velocity(p) - field(p)).length();
            assert!(err < 1e-12, "{p}: {err}");
        }
        // The gradient of the solid fraction, by central differences.
        let p = DVec3::new(0.13, 0.57, 1.33);
        let e = 1e-6;
        let fd = DVec3::new(
            view.solid_fraction(p + DVec3::X * e) - view.solid_fraction(p - DVec3::X * e),
            view.solid_fraction(p + DVec3::Y * e) - view.solid_fraction(p - DVec3::Y * e),
            view.solid_fraction(p + DVec3::Z * e) - view.solid_fraction(p - DVec3::Z * e),
        ) / (2.0 * e);
        assert!((view.solid_gradient(p) - fd).length() < 1e-6 * fd.length().max(1.0));
        let m = 2 + dims[0] * (3 + dims[1] * 4);
        let centre = origin + DVec3::new(2.5, 3.5, 4.5) * h;
        assert!((view.solid_fraction(centre) - solid[m] as f64).abs() < 1e-6);
    }

    /// A view with its x- and y-seams sealed reads, everywhere in the box,
    /// what the same field inside a layer of solid cells (velocity zero,
    /// solid fraction one; the grid one cell wider along x and y) reads:
    /// velocity, solid fraction and its gradient to 1e-12.
    #[test]
    fn a_sealed_seam_reads_as_a_layer_of_solid_cells() {
        use crate::flow::geometry::coords;
        use crate::numerics::linear_index;
        let (n, h) = ([5, 4, 6], 0.1);
        let np = [n[0] + 1, n[1] + 1, n[2]];
        let mut rng = crate::rng::Rng::new(21, 0);
        let len = n[0] * n[1] * n[2];
        let mut u: [Vec<f64>; 3] =
            std::array::from_fn(|_| (0..len).map(|_| rng.range(-1.0, 1.0)).collect());
        let solid: Vec<f32> = (0..len).map(|_| rng.range(0.0, 1.0) as f32).collect();
        // The seam faces are walls: zero, as the solver leaves them.
        for (a, u) in u.iter_mut().enumerate().take(2) {
            for (m, u) in u.iter_mut().enumerate() {
                if coords(n, m)[a] == 0 {
                    *u = 0.0;
                }
            }
        }
        let lenp = np[0] * np[1] * np[2];
        let mut up: [Vec<f64>; 3] = std::array::from_fn(|_| vec![0.0; lenp]);
        let mut solidp = vec![1.0f32; lenp];
        for m in 0..len {
            let c = coords(n, m);
            let q = linear_index(np, [c[0] + 1, c[1] + 1, c[2]]);
            solidp[q] = solid[m];
            for a in 0..3 {
                up[a][q] = u[a][m];
            }
        }
        let sealed = FieldView::new(n, h, DVec3::ZERO, [&u[0], &u[1], &u[2]], &solid)
            .unwrap()
            .with_sealed([true, true, false]);
        let origin = DVec3::new(-h, -h, 0.0);
        let layer = FieldView::new(np, h, origin, [&up[0], &up[1], &up[2]], &solidp).unwrap();
        for _ in 0..2000 {
            let p = DVec3::new(
                rng.range(0.0, n[0] as f64 * h),
                rng.range(0.0, n[1] as f64 * h),
                rng.range(-0.5, 1.5) * n[2] as f64 * h,
            );
            let du = (sealed.velocity(p) - layer.velocity(p)).length();
            let ds = (sealed.solid_fraction(p) - layer.solid_fraction(p)).abs();
            let dg = (sealed.solid_gradient(p) - layer.solid_gradient(p)).length();
            assert!(
                du < 1e-12 && ds < 1e-12 && dg < 1e-10,
                "{p}: {du} {ds} {dg}"
            );
        }
    }
}
