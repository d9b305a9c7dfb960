//! Random non-overlapping placement of spheres in a cylindrical or a
//! rectangular slab (random sequential addition, largest sphere first), the
//! starting arrangement of a deposition layer, a poured bed or a suspension.

use crate::error::{Error, Result};
use crate::rng::Rng;
use glam::DVec3;

/// Attempts per sphere before the slab is declared too full.
const ATTEMPTS: usize = 2000;

/// The horizontal cross-section of a slab: a mould's disc about the z axis or
/// a box's rectangle from the origin.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Footprint {
    /// The disc of this radius (m) about the z axis.
    Disc(f64),
    /// The rectangle [0, Lx] × [0, Ly] (m).
    Rect([f64; 2]),
}

impl Footprint {
    /// Lower corner and edges of the bounding rectangle (m).
    fn bounds(&self) -> ([f64; 2], [f64; 2]) {
        match *self {
            Footprint::Disc(r) => ([-r, -r], [2.0 * r, 2.0 * r]),
            Footprint::Rect(size) => ([0.0, 0.0], size),
        }
    }

    /// A uniform random centre for a sphere of radius `r` kept `gap` (m)
    /// from the sides; `None` if the sphere does not fit.
    fn sample(&self, r: f64, gap: f64, rng: &mut Rng) -> Option<[f64; 2]> {
        match *self {
            Footprint::Disc(radius) => {
                let reach = radius - r - gap;
                (reach > 0.0).then(|| {
                    let rho = reach * rng.uniform().sqrt();
                    let phi = std::f64::consts::TAU * rng.uniform();
                    [rho * phi.cos(), rho * phi.sin()]
                })
            }
            Footprint::Rect([lx, ly]) => {
                let m = r + gap;
                (lx > 2.0 * m && ly > 2.0 * m).then(|| [rng.range(m, lx - m), rng.range(m, ly - m)])
            }
        }
    }
}

/// Places spheres of radii `radii` (m) at random inside the cylinder of radius
/// `cylinder_radius` about the z axis, between heights `z0` and `z0 + height`,
/// keeping a clearance `gap` (m) between spheres and from the wall. Returns the
/// centres in the order of `radii`, or an error if the slab is too small.
pub fn place_in_cylinder_slab(
    radii: &[f64],
    cylinder_radius: f64,
    z0: f64,
    height: f64,
    gap: f64,
    rng: &mut Rng,
) -> Result<Vec<DVec3>> {
    place_in_slab(
        radii,
        Footprint::Disc(cylinder_radius),
        z0,
        height,
        gap,
        rng,
    )
}

/// Places spheres of radii `radii` (m) at random in the slab of cross-section
/// `footprint` between heights `z0` and `z0 + height` (random sequential
/// addition, largest first), keeping a clearance `gap` (m) between spheres
/// and from the sides. Returns the centres in the order of `radii`, or an
/// error if the slab is too small.
pub fn place_in_slab(
    radii: &[f64],
    footprint: Footprint,
    z0: f64,
    height: f64,
    gap: f64,
    rng: &mut Rng,
) -> Result<Vec<DVec3>> {
    let r_max = radii.iter().cloned().fold(0.0, f64::max);
    let cell = 2.0 * r_max + gap;
    let (origin, edge) = footprint.bounds();
    let [nx, ny] = edge.map(|l| (l / cell).ceil() as usize + 1);
    let nz = (height / cell).ceil() as usize + 1;
    let mut grid: Vec<Vec<u32>> = vec![Vec::new(); nx * ny * nz];
    let key = |p: DVec3| -> [usize; 3] {
        [
            (((p.x - origin[0]) / cell) as usize).min(nx - 1),
            (((p.y - origin[1]) / cell) as usize).min(ny - 1),
            (((p.z - z0) / cell).max(0.0) as usize).min(nz - 1),
        ]
    };
    let mut order: Vec<usize> = (0..radii.len()).collect();
    order.sort_by(|&a, &b| radii[b].total_cmp(&radii[a]).then(a.cmp(&b)));
    let mut pos = vec![DVec3::ZERO; radii.len()];
    let too_small = |r: f64| {
        Error::invalid(
            "mould",
            match footprint {
                Footprint::Disc(radius) => format!("radius {radius} m, slab height {height} m"),
                Footprint::Rect([lx, ly]) => format!("{lx} × {ly} m, slab height {height} m"),
            },
            &format!("too small for a sphere of radius {r} m"),
        )
    };
    for &k in &order {
        let r = radii[k];
        if height < 2.0 * r + 2.0 * gap {
            return Err(too_small(r));
        }
        let mut placed = false;
        for _ in 0..ATTEMPTS {
            let [x, y] = footprint.sample(r, gap, rng).ok_or_else(|| too_small(r))?;
            let z = rng.range(z0 + r + gap, z0 + height - r - gap);
            let p = DVec3::new(x, y, z);
            let c = key(p);
            let mut free = true;
            'search: for cz in c[2].saturating_sub(1)..=(c[2] + 1).min(nz - 1) {
                for cy in c[1].saturating_sub(1)..=(c[1] + 1).min(ny - 1) {
                    for cx in c[0].saturating_sub(1)..=(c[0] + 1).min(nx - 1) {
                        for &o in &grid[cx + nx * (cy + ny * cz)] {
                            let o = o as usize;
                            let min = r + radii[o] + gap;
                            if p.distance_squared(pos[o]) < min * min {
                                free = false;
                                break 'search;
                            }
                        }
                    }
                }
            }
            if free {
                pos[k] = p;
                grid[c[0] + nx * (c[1] + ny * c[2])].push(k as u32);
                placed = true;
                break;
            }
        }
        if !placed {
            return Err(Error::Procedure(format!(
                "could not place {} spheres in a slab {height} m high: it is too full",
                radii.len()
            )));
        }
    }
    Ok(pos)
}

