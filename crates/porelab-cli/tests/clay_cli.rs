//! `porelab clay ddl` end to end: the issue's example, its JSON, bad input.

mod common;
use common::{porelab, scratch};
use std::process::Command;

/// The issue's command writes {"points": [...], "debye_length_m": ...}; at
/// 1000 kPa (u ≈ 6, the issue's 995 kPa point) the half-spacing is 1.21 nm and
/// the Debye length 9.62 nm (within 1 %).
#[test]
fn ddl_writes_the_issue_json() {
    let dir = scratch("clay-ddl");
    let json = dir.join("out.json");
    let out = porelab()
        .args([
            "clay",
            "ddl",
            "--salt-molar",
            "1e-3",
            "--valence",
            "1",
            "--surface-charge-c-m2",
            "0.121",
            "--specific-surface-m2-g",
            "800",
            "--pressures-kpa",
            "10,100,1000",
            "--json",
            json.to_str().unwrap(),
        ])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    let pts = v["points"].as_array().unwrap();
    assert_eq!(pts.len(), 3);
    for p in pts {
        for k in [
            "pressure_kpa",
            "half_spacing_m",
            "midplane_potential",
            "void_ratio",
        ] {
            assert!(p[k].is_number(), "{k} missing");
        }
    }
    assert!((v["debye_length_m"].as_f64().unwrap() / 9.62e-9 - 1.0).abs() < 0.01);
    let d = pts[2]["half_spacing_m"].as_f64().unwrap();
    assert!((d / 1.21e-9 - 1.0).abs() < 0.01, "{d}");
    // e = G_s ρ_w S d with G_s = 2.7, S = 800 m²/g.
    let e = pts[2]["void_ratio"].as_f64().unwrap();
    assert!((e / (2.7 * 1000.0 * 8e5 * d) - 1.0).abs() < 1e-12);
    // Void ratio falls as the pressure rises.
    assert!(pts
        .windows(2)
        .all(|w| w[1]["void_ratio"].as_f64() < w[0]["void_ratio"].as_f64()));
}

#[test]
fn ddl_bad_input_gets_a_clear_error() {
    for (args, expect) in [
        (
            vec!["--salt-molar", "0", "--surface-charge-c-m2", "0.1"],
            "salt_molar = 0",
        ),
        (
            vec!["--salt-molar=-1e-3", "--surface-charge-c-m2", "0.1"],
            "salt_molar = -0.001",
        ),
        (
            vec![
                "--salt-molar",
                "1e-3",
                "--valence",
                "0",
                "--surface-charge-c-m2",
                "0.1",
            ],
            "valence = 0",
        ),
        (
            vec!["--salt-molar", "1e-3", "--surface-charge-c-m2", "0"],
            "--surface-charge-c-m2 0",
        ),
        (
            vec![
                "--salt-molar",
                "1e-3",
                "--surface-charge-c-m2",
                "0.1",
                "--pressures-kpa",
                "10,0",
            ],
            "--pressures-kpa 0",
        ),
        (vec!["--salt-molar", "1e-3"], "--surface-charge-c-m2"),
    ] {
        let out = porelab()
            .arg("clay")
            .arg("ddl")
            .args(&args)
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{args:?}: {err}");
        assert!(
            err.contains(expect),
            "{args:?}: `{expect}` missing from {err}"
        );
        assert!(!err.contains("panicked"));
    }
}

/// A small consolidation experiment (unknown keys are what the bad-input tests
/// add to it).
const SMALL: &str = include_str!("small_clay.toml");

