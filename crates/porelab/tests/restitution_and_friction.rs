//! Collision outcomes that have closed forms:
//!
//! * normal restitution: the rebound-to-impact speed ratio equals the input e
//!   (issue #2: within 2 % for e = 0.2 … 1.0) — for sphere–sphere and
//!   sphere–wall, at the automatic time step a user gets;
//! * oblique impact on a plane in gross sliding (e.g. Foerster et al. 1994,
//!   Thornton 1997): the tangential impulse is μ(1+e) m v_n, so the rebound
//!   spin is ω' = 5/2 μ (1+e) v_n / r and the tangential restitution of the
//!   centre velocity is 1 − μ(1+e) v_n / v_t, within 2 %;
//! * a frictionless, undamped head-on collision conserves kinetic energy
//!   (to 1e-6) and every collision conserves momentum to round-off.

use glam::DVec3;
use porelab::dem::{ContactModel, Stepper, World, WorldParams};
use porelab::material::Solid;

fn solid(e: f64, mu: f64) -> Solid {
    Solid {
        youngs_modulus_pa: 1e7,
        poisson_ratio: 0.25,
        density_kg_m3: 2500.0,
        friction: mu,
        rolling_friction: 0.0,
        restitution: e,
    }
}

fn world(s: Solid, model: ContactModel) -> World {
    let mut p = WorldParams::new(s, s);
    p.gravity = DVec3::ZERO;
    p.model = model;
    World::new(p).unwrap()
}

fn set_auto_step(w: &mut World, r: f64, v: f64) {
    let lim = w.time_step_limits(r, v);
    w.set_time_step(None, &lim).unwrap();
}

/// Runs until the two spheres (or the sphere and the floor) have separated.
fn collide(w: &mut World, separated: impl Fn(&World) -> bool) {
    let mut st = Stepper::new();
    let mut touched = false;
    for _ in 0..10_000_000 {
        st.step(w);
        let sep = separated(w);
        touched |= !sep;
        if touched && sep {
            return;
        }
    }
    panic!("no collision completed");
}

fn models() -> Vec<ContactModel> {
    vec![
        ContactModel::HertzMindlin,
        ContactModel::LinearSpringDashpot {
            normal_stiffness_n_m: 1e4,
            tangential_stiffness_n_m: 0.8e4,
        },
    ]
}

#[test]
fn normal_restitution_equals_input_sphere_sphere() {
    let (r, v) = (1e-3, 0.5);
    for model in models() {
        for e in [0.2, 0.4, 0.6, 0.8, 1.0] {
            let mut w = world(solid(e, 0.5), model);
            w.add_sphere(DVec3::new(-r - 1e-6, 0.0, 0.0), r, 0, 0);
            w.add_sphere(DVec3::new(r + 1e-6, 0.0, 0.0), r, 0, 0);
            w.particles.vel[0].x = 0.5 * v;
            w.particles.vel[1].x = -0.5 * v;
            set_auto_step(&mut w, r, v);
            collide(&mut w, |w| {
                w.particles.pos[0].distance(w.particles.pos[1]) >= 2.0 * r
            });
            let out = w.particles.vel[1].x - w.particles.vel[0].x;
            let got = out / v;
            eprintln!(
                "sphere-sphere {model:?} e = {e}: got {got:.5} ({:+.3} %)",
                100.0 * (got / e - 1.0)
            );
            assert!((got / e - 1.0).abs() < 0.02, "{model:?} e = {e}: got {got}");
        }
    }
}

#[test]
fn normal_restitution_equals_input_sphere_wall() {
    let (r, v) = (1e-3, 0.5);
    for model in models() {
        for e in [0.2, 0.5, 0.9, 1.0] {
            let mut w = world(solid(e, 0.5), model);
            w.walls.base_z = Some(0.0);
            w.add_sphere(DVec3::new(0.0, 0.0, r + 1e-6), r, 0, 0);
            w.particles.vel[0].z = -v;
            set_auto_step(&mut w, r, v);
            collide(&mut w, |w| w.particles.pos[0].z >= r);
            let got = w.particles.vel[0].z / v;
            eprintln!(
                "sphere-wall {model:?} e = {e}: got {got:.5} ({:+.3} %)",
                100.0 * (got / e - 1.0)
            );
            assert!((got / e - 1.0).abs() < 0.02, "{model:?} e = {e}: got {got}");
        }
    }
}

