//! The `porelab` binary end to end: the built-in quick experiment, its files
//! (read back, VTK files through the VTK library), and clear errors for bad input.

use std::path::Path;
use std::process::Command;

mod common;
use common::{porelab, scratch};

/// Runs `porelab pack` on a config text and returns (exit code, stderr).
fn pack_with(config: &str, name: &str) -> (i32, String) {
    let dir = scratch(name);
    let cfg = dir.join("exp.toml");
    std::fs::write(&cfg, config).unwrap();
    let out = porelab()
        .args([
            "pack",
            cfg.to_str().unwrap(),
            "--out",
            dir.join("out").to_str().unwrap(),
            "--quiet",
        ])
        .output()
        .unwrap();
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stderr).to_string(),
    )
}

fn quick() -> String {
    let out = porelab().arg("config").output().unwrap();
    String::from_utf8(out.stdout).unwrap()
}

fn assert_refused(config: &str, name: &str, expect: &[&str]) {
    let (code, err) = pack_with(config, name);
    assert_eq!(code, 2, "{name}: exit code {code}, stderr: {err}");
    for e in expect {
        assert!(
            err.contains(e),
            "{name}: `{e}` missing from the message: {err}"
        );
    }
    assert!(!err.contains("panicked"), "{name}: {err}");
}

#[test]
fn bad_input_gets_a_clear_error() {
    let q = quick();
    // No sieve curve at all.
    let start = q.find("[psd]").unwrap();
    let end = q.find("[particles]").unwrap();
    let no_psd = format!("{}{}", &q[..start], &q[end..]);
    assert_refused(&no_psd, "no-psd", &["exp.toml", "missing field `psd`"]);
    // Non-monotonic curve.
    let bad = q.replace(
        "percent_passing = [0.0, 30.0, 70.0, 100.0]",
        "percent_passing = [0.0, 70.0, 30.0, 100.0]",
    );
    assert_refused(
        &bad,
        "non-monotonic",
        &["exp.toml", "[psd] percent_passing[2]", "cannot decrease"],
    );
    // Negative diameter.
    let bad = q.replace(
        "diameters_mm    = [0.8, 1.0, 1.25, 1.6]",
        "diameters_mm    = [-0.8, 1.0, 1.25, 1.6]",
    );
    assert_refused(&bad, "negative", &["[psd] diameters_mm[0]", "-0.8", "> 0"]);
    // Mould smaller than the largest particle.
    let bad = q.replace("diameter_mm = 12.0", "diameter_mm = 1.0");
    assert_refused(
        &bad,
        "small-mould",
        &[
            "[mould] diameter_mm = 1",
            "twice as wide as the largest particle",
        ],
    );
    // Unknown key.
    let bad = q.replace("[vibration]\n", "[vibration]\nfrequency_hertz = 50.0\n");
    assert_refused(
        &bad,
        "unknown-key",
        &["exp.toml", "unknown field `frequency_hertz`"],
    );
    // A spin-down longer than the vibration it ends.
    let bad = q.replace(
        "duration_s = 0.5\n",
        "duration_s = 0.5\nramp_down_s = 0.8\n",
    );
    assert_refused(
        &bad,
        "ramp",
        &["[vibration] ramp_down_s = 0.8", "duration_s = 0.5 s"],
    );
    // Unloading to more than the surcharge.
    let bad = q.replace(
        "duration_s = 0.5\n",
        "duration_s = 0.5\nunload_to_kpa = 20.0\n",
    );
    assert_refused(
        &bad,
        "unload",
        &["[vibration] unload_to_kpa = 20", "surcharge = 14000 Pa"],
    );
    // Unknown contact model.
    let bad = q.replace("model = \"hertz_mindlin\"", "model = \"hooke\"");
    assert_refused(
        &bad,
        "model",
        &["[contact] model = \"hooke\"", "linear_spring_dashpot"],
    );
    // Unstable time step.
    let bad = q.replace("# time_step_s = 2e-6", "time_step_s = 1e-3");
    assert_refused(
        &bad,
        "dt",
        &["[time] time_step_s", "unstable", "must not exceed"],
    );
}

