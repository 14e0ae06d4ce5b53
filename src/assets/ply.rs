//! PLY meshes (the BOP model format; also what `simrig dataset` writes as `model.ply`):
//! ASCII and binary little-endian, vertices and (polygon) faces, other elements skipped.

use super::mesh::TriMeshData;
use nalgebra::{Point3, Vector3};

fn bad(message: impl Into<String>) -> String {
    message.into()
}

/// A PLY list property's count and item types.
type ListTypes = Option<(String, String)>;

/// The most vertices a PLY face may list (polygons are fanned into triangles).
const MAX_POLYGON: usize = 256;

/// One element of the header: its name, count and properties.
#[derive(Default)]
struct Element {
    name: String,
    count: usize,
    /// (name, scalar type, list (count type, item type)).
    props: Vec<(String, String, ListTypes)>,
}

/// Parses the vertices and triangles of a PLY (ASCII or binary little-endian). Counts in the
/// header are checked against the bytes that follow before anything is allocated.
pub fn parse_ply(bytes: &[u8]) -> Result<TriMeshData, String> {
    let end = bytes
        .windows(11)
        .position(|w| w == b"end_header\n")
        .ok_or_else(|| bad("no `end_header` line: not a PLY file"))?
        + 11;
    let (ascii, elements) = parse_header(&String::from_utf8_lossy(&bytes[..end]))?;
    let body = &bytes[end..];
    // Every element takes at least one byte per property (two in ASCII: a digit and a space),
    // so a count the body cannot hold is an error before any work or allocation.
    for el in &elements {
        let min = el.props.len().max(1) * if ascii { 2 } else { 1 };
        if el.count.saturating_mul(min) > body.len() + 1 {
            return Err(bad(format!(
                "the header declares {} `{}` elements but the body has only {} bytes",
                el.count,
                el.name,
                body.len()
            )));
        }
    }
    let text = if ascii {
        String::from_utf8_lossy(body).into_owned()
    } else {
        String::new()
    };
    let mut reader = Body {
        ascii,
        tokens: text.split_whitespace(),
        bytes: body,
        off: 0,
    };
    let mesh = read_elements(&elements, &mut reader)?;
    let (vertices, triangles) = (mesh.vertices, mesh.triangles);
    if vertices.is_empty() {
        return Err(bad("the PLY has no vertices"));
    }
    if let Some(t) = triangles
        .iter()
        .find(|t| t.iter().any(|&i| i as usize >= vertices.len()))
    {
        return Err(bad(format!(
            "face {t:?} refers to a vertex beyond the {} vertices",
            vertices.len()
        )));
    }
    if vertices.iter().any(|v| !v.iter().all(|c| c.is_finite())) {
        return Err(bad("non-finite vertex coordinates"));
    }
    Ok(TriMeshData {
        vertices,
        triangles,
    })
}

/// The header: whether the body is ASCII, and the elements.
fn parse_header(header: &str) -> Result<(bool, Vec<Element>), String> {
    let mut lines = header.lines();
    if lines.next() != Some("ply") {
        return Err(bad("first line is not `ply`"));
    }
    let mut format = String::new();
    let mut elements: Vec<Element> = Vec::new();
    for line in lines {
        let t: Vec<&str> = line.split_whitespace().collect();
        match t.as_slice() {
            ["format", f, _] => format = f.to_string(),
            ["element", name, count] => elements.push(Element {
                name: name.to_string(),
                count: count
                    .parse()
                    .map_err(|_| bad(format!("bad element count in `{line}`")))?,
                props: Vec::new(),
            }),
            ["property", "list", ct, it, name] => elements
                .last_mut()
                .ok_or_else(|| bad("property before element"))?
                .props
                .push((
                    name.to_string(),
                    String::new(),
                    Some((ct.to_string(), it.to_string())),
                )),
            ["property", ty, name] => elements
                .last_mut()
                .ok_or_else(|| bad("property before element"))?
                .props
                .push((name.to_string(), ty.to_string(), None)),
            _ => {}
        }
    }
    match format.as_str() {
        "ascii" => Ok((true, elements)),
        "binary_little_endian" => Ok((false, elements)),
        f => Err(bad(format!(
            "PLY format `{f}` is not supported (ascii or binary_little_endian)"
        ))),
    }
}

