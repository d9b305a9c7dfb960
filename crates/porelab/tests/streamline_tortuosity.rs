//! Issue #10 §2: streamlines and their tortuosity, on fields with known paths.
//!
//! * An analytic helical field (trilinear interpolation reproduces it exactly):
//!   the integrator alone, τ = √(1 + (Ω r / W)²) within 1e-6.
//! * Solved Stokes flows: a circular tube and a slit (straight paths, τ = 1
//!   within 1e-3); an inclined slit and a helical tube (paths of known length,
//!   within 1 %); a periodic sphere array (streamline and volume-averaged
//!   tortuosities both above 1, side by side).

use glam::DVec3;
use porelab::flow::permeameter::FlowSetup;
use porelab::flow::solution::FlowField;
use porelab::flow::stokes::StokesParams;
use porelab::material::Fluid;
use porelab::trace::{self, Fate, FieldView, Passage, Seeding, TraceParams, TraceReport};
use porelab::voxel::VoxelGrid;

fn solve(setup: &FlowSetup, drive: f64) -> (FlowField, f64) {
    let (field, info, m) = setup
        .solve_stokes(
            &Fluid::water_20c(),
            drive,
            &StokesParams::default(),
            &mut |_| {},
        )
        .unwrap();
    assert!(info.converged, "{info:?}");
    (field, m.hydraulic_tortuosity)
}

fn trace_setup(setup: &FlowSetup, field: &FlowField, params: &TraceParams) -> TraceReport {
    let (view, passage) = trace::passage_of(setup, field).unwrap();
    let seeds = trace::seeds(&view, &passage, params).unwrap();
    trace::trace_all(&view, &passage, params, &seeds, false, &mut |_, _| {})
        .unwrap()
        .1
}

fn params(seeds: usize) -> TraceParams {
    TraceParams {
        seeds,
        ..TraceParams::default()
    }
}

/// The integrator on an analytic helix: u = (−Ω (y − y_c), Ω (x − x_c), W),
/// linear in x and y, so the staggered trilinear interpolation is exact away
/// from the periodic seam. A seed at radius r runs on a helix of tortuosity
/// √(1 + (Ω r / W)²); its projections onto the xz and yz planes have the
/// length of ∫ √(W² + Ω² r² sin² φ) dt (and cos²), computed here by a
/// 20 000-point midpoint rule. Tolerance 1e-6: the RK5(4) local error bound
/// (1e-3 cells per step) summed over ~400 steps, far below it in practice.
#[test]
fn analytic_helix_has_the_exact_length() {
    let n = [40, 40, 16];
    let h = 1e-4;
    let len = n[0] * n[1] * n[2];
    let (xc, yc) = (20.0 * h, 20.0 * h);
    let (omega, w) = (2.0 * std::f64::consts::PI / 0.4, 1e-3);
    // Component a of cell c sits at the centre of the cell's lower a-face.
    let face = |m: usize, a: usize| {
        let c = [m % n[0], (m / n[0]) % n[1], m / (n[0] * n[1])];
        let mut x = DVec3::new(c[0] as f64 + 0.5, c[1] as f64 + 0.5, c[2] as f64 + 0.5) * h;
        x[a] -= 0.5 * h;
        x
    };
    let u: [Vec<f64>; 3] = [
        (0..len).map(|m| -omega * (face(m, 0).y - yc)).collect(),
        (0..len).map(|m| omega * (face(m, 1).x - xc)).collect(),
        vec![w; len],
    ];
    let solid = vec![0.0f32; len];
    let view = FieldView::new(n, h, DVec3::ZERO, [&u[0], &u[1], &u[2]], &solid).unwrap();
    // 0.8 s of travel at W = 1e-3 m/s: two turns of the helix.
    let length = 0.8e-3;
    let passage = Passage {
        axis: 2,
        inlet_m: 0.0,
        length_m: length,
        reference_speed_m_s: w,
    };
    let r = 6.0 * h;
    let line = trace::trace(
        &view,
        &passage,
        &TraceParams::default(),
        DVec3::new(xc + r, yc, 0.0),
        1.0,
        true,
    );
    assert_eq!(line.fate, Fate::Outlet);
    let t_total = length / w;
    let exact = t_total * (w * w + omega * omega * r * r).sqrt();
    let err = line.length_m / exact - 1.0;
    let proj = |f: fn(f64) -> f64| {
        let k = 20_000;
        let dt = t_total / k as f64;
        (0..k)
            .map(|i| {
                let phi = omega * (i as f64 + 0.5) * dt;
                (w * w + (omega * r * f(phi)).powi(2)).sqrt() * dt
            })
            .sum::<f64>()
    };
    // The seed starts at φ = 0 on the +x side: x − x_c = r cos φ, y − y_c = r sin φ;
    // the xz projection sees dx/dt = −Ω r sin φ.
    let (exact_xz, exact_yz) = (proj(f64::sin), proj(f64::cos));
    let err_xz = line.projected_length_m[0] / exact_xz - 1.0;
    let err_yz = line.projected_length_m[1] / exact_yz - 1.0;
    let err_t = line.travel_time_s / t_total - 1.0;
    eprintln!(
        "analytic helix: τ = {:.8} (exact {:.8}, {err:+.2e}), xz {err_xz:+.2e}, yz {err_yz:+.2e}, \
         time {err_t:+.2e}, {} steps",
        line.length_m / length,
        exact / length,
        line.steps
    );
    for e in [err, err_xz, err_yz, err_t] {
        assert!(e.abs() < 1e-6, "{e}");
    }
    // The end lies on the outlet plane.
    assert!((line.points.last().unwrap().z - length).abs() < 1e-9 * h);
}

