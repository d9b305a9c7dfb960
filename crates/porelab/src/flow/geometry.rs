//! Where the walls are, seen from the velocity faces of the MAC grid.
//!
//! Every face carries a signed distance d to the nearest solid surface (m;
//! positive in the fluid). A face with d ≤ 0 is solid: its velocity is the
//! solid's, zero (Kalthoff, Schwarzer & Herrmann 1997, as in SIMSOLS). A fluid
//! face whose stencil neighbour across direction ±e_b is solid sees the wall on
//! the grid line at the fraction θ = d₁ / (d₁ − d₂) of the way, d₁ > 0 its own
//! and d₂ ≤ 0 the neighbour's distance (linear interpolation of d: second order
//! for smooth walls). In the viscous stencil the neighbour is replaced by the
//! ghost value that puts u = 0 on the wall, u_g = u (θ − 1)/θ, so the stencil
//! loses the neighbour and gains −u/θ: the *wall term* Σ 1/θ over the solid
//! neighbours adds to the diagonal. It changes the diagonal only, so the viscous
//! operator stays symmetric.
//!
//! Distances come from the exact geometry (union of spheres, a cylindrical
//! mould: [`face_distances_spheres`]) or, for an image, from the solid fraction
//! φ of the face's two cells, d = (½ − φ_face) h ([`face_distances_image`]): a
//! wall between a pore and a solid voxel then lies on the voxel boundary.
//! θ is bounded below by [`THETA_MIN`] (a wall closer than a tenth of a cell is
//! moved to a tenth), which bounds the wall term by 10 per neighbour.
//!
//! An axis may be *sealed*: a wall lies on its periodic seam (the plane of
//! its faces 0), so that a sample can fill the grid up to its sealed sides
//! without a layer of solid cells around it. The seam faces normal to the
//! axis are solid, and a face beside the seam sees the wall at h/2 (θ = ½,
//! as a solid voxel beyond it would give); no stencil couples across it.

use crate::voxel::VoxelGrid;
use glam::DVec3;
use rayon::prelude::*;

/// Smallest wall fraction θ used in the ghost extrapolation.
pub const THETA_MIN: f64 = 0.1;

/// Face classification of a periodic grid.
#[derive(Clone, Debug)]
pub struct FaceGeometry {
    /// Cells along x, y, z.
    pub dims: [usize; 3],
    /// Cell edge (m).
    pub h: f64,
    /// Diagonal of the viscous stencil of every face of each velocity
    /// component (face a of cell c lies between c − e_a and c), in units of
    /// 1/h²: the number of fluid neighbours plus the wall term Σ 1/θ (the
    /// solid neighbours' share), ≥ 6 on a fluid face; 0 on a solid face,
    /// which is how solid faces are told ([`Self::is_solid`]).
    pub diagonal: [Vec<f32>; 3],
    /// The axes whose periodic seam is a wall (the module's doc).
    pub sealed: [bool; 3],
}

pub use crate::numerics::coords;

/// Whether a face with viscous diagonal `d` ([`FaceGeometry::diagonal`]) is
/// solid.
#[inline(always)]
pub fn is_solid_face(d: f32) -> bool {
    d == 0.0
}
use crate::numerics::linear_index;

/// Lower neighbour of cell `m` (coordinates `c`) along axis `a`, periodic.
#[inline]
pub fn down(n: [usize; 3], c: [usize; 3], a: usize) -> usize {
    let mut q = c;
    q[a] = if c[a] == 0 { n[a] - 1 } else { c[a] - 1 };
    linear_index(n, q)
}

/// Upper neighbour of cell `c` along axis `a`, periodic.
#[inline]
pub fn up(n: [usize; 3], c: [usize; 3], a: usize) -> usize {
    let mut q = c;
    q[a] = if c[a] + 1 == n[a] { 0 } else { c[a] + 1 };
    linear_index(n, q)
}

