//! `flow_field.bin`: a solved flow field with what tracing needs, exactly
//! (f64 face velocities), beside the `flow.vti` that ParaView reads.
//!
//! Layout: the line `porelab-flow-field`, a one-line JSON header
//! ([`FieldHeader`]: grid, flow axis, sample planes, array order), then raw
//! little-endian arrays of one value per cell, x fastest: the solid fraction
//! (f32), then u, v, w at the cells' lower faces (f64).

use crate::error::{Error, Result};
use crate::trace::{FieldView, Passage};
use glam::DVec3;
use serde::{Deserialize, Serialize};
use std::io::{BufRead, Read};
use std::path::Path;

const MAGIC: &str = "porelab-flow-field";
/// Version of the layout.
pub const VERSION: u32 = 2;

/// The header of a stored field.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FieldHeader {
    /// Layout version.
    pub version: u32,
    /// Cells along x, y, z.
    pub dims: [usize; 3],
    /// Cell edge (m).
    pub voxel_size_m: f64,
    /// Lower corner of the grid (m).
    pub origin_m: [f64; 3],
    /// Flow axis (0, 1, 2).
    pub axis: usize,
    /// Cell planes of the sample along the axis: first, one past the last.
    pub sample_planes: [usize; 2],
    /// "periodic" or "permeameter".
    pub mode: String,
    /// Axes whose periodic seam is a wall (a permeameter's sides; absent in
    /// version 1, which had none).
    #[serde(default)]
    pub sealed_axes: [bool; 3],
    /// The arrays that follow, in order.
    pub arrays: Vec<String>,
}

/// A flow field read back from `flow_field.bin`.
#[derive(Clone, Debug, PartialEq)]
pub struct StoredField {
    /// Grid and passage.
    pub header: FieldHeader,
    /// Solid fraction per cell.
    pub solid: Vec<f32>,
    /// Face velocities (m/s).
    pub u: [Vec<f64>; 3],
}

fn arrays() -> Vec<String> {
    ["solid_fraction:f32", "u_m_s:f64", "v_m_s:f64", "w_m_s:f64"]
        .map(String::from)
        .to_vec()
}

/// Bytes of the file for `header`, `solid` and `u`.
pub fn encode(header: &FieldHeader, solid: &[f32], u: [&[f64]; 3]) -> Vec<u8> {
    let head = serde_json::to_string(&FieldHeader {
        arrays: arrays(),
        version: VERSION,
        ..header.clone()
    })
    .expect("the header serialises");
    let len = solid.len();
    let mut out = Vec::with_capacity(head.len() + 64 + 28 * len);
    out.extend_from_slice(MAGIC.as_bytes());
    out.push(b'\n');
    out.extend_from_slice(head.as_bytes());
    out.push(b'\n');
    for v in solid {
        out.extend_from_slice(&v.to_le_bytes());
    }
    for c in u {
        for v in c {
            out.extend_from_slice(&v.to_le_bytes());
        }
    }
    out
}

/// Bytes of data per cell: the solid fraction (f32) and three face velocities (f64).
pub const BYTES_PER_CELL: usize = 4 + 3 * 8;

/// Reads and checks the magic line and the header from `r`; `name` names
/// the source in errors.
/// Returns the header and the bytes it took (magic line included).
fn read_header_from(r: &mut impl std::io::BufRead, name: &str) -> Result<(FieldHeader, u64)> {
    let bad = |m: String| Error::Parse {
        source_name: name.to_string(),
        line: 1,
        message: m,
    };
    let mut magic = vec![0u8; MAGIC.len() + 1];
    if r.read_exact(&mut magic).is_err() || &magic[..MAGIC.len()] != MAGIC.as_bytes() {
        return Err(bad("not a porelab flow field (flow_field.bin)".into()));
    }
    // The header is one line of a few hundred bytes; a longer one is damage.
    let mut line = Vec::new();
    (&mut *r)
        .take(1 << 16)
        .read_until(b'\n', &mut line)
        .map_err(|e| bad(format!("header: {e}")))?;
    if line.last() != Some(&b'\n') {
        return Err(bad("the header line is not terminated".into()));
    }
    let header: FieldHeader =
        serde_json::from_slice(&line[..line.len() - 1]).map_err(|e| bad(format!("header: {e}")))?;
    if !(1..=VERSION).contains(&header.version) || header.arrays != arrays() {
        return Err(bad(format!(
            "layout version {} with arrays {:?}: this porelab reads versions 1 to {VERSION}",
            header.version, header.arrays
        )));
    }
    if header.dims.contains(&0) || header.axis > 2 {
        return Err(bad(format!(
            "grid {:?} with axis {}: every dimension must be positive and the axis 0, 1 or 2",
            header.dims, header.axis
        )));
    }
    Ok((header, (magic.len() + line.len()) as u64))
}

fn open(path: &Path) -> Result<(std::io::BufReader<std::fs::File>, u64)> {
    let io = |e: std::io::Error| Error::Io {
        path: path.display().to_string(),
        message: format!("{e} (a `porelab flow` output folder holds flow_field.bin)"),
    };
    let file = std::fs::File::open(path).map_err(io)?;
    let len = file.metadata().map_err(io)?.len();
    Ok((std::io::BufReader::new(file), len))
}

/// The header of `flow_field.bin` alone, without reading the arrays: for the
/// memory estimate before the field is read.
pub fn read_header(path: &Path) -> Result<FieldHeader> {
    let (mut r, _) = open(path)?;
    Ok(read_header_from(&mut r, &path.display().to_string())?.0)
}

