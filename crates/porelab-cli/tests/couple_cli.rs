//! `porelab couple`: the built-in ten Cate E2 experiment end to end, its
//! outputs read back (VTK by the VTK library), and bad experiments refused.

mod common;
use common::*;

/// Issue #12: ten Cate et al. (2002) E2 at 6 cells per diameter, the coarse
/// case of CI. The largest settling speed is within 5 % of ten Cate's
/// Table 1 value, 0.060 m/s (−2.4 % on this grid), the sphere stops on the bottom (its
/// centre within 2 % of a radius of z = R, at rest) and every output is
/// whole: a row per step, frames every 0.1 s that VTK reads, the plots.
#[test]
fn couple_settles_the_ten_cate_e2_sphere() {
    let out = scratch("couple-e2");
    let (code, _, err) = run(&["couple", "--out", out.to_str().unwrap(), "--quiet"]);
    assert_eq!(code, 0, "{err}");
    let s = summary(&out);
    let e = s["reference"]["relative_error"].as_f64().unwrap();
    assert!(
        e.abs() < 0.05,
        "terminal velocity off by {:+.1} %",
        100.0 * e
    );
    let steps = s["steps"].as_u64().unwrap() as usize;
    let csv = std::fs::read_to_string(out.join("particles.csv")).unwrap();
    let rows: Vec<&str> = csv.lines().collect();
    assert_eq!(
        rows.len(),
        steps + 2,
        "header, release and one row per step"
    );
    let last: Vec<f64> = rows
        .last()
        .unwrap()
        .split(',')
        .map(|x| x.parse().unwrap())
        .collect();
    let r = 0.0075;
    assert!((last[4] - r).abs() < 0.02 * r, "final height {}", last[4]);
    assert!(last[7].abs() < 1e-3, "final velocity {}", last[7]);
    for f in ["height.png", "velocity.png", "couple.pvd"] {
        assert!(out.join(f).is_file(), "{f}");
    }
    let pvd = std::fs::read_to_string(out.join("couple.pvd")).unwrap();
    assert_eq!(pvd.matches("<DataSet").count(), 2 * 31, "{pvd}");
    let frames = out.join("frames");
    if let Some(text) = vtk_check(&[
        frames.join("fluid_0010.vti"),
        frames.join("particles_0010.vtp"),
    ]) {
        assert!(text.contains("cells=40x40x64"), "{text}");
        assert!(text.contains("solid=0.0,1.0"), "{text}");
        assert!(text.contains("points=1 verts=1"), "{text}");
    }
}

/// Bad experiments are refused before any work (exit 2), naming the key.
#[test]
fn couple_rejects_bad_experiments() {
    let dir = scratch("couple-bad");
    let base = example("settling_sphere.toml");
    let cases = [
        (
            "viscosity_pa_s = 0.212",
            "viscosity_pa_s = 0.212\nviscosity = 1",
            "unknown field `viscosity`",
        ),
        (
            "cell_size_m = 0.0025",
            "cell_size_m = 0.003",
            "box.size_m[0]",
        ),
        (
            "cell_size_m = 0.0025",
            "cell_size_m = 0.005",
            "sphere[0].diameter_m",
        ),
        (
            "position_m = [0.05, 0.05, 0.1275]",
            "position_m = [0.05, 0.05, 0.159]",
            "sphere[0].position_m[2]",
        ),
        (
            "viscosity_pa_s = 0.212",
            "viscosity_pa_s = -1",
            "fluid.viscosity_pa_s",
        ),
        ("cfl = 0.3", "cfl = 3", "run.cfl"),
    ];
    for (k, (from, to, message)) in cases.iter().enumerate() {
        assert!(base.contains(from));
        let file = dir.join(format!("bad_{k}.toml"));
        std::fs::write(&file, base.replacen(from, to, 1)).unwrap();
        let (code, _, err) = run(&[
            "couple",
            file.to_str().unwrap(),
            "--out",
            dir.join("out").to_str().unwrap(),
        ]);
        assert_eq!(code, 2, "{to}: {err}");
        assert!(err.contains(message) && err.contains("bad_"), "{to}: {err}");
        assert!(!dir.join("out/summary.json").exists());
    }
}