/// Cell-centred velocity of cell `m` from the face velocities `u` (a face
/// indexed like the cell on its upper side): the mean of its two faces per
/// axis, the upper one wrapped (on a bounded axis the wrapped face 0 is the
/// wall, whose velocity is 0).
#[inline]
pub fn cell_velocity(dims: [usize; 3], u: &[Vec<f64>; 3], m: usize) -> [f64; 3] {
    let c = coords(dims, m);
    std::array::from_fn(|a| 0.5 * (u[a][m] + u[a][up(dims, c, a)]))
}

impl FaceGeometry {
    /// Classifies the faces from their signed distances `d` (m).
    pub fn from_distances(dims: [usize; 3], h: f64, d: &[Vec<f32>; 3]) -> Self {
        Self::from_distances_sealed(dims, h, d, [false; 3])
    }

    /// [`Self::from_distances`] with walls on the seams of the `sealed` axes.
    pub fn from_distances_sealed(
        dims: [usize; 3],
        h: f64,
        d: &[Vec<f32>; 3],
        sealed: [bool; 3],
    ) -> Self {
        Self::with_wall_terms(dims, h, d, sealed, |_, _, _, theta| 1.0 / theta)
    }

    /// Faces from their distances `d`, the wall term of a fluid face a of
    /// cell m summed over its solid stencil neighbours q (across axis b) as
    /// `term(a, b, q, θ)`, θ the interpolated wall fraction; the `sealed`
    /// axes have a wall on their seam (a seam face normal to the axis is
    /// solid at d = 0, a neighbour across the seam is a wall at d = −h/2).
    pub(crate) fn with_wall_terms(
        dims: [usize; 3],
        h: f64,
        d: &[Vec<f32>; 3],
        sealed: [bool; 3],
        term: impl Fn(usize, usize, usize, f64) -> f64 + Sync,
    ) -> Self {
        let len = dims[0] * dims[1] * dims[2];
        for a in 0..3 {
            assert!(
                !sealed[a] || dims[a] >= 2,
                "a sealed axis of {} cells",
                dims[a]
            );
        }
        let solid: [Vec<bool>; 3] = std::array::from_fn(|a| {
            d[a].par_iter()
                .enumerate()
                .map(|(m, &x)| x <= 0.0 || (sealed[a] && coords(dims, m)[a] == 0))
                .collect()
        });
        let diagonal = std::array::from_fn(|a| {
            (0..len)
                .into_par_iter()
                .map(|m| {
                    if solid[a][m] {
                        return 0.0;
                    }
                    let c = coords(dims, m);
                    let d1 = d[a][m] as f64;
                    let (mut w, mut fluid) = (0.0, 0u8);
                    for b in 0..3 {
                        // Whether the neighbour below, and above, is across
                        // the seam; and whether it is the seam face itself.
                        let across = [c[b] == 0, c[b] + 1 == dims[b]];
                        let on_seam = [c[b] == 1, c[b] + 1 == dims[b]];
                        let nbs = [down(dims, c, b), up(dims, c, b)];
                        for (s, q) in nbs.into_iter().enumerate() {
                            // Across a sealed seam the neighbour is the wall on
                            // it; along a sealed axis the seam face is a wall at
                            // the node (d = 0).
                            let d2 = if sealed[b] && a != b && across[s] {
                                -0.5 * h
                            } else if sealed[b] && a == b && on_seam[s] {
                                0.0
                            } else if solid[a][q] {
                                d[a][q] as f64
                            } else {
                                fluid += 1;
                                continue;
                            };
                            let theta = (d1 / (d1 - d2)).clamp(THETA_MIN, 1.0);
                            w += term(a, b, q, theta);
                        }
                    }
                    f32::from(fluid) + w as f32
                })
                .collect()
        });
        FaceGeometry {
            dims,
            h,
            diagonal,
            sealed,
        }
    }

    /// Faces of an image: d = (½ − φ_face) h from the mean solid fraction of the
    /// two cells beside the face.
    pub fn from_image(grid: &VoxelGrid) -> Self {
        Self::from_image_sealed(grid, [false; 3])
    }

