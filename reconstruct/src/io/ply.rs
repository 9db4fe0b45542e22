//! PLY point clouds and meshes: ASCII, binary little- and big-endian.
//!
//! A hand-written reader rather than a crate: `ply-rs` has had no release
//! since 2020, and both it and its fork `ply-rs-bw` decode every element into
//! a generic map of named properties (slow for the 200 000-cell `range_grid`
//! of a Stanford scan) and report errors without the element and index at
//! fault. This reader knows the whole grammar (every scalar type, list
//! properties, any number of elements), keeps the vertex properties it
//! understands, the faces, and the Stanford `range_grid`, and skips every
//! other element or property. Errors name the file, the element and the
//! entry where the body disagrees with the header.

use std::io::Write;
use std::path::Path;

use nalgebra::{Point3, Vector3};

use super::{format_err, read_all, write_atomic};
use crate::{PointCloud, ReconstructError, TriangleMesh};

/// How a PLY body is encoded.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum PlyFormat {
    Ascii,
    #[default]
    BinaryLittleEndian,
    BinaryBigEndian,
}

impl PlyFormat {
    fn header_name(self) -> &'static str {
        match self {
            PlyFormat::Ascii => "ascii",
            PlyFormat::BinaryLittleEndian => "binary_little_endian",
            PlyFormat::BinaryBigEndian => "binary_big_endian",
        }
    }
}

impl std::str::FromStr for PlyFormat {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "ascii" => Ok(PlyFormat::Ascii),
            "binary" | "binary_little_endian" | "le" => Ok(PlyFormat::BinaryLittleEndian),
            "binary_big_endian" | "be" => Ok(PlyFormat::BinaryBigEndian),
            _ => Err(format!(
                "unknown PLY format {s:?} (expected ascii, binary_little_endian or binary_big_endian)"
            )),
        }
    }
}

/// The Stanford range-scan grid: for each cell (row-major, `width` columns),
/// the vertex seen there, if any.
#[derive(Debug, Clone, PartialEq)]
pub struct RangeGrid {
    pub width: u32,
    pub height: u32,
    pub cells: Vec<Option<u32>>,
}

/// Everything a PLY file holds that genscan uses.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct PlyScan {
    pub cloud: PointCloud,
    /// Faces, fan-triangulated.
    pub triangles: Vec<[u32; 3]>,
    /// The `range_grid` element of a Stanford range scan.
    pub grid: Option<RangeGrid>,
    /// Whether the file states its unit (a `comment unit` line). When it does
    /// not, `cloud.unit` holds the default, millimetres — wrong for Stanford
    /// scans, which are in metres: see [`PlyScan::assume_unit`].
    pub unit_stated: bool,
}

