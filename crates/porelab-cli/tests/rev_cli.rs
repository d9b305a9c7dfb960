//! `porelab rev` end to end on a tiny sample: the three studies of SIMSOLS
//! §2.4 write their CSV, plots and rules; bad [rev] keys get a clear error.

mod common;

use common::{json, porelab, run, scratch, tiny_experiment};

fn tiny() -> String {
    tiny_experiment("quick.toml", &[])
        + "\n[rev]\nslice_thicknesses_mm = [1.0, 2.0]\nmould_ratios = [3.0, 4.0, 5.0]\n\
           cube_edges_d50 = [1.5, 2.0, 2.5, 10.0]\ncells_per_diameter = 5.0\n"
}

/// Slices for both states and thicknesses, e_max of three moulds, k of the
/// cubes that fit (the 10 d50 cube is larger than the sample and is reported
/// as such), each study with its rule; the outputs are written.
#[test]
fn rev_runs_the_three_studies() {
    let dir = scratch("rev");
    let cfg = dir.join("rev.toml");
    std::fs::write(&cfg, tiny()).unwrap();
    let out = dir.join("out");
    let (code, stdout, err) = run(&[
        "rev",
        cfg.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--quiet",
    ]);
    assert_eq!(code, 0, "{err}");
    assert!(
        stdout.contains("mould:") && stdout.contains("cube:"),
        "{stdout}"
    );
    for f in [
        "rev.json",
        "slices.csv",
        "slices.png",
        "emax.csv",
        "emax.png",
        "cubes.csv",
        "cubes.png",
    ] {
        assert!(out.join(f).is_file(), "{f} missing");
    }
    let s = json(&out.join("rev.json"));
    assert!(s["porelab_version"].is_string());
    let slices = s["slices"].as_array().unwrap();
    assert_eq!(slices.len(), 4, "two states × two thicknesses");
    for st in slices {
        assert!(st["height_rule"]["rule"].is_string());
        let e = st["cumulative_void_ratio"].as_array().unwrap();
        assert!(e
            .iter()
            .all(|x| x.as_f64().unwrap() > 0.2 && x.as_f64().unwrap() < 2.0));
    }
    let emax = s["e_max"]["points"].as_array().unwrap();
    assert_eq!(emax.len(), 3);
    for p in emax {
        let e = p["void_ratio"].as_f64().unwrap();
        assert!(e > 0.4 && e < 1.5, "{e}");
    }
    // Narrower moulds hold more wall-affected void space: e_max falls with D/d_min
    // from the narrowest to the widest mould.
    assert!(emax[0]["void_ratio"].as_f64().unwrap() > emax[2]["void_ratio"].as_f64().unwrap());
    let cubes = s["cubes"]["points"].as_array().unwrap();
    assert_eq!(cubes.len(), 4);
    for c in &cubes[..3] {
        let k = c["permeability_m2"].as_f64().unwrap();
        assert!(k > 1e-11 && k < 1e-7, "{k}");
        assert_eq!(c["converged"], true);
    }
    assert!(cubes[3]["permeability_m2"].is_null());
    assert!(cubes[3]["note"]
        .as_str()
        .unwrap()
        .contains("larger than the sample"));
    assert_eq!(s["cubes"]["sides"], "sealed");

    // Bad [rev] input.
    for (bad, expect) in [
        (
            "mould_ratios = [3.0, 4.0, 5.0]",
            "mould_ratios = [1.0, 4.0]",
        ),
        (
            "cube_edges_d50 = [1.5, 2.0, 2.5, 10.0]",
            "cube_edges_d50 = [2.0, 1.5]",
        ),
        ("cells_per_diameter = 5.0", "cell_count = 5"),
    ]
    .map(|(a, b)| (tiny().replace(a, b), b))
    {
        std::fs::write(&cfg, &bad).unwrap();
        let (code, _, err) = run(&[
            "rev",
            cfg.to_str().unwrap(),
            "--out",
            dir.join("x").to_str().unwrap(),
        ]);
        assert_ne!(code, 0, "{expect}");
        let key = expect.split(' ').next().unwrap();
        assert!(
            err.contains("[rev]") && err.contains(key),
            "{expect}: {err}"
        );
    }
}

