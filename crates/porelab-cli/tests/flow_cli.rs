//! `porelab flow` end to end: an image and two packings through the binary, the
//! files read back (flow.vti through the VTK library), and clear errors for bad
//! input with no summary left behind.

mod common;

use common::{run, sc_image, scratch, summary, vtk_check};

/// An SC array image in the permeameter (sealed sides) and as a periodic cell:
/// every key of the issue is in summary.json, values are consistent (Darcy and
/// SIMSOLS conventions K_s = K / n, k = μ q L / Δp), the periodic cell is more
/// permeable than the sealed column (the sealed sides add wall friction), and
/// flow.vti opens in VTK with the grid's cell count.
#[test]
fn image_runs_write_a_complete_result() {
    let dir = scratch("image");
    let raw = dir.join("sc.raw");
    std::fs::write(&raw, sc_image(12, 3, 4.0)).unwrap();
    let perm = dir.join("perm");
    let (code, stdout, err) = run(&[
        "flow",
        "--image",
        raw.to_str().unwrap(),
        "--dims",
        "12,12,36",
        "--voxel-size-m",
        "1e-5",
        "--out",
        perm.to_str().unwrap(),
        "--quiet",
    ]);
    assert_eq!(code, 0, "{err}");
    assert!(stdout.contains("permeability"), "{stdout}");
    let s = summary(&perm);
    for key in [
        "permeability_m2",
        "hydraulic_conductivity_m_s",
        "hydraulic_conductivity_seepage_convention_m_s",
        "darcy_velocity_m_s",
        "mean_pore_velocity_m_s",
        "pressure_drop_pa",
        "sample_length_m",
        "porosity",
        "void_ratio",
        "reynolds_number",
        "reynolds_length_scale",
        "hydraulic_tortuosity",
        "grid",
        "converged",
        "iterations",
        "residual",
        "wall_time_s",
        "peak_memory_bytes",
    ] {
        assert!(s.get(key).is_some(), "summary.json lacks {key}");
    }
    let f = |k: &str| s[k].as_f64().unwrap();
    assert_eq!(s["converged"], true);
    assert!((f("pressure_drop_pa") - 40.0).abs() < 1e-9);
    assert!((f("sample_length_m") - 36e-5).abs() < 1e-12);
    let n = f("porosity");
    assert!(
        (f("hydraulic_conductivity_seepage_convention_m_s") * n / f("hydraulic_conductivity_m_s")
            - 1.0)
            .abs()
            < 1e-12
    );
    let k = 1.002e-3 * f("darcy_velocity_m_s") * f("sample_length_m") / 40.0;
    assert!((k / f("permeability_m2") - 1.0).abs() < 1e-12);
    assert!(f("hydraulic_tortuosity") > 1.0);
    let dims: Vec<u64> = s["grid"]["dims"]
        .as_array()
        .unwrap()
        .iter()
        .map(|d| d.as_u64().unwrap())
        .collect();
    assert_eq!(dims, vec![16, 16, 56]);
    let csv = std::fs::read_to_string(perm.join("convergence.csv")).unwrap();
    assert!(csv.starts_with("iteration,superficial_velocity_m_s,residual\n"));
    assert_eq!(
        csv.lines().count() as u64,
        s["iterations"].as_u64().unwrap() + 1
    );
    assert!(
        std::fs::metadata(perm.join("convergence.png"))
            .unwrap()
            .len()
            > 1000
    );

    let per = dir.join("periodic");
    std::fs::write(&raw, sc_image(12, 1, 4.0)).unwrap();
    let (code, _, err) = run(&[
        "flow",
        "--image",
        raw.to_str().unwrap(),
        "--dims",
        "12,12,12",
        "--voxel-size-m",
        "1e-5",
        "--periodic",
        "--out",
        per.to_str().unwrap(),
        "--quiet",
    ]);
    assert_eq!(code, 0, "{err}");
    let p = summary(&per);
    assert_eq!(p["mode"], "periodic");
    assert!(p["permeability_m2"].as_f64().unwrap() > f("permeability_m2"));

    if let Some(text) = vtk_check(&[perm.join("flow.vti")]) {
        assert!(text.contains("cells=16x16x56"), "{text}");
        assert!(
            text.contains("arrays=solid_fraction,pressure_pa,velocity_m_s"),
            "{text}"
        );
        assert!(
            text.contains(&format!("tuples={0},{0},{0}", 16 * 16 * 56)),
            "{text}"
        );
    }
}

