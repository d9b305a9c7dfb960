//! `porelab` — the command-line virtual soil laboratory: its subcommands, their
//! files and their messages. The `porelab` binary calls [`main`]; the Python
//! package calls the same stages, so both write the same files and say the
//! same things.

pub mod bench;
pub mod clay;
pub mod config;
pub mod consolidate;
pub mod couple;
pub mod flow;
pub mod pack;
pub mod plot;
pub mod progress;
pub mod rev;
pub mod run;
pub mod signals;
pub mod trace;

use anyhow::Result;
use clap::{Parser, Subcommand};

#[derive(Parser)]
#[command(
    name = "porelab",
    version,
    about = "A virtual soil laboratory: DEM sample preparation and pore-scale measurements"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// The SIMSOLS experiment end to end: pack, permeameter and streamlines on the
    /// loose and the dense sample, and the Table 1 report.
    #[command(long_about = RUN_HELP)]
    Run(run::RunArgs),
    /// The representative elementary volume: void ratio per slice, e_max against mould
    /// size, permeability of central cubes (SIMSOLS §2.4).
    Rev(rev::RevArgs),
    /// Prepare a granular sample: layer-by-layer deposition (e_max) and vibratory densification (e_min).
    #[command(long_about = PACK_HELP)]
    Pack(pack::PackArgs),
    /// Pore-scale flow: permeability, hydraulic conductivity and tortuosity of a packing or an image.
    #[command(long_about = FLOW_HELP)]
    Flow(flow::FlowArgs),
    /// Streamlines and their tortuosity through a finished `flow` output.
    #[command(long_about = TRACE_HELP)]
    Trace(trace::TraceArgs),
    /// Spheres settling through a resolved fluid: the DEM coupled with the Navier–Stokes solver.
    #[command(long_about = COUPLE_HELP)]
    Couple(couple::CoupleArgs),
    /// Clay: the double-layer calculator and the platelet oedometer.
    #[command(subcommand)]
    Clay(clay::ClayCommand),
    /// Benchmarks that print throughput.
    #[command(subcommand)]
    Bench(bench::BenchCommand),
    /// Print a built-in default experiment to stdout, a template to edit.
    Config {
        /// Which: pack (examples/quick.toml), run (examples/run_default.toml),
        /// clay (examples/clay_na_1e-3.toml) or couple (examples/settling_sphere.toml).
        #[arg(value_enum, default_value = "pack")]
        kind: ConfigKind,
    },
}

/// The built-in experiments.
#[derive(Clone, Copy, clap::ValueEnum)]
enum ConfigKind {
    Pack,
    Run,
    Clay,
    Couple,
}

const RUN_HELP: &str = "Run the SIMSOLS experiment end to end (Roubtsova & Chekired, Table 1).

Stages: pack (deposition → loose sample, e_max; vibration → dense sample, e_min), then the
permeameter and streamlines on the loose and on the dense sample, then, with
--resolution-study, the permeameter of both at the [study] resolutions. Without CONFIG
the built-in default runs (examples/run_default.toml, a few minutes on two cores).

