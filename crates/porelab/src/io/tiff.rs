//! Multi-page TIFF stacks of segmented images (one page per z slice), the
//! common export of micro-CT segmentation tools, read with the `tiff` crate:
//! classic and BigTIFF, either byte order, strips or tiles, no compression,
//! PackBits, LZW or Deflate; one greyscale sample per pixel of 8 to 64 bits
//! (integer or float). A pixel value 0 is pore, anything else solid (as for
//! raw images). Colour images and pages of different sizes are refused with a
//! message that says so.

use crate::error::{Error, Result};
use tiff::decoder::{Decoder, DecodingResult};
use tiff::{ColorType, TiffError};

/// Reads a TIFF stack: returns (width, height, pages) and one byte per voxel,
/// 0 for pore and 1 for solid, x fastest, then y, then page.
pub fn read_tiff_stack(bytes: &[u8], name: &str) -> Result<([usize; 3], Vec<u8>)> {
    read_pages(bytes, name, |_page, v, out: &mut Vec<u8>| {
        let solid = |nonzero: bool| u8::from(nonzero);
        match v {
            DecodingResult::U8(v) => out.extend(v.iter().map(|&x| solid(x != 0))),
            DecodingResult::U16(v) => out.extend(v.iter().map(|&x| solid(x != 0))),
            DecodingResult::U32(v) => out.extend(v.iter().map(|&x| solid(x != 0))),
            DecodingResult::U64(v) => out.extend(v.iter().map(|&x| solid(x != 0))),
            DecodingResult::I8(v) => out.extend(v.iter().map(|&x| solid(x != 0))),
            DecodingResult::I16(v) => out.extend(v.iter().map(|&x| solid(x != 0))),
            DecodingResult::I32(v) => out.extend(v.iter().map(|&x| solid(x != 0))),
            DecodingResult::I64(v) => out.extend(v.iter().map(|&x| solid(x != 0))),
            DecodingResult::F32(v) => out.extend(v.iter().map(|&x| solid(x != 0.0))),
            DecodingResult::F64(v) => out.extend(v.iter().map(|&x| solid(x != 0.0))),
        }
        Ok(())
    })
}

/// Reads a partial-volume TIFF stack: the solid fraction of every voxel,
/// an unsigned integer v of b bits as v / (2^b − 1), a float as itself
/// (it must lie in [0, 1]); signed integers are refused.
pub fn read_tiff_fractions(bytes: &[u8], name: &str) -> Result<([usize; 3], Vec<f32>)> {
    read_pages(bytes, name, |page, v, out: &mut Vec<f32>| {
        let bad = |what: String| Error::Io {
            path: name.to_string(),
            message: format!("page {page}: {what}; a partial-volume image holds solid fractions"),
        };
        // Floats must already be fractions.
        let mut unit = |x: f64| -> Result<()> {
            if !(0.0..=1.0).contains(&x) {
                return Err(bad(format!("the value {x} is outside [0, 1]")));
            }
            out.push(x as f32);
            Ok(())
        };
        match v {
            DecodingResult::U8(v) => v.iter().try_for_each(|&x| unit(x as f64 / 255.0))?,
            DecodingResult::U16(v) => v.iter().try_for_each(|&x| unit(x as f64 / 65535.0))?,
            DecodingResult::U32(v) => v
                .iter()
                .try_for_each(|&x| unit(x as f64 / u32::MAX as f64))?,
            DecodingResult::U64(v) => v
                .iter()
                .try_for_each(|&x| unit(x as f64 / u64::MAX as f64))?,
            DecodingResult::F32(v) => v.iter().try_for_each(|&x| unit(x as f64))?,
            DecodingResult::F64(v) => v.iter().try_for_each(|&x| unit(x))?,
            _ => return Err(bad("signed integer samples".into())),
        }
        Ok(())
    })
}