/// `--resume` keeps what a study finished while its inputs are the same: the
/// reference sample, each mould by its ratio, each cube by its edge and the
/// cube settings. Moulds and cubes added to [rev] run alone; other cube sides
/// remake the cubes only; another sample preparation, or a folder without a
/// study, is refused with the reason and leaves the files as they were.
#[test]
fn a_resumed_study_keeps_what_it_finished() {
    let dir = scratch("rev-resume");
    let cfg = dir.join("rev.toml");
    let out = dir.join("out");
    let rev = |extra: &[&str]| {
        let mut args = vec!["rev", cfg.to_str().unwrap(), "--out", out.to_str().unwrap()];
        args.extend(extra);
        run(&args)
    };
    let fewer = tiny()
        .replace(
            "mould_ratios = [3.0, 4.0, 5.0]",
            "mould_ratios = [3.0, 4.0]",
        )
        .replace(
            "cube_edges_d50 = [1.5, 2.0, 2.5, 10.0]",
            "cube_edges_d50 = [1.5, 2.0]",
        );
    std::fs::write(&cfg, &fewer).unwrap();
    let (code, _, err) = rev(&["--quiet"]);
    assert_eq!(code, 0, "{err}");
    let emax_before = std::fs::read_to_string(out.join("emax.csv")).unwrap();
    let cubes_before = std::fs::read_to_string(out.join("cubes.csv")).unwrap();
    assert_eq!(
        (emax_before.lines().count(), cubes_before.lines().count()),
        (3, 3)
    );

    // One more mould and two more cubes: only they run, their progress in
    // the log (a line at every update).
    std::fs::write(&cfg, tiny()).unwrap();
    let o = porelab()
        .args(["rev", cfg.to_str().unwrap(), "--out", out.to_str().unwrap()])
        .arg("--resume")
        .env("PORELAB_PROGRESS_INTERVAL_S", "0")
        .output()
        .unwrap();
    let (code, err) = (o.status.code(), String::from_utf8_lossy(&o.stderr));
    assert_eq!(code, Some(0), "{err}");
    assert!(
        err.contains("reference sample") && err.contains("finished earlier, kept"),
        "{err}"
    );
    for (says, what) in [
        ("  e_max: D/d_min = 5: layer ", "the new mould's deposition"),
        ("  cube: 2.5 d50: iteration ", "the new cube's solve"),
    ] {
        assert!(err.contains(says), "no progress of {what}: {err}");
    }
    assert!(!err.contains("D/d_min = 3:"), "a kept mould ran: {err}");
    assert_eq!(err.matches("finished earlier, kept").count(), 5, "{err}");
    let emax = std::fs::read_to_string(out.join("emax.csv")).unwrap();
    let cubes = std::fs::read_to_string(out.join("cubes.csv")).unwrap();
    assert!(
        emax.starts_with(&emax_before) && emax.lines().count() == 4,
        "{emax}"
    );
    assert!(
        cubes.starts_with(&cubes_before) && cubes.lines().count() == 5,
        "{cubes}"
    );
    let s = json(&out.join("rev.json"));
    assert_eq!(s["e_max"]["points"].as_array().unwrap().len(), 3);
    assert_eq!(s["cubes"]["points"].as_array().unwrap().len(), 4);

    // Periodic cube sides: the cubes are made again, the moulds kept.
    std::fs::write(&cfg, tiny() + "cube_sides = \"periodic\"\n").unwrap();
    let (code, _, err) = rev(&["--resume", "--only", "emax,cubes"]);
    assert_eq!(code, 0, "{err}");
    assert!(
        err.contains("the 4 finished cubes are made again") && err.contains("cube_sides"),
        "{err}"
    );
    assert_eq!(err.matches("finished earlier, kept").count(), 4, "{err}");
    assert_eq!(json(&out.join("rev.json"))["cubes"]["sides"], "periodic");

    // Another sample preparation: refused, nothing touched.
    let emax = std::fs::read_to_string(out.join("emax.csv")).unwrap();
    std::fs::write(&cfg, tiny().replace("seed = 1", "seed = 2")).unwrap();
    let (code, _, err) = rev(&["--resume", "--quiet"]);
    assert_eq!(code, 2, "{err}");
    assert!(
        err.contains("--resume") && err.contains("seed: 1 → 2") && err.contains("without --resume"),
        "{err}"
    );
    assert_eq!(std::fs::read_to_string(out.join("emax.csv")).unwrap(), emax);

    // No study to resume.
    let empty = dir.join("empty");
    let (code, _, err) = run(&[
        "rev",
        cfg.to_str().unwrap(),
        "--out",
        empty.to_str().unwrap(),
        "--resume",
    ]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("no rev_record.json"), "{err}");
}
