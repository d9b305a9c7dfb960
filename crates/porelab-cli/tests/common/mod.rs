//! Helpers shared by the command-line tests.
#![allow(dead_code)]

use std::path::{Path, PathBuf};
use std::process::Command;

pub fn porelab() -> Command {
    Command::new(env!("CARGO_BIN_EXE_porelab"))
}

/// A test's scratch folder in the system's temporary folder, empty when
/// made; removed when the test passes, kept (for a look) when it fails.
pub struct Scratch(PathBuf);

impl std::ops::Deref for Scratch {
    type Target = Path;
    fn deref(&self) -> &Path {
        &self.0
    }
}

impl AsRef<Path> for Scratch {
    fn as_ref(&self) -> &Path {
        &self.0
    }
}

impl Drop for Scratch {
    fn drop(&mut self) {
        if !std::thread::panicking() {
            let _ = std::fs::remove_dir_all(&self.0);
        }
    }
}

/// [`Scratch`] named after the process and `name`.
pub fn scratch(name: &str) -> Scratch {
    let d = std::env::temp_dir().join(format!("porelab-test-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    Scratch(d)
}

/// Runs porelab with `args`; returns (exit code, stdout, stderr).
pub fn run(args: &[&str]) -> (i32, String, String) {
    let out = porelab().args(args).output().unwrap();
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stdout).to_string(),
        String::from_utf8_lossy(&out.stderr).to_string(),
    )
}

/// A raw image of `cells` simple-cubic unit cells of n voxels stacked along z,
/// spheres of radius `r` voxels at the cell centres.
pub fn sc_image(n: usize, cells: usize, r: f64) -> Vec<u8> {
    let mut v = vec![0u8; n * n * n * cells];
    for k in 0..n * cells {
        for j in 0..n {
            for i in 0..n {
                let c = 0.5 * n as f64;
                let (x, y) = (i as f64 + 0.5 - c, j as f64 + 0.5 - c);
                let z = (k % n) as f64 + 0.5 - c;
                if x * x + y * y + z * z < r * r {
                    v[i + n * (j + n * k)] = 255;
                }
            }
        }
    }
    v
}

pub fn summary(dir: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap()
}

pub fn vtk_check(files: &[PathBuf]) -> Option<String> {
    if std::env::var_os("PORELAB_SKIP_VTK").is_some() {
        eprintln!("PORELAB_SKIP_VTK set: VTK reader check skipped");
        return None;
    }
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/vtk_read.py");
    let out = Command::new("python3")
        .arg(script)
        .args(files)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "VTK reader failed (pip install vtk, or PORELAB_SKIP_VTK=1): {}",
        String::from_utf8_lossy(&out.stderr)
    );
    Some(String::from_utf8_lossy(&out.stdout).to_string())
}

/// The text of `examples/<name>`.
pub fn example(name: &str) -> String {
    std::fs::read_to_string(
        Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../../examples")
            .join(name),
    )
    .unwrap()
}

/// An example experiment of `examples/` shrunk to a tiny sample (7 mm mould,
/// 4 mm of 0.8–1.0 mm beads, 0.1 s of vibration), with further replacements.
pub fn tiny_experiment(example_name: &str, more: &[(&str, &str)]) -> String {
    let mut t = example(example_name);
    let shrink = [
        ("diameter_mm = 12.0", "diameter_mm = 7.0"),
        ("height_mm = 8.0", "height_mm = 4.0"),
        ("[0.8, 1.0, 1.25, 1.6]", "[0.8, 0.9, 1.0]"),
        ("[0.0, 30.0, 70.0, 100.0]", "[0.0, 50.0, 100.0]"),
        ("duration_s = 0.5", "duration_s = 0.1"),
        // The plumbing tests keep the softer beads of before issue #13: 4.5×
        // fewer steps; the examples' E = 1e9 is for the physics.
        ("youngs_modulus_pa = 1e9", "youngs_modulus_pa = 5e7"),
    ];
    for (a, b) in shrink.iter().chain(more) {
        assert!(t.contains(a), "{example_name} lacks `{a}`");
        t = t.replace(a, b);
    }
    t
}

/// A JSON file, parsed.
pub fn json(path: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

/// Asserts that each of `files` is the same, byte for byte, under `whole`
/// (an uninterrupted run) and `resumed`.
pub fn assert_same_files(whole: &Path, resumed: &Path, files: &[&str]) {
    for f in files {
        assert_eq!(
            std::fs::read(whole.join(f)).unwrap(),
            std::fs::read(resumed.join(f)).unwrap(),
            "{f} of the resumed run differs"
        );
    }
}