/// The four sides of a rectangular box are walls like the base: a sphere
/// thrown at each side, and one into a corner (both sides at once), comes
/// back with e times its normal speed (within 2 %, as above; frictionless,
/// so that one side's friction does not slow the motion toward the other).
#[test]
fn normal_restitution_off_the_box_sides() {
    let (r, v, e) = (1e-3, 0.5, 0.6);
    let size = [0.01, 0.008];
    for dir in [
        DVec3::X,
        DVec3::NEG_X,
        DVec3::Y,
        DVec3::NEG_Y,
        DVec3::new(1.0, 1.0, 0.0),
    ] {
        let mut w = world(solid(e, 0.0), ContactModel::HertzMindlin);
        w.walls.box_xy = Some(size);
        // Start a hair away from the side(s) the sphere is thrown at.
        let mut start = DVec3::new(0.5 * size[0], 0.5 * size[1], 0.0);
        for a in 0..2 {
            if dir[a] > 0.0 {
                start[a] = size[a] - r - 1e-6;
            } else if dir[a] < 0.0 {
                start[a] = r + 1e-6;
            }
        }
        w.add_sphere(start, r, 0, 0);
        w.particles.vel[0] = v * dir;
        set_auto_step(&mut w, r, v);
        let inside = move |w: &World| {
            let p = w.particles.pos[0];
            p.x >= r && p.x <= size[0] - r && p.y >= r && p.y <= size[1] - r
        };
        collide(&mut w, inside);
        let got = w.particles.vel[0];
        for a in 0..2 {
            if dir[a] != 0.0 {
                let ratio = -got[a] / (v * dir[a]);
                assert!((ratio / e - 1.0).abs() < 0.02, "{dir:?} axis {a}: {ratio}");
            }
        }
    }
}

#[test]
fn oblique_impact_in_gross_sliding() {
    let (r, vn, vt, mu, e) = (1e-3, 0.2, 1.0, 0.3, 0.7);
    // Gross sliding throughout needs v_t / v_n > 7/2 μ (1+e) = 1.79: here 5.
    for model in models() {
        let mut w = world(solid(e, mu), model);
        w.walls.base_z = Some(0.0);
        w.add_sphere(DVec3::new(0.0, 0.0, r + 1e-7), r, 0, 0);
        w.particles.vel[0] = DVec3::new(vt, 0.0, -vn);
        set_auto_step(&mut w, r, vt);
        collide(&mut w, |w| w.particles.pos[0].z >= r);
        let spin_want = 2.5 * mu * (1.0 + e) * vn / r;
        // Sliding in +x on a floor below: friction −x at the bottom point spins the
        // sphere about +y (rolling forward).
        let spin = w.particles.omega[0].y;
        eprintln!(
            "oblique {model:?}: spin error {:+.3} %",
            100.0 * (spin / spin_want - 1.0)
        );
        assert!(
            (spin / spin_want - 1.0).abs() < 0.02,
            "{model:?}: ω' = {spin}, want {spin_want}"
        );
        let et_want = 1.0 - mu * (1.0 + e) * vn / vt;
        let et = w.particles.vel[0].x / vt;
        eprintln!(
            "oblique {model:?}: tangential restitution error {:+.3} %",
            100.0 * (et / et_want - 1.0)
        );
        assert!(
            (et / et_want - 1.0).abs() < 0.02,
            "{model:?}: e_t = {et}, want {et_want}"
        );
    }
}