/// A circular tube (the empty mould in its permeameter, 24 cells across):
/// every streamline is straight, τ = 1 within 1e-3 (3D and both projections).
#[test]
fn straight_tube_has_unit_tortuosity() {
    let h = 1e-4;
    let r = 12.0 * h;
    let setup = FlowSetup::mould(&[], &[], r, h, 8, Some([0.0, 24.0 * h])).unwrap();
    let (field, _) = solve(&setup, 40.0);
    let rep = trace_setup(&setup, &field, &params(400));
    let t = rep.tortuosity.as_ref().unwrap();
    let p = rep.projected_tortuosity.as_ref().unwrap();
    eprintln!(
        "tube: {} of {} streamlines at the outlet ({} grid points in the wall), τ {:.6}–{:.6}, projections max {:.6} / {:.6}",
        rep.fates.outlet, rep.streamlines, rep.seeds_in_solid, t.min, t.max, p[0].max, p[1].max
    );
    assert_eq!(rep.fates.outlet, rep.streamlines);
    assert!(rep.streamlines > 250, "{}", rep.streamlines);
    for d in [t, &p[0], &p[1]] {
        assert!(
            d.min >= 1.0 - 1e-9 && d.max - 1.0 < 1e-3,
            "{:?}",
            (d.min, d.max)
        );
    }
}

/// A slit between two walls (periodic image, 16 cells across the gap, flow
/// along x): τ = 1 within 1e-3.
#[test]
fn straight_slit_has_unit_tortuosity() {
    let h = 1e-4;
    let mut g = VoxelGrid::new([16, 4, 18], h, DVec3::ZERO);
    for k in [0, 17] {
        for m in 0..16 * 4 {
            g.solid[m + 64 * k] = 1.0;
        }
    }
    let setup = FlowSetup::periodic_image(g, 0).unwrap();
    let (field, _) = solve(&setup, 100.0);
    let rep = trace_setup(&setup, &field, &params(200));
    let t = rep.tortuosity.as_ref().unwrap();
    eprintln!(
        "slit: {} of {} at the outlet, τ {:.8}–{:.8}",
        rep.fates.outlet, rep.streamlines, t.min, t.max
    );
    assert_eq!(rep.fates.outlet, rep.streamlines);
    assert!(t.max - 1.0 < 1e-3 && t.min >= 1.0 - 1e-9);
}

