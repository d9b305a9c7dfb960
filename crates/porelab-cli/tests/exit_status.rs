//! A result is valid or it is not written as one (issue #11): the exit status
//! says which (2 bad input, 3 numerical failure, 4 not converged or out of
//! equilibrium), and an unconverged run's files say so.

mod common;

use common::{json, run, sc_image, scratch};

/// An all-pore image in a periodic cell has no steady flow: refused as bad
/// input (2) with the reason, no summary written (it used to print
/// "converged after 1 iterations (residual NaN)" and exit 0).
#[test]
fn all_pore_periodic_cell_is_refused() {
    let dir = scratch("exit-pore");
    let raw = dir.join("pore.raw");
    std::fs::write(&raw, vec![0u8; 8 * 8 * 8]).unwrap();
    let out = dir.join("out");
    for solver in ["stokes", "navier-stokes"] {
        let (code, _, err) = run(&[
            "flow",
            "--image",
            raw.to_str().unwrap(),
            "--dims",
            "8,8,8",
            "--voxel-size",
            "1e-5",
            "--periodic",
            "--solver",
            solver,
            "--out",
            out.to_str().unwrap(),
            "--quiet",
        ]);
        assert_eq!(code, 2, "{solver}: {err}");
        assert!(
            err.contains("without solid") && err.contains("no steady flow"),
            "{err}"
        );
        assert!(!out.join("summary.json").exists());
    }
}

/// A solve stopped by --max-iterations: exit 4, every file written, and the
/// summary says converged = false.
#[test]
fn an_unconverged_flow_exits_with_4_and_says_so() {
    let dir = scratch("exit-unconverged");
    let raw = dir.join("sc.raw");
    std::fs::write(&raw, sc_image(12, 2, 4.0)).unwrap();
    let out = dir.join("out");
    let (code, stdout, err) = run(&[
        "flow",
        "--image",
        raw.to_str().unwrap(),
        "--dims",
        "12,12,24",
        "--voxel-size",
        "1e-5",
        "--max-iterations",
        "3",
        "--out",
        out.to_str().unwrap(),
        "--quiet",
    ]);
    assert_eq!(code, 4, "{err}");
    assert!(err.contains("did not reach the steady criterion"), "{err}");
    assert!(stdout.contains("permeability"), "{stdout}");
    let s = json(&out.join("summary.json"));
    assert_eq!(s["converged"], false);
    assert_eq!(s["iterations"], 3);
    // Streamlines through that field are not a result either.
    let (code, _, err) = run(&["trace", out.to_str().unwrap(), "--seeds", "50", "--quiet"]);
    assert_eq!(code, 4, "{err}");
    assert!(err.contains("did not converge"), "{err}");
}

/// A clay schedule with too small a step budget: exit 4, the summary says
/// how many steps reached equilibrium.
#[test]
fn clay_out_of_equilibrium_exits_with_4() {
    let dir = scratch("exit-clay");
    let cfg = dir.join("c.toml");
    std::fs::write(
        &cfg,
        "[sample]\nplatelets = 12\nlength_min_nm = 50.0\nlength_max_nm = 80.0\nwidth_nm = 200.0\n\
         initial_void_ratio = 12.0\n\n[fluid]\nsalt_molar = 1e-2\nvalence = 1\n\n[loading]\n\
         loading_kpa = [50]\nunloading_kpa = []\ntolerance = 1e-2\nmax_steps_per_load = 5\n\n\
         [flow]\nenabled = false\nvoxel_nm = 1.0\nreservoir_cells = 8\n",
    )
    .unwrap();
    let out = dir.join("out");
    let (code, _, err) = run(&[
        "clay",
        "consolidate",
        cfg.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--quiet",
    ]);
    assert_eq!(code, 4, "{err}");
    assert!(err.contains("did not reach equilibrium"), "{err}");
    let s = json(&out.join("summary.json"));
    assert_eq!(s["all_in_equilibrium"], false);
    assert_eq!(s["steps_in_equilibrium"], 0);
    assert_eq!(s["complete"], true);
}

/// An impermeable sample is a measurement, not an error (issue #11): a solid
/// plane across the flow gives k = 0, exit 0, with the reason in the summary
/// and on the result line (it used to be an error advising to refine the grid).
#[test]
fn an_impermeable_sample_is_k_zero() {
    let dir = scratch("exit-impermeable");
    let mut blocked = sc_image(8, 2, 3.0);
    blocked[64 * 5..64 * 6].fill(1);
    let b = dir.join("blocked.raw");
    std::fs::write(&b, blocked).unwrap();
    let out = dir.join("out");
    let (code, stdout, err) = run(&[
        "flow",
        "--image",
        b.to_str().unwrap(),
        "--dims",
        "8,8,16",
        "--voxel-size",
        "1e-5",
        "--streamlines",
        "50",
        "--out",
        out.to_str().unwrap(),
        "--quiet",
    ]);
    assert_eq!(code, 0, "{err}");
    assert!(
        stdout.contains("permeability 0 m²") && stdout.contains("impermeable"),
        "{stdout}"
    );
    let s = json(&out.join("summary.json"));
    assert_eq!(s["permeability_m2"], 0.0);
    assert_eq!(s["hydraulic_conductivity_m_s"], 0.0);
    assert_eq!(s["impermeable"], true);
    assert!(s["impermeable_reason"]
        .as_str()
        .unwrap()
        .contains("no connected pore path along z"));
    assert!(s.get("streamlines").is_none());
}

