//! Checkpoint files of long runs (`pack`, `couple`): one JSON line — the
//! format, the experiment, where the run stood and how many values follow —
//! then the state as little-endian f64, so that a continued run reads back
//! every bit of it.

use crate::error::{Error, Result};
use serde::{de::DeserializeOwned, Serialize};

/// The file of `header` and `values`.
pub fn encode<H: Serialize>(header: &H, values: &[f64]) -> Vec<u8> {
    let mut out = serde_json::to_vec(header).expect("a checkpoint header serialises");
    out.push(b'\n');
    out.reserve(8 * values.len());
    for v in values {
        out.extend_from_slice(&v.to_le_bytes());
    }
    out
}

/// The header and values of the checkpoint `bytes` (from file `name`) whose
/// header names `format` in its `format` field and announces `count(header)`
/// values; an error names the file and what is wrong with it.
pub fn decode<H: DeserializeOwned>(
    bytes: &[u8],
    name: &str,
    format: &str,
    count: impl Fn(&H) -> usize,
) -> Result<(H, Vec<f64>)> {
    let kind = format.trim_end_matches(|c: char| c.is_ascii_digit() || c == ' ');
    let bad = |why: &str| Error::Io {
        path: name.into(),
        message: format!("not a {kind}: {why}"),
    };
    let line = bytes
        .iter()
        .position(|&b| b == b'\n')
        .ok_or_else(|| bad("no header line"))?;
    let value: serde_json::Value =
        serde_json::from_slice(&bytes[..line]).map_err(|e| bad(&e.to_string()))?;
    if value["format"] != format {
        return Err(bad(&format!(
            "format {}, {format} expected",
            value["format"]
        )));
    }
    let header: H = serde_json::from_value(value).map_err(|e| bad(&e.to_string()))?;
    let raw = &bytes[line + 1..];
    let n = count(&header);
    if raw.len() != 8 * n {
        return Err(bad(&format!(
            "{} bytes of state, {} expected (cut short?)",
            raw.len(),
            8 * n
        )));
    }
    let values = raw
        .chunks_exact(8)
        .map(|c| f64::from_le_bytes(c.try_into().expect("8 bytes")))
        .collect();
    Ok((header, values))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Values come back bit for bit (NaN payloads, −0, subnormals); a
    /// foreign format, a cut file and a missing header line are refused.
    #[test]
    fn values_round_trip_and_bad_files_are_named() {
        let values = [
            0.1,
            -0.0,
            f64::MIN_POSITIVE / 3.0,
            f64::from_bits(0x7ff8_dead_beef_0001),
        ];
        let header = serde_json::json!({"format": "porelab test checkpoint 1", "values": 4});
        let bytes = encode(&header, &values);
        let count = |h: &serde_json::Value| h["values"].as_u64().unwrap_or(0) as usize;
        let (h, back) = decode(&bytes, "t.bin", "porelab test checkpoint 1", count).unwrap();
        assert_eq!(h, header);
        let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
        assert_eq!(bits(&back), bits(&values));
        let e = decode(&bytes, "t.bin", "porelab test checkpoint 2", count).unwrap_err();
        assert!(
            e.to_string().contains("t.bin") && e.to_string().contains("format"),
            "{e}"
        );
        let e = decode(
            &bytes[..bytes.len() - 3],
            "t.bin",
            "porelab test checkpoint 1",
            count,
        )
        .unwrap_err();
        assert!(e.to_string().contains("cut short"), "{e}");
        let e = decode(b"no line", "t.bin", "porelab test checkpoint 1", count).unwrap_err();
        assert!(
            e.to_string()
                .contains("not a porelab test checkpoint: no header"),
            "{e}"
        );
    }
}