/// Decodes every page of a TIFF stack, `convert` appending its samples.
fn read_pages<T>(
    bytes: &[u8],
    name: &str,
    mut convert: impl FnMut(usize, DecodingResult, &mut Vec<T>) -> Result<()>,
) -> Result<([usize; 3], Vec<T>)> {
    let err = |what: String| Error::Io {
        path: name.to_string(),
        message: format!("not a readable TIFF stack: {what}"),
    };
    if !matches!(bytes.get(0..2), Some(b"II") | Some(b"MM")) {
        return Err(err("no II/MM byte-order mark".into()));
    }
    let explain = |page: usize, e: TiffError| match e {
        TiffError::IoError(io) if io.kind() == std::io::ErrorKind::UnexpectedEof => err(format!(
            "page {page}: strip beyond the end of the file (truncated?)"
        )),
        other => err(format!("page {page}: {other}")),
    };
    let mut dec = Decoder::new(std::io::Cursor::new(bytes)).map_err(|e| explain(0, e))?;
    let mut dims: Option<(u32, u32)> = None;
    let mut voxels = Vec::new();
    let mut pages = 0usize;
    loop {
        let (w, h) = dec.dimensions().map_err(|e| explain(pages, e))?;
        match dims {
            None => dims = Some((w, h)),
            Some(d) if d != (w, h) => {
                return Err(err(format!(
                    "page {pages} is {w}×{h}, the first page {}×{}",
                    d.0, d.1
                )))
            }
            _ => {}
        }
        match dec.colortype().map_err(|e| explain(pages, e))? {
            ColorType::Gray(_) => {}
            other => {
                return Err(err(format!(
                    "page {pages} is {other:?}; a segmented image has one grey sample per pixel"
                )))
            }
        }
        let image = dec.read_image().map_err(|e| explain(pages, e))?;
        convert(pages, image, &mut voxels)?;
        pages += 1;
        if !dec.more_images() {
            break;
        }
        dec.next_image().map_err(|e| explain(pages, e))?;
    }
    let (w, h) = dims.ok_or_else(|| err("no pages".into()))?;
    Ok(([w as usize, h as usize, pages], voxels))
}

