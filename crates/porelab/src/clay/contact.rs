//! Mechanical contact between 2D platelets.
//!
//! For contact detection a platelet of length l and thickness t is the set of
//! points within t/2 of its midline (a 2D capsule): two platelets touch when
//! their midlines come closer than t, with overlap δ = t − distance along the
//! line joining the closest points. Parallel overlapping platelets have a whole
//! interval of closest points; the contact point is then the middle of the
//! overlap, so a stack carries no spurious torque.

use super::interaction::Platelet;
use glam::DVec2;

/// A contact between platelets A and B.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Contact {
    /// Unit normal from A to B.
    pub normal: DVec2,
    /// Overlap δ = t − distance (m), > 0.
    pub overlap: f64,
    /// Contact point, midway between the closest midline points (m).
    pub point: DVec2,
}

/// Ends of a platelet's midline.
pub fn ends(p: &Platelet) -> (DVec2, DVec2) {
    let h = 0.5 * p.length * p.axis();
    (p.centre - h, p.centre + h)
}

/// Closest points of segments [a0, a1] and [b0, b1]; for parallel segments
/// whose projections overlap, the middle of the overlap.
pub fn closest_points(a0: DVec2, a1: DVec2, b0: DVec2, b1: DVec2) -> (DVec2, DVec2) {
    let (da, db) = (a1 - a0, b1 - b0);
    let (la2, lb2) = (da.length_squared(), db.length_squared());
    let cross = da.perp_dot(db);
    if cross.abs() <= 1e-12 * (la2 * lb2).sqrt() {
        // Parallel: project B's ends on A.
        let t0 = (b0 - a0).dot(da) / la2;
        let t1 = (b1 - a0).dot(da) / la2;
        let (lo, hi) = (t0.min(t1).max(0.0), t0.max(t1).min(1.0));
        if lo <= hi {
            let pa = a0 + 0.5 * (lo + hi) * da;
            let s = ((pa - b0).dot(db) / lb2).clamp(0.0, 1.0);
            return (pa, b0 + s * db);
        }
    }
    // General case: the minimum over the four end-to-segment distances, unless
    // the segments cross.
    let r = b0 - a0;
    if cross.abs() > 0.0 {
        let s = r.perp_dot(db) / cross;
        let u = r.perp_dot(da) / cross;
        if (0.0..=1.0).contains(&s) && (0.0..=1.0).contains(&u) {
            let p = a0 + s * da;
            return (p, p);
        }
    }
    let on =
        |p: DVec2, q0: DVec2, d: DVec2, l2: f64| q0 + ((p - q0).dot(d) / l2).clamp(0.0, 1.0) * d;
    let candidates = [
        (a0, on(a0, b0, db, lb2)),
        (a1, on(a1, b0, db, lb2)),
        (on(b0, a0, da, la2), b0),
        (on(b1, a0, da, la2), b1),
    ];
    *candidates
        .iter()
        .min_by(|x, y| {
            x.0.distance_squared(x.1)
                .total_cmp(&y.0.distance_squared(y.1))
        })
        .expect("four candidates")
}

/// The contact of A and B (thickness `t`), if their capsules overlap.
pub fn capsule_contact(a: &Platelet, b: &Platelet, t: f64) -> Option<Contact> {
    let (a0, a1) = ends(a);
    let (b0, b1) = ends(b);
    let (pa, pb) = closest_points(a0, a1, b0, b1);
    let d = pb - pa;
    let dist = d.length();
    if dist >= t {
        return None;
    }
    let normal = if dist > 1e-12 * t {
        d / dist
    } else {
        // Crossing midlines: push along A's normal, toward B's centre.
        let n = a.axis().perp();
        if n.dot(b.centre - a.centre) >= 0.0 {
            n
        } else {
            -n
        }
    };
    Some(Contact {
        normal,
        overlap: t - dist,
        point: 0.5 * (pa + pb),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn plate(x: f64, y: f64, deg: f64, l: f64) -> Platelet {
        Platelet {
            centre: DVec2::new(x, y),
            angle: deg.to_radians(),
            length: l,
        }
    }

    #[test]
    fn parallel_stack_touches_at_the_middle_of_the_overlap() {
        let a = plate(0.0, 0.0, 0.0, 10.0);
        let b = plate(4.0, 0.9, 0.0, 10.0);
        let c = capsule_contact(&a, &b, 1.0).unwrap();
        assert!((c.overlap - 0.1).abs() < 1e-12);
        assert!((c.normal - DVec2::Y).length() < 1e-12);
        // Overlap of the projections: x from −1 to 5; middle 2.
        assert!(
            (c.point - DVec2::new(2.0, 0.45)).length() < 1e-12,
            "{:?}",
            c.point
        );
    }

    #[test]
    fn end_on_side_and_separated_pairs() {
        let a = plate(0.0, 0.0, 0.0, 10.0);
        // B vertical, its lower end 0.8 above A's midline at x = 2.
        let b = plate(2.0, 5.8, 90.0, 10.0);
        let c = capsule_contact(&a, &b, 1.0).unwrap();
        assert!((c.overlap - 0.2).abs() < 1e-12);
        assert!((c.normal - DVec2::Y).length() < 1e-12);
        assert!((c.point - DVec2::new(2.0, 0.4)).length() < 1e-12);
        assert!(capsule_contact(&a, &plate(2.0, 6.1, 90.0, 10.0), 1.0).is_none());
        // Crossing midlines: pushed apart along A's normal, toward B.
        let x = capsule_contact(&a, &plate(0.0, 0.5, 30.0, 4.0), 1.0).unwrap();
        assert!((x.normal - DVec2::Y).length() < 1e-12 && (x.overlap - 1.0).abs() < 1e-12);
    }
}