/// An image of a slit inclined at θ = atan(1/2) to the flow axis x, 10 cells
/// wide normal to its walls, wrapping through the periodic box (64 × 4 × 32
/// cells), driven along x: the flow runs along the slit, and the path over one
/// period has the length L / cos θ, τ = √1.25 = 1.1180. The staircase of the
/// voxel walls shakes the streamlines near them; the flux-weighted mean, which
/// the fast central streamlines dominate, is within 1 %.
#[test]
fn inclined_slit_has_the_length_of_its_axis() {
    let h = 1e-4;
    let n = [64, 4, 32];
    let mut g = VoxelGrid::new(n, h, DVec3::ZERO);
    let (tan, gap) = (0.5f64, 10.0);
    let cos = 1.0 / (1.0 + tan * tan).sqrt();
    for m in 0..g.len() {
        let c = [m % n[0], (m / n[0]) % n[1], m / (n[0] * n[1])];
        let (x, z) = (c[0] as f64 + 0.5, c[2] as f64 + 0.5);
        // Distance normal to the slit from its mid-plane z = 16 + x tan θ, periodic in z.
        let dz = (z - 16.0 - x * tan).rem_euclid(32.0);
        let dz = dz.min(32.0 - dz);
        g.solid[m] = if dz * cos > 0.5 * gap { 1.0 } else { 0.0 };
    }
    let setup = FlowSetup::periodic_image(g, 0).unwrap();
    let (field, tau_volume) = solve(&setup, 100.0);
    let rep = trace_setup(&setup, &field, &params(400));
    let t = rep.tortuosity.as_ref().unwrap();
    let exact = 1.0 / cos;
    let err = t.flux_weighted_mean / exact - 1.0;
    eprintln!(
        "inclined slit: τ flux-weighted {:.5} (exact {exact:.5}, {err:+.2e}), mean {:.5} ± {:.5}, \
         volume-averaged {tau_volume:.5}; fates {:?}",
        t.flux_weighted_mean, t.mean, t.std_dev, rep.fates
    );
    assert!(err.abs() < 0.01, "{err}");
    assert_eq!(rep.fates.outlet, rep.streamlines, "{:?}", rep.fates);
    // The flux-weighted streamline mean is the volume average (Duda et al. 2011).
    assert!((t.flux_weighted_mean / tau_volume - 1.0).abs() < 5e-3);
}

/// A helical tube: centreline (x, y) = c + R (cos 2πz/L, sin 2πz/L), circular
/// cross-section of radius a = 4 cells in every horizontal plane, R = 8 cells,
/// L = 64 cells, periodic along z, driven along z. The centreline helix has
/// τ = √(1 + (2πR/L)²) = 1.2716; the streamlines seeded within a cell of the
/// channel centre follow it within 1 % (flux-weighted). They run slightly
/// inside it: curvature moves the fast core toward the helix axis and torsion
/// turns the cross-section flow, by an amount that falls as (a/R)² (measured
/// −1.6 %, −0.69 %, −0.16 % at a/R = 0.67, 0.5, 0.33; the same at 1.5 and 2
/// times the resolution), so it is the flow's, not the tracer's. The
/// flux-weighted mean of all streamlines equals the volume average
/// Σ|u| / Σ u_z (Duda, Koza & Matyka 2011: a stream tube of flux dQ holds
/// dQ ∫|u| dt = dQ ℓ of Σ|u| and dQ L of Σ u_z) within 0.5 %.
#[test]
fn helical_tube_has_the_length_of_its_centreline() {
    let h = 1e-4;
    let n = [28, 28, 64];
    let (rh, a, l, half) = (8.0, 4.0, 64.0, 14.0);
    let tau_exact = (1.0 + (2.0 * std::f64::consts::PI * rh / l).powi(2)).sqrt();
    let mut g = VoxelGrid::new(n, h, DVec3::ZERO);
    let centre = |z: f64| {
        let phi = 2.0 * std::f64::consts::PI * z / l;
        (half + rh * phi.cos(), half + rh * phi.sin())
    };
    // 4 × 4 × 4 sub-samples per cell: a smooth wall.
    for m in 0..g.len() {
        let c = [m % n[0], (m / n[0]) % n[1], m / (n[0] * n[1])];
        let mut inside = 0;
        for s in 0..64 {
            let o =
                [(s % 4) as f64, ((s / 4) % 4) as f64, (s / 16) as f64].map(|q| (q + 0.5) / 4.0);
            let (x, y, z) = (c[0] as f64 + o[0], c[1] as f64 + o[1], c[2] as f64 + o[2]);
            let (cx, cy) = centre(z);
            if (x - cx).hypot(y - cy) < a {
                inside += 1;
            }
        }
        g.solid[m] = 1.0 - inside as f32 / 64.0;
    }
    let setup = FlowSetup::periodic_image(g, 2).unwrap();
    let (field, tau_volume) = solve(&setup, 100.0);
    let (view, passage) = trace::passage_of(&setup, &field).unwrap();
    let p = params(2000);
    let seeds = trace::seeds(&view, &passage, &p).unwrap();
    let (lines, rep) =
        trace::trace_all(&view, &passage, &p, &seeds, false, &mut |_, _| {}).unwrap();
    let (cx, cy) = centre(0.0);
    let near: Vec<_> = lines
        .iter()
        .filter(|s| s.fate == Fate::Outlet && (s.seed.x / h - cx).hypot(s.seed.y / h - cy) < 1.0)
        .collect();
    let wsum: f64 = near.iter().map(|s| s.weight).sum();
    let tau_centre = near.iter().map(|s| s.weight * s.length_m).sum::<f64>() / wsum / (l * h);
    let err = tau_centre / tau_exact - 1.0;
    let t = rep.tortuosity.as_ref().unwrap();
    eprintln!(
        "helical tube: τ near the centre {tau_centre:.5} ({} streamlines; exact {tau_exact:.5}, {err:+.2e}), \
         all: flux-weighted {:.5}, mean {:.5} ± {:.5}; volume-averaged {tau_volume:.5}; fates {:?}",
        near.len(),
        t.flux_weighted_mean,
        t.mean,
        t.std_dev,
        rep.fates
    );
    assert!(near.len() >= 5, "{}", near.len());
    assert!(err.abs() < 0.01, "{err}");
    assert!((t.flux_weighted_mean / tau_volume - 1.0).abs() < 5e-3);
    assert_eq!(rep.fates.outlet, rep.streamlines);
}