/// A failed rerun into the folder of an earlier run leaves no stale result:
/// the files `flow` owns are cleared first. `flow --out` into the packing's
/// own folder (whose summary.json holds the mould diameter) is refused.
#[test]
fn a_failed_rerun_leaves_no_stale_summary() {
    let dir = scratch("exit-stale");
    let raw = dir.join("sc.raw");
    std::fs::write(&raw, sc_image(12, 2, 4.0)).unwrap();
    let out = dir.join("out");
    let args = |dims: &'static str| {
        vec![
            "flow".to_string(),
            "--image".into(),
            raw.to_str().unwrap().into(),
            "--dims".into(),
            dims.into(),
            "--voxel-size".into(),
            "1e-5".into(),
            "--out".into(),
            out.to_str().unwrap().into(),
            "--quiet".into(),
        ]
    };
    fn as_str(v: &[String]) -> Vec<&str> {
        v.iter().map(|s| s.as_str()).collect()
    }
    let (code, _, err) = run(&as_str(&args("12,12,24")));
    assert_eq!(code, 0, "{err}");
    assert!(out.join("summary.json").exists() && out.join("flow.vti").exists());
    std::fs::write(out.join("notes.txt"), "mine").unwrap();
    let (code, _, err) = run(&as_str(&args("12,12,25")));
    assert_eq!(code, 2, "{err}");
    assert!(
        !out.join("summary.json").exists(),
        "a stale summary survived"
    );
    assert!(!out.join("flow.vti").exists());
    assert!(
        out.join("notes.txt").exists(),
        "a file flow does not own was removed"
    );

    let csv = dir.join("p.csv");
    std::fs::write(&csv, "x,y,z,radius\n0,0,1e-3,5e-4\n").unwrap();
    let (code, _, err) = run(&[
        "flow",
        "--packing",
        csv.to_str().unwrap(),
        "--out",
        dir.to_str().unwrap(),
        "--quiet",
    ]);
    assert_eq!(code, 2);
    assert!(err.contains("the packing's own folder"), "{err}");
}

/// Options that would do nothing in the chosen mode, and values outside their
/// range, are refused by name (exit 2) instead of being ignored or hanging.
#[test]
fn inapplicable_and_out_of_range_options_are_refused() {
    let dir = scratch("exit-options");
    let raw = dir.join("sc.raw");
    std::fs::write(&raw, sc_image(8, 1, 3.0)).unwrap();
    let csv = dir.join("p.csv");
    std::fs::write(&csv, "x,y,z,radius\n0,0,1e-3,5e-4\n").unwrap();
    let (r, c) = (raw.to_str().unwrap(), csv.to_str().unwrap());
    let out = dir.join("out");
    let image = [
        "flow",
        "--image",
        r,
        "--dims",
        "8,8,8",
        "--voxel-size",
        "1e-5",
    ];
    let packing = ["flow", "--packing", c];
    let cases: Vec<(Vec<&str>, &str)> = vec![
        (
            [&image[..], &["--body-force-n-m3", "5"]].concat(),
            "--body-force-n-m3 does nothing",
        ),
        (
            [&image[..], &["--periodic", "--pressure-drop-pa", "40"]].concat(),
            "--pressure-drop-pa does nothing",
        ),
        (
            [&image[..], &["--cells-per-diameter", "6"]].concat(),
            "--cells-per-diameter does nothing",
        ),
        (
            [&image[..], &["--mould-diameter-m", "1e-3"]].concat(),
            "--mould-diameter-m does nothing",
        ),
        (
            [&packing[..], &["--box", "1e-3,1e-3,1e-3"]].concat(),
            "--box-m does nothing",
        ),
        (
            [&packing[..], &["--dims", "8,8,8"]].concat(),
            "--dims does nothing",
        ),
        (
            [&image[..], &["--tolerance", "2"]].concat(),
            "--tolerance 2",
        ),
        (
            [&image[..], &["--reservoir-cells", "0"]].concat(),
            "--reservoir-cells 0",
        ),
        (
            [&image[..], &["--threads", "100000"]].concat(),
            "--threads 100000",
        ),
        (vec!["bench", "dem", "--particles", "0"], "--particles 0"),
    ];
    for (mut args, expect) in cases {
        if args[0] == "flow" {
            args.extend(["--out", out.to_str().unwrap(), "--quiet"]);
        }
        let (code, _, err) = run(&args);
        assert_eq!(code, 2, "{args:?}: {err}");
        assert!(
            err.contains(expect),
            "{args:?}: `{expect}` missing from {err}"
        );
    }
}

