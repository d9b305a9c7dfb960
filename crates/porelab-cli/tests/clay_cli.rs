//! `porelab clay ddl` end to end: the issue's example, its JSON, bad input.

use std::process::Command;

fn porelab() -> Command {
    Command::new(env!("CARGO_BIN_EXE_porelab"))
}

/// The issue's command writes {"points": [...], "debye_length_m": ...}; at
/// 1000 kPa (u ≈ 6, the issue's 995 kPa point) the half-spacing is 1.21 nm and
/// the Debye length 9.62 nm (within 1 %).
#[test]
fn ddl_writes_the_issue_json() {
    let dir = std::env::temp_dir().join(format!("porelab-clay-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let json = dir.join("out.json");
    let out = porelab()
        .args([
            "clay",
            "ddl",
            "--salt-molar",
            "1e-3",
            "--valence",
            "1",
            "--surface-charge",
            "0.121",
            "--specific-surface",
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
            vec!["--salt-molar", "0", "--surface-charge", "0.1"],
            "salt_molar = 0",
        ),
        (
            vec!["--salt-molar=-1e-3", "--surface-charge", "0.1"],
            "salt_molar = -0.001",
        ),
        (
            vec![
                "--salt-molar",
                "1e-3",
                "--valence",
                "0",
                "--surface-charge",
                "0.1",
            ],
            "valence = 0",
        ),
        (
            vec!["--salt-molar", "1e-3", "--surface-charge", "0"],
            "--surface-charge 0",
        ),
        (
            vec![
                "--salt-molar",
                "1e-3",
                "--surface-charge",
                "0.1",
                "--pressures-kpa",
                "10,0",
            ],
            "--pressures-kpa 0",
        ),
        (vec!["--salt-molar", "1e-3"], "--surface-charge"),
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
