//! Mechanical contact between 2D platelets.
//!
//! For contact detection a platelet of length l and thickness t is the set of
//! points within t/2 of its midline (a 2D capsule): two platelets touch when
//! their midlines come closer than t, with overlap δ = t − distance along the
//! line joining the closest points.
//!
//! A single contact point is not smooth for platelets lying on each other:
//! as their relative angle passes zero the closest point jumps from one end
//! of the overlap to the other, the torque jumps with it, and a loaded stack
//! rocks for ever under a minimiser. [`capsule_contacts`] therefore puts half
//! a contact at each end of the overlap (of B's projection on A, or of A's on
//! B where the first is empty): for a parallel pair the two halves carry the
//! load and resist rotation, for an end-on contact both sit at the same point
//! and make one whole contact, and for inclined pairs only the end at the
//! vertex touches.

use super::interaction::Platelet;
use glam::DVec2;

/// A contact between platelets A and B.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Contact {
    /// Share of the contact stiffness (1, or ½ at an end of an overlap).
    pub weight: f64,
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
        weight: 1.0,
        normal,
        overlap: t - dist,
        point: 0.5 * (pa + pb),
    })
}

/// The contacts of A and B (thickness `t`): half a contact at each end of the
/// overlap where the capsules overlap there; one whole contact where the
/// midlines cross.
pub fn capsule_contacts(a: &Platelet, b: &Platelet, t: f64) -> [Option<Contact>; 2] {
    capsule_touch(a, b, t).contacts
}

/// [`capsule_contacts`] and the closest midline points, whether or not the
/// platelets touch.
#[derive(Clone, Copy, Debug)]
pub struct Touch {
    pub contacts: [Option<Contact>; 2],
    pub closest: (DVec2, DVec2),
}

/// [`Touch`] of A and B (thickness `t`).
pub fn capsule_touch(a: &Platelet, b: &Platelet, t: f64) -> Touch {
    let (a0, a1) = ends(a);
    let (b0, b1) = ends(b);
    let (pa, pb) = closest_points(a0, a1, b0, b1);
    let touch = |contacts| Touch {
        contacts,
        closest: (pa, pb),
    };
    let dist = pa.distance(pb);
    if dist >= t {
        return touch([None, None]);
    }
    if dist <= 1e-9 * t {
        return touch([capsule_contact(a, b, t), None]);
    }
    // The interval of `from` covered by the projection of `onto`, if any.
    let interval = |f0: DVec2, f1: DVec2, o0: DVec2, o1: DVec2| {
        let d = f1 - f0;
        let l2 = d.length_squared();
        let (s0, s1) = ((o0 - f0).dot(d) / l2, (o1 - f0).dot(d) / l2);
        let (lo, hi) = (s0.min(s1).max(0.0), s0.max(s1).min(1.0));
        (lo <= hi).then_some([f0 + lo * d, f0 + hi * d])
    };
    let on = |p: DVec2, q0: DVec2, q1: DVec2| {
        let d = q1 - q0;
        q0 + ((p - q0).dot(d) / d.length_squared()).clamp(0.0, 1.0) * d
    };
    // Points on A and the matching points on B.
    let pairs: [(DVec2, DVec2); 2] = match interval(a0, a1, b0, b1) {
        Some(ends_a) => ends_a.map(|p| (p, on(p, b0, b1))),
        None => match interval(b0, b1, a0, a1) {
            Some(ends_b) => ends_b.map(|q| (on(q, a0, a1), q)),
            None => [(pa, pb), (pa, pb)],
        },
    };
    touch(pairs.map(|(p, q)| {
        let d = q - p;
        let dist = d.length();
        (dist < t && dist > 1e-9 * t).then(|| Contact {
            weight: 0.5,
            normal: d / dist,
            overlap: t - dist,
            point: 0.5 * (p + q),
        })
    }))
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

    /// Two parallel platelets in contact get half a contact at each end of
    /// their overlap, with the overlap there; tilting one moves the load to
    /// the closer end continuously (the two halves' overlaps change linearly
    /// with the angle, no jump as it passes zero); an end-on contact gets its
    /// two halves at the same point (one whole contact).
    #[test]
    fn lying_platelets_touch_at_both_ends_of_their_overlap() {
        let a = plate(0.0, 0.0, 0.0, 10.0);
        let [c0, c1] = capsule_contacts(&a, &plate(4.0, 0.9, 0.0, 10.0), 1.0).map(Option::unwrap);
        for (c, x) in [(c0, -1.0), (c1, 5.0)] {
            assert!((c.overlap - 0.1).abs() < 1e-12 && c.weight == 0.5);
            assert!(
                (c.point - DVec2::new(x, 0.45)).length() < 1e-12,
                "{:?}",
                c.point
            );
        }
        let mut last: Option<[f64; 2]> = None;
        for k in -4..=4 {
            // B tilted about its centre (x = 4) by ±0.2°: at the overlap's ends
            // (x = −1 and 5) its midline rises by −5 and +1 × the tilt.
            let tilt_deg = k as f64 * 0.05;
            let cs = capsule_contacts(&a, &plate(4.0, 0.9, tilt_deg, 10.0), 1.0);
            let o = cs.map(|c| c.map_or(0.0, |c| c.overlap));
            let tilt = tilt_deg.to_radians();
            assert!((o[0] - (0.1 + 5.0 * tilt)).abs() < 1e-4, "{tilt}: {o:?}");
            assert!((o[1] - (0.1 - tilt)).abs() < 1e-4, "{tilt}: {o:?}");
            if let Some(l) = last {
                assert!((o[0] - l[0]).abs() < 5e-3 && (o[1] - l[1]).abs() < 1e-3);
            }
            last = Some(o);
        }
        let [e0, e1] = capsule_contacts(&a, &plate(2.0, 5.8, 90.0, 10.0), 1.0).map(Option::unwrap);
        assert!((e0.point - e1.point).length() < 1e-12 && (e0.overlap - 0.2).abs() < 1e-12);
        // A's end on B's face: the overlap found from B's side.
        let b = plate(5.8, 2.0, 90.0, 10.0);
        let [f0, f1] = capsule_contacts(&a, &b, 1.0).map(Option::unwrap);
        assert!((f0.overlap - 0.2).abs() < 1e-12 && (f1.overlap - 0.2).abs() < 1e-12);
        assert!((f0.normal - DVec2::X).length() < 1e-12);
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