/// Implausible inputs are warned about (and recorded), not silently run: a
/// sphere list written in millimetres and read as metres, the Reynolds number
/// it implies. Physically meaningless clay inputs are refused by name.
#[test]
fn implausible_inputs_are_warned_or_refused() {
    let dir = scratch("exit-warn");
    let csv = dir.join("mm.csv");
    std::fs::write(&csv, "x,y,z,radius\n0,0,1,0.5\n0,1.2,1,0.5\n").unwrap();
    let out = dir.join("out");
    let (code, _, err) = run(&[
        "flow",
        "--packing",
        csv.to_str().unwrap(),
        "--cells-per-diameter",
        "4",
        "--out",
        out.to_str().unwrap(),
        "--quiet",
    ]);
    assert_eq!(code, 0, "{err}");
    assert!(
        err.contains("warning: sphere diameters") && err.contains("millimetres"),
        "{err}"
    );
    assert!(err.contains("warning: Reynolds number"), "{err}");
    let w = json(&out.join("summary.json"))["warnings"].clone();
    assert_eq!(w.as_array().unwrap().len(), 2, "{w}");

    let (code, _, err) = run(&[
        "clay",
        "ddl",
        "--salt-molar",
        "1e-3",
        "--surface-potential-mv",
        "5000",
    ]);
    assert_eq!(code, 2);
    assert!(
        err.contains("--surface-potential-mv 5000") && err.contains("500 mV"),
        "{err}"
    );
    let cfg = dir.join("c.toml");
    std::fs::write(
        &cfg,
        "[sample]\nplatelets = 12\nlength_min_nm = 50.0\nlength_max_nm = 80.0\nwidth_nm = 200.0\n\
         initial_void_ratio = 12.0\n\n[fluid]\nsalt_molar = 1e-2\nvalence = 1\n\n\
         [flow]\nenabled = true\nvoxel_nm = 2.0\nreservoir_cells = 8\n",
    )
    .unwrap();
    let (code, _, err) = run(&[
        "clay",
        "consolidate",
        cfg.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(code, 2);
    assert!(
        err.contains("flow.voxel_nm = 2") && err.contains("thickness"),
        "{err}"
    );
}

/// A raw image too large for the memory is refused from its size and
/// dimensions before it is read: a sparse 64 GB file (no disk used) gives the
/// estimate at once instead of being read and the process killed.
#[test]
fn a_huge_raw_image_is_refused_before_it_is_read() {
    let dir = scratch("exit-huge");
    let raw = dir.join("huge.raw");
    std::fs::File::create(&raw)
        .unwrap()
        .set_len(4000 * 4000 * 4000)
        .unwrap();
    let start = std::time::Instant::now();
    let (code, _, err) = run(&[
        "flow",
        "--image",
        raw.to_str().unwrap(),
        "--dims",
        "4000,4000,4000",
        "--voxel-size-m",
        "1e-6",
        "--out",
        dir.join("out").to_str().unwrap(),
        "--quiet",
    ]);
    let _ = std::fs::remove_file(&raw);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("GB") && err.contains("available"), "{err}");
    assert!(start.elapsed().as_secs() < 20, "it read the file first");
}

/// A pack experiment that cannot fit in memory is refused before any work,
/// with the sphere count and what to change; a feasible one prints its
/// estimate first.
#[test]
fn a_pack_too_large_is_refused_with_its_estimate() {
    let dir = scratch("exit-bigpack");
    let cfg = dir.join("big.toml");
    std::fs::write(
        &cfg,
        "[mould]\ndiameter_mm = 2000.0\n[sample]\nheight_mm = 500\n[psd]\n\
         diameters_mm = [0.8, 1.6]\npercent_passing = [0, 100]\n",
    )
    .unwrap();
    let (code, _, err) = run(&[
        "pack",
        cfg.to_str().unwrap(),
        "--out",
        dir.join("out").to_str().unwrap(),
    ]);
    assert_eq!(code, 2, "{err}");
    assert!(
        err.contains("spheres: about")
            && err.contains("of memory needed")
            && err.contains("[mould] diameter_mm"),
        "{err}"
    );
}

/// A flow run killed at several moments leaves only whole files (summary.json
/// absent or complete, flow.vti absent or ending its XML), and a rerun into
/// the same folder gives the same result as an uninterrupted run.
#[test]
fn a_killed_flow_leaves_only_whole_files() {
    use std::time::Duration;
    let dir = scratch("exit-kill");
    let raw = dir.join("sc.raw");
    std::fs::write(&raw, sc_image(24, 4, 8.0)).unwrap();
    let whole = dir.join("whole");
    let args = |out: &std::path::Path| {
        vec![
            "flow".to_string(),
            "--image".into(),
            raw.to_str().unwrap().into(),
            "--dims".into(),
            "24,24,96".into(),
            "--voxel-size-m".into(),
            "1e-5".into(),
            "--out".into(),
            out.to_str().unwrap().into(),
            "--quiet".into(),
        ]
    };
    let (code, _, err) = run(&args(&whole).iter().map(|s| s.as_str()).collect::<Vec<_>>());
    assert_eq!(code, 0, "{err}");
    let reference = json(&whole.join("summary.json"));
    let cut = dir.join("cut");
    for delay_ms in [50u64, 300, 800] {
        let mut child = common::porelab()
            .args(args(&cut))
            .stdout(std::process::Stdio::null())
            .stderr(std::process::Stdio::null())
            .spawn()
            .unwrap();
        std::thread::sleep(Duration::from_millis(delay_ms));
        let _ = child.kill();
        child.wait().unwrap();
        if let Ok(text) = std::fs::read_to_string(cut.join("summary.json")) {
            serde_json::from_str::<serde_json::Value>(&text).expect("a partial summary.json");
        }
        if let Ok(bytes) = std::fs::read(cut.join("flow.vti")) {
            assert!(bytes.ends_with(b"</VTKFile>\n"), "a partial flow.vti");
        }
    }
    let (code, _, err) = run(&args(&cut).iter().map(|s| s.as_str()).collect::<Vec<_>>());
    assert_eq!(code, 0, "{err}");
    let again = json(&cut.join("summary.json"));
    for key in [
        "permeability_m2",
        "iterations",
        "hydraulic_tortuosity",
        "porosity",
    ] {
        assert_eq!(again[key], reference[key], "{key}");
    }
    let leftovers: Vec<_> = std::fs::read_dir(&cut)
        .unwrap()
        .flatten()
        .filter(|e| e.file_name().to_string_lossy().ends_with(".partial"))
        .collect();
    assert!(leftovers.is_empty(), "{leftovers:?}");
}

/// A flow solve asked to stop (SIGTERM, as a batch system sends before its
/// time limit) ends at its next iteration: exit 143 (128 + 15), the message
/// says so, and no result is written as one.
#[test]
fn a_stopped_flow_exits_with_128_plus_the_signal_and_writes_no_result() {
    use std::time::Duration;
    let dir = scratch("exit-term");
    let raw = dir.join("sc.raw");
    std::fs::write(&raw, sc_image(24, 4, 8.0)).unwrap();
    let out = dir.join("out");
    // A criterion below round-off: the solve runs until it is stopped (1e-14
    // converges in about 2 s here).
    let mut child = common::porelab()
        .args([
            "flow",
            "--image",
            raw.to_str().unwrap(),
            "--dims",
            "24,24,96",
        ])
        .args(["--voxel-size-m", "1e-5", "--tolerance", "1e-30"])
        .args(["--max-iterations", "1000000", "--quiet", "--out"])
        .arg(&out)
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    std::thread::sleep(Duration::from_millis(1500));
    let _ = std::process::Command::new("kill")
        .args(["-TERM", &child.id().to_string()])
        .status();
    // It stops at its next iteration, not hours later.
    let sent = std::time::Instant::now();
    while child.try_wait().unwrap().is_none() {
        if sent.elapsed() > Duration::from_secs(60) {
            let _ = child.kill();
            panic!("the solve did not stop within 60 s of SIGTERM");
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    let done = child.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&done.stderr);
    assert_eq!(done.status.code(), Some(143), "{err}");
    assert!(err.contains("interrupted"), "{err}");
    assert!(
        !out.join("summary.json").exists(),
        "a stopped solve wrote a summary"
    );
    assert_whole_files(&out);
}

/// Every file a killed or interrupted run leaves is whole: JSON parses, CSV
/// rows are complete, VTK files end their XML; folders are checked too. A
/// run stopped by a signal it handles leaves no temporary file of a write;
/// one `killed` (SIGKILL) may leave the one it was writing (the next run in
/// the folder removes it).
fn assert_whole_files_of(dir: &std::path::Path, killed: bool) {
    for e in std::fs::read_dir(dir).unwrap().flatten() {
        let p = e.path();
        if p.is_dir() {
            assert_whole_files_of(&p, killed);
            continue;
        }
        let name = p.file_name().unwrap().to_string_lossy().to_string();
        if killed && name.ends_with(".partial") {
            continue;
        }
        assert!(!name.ends_with(".partial"), "{name} left behind");
        let bytes = std::fs::read(&p).unwrap();
        if name.ends_with(".json") {
            serde_json::from_slice::<serde_json::Value>(&bytes).expect(&name);
        } else if name.ends_with(".csv") {
            assert!(
                bytes.is_empty() || bytes.ends_with(b"\n"),
                "{name} cut short"
            );
        } else if name.ends_with(".vtp") || name.ends_with(".vti") {
            assert!(bytes.ends_with(b"</VTKFile>\n"), "{name} cut short");
        }
    }
}

/// [`assert_whole_files_of`] a folder that no killed run left.
fn assert_whole_files(dir: &std::path::Path) {
    assert_whole_files_of(dir, false)
}

/// `pack` and `clay consolidate` interrupted (SIGINT) or killed at several
/// moments leave only whole files, and a chain of runs, each continued from
/// the checkpoint the one before left, gives the result of an uninterrupted
/// run: for the pack byte for byte, for the clay every record but its wall
/// times.
#[test]
fn interrupted_pack_and_clay_runs_leave_whole_files() {
    use std::time::Duration;
    let dir = scratch("exit-interrupt");
    let pack_cfg = dir.join("tiny.toml");
    std::fs::write(&pack_cfg, common::tiny_experiment("quick.toml", &[])).unwrap();
    let clay_cfg = dir.join("clay.toml");
    std::fs::write(
        &clay_cfg,
        // Seven load steps of 40 platelets: about 2 s here, so that the cuts
        // fall inside the test.
        "[sample]\nplatelets = 40\nlength_min_nm = 50.0\nlength_max_nm = 80.0\nwidth_nm = 320.0\n\
         initial_void_ratio = 12.0\nseed = 3\n\n[fluid]\nsalt_molar = 1e-2\nvalence = 1\n\n\
         [loading]\nloading_kpa = [20, 50, 200, 500, 1000]\nunloading_kpa = [200, 50]\n\
         tolerance = 1e-2\nmax_steps_per_load = 4000\n\n[flow]\nenabled = true\nvoxel_nm = 1.0\n\
         reservoir_cells = 8\n",
    )
    .unwrap();
    for (what, cfg) in [("pack", &pack_cfg), ("clay", &clay_cfg)] {
        // A pack writes a checkpoint at every layer and record here, a clay
        // test after every load step, and a cut one continues from it
        // (--resume).
        let cmd = |out: &std::path::Path| -> Vec<String> {
            let mut v: Vec<String> = match what {
                "pack" => vec!["pack".into()],
                _ => vec!["clay".into(), "consolidate".into()],
            };
            v.extend([
                cfg.to_str().unwrap().into(),
                "--out".into(),
                out.to_str().unwrap().into(),
                "--quiet".into(),
            ]);
            if what == "pack" {
                v.extend(["--checkpoint-interval-s".into(), "0".into()]);
            }
            if out.join("pack_checkpoint.bin").is_file()
                || out.join("consolidate_checkpoint.bin").is_file()
            {
                v.push("--resume".into());
            }
            v
        };
        let whole = dir.join(format!("{what}-whole"));
        let (code, _, err) = run(&cmd(&whole).iter().map(|s| s.as_str()).collect::<Vec<_>>());
        assert_eq!(code, 0, "{what}: {err}");
        assert!(
            !whole.join("pack_checkpoint.bin").exists(),
            "a finished run keeps its checkpoint"
        );
        let cut = dir.join(format!("{what}-cut"));
        let mut resumed = 0;
        for (k, delay_ms) in [700u64, 1500, 1500].into_iter().enumerate() {
            let args = cmd(&cut);
            resumed += args.iter().any(|a| a == "--resume") as usize;
            let mut child = common::porelab()
                .args(args)
                .stdout(std::process::Stdio::null())
                .stderr(std::process::Stdio::null())
                .spawn()
                .unwrap();
            std::thread::sleep(Duration::from_millis(delay_ms));
            if k % 2 == 0 {
                let _ = std::process::Command::new("kill")
                    .args(["-INT", &child.id().to_string()])
                    .status();
            } else {
                let _ = child.kill();
            }
            child.wait().unwrap();
            assert_whole_files_of(&cut, k % 2 == 1);
        }
        assert!(
            resumed > 0,
            "no cut {what} run left a checkpoint to resume from"
        );
        let (code, _, err) = run(&cmd(&cut).iter().map(|s| s.as_str()).collect::<Vec<_>>());
        assert_eq!(code, 0, "{what}: {err}");
        // The results, without the wall-clock times.
        let results = |dir: &std::path::Path| {
            let mut v = json(&dir.join("summary.json"));
            if let Some(records) = v["records"].as_array_mut() {
                for r in records {
                    let o = r.as_object_mut().unwrap();
                    o.remove("relaxation_s");
                    o.remove("flow_s");
                }
            }
            if what == "pack" {
                v["void_ratio_dense"].clone()
            } else {
                v["records"].clone()
            }
        };
        assert_eq!(results(&whole), results(&cut), "{what}: the rerun differs");
        if what == "pack" {
            for f in ["packing_loose.csv", "packing_dense.csv", "vibration.csv"] {
                assert!(
                    std::fs::read(whole.join(f)).unwrap() == std::fs::read(cut.join(f)).unwrap(),
                    "pack: {f} of the resumed run differs"
                );
            }
            let t_deposited = json(&whole.join("summary.json"))["deposition_simulated_time_s"]
                .as_f64()
                .unwrap();
            ctrl_c_while_the_table_runs(&cmd, &dir.join("pack-ctrl-c"), &whole, t_deposited);
            ctrl_c_while_a_layer_settles(&cmd, &dir.join("pack-ctrl-c-layer"), &whole);
        } else {
            // Every snapshot, the dispersed start's included, as the
            // uninterrupted test wrote it.
            for e in std::fs::read_dir(&whole).unwrap() {
                let name = e.unwrap().file_name().into_string().unwrap();
                if name.starts_with("fabric_") && name.ends_with(".vtp") {
                    assert!(
                        std::fs::read(whole.join(&name)).unwrap()
                            == std::fs::read(cut.join(&name)).unwrap(),
                        "clay: {name} of the resumed test differs"
                    );
                }
            }
            ctrl_c_between_load_steps(&cmd, &dir.join("clay-ctrl-c"));
        }
        assert_whole_files(&cut);
    }
}

/// Ctrl-C once the first load step is finished: the clay test stops at the
/// next relaxation step (keeping a checkpoint there) or in its flow solve,
/// exits with 130 and says what it keeps and how to continue; its steps.csv
/// holds the finished steps.
fn ctrl_c_between_load_steps(cmd: &dyn Fn(&std::path::Path) -> Vec<String>, out: &std::path::Path) {
    let child = common::porelab()
        .args(cmd(out))
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let csv = out.join("steps.csv");
    let t0 = std::time::Instant::now();
    while !csv.is_file() && t0.elapsed().as_secs() < 60 {
        std::thread::sleep(std::time::Duration::from_millis(5));
    }
    let _ = std::process::Command::new("kill")
        .args(["-INT", &child.id().to_string()])
        .status();
    let o = child.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(130), "{err}");
    assert!(
        err.contains("keeps the finished load steps (")
            && err.contains("--resume continues the test"),
        "{err}"
    );
    let rows = std::fs::read_to_string(out.join("steps.csv"))
        .unwrap()
        .lines()
        .count();
    assert!((2..8).contains(&rows), "{rows} lines in steps.csv");
}

/// Ctrl-C while the table runs: the pack stops at the next height record
/// with its checkpoint there, says so, and exits with 130; `--resume` then
/// ends with the files of the uninterrupted run `whole`, byte for byte. (A
/// checkpoint written at the stop although none is due by the interval is
/// the Python test's `test_ctrl_c_while_the_table_runs_leaves_a_checkpoint_to_resume`,
/// and [`ctrl_c_while_a_layer_settles`] here.)
#[cfg(unix)]
fn ctrl_c_while_the_table_runs(
    cmd: &dyn Fn(&std::path::Path) -> Vec<String>,
    out: &std::path::Path,
    whole: &std::path::Path,
    t_deposited: f64,
) {
    // A checkpoint is written at every height record and settling check
    // here; one with the preload done and no state after the table is
    // written while the table runs.
    let table_runs = |h: &serde_json::Value| {
        let state = &h["stage"]["state"];
        h["stage"]["stage"] == "vibration"
            && !state["preload"].is_null()
            && state["after_table"].is_null()
    };
    let (_, holds) = ctrl_c_when(cmd(out), out, &table_runs, "vibration");
    assert!(
        holds > t_deposited + 1e-3,
        "the checkpoint at t = {holds} s is the deposition's end ({t_deposited} s)"
    );
    resume_to(cmd, out, whole, &["packing_dense.csv", "vibration.csv"]);
}

/// Ctrl-C while a layer of the deposition settles, with no checkpoint due
/// by the interval: the pack writes one where the stop lands, later than
/// the last layer at rest (the settling is kept), says so and exits with
/// 130; `--resume` ends with the files of the uninterrupted run `whole`.
#[cfg(unix)]
fn ctrl_c_while_a_layer_settles(
    cmd: &dyn Fn(&std::path::Path) -> Vec<String>,
    out: &std::path::Path,
    whole: &std::path::Path,
) {
    // The default interval (600 s): only the layers at rest are written
    // before the stop.
    let mut args = cmd(out);
    let k = args
        .iter()
        .position(|a| a == "--checkpoint-interval-s")
        .unwrap();
    args.drain(k..k + 2);
    let first_layer = |h: &serde_json::Value| {
        h["stage"]["stage"] == "deposition" && h["stage"]["state"]["next_layer"] == 1
    };
    let (at_rest, holds) = ctrl_c_when(args, out, &first_layer, "deposition");
    assert!(
        holds > at_rest,
        "the stop at t = {holds} s lost the settling after the layer at rest at t = {at_rest} s"
    );
    resume_to(
        cmd,
        out,
        whole,
        &["packing_loose.csv", "packing_dense.csv", "vibration.csv"],
    );
}

/// Runs `porelab args` (writing to `out`) until its checkpoint's header
/// satisfies `ready`, then sends it SIGINT: it must exit with 130 and name
/// its checkpoint of `stage` with `--resume`. Returns the simulated time
/// of the checkpoint seen ready and of the one it leaves (s).
#[cfg(unix)]
fn ctrl_c_when(
    args: Vec<String>,
    out: &std::path::Path,
    ready: &dyn Fn(&serde_json::Value) -> bool,
    stage: &str,
) -> (f64, f64) {
    use std::os::unix::process::CommandExt;
    use std::time::{Duration, Instant};
    let mut child = common::porelab();
    child
        .args(&args)
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::piped());
    // A suite started in the background has SIGINT ignored, and a child
    // inherits that: give it the default disposition, as a terminal would.
    // SAFETY: `signal` is async-signal-safe, as pre_exec requires.
    unsafe {
        child.pre_exec(|| {
            libc::signal(libc::SIGINT, libc::SIG_DFL);
            Ok(())
        });
    }
    let child = child.spawn().unwrap();
    let t = Instant::now();
    let at = loop {
        if let Some((_, at)) = checkpoint_header(out).filter(|(h, _)| ready(h)) {
            break at;
        }
        assert!(
            t.elapsed() < Duration::from_secs(300),
            "{args:?}: the moment never came"
        );
        std::thread::sleep(Duration::from_millis(20));
    };
    let _ = std::process::Command::new("kill")
        .args(["-INT", &child.id().to_string()])
        .status();
    let done = child.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&done.stderr);
    assert_eq!(done.status.code(), Some(130), "{err}");
    let holds = err
        .split("holds the run at t = ")
        .nth(1)
        .and_then(|r| r.split(&format!(" s simulated ({stage})")).next())
        .and_then(|t| t.parse::<f64>().ok())
        .unwrap_or_else(|| panic!("no checkpoint of the {stage} named: {err}"));
    assert!(err.contains("--resume"), "{err}");
    assert_whole_files(out);
    let (_, kept) = checkpoint_header(out).expect("the checkpoint is gone");
    assert!(
        (kept - holds).abs() <= 5e-5,
        "the message names t = {holds} s, the checkpoint holds {kept} s"
    );
    (at, kept)
}