/// `examples/sedimentation.toml` shrunk to 24 beads in a 9.6 × 9.6 × 20 mm
/// box, with further replacements.
fn small_sedimentation(more: &[(&str, &str)]) -> String {
    let mut t = example("sedimentation.toml");
    let shrink = [
        (
            "size_m = [0.016, 0.016, 0.044]",
            "size_m = [0.0096, 0.0096, 0.02]",
        ),
        ("count = 300", "count = 24"),
        ("z_range_m = [0.005, 0.0436]", "z_range_m = [0.004, 0.0196]"),
    ];
    for (from, to) in shrink.iter().chain(more) {
        assert!(t.contains(from), "{from}");
        t = t.replacen(from, to, 1);
    }
    t
}

/// Issue #12: beads of a `[cloud]` settle through the fluid into the box
/// (its bottom and sides are DEM walls) until at rest, and the bed is
/// measured beside the same beads deposited dry: both at rest, every bead
/// inside the box, void ratios of a granular bed (0.3 < e < 3) with a
/// profile whose solid fractions lie in (0, 1), the wet deposition slower
/// than the dry one; bed_profile.csv and .png and dry_bed.vtp (read by VTK)
/// are written.
#[test]
fn couple_sediments_a_cloud_of_beads_and_measures_the_bed() {
    let dir = scratch("couple-sediment");
    let cfg = dir.join("sediment.toml");
    std::fs::write(&cfg, small_sedimentation(&[])).unwrap();
    let out = dir.join("out");
    let (code, _, err) = run(&[
        "couple",
        cfg.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--quiet",
    ]);
    assert_eq!(code, 0, "{err}");
    let s = summary(&out);
    let bed = &s["bed"];
    for which in ["wet", "dry"] {
        let m = &bed[which];
        assert_eq!(m["at_rest"], true, "{which}: {m}");
        let e = m["void_ratio"].as_f64().unwrap();
        assert!(e > 0.3 && e < 3.0, "{which}: e = {e}");
        for sl in m["profile"].as_array().unwrap() {
            let f = sl["solid_fraction"].as_f64().unwrap();
            assert!(f > 0.0 && f < 1.0, "{which}: {sl}");
        }
    }
    assert!(
        bed["wet"]["time_s"].as_f64().unwrap() > bed["dry"]["time_s"].as_f64().unwrap(),
        "{bed}"
    );
    let change = bed["void_ratio_change"].as_f64().unwrap();
    let (wet, dry) = (
        bed["wet"]["void_ratio"].as_f64().unwrap(),
        bed["dry"]["void_ratio"].as_f64().unwrap(),
    );
    assert!((change - (wet - dry)).abs() < 1e-12);
    let csv = std::fs::read_to_string(out.join("particles.csv")).unwrap();
    for row in csv.lines().skip(1) {
        let v: Vec<f64> = row.split(',').map(|x| x.parse().unwrap()).collect();
        // Within the walls, to the contact overlap (1 % of the smallest radius).
        let tol = 0.01 * 0.0009;
        for (a, l) in [(2usize, 0.0096), (3, 0.0096), (4, 0.02)] {
            assert!(v[a] > 0.0009 - tol && v[a] < l - 0.0009 + tol, "{row}");
        }
    }
    let profile = std::fs::read_to_string(out.join("bed_profile.csv")).unwrap();
    assert!(profile.starts_with("bed,z_lo_m,z_hi_m,solid_fraction,void_ratio\n"));
    assert!(
        profile.contains("\nwet,") && profile.contains("\ndry,"),
        "{profile}"
    );
    assert!(out.join("bed_profile.png").is_file());
    if let Some(text) = vtk_check(&[out.join("dry_bed.vtp")]) {
        assert!(text.contains("points=24 verts=24"), "{text}");
    }
}

