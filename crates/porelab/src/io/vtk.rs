//! VTK XML PolyData (`.vtp`) for sphere packings: points with per-point arrays,
//! one vertex cell per point, ASCII so that any VTK reader and a text editor
//! can open it. In ParaView: Glyph filter, glyph type Sphere, scale array
//! `radius`, scale factor 2 (the default sphere glyph has radius 0.5).

use std::fmt::Write;

/// A per-point array.
pub enum PointArray<'a> {
    /// One f64 per point.
    Scalar(&'a str, &'a [f64]),
    /// Three f64 per point.
    Vector(&'a str, &'a [glam::DVec3]),
    /// One integer per point.
    Int(&'a str, &'a [u32]),
}

/// The text of a `.vtp` file with the given points and arrays.
pub fn polydata_points(points: &[glam::DVec3], arrays: &[PointArray]) -> String {
    let n = points.len();
    let mut s = String::with_capacity(120 * n + 1024);
    s.push_str("<?xml version=\"1.0\"?>\n<VTKFile type=\"PolyData\" version=\"1.0\" byte_order=\"LittleEndian\">\n<PolyData>\n");
    writeln!(s, "<Piece NumberOfPoints=\"{n}\" NumberOfVerts=\"{n}\" NumberOfLines=\"0\" NumberOfStrips=\"0\" NumberOfPolys=\"0\">").unwrap();
    let scalar = arrays.iter().find_map(|a| match a {
        PointArray::Scalar(name, _) => Some(*name),
        _ => None,
    });
    match scalar {
        Some(name) => writeln!(s, "<PointData Scalars=\"{name}\">").unwrap(),
        None => s.push_str("<PointData>\n"),
    }
    for a in arrays {
        match a {
            PointArray::Scalar(name, v) => {
                writeln!(
                    s,
                    "<DataArray type=\"Float64\" Name=\"{name}\" format=\"ascii\">"
                )
                .unwrap();
                for x in v.iter() {
                    writeln!(s, "{x}").unwrap();
                }
            }
            PointArray::Vector(name, v) => {
                writeln!(s, "<DataArray type=\"Float64\" Name=\"{name}\" NumberOfComponents=\"3\" format=\"ascii\">").unwrap();
                for x in v.iter() {
                    writeln!(s, "{} {} {}", x.x, x.y, x.z).unwrap();
                }
            }
            PointArray::Int(name, v) => {
                writeln!(
                    s,
                    "<DataArray type=\"Int32\" Name=\"{name}\" format=\"ascii\">"
                )
                .unwrap();
                for x in v.iter() {
                    writeln!(s, "{x}").unwrap();
                }
            }
        }
        s.push_str("</DataArray>\n");
    }
    s.push_str("</PointData>\n<Points>\n<DataArray type=\"Float64\" NumberOfComponents=\"3\" format=\"ascii\">\n");
    for p in points {
        writeln!(s, "{} {} {}", p.x, p.y, p.z).unwrap();
    }
    s.push_str("</DataArray>\n</Points>\n<Verts>\n<DataArray type=\"Int64\" Name=\"connectivity\" format=\"ascii\">\n");
    for i in 0..n {
        writeln!(s, "{i}").unwrap();
    }
    s.push_str("</DataArray>\n<DataArray type=\"Int64\" Name=\"offsets\" format=\"ascii\">\n");
    for i in 1..=n {
        writeln!(s, "{i}").unwrap();
    }
    s.push_str("</DataArray>\n</Verts>\n</Piece>\n</PolyData>\n</VTKFile>\n");
    s
}
