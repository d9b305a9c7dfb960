//! VTK XML files for ParaView.
//!
//! * PolyData (`.vtp`) for sphere packings: points with per-point arrays, one
//!   vertex cell per point, ASCII so that any VTK reader and a text editor can
//!   open it. In ParaView: Glyph filter, glyph type Sphere, scale array
//!   `radius`, scale factor 2 (the default sphere glyph has radius 0.5).
//! * ImageData (`.vti`) for voxel fields: per-cell arrays in appended raw
//!   binary (little-endian, UInt64 block headers), compact for 10⁷ cells.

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

/// A per-cell array of an image: `components` Float32 values per cell.
pub struct CellArray<'a> {
    /// Array name.
    pub name: &'a str,
    /// Values per cell (1 or 3).
    pub components: usize,
    /// Cell values, x fastest, components interleaved.
    pub values: &'a [f32],
}

/// The bytes of a `.vti` file: `dims` cells of edge `spacing` (m) from `origin`,
/// with cell arrays (the first scalar and the first vector become ParaView's
/// defaults).
pub fn image_data_cells(
    dims: [usize; 3],
    spacing: f64,
    origin: [f64; 3],
    arrays: &[CellArray],
) -> Vec<u8> {
    let ext = format!("0 {} 0 {} 0 {}", dims[0], dims[1], dims[2]);
    let mut head = String::new();
    head.push_str("<?xml version=\"1.0\"?>\n<VTKFile type=\"ImageData\" version=\"1.0\" byte_order=\"LittleEndian\" header_type=\"UInt64\">\n");
    writeln!(
        head,
        "<ImageData WholeExtent=\"{ext}\" Origin=\"{:e} {:e} {:e}\" Spacing=\"{spacing:e} {spacing:e} {spacing:e}\">\n<Piece Extent=\"{ext}\">",
        origin[0], origin[1], origin[2]
    )
    .unwrap();
    let scalar = arrays.iter().find(|a| a.components == 1).map(|a| a.name);
    let vector = arrays.iter().find(|a| a.components == 3).map(|a| a.name);
    head.push_str("<CellData");
    if let Some(n) = scalar {
        write!(head, " Scalars=\"{n}\"").unwrap();
    }
    if let Some(n) = vector {
        write!(head, " Vectors=\"{n}\"").unwrap();
    }
    head.push_str(">\n");
    let mut offset = 0usize;
    for a in arrays {
        writeln!(
            head,
            "<DataArray type=\"Float32\" Name=\"{}\" NumberOfComponents=\"{}\" format=\"appended\" offset=\"{offset}\"/>",
            a.name, a.components
        )
        .unwrap();
        offset += 8 + 4 * a.values.len();
    }
    head.push_str("</CellData>\n</Piece>\n</ImageData>\n<AppendedData encoding=\"raw\">\n_");
    let mut out = head.into_bytes();
    out.reserve(offset + 64);
    for a in arrays {
        out.extend_from_slice(&((4 * a.values.len()) as u64).to_le_bytes());
        for v in a.values {
            out.extend_from_slice(&v.to_le_bytes());
        }
    }
    out.extend_from_slice(b"\n</AppendedData>\n</VTKFile>\n");
    out
}

/// The text of a ParaView collection (`.pvd`), a time series: one entry per
/// (time, part, file), the file named relative to the `.pvd`.
pub fn collection(entries: &[(f64, usize, &str)]) -> String {
    let mut pvd = String::from(
        "<?xml version=\"1.0\"?>\n<VTKFile type=\"Collection\" version=\"1.0\" byte_order=\"LittleEndian\">\n<Collection>\n",
    );
    for (t, part, file) in entries {
        writeln!(
            pvd,
            "<DataSet timestep=\"{t}\" part=\"{part}\" file=\"{file}\"/>"
        )
        .expect("a String takes any text");
    }
    pvd.push_str("</Collection>\n</VTKFile>\n");
    pvd
}

/// The text of a `.vtp` file with one quadrilateral per 2D platelet (the
/// rectangle of length l and thickness t in the x–y plane, z = 0, m) and cell
/// arrays `angle_deg` (axis from x) and `length_nm`.
pub fn platelets_polydata(
    plates: &[crate::clay::interaction::Platelet],
    thickness_m: f64,
) -> String {
    let n = plates.len();
    let mut s = String::with_capacity(200 * n + 1024);
    s.push_str("<?xml version=\"1.0\"?>\n<VTKFile type=\"PolyData\" version=\"1.0\" byte_order=\"LittleEndian\">\n<PolyData>\n");
    writeln!(s, "<Piece NumberOfPoints=\"{}\" NumberOfVerts=\"0\" NumberOfLines=\"0\" NumberOfStrips=\"0\" NumberOfPolys=\"{n}\">", 4 * n).unwrap();
    s.push_str("<CellData Scalars=\"angle_deg\">\n<DataArray type=\"Float64\" Name=\"angle_deg\" format=\"ascii\">\n");
    for p in plates {
        writeln!(s, "{}", p.angle.to_degrees().rem_euclid(180.0)).unwrap();
    }
    s.push_str("</DataArray>\n<DataArray type=\"Float64\" Name=\"length_nm\" format=\"ascii\">\n");
    for p in plates {
        writeln!(s, "{}", p.length * 1e9).unwrap();
    }
    s.push_str("</DataArray>\n</CellData>\n<Points>\n<DataArray type=\"Float64\" NumberOfComponents=\"3\" format=\"ascii\">\n");
    for p in plates {
        let a = 0.5 * p.length * p.axis();
        let b = 0.5 * thickness_m * p.axis().perp();
        for c in [
            p.centre - a - b,
            p.centre + a - b,
            p.centre + a + b,
            p.centre - a + b,
        ] {
            writeln!(s, "{:e} {:e} 0", c.x, c.y).unwrap();
        }
    }
    s.push_str("</DataArray>\n</Points>\n<Polys>\n<DataArray type=\"Int64\" Name=\"connectivity\" format=\"ascii\">\n");
    for i in 0..n {
        writeln!(s, "{} {} {} {}", 4 * i, 4 * i + 1, 4 * i + 2, 4 * i + 3).unwrap();
    }
    s.push_str("</DataArray>\n<DataArray type=\"Int64\" Name=\"offsets\" format=\"ascii\">\n");
    for i in 1..=n {
        writeln!(s, "{}", 4 * i).unwrap();
    }
    s.push_str("</DataArray>\n</Polys>\n</Piece>\n</PolyData>\n</VTKFile>\n");
    s
}