/// `clay consolidate` end to end: every output of the issue exists; steps.csv
/// has one row per load step with the named columns; summary.json holds the
/// records (void ratio falls on loading and rises on unloading), the ddl curve
/// and the throughput; the fabric .vtp opens in VTK with one polygon per
/// platelet.
#[test]
fn consolidate_writes_every_output() {
    let dir = scratch("clay-run");
    let cfg = dir.join("small.toml");
    std::fs::write(&cfg, SMALL).unwrap();
    let out = dir.join("out");
    let o = porelab()
        .args(["clay", "consolidate", cfg.to_str().unwrap(), "--out"])
        .arg(&out)
        .arg("--quiet")
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    for f in [
        "steps.csv",
        "summary.json",
        "e_log_stress.png",
        "e_log_k.png",
        "anisotropy.png",
        "fabric_start.png",
        "fabric_start.vtp",
        "fabric_step_00.png",
        "fabric_step_02.vtp",
        "consolidation.pvd",
    ] {
        assert!(out.join(f).is_file(), "{f} missing");
    }
    // The snapshots as a ParaView time series: the start at 0, step k at k.
    let pvd = std::fs::read_to_string(out.join("consolidation.pvd")).unwrap();
    let series: Vec<(&str, &str)> = pvd
        .lines()
        .filter_map(|l| {
            let t = l.split("timestep=\"").nth(1)?.split('"').next()?;
            let f = l.split("file=\"").nth(1)?.split('"').next()?;
            Some((t, f))
        })
        .collect();
    assert_eq!(
        series,
        [
            ("0", "fabric_start.vtp"),
            ("1", "fabric_step_00.vtp"),
            ("2", "fabric_step_01.vtp"),
            ("3", "fabric_step_02.vtp")
        ],
        "{pvd}"
    );
    assert!(pvd.ends_with("</VTKFile>\n"), "{pvd}");
    let csv = std::fs::read_to_string(out.join("steps.csv")).unwrap();
    let header = csv.lines().next().unwrap();
    for col in [
        "void_ratio",
        "vertical_stress_kpa",
        "mechanical_contacts",
        "double_layer_contacts",
        "fabric_f1",
        "principal_direction_deg",
        "fourier_anisotropy",
        "eigenvalue_difference",
        "mean_normal_angle_to_load_deg",
        "specific_surface_m2_g",
        "hydraulic_tortuosity",
        "kozeny_carman_m2",
        "permeability_m2",
    ] {
        assert!(header.split(',').any(|c| c == col), "{col} missing");
    }
    assert_eq!(csv.lines().count(), 4);
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    let r = v["records"].as_array().unwrap();
    let e: Vec<f64> = r
        .iter()
        .map(|s| s["void_ratio"].as_f64().unwrap())
        .collect();
    assert!(e[1] < e[0] && e[2] > e[1], "{e:?}");
    assert!(v["ddl_theory"].as_array().unwrap().len() > 10);
    assert!(v["platelet_steps_per_s"].as_f64().unwrap() > 0.0);
    assert!(v["complete"].as_bool().unwrap());
    // Specific surface of 1 nm platelets ≈ 2 / (ρ_s t) = 741 m²/g plus the ends.
    let s = r[0]["specific_surface_m2_g"].as_f64().unwrap();
    assert!((741.0..800.0).contains(&s), "{s}");
    if std::env::var_os("PORELAB_SKIP_VTK").is_none() {
        let script = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/vtk_read.py");
        let o = Command::new("python3")
            .arg(script)
            .arg(out.join("fabric_step_02.vtp"))
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let text = String::from_utf8_lossy(&o.stdout);
        assert!(
            text.contains("polys=16") && text.contains("angle_deg"),
            "{text}"
        );
    }
}

/// steps.csv without its two wall-time columns (relaxation_s, flow_s, last).
fn steps_without_times(dir: &std::path::Path) -> Vec<String> {
    std::fs::read_to_string(dir.join("steps.csv"))
        .unwrap()
        .lines()
        .map(|l| l.rsplitn(3, ',').nth(2).unwrap().to_string())
        .collect()
}