/// Places the spheres, growing the slab by 25 % until they fit.
pub fn place_growing(
    radii: &[f64],
    cylinder_radius: f64,
    z0: f64,
    height: f64,
    gap: f64,
    rng: &mut Rng,
) -> Result<(Vec<DVec3>, f64)> {
    let mut h = height;
    for _ in 0..40 {
        match place_in_cylinder_slab(radii, cylinder_radius, z0, h, gap, rng) {
            Ok(p) => return Ok((p, h)),
            Err(Error::Procedure(_)) => h *= 1.25,
            Err(e) => return Err(e),
        }
    }
    Err(Error::Procedure(
        "random placement failed: the slab never became large enough".into(),
    ))
}

/// Random sequential addition of `count` equal spheres of radius `radius` (m) in
/// the periodic cube of edge `edge` (m): each sphere takes the first of up to
/// 2000 uniform trial positions that overlaps no earlier sphere (minimum image).
/// RSA jams near a solid fraction of 0.38; fails beyond what fits.
pub fn place_periodic_cube(
    count: usize,
    radius: f64,
    edge: f64,
    rng: &mut Rng,
) -> Result<Vec<DVec3>> {
    crate::error::require_positive("radius", radius)?;
    crate::error::require_positive("edge", edge)?;
    let cells = ((edge / (2.0 * radius)).floor() as usize).max(1);
    let cell = edge / cells as f64;
    let mut grid: Vec<Vec<u32>> = vec![Vec::new(); cells * cells * cells];
    let key = |x: f64| ((x / cell) as usize).min(cells - 1);
    let mut pos: Vec<DVec3> = Vec::with_capacity(count);
    let min2 = 4.0 * radius * radius;
    for _ in 0..count {
        let mut placed = false;
        for _ in 0..ATTEMPTS {
            let p = DVec3::new(rng.uniform(), rng.uniform(), rng.uniform()) * edge;
            let c = [key(p.x), key(p.y), key(p.z)];
            let reach = if cells < 3 { 0..cells as isize } else { -1..2 };
            let mut free = true;
            'search: for dz in reach.clone() {
                for dy in reach.clone() {
                    for dx in reach.clone() {
                        let w = |c: usize, d: isize| {
                            if cells < 3 {
                                d as usize
                            } else {
                                (c as isize + d).rem_euclid(cells as isize) as usize
                            }
                        };
                        let g = w(c[0], dx) + cells * (w(c[1], dy) + cells * w(c[2], dz));
                        for &o in &grid[g] {
                            let mut d = p - pos[o as usize];
                            d -= (d / edge).round() * edge;
                            if d.length_squared() < min2 {
                                free = false;
                                break 'search;
                            }
                        }
                    }
                }
            }
            if free {
                grid[c[0] + cells * (c[1] + cells * c[2])].push(pos.len() as u32);
                pos.push(p);
                placed = true;
                break;
            }
        }
        if !placed {
            return Err(Error::Procedure(format!(
                "random sequential addition jammed after {} of {count} spheres",
                pos.len()
            )));
        }
    }
    Ok(pos)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn spheres_placed_in_a_box_do_not_overlap_and_keep_the_gap_to_the_sides() {
        let mut rng = Rng::new(5, 0);
        let radii: Vec<f64> = (0..300).map(|_| rng.range(0.9, 1.1)).collect();
        let (size, gap) = ([16.0, 12.0], 0.05);
        let p = place_in_slab(&radii, Footprint::Rect(size), 2.0, 30.0, gap, &mut rng).unwrap();
        for i in 0..p.len() {
            let r = radii[i] + gap;
            assert!(p[i].x >= r && p[i].x <= size[0] - r, "{}", p[i]);
            assert!(p[i].y >= r && p[i].y <= size[1] - r, "{}", p[i]);
            assert!(p[i].z >= 2.0 + r && p[i].z <= 32.0 - r, "{}", p[i]);
            for j in 0..i {
                assert!(p[i].distance(p[j]) >= radii[i] + radii[j] + gap);
            }
        }
        let tight = place_in_slab(
            &[1.0],
            Footprint::Rect([2.05, 9.0]),
            0.0,
            9.0,
            gap,
            &mut rng,
        );
        assert!(tight.unwrap_err().to_string().contains("too small"));
    }

    #[test]
    fn placed_spheres_do_not_overlap_and_stay_inside() {
        let mut rng = Rng::new(4, 0);
        let radii: Vec<f64> = (0..800).map(|_| rng.range(0.3, 1.0)).collect();
        let (p, h) = place_growing(&radii, 12.0, 5.0, 10.0, 0.01, &mut rng).unwrap();
        for i in 0..p.len() {
            assert!((p[i].x.hypot(p[i].y)) + radii[i] <= 12.0);
            assert!(p[i].z - radii[i] >= 5.0 && p[i].z + radii[i] <= 5.0 + h);
            for j in 0..i {
                assert!(p[i].distance(p[j]) >= radii[i] + radii[j]);
            }
        }
    }
}