/// A cloud that cannot be placed, or is given badly, is refused before any
/// work (exit 2), naming the key.
#[test]
fn couple_rejects_bad_clouds() {
    let dir = scratch("couple-bad-cloud");
    let cases: [(&[(&str, &str)], &str); 5] = [
        (&[("count = 24", "count = 400")], "cloud.count"),
        (
            &[(
                "diameter_m = [0.0018, 0.0022]",
                "diameter_m = [0.0022, 0.0018]",
            )],
            "cloud.diameter_m[1]",
        ),
        (
            &[("z_range_m = [0.004, 0.0196]", "z_range_m = [0.004, 0.03]")],
            "cloud.z_range_m[1]",
        ),
        (
            &[("seed = 1", "seed = 1\nspacing = 2")],
            "unknown field `spacing`",
        ),
        (
            &[(
                "dry_comparison = true",
                "dry_comparison = true\nrest_speed_m_s = 0",
            )],
            "bed.rest_speed_m_s",
        ),
    ];
    for (k, (more, message)) in cases.iter().enumerate() {
        let file = dir.join(format!("bad_{k}.toml"));
        std::fs::write(&file, small_sedimentation(more)).unwrap();
        let (code, _, err) = run(&[
            "couple",
            file.to_str().unwrap(),
            "--out",
            dir.join("out").to_str().unwrap(),
        ]);
        assert_eq!(code, 2, "{message}: {err}");
        assert!(
            err.contains(message) && err.contains("bad_"),
            "{message}: {err}"
        );
        assert!(!dir.join("out/summary.json").exists());
    }
}

/// A killed run continued with --resume from its last checkpoint gives the
/// uninterrupted run's particles.csv, couple.pvd and frames byte for byte; a
/// longer --duration-s extends a finished run; a changed experiment or a
/// folder without a checkpoint is refused.
#[test]
fn couple_resumes_from_its_last_checkpoint() {
    let dir = scratch("couple-resume");
    let (whole, cut) = (dir.join("whole"), dir.join("cut"));
    let args = |out: &std::path::Path, d: &str| {
        vec![
            "couple".to_string(),
            "--duration-s".into(),
            d.into(),
            "--out".into(),
            out.to_str().unwrap().into(),
            "--quiet".into(),
        ]
    };
    let run_args = |a: Vec<String>| run(&a.iter().map(|s| s.as_str()).collect::<Vec<_>>());
    let (code, _, err) = run_args(args(&whole, "0.4"));
    assert_eq!(code, 0, "{err}");
    // Killed once its first checkpoint (t = 0.1 s) is written.
    let mut child = porelab()
        .args(args(&cut, "0.4"))
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .spawn()
        .unwrap();
    let t0 = std::time::Instant::now();
    while !cut.join("checkpoint.bin").exists() && t0.elapsed().as_secs() < 60 {
        std::thread::sleep(std::time::Duration::from_millis(50));
    }
    let _ = child.kill();
    child.wait().unwrap();
    assert!(
        !cut.join("summary.json").exists(),
        "the run finished before the kill"
    );
    let mut resume = args(&cut, "0.4");
    resume.push("--resume".into());
    let (code, _, err) = run_args(resume);
    assert_eq!(code, 0, "{err}");
    assert_same_files(
        &whole,
        &cut,
        &[
            "particles.csv",
            "couple.pvd",
            "frames/fluid_0004.vti",
            "frames/particles_0004.vtp",
        ],
    );
    // A finished run extended.
    let mut longer = args(&cut, "0.5");
    longer.push("--resume".into());
    let (code, _, err) = run_args(longer);
    assert_eq!(code, 0, "{err}");
    let t = summary(&cut)["simulated_time_s"].as_f64().unwrap();
    assert!((t - 0.5).abs() < 1e-9, "{t}");
    // A changed experiment, and no checkpoint.
    let changed = dir.join("changed.toml");
    std::fs::write(
        &changed,
        example("settling_sphere.toml").replace("viscosity_pa_s = 0.212", "viscosity_pa_s = 0.3"),
    )
    .unwrap();
    let (code, _, err) = run(&[
        "couple",
        changed.to_str().unwrap(),
        "--out",
        cut.to_str().unwrap(),
        "--resume",
    ]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("another experiment"), "{err}");
    let (code, _, err) = run(&[
        "couple",
        "--out",
        dir.join("empty").to_str().unwrap(),
        "--resume",
    ]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("checkpoint.bin"), "{err}");
}