/// The header of the pack checkpoint in `out` and the simulated time it
/// holds (the world's time, the first value after the header line), if
/// there is one.
fn checkpoint_header(out: &std::path::Path) -> Option<(serde_json::Value, f64)> {
    let bytes = std::fs::read(out.join("pack_checkpoint.bin")).ok()?;
    let line = bytes.iter().position(|&b| b == b'\n')?;
    let h = serde_json::from_slice(&bytes[..line]).ok()?;
    let t = bytes.get(line + 1..line + 9)?;
    Some((h, f64::from_le_bytes(t.try_into().unwrap())))
}

/// Continues the run in `out` (`cmd` asks for `--resume`) to its end: the
/// `files` are those of the uninterrupted run `whole`, byte for byte.
fn resume_to(
    cmd: &dyn Fn(&std::path::Path) -> Vec<String>,
    out: &std::path::Path,
    whole: &std::path::Path,
    files: &[&str],
) {
    let again = cmd(out);
    assert!(again.iter().any(|a| a == "--resume"));
    let (code, _, err) = run(&again.iter().map(|s| s.as_str()).collect::<Vec<_>>());
    assert_eq!(code, 0, "{err}");
    for f in files {
        assert!(
            std::fs::read(whole.join(f)).unwrap() == std::fs::read(out.join(f)).unwrap(),
            "pack: {f} after Ctrl-C and --resume differs"
        );
    }
}

