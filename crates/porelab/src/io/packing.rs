//! Sphere lists as CSV: `x,y,z,radius,layer` (SI metres), one sphere per line.
//!
//! The reader also takes the `x y z r` whitespace lists that YADE and LIGGGHTS
//! users exchange, with or without a header; the first four columns must be
//! x, y, z and the radius, and a `layer` column is read when the header names it.

use crate::error::{Error, Result};
use glam::DVec3;
use std::fmt::Write;
use std::path::Path;

/// One sphere of a packing file.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SphereRecord {
    /// Centre (m).
    pub pos: DVec3,
    /// Radius (m).
    pub radius: f64,
    /// Deposition layer, when the file has one.
    pub layer: u32,
}

/// CSV text of a packing, with shortest round-trip number formatting.
pub fn packing_csv(pos: &[DVec3], radius: &[f64], layer: &[u32]) -> String {
    let mut s = String::with_capacity(64 * pos.len() + 32);
    s.push_str("x,y,z,radius,layer\n");
    for ((p, r), l) in pos.iter().zip(radius).zip(layer) {
        writeln!(s, "{},{},{},{},{}", p.x, p.y, p.z, r, l).unwrap();
    }
    s
}

/// Parses a packing from text; `name` is used in error messages.
pub fn parse_packing(text: &str, name: &str) -> Result<Vec<SphereRecord>> {
    let err = |line: usize, message: String| Error::Parse {
        source_name: name.to_string(),
        line,
        message,
    };
    let mut out = Vec::new();
    let mut layer_col: Option<usize> = None;
    let mut seen_data = false;
    for (k, raw) in text.lines().enumerate() {
        let line = raw.trim();
        if line.is_empty() || line.starts_with('#') {
            continue;
        }
        let fields: Vec<&str> = line
            .split(|c: char| c == ',' || c.is_whitespace())
            .filter(|f| !f.is_empty())
            .collect();
        if !seen_data && fields.first().is_some_and(|f| f.parse::<f64>().is_err()) {
            let names: Vec<String> = fields.iter().map(|f| f.to_ascii_lowercase()).collect();
            let ok = names.len() >= 4
                && names[0] == "x"
                && names[1] == "y"
                && names[2] == "z"
                && (names[3] == "radius" || names[3] == "r");
            if !ok {
                return Err(err(
                    k + 1,
                    format!("header `{line}`: the first columns must be x, y, z, radius"),
                ));
            }
            layer_col = names.iter().position(|n| n == "layer");
            seen_data = true;
            continue;
        }
        seen_data = true;
        if fields.len() < 4 {
            return Err(err(
                k + 1,
                format!("expected x, y, z, radius; found {} field(s)", fields.len()),
            ));
        }
        let mut v = [0.0; 4];
        for (c, slot) in v.iter_mut().enumerate() {
            *slot = fields[c]
                .parse::<f64>()
                .ok()
                .filter(|x| x.is_finite())
                .ok_or_else(|| err(k + 1, format!("`{}` is not a finite number", fields[c])))?;
        }
        if v[3] <= 0.0 {
            return Err(err(k + 1, format!("radius {} must be > 0", v[3])));
        }
        let layer = match layer_col {
            Some(c) if c < fields.len() => fields[c].parse::<u32>().map_err(|_| {
                err(
                    k + 1,
                    format!("layer `{}` is not a non-negative integer", fields[c]),
                )
            })?,
            _ => 0,
        };
        out.push(SphereRecord {
            pos: DVec3::new(v[0], v[1], v[2]),
            radius: v[3],
            layer,
        });
    }
    if out.is_empty() {
        return Err(err(0, "no spheres in the file".into()));
    }
    Ok(out)
}

/// Reads a packing file.
pub fn read_packing(path: &Path) -> Result<Vec<SphereRecord>> {
    let text = std::fs::read_to_string(path).map_err(|e| Error::Io {
        path: path.display().to_string(),
        message: e.to_string(),
    })?;
    parse_packing(&text, &path.display().to_string())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn round_trip_is_exact() {
        let pos = vec![
            DVec3::new(0.1, -2e-3, 1.0 / 3.0),
            DVec3::new(1e-9, 0.0, 5.5),
        ];
        let text = packing_csv(&pos, &[0.7e-3, 1.0 / 7.0], &[0, 3]);
        let back = parse_packing(&text, "t").unwrap();
        assert_eq!(back[0].pos, pos[0]);
        assert_eq!(back[1].radius, 1.0 / 7.0);
        assert_eq!(back[1].layer, 3);
    }

    #[test]
    fn whitespace_lists_and_errors() {
        let b = parse_packing("0 0 0 1e-3\n1 2 3 2e-3\n", "l").unwrap();
        assert_eq!(b.len(), 2);
        let e = parse_packing("x,y,z,radius\n0,0,0,-1\n", "f.csv").unwrap_err();
        assert_eq!(e.to_string(), "f.csv, line 2: radius -1 must be > 0");
        let e = parse_packing("a,b,c,d\n", "f.csv").unwrap_err();
        assert!(e
            .to_string()
            .contains("first columns must be x, y, z, radius"));
        let e = parse_packing("x,y,z,radius\n0,0,zz,1\n", "f.csv").unwrap_err();
        assert!(e.to_string().contains("`zz` is not a finite number"));
    }
}