/// A simple-cubic array of spheres (c = 0.2, 20 cells per period, exact
/// sphere walls), flow along z: the streamlines wind round the spheres, so
/// both the streamline tortuosity and the volume-averaged hydraulic
/// tortuosity Σ|u| / Σ u_z exceed 1; they are different averages and are
/// reported side by side; the flux-weighted streamline mean equals the volume
/// average within 0.5 % (Duda et al. 2011; the slow eddy between in-line
/// spheres counts in the volume average only). Uniform and flux-weighted
/// seeding agree on the flux-weighted mean within 1 %. The fluid between two
/// in-line spheres turns in a weak eddy: streamlines seeded there come back
/// through the inlet and are counted as recirculating, with a small share
/// (< 2 %) of the inlet flux. 1 and 2 threads give identical results.
#[test]
fn sphere_array_tortuosities_exceed_one() {
    let l = 1e-3;
    let a = l * (3.0 * 0.2 / (4.0 * std::f64::consts::PI)).cbrt();
    let setup = FlowSetup::periodic_spheres(&[DVec3::splat(0.5 * l)], &[a], [l, l, l], l / 20.0, 2)
        .unwrap();
    let (field, tau_volume) = solve(&setup, 1e3);
    let uniform = trace_setup(&setup, &field, &params(1000));
    let flux = trace_setup(
        &setup,
        &field,
        &TraceParams {
            seeding: Seeding::FluxWeighted,
            ..params(1000)
        },
    );
    let (tu, tf) = (
        uniform.tortuosity.as_ref().unwrap(),
        flux.tortuosity.as_ref().unwrap(),
    );
    eprintln!(
        "SC array c = 0.2: streamline τ mean {:.5} ± {:.5}, flux-weighted {:.5} (flux-weighted seeding: \
         mean {:.5}); volume-averaged {tau_volume:.5}; {} grid points in the solid; fates {:?}",
        tu.mean, tu.std_dev, tu.flux_weighted_mean, tf.mean, uniform.seeds_in_solid, uniform.fates
    );
    assert!(
        tu.flux_weighted_mean > 1.0 + 1e-3,
        "{}",
        tu.flux_weighted_mean
    );
    assert!(tau_volume > 1.0 + 1e-3, "{tau_volume}");
    assert!((tf.mean / tu.flux_weighted_mean - 1.0).abs() < 0.01);
    assert!((tu.flux_weighted_mean / tau_volume - 1.0).abs() < 5e-3);
    assert!(uniform.seeds_in_solid > 0);
    assert_eq!(
        uniform.fates.outlet + uniform.fates.recirculating,
        uniform.streamlines
    );
    assert!(uniform.unfinished_flux_share < 0.02);

    let one = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .unwrap();
    let again = one.install(|| trace_setup(&setup, &field, &params(1000)));
    let t1 = again.tortuosity.as_ref().unwrap();
    assert_eq!(t1.mean.to_bits(), tu.mean.to_bits());
    assert_eq!(t1.std_dev.to_bits(), tu.std_dev.to_bits());
    assert_eq!(
        again.mean_travel_time_s.to_bits(),
        uniform.mean_travel_time_s.to_bits()
    );
}