    /// [`Self::from_image`] with walls on the seams of the `sealed` axes.
    pub fn from_image_sealed(grid: &VoxelGrid, sealed: [bool; 3]) -> Self {
        let d = face_distances_image(grid);
        Self::from_distances_sealed(grid.dims, grid.voxel_size, &d, sealed)
    }

    /// Number of cells.
    pub fn len(&self) -> usize {
        self.diagonal[0].len()
    }

    /// True for a grid without cells.
    pub fn is_empty(&self) -> bool {
        self.diagonal[0].is_empty()
    }

    /// Whether face `a` of cell `m` is solid (its velocity is zero).
    #[inline(always)]
    pub fn is_solid(&self, a: usize, m: usize) -> bool {
        is_solid_face(self.diagonal[a][m])
    }

    /// Whether the fluid faces connect the grid to itself across the periodic seam
    /// of `axis`: a path of fluid faces that winds once around the box, i.e. a flow
    /// path from inlet to outlet. Flood fill that records how often each cell's
    /// path crossed the seam; reaching a cell again with another count closes a
    /// winding loop.
    pub fn percolates(&self, axis: usize) -> bool {
        let n = self.dims;
        let mut winding = vec![i32::MIN; self.len()];
        let mut stack = Vec::new();
        for start in 0..self.len() {
            // Start only from cells with a fluid face along the axis.
            if winding[start] != i32::MIN || self.is_solid(axis, start) {
                continue;
            }
            winding[start] = 0;
            stack.push(start);
            while let Some(m) = stack.pop() {
                let c = coords(n, m);
                let w = winding[m];
                for b in 0..3 {
                    // Lower face of m (own index) and upper face (the upper cell's).
                    let lo = down(n, c, b);
                    let hi = up(n, c, b);
                    for (q, face, step) in [(lo, m, -1), (hi, hi, 1)] {
                        if self.is_solid(b, face) {
                            continue;
                        }
                        let crosses = b == axis
                            && ((step == 1 && c[b] + 1 == n[b]) || (step == -1 && c[b] == 0));
                        let wq = w + if crosses { step } else { 0 };
                        if winding[q] == i32::MIN {
                            winding[q] = wq;
                            stack.push(q);
                        } else if winding[q] != wq {
                            return true;
                        }
                    }
                }
            }
        }
        false
    }
}

/// Centre of face `a` of cell `c` relative to the grid origin (m).
#[inline]
pub fn face_centre(c: [usize; 3], a: usize, h: f64) -> DVec3 {
    let mut x = DVec3::new(
        (c[0] as f64 + 0.5) * h,
        (c[1] as f64 + 0.5) * h,
        (c[2] as f64 + 0.5) * h,
    );
    x[a] -= 0.5 * h;
    x
}

/// Face distances of an image from its solid fractions, d = (½ − φ_face) h.
pub fn face_distances_image(grid: &VoxelGrid) -> [Vec<f32>; 3] {
    let n = grid.dims;
    let h = grid.voxel_size as f32;
    std::array::from_fn(|a| {
        (0..grid.len())
            .into_par_iter()
            .map(|m| {
                let q = down(n, coords(n, m), a);
                (0.5 - 0.5 * (grid.solid[m] + grid.solid[q])) * h
            })
            .collect()
    })
}

/// Face distances of a binary image (solid where the solid fraction is at
/// least ½) from its smooth signed distance
/// ([`crate::voxel::distance::signed_distance`], the grid periodic): the mean
/// of the face's two cells. Measured, it does not beat the staircase in
/// narrow throats (docs/findings.md, the throat study), so no image rule
/// uses it yet.
pub fn face_distances_smooth(grid: &VoxelGrid) -> [Vec<f32>; 3] {
    let n = grid.dims;
    let s = crate::voxel::distance::signed_distance(grid, [true; 3]);
    std::array::from_fn(|a| {
        (0..grid.len())
            .into_par_iter()
            .map(|m| 0.5 * (s[m] + s[down(n, coords(n, m), a)]))
            .collect()
    })
}