impl PlyScan {
    /// Labels the points with `unit` when the file did not state one (the
    /// CLI's `--unit`); a unit the file states always wins.
    pub fn assume_unit(&mut self, unit: &str) {
        if !self.unit_stated {
            self.cloud.unit = unit.to_string();
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum Scalar {
    I8,
    U8,
    I16,
    U16,
    I32,
    U32,
    F32,
    F64,
}

impl Scalar {
    fn parse(s: &str) -> Option<Scalar> {
        Some(match s {
            "char" | "int8" => Scalar::I8,
            "uchar" | "uint8" => Scalar::U8,
            "short" | "int16" => Scalar::I16,
            "ushort" | "uint16" => Scalar::U16,
            "int" | "int32" => Scalar::I32,
            "uint" | "uint32" => Scalar::U32,
            "float" | "float32" => Scalar::F32,
            "double" | "float64" => Scalar::F64,
            _ => return None,
        })
    }
    fn size(self) -> usize {
        match self {
            Scalar::I8 | Scalar::U8 => 1,
            Scalar::I16 | Scalar::U16 => 2,
            Scalar::I32 | Scalar::U32 | Scalar::F32 => 4,
            Scalar::F64 => 8,
        }
    }
    fn is_integer(self) -> bool {
        !matches!(self, Scalar::F32 | Scalar::F64)
    }
}

#[derive(Debug, Clone)]
enum PropKind {
    Scalar(Scalar),
    List { count: Scalar, item: Scalar },
}

#[derive(Debug, Clone)]
struct Property {
    name: String,
    kind: PropKind,
}

#[derive(Debug, Clone)]
struct Element {
    name: String,
    count: usize,
    props: Vec<Property>,
}

struct Header {
    format: PlyFormat,
    elements: Vec<Element>,
    unit: Option<String>,
    num_cols: Option<u32>,
    num_rows: Option<u32>,
    body_start: usize,
}

fn parse_header(path: &Path, bytes: &[u8]) -> Result<Header, ReconstructError> {
    if !bytes.starts_with(b"ply") {
        return Err(format_err(
            path,
            "not a PLY file (does not start with \"ply\")",
        ));
    }
    // The header is ASCII lines up to and including "end_header".
    let mut pos = 0;
    let mut lines = Vec::new();
    loop {
        let Some(nl) = bytes[pos..].iter().position(|&b| b == b'\n') else {
            return Err(format_err(path, "PLY header has no end_header line"));
        };
        let line = std::str::from_utf8(&bytes[pos..pos + nl])
            .map_err(|_| {
                format_err(
                    path,
                    format!("PLY header line {} is not text", lines.len() + 1),
                )
            })?
            .trim_end_matches('\r')
            .to_string();
        pos += nl + 1;
        let done = line.trim() == "end_header";
        lines.push(line);
        if done {
            break;
        }
    }
    let mut format = None;
    let mut elements: Vec<Element> = Vec::new();
    let mut unit = None;
    let (mut num_cols, mut num_rows) = (None, None);
    for (i, line) in lines.iter().enumerate().skip(1) {
        let lno = i + 1;
        let words: Vec<&str> = line.split_whitespace().collect();
        let bad = |m: String| format_err(path, format!("PLY header line {lno} ({line:?}): {m}"));
        match words.first().copied() {
            None | Some("end_header") => {}
            Some("comment") => {
                if words.get(1) == Some(&"unit") {
                    if let Some(u) = words.get(2) {
                        unit = Some(u.to_string());
                    }
                }
            }
            Some("obj_info") => {
                let v = words.get(2).and_then(|s| s.parse::<u32>().ok());
                match words.get(1).copied() {
                    Some("num_cols") => num_cols = v,
                    Some("num_rows") => num_rows = v,
                    _ => {}
                }
            }
            Some("format") => {
                format = Some(match words.get(1).copied() {
                    Some("ascii") => PlyFormat::Ascii,
                    Some("binary_little_endian") => PlyFormat::BinaryLittleEndian,
                    Some("binary_big_endian") => PlyFormat::BinaryBigEndian,
                    other => return Err(bad(format!("unknown format {other:?}"))),
                });
                if words.get(2) != Some(&"1.0") {
                    return Err(bad("only PLY version 1.0 is known".into()));
                }
            }
            Some("element") => {
                if words.len() != 3 {
                    return Err(bad("expected: element NAME COUNT".into()));
                }
                let count = words[2]
                    .parse::<usize>()
                    .map_err(|_| bad(format!("element count {:?} is not a number", words[2])))?;
                elements.push(Element {
                    name: words[1].to_string(),
                    count,
                    props: Vec::new(),
                });
            }
            Some("property") => {
                let el = elements
                    .last_mut()
                    .ok_or_else(|| bad("property before any element".into()))?;
                let kind = if words.get(1) == Some(&"list") {
                    if words.len() != 5 {
                        return Err(bad(
                            "expected: property list COUNT_TYPE ITEM_TYPE NAME".into()
                        ));
                    }
                    let count = Scalar::parse(words[2])
                        .filter(|s| s.is_integer())
                        .ok_or_else(|| bad(format!("bad list count type {:?}", words[2])))?;
                    let item = Scalar::parse(words[3])
                        .ok_or_else(|| bad(format!("unknown type {:?}", words[3])))?;
                    PropKind::List { count, item }
                } else {
                    if words.len() != 3 {
                        return Err(bad("expected: property TYPE NAME".into()));
                    }
                    PropKind::Scalar(
                        Scalar::parse(words[1])
                            .ok_or_else(|| bad(format!("unknown type {:?}", words[1])))?,
                    )
                };
                el.props.push(Property {
                    name: words.last().unwrap_or(&"").to_string(),
                    kind,
                });
            }
            Some(other) => return Err(bad(format!("unknown keyword {other:?}"))),
        }
    }
    let format = format.ok_or_else(|| format_err(path, "PLY header has no format line"))?;
    Ok(Header {
        format,
        elements,
        unit,
        num_cols,
        num_rows,
        body_start: pos,
    })
}

/// The fewest bytes one entry of `el` takes: its scalars' and list counts'
/// bytes (binary) or a character per property (ASCII). Reservations are
/// capped by it, so a header claiming billions of vertices over a few KB
/// allocates no more than the body could hold, and the reader's message
/// names the entry where the data ends.
fn min_entry_bytes(format: PlyFormat, el: &Element) -> usize {
    el.props
        .iter()
        .map(|p| match (format, &p.kind) {
            (PlyFormat::Ascii, _) => 1,
            (_, PropKind::Scalar(t)) | (_, PropKind::List { count: t, .. }) => t.size(),
        })
        .sum::<usize>()
        .max(1)
}

/// Pulls values out of the body in the file's encoding.
enum Body<'a> {
    Ascii {
        tokens: std::str::SplitAsciiWhitespace<'a>,
    },
    Binary {
        bytes: &'a [u8],
        pos: usize,
        big: bool,
    },
}

impl Body<'_> {
    /// The next value, or `Err(message)` when the body ends or is malformed.
    fn next(&mut self, ty: Scalar) -> Result<f64, String> {
        match self {
            Body::Ascii { tokens } => {
                let t = tokens.next().ok_or("the body ends early")?;
                let v: f64 = t.parse().map_err(|_| format!("{t:?} is not a number"))?;
                if ty.is_integer() && v.fract() != 0.0 {
                    return Err(format!("{t:?} is not an integer"));
                }
                Ok(v)
            }
            Body::Binary { bytes, pos, big } => {
                let n = ty.size();
                if *pos + n > bytes.len() {
                    return Err(format!(
                        "truncated binary body: needs byte {} but the body has {}",
                        *pos + n,
                        bytes.len()
                    ));
                }
                let mut b = [0u8; 8];
                b[..n].copy_from_slice(&bytes[*pos..*pos + n]);
                if *big {
                    b[..n].reverse();
                }
                *pos += n;
                Ok(match ty {
                    Scalar::I8 => b[0] as i8 as f64,
                    Scalar::U8 => b[0] as f64,
                    Scalar::I16 => i16::from_le_bytes([b[0], b[1]]) as f64,
                    Scalar::U16 => u16::from_le_bytes([b[0], b[1]]) as f64,
                    Scalar::I32 => i32::from_le_bytes([b[0], b[1], b[2], b[3]]) as f64,
                    Scalar::U32 => u32::from_le_bytes([b[0], b[1], b[2], b[3]]) as f64,
                    Scalar::F32 => f32::from_le_bytes([b[0], b[1], b[2], b[3]]) as f64,
                    Scalar::F64 => f64::from_le_bytes(b),
                })
            }
        }
    }

    /// Skips one value (cheaper than parsing for binary bodies).
    fn skip(&mut self, ty: Scalar, n: usize) -> Result<(), String> {
        match self {
            Body::Binary { bytes, pos, .. } => {
                let need = ty.size().saturating_mul(n);
                if pos.saturating_add(need) > bytes.len() {
                    return Err(format!(
                        "truncated binary body: needs byte {} but the body has {}",
                        *pos + need,
                        bytes.len()
                    ));
                }
                *pos += need;
                Ok(())
            }
            Body::Ascii { .. } => {
                for _ in 0..n {
                    self.next(ty)?;
                }
                Ok(())
            }
        }
    }

    fn rest_is_empty(&mut self) -> bool {
        match self {
            Body::Ascii { tokens } => tokens.next().is_none(),
            Body::Binary { bytes, pos, .. } => *pos == bytes.len(),
        }
    }
}

/// Where a vertex property lands in the cloud.
#[derive(Clone, Copy)]
enum Slot {
    Pos(usize),
    Normal(usize),
    Color(usize),
    Confidence,
    Skip,
}

fn vertex_slot(name: &str) -> Slot {
    match name {
        "x" => Slot::Pos(0),
        "y" => Slot::Pos(1),
        "z" => Slot::Pos(2),
        "nx" => Slot::Normal(0),
        "ny" => Slot::Normal(1),
        "nz" => Slot::Normal(2),
        "red" | "r" | "diffuse_red" => Slot::Color(0),
        "green" | "g" | "diffuse_green" => Slot::Color(1),
        "blue" | "b" | "diffuse_blue" => Slot::Color(2),
        "confidence" | "quality" | "scalar_confidence" => Slot::Confidence,
        _ => Slot::Skip,
    }
}

fn color_byte(v: f64, ty: Scalar) -> u8 {
    // Float colours are 0..1 by convention; integer ones 0..255.
    let v = if ty.is_integer() { v } else { v * 255.0 };
    v.round().clamp(0.0, 255.0) as u8
}

/// Reads a PLY file: vertices with their known properties, faces and the
/// Stanford `range_grid`; other elements and properties are skipped.
pub fn read_ply_scan(path: impl AsRef<Path>) -> Result<PlyScan, ReconstructError> {
    let path = path.as_ref();
    let bytes = read_all(path)?;
    let header = parse_header(path, &bytes)?;
    let body_bytes = &bytes[header.body_start..];
    let mut body = match header.format {
        PlyFormat::Ascii => Body::Ascii {
            tokens: std::str::from_utf8(body_bytes)
                .map_err(|_| format_err(path, "ASCII PLY body is not text"))?
                .split_ascii_whitespace(),
        },
        f => Body::Binary {
            bytes: body_bytes,
            pos: 0,
            big: f == PlyFormat::BinaryBigEndian,
        },
    };
    let mut scan = PlyScan::default();
    if let Some(u) = &header.unit {
        scan.cloud.unit = u.clone();
        scan.unit_stated = true;
    }
    let mut seen_vertex = false;
    for el in &header.elements {
        let at = |i: usize, m: String| {
            format_err(
                path,
                format!(
                    "element {} entry {i} of {} (as the header says): {m}",
                    el.name, el.count
                ),
            )
        };
        match el.name.as_str() {
            "vertex" => {
                seen_vertex = true;
                let slots: Vec<Slot> = el.props.iter().map(|p| vertex_slot(&p.name)).collect();
                let has = |f: fn(&Slot) -> bool, what: &str| -> Result<bool, ReconstructError> {
                    let n = slots.iter().filter(|s| f(s)).count();
                    match n {
                        0 => Ok(false),
                        3 => Ok(true),
                        _ => Err(format_err(
                            path,
                            format!("vertex element has {n} of the 3 {what} properties"),
                        )),
                    }
                };
                if !has(|s| matches!(s, Slot::Pos(_)), "x y z")? {
                    return Err(format_err(path, "vertex element has no x, y, z properties"));
                }
                let with_n = has(|s| matches!(s, Slot::Normal(_)), "nx ny nz")?;
                let with_c = has(|s| matches!(s, Slot::Color(_)), "red green blue")?;
                let with_q = slots.iter().any(|s| matches!(s, Slot::Confidence));
                let cloud = &mut scan.cloud;
                let fits = body_bytes.len() / min_entry_bytes(header.format, el);
                cloud.points.reserve(el.count.min(fits));
                for i in 0..el.count {
                    let (mut p, mut n, mut c, mut q) = ([0.0; 3], [0.0; 3], [0u8; 3], 1.0f32);
                    for (prop, slot) in el.props.iter().zip(&slots) {
                        match (&prop.kind, *slot) {
                            (PropKind::Scalar(t), Slot::Skip) => {
                                body.skip(*t, 1).map_err(|m| at(i, m))?
                            }
                            (PropKind::Scalar(t), slot) => {
                                let v = body.next(*t).map_err(|m| at(i, m))?;
                                match slot {
                                    Slot::Pos(k) => p[k] = v,
                                    Slot::Normal(k) => n[k] = v,
                                    Slot::Color(k) => c[k] = color_byte(v, *t),
                                    Slot::Confidence => q = v as f32,
                                    Slot::Skip => {}
                                }
                            }
                            (PropKind::List { count, item }, _) => {
                                let len = body.next(*count).map_err(|m| at(i, m))?;
                                body.skip(*item, len as usize).map_err(|m| at(i, m))?;
                            }
                        }
                    }
                    cloud.points.push(Point3::new(p[0], p[1], p[2]));
                    if with_n {
                        cloud.normals.push(Vector3::new(n[0], n[1], n[2]));
                    }
                    if with_c {
                        cloud.colors.push(c);
                    }
                    if with_q {
                        cloud.confidence.push(q);
                    }
                }
            }
            "face" | "range_grid" => {
                let is_grid = el.name == "range_grid";
                let idx_prop = el.props.iter().position(|p| {
                    matches!(p.kind, PropKind::List { .. })
                        && matches!(
                            p.name.as_str(),
                            "vertex_indices" | "vertex_index" | "vertex_ind"
                        )
                });
                let Some(idx_prop) = idx_prop else {
                    // Not a kind of face list we know: skip it whole.
                    skip_element(&mut body, el).map_err(|(i, m)| at(i, m))?;
                    continue;
                };
                let nv = scan.cloud.points.len();
                let mut cells = Vec::new();
                let mut idx = Vec::new();
                for i in 0..el.count {
                    for (k, prop) in el.props.iter().enumerate() {
                        match &prop.kind {
                            PropKind::Scalar(t) => body.skip(*t, 1).map_err(|m| at(i, m))?,
                            PropKind::List { count, item } => {
                                let len = body.next(*count).map_err(|m| at(i, m))? as usize;
                                if k != idx_prop {
                                    body.skip(*item, len).map_err(|m| at(i, m))?;
                                    continue;
                                }
                                idx.clear();
                                for _ in 0..len {
                                    let v = body.next(*item).map_err(|m| at(i, m))?;
                                    if v < 0.0 || v as usize >= nv {
                                        return Err(at(
                                            i,
                                            format!("vertex index {v} is not below the vertex count {nv}"),
                                        ));
                                    }
                                    idx.push(v as u32);
                                }
                            }
                        }
                    }
                    if is_grid {
                        match idx.len() {
                            0 => cells.push(None),
                            1 => cells.push(Some(idx[0])),
                            n => {
                                return Err(at(
                                    i,
                                    format!("range_grid cell lists {n} vertices, expected 0 or 1"),
                                ))
                            }
                        }
                    } else {
                        // Fan triangulation of convex polygons.
                        for j in 1..idx.len().saturating_sub(1) {
                            scan.triangles.push([idx[0], idx[j], idx[j + 1]]);
                        }
                    }
                }
                if is_grid {
                    let (w, h) = match (header.num_cols, header.num_rows) {
                        (Some(w), Some(h)) if w as usize * h as usize == el.count => (w, h),
                        _ => {
                            return Err(format_err(
                                path,
                                format!(
                                    "range_grid has {} cells but obj_info num_cols × num_rows is {:?} × {:?}",
                                    el.count, header.num_cols, header.num_rows
                                ),
                            ))
                        }
                    };
                    scan.grid = Some(RangeGrid {
                        width: w,
                        height: h,
                        cells,
                    });
                }
            }
            _ => skip_element(&mut body, el).map_err(|(i, m)| at(i, m))?,
        }
    }
    if !seen_vertex {
        return Err(format_err(path, "PLY file has no vertex element"));
    }
    if !body.rest_is_empty() {
        let counts: Vec<String> = header
            .elements
            .iter()
            .map(|e| format!("{} {}", e.count, e.name))
            .collect();
        return Err(format_err(
            path,
            format!(
                "data continues after the {} the header declares (wrong element count?)",
                counts.join(", ")
            ),
        ));
    }
    scan.cloud
        .check_lengths()
        .map_err(|m| format_err(path, m))?;
    Ok(scan)
}

fn skip_element(body: &mut Body<'_>, el: &Element) -> Result<(), (usize, String)> {
    for i in 0..el.count {
        for prop in &el.props {
            match &prop.kind {
                PropKind::Scalar(t) => body.skip(*t, 1).map_err(|m| (i, m))?,
                PropKind::List { count, item } => {
                    let len = body.next(*count).map_err(|m| (i, m))?;
                    body.skip(*item, len as usize).map_err(|m| (i, m))?;
                }
            }
        }
    }
    Ok(())
}

/// Reads the vertices of a PLY file as a point cloud (any extra elements,
/// such as faces or a Stanford `range_grid`, are checked and dropped).
pub fn read_ply(path: impl AsRef<Path>) -> Result<PointCloud, ReconstructError> {
    Ok(read_ply_scan(path)?.cloud)
}

/// Reads a PLY mesh (vertices and faces, fan-triangulated).
pub fn read_ply_mesh(path: impl AsRef<Path>) -> Result<TriangleMesh, ReconstructError> {
    let scan = read_ply_scan(path)?;
    Ok(TriangleMesh {
        vertices: scan.cloud,
        triangles: scan.triangles,
    })
}

/// Writes a point cloud as PLY (atomically): `x y z` as double, then
/// `nx ny nz` (float), `red green blue` (uchar) and `confidence` (float)
/// when the cloud has them; the unit as a `comment unit` line.
pub fn write_ply(
    path: impl AsRef<Path>,
    cloud: &PointCloud,
    format: PlyFormat,
) -> Result<(), ReconstructError> {
    write_ply_impl(path.as_ref(), cloud, &[], format)
}

/// Writes a triangle mesh as PLY (vertex element as [`write_ply`], then a
/// `face` element with `vertex_indices`).
pub fn write_mesh_ply(
    path: impl AsRef<Path>,
    mesh: &TriangleMesh,
    format: PlyFormat,
) -> Result<(), ReconstructError> {
    let path = path.as_ref();
    mesh.validate()
        .map_err(|m| format_err(path, format!("cannot write mesh: {m}")))?;
    write_ply_impl(path, &mesh.vertices, &mesh.triangles, format)
}

fn write_ply_impl(
    path: &Path,
    cloud: &PointCloud,
    triangles: &[[u32; 3]],
    format: PlyFormat,
) -> Result<(), ReconstructError> {
    cloud
        .check_lengths()
        .map_err(|m| format_err(path, format!("cannot write cloud: {m}")))?;
    if cloud.unit.split_whitespace().count() != 1 {
        return Err(format_err(
            path,
            format!("unit {:?} must be one word", cloud.unit),
        ));
    }
    let (with_n, with_c, with_q) = (
        !cloud.normals.is_empty(),
        !cloud.colors.is_empty(),
        !cloud.confidence.is_empty(),
    );
    let mut header = format!(
        "ply\nformat {} 1.0\ncomment written by genscan\ncomment unit {}\nelement vertex {}\n\
         property double x\nproperty double y\nproperty double z\n",
        format.header_name(),
        cloud.unit,
        cloud.len()
    );
    if with_n {
        header += "property float nx\nproperty float ny\nproperty float nz\n";
    }
    if with_c {
        header += "property uchar red\nproperty uchar green\nproperty uchar blue\n";
    }
    if with_q {
        header += "property float confidence\n";
    }
    if !triangles.is_empty() {
        header += &format!(
            "element face {}\nproperty list uchar int vertex_indices\n",
            triangles.len()
        );
    }
    header += "end_header\n";
    write_atomic(path, |w| {
        w.write_all(header.as_bytes())?;
        match format {
            PlyFormat::Ascii => {
                for i in 0..cloud.len() {
                    let p = cloud.points[i];
                    write!(w, "{} {} {}", p.x, p.y, p.z)?;
                    if with_n {
                        let n = cloud.normals[i];
                        write!(w, " {} {} {}", n.x as f32, n.y as f32, n.z as f32)?;
                    }
                    if with_c {
                        let c = cloud.colors[i];
                        write!(w, " {} {} {}", c[0], c[1], c[2])?;
                    }
                    if with_q {
                        write!(w, " {}", cloud.confidence[i])?;
                    }
                    writeln!(w)?;
                }
                for t in triangles {
                    writeln!(w, "3 {} {} {}", t[0], t[1], t[2])?;
                }
            }
            PlyFormat::BinaryLittleEndian | PlyFormat::BinaryBigEndian => {
                let big = format == PlyFormat::BinaryBigEndian;
                macro_rules! put {
                    ($v:expr) => {
                        if big {
                            w.write_all(&$v.to_be_bytes())?
                        } else {
                            w.write_all(&$v.to_le_bytes())?
                        }
                    };
                }
                for i in 0..cloud.len() {
                    let p = cloud.points[i];
                    put!(p.x);
                    put!(p.y);
                    put!(p.z);
                    if with_n {
                        let n = cloud.normals[i];
                        put!(n.x as f32);
                        put!(n.y as f32);
                        put!(n.z as f32);
                    }
                    if with_c {
                        w.write_all(&cloud.colors[i])?;
                    }
                    if with_q {
                        put!(cloud.confidence[i]);
                    }
                }
                for t in triangles {
                    w.write_all(&[3u8])?;
                    for &k in t {
                        put!(k as i32);
                    }
                }
            }
        }
        Ok(())
    })
}
