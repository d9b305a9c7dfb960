//! Multi-page TIFF stacks of segmented images (one page per z slice), the
//! common export of micro-CT segmentation tools.
//!
//! Baseline TIFF 6.0: little- or big-endian, one sample per pixel of 8 or 16
//! bits, strips, no compression or PackBits. A pixel value 0 is pore, anything
//! else solid (as for raw images). Tiles, BigTIFF, LZW/Deflate and colour images
//! are refused with a message that says so.

use crate::error::{Error, Result};

struct Reader<'a> {
    b: &'a [u8],
    big: bool,
    name: &'a str,
}

impl Reader<'_> {
    fn err(&self, what: &str) -> Error {
        Error::Io {
            path: self.name.to_string(),
            message: format!("not a readable TIFF stack: {what}"),
        }
    }

    fn u16(&self, at: usize) -> Result<u16> {
        let s = self
            .b
            .get(at..at + 2)
            .ok_or_else(|| self.err("truncated"))?;
        let a = [s[0], s[1]];
        Ok(if self.big {
            u16::from_be_bytes(a)
        } else {
            u16::from_le_bytes(a)
        })
    }

    fn u32(&self, at: usize) -> Result<u32> {
        let s = self
            .b
            .get(at..at + 4)
            .ok_or_else(|| self.err("truncated"))?;
        let a = [s[0], s[1], s[2], s[3]];
        Ok(if self.big {
            u32::from_be_bytes(a)
        } else {
            u32::from_le_bytes(a)
        })
    }

    /// Values of an IFD entry at `at` (SHORT or LONG).
    fn values(&self, at: usize) -> Result<Vec<u32>> {
        let kind = self.u16(at + 2)?;
        let count = self.u32(at + 4)? as usize;
        let size = match kind {
            3 => 2,
            4 => 4,
            _ => {
                return Err(self.err(&format!(
                    "field type {kind} where SHORT or LONG is expected"
                )))
            }
        };
        let start = if count * size <= 4 {
            at + 8
        } else {
            self.u32(at + 8)? as usize
        };
        (0..count)
            .map(|k| {
                let p = start + k * size;
                if size == 2 {
                    self.u16(p).map(u32::from)
                } else {
                    self.u32(p)
                }
            })
            .collect()
    }
}

/// PackBits decoding (TIFF compression 32773) of one strip.
fn unpack_bits(src: &[u8], out: &mut Vec<u8>) {
    let mut i = 0;
    while i < src.len() {
        let n = src[i] as i8;
        i += 1;
        if n >= 0 {
            let len = n as usize + 1;
            let end = (i + len).min(src.len());
            out.extend_from_slice(&src[i..end]);
            i = end;
        } else if n != -128 {
            if let Some(&v) = src.get(i) {
                out.extend(std::iter::repeat_n(v, 1 + (-(n as isize)) as usize));
            }
            i += 1;
        }
    }
}

