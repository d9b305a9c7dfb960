//! `porelab bench`: throughput benchmarks.

use anyhow::{anyhow, Result};
use porelab::dem::{Stepper, World, WorldParams};
use porelab::io::packing::read_packing;
use porelab::lab::{self, SteadyCriterion};
use porelab::material::Solid;
use std::path::PathBuf;
use std::time::Instant;

#[derive(clap::Subcommand)]
pub enum BenchCommand {
    /// DEM throughput on a settled polydisperse bed: particle time steps per second.
    ///
    /// Material: E = 1e7 Pa, ν = 0.25, ρ = 2500 kg/m³, μ = 0.5, e = 0.5, Hertz–Mindlin
    /// with history, in a cylinder with its base at z = 0. Without --packing a bed of
    /// --particles spheres (r 0.6–1.0 mm) is poured and settled first (and saved with
    /// --save-bed). The last line printed is `particle_steps_per_s=<number>`.
    Dem(DemArgs),
}

#[derive(clap::Args)]
pub struct DemArgs {
    /// Bed to run (CSV x,y,z,radius; base at z = 0).
    #[arg(long)]
    packing: Option<PathBuf>,
    /// Inner cylinder diameter (m).
    #[arg(long, default_value_t = 0.05)]
    container_diameter: f64,
    /// Steps to time.
    #[arg(long, default_value_t = 2000)]
    steps: u64,
    /// Worker threads (0 = all cores).
    #[arg(long, default_value_t = 1)]
    threads: usize,
    /// Time step (s).
    #[arg(long, default_value_t = 5e-6)]
    dt: f64,
    /// Spheres of the generated bed.
    #[arg(long, default_value_t = 10_000)]
    particles: usize,
    /// Write the generated bed here (CSV), to run the same state in another code.
    #[arg(long)]
    save_bed: Option<PathBuf>,
}

fn bench_solid() -> Solid {
    Solid {
        youngs_modulus_pa: 1e7,
        poisson_ratio: 0.25,
        density_kg_m3: 2500.0,
        friction: 0.5,
        rolling_friction: 0.0,
        restitution: 0.5,
    }
}

pub fn run(cmd: BenchCommand) -> Result<()> {
    match cmd {
        BenchCommand::Dem(a) => dem(a),
    }
}

fn dem(a: DemArgs) -> Result<()> {
    if !(a.container_diameter.is_finite() && a.container_diameter > 0.0) {
        return Err(anyhow!(
            "--container-diameter {}: must be > 0 (m)",
            a.container_diameter
        ));
    }
    let pool = crate::thread_pool(a.threads)?;
    pool.install(|| -> Result<()> {
        let mut w = World::new(WorldParams::new(bench_solid(), bench_solid()))?;
        lab::install_mould(&mut w, a.container_diameter);
        let radius = 0.5 * a.container_diameter;
        let mut stepper = Stepper::new();
        match &a.packing {
            Some(p) => {
                let spheres = read_packing(p)?;
                for s in &spheres {
                    if s.pos.x.hypot(s.pos.y) + s.radius > radius * (1.0 + 1e-6) + s.radius * 0.05 {
                        return Err(anyhow!(
                            "{}: a sphere at ({}, {}) lies outside the {} m container",
                            p.display(),
                            s.pos.x,
                            s.pos.y,
                            a.container_diameter
                        ));
                    }
                    w.add_sphere(s.pos, s.radius, 0, s.layer);
                }
                let r_min = spheres.iter().map(|s| s.radius).fold(f64::INFINITY, f64::min);
                let lim = w.time_step_limits(r_min, 0.5);
                w.set_time_step(Some(a.dt), &lim)?;
            }
            None => {
                let lim = w.time_step_limits(0.6e-3, 0.5);
                w.set_time_step(Some(a.dt), &lim)?;
                let t = Instant::now();
                let steady = SteadyCriterion { speed_tolerance_m_s: 2e-3, check_interval_s: 2e-3, max_time_s: 1.0 };
                let bed = lab::bed::BedSpec { spheres: a.particles, r_lo: 0.6e-3, r_hi: 1.0e-3, mould_radius: radius, seed: 7 };
                let info = lab::bed::pour_bed(&mut w, &mut stepper, &bed, &steady)?;
                eprintln!(
                    "poured and settled {} spheres in {:.3} s simulated ({:.1} s wall, rms speed {:.2e} m/s)",
                    a.particles,
                    info.time_s,
                    t.elapsed().as_secs_f64(),
                    info.rms_speed_m_s
                );
                if let Some(path) = &a.save_bed {
                    let p = &w.particles;
                    porelab::io::write_atomic(path, porelab::io::packing::packing_csv(&p.pos, &p.radius, &p.layer).as_bytes())?;
                    eprintln!("bed written to {}", path.display());
                }
                // Start the timed run from rest, as a bed read from a file would.
                for v in w.particles.vel.iter_mut().chain(w.particles.omega.iter_mut()) {
                    *v = glam::DVec3::ZERO;
                }
            }
        }
        let n = w.particles.len();
        // Warm-up: builds the neighbour list and loads the caches.
        stepper.run(&mut w, 100);
        let rebuilds0 = stepper.rebuilds;
        stepper.timings = Default::default();
        let t = Instant::now();
        stepper.run(&mut w, a.steps);
        let secs = t.elapsed().as_secs_f64();
        let tm = stepper.timings;
        println!(
            "stage shares: kick+drift {:.1} %, neighbour lists {:.1} %, pair forces {:.1} %, gather+walls+kick {:.1} %",
            100.0 * tm.kick_drift_s / secs,
            100.0 * tm.neighbors_s / secs,
            100.0 * tm.pair_forces_s / secs,
            100.0 * tm.gather_walls_kick_s / secs
        );
        let rate = (n as u64 * a.steps) as f64 / secs;
        println!("spheres={n} steps={} threads={} dt={:e} s", a.steps, rayon::current_num_threads(), w.dt);
        println!(
            "wall_s={secs:.3} contacts={} pairs_in_list={} list_rebuilds={}",
            w.contact_count(),
            w.pair_count(),
            stepper.rebuilds - rebuilds0
        );
        println!("particle_steps_per_s={rate:.0}");
        Ok(())
    })
}