/// `clay consolidate --resume` continues from the last finished load step
/// (consolidate_checkpoint.bin, kept when the test ends). A test of the
/// loading branch alone, resumed with the unloading step added, gives the
/// records of the whole test run at once (all but the wall times, which
/// are a run's own); a changed sample or a changed finished step is
/// refused with the key named, and a folder without a checkpoint says so.
#[test]
fn a_resumed_consolidation_continues_where_it_stood() {
    let dir = scratch("clay-resume");
    let run = |toml: &str, out: &std::path::Path, resume: bool| {
        let cfg = out.with_extension("toml");
        std::fs::write(&cfg, toml).unwrap();
        let mut c = porelab();
        c.args(["clay", "consolidate", cfg.to_str().unwrap(), "--out"])
            .arg(out)
            .arg("--quiet");
        if resume {
            c.arg("--resume");
        }
        let o = c.output().unwrap();
        (
            o.status.code(),
            String::from_utf8_lossy(&o.stderr).to_string(),
        )
    };
    let whole = dir.join("whole");
    let (code, err) = run(SMALL, &whole, false);
    assert_eq!(code, Some(0), "{err}");
    assert!(whole.join("consolidate_checkpoint.bin").is_file());
    let part = dir.join("part");
    let loading_only = SMALL.replace("unloading_kpa = [100]\n", "");
    assert_ne!(loading_only, SMALL);
    let (code, err) = run(&loading_only, &part, false);
    assert_eq!(code, Some(0), "{err}");
    assert_eq!(steps_without_times(&part).len(), 3);
    let (code, err) = run(SMALL, &part, true);
    assert_eq!(code, Some(0), "{err}");
    assert_eq!(steps_without_times(&whole), steps_without_times(&part));
    let records = |d: &std::path::Path| {
        let v: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(d.join("summary.json")).unwrap())
                .unwrap();
        let mut r = v["records"].clone();
        for x in r.as_array_mut().unwrap() {
            let o = x.as_object_mut().unwrap();
            o.remove("relaxation_s");
            o.remove("flow_s");
        }
        (r, v["complete"].clone())
    };
    assert_eq!(records(&whole), records(&part));
    assert!(part.join("fabric_step_02.vtp").is_file());
    let series = |d: &std::path::Path| std::fs::read(d.join("consolidation.pvd")).unwrap();
    assert_eq!(
        series(&whole),
        series(&part),
        "the extended test's time series"
    );

    // Another sample, another finished step: refused, named.
    let (code, err) = run(&SMALL.replace("seed = 3", "seed = 4"), &part, true);
    assert_eq!(code, Some(2), "{err}");
    assert!(
        err.contains("another experiment") && err.contains("sample.seed: 3 → 4"),
        "{err}"
    );
    let (code, err) = run(&SMALL.replace("[50, 500]", "[50, 400]"), &part, true);
    assert_eq!(code, Some(2), "{err}");
    assert!(
        err.contains("load step 2 at 500 kPa") && err.contains("400 kPa"),
        "{err}"
    );
    let (code, err) = run(SMALL, &dir.join("empty"), true);
    assert_eq!(code, Some(2), "{err}");
    assert!(
        err.contains("consolidate_checkpoint.bin") && err.contains("run without --resume"),
        "{err}"
    );
}

/// Bad experiments are refused before any work, naming the file and key.
#[test]
fn consolidate_rejects_bad_experiments() {
    let dir = scratch("clay-bad");
    let cases = [
        (
            SMALL.replace("seed = 3", "seed = 3\nspeed_nm = 4"),
            "unknown field `speed_nm`",
        ),
        (
            SMALL.replace("length_max_nm = 80.0", "length_max_nm = 150.0"),
            "do not fit",
        ),
        (SMALL.replace("valence = 1", "valence = 0"), "valence"),
        (
            SMALL.replace("salt_molar = 1e-2", "salt_molar = -1e-2"),
            "salt_molar",
        ),
        (
            SMALL.replace("initial_void_ratio = 12.0", "initial_void_ratio = 0.1"),
            "initial_void_ratio",
        ),
        (
            SMALL.replace("[loading]", "[contact]\nstiffness_number = 0\nshear_to_normal = 0.5\nfriction = 0.1\n\n[loading]"),
            "contact.stiffness_number",
        ),
        (
            SMALL.replace("[loading]", "[contact]\nnormal_stiffness_pa = 1e9\n\n[loading]"),
            "unknown field `normal_stiffness_pa`",
        ),
    ];
    for (k, (text, want)) in cases.iter().enumerate() {
        let cfg = dir.join(format!("bad{k}.toml"));
        std::fs::write(&cfg, text).unwrap();
        let o = porelab()
            .args([
                "clay",
                "consolidate",
                cfg.to_str().unwrap(),
                "--quiet",
                "--out",
            ])
            .arg(dir.join("out"))
            .output()
            .unwrap();
        assert!(!o.status.success());
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(err.contains(want) && err.contains("bad"), "{want}: {err}");
    }
    // A checkpoint interval that is not a number of seconds ≥ 0.
    let o = porelab()
        .args(["clay", "consolidate", "--checkpoint-interval-s=-1", "--out"])
        .arg(dir.join("out"))
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(
        err.contains("--checkpoint-interval-s -1: must be a number of seconds ≥ 0"),
        "{err}"
    );
}