/// A few spheres in a mould (diameter from the flag) and the same spheres as a
/// periodic box: both run, the mould reads its sample length from the spheres.
#[test]
fn packing_runs_in_the_mould_and_in_a_periodic_box() {
    let dir = scratch("packing");
    let csv = dir.join("p.csv");
    let mut text = String::from("x,y,z,radius\n");
    for (x, y, z) in [
        (0.0, 0.0, 1e-3),
        (1e-3, 0.0, 1.1e-3),
        (-0.5e-3, 0.9e-3, 1.6e-3),
        (0.3e-3, -0.8e-3, 2.2e-3),
    ] {
        text.push_str(&format!("{x:e},{y:e},{z:e},5e-4\n"));
    }
    std::fs::write(&csv, text).unwrap();
    let mould = dir.join("mould");
    let (code, _, err) = run(&[
        "flow",
        "--packing",
        csv.to_str().unwrap(),
        "--mould-diameter-m",
        "3.2e-3",
        "--cells-per-diameter",
        "6",
        "--out",
        mould.to_str().unwrap(),
        "--quiet",
    ]);
    assert_eq!(code, 0, "{err}");
    let s = summary(&mould);
    assert_eq!(s["mode"], "permeameter");
    assert_eq!(s["input"]["mould_diameter_source"], "--mould-diameter-m");
    // Sample from 0.5 mm to 2.7 mm, in whole cells of 1/6 mm.
    assert!((s["sample_length_m"].as_f64().unwrap() - 14.0 * 1e-3 / 6.0).abs() < 1e-12);
    let boxed = dir.join("box");
    let (code, _, err) = run(&[
        "flow",
        "--packing",
        csv.to_str().unwrap(),
        "--periodic",
        "--box-m",
        "3e-3,3e-3,3e-3",
        "--cells-per-diameter",
        "6",
        "--out",
        boxed.to_str().unwrap(),
        "--quiet",
    ]);
    assert_eq!(code, 0, "{err}");
    assert_eq!(summary(&boxed)["mode"], "periodic");
}

/// Bad input: exit code 2, a message naming the value and what is allowed, no
/// panic, no summary.json.
#[test]
fn bad_input_gets_a_clear_error() {
    let dir = scratch("bad");
    let raw = dir.join("core.raw");
    std::fs::write(&raw, sc_image(8, 1, 3.0)).unwrap();
    let r = raw.to_str().unwrap();
    let out = dir.join("out");
    let o = out.to_str().unwrap();
    let csv = dir.join("p.csv");
    std::fs::write(&csv, "x,y,z,radius\n0,0,1e-3,5e-4\n").unwrap();
    let missing = dir.join("missing.csv");
    let cases: Vec<(Vec<&str>, Vec<&str>)> = vec![
        (
            vec!["--image", r, "--dims", "8,8,9", "--voxel-size-m", "1e-5"],
            vec!["core.raw holds 512 bytes", "need 576"],
        ),
        (
            vec!["--image", r, "--voxel-size-m", "1e-5"],
            vec!["needs --dims"],
        ),
        (
            vec!["--image", r, "--dims", "8,8,8"],
            vec!["needs --voxel-size"],
        ),
        (
            vec![
                "--image",
                r,
                "--dims",
                "8,8,8",
                "--voxel-size-m",
                "1e-5",
                "--viscosity-pa-s",
                "0",
            ],
            vec!["--viscosity-pa-s 0", "positive"],
        ),
        (
            vec!["--image", r, "--dims", "8,8,8", "--voxel-size-m=-1e-5"],
            vec!["--voxel-size-m -0.00001", "positive"],
        ),
        (
            vec![
                "--packing",
                csv.to_str().unwrap(),
                "--mould-diameter-m",
                "4e-3",
                "--cells-per-diameter",
                "2000",
            ],
            vec!["GB", "available", "coarser cells"],
        ),
        (
            vec![
                "--packing",
                csv.to_str().unwrap(),
                "--cells-per-diameter",
                "1e7",
            ],
            vec!["far beyond any memory"],
        ),
        (
            vec!["--packing", csv.to_str().unwrap(), "--periodic"],
            vec!["needs --box"],
        ),
        (
            vec!["--packing", csv.to_str().unwrap(), "--axis", "x"],
            vec!["mould axis, z"],
        ),
        (
            vec!["--packing", missing.to_str().unwrap()],
            vec!["missing.csv"],
        ),
        (
            vec![
                "--image",
                r,
                "--dims",
                "8,8,8",
                "--voxel-size-m",
                "1e-5",
                "--krylov-storage",
                "f32",
                "--tolerance",
                "1e-7",
            ],
            vec!["tolerance = 1e-7", "at least 1e-6 with f32", "f64 storage"],
        ),
    ];
    for (args, expect) in cases {
        let mut all = vec!["flow"];
        all.extend(&args);
        all.extend(["--out", o, "--quiet"]);
        let (code, _, err) = run(&all);
        assert_eq!(code, 2, "{args:?}: exit {code}: {err}");
        for e in expect {
            assert!(err.contains(e), "{args:?}: `{e}` missing from: {err}");
        }
        assert!(!err.contains("panicked"), "{args:?}: {err}");
        assert!(
            !out.join("summary.json").exists(),
            "{args:?} left a summary"
        );
    }
}