/// A deposition whose layers reach their time limit before they settle is
/// out of equilibrium: exit 4, the files written, the count in the summary.
#[test]
fn an_unsettled_pack_exits_with_4() {
    let dir = scratch("exit-unsettled");
    let cfg = dir.join("t.toml");
    std::fs::write(
        &cfg,
        common::tiny_experiment(
            "quick.toml",
            &[("max_layer_time_s = 1.0", "max_layer_time_s = 0.004")],
        ),
    )
    .unwrap();
    let out = dir.join("out");
    let (code, _, err) = run(&[
        "pack",
        cfg.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--loose-only",
        "--quiet",
    ]);
    assert_eq!(code, 4, "{err}");
    assert!(err.contains("not at rest"), "{err}");
    let s = json(&out.join("summary.json"));
    assert!(s["layers_not_steady"].as_u64().unwrap() > 0);
    assert!(out.join("packing_loose.csv").exists());
}

/// A stored flow field whose header claims a grid too large for the memory
/// is refused from its header before its arrays are read.
#[test]
fn a_huge_flow_field_is_refused_from_its_header() {
    let dir = scratch("exit-hugefield");
    let header = porelab::io::flow_field::FieldHeader {
        version: porelab::io::flow_field::VERSION,
        dims: [4000, 4000, 4000],
        voxel_size_m: 1e-6,
        origin_m: [0.0; 3],
        axis: 2,
        sample_planes: [0, 4000],
        mode: "periodic".into(),
        sealed_axes: [false; 3],
        arrays: vec![],
    };
    let bytes = porelab::io::flow_field::encode(&header, &[], [&[], &[], &[]]);
    std::fs::write(dir.join("flow_field.bin"), bytes).unwrap();
    let (code, _, err) = run(&["trace", dir.to_str().unwrap(), "--quiet"]);
    assert_eq!(code, 2, "{err}");
    assert!(
        err.contains("6.400e10 cells") && err.contains("of memory needed"),
        "{err}"
    );
}