/// Velocity Verlet is second order: the energy error of an undamped collision
/// falls as Δt². For Hertz at 50 steps per contact (the automatic step at this
/// speed) it is a few 1e-5; at 500 steps it must be below 1e-6, and the ratio of
/// the two errors must show the second order (≥ 10²/2 for a 10× smaller step).
/// The linear law's force has a kink at δ = 0 that enlarges the constant (1.4e-6
/// at 500 steps), so it is checked at 1000 steps per contact.
#[test]
fn frictionless_undamped_collision_conserves_energy() {
    let r = 1e-3;
    for model in models() {
        let energy_error = |steps_per_contact: f64| {
            let mut w = world(solid(1.0, 0.0), model);
            w.add_sphere(DVec3::new(-r - 1e-6, 0.0, 0.0), r, 0, 0);
            w.add_sphere(DVec3::new(r + 1e-6, 0.0, 0.0), 0.7 * r, 0, 0);
            w.particles.vel[0].x = 0.3;
            w.particles.vel[1].x = -0.2;
            let lim = w.time_step_limits(0.7 * r, 0.5);
            w.dt = lim.contact_s / steps_per_contact;
            let ke0 = w.particles.kinetic_energy();
            collide(&mut w, |w| {
                w.particles.pos[0].distance(w.particles.pos[1]) >= 1.7 * r
            });
            (w.particles.kinetic_energy() / ke0 - 1.0).abs()
        };
        let fine_steps = match model {
            ContactModel::HertzMindlin => 500.0,
            _ => 1000.0,
        };
        let (coarse, fine) = (energy_error(fine_steps / 10.0), energy_error(fine_steps));
        eprintln!(
            "energy {model:?}: |ΔE/E| = {coarse:e} at {} steps/contact, {fine:e} at {fine_steps}",
            fine_steps / 10.0
        );
        assert!(
            fine < 1e-6,
            "{model:?}: |ΔE/E| = {fine:e} at {fine_steps} steps per contact"
        );
        assert!(
            coarse / fine > 50.0,
            "{model:?}: not second order: {coarse:e} → {fine:e}"
        );
    }
}

#[test]
fn every_collision_conserves_momentum_to_round_off() {
    let r = 1e-3;
    for model in models() {
        let mut w = world(solid(0.5, 0.5), model);
        w.add_sphere(DVec3::new(-r, 0.0, 0.0), r, 0, 0);
        w.add_sphere(DVec3::new(r, 0.3 * r, 0.2 * r), 0.6 * r, 0, 0);
        w.particles.vel[0] = DVec3::new(0.3, 0.05, -0.02);
        w.particles.vel[1] = DVec3::new(-0.2, 0.0, 0.04);
        w.particles.omega[0] = DVec3::new(0.0, 40.0, 10.0);
        let p0 = w.particles.momentum();
        set_auto_step(&mut w, 0.6 * r, 0.5);
        collide(&mut w, |w| {
            w.particles.pos[0].distance(w.particles.pos[1]) >= 1.6 * r
        });
        let p1 = w.particles.momentum();
        let scale = w.particles.mass[0] * 0.3;
        eprintln!(
            "momentum {model:?}: |Δp| / (m v) = {:e}",
            (p1 - p0).length() / scale
        );
        assert!(
            (p1 - p0).length() < 1e-13 * scale,
            "{model:?}: Δp = {:?}",
            p1 - p0
        );
    }
}

/// Rolling resistance (EPSD2): a sphere rolling without slip on a plane, with the
/// rolling torque at its limit M = μ_r r m g, decelerates at
/// a = M r / (I + m r²) = 5/7 μ_r g (rigid-body dynamics of a rolling sphere).
/// Measured from the velocity drop over 0.1 s once the rolling spring has reached
/// its limit; 2 %.
#[test]
fn rolling_resistance_decelerates_a_rolling_sphere_at_five_sevenths_mu_r_g() {
    let (r, v0, mu_r) = (1e-3, 0.3, 0.05);
    let mut s = solid(0.5, 0.5);
    s.rolling_friction = mu_r;
    let mut p = WorldParams::new(s, s);
    p.gravity = DVec3::new(0.0, 0.0, -9.81);
    let mut w = World::new(p).unwrap();
    w.walls.base_z = Some(0.0);
    w.add_sphere(DVec3::new(0.0, 0.0, r), r, 0, 0);
    w.particles.vel[0].x = v0;
    w.particles.omega[0].y = v0 / r;
    set_auto_step(&mut w, r, 0.5);
    let mut st = Stepper::new();
    // Let the sphere sink into its static overlap and the rolling spring load.
    let settle = (0.02 / w.dt) as u64;
    st.run(&mut w, settle);
    let (t0, va) = (w.time, w.particles.vel[0].x);
    let steps = (0.1 / w.dt) as u64;
    st.run(&mut w, steps);
    let a = (va - w.particles.vel[0].x) / (w.time - t0);
    let want = 5.0 / 7.0 * mu_r * 9.81;
    eprintln!("rolling resistance: deceleration {a:.5} m/s², 5/7 μ_r g = {want:.5}");
    assert!(
        (a / want - 1.0).abs() < 0.02,
        "deceleration {a}, want {want}"
    );
    // Still rolling without slip.
    let slip = w.particles.vel[0].x - w.particles.omega[0].y * r;
    assert!(slip.abs() < 1e-3 * w.particles.vel[0].x, "slip {slip}");
}