/// The size in bytes of a PLY scalar type.
fn type_size(ty: &str) -> Option<usize> {
    match ty {
        "char" | "uchar" | "int8" | "uint8" => Some(1),
        "short" | "ushort" | "int16" | "uint16" => Some(2),
        "int" | "uint" | "float" | "int32" | "uint32" | "float32" => Some(4),
        "double" | "float64" => Some(8),
        _ => None,
    }
}

/// A little-endian binary scalar of type `ty` (its size already checked).
fn read_binary(b: &[u8], ty: &str) -> f64 {
    match ty {
        "char" | "int8" => b[0] as i8 as f64,
        "uchar" | "uint8" => b[0] as f64,
        "short" | "int16" => i16::from_le_bytes([b[0], b[1]]) as f64,
        "ushort" | "uint16" => u16::from_le_bytes([b[0], b[1]]) as f64,
        "int" | "int32" => i32::from_le_bytes([b[0], b[1], b[2], b[3]]) as f64,
        "uint" | "uint32" => u32::from_le_bytes([b[0], b[1], b[2], b[3]]) as f64,
        "float" | "float32" => f32::from_le_bytes([b[0], b[1], b[2], b[3]]) as f64,
        _ => f64::from_le_bytes([b[0], b[1], b[2], b[3], b[4], b[5], b[6], b[7]]),
    }
}

/// The body, read one scalar at a time in either encoding.
struct Body<'a> {
    ascii: bool,
    tokens: std::str::SplitWhitespace<'a>,
    bytes: &'a [u8],
    off: usize,
}

impl Body<'_> {
    /// The next scalar of type `ty`.
    fn next(&mut self, ty: &str) -> Result<f64, String> {
        let truncated = || bad("the PLY body ends early");
        if self.ascii {
            return self
                .tokens
                .next()
                .and_then(|t| t.parse::<f64>().ok())
                .ok_or_else(truncated);
        }
        let s = type_size(ty).ok_or_else(|| bad(format!("unknown PLY type `{ty}`")))?;
        let b = self
            .bytes
            .get(self.off..self.off + s)
            .ok_or_else(truncated)?;
        self.off += s;
        Ok(read_binary(b, ty))
    }
}

/// Reads every element: the vertices' x, y, z and the faces fanned into triangles.
fn read_elements(elements: &[Element], body: &mut Body<'_>) -> Result<TriMeshData, String> {
    let mut vertices = Vec::new();
    let mut triangles = Vec::new();
    for el in elements {
        for _ in 0..el.count {
            let mut xyz = [0.0f64; 3];
            for (name, ty, list) in &el.props {
                let Some((ct, it)) = list else {
                    let v = body.next(ty)?;
                    if el.name == "vertex" {
                        match name.as_str() {
                            "x" => xyz[0] = v,
                            "y" => xyz[1] = v,
                            "z" => xyz[2] = v,
                            _ => {}
                        }
                    }
                    continue;
                };
                let n = body.next(ct)?;
                if !(0.0..=MAX_POLYGON as f64).contains(&n) || n.fract() != 0.0 {
                    return Err(bad(format!(
                        "a `{}` list of {n} entries: expected 0 to {MAX_POLYGON}",
                        el.name
                    )));
                }
                let n = n as usize;
                let mut idx = Vec::with_capacity(n);
                for _ in 0..n {
                    idx.push(body.next(it)? as u32);
                }
                if el.name == "face" {
                    for k in 1..idx.len().saturating_sub(1) {
                        triangles.push([idx[0], idx[k], idx[k + 1]]);
                    }
                }
            }
            if el.name == "vertex" {
                vertices.push(Point3::from(Vector3::from(xyz)));
            }
        }
    }
    Ok(TriMeshData {
        vertices,
        triangles,
    })
}