/// A consolidation whose flow grid cannot fit is refused before the
/// relaxation starts, naming the key to change; a feasible one prints its
/// estimate.
#[test]
fn a_clay_flow_grid_too_large_is_refused() {
    let dir = scratch("exit-hugeclay");
    let cfg = dir.join("c.toml");
    let text = |voxel: &str| {
        format!(
            "[sample]\nplatelets = 16\nlength_min_nm = 50.0\nlength_max_nm = 80.0\n\
             width_nm = 200.0\ninitial_void_ratio = 12.0\nseed = 3\n\n[fluid]\nsalt_molar = 1e-2\n\
             valence = 1\n\n[loading]\nloading_kpa = [50]\n\n[flow]\nenabled = true\n\
             voxel_nm = {voxel}\n"
        )
    };
    std::fs::write(&cfg, text("0.005")).unwrap();
    let start = std::time::Instant::now();
    let out = dir.join("out");
    let (code, _, err) = run(&[
        "clay",
        "consolidate",
        cfg.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(code, 2, "{err}");
    assert!(
        err.contains("of memory needed") && err.contains("[flow] voxel_nm"),
        "{err}"
    );
    assert!(start.elapsed().as_secs() < 20, "it started the relaxation");
    assert!(!out.join("summary.json").exists());
}

/// Runs `cmd(out)` whole, then interrupted (SIGINT) or killed at each of
/// `delays_ms`: every file left is whole; a rerun into the cut folder writes
/// the same `compare` files, byte for byte, as the uninterrupted run. With
/// `resume_record`, every run after the first that finds that record in the
/// cut folder is a `--resume`, the last one included.
fn interrupt_and_rerun(
    dir: &std::path::Path,
    what: &str,
    cmd: &dyn Fn(&std::path::Path) -> Vec<String>,
    delays_ms: &[u64],
    compare: &[&str],
    resume_record: Option<&str>,
) {
    use std::time::Duration;
    let whole = dir.join(format!("{what}-whole"));
    let args = cmd(&whole);
    let (code, _, err) = run(&args.iter().map(|s| s.as_str()).collect::<Vec<_>>());
    assert_eq!(code, 0, "{what}: {err}");
    let cut = dir.join(format!("{what}-cut"));
    let cut_cmd = || {
        let mut args = cmd(&cut);
        if resume_record.is_some_and(|r| cut.join(r).is_file()) {
            args.push("--resume".into());
        }
        args
    };
    for (k, &delay) in delays_ms.iter().enumerate() {
        let mut child = common::porelab()
            .args(cut_cmd())
            .stdout(std::process::Stdio::null())
            .stderr(std::process::Stdio::null())
            .spawn()
            .unwrap();
        std::thread::sleep(Duration::from_millis(delay));
        if k % 2 == 0 {
            let _ = std::process::Command::new("kill")
                .args(["-INT", &child.id().to_string()])
                .status();
        } else {
            let _ = child.kill();
        }
        child.wait().unwrap();
        if cut.is_dir() {
            assert_whole_files_of(&cut, k % 2 == 1);
        }
    }
    let args = cut_cmd();
    assert!(
        resume_record.is_none() || args.iter().any(|a| a == "--resume"),
        "{what}: no cut run left a record to resume from"
    );
    let (code, _, err) = run(&args.iter().map(|s| s.as_str()).collect::<Vec<_>>());
    assert_eq!(code, 0, "{what}: {err}");
    assert_whole_files(&cut);
    for f in compare {
        assert_eq!(
            std::fs::read(whole.join(f)).unwrap(),
            std::fs::read(cut.join(f)).unwrap(),
            "{what}: {f} of the rerun differs"
        );
    }
}

/// `trace` and `rev` interrupted or killed at several moments leave only
/// whole files, and a rerun (for `rev`, continued with `--resume`) gives the
/// uninterrupted result.
#[test]
fn interrupted_trace_and_rev_runs_leave_whole_files() {
    let dir = scratch("exit-interrupt-trace");
    let raw = dir.join("sc.raw");
    std::fs::write(&raw, sc_image(24, 4, 8.0)).unwrap();
    let field = dir.join("field");
    let (code, _, err) = run(&[
        "flow",
        "--image",
        raw.to_str().unwrap(),
        "--dims",
        "24,24,96",
        "--voxel-size-m",
        "1e-5",
        "--out",
        field.to_str().unwrap(),
        "--quiet",
    ]);
    assert_eq!(code, 0, "{err}");
    let trace = |out: &std::path::Path| -> Vec<String> {
        [
            "trace",
            field.to_str().unwrap(),
            "--seeds",
            "20000",
            "--out",
            out.to_str().unwrap(),
            "--quiet",
        ]
        .map(String::from)
        .to_vec()
    };
    interrupt_and_rerun(
        &dir,
        "trace",
        &trace,
        &[100, 400, 900],
        &["streamlines.csv", "streamlines.vtp"],
        None,
    );
    let cfg = dir.join("rev.toml");
    std::fs::write(
        &cfg,
        common::tiny_experiment("quick.toml", &[])
            + "\n[rev]\nslice_thicknesses_mm = [1.0]\nmould_ratios = [3.0, 4.0]\n\
               cube_edges_d50 = [1.5, 2.0]\ncells_per_diameter = 5.0\n",
    )
    .unwrap();
    let rev = |out: &std::path::Path| -> Vec<String> {
        [
            "rev",
            cfg.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
            "--quiet",
        ]
        .map(String::from)
        .to_vec()
    };
    interrupt_and_rerun(
        &dir,
        "rev",
        &rev,
        &[300, 1200, 3000],
        &["slices.csv", "emax.csv", "cubes.csv"],
        Some("rev_record.json"),
    );
}

/// `couple` interrupted or killed mid-run leaves only whole files (frames,
/// particles.csv, couple.pvd), and a rerun gives the uninterrupted series.
#[test]
fn an_interrupted_couple_run_leaves_whole_files() {
    let dir = scratch("exit-interrupt-couple");
    let couple = |out: &std::path::Path| -> Vec<String> {
        [
            "couple",
            "--duration-s",
            "0.3",
            "--out",
            out.to_str().unwrap(),
            "--quiet",
        ]
        .map(String::from)
        .to_vec()
    };
    interrupt_and_rerun(
        &dir,
        "couple",
        &couple,
        &[400, 1500, 3000],
        &["particles.csv", "couple.pvd", "frames/particles_0003.vtp"],
        None,
    );
}