/// `--resume` without a checkpoint, with a file that is not one, and a
/// negative checkpoint interval are refused, naming the file or the value.
#[test]
fn a_resume_without_a_checkpoint_is_refused() {
    let dir = scratch("resume-bad");
    let run = |args: &[&str]| {
        let out = porelab().args(args).output().unwrap();
        let err = String::from_utf8_lossy(&out.stderr).to_string();
        assert!(!err.contains("panicked"), "{err}");
        (out.status.code().unwrap_or(-1), err)
    };
    let out = dir.join("out");
    let o = out.to_str().unwrap();
    let (code, err) = run(&["pack", "--out", o, "--resume", "--quiet"]);
    assert_eq!(code, 2, "{err}");
    assert!(
        err.contains("--resume: cannot read") && err.contains("pack_checkpoint.bin"),
        "{err}"
    );
    std::fs::write(out.join("pack_checkpoint.bin"), "{\"format\": 1}\n").unwrap();
    let (code, err) = run(&["pack", "--out", o, "--resume", "--quiet"]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("not a porelab pack checkpoint"), "{err}");
    let (code, err) = run(&["pack", "--out", o, "--checkpoint-interval-s=-1"]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("--checkpoint-interval-s -1"), "{err}");
}

#[test]
fn an_unwritable_output_folder_is_refused_before_any_work() {
    let dir = scratch("unwritable");
    let file = dir.join("a-file");
    std::fs::write(&file, b"x").unwrap();
    let out = porelab()
        .args([
            "pack",
            "--out",
            file.join("sub").to_str().unwrap(),
            "--quiet",
        ])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(err.contains("cannot create the output folder"), "{err}");
}

fn read_summary(dir: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap()
}

/// The built-in experiment (softened beads) runs, writes every file, and gives plausible numbers:
/// glass beads poured and vibrated have 0.55 < e < 0.85 (ASTM D4253/4254 ranges for
/// uniform beads: e_max ≈ 0.70–0.80, e_min ≈ 0.55–0.62), the dense state is denser by
/// a few percent to tens of percent of e, and the VTK files open in VTK.
#[test]
fn quick_experiment_writes_a_consistent_report() {
    // The built-in experiment with the softer beads of before issue #13 (E =
    // 5e7 Pa, as the plumbing tests keep): 4.5× fewer steps. The examples'
    // 1e9 is for the physics (docs/physics.md, the stiffness study).
    let soft = quick().replace("youngs_modulus_pa = 1e9", "youngs_modulus_pa = 5e7");
    assert_eq!(soft.matches("youngs_modulus_pa = 5e7").count(), 2);
    let cfg_dir = scratch("quick-config");
    let cfg = cfg_dir.join("quick_soft.toml");
    std::fs::write(&cfg, soft).unwrap();
    let dir = scratch("quick");
    let out = porelab()
        .args([
            "pack",
            cfg.to_str().unwrap(),
            "--out",
            dir.to_str().unwrap(),
            "--quiet",
            "--threads",
            "2",
        ])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    for f in [
        "packing_loose.csv",
        "packing_dense.csv",
        "packing_loose.vtp",
        "packing_dense.vtp",
        "vibration.csv",
        "vibration.png",
        "void_ratio_profile.csv",
        "void_ratio_profile.png",
        "radial_porosity.csv",
        "radial_porosity.png",
        "psd.csv",
        "psd.png",
        "summary.json",
    ] {
        let m = std::fs::metadata(dir.join(f)).unwrap_or_else(|_| panic!("{f} missing"));
        assert!(m.len() > 0, "{f} is empty");
    }
    let s = read_summary(&dir);
    for k in [
        "n_particles",
        "void_ratio_loose",
        "void_ratio_dense",
        "height_loose_m",
        "height_dense_m",
        "container_diameter_m",
        "d10_m",
        "d50_m",
        "d60_m",
        "uniformity_coefficient",
        "time_step_s",
        "simulated_time_s",
        "wall_time_s",
        "config",
    ] {
        assert!(!s[k].is_null(), "summary.json lacks {k}");
    }
    let (e_loose, e_dense) = (
        s["void_ratio_loose"].as_f64().unwrap(),
        s["void_ratio_dense"].as_f64().unwrap(),
    );
    assert!((0.6..0.85).contains(&e_loose), "e_loose = {e_loose}");
    assert!((0.55..0.8).contains(&e_dense), "e_dense = {e_dense}");
    let (i_loose, i_dense) = (
        s["void_ratio_loose_interior"].as_f64().unwrap(),
        s["void_ratio_dense_interior"].as_f64().unwrap(),
    );
    let drop = (i_loose - i_dense) / i_loose;
    assert!(
        (0.02..0.3).contains(&drop),
        "interior void ratio {i_loose} → {i_dense}"
    );

    // The packing files read back with the library's reader and agree with the summary.
    let loose = porelab::io::packing::read_packing(&dir.join("packing_loose.csv")).unwrap();
    assert_eq!(loose.len() as u64, s["n_particles"].as_u64().unwrap());
    let r_min = loose.iter().map(|p| p.radius).fold(f64::INFINITY, f64::min);
    let r_max = loose.iter().map(|p| p.radius).fold(0.0, f64::max);
    assert!(r_min >= 0.4e-3 * (1.0 - 1e-9) && r_max <= 0.8e-3 * (1.0 + 1e-9));
    assert!(loose
        .iter()
        .all(|p| p.pos.z > 0.0 && p.pos.x.hypot(p.pos.y) < 6e-3));

    // VTK files through the VTK library (installed by .ci/run: pip install vtk).
    if std::env::var_os("PORELAB_SKIP_VTK").is_some() {
        eprintln!("PORELAB_SKIP_VTK set: VTK reader check skipped");
        return;
    }
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/vtk_read.py");
    let run = Command::new("python3")
        .arg(&script)
        .arg(dir.join("packing_loose.vtp"))
        .arg(dir.join("packing_dense.vtp"))
        .output()
        .expect("python3 is needed for the VTK reader check");
    let text = String::from_utf8_lossy(&run.stdout).to_string();
    assert!(
        run.status.success(),
        "VTK reader failed (install it with `pip install vtk`, or set PORELAB_SKIP_VTK=1): {}{}",
        text,
        String::from_utf8_lossy(&run.stderr)
    );
    let n = loose.len();
    for line in text.lines() {
        assert!(line.contains(&format!("points={n} verts={n}")), "{line}");
        assert!(line.contains("arrays=radius,velocity,layer"), "{line}");
        assert!(
            line.contains(&format!("radius={r_min:?},{r_max:?}")) || line.contains("packing_dense"),
            "{line}"
        );
    }
}

