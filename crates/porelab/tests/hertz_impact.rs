//! Hertz normal impact against the closed-form solution (Johnson 1985, §11.4):
//! δ_max = (15 m* v² / (16 E* √R*))^{2/5}, F_max = 4/3 E* √R* δ_max^{3/2},
//! t_c = 2.9432 δ_max / v. Issue #2 quotes, for glass spheres r = 10 mm,
//! E = 48 GPa, ν = 0.2, ρ = 2800 kg/m³ at 20 m/s relative speed:
//! δ_max ≈ 274 µm, F_max ≈ 10.7 kN, t_c ≈ 40.3 µs. Tolerance 1 %: the time
//! integration with 2000 steps per contact is accurate to ~1e-5, so the 1 %
//! band only absorbs the rounding of the quoted figures.

use glam::DVec3;
use porelab::dem::{timestep, World, WorldParams};
use porelab::material::{effective_youngs_modulus, Solid};

fn glass48() -> Solid {
    Solid {
        youngs_modulus_pa: 48e9,
        poisson_ratio: 0.2,
        density_kg_m3: 2800.0,
        friction: 0.0,
        rolling_friction: 0.0,
        restitution: 1.0,
    }
}

struct Measured {
    max_overlap: f64,
    max_force: f64,
    duration: f64,
}

/// Integrates an impact; `overlap` reads the current overlap from the world.
fn run(mut w: World, dt: f64, overlap: impl Fn(&World) -> f64) -> Measured {
    w.dt = dt;
    let mut st = porelab::dem::Stepper::new();
    let mut m = Measured {
        max_overlap: 0.0,
        max_force: 0.0,
        duration: 0.0,
    };
    let mut in_contact_steps = 0u64;
    let mut prev = overlap(&w);
    for _ in 0..200_000 {
        st.step(&mut w);
        let d = overlap(&w);
        if d > 0.0 {
            in_contact_steps += 1;
            m.max_overlap = m.max_overlap.max(d);
            m.max_force = m.max_force.max(w.particles.force[0].length());
        } else if prev > 0.0 {
            // Left contact during this step: add the fraction of the step spent in it.
            m.duration = (in_contact_steps as f64 + prev / (prev - d)) * dt;
            return m;
        }
        if prev <= 0.0 && d > 0.0 {
            // Entered during this step: subtract the part of the step before contact.
            m.duration -= (-prev / (d - prev)) * dt;
            in_contact_steps = 1;
        }
        prev = d;
    }
    panic!("the spheres never separated");
}

fn check(label: &str, got: f64, want: f64, tol: f64) {
    let rel = (got / want - 1.0).abs();
    eprintln!(
        "{label}: got {got:e}, closed form {want:e}, error {:.4} %",
        100.0 * rel
    );
    assert!(
        rel < tol,
        "{label}: got {got:e}, want {want:e} (error {:.3} %)",
        100.0 * rel
    );
}

#[test]
fn two_glass_spheres_match_hertz_theory() {
    let s = glass48();
    let (r, v) = (0.01, 20.0);
    let mut params = WorldParams::new(s, s);
    params.gravity = DVec3::ZERO;
    let mut w = World::new(params).unwrap();
    let gap = 1e-6;
    w.add_sphere(DVec3::new(-r - gap, 0.0, 0.0), r, 0, 0);
    w.add_sphere(DVec3::new(r + gap, 0.0, 0.0), r, 0, 0);
    w.particles.vel[0] = DVec3::new(0.5 * v, 0.0, 0.0);
    w.particles.vel[1] = DVec3::new(-0.5 * v, 0.0, 0.0);

    let m = w.particles.mass[0];
    let (m_eff, r_eff) = (0.5 * m, 0.5 * r);
    let e_star = effective_youngs_modulus(&s, &s);
    let d_max = timestep::hertz_max_overlap(e_star, r_eff, m_eff, v);
    let f_max = 4.0 / 3.0 * e_star * r_eff.sqrt() * d_max.powf(1.5);
    let t_c = timestep::hertz_contact_time(e_star, r_eff, m_eff, v);
    // The closed form reproduces the figures quoted in the issue.
    check("quoted δ_max", d_max, 274e-6, 0.01);
    check("quoted F_max", f_max, 10.7e3, 0.01);
    check("quoted t_c", t_c, 40.3e-6, 0.01);

    let got = run(w, t_c / 2000.0, |w| {
        2.0 * r - w.particles.pos[0].distance(w.particles.pos[1])
    });
    check("δ_max", got.max_overlap, d_max, 0.01);
    check("F_max", got.max_force, f_max, 0.01);
    check("t_c", got.duration, t_c, 0.01);
}

#[test]
fn glass_sphere_on_a_plane_matches_hertz_theory() {
    let s = glass48();
    let (r, v) = (0.01, 20.0);
    let mut params = WorldParams::new(s, s);
    params.gravity = DVec3::ZERO;
    let mut w = World::new(params).unwrap();
    w.walls.base_z = Some(0.0);
    w.add_sphere(DVec3::new(0.0, 0.0, r + 1e-6), r, 0, 0);
    w.particles.vel[0] = DVec3::new(0.0, 0.0, -v);
    let m = w.particles.mass[0];
    let e_star = effective_youngs_modulus(&s, &s);
    let d_max = timestep::hertz_max_overlap(e_star, r, m, v);
    let f_max = 4.0 / 3.0 * e_star * r.sqrt() * d_max.powf(1.5);
    let t_c = timestep::hertz_contact_time(e_star, r, m, v);
    let got = run(w, t_c / 2000.0, |w| r - w.particles.pos[0].z);
    check("δ_max", got.max_overlap, d_max, 0.01);
    check("F_max", got.max_force, f_max, 0.01);
    check("t_c", got.duration, t_c, 0.01);
}