/// Ctrl-C between two frames (frames 0.3 s apart, the stop after 30 ms of
/// simulated time): the run writes particles.csv and its checkpoint where
/// the stop lands, not at the last frame, says so and exits with 130;
/// `--resume` then ends with the uninterrupted run's files, byte for byte.
#[cfg(unix)]
#[test]
fn ctrl_c_between_frames_keeps_the_run_where_it_stands() {
    use std::io::BufRead;
    let dir = scratch("couple-ctrl-c");
    let cfg = dir.join("sparse_frames.toml");
    let text = example("settling_sphere.toml");
    assert!(text.contains("frame_interval_s = 0.1"));
    std::fs::write(
        &cfg,
        text.replace("frame_interval_s = 0.1", "frame_interval_s = 0.3"),
    )
    .unwrap();
    let (whole, cut) = (dir.join("whole"), dir.join("cut"));
    let args = |out: &std::path::Path| {
        vec![
            "couple".to_string(),
            cfg.to_str().unwrap().into(),
            "--duration-s".into(),
            "0.4".into(),
            "--out".into(),
            out.to_str().unwrap().into(),
        ]
    };
    let run_args = |a: Vec<String>| run(&a.iter().map(|s| s.as_str()).collect::<Vec<_>>());
    let (code, _, err) = run_args(args(&whole));
    assert_eq!(code, 0, "{err}");
    let mut child = porelab()
        .args(args(&cut))
        .env("PORELAB_PROGRESS_INTERVAL_S", "0")
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    // The progress lines read "  couple: 45/400 ms · …".
    let mut lines = std::io::BufReader::new(child.stderr.take().unwrap()).lines();
    let mut seen = String::new();
    for line in lines.by_ref() {
        let line = line.unwrap();
        seen.push_str(&line);
        seen.push('\n');
        let ms = line
            .split_once("couple: ")
            .and_then(|(_, rest)| rest.split_once('/'))
            .and_then(|(n, _)| n.parse::<u64>().ok());
        if ms.is_some_and(|ms| ms >= 30) {
            let _ = std::process::Command::new("kill")
                .args(["-INT", &child.id().to_string()])
                .status();
            break;
        }
    }
    for line in lines {
        seen.push_str(&line.unwrap());
        seen.push('\n');
    }
    let status = child.wait().unwrap();
    assert_eq!(status.code(), Some(130), "{seen}");
    assert!(
        seen.contains("stopped: ") && seen.contains("--resume continues it"),
        "{seen}"
    );
    // The rows end where the run stood, between the frames at 0 and 0.3 s.
    let csv = std::fs::read_to_string(cut.join("particles.csv")).unwrap();
    let t: f64 = csv
        .lines()
        .last()
        .unwrap()
        .split(',')
        .next()
        .unwrap()
        .parse()
        .unwrap();
    assert!(t > 0.029 && t < 0.3 - 1e-9, "rows end at t = {t} s");
    let mut resume = args(&cut);
    resume.push("--resume".into());
    let (code, _, err) = run_args(resume);
    assert_eq!(code, 0, "{err}");
    assert_same_files(
        &whole,
        &cut,
        &[
            "particles.csv",
            "couple.pvd",
            "frames/fluid_0001.vti",
            "frames/particles_0002.vtp",
        ],
    );
}