/// The size of a TIFF stack (width, height, pages) from its page headers
/// alone, without decoding a pixel: for the memory estimate before reading.
pub fn stack_dims(path: &std::path::Path) -> Result<[usize; 3]> {
    let name = path.display().to_string();
    let err = |what: String| Error::Io {
        path: name.clone(),
        message: format!("not a readable TIFF stack: {what}"),
    };
    let mut file = std::fs::File::open(path).map_err(|e| Error::Io {
        path: name.clone(),
        message: format!("cannot read: {e}"),
    })?;
    let mut mark = [0u8; 2];
    use std::io::{Read, Seek};
    if file.read_exact(&mut mark).is_err() || !matches!(&mark, b"II" | b"MM") {
        return Err(err("no II/MM byte-order mark".into()));
    }
    file.rewind().map_err(|e| err(e.to_string()))?;
    let mut dec = Decoder::new(std::io::BufReader::new(file)).map_err(|e| err(e.to_string()))?;
    let (w, h) = dec.dimensions().map_err(|e| err(e.to_string()))?;
    let mut pages = 1usize;
    while dec.more_images() {
        dec.next_image()
            .map_err(|e| err(format!("page {pages}: {e}")))?;
        pages += 1;
    }
    Ok([w as usize, h as usize, pages])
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

    /// LZW and Deflate stacks (written by the `tiff` crate's encoder), 8 and
    /// 16 bit: the pixels come back exactly; a colour page is refused.
    #[test]
    fn compressed_stacks_read_back() {
        use tiff::encoder::{colortype, compression, TiffEncoder};
        let (w, h) = (6u32, 4u32);
        let page = |k: u32| -> Vec<u16> {
            (0..w * h)
                .map(|m| if (m + k).is_multiple_of(3) { 500 } else { 0 })
                .collect()
        };
        let want: Vec<u8> = (0..3)
            .flat_map(|k| page(k).into_iter().map(|v| u8::from(v != 0)))
            .collect();
        let mut lzw = std::io::Cursor::new(Vec::new());
        let mut enc = TiffEncoder::new(&mut lzw).unwrap();
        for k in 0..3 {
            let p: Vec<u8> = page(k).iter().map(|&v| (v / 2) as u8).collect();
            enc.write_image_with_compression::<colortype::Gray8, _>(w, h, compression::Lzw, &p)
                .unwrap();
        }
        let (dims, vox) = read_tiff_stack(lzw.get_ref(), "lzw.tif").unwrap();
        assert_eq!((dims, &vox), ([6, 4, 3], &want));
        let mut deflate = std::io::Cursor::new(Vec::new());
        let mut enc = TiffEncoder::new(&mut deflate).unwrap();
        for k in 0..3 {
            enc.write_image_with_compression::<colortype::Gray16, _>(
                w,
                h,
                compression::Deflate::default(),
                &page(k),
            )
            .unwrap();
        }
        let (dims, vox) = read_tiff_stack(deflate.get_ref(), "deflate.tif").unwrap();
        assert_eq!((dims, &vox), ([6, 4, 3], &want));
        let file = std::env::temp_dir().join(format!("porelab-tiff-{}.tif", std::process::id()));
        std::fs::write(&file, deflate.get_ref()).unwrap();
        assert_eq!(stack_dims(&file).unwrap(), [6, 4, 3]);
        let _ = std::fs::remove_file(&file);
        let mut rgb = std::io::Cursor::new(Vec::new());
        TiffEncoder::new(&mut rgb)
            .unwrap()
            .write_image::<colortype::RGB8>(2, 2, &[0; 12])
            .unwrap();
        let e = read_tiff_stack(rgb.get_ref(), "rgb.tif")
            .unwrap_err()
            .to_string();
        assert!(e.contains("rgb.tif") && e.contains("grey"), "{e}");
    }

    /// Partial-volume stacks: 8- and 16-bit values are fractions of full
    /// scale, floats themselves; a float outside [0, 1] is refused with the
    /// file, the page and the value named.
    #[test]
    fn partial_volume_stacks_read_as_fractions() {
        use tiff::encoder::{colortype, TiffEncoder};
        let mut c = std::io::Cursor::new(Vec::new());
        let mut enc = TiffEncoder::new(&mut c).unwrap();
        enc.write_image::<colortype::Gray8>(2, 1, &[0, 255])
            .unwrap();
        enc.write_image::<colortype::Gray8>(2, 1, &[51, 102])
            .unwrap();
        let (dims, f) = read_tiff_fractions(c.get_ref(), "pv.tif").unwrap();
        assert_eq!(dims, [2, 1, 2]);
        assert_eq!(f, vec![0.0, 1.0, 0.2, 0.4]);
        let mut c = std::io::Cursor::new(Vec::new());
        let mut enc = TiffEncoder::new(&mut c).unwrap();
        enc.write_image::<colortype::Gray16>(2, 1, &[0, 65535])
            .unwrap();
        let (_, f) = read_tiff_fractions(c.get_ref(), "pv16.tif").unwrap();
        assert_eq!(f, vec![0.0, 1.0]);
        let mut c = std::io::Cursor::new(Vec::new());
        let mut enc = TiffEncoder::new(&mut c).unwrap();
        enc.write_image::<colortype::Gray32Float>(2, 1, &[0.25, 0.5])
            .unwrap();
        enc.write_image::<colortype::Gray32Float>(2, 1, &[0.5, 1.5])
            .unwrap();
        let e = read_tiff_fractions(c.get_ref(), "pvf.tif")
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("pvf.tif") && e.contains("page 1") && e.contains("1.5"),
            "{e}"
        );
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