/// Issue #13, `--image-walls`: one period of a simple-cubic array (sphere
/// radius 4.3 voxels, off-centre by a third of a voxel, 12 voxels per period)
/// as a binary and as an 8-bit partial-volume image, against the same sphere
/// from a packing (exact walls) at the same resolution: both within 8 % (the
/// physics of the rules is checked in the library's throat study); the
/// summary names the rule.
#[test]
fn image_walls_are_chosen_from_the_command_line() {
    let dir = scratch("image-walls");
    let (n, r, c) = (12usize, 4.3, 6.0 + 1.0 / 3.0);
    let fraction = |i: usize, j: usize, k: usize| -> f64 {
        let s = 8;
        let mut inside = 0;
        for a in 0..s {
            for b in 0..s {
                for d in 0..s {
                    let p = |q: usize, t: usize| q as f64 + (t as f64 + 0.5) / s as f64 - c;
                    let (x, y, z) = (p(i, a), p(j, b), p(k, d));
                    inside += usize::from(x * x + y * y + z * z < r * r);
                }
            }
        }
        inside as f64 / (s * s * s) as f64
    };
    let mut grey = vec![0u8; n * n * n];
    let mut binary = vec![0u8; n * n * n];
    for k in 0..n {
        for j in 0..n {
            for i in 0..n {
                let f = fraction(i, j, k);
                grey[i + n * (j + n * k)] = (255.0 * f).round() as u8;
                let p = |q: usize| q as f64 + 0.5 - c;
                let centre_in = p(i).powi(2) + p(j).powi(2) + p(k).powi(2) < r * r;
                binary[i + n * (j + n * k)] = if centre_in { 255 } else { 0 };
            }
        }
    }
    let h = 1e-5;
    std::fs::write(dir.join("grey.raw"), &grey).unwrap();
    std::fs::write(dir.join("binary.raw"), &binary).unwrap();
    std::fs::write(
        dir.join("sphere.csv"),
        format!("x,y,z,radius\n{0:e},{0:e},{0:e},{1:e}\n", c * h, r * h),
    )
    .unwrap();
    let period = format!("{0:e},{0:e},{0:e}", n as f64 * h);
    let k_of = |name: &str, args: &[&str]| -> (f64, serde_json::Value) {
        let out = dir.join(name);
        let mut all = vec!["flow", "--periodic", "--voxel-size-m", "1e-5", "--quiet"];
        all.extend_from_slice(args);
        all.extend_from_slice(&["--out", out.to_str().unwrap()]);
        let (code, _, err) = run(&all);
        assert_eq!(code, 0, "{name}: {err}");
        let s = summary(&out);
        (s["permeability_m2"].as_f64().unwrap(), s)
    };
    let sphere = dir.join("sphere.csv");
    let (k_exact, _) = k_of(
        "exact",
        &["--packing", sphere.to_str().unwrap(), "--box-m", &period],
    );
    let image = |file: &str, walls: &str| {
        let path = dir.join(file);
        k_of(
            walls,
            &[
                "--image",
                path.to_str().unwrap(),
                "--dims",
                "12,12,12",
                "--image-walls",
                walls,
            ],
        )
    };
    let (k_pv, s) = image("grey.raw", "partial-volume");
    let (k_st, _) = image("binary.raw", "staircase");
    let (e_pv, e_st) = (k_pv / k_exact - 1.0, k_st / k_exact - 1.0);
    eprintln!(
        "against exact walls: partial volume {:+.2} %, staircase {:+.2} %",
        100.0 * e_pv,
        100.0 * e_st
    );
    assert_eq!(s["input"]["image_walls"], "partial-volume");
    assert!(e_pv.abs() < 0.08 && e_st.abs() < 0.08, "{e_pv} {e_st}");
    assert!(k_pv != k_st);
}
