//! Mutation fuzzing of every input parser (issue #11): the seed corpus in
//! `tests/corpus/` (a `pack`, a `run`, a `rev`, a `clay` experiment, a packing CSV) and
//! generated TIFF stacks, raw images and flow fields are mutated — bits
//! flipped, bytes inserted, deleted, duplicated, runs spliced from elsewhere,
//! truncated — with a deterministic random stream, and fed to the parsers and
//! the resolution of the experiments. The budget is fixed (the same mutants
//! on every run); a panic anywhere is a failure. Errors are the expected
//! outcome and are not counted as failures.

use porelab::experiment::clay::ClayConfig;
use porelab::experiment::pack::PackConfig;
use porelab::experiment::run::RunConfig;
use porelab::rng::Rng;
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::path::Path;

/// Mutants per seed and parser.
const MUTANTS: usize = 8000;

fn corpus(name: &str) -> Vec<u8> {
    std::fs::read(
        Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("tests/corpus")
            .join(name),
    )
    .unwrap()
}

/// One mutant of `seed`.
fn mutate(seed: &[u8], rng: &mut Rng) -> Vec<u8> {
    let mut v = seed.to_vec();
    let edits = 1 + rng.below(4);
    for _ in 0..edits {
        let len = v.len().max(1);
        match rng.below(7) {
            0 => {
                let i = rng.below(len);
                if let Some(b) = v.get_mut(i) {
                    *b ^= 1 << rng.below(8);
                }
            }
            1 => {
                let i = rng.below(len);
                let b = [
                    b'0', b'9', b'-', b'.', b'e', b'[', b']', b'=', b'"', b',', b'\n', 0, 255,
                ][rng.below(13)];
                v.insert(i.min(v.len()), b);
            }
            2 if !v.is_empty() => {
                let i = rng.below(v.len());
                let n = (1 + rng.below(8)).min(v.len() - i);
                v.drain(i..i + n);
            }
            3 if !v.is_empty() => {
                let i = rng.below(v.len());
                let n = (1 + rng.below(16)).min(v.len() - i);
                let run: Vec<u8> = v[i..i + n].to_vec();
                let at = rng.below(v.len());
                v.splice(at..at, run);
            }
            4 => v.truncate(rng.below(len)),
            5 if !v.is_empty() => {
                // A number replaced by an extreme one.
                let i = rng.below(v.len());
                let s: &[u8] = [
                    &b"1e308"[..],
                    b"-0",
                    b"nan",
                    b"inf",
                    b"1e-320",
                    b"99999999999",
                ][rng.below(6)];
                v.splice(i..i, s.iter().copied());
            }
            _ => {
                let i = rng.below(len);
                if let Some(b) = v.get_mut(i) {
                    *b = rng.below(256) as u8;
                }
            }
        }
    }
    v
}

/// Feeds `MUTANTS` mutants of `seed` to `parse`; fails on the first panic.
fn fuzz(name: &str, seed: &[u8], key: u64, parse: impl Fn(&[u8])) {
    let mut rng = Rng::new(20261215, key);
    for k in 0..MUTANTS {
        let m = mutate(seed, &mut rng);
        let r = catch_unwind(AssertUnwindSafe(|| parse(&m)));
        assert!(
            r.is_ok(),
            "{name}: mutant {k} panicked: {:?}",
            String::from_utf8_lossy(&m)
        );
    }
}

fn toml_value(bytes: &[u8]) -> Option<serde_json::Value> {
    toml::from_str(std::str::from_utf8(bytes).ok()?).ok()
}

#[test]
fn experiment_files_never_panic() {
    let hook = std::panic::take_hook();
    std::panic::set_hook(Box::new(|_| {}));
    fuzz("pack.toml", &corpus("pack.toml"), 1, |b| {
        if let Ok(text) = std::str::from_utf8(b) {
            if let Ok(cfg) = toml::from_str::<PackConfig>(text) {
                let _ = cfg.resolve();
            }
        }
    });
    fuzz("run.toml", &corpus("run.toml"), 2, |b| {
        if let Some(v) = toml_value(b) {
            if let Ok(cfg) = RunConfig::from_value(v) {
                let _ = cfg.pack.resolve();
            }
        }
    });
    fuzz("rev.toml", &corpus("rev.toml"), 8, |b| {
        if let Some(v) = toml_value(b) {
            if let Ok(cfg) = porelab::experiment::rev::RevConfig::from_value(v) {
                if let Ok(plan) = cfg.pack.resolve() {
                    let _ = porelab::experiment::rev::cubes_fit(&plan, &cfg.rev);
                }
            }
        }
    });
    fuzz("clay.toml", &corpus("clay.toml"), 3, |b| {
        if let Ok(text) = std::str::from_utf8(b) {
            if let Ok(cfg) = toml::from_str::<ClayConfig>(text) {
                if cfg.validate().is_ok() {
                    let _ = porelab::experiment::clay::chemistry(&cfg);
                }
            }
        }
    });
    std::panic::set_hook(hook);
}

#[test]
fn packings_images_and_fields_never_panic() {
    let hook = std::panic::take_hook();
    std::panic::set_hook(Box::new(|_| {}));
    fuzz("packing.csv", &corpus("packing.csv"), 4, |b| {
        let _ = porelab::io::packing::parse_packing(&String::from_utf8_lossy(b), "p.csv");
    });
    // A small TIFF stack, written by the tiff crate.
    let mut tif = std::io::Cursor::new(Vec::new());
    let mut enc = tiff::encoder::TiffEncoder::new(&mut tif).unwrap();
    for k in 0..3u8 {
        enc.write_image::<tiff::encoder::colortype::Gray8>(
            4,
            3,
            &[k, 0, 1, 0, 0, 255, 3, 0, 0, 0, 9, k],
        )
        .unwrap();
    }
    fuzz("stack.tif", tif.get_ref(), 5, |b| {
        let _ = porelab::io::tiff::read_tiff_stack(b, "s.tif");
    });
    fuzz("image.raw", &[0, 1, 0, 255, 0, 0, 7, 0], 6, |b| {
        let _ = porelab::voxel::VoxelGrid::from_raw_u8(b, [2, 2, 2], 1e-5, "i.raw");
    });
    let header = porelab::io::flow_field::FieldHeader {
        version: porelab::io::flow_field::VERSION,
        dims: [2, 2, 2],
        voxel_size_m: 1e-5,
        origin_m: [0.0; 3],
        axis: 2,
        sample_planes: [0, 2],
        mode: "periodic".into(),
        sealed_axes: [false; 3],
        arrays: vec![],
    };
    let u = vec![1e-3; 8];
    let field = porelab::io::flow_field::encode(&header, &[0.0; 8], [&u, &u, &u]);
    fuzz("flow_field.bin", &field, 7, |b| {
        if let Ok(f) = porelab::io::flow_field::decode(b, "f.bin") {
            let _ = f.view();
        }
    });
    std::panic::set_hook(hook);
}