/// How an image's voxels are read, and with them where its walls lie. Both
/// rules end in [`FaceGeometry::from_image`], d = (½ − φ_face) h; they differ
/// in φ.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ImageWalls {
    /// The image is binary (0 pore, anything else solid, φ = 0 or 1): each
    /// wall lies on a voxel boundary.
    #[default]
    Staircase,
    /// Grey levels are solid fractions (an 8-bit value v is v/255 solid, a
    /// 16-bit one v/65535, a float one itself: a partial-volume image), and
    /// the walls lie inside the voxels.
    PartialVolume,
}

/// A cylindrical wall around the fluid: axis parallel to z through `centre`
/// (x, y relative to the grid origin, m), radius `radius_m`; outside is solid.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Cylinder {
    /// Axis position (x, y) relative to the grid origin (m).
    pub centre: [f64; 2],
    /// Inner radius (m).
    pub radius_m: f64,
}

/// Exact signed distances of the faces of a `dims` grid of spacing `h` (origin
/// `origin`) to the union of spheres (`pos`, `radii`, m) and, optionally, a
/// cylindrical mould. Periodic axes wrap the spheres. Only distances within two
/// cells of a surface are exact; farther faces get at least 2h.
pub fn face_distances_spheres(
    dims: [usize; 3],
    h: f64,
    origin: DVec3,
    pos: &[DVec3],
    radii: &[f64],
    periodic: [bool; 3],
    mould: Option<Cylinder>,
) -> [Vec<f32>; 3] {
    let n = dims;
    let margin = 2.0 * h;
    let len_box = DVec3::new(n[0] as f64 * h, n[1] as f64 * h, n[2] as f64 * h);
    // Spheres (with periodic images) whose reach r + margin touches each z-plane.
    let mut by_plane: Vec<Vec<(DVec3, f64)>> = vec![Vec::new(); n[2]];
    for (&c, &r) in pos.iter().zip(radii) {
        let images = crate::voxel::periodic_images(c - origin, r + margin, len_box, periodic);
        for q in images {
            let k0 = ((q.z - r - margin) / h).floor().max(0.0) as usize;
            let k1 = ((q.z + r + margin) / h).ceil().min(n[2] as f64) as usize;
            for plane in by_plane.iter_mut().take(k1).skip(k0) {
                plane.push((q, r));
            }
        }
    }
    let plane_len = n[0] * n[1];
    let far = (2.0 * h) as f32;
    std::array::from_fn(|a| {
        let mut d = vec![far; n[0] * n[1] * n[2]];
        d.par_chunks_mut(plane_len)
            .enumerate()
            .for_each(|(k, out)| {
                if let Some(cyl) = mould {
                    for j in 0..n[1] {
                        for i in 0..n[0] {
                            let x = face_centre([i, j, k], a, h);
                            let rho = (x.x - cyl.centre[0]).hypot(x.y - cyl.centre[1]);
                            out[i + n[0] * j] = out[i + n[0] * j].min((cyl.radius_m - rho) as f32);
                        }
                    }
                }
                for &(c, r) in &by_plane[k] {
                    let reach = r + margin;
                    let lo = |x: f64| ((x - reach) / h - 1.0).floor().max(0.0) as usize;
                    let hi = |x: f64, m: usize| (((x + reach) / h + 1.0).ceil() as usize).min(m);
                    for j in lo(c.y)..hi(c.y, n[1]) {
                        for i in lo(c.x)..hi(c.x, n[0]) {
                            let x = face_centre([i, j, k], a, h);
                            let s = (x.distance(c) - r) as f32;
                            let o = &mut out[i + n[0] * j];
                            *o = o.min(s);
                        }
                    }
                }
            });
        d
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A random binary image with its x and y seams sealed has, face for
    /// face, the diagonal of the same image inside a layer of solid voxels
    /// (one before it along x and y, the periodic grid one cell wider):
    /// the seam faces are solid, the faces beside the seam see the wall
    /// at h/2, and none couples across.
    #[test]
    fn a_sealed_seam_is_a_layer_of_solid_voxels() {
        let mut rng = crate::rng::Rng::new(3, 1);
        let n = [7, 6, 5];
        let h = 0.1;
        let mut image = VoxelGrid::new(n, h, DVec3::ZERO);
        for s in &mut image.solid {
            *s = f32::from(u8::from(rng.range(0.0, 1.0) < 0.3));
        }
        let sealed = FaceGeometry::from_image_sealed(&image, [true, true, false]);
        assert_eq!(sealed.sealed, [true, true, false]);
        let np = [n[0] + 1, n[1] + 1, n[2]];
        let mut padded = VoxelGrid::new(np, h, DVec3::ZERO);
        for m in 0..padded.len() {
            let c = coords(np, m);
            padded.solid[m] = if c[0] == 0 || c[1] == 0 {
                1.0
            } else {
                image.solid[image.index(c[0] - 1, c[1] - 1, c[2])]
            };
        }
        let layer = FaceGeometry::from_image(&padded);
        for a in 0..3 {
            for m in 0..image.len() {
                let c = coords(n, m);
                let q = linear_index(np, [c[0] + 1, c[1] + 1, c[2]]);
                assert_eq!(
                    sealed.diagonal[a][m], layer.diagonal[a][q],
                    "face {a} of cell {c:?}"
                );
            }
            let seam = (0..image.len()).filter(|&m| a < 2 && coords(n, m)[a] == 0);
            assert!(
                seam.clone().all(|m| sealed.is_solid(a, m)),
                "seam faces {a}"
            );
        }
    }

    /// A grid-aligned solid slab in an image: faces in the pore see the wall on the
    /// voxel boundary (θ = ½, wall term 2), faces normal to the wall on the
    /// boundary are solid.
    #[test]
    fn image_walls_lie_on_voxel_boundaries() {
        let mut g = VoxelGrid::new([4, 4, 8], 1.0, DVec3::ZERO);
        for m in 0..16 {
            g.solid[m] = 1.0; // z-plane 0
        }
        let f = FaceGeometry::from_image(&g);
        let m1 = g.index(1, 1, 1);
        assert!(!f.is_solid(0, m1) && f.is_solid(2, m1));
        // Five fluid neighbours and the wall term 2 of the slab below.
        assert!(
            (f.diagonal[0][m1] - 7.0).abs() < 1e-6,
            "{}",
            f.diagonal[0][m1]
        );
        assert_eq!(f.diagonal[0][g.index(1, 1, 3)], 6.0);
    }

    /// A sphere's faces: solid exactly where the face centre is inside.
    #[test]
    fn sphere_distances_are_exact_near_the_surface() {
        let c = DVec3::new(8.3, 7.9, 8.1);
        let d = face_distances_spheres([16; 3], 1.0, DVec3::ZERO, &[c], &[4.0], [false; 3], None);
        for (a, da) in d.iter().enumerate() {
            for (m, &dm) in da.iter().enumerate() {
                let x = face_centre(coords([16; 3], m), a, 1.0);
                let exact = x.distance(c) - 4.0;
                if exact < 2.0 {
                    assert!((dm as f64 - exact).abs() < 1e-5);
                } else {
                    assert!(dm >= 2.0 - 1e-6);
                }
            }
        }
    }

    /// A closed pore does not percolate; a channel along z does, not along x.
    #[test]
    fn percolation_needs_a_winding_path() {
        let mut g = VoxelGrid::new([6, 6, 6], 1.0, DVec3::ZERO);
        g.solid.iter_mut().for_each(|s| *s = 1.0);
        let m = g.index(2, 2, 2);
        g.solid[m] = 0.0;
        assert!(!FaceGeometry::from_image(&g).percolates(2));
        for k in 0..6 {
            let m = g.index(2, 2, k);
            g.solid[m] = 0.0;
        }
        let f = FaceGeometry::from_image(&g);
        assert!(f.percolates(2));
        assert!(!f.percolates(0));
    }
}