/// `[vibration] unload_to_kpa`: the surcharge weight is lifted off before the
/// height is read. The sample gives back its elastic compression, so the plate
/// rises from where it stood under 14 kPa and comes to rest on the sample; the
/// summary keeps both readings, and the terminal names them. Its stderr is not
/// a terminal: the progress comes as plain lines (here at every update).
#[test]
fn unloading_reads_e_min_on_a_light_plate() {
    let q = quick()
        .replace("diameter_mm = 12.0", "diameter_mm = 7.0")
        .replace("height_mm = 8.0 ", "height_mm = 4.0 ")
        .replace(
            "duration_s = 0.5\n",
            "duration_s = 0.1\nunload_to_kpa = 1.0\n",
        );
    let dir = scratch("unload");
    let cfg = dir.join("exp.toml");
    std::fs::write(&cfg, &q).unwrap();
    let out = porelab()
        .args(["pack", cfg.to_str().unwrap(), "--out"])
        .arg(dir.join("out"))
        .args(["--threads", "2"])
        .env("PORELAB_PROGRESS_INTERVAL_S", "0")
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{err}");
    assert!(
        err.contains("e_min read unloaded to 1.000 kPa; under the full surcharge it was"),
        "{err}"
    );
    for (stage, unit) in [
        ("deposition", "µm · layer "),
        ("vibration", "ms · Vibration · height "),
    ] {
        assert!(
            err.lines()
                .any(|l| l.starts_with(&format!("  {stage}: ")) && l.contains(unit)),
            "no plain progress line of the {stage}: {err}"
        );
    }
    let s = read_summary(&dir.join("out"));
    let v = &s["vibration"];
    assert_eq!(v["unload"]["steady"], true, "{v}");
    let (loaded, unloaded) = (
        v["height_under_surcharge_m"].as_f64().unwrap(),
        v["height_final_m"].as_f64().unwrap(),
    );
    // Rebound of the order of the loaded overlaps (≤ 1 % of a radius per bead
    // layer), not a lift-off of the plate.
    assert!(
        unloaded > loaded && unloaded - loaded < 0.05e-3,
        "plate {loaded} m loaded, {unloaded} m unloaded"
    );
    let (e, e_loaded) = (
        s["void_ratio_dense"].as_f64().unwrap(),
        s["void_ratio_under_surcharge_after_vibration"]
            .as_f64()
            .unwrap(),
    );
    assert!(e > e_loaded, "e_min {e} unloaded, {e_loaded} loaded");
    // The plate dips below where it stood before vibration (same top convention).
    assert!(
        s["void_ratio_lowest_during_vibration"].as_f64().unwrap()
            < s["void_ratio_under_surcharge_before_vibration"]
                .as_f64()
                .unwrap()
    );
}