CONFIG is a `pack` experiment (see `porelab pack --help`) with three more sections:
[permeameter] cells_per_diameter, pressure_drop_pa, reservoir_cells, tolerance,
fluid_density_kg_m3, fluid_viscosity_pa_s; [streamlines] seeds, seeding (\"uniform\" |
\"flux_weighted\"), tolerance_cells, max_step_cells, stall_speed_fraction,
max_length_factor, max_backtrack_fraction, max_time_factor, max_steps_per_cell; [study]
resolution_study, cells_per_diameter (three, increasing). Unknown keys are errors.

Writes under --out: pack/ (the `pack` outputs), loose/ and dense/ (the `flow` and `trace`
outputs), resolution/ (the study), report.md and report.json (Table 1 beside the paper's,
the paper's inconsistencies, Kozeny–Carman, Hazen and Chapuis beside the simulated K, the
resolution, the plots), run.json (the configuration and the stages done).

A failed or interrupted stage leaves the finished ones intact; --resume continues after
the last finished stage and refuses when the configuration changed, except [study]
(or --resolution-study): a study added to or changed in a finished run runs alone. A fresh run into a
folder that holds an earlier run removes that run's outputs first.";

const COUPLE_HELP: &str = "Spheres settling through a resolved fluid (SIMSOLS §2.3, Figs. 4–5).

DEM spheres (Hertz–Mindlin contacts, the box bottom as a wall) move through an
incompressible Newtonian fluid in a closed box with no-slip walls, resolved on the MAC grid:
each face inside a sphere moves with it, the faces beside it see its surface at its true
distance, and the fluid's viscous step and the spheres' velocities are solved together
(exact momentum exchange, stable for any density ratio). The fluid step is limited by
advection only (Crank–Nicolson viscous terms, TVD advection); the DEM takes its own
sub-steps with the hydrodynamic force held, and a normal lubrication force acts across
gaps narrower than one cell.

Without CONFIG the built-in default runs: ten Cate et al. (2002) case E2, a nylon sphere
settling in silicone oil, at 6 cells per diameter (about 1.5 minutes on two cores).
Sections: [fluid] density_kg_m3, viscosity_pa_s; [box] size_m (x, y, z), cell_size_m;
[particles] density_kg_m3, youngs_modulus_pa, poisson_ratio, friction, restitution;
[[sphere]] position_m, diameter_m (one table per sphere); [run] duration_s,
frame_interval_s, cfl, max_dt_s; [reference] source, terminal_velocity_m_s. Unknown keys
are errors.

Writes under --out: particles.csv (every step: time, id, position, velocity, hydrodynamic
force and torque), frames/particles_NNNN.vtp and frames/fluid_NNNN.vti (velocity and
pressure) every frame_interval_s, couple.pvd (the time series for ParaView), height.png
and velocity.png (the tracked spheres against time, with the measured terminal velocity),
summary.json (largest speed, Reynolds number, the reference and its error, steps, time per
step), checkpoint.bin (the state to continue from). Files are rewritten whole at every
frame, so an interrupted run keeps the frames it finished, and --resume continues it from
its last checkpoint, byte for byte as if it had not stopped (a longer --duration-s extends
a finished run; any other change of the experiment is refused).";

const PACK_HELP: &str = "Prepare a granular sample the way a laboratory does.

The spheres are drawn from a mass-based sieve curve, deposited layer by layer into a
cylindrical mould under gravity (loosest state, e_max), then densified on a vibrating
table under a surcharge plate (ASTM D4253: 60 Hz, 0.33 mm double amplitude, 14 kPa;
densest state, e_min).

Without CONFIG the built-in quick experiment runs (see `porelab config`). The TOML keys
carry their units (diameter_mm, surcharge_kpa, frequency_hz, ...); unknown keys are
errors. Sections: [mould] diameter_mm; [sample] height_mm; [psd] diameters_mm,
percent_passing; [particles] and [wall] youngs_modulus_pa, poisson_ratio, density_kg_m3,
friction, rolling_friction, restitution; [contact] model = \"hertz_mindlin\" |
\"linear_spring_dashpot\" (+ normal_stiffness_n_m, tangential_stiffness_n_m); [time]
time_step_s; [deposition] layer_thickness_mm, placement_solid_fraction, drop_gap_mm,
steady_speed_m_s, check_interval_s, max_layer_time_s; [vibration] frequency_hz,
double_amplitude_mm, surcharge_kpa, plate_mass_kg, duration_s, ramp_down_s,
settle_after_s, unload_to_kpa, record_interval_s, preload_max_time_s; [output]
slice_thickness_mm, radial_bins; and seed at the top level.

Writes under --out: packing_loose.csv/.vtp, packing_dense.csv/.vtp, vibration.csv/.png,
void_ratio_profile.csv/.png, radial_porosity.csv/.png, psd.csv/.png, summary.json.
Each file is written whole or not at all, as soon as its stage ends, so an interrupted
run keeps every finished stage. While it runs, pack_checkpoint.bin holds the state every
--checkpoint-interval-s and where Ctrl-C or SIGTERM stops it: --resume continues the
run from it, bit for bit the uninterrupted run.";

const FLOW_HELP: &str = "Simulate the flow of water through every pore of a sample.

Input: a sphere packing (--packing, CSV x,y,z,radius in m, as written by `porelab pack`)
or a segmented image (--image: raw 8-bit with --dims X,Y,Z, or a multi-page TIFF; 0 = pore,
anything else = solid; --voxel-size-m, the voxel edge in m).

Permeameter mode (default): the sample between two fluid reservoirs along the flow axis,
in its cylindrical mould (packings; diameter from --mould-diameter-m, the pack summary.json
beside the packing, or the outermost sphere) or with sealed sides (images), with a pressure
drop --pressure-drop-pa (40 Pa) across the sample. Periodic mode (--periodic): one period of
a periodic medium (packings need --box-m), driven by a body force equivalent to a mean
pressure gradient.

Resolution: --cells-per-diameter cells per smallest sphere diameter (default 8) or
--voxel-size-m. Length flags carry their unit (m) in the name, as the experiment files
do (old names without the unit still work). The grid size, memory and time are estimated and printed first; a grid that
would not fit in memory is refused. Solver: steady Stokes by MINRES (default) or the
transient Navier–Stokes equations with inertia (--solver navier-stokes).

Writes under --out: summary.json (permeability_m2, hydraulic_conductivity_m_s, the SIMSOLS
convention, velocities, Reynolds number, hydraulic tortuosity, grid, convergence, time,
memory), flow.vti (solid fraction, pressure, cell-centred velocity for ParaView),
convergence.csv/.png, flow_field.bin (the exact face velocities, for `porelab trace`).
With --streamlines N, also the streamline outputs of `porelab trace` (see its help).
summary.json is written last: a folder without it holds no result.";

const TRACE_HELP: &str = "Trace streamlines through a solved flow field (SIMSOLS §3, Figs. 10–12).

Reads FLOW_DIR/flow_field.bin, written by every `porelab flow` run. Seeds are laid on the
inlet face of the sample, on a uniform grid (default, as in SIMSOLS) or with a density
proportional to the local inlet flux (--seeding flux-weighted); seeds in the solid are
skipped and counted. Each seed is traced by an adaptive Runge–Kutta integrator
(Dormand–Prince 5(4), local error --trace-tolerance-cells per step) through the staggered
velocity field until it reaches the outlet face; a streamline that stalls, runs into a
wall, goes back against the flow, or grows longer than 10 sample lengths is counted by
its fate, never dropped.

Per streamline: the 3D length and the lengths of its projections onto the two planes
that contain the flow axis, their tortuosities (length / sample length), the travel time.
Statistics: mean, standard deviation, flux-weighted mean, 30-bin histograms.

Writes under --out (default FLOW_DIR): trace.json, streamlines.csv (one row per
streamline), streamlines.vtp (polylines with speed, tortuosity and fate, for ParaView),
tortuosity_histogram.png, and streamlines_<plane>.png, the projections of the streamlines
seeded in the middle band of the sample (SIMSOLS Figs. 10–11).";

/// Runs the command line of this process and exits with its status.
pub fn main() {
    let cli = Cli::parse();
    // The long runs stop at a safe point on Ctrl-C or SIGTERM (the pack
    // with a checkpoint); the benchmarks and `config` end at once.
    if !matches!(cli.command, Command::Bench(_) | Command::Config { .. }) {
        signals::stop_on_signals();
    }
    let result: Result<()> = match cli.command {
        Command::Run(args) => run::run(args),
        Command::Pack(args) => pack::run(args),
        Command::Rev(args) => rev::run(args),
        Command::Flow(args) => flow::run(args),
        Command::Trace(args) => trace::run(args),
        Command::Couple(args) => couple::run(args),
        Command::Clay(cmd) => clay::run(cmd),
        Command::Bench(cmd) => bench::run(cmd),
        Command::Config { kind } => {
            print!(
                "{}",
                match kind {
                    ConfigKind::Pack => config::QUICK_TOML,
                    ConfigKind::Run => run::DEFAULT_RUN_TOML,
                    ConfigKind::Clay => consolidate::DEFAULT_TOML,
                    ConfigKind::Couple => couple::DEFAULT_TOML,
                }
            );
            Ok(())
        }
    };
    if let Err(e) = result {
        eprintln!("error: {e:#}");
        std::process::exit(exit_code(&e));
    }
}

/// Builds the rayon pool for `--threads` (0 = all cores).
pub fn thread_pool(threads: usize) -> Result<rayon::ThreadPool> {
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    let most = (16 * cores).max(64);
    if threads > most {
        return Err(anyhow::anyhow!(
            "--threads {threads}: this machine has {cores} cores; give at most {most} (0 uses every core)"
        ));
    }
    progress::inherited(rayon::ThreadPoolBuilder::new().num_threads(threads))
        .build()
        .map_err(|e| anyhow::anyhow!("cannot start {threads} threads: {e}"))
}

/// Creates the output folder and checks it is writable, before any work starts.
/// The temporary files of writes that a killed run (SIGKILL, a power cut)
/// left half written are removed: the files they were to replace are whole
/// (see [`porelab::io::write_atomic`]).
pub fn prepare_out_dir(out: &std::path::Path) -> Result<()> {
    std::fs::create_dir_all(out)
        .map_err(|e| anyhow::anyhow!("cannot create the output folder {}: {e}", out.display()))?;
    let probe = out.join(".porelab-write-test");
    std::fs::write(&probe, b"")
        .map_err(|e| anyhow::anyhow!("the output folder {} is not writable: {e}", out.display()))?;
    let _ = std::fs::remove_file(probe);
    for e in std::fs::read_dir(out).into_iter().flatten().flatten() {
        let name = e.file_name().to_string_lossy().to_string();
        if name.starts_with('.') && name.ends_with(".partial") && e.path().is_file() {
            let _ = std::fs::remove_file(e.path());
        }
    }
    Ok(())
}

/// Removes from `out` the files a subcommand writes — the names in `names`
/// and, for each (prefix, suffix) of `patterns`, every file named like them —
/// so that a failed or interrupted run leaves no result of an earlier run
/// beside its own. Nothing else in the folder is touched.
pub fn clear_outputs(
    out: &std::path::Path,
    names: &[&str],
    patterns: &[(&str, &str)],
) -> Result<()> {
    let Ok(entries) = std::fs::read_dir(out) else {
        return Ok(());
    };
    for e in entries.flatten() {
        let name = e.file_name().to_string_lossy().to_string();
        // Temporary files of an interrupted atomic write (".NAME.partial") too.
        let owned = names.contains(&name.as_str())
            || (name.starts_with('.') && name.ends_with(".partial"))
            || patterns
                .iter()
                .any(|(p, s)| name.starts_with(p) && name.ends_with(s));
        if owned && e.path().is_file() {
            std::fs::remove_file(e.path()).map_err(|err| {
                anyhow::anyhow!("cannot remove the earlier {}: {err}", e.path().display())
            })?;
        }
    }
    Ok(())
}

/// Adds the porelab version and this process's command line to a summary.
pub fn provenance(v: &mut serde_json::Value) {
    if let Some(o) = v.as_object_mut() {
        o.insert(
            "porelab_version".into(),
            serde_json::json!(env!("CARGO_PKG_VERSION")),
        );
        o.insert(
            "command_line".into(),
            serde_json::json!(std::env::args().collect::<Vec<_>>()),
        );
    }
}

/// Exit status of bad input: a file, key, value or option that is not allowed.
pub const EXIT_BAD_INPUT: i32 = 2;
/// Exit status of a numerical failure: a solver produced NaN, Inf or diverged.
pub const EXIT_NUMERICAL: i32 = 3;
/// Exit status of a run that ended unconverged or out of equilibrium; its
/// files are written and say so.
pub const EXIT_NOT_CONVERGED: i32 = 4;
/// Exit status of a run stopped by Ctrl-C (128 + SIGINT), the shell's convention.
pub const EXIT_INTERRUPTED: i32 = 130;

/// A run that finished without meeting its convergence or equilibrium
/// criterion: its outputs are written (and say so), the exit status is
/// [`EXIT_NOT_CONVERGED`].
#[derive(Debug)]
pub struct NotConverged(pub String);

impl std::fmt::Display for NotConverged {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for NotConverged {}

/// The exit status of an error (see docs/guide.md, *Exit status*).
pub fn exit_code(e: &anyhow::Error) -> i32 {
    // A run a signal asked to stop ends on the library's interruption.
    if let Some(status) = signals::stopped_status() {
        return status;
    }
    if let Some(porelab::Error::Interrupted) = e.downcast_ref::<porelab::Error>() {
        return EXIT_INTERRUPTED;
    }
    if e.downcast_ref::<NotConverged>().is_some() {
        return EXIT_NOT_CONVERGED;
    }
    if let Some(porelab::Error::Numerical { .. }) = e.downcast_ref::<porelab::Error>() {
        return EXIT_NUMERICAL;
    }
    EXIT_BAD_INPUT
}

#[cfg(test)]
mod tests {
    /// A folder a killed run left: its half-written temporary file goes, the
    /// whole files and anything not porelab's stay.
    #[test]
    fn preparing_a_folder_removes_the_part_files_of_a_killed_run() {
        let dir = std::env::temp_dir().join(format!("porelab-partial-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        for name in [".summary.json.partial", "summary.json", "notes.partial"] {
            std::fs::write(dir.join(name), b"x").unwrap();
        }
        super::prepare_out_dir(&dir).unwrap();
        let mut left: Vec<String> = std::fs::read_dir(&dir)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().to_string())
            .collect();
        left.sort();
        assert_eq!(left, ["notes.partial", "summary.json"]);
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