/// Polylines (`.vtp`) in appended raw binary: one line cell per path, with
/// Float32 point arrays (one value per path point) and Float64 / Int32 cell
/// arrays (one value per path). Streamlines in ParaView: colour by `speed_m_s`
/// or by a cell array such as `tortuosity`; *Tube* thickens them.
pub struct Polylines<'a> {
    /// The paths (m).
    pub paths: Vec<&'a [glam::DVec3]>,
    /// Per-point arrays: name and values of every path, concatenated in path order.
    pub point_scalars: Vec<(&'a str, Vec<f32>)>,
    /// Per-path real arrays.
    pub cell_scalars: Vec<(&'a str, Vec<f64>)>,
    /// Per-path integer arrays.
    pub cell_ints: Vec<(&'a str, Vec<i32>)>,
}

impl Polylines<'_> {
    /// The bytes of the file.
    pub fn encode(&self) -> Vec<u8> {
        let n_points: usize = self.paths.iter().map(|p| p.len()).sum();
        let n_lines = self.paths.len();
        let mut head = String::new();
        head.push_str("<?xml version=\"1.0\"?>\n<VTKFile type=\"PolyData\" version=\"1.0\" byte_order=\"LittleEndian\" header_type=\"UInt64\">\n<PolyData>\n");
        writeln!(head, "<Piece NumberOfPoints=\"{n_points}\" NumberOfVerts=\"0\" NumberOfLines=\"{n_lines}\" NumberOfStrips=\"0\" NumberOfPolys=\"0\">").unwrap();
        let mut blocks: Vec<Vec<u8>> = Vec::new();
        let mut offset = 0usize;
        let mut array = |head: &mut String, decl: String, bytes: Vec<u8>| {
            writeln!(head, "{decl} format=\"appended\" offset=\"{offset}\"/>").unwrap();
            offset += 8 + bytes.len();
            blocks.push(bytes);
        };
        let f32s = |v: &[f32]| v.iter().flat_map(|x| x.to_le_bytes()).collect::<Vec<u8>>();
        match self.point_scalars.first() {
            Some((name, _)) => writeln!(head, "<PointData Scalars=\"{name}\">").unwrap(),
            None => head.push_str("<PointData>\n"),
        }
        for (name, v) in &self.point_scalars {
            assert_eq!(v.len(), n_points, "point array {name}");
            array(
                &mut head,
                format!("<DataArray type=\"Float32\" Name=\"{name}\""),
                f32s(v),
            );
        }
        head.push_str("</PointData>\n<CellData>\n");
        for (name, v) in &self.cell_scalars {
            array(
                &mut head,
                format!("<DataArray type=\"Float64\" Name=\"{name}\""),
                v.iter().flat_map(|x| x.to_le_bytes()).collect(),
            );
        }
        for (name, v) in &self.cell_ints {
            array(
                &mut head,
                format!("<DataArray type=\"Int32\" Name=\"{name}\""),
                v.iter().flat_map(|x| x.to_le_bytes()).collect(),
            );
        }
        head.push_str("</CellData>\n<Points>\n");
        let pts: Vec<f32> = self
            .paths
            .iter()
            .flat_map(|p| p.iter().flat_map(|x| [x.x as f32, x.y as f32, x.z as f32]))
            .collect();
        array(
            &mut head,
            "<DataArray type=\"Float32\" NumberOfComponents=\"3\"".into(),
            f32s(&pts),
        );
        head.push_str("</Points>\n<Lines>\n");
        let conn: Vec<u8> = (0..n_points as i64).flat_map(|k| k.to_le_bytes()).collect();
        array(
            &mut head,
            "<DataArray type=\"Int64\" Name=\"connectivity\"".into(),
            conn,
        );
        let mut end = 0i64;
        let offsets: Vec<u8> = self
            .paths
            .iter()
            .flat_map(|p| {
                end += p.len() as i64;
                end.to_le_bytes()
            })
            .collect();
        array(
            &mut head,
            "<DataArray type=\"Int64\" Name=\"offsets\"".into(),
            offsets,
        );
        head.push_str("</Lines>\n</Piece>\n</PolyData>\n<AppendedData encoding=\"raw\">\n_");
        let mut out = head.into_bytes();
        for b in blocks {
            out.extend_from_slice(&(b.len() as u64).to_le_bytes());
            out.extend_from_slice(&b);
        }
        out.extend_from_slice(b"\n</AppendedData>\n</VTKFile>\n");
        out
    }
}