/// Reads a TIFF stack: returns (width, height, pages) and one byte per voxel,
/// 0 for pore and 1 for solid, x fastest, then y, then page.
pub fn read_tiff_stack(bytes: &[u8], name: &str) -> Result<([usize; 3], Vec<u8>)> {
    let mut r = Reader {
        b: bytes,
        big: false,
        name,
    };
    match bytes.get(0..2) {
        Some(b"II") => {}
        Some(b"MM") => r.big = true,
        _ => return Err(r.err("no II/MM byte-order mark")),
    }
    match r.u16(2)? {
        42 => {}
        43 => return Err(r.err("BigTIFF is not supported; export a classic TIFF or a raw volume")),
        m => return Err(r.err(&format!("magic number {m}, not 42"))),
    }
    let mut ifd = r.u32(4)? as usize;
    let mut dims: Option<[usize; 2]> = None;
    let mut voxels = Vec::new();
    let mut pages = 0usize;
    while ifd != 0 {
        if pages > 1_000_000 {
            return Err(r.err("more than a million pages (a loop in the file?)"));
        }
        let count = r.u16(ifd)? as usize;
        let (mut w, mut h, mut bits, mut comp, mut spp) = (0usize, 0usize, 1u32, 1u32, 1u32);
        let (mut offsets, mut counts) = (Vec::new(), Vec::new());
        for e in 0..count {
            let at = ifd + 2 + 12 * e;
            let tag = r.u16(at)?;
            match tag {
                256 => w = r.values(at)?[0] as usize,
                257 => h = r.values(at)?[0] as usize,
                258 => bits = r.values(at)?[0],
                259 => comp = r.values(at)?[0],
                273 => offsets = r.values(at)?,
                277 => spp = r.values(at)?[0],
                279 => counts = r.values(at)?,
                322..=325 => return Err(r.err("tiled TIFF is not supported; export strips")),
                _ => {}
            }
        }
        if spp != 1 {
            return Err(r.err(&format!(
                "{spp} samples per pixel; a segmented greyscale image has 1"
            )));
        }
        if bits != 8 && bits != 16 {
            return Err(r.err(&format!("{bits} bits per sample; 8 or 16 are supported")));
        }
        if comp != 1 && comp != 32773 {
            return Err(r.err(&format!(
                "compression {comp}; only none (1) and PackBits (32773) are supported"
            )));
        }
        if w == 0 || h == 0 || offsets.is_empty() || offsets.len() != counts.len() {
            return Err(r.err(&format!("page {pages} lacks its size or strips")));
        }
        match dims {
            None => dims = Some([w, h]),
            Some(d) if d != [w, h] => {
                return Err(r.err(&format!(
                    "page {pages} is {w}×{h}, the first page {}×{}",
                    d[0], d[1]
                )))
            }
            _ => {}
        }
        let mut raw = Vec::with_capacity(w * h * bits as usize / 8);
        for (&o, &c) in offsets.iter().zip(&counts) {
            let strip = bytes
                .get(o as usize..o as usize + c as usize)
                .ok_or_else(|| r.err(&format!("page {pages}: strip beyond the end of the file")))?;
            if comp == 1 {
                raw.extend_from_slice(strip);
            } else {
                unpack_bits(strip, &mut raw);
            }
        }
        let bpp = bits as usize / 8;
        if raw.len() < w * h * bpp {
            return Err(r.err(&format!(
                "page {pages} holds {} bytes of pixels, {w}×{h} need {}",
                raw.len(),
                w * h * bpp
            )));
        }
        voxels.extend(
            raw.chunks(bpp)
                .take(w * h)
                .map(|p| u8::from(p.iter().any(|&b| b != 0))),
        );
        pages += 1;
        ifd = r.u32(ifd + 2 + 12 * count)? as usize;
    }
    let [w, h] = dims.ok_or_else(|| r.err("no pages"))?;
    Ok(([w, h, pages], voxels))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A TIFF stack writer for the tests: `pages` of w × h 8-bit pixels, one strip
    /// per page, optionally PackBits-compressed (as literal runs and repeats).
    fn write_tiff(big: bool, w: usize, h: usize, pages: &[Vec<u8>], packbits: bool) -> Vec<u8> {
        let u16b = |v: u16| {
            if big {
                v.to_be_bytes()
            } else {
                v.to_le_bytes()
            }
        };
        let u32b = |v: u32| {
            if big {
                v.to_be_bytes()
            } else {
                v.to_le_bytes()
            }
        };
        let mut out: Vec<u8> = if big { b"MM".to_vec() } else { b"II".to_vec() };
        out.extend_from_slice(&u16b(42));
        out.extend_from_slice(&u32b(8));
        for (k, px) in pages.iter().enumerate() {
            let data: Vec<u8> = if packbits {
                // Each row: a repeat of its first byte (2 copies) then a literal run.
                let mut d = Vec::new();
                for row in px.chunks(w) {
                    d.push((-1i8) as u8);
                    d.push(row[0]);
                    d.push((row.len() - 3) as u8);
                    d.extend_from_slice(&row[2..]);
                }
                d
            } else {
                px.clone()
            };
            let ifd = out.len();
            let entries = 8u16;
            let next = ifd + 2 + 12 * entries as usize + 4;
            let data_at = next;
            out.extend_from_slice(&u16b(entries));
            let mut entry = |tag: u16, kind: u16, v: u32| {
                out.extend_from_slice(&u16b(tag));
                out.extend_from_slice(&u16b(kind));
                out.extend_from_slice(&u32b(1));
                if kind == 3 {
                    out.extend_from_slice(&u16b(v as u16));
                    out.extend_from_slice(&[0, 0]);
                } else {
                    out.extend_from_slice(&u32b(v));
                }
            };
            entry(256, 3, w as u32);
            entry(257, 4, h as u32);
            entry(258, 3, 8);
            entry(259, 3, if packbits { 32773 } else { 1 });
            entry(262, 3, 1);
            entry(273, 4, data_at as u32);
            entry(277, 3, 1);
            entry(279, 4, data.len() as u32);
            let next_ifd = if k + 1 < pages.len() {
                data_at + data.len()
            } else {
                0
            };
            out.extend_from_slice(&u32b(next_ifd as u32));
            out.extend_from_slice(&data);
        }
        out
    }

    #[test]
    fn stacks_read_back_in_both_byte_orders_and_with_packbits() {
        let (w, h) = (5, 3);
        let pages: Vec<Vec<u8>> = (0..4)
            .map(|k| {
                (0..w * h)
                    .map(|m| {
                        if m == 0 || m % w == 1 || (m + k) % 3 == 0 {
                            200
                        } else {
                            0
                        }
                    })
                    .collect()
            })
            .collect();
        // PackBits rows repeat their first byte: make pixel 1 equal to pixel 0.
        let pages: Vec<Vec<u8>> = pages
            .into_iter()
            .map(|mut p| {
                for row in p.chunks_mut(w) {
                    row[1] = row[0];
                }
                p
            })
            .collect();
        let want: Vec<u8> = pages.iter().flatten().map(|&v| u8::from(v != 0)).collect();
        for (big, pb) in [(false, false), (true, false), (false, true), (true, true)] {
            let bytes = write_tiff(big, w, h, &pages, pb);
            let (dims, vox) = read_tiff_stack(&bytes, "s.tif").unwrap();
            assert_eq!(dims, [w, h, 4], "big {big} packbits {pb}");
            assert_eq!(vox, want, "big {big} packbits {pb}");
        }
    }

    #[test]
    fn unsupported_files_are_refused_by_name() {
        let e = read_tiff_stack(b"GIF89a....", "core.tif")
            .unwrap_err()
            .to_string();
        assert!(e.contains("core.tif") && e.contains("byte-order"), "{e}");
        let mut bytes = write_tiff(false, 4, 4, &[vec![0; 16]], false);
        bytes.truncate(bytes.len() - 5);
        let e = read_tiff_stack(&bytes, "core.tif").unwrap_err().to_string();
        assert!(e.contains("strip beyond the end"), "{e}");
    }
}