/// The memory and time of tracing `seeds` streamlines through the field
/// stored at `path`, from its header alone; refuses what would not fit with
/// the field read.
pub fn trace_estimate(path: &Path, seeds: usize) -> Result<crate::trace::TraceEstimate> {
    let h = read_header(path)?;
    let cells = h.dims.iter().product::<usize>() as f64;
    let [k0, k1] = h.sample_planes;
    let est = crate::trace::estimate(seeds, k1.saturating_sub(k0) as f64, true);
    est.fits(
        cells * BYTES_PER_CELL as f64,
        &format!("{} ({cells:.3e} cells)", path.display()),
    )?;
    Ok(est)
}

/// Reads `flow_field.bin`; `path` names it in errors. The arrays are read
/// straight into place (the file is never held whole in memory).
pub fn read(path: &Path) -> Result<StoredField> {
    let (r, size) = open(path)?;
    read_from(r, size, &path.display().to_string())
}

/// Parses the bytes of a stored field.
pub fn decode(bytes: &[u8], name: &str) -> Result<StoredField> {
    read_from(bytes, bytes.len() as u64, name)
}

/// Values read per block: the arrays are converted block by block into
/// vectors allocated once at their size.
const BLOCK: usize = 1 << 16;

/// Reads `len` little-endian values of `W` bytes each.
fn read_values<T, const W: usize>(
    r: &mut impl Read,
    len: usize,
    from: fn([u8; W]) -> T,
) -> std::io::Result<Vec<T>> {
    let mut out = Vec::with_capacity(len);
    let mut buf = vec![0u8; W * BLOCK.min(len)];
    while out.len() < len {
        let k = (len - out.len()).min(BLOCK);
        r.read_exact(&mut buf[..W * k])?;
        out.extend(
            buf[..W * k]
                .chunks_exact(W)
                .map(|c| from(c.try_into().expect("W bytes"))),
        );
    }
    Ok(out)
}

/// Reads a field of `size` bytes in all from `r`.
fn read_from(mut r: impl std::io::BufRead, size: u64, name: &str) -> Result<StoredField> {
    let (header, head_bytes) = read_header_from(&mut r, name)?;
    let len = header.dims.iter().product::<usize>();
    let data = size.saturating_sub(head_bytes);
    let bad = |message: String| Error::Parse {
        source_name: name.to_string(),
        line: 1,
        message,
    };
    // The size is checked before anything is allocated, so that a header
    // claiming a huge grid over a short file is an error, not an abort.
    if data != (BYTES_PER_CELL * len) as u64 {
        return Err(bad(format!(
            "{data} bytes of data for {}×{}×{} cells (expected {}): the file is truncated or damaged",
            header.dims[0],
            header.dims[1],
            header.dims[2],
            BYTES_PER_CELL * len
        )));
    }
    let io = |e: std::io::Error| bad(e.to_string());
    let solid = read_values(&mut r, len, f32::from_le_bytes).map_err(io)?;
    let mut u: [Vec<f64>; 3] = Default::default();
    for c in &mut u {
        *c = read_values(&mut r, len, f64::from_le_bytes).map_err(io)?;
    }
    Ok(StoredField { header, solid, u })
}

impl StoredField {
    /// The field view and the passage (inlet face to outlet face of the sample).
    pub fn view(&self) -> Result<(FieldView<'_>, Passage)> {
        let h = &self.header;
        let view = FieldView::new(
            h.dims,
            h.voxel_size_m,
            DVec3::from_array(h.origin_m),
            [&self.u[0], &self.u[1], &self.u[2]],
            &self.solid,
        )?
        .with_sealed(h.sealed_axes);
        let [k0, k1] = h.sample_planes;
        if k1 <= k0 || k1 > h.dims[h.axis] {
            return Err(Error::invalid(
                "sample_planes",
                format!("{k0}..{k1}"),
                "must be an increasing range within the grid",
            ));
        }
        Ok((
            view,
            Passage {
                axis: h.axis,
                inlet_m: h.origin_m[h.axis] + k0 as f64 * h.voxel_size_m,
                length_m: (k1 - k0) as f64 * h.voxel_size_m,
                reference_speed_m_s: 0.0,
            },
        ))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Encoding and decoding give the same field, bit for bit; truncation and
    /// foreign files are refused with the file's name.
    #[test]
    fn round_trip_and_damage() {
        let header = FieldHeader {
            version: VERSION,
            dims: [2, 3, 4],
            voxel_size_m: 1e-4,
            origin_m: [0.1, -0.2, 0.3],
            axis: 2,
            sample_planes: [1, 3],
            mode: "permeameter".into(),
            sealed_axes: [true, true, false],
            arrays: vec![],
        };
        let solid: Vec<f32> = (0..24).map(|k| (k % 3) as f32 * 0.5).collect();
        let u: [Vec<f64>; 3] =
            std::array::from_fn(|a| (0..24).map(|k| (k * a) as f64 * 0.1 + 1e-17).collect());
        let bytes = encode(&header, &solid, [&u[0], &u[1], &u[2]]);
        let back = decode(&bytes, "f.bin").unwrap();
        assert_eq!(back.solid, solid);
        assert_eq!(back.u, u);
        assert_eq!(back.header.dims, header.dims);
        let (_, passage) = back.view().unwrap();
        assert!((passage.length_m - 2e-4).abs() < 1e-18);
        let e = decode(&bytes[..bytes.len() - 1], "f.bin")
            .unwrap_err()
            .to_string();
        assert!(e.contains("f.bin") && e.contains("truncated"), "{e}");
        let e = decode(b"P6 1 1 255\n", "x.ppm").unwrap_err().to_string();
        assert!(e.contains("not a porelab flow field"), "{e}");
    }
}
