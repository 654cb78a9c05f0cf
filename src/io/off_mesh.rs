//! ModelNet's `.off` meshes, and points sampled uniformly on their surface.
//!
//! The reader takes what the real files contain: `#` comments and blank lines, faces with more
//! than 3 vertices (fanned into triangles), extra values after a face's indices (colours), and
//! the malformed header of part of ModelNet where the counts follow `OFF` on the same line
//! (`OFF490 518 0`).

use std::path::Path;

use crate::error::{PccnError, Result};
use crate::rng::SplitMix64;

/// A triangle mesh.
#[derive(Clone, Debug, PartialEq)]
pub struct TriangleMesh {
    /// Vertex positions.
    pub vertices: Vec<[f32; 3]>,
    /// Vertex indices of each triangle.
    pub triangles: Vec<[u32; 3]>,
    /// Faces as written in the file (before fanning polygons into triangles).
    pub faces: usize,
}

/// Reads an `.off` file.
///
/// # Errors
/// Names the file and the line: a missing or malformed header, fewer vertices or faces than the
/// header says (refused at the header when the file has fewer lines than it promises), a
/// coordinate that is not a number, a face with fewer than 3 vertices or an index out of range,
/// a byte that is not UTF-8.
pub fn read_off(path: &Path) -> Result<TriangleMesh> {
    let text = crate::io::read_text(path)?;
    parse_off(&text).map_err(|(line, message)| match line {
        Some(line) => PccnError::format(path, format!("line {line}: {message}")),
        None => PccnError::format(path, message),
    })
}

type ParseError = (Option<usize>, String);

/// Parses `.off` text; errors carry the 1-based line number.
pub(crate) fn parse_off(text: &str) -> std::result::Result<TriangleMesh, ParseError> {
    // Meaningful lines with their numbers, comments and blanks dropped.
    let mut lines = text.lines().enumerate().map(|(i, l)| (i + 1, l.split('#').next().unwrap_or("").trim())).filter(|(_, l)| !l.is_empty());
    let (header_line, header) = lines.next().ok_or((None, "empty file: expected an OFF header".to_string()))?;
    let rest = header.strip_prefix("OFF").ok_or((Some(header_line), format!("expected the header `OFF`, found `{header}`")))?.trim();
    let (counts_line, counts) = if rest.is_empty() {
        lines.next().ok_or((Some(header_line), "the file ends before the vertex and face counts".to_string()))?
    } else {
        (header_line, rest)
    };
    let numbers: Vec<usize> = counts
        .split_whitespace()
        .map(|t| t.parse().map_err(|_| (Some(counts_line), format!("`{t}` is not a count"))))
        .collect::<std::result::Result<_, _>>()?;
    let (vertex_count, face_count) = match numbers[..] {
        [v, f, ..] => (v, f),
        _ => return Err((Some(counts_line), format!("expected `vertices faces edges`, found `{counts}`"))),
    };

    // One vertex or face per line: a header that promises more than the lines left is refused
    // before anything is allocated by its counts.
    let left = lines.clone().count();
    if vertex_count > left {
        return Err((Some(counts_line), format!("the header promises {vertex_count} vertices but the file ends after {left}")));
    }
    if face_count > left - vertex_count {
        let after = left - vertex_count;
        return Err((Some(counts_line), format!("the header promises {face_count} faces but the file ends after {after}")));
    }

    let mut vertices = Vec::with_capacity(vertex_count);
    for v in 0..vertex_count {
        let (line, text) =
            lines.next().ok_or((None, format!("the header promises {vertex_count} vertices but the file ends after {v}")))?;
        let coords: Vec<f32> = text
            .split_whitespace()
            .take(3)
            .map(|t| t.parse().map_err(|_| (Some(line), format!("`{t}` is not a coordinate"))))
            .collect::<std::result::Result<_, _>>()?;
        if coords.len() < 3 || coords.iter().any(|c| !c.is_finite()) {
            return Err((Some(line), format!("a vertex needs 3 finite coordinates, found `{text}`")));
        }
        vertices.push([coords[0], coords[1], coords[2]]);
    }

    let mut triangles = Vec::with_capacity(face_count);
    for f in 0..face_count {
        let (line, text) = lines.next().ok_or((None, format!("the header promises {face_count} faces but the file ends after {f}")))?;
        let mut tokens = text.split_whitespace();
        let n: usize = tokens
            .next()
            .and_then(|t| t.parse().ok())
            .ok_or((Some(line), format!("a face starts with its vertex count, found `{text}`")))?;
        if n < 3 {
            return Err((Some(line), format!("a face needs at least 3 vertices, this one has {n}")));
        }
        let indices: Vec<u32> = tokens
            .take(n)
            .map(|t| match t.parse::<u32>() {
                Ok(i) if (i as usize) < vertex_count => Ok(i),
                Ok(i) => Err((Some(line), format!("vertex index {i} is out of range (the mesh has {vertex_count} vertices)"))),
                Err(_) => Err((Some(line), format!("`{t}` is not a vertex index"))),
            })
            .collect::<std::result::Result<_, _>>()?;
        if indices.len() < n {
            return Err((Some(line), format!("the face promises {n} vertices but lists {}", indices.len())));
        }
        for i in 1..n - 1 {
            triangles.push([indices[0], indices[i], indices[i + 1]]);
        }
    }
    Ok(TriangleMesh { vertices, triangles, faces: face_count })
}

impl TriangleMesh {
    fn triangle_area(&self, t: &[u32; 3]) -> f32 {
        let [a, b, c] = t.map(|i| self.vertices[i as usize]);
        let u = [b[0] - a[0], b[1] - a[1], b[2] - a[2]];
        let v = [c[0] - a[0], c[1] - a[1], c[2] - a[2]];
        let cross = [u[1] * v[2] - u[2] * v[1], u[2] * v[0] - u[0] * v[2], u[0] * v[1] - u[1] * v[0]];
        0.5 * (cross[0] * cross[0] + cross[1] * cross[1] + cross[2] * cross[2]).sqrt()
    }

    /// Total surface area.
    pub fn area(&self) -> f32 {
        self.triangles.iter().map(|t| self.triangle_area(t)).sum()
    }

    /// `count` points uniform on the surface (triangles chosen by area), `[count, 3]`,
    /// the same for the same seed. `None` for a mesh without area.
    pub fn sample_surface(&self, count: usize, seed: u64) -> Option<Vec<f32>> {
        let mut cumulative = Vec::with_capacity(self.triangles.len());
        let mut total = 0.0f64;
        for t in &self.triangles {
            total += self.triangle_area(t) as f64;
            cumulative.push(total);
        }
        // Also refuses a NaN total.
        if total.partial_cmp(&0.0) != Some(std::cmp::Ordering::Greater) {
            return None;
        }
        let mut rng = SplitMix64::new(seed);
        let mut points = Vec::with_capacity(count * 3);
        for _ in 0..count {
            let pick = rng.uniform() as f64 * total;
            let t = &self.triangles[cumulative.partition_point(|&c| c < pick).min(self.triangles.len() - 1)];
            let [a, b, c] = t.map(|i| self.vertices[i as usize]);
            // Uniform in the triangle: sqrt-warped barycentric coordinates.
            let (r1, r2) = (rng.uniform().sqrt(), rng.uniform());
            let (wa, wb, wc) = (1.0 - r1, r1 * (1.0 - r2), r1 * r2);
            points.extend([0, 1, 2].map(|k| wa * a[k] + wb * b[k] + wc * c[k]));
        }
        Some(points)
    }
}

/// Centres `[n, 3]` points on their centroid and scales them into the unit sphere (the farthest
/// point at distance 1), in place.
pub fn normalize_to_unit_sphere(points: &mut [f32]) {
    let n = (points.len() / 3).max(1) as f32;
    let centroid = [0, 1, 2].map(|k| points.chunks_exact(3).map(|p| p[k]).sum::<f32>() / n);
    for p in points.chunks_exact_mut(3) {
        for k in 0..3 {
            p[k] -= centroid[k];
        }
    }
    let radius = points.chunks_exact(3).map(|p| (p[0] * p[0] + p[1] * p[1] + p[2] * p[2]).sqrt()).fold(0.0, f32::max);
    if radius > 0.0 {
        points.iter_mut().for_each(|v| *v /= radius);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn comments_polygons_and_the_glued_header() {
        let text = "OFF4 2 0\n# a comment\n\n0 0 0\n1 0 0\n1 1 0\n0 1 0  # trailing\n4 0 1 2 3 255 0 0\n3 0 1 2\n";
        let mesh = parse_off(text).unwrap();
        assert_eq!(mesh.vertices.len(), 4);
        assert_eq!(mesh.faces, 2);
        assert_eq!(mesh.triangles, vec![[0, 1, 2], [0, 2, 3], [0, 1, 2]]);
        assert!((mesh.area() - 1.5).abs() < 1e-6);
    }

    #[test]
    fn broken_files_name_the_line() {
        let truncated = "OFF\n3 1 0\n0 0 0\n1 0 0\n";
        assert!(parse_off(truncated).unwrap_err().1.contains("3 vertices but the file ends after 2"));
        let out_of_range = "OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 7\n";
        assert_eq!(parse_off(out_of_range).unwrap_err().0, Some(6));
        let bad_number = "OFF\n3 1 0\n0 0 0\n1 x 0\n0 1 0\n3 0 1 2\n";
        assert_eq!(parse_off(bad_number).unwrap_err(), (Some(4), "`x` is not a coordinate".to_string()));
        let missing_face = "OFF\n3 2 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n";
        assert!(parse_off(missing_face).unwrap_err().1.contains("2 faces but the file ends after 1"));
        // Counts no file of this size can hold are refused at the header, before any allocation.
        assert_eq!(
            parse_off("OFF 999999999999 1 0\n0 0 0\n").unwrap_err(),
            (Some(1), "the header promises 999999999999 vertices but the file ends after 1".to_string())
        );
        assert_eq!(parse_off("OFF\n0 18446744073709551615 0\n").unwrap_err().0, Some(2));
        assert_eq!(parse_off("PLY\n").unwrap_err().0, Some(1));
    }

    #[test]
    fn sampling_is_area_weighted_deterministic_and_normalised() {
        // Two separate triangles of area 0.5 (z = 0) and 1.5 (z = 10).
        let text = "OFF\n6 2 0\n0 0 0\n1 0 0\n0 1 0\n0 0 10\n3 0 10\n0 1 10\n3 0 1 2\n3 3 4 5\n";
        let mesh = parse_off(text).unwrap();
        let points = mesh.sample_surface(8000, 1).unwrap();
        assert_eq!(points, mesh.sample_surface(8000, 1).unwrap());
        let high = points.chunks_exact(3).filter(|p| p[2] > 5.0).count() as f32 / 8000.0;
        assert!((high - 0.75).abs() < 0.02, "{high}");
        let mut normalised = points.clone();
        normalize_to_unit_sphere(&mut normalised);
        let radius = normalised.chunks_exact(3).map(|p| (p[0] * p[0] + p[1] * p[1] + p[2] * p[2]).sqrt()).fold(0.0, f32::max);
        assert!((radius - 1.0).abs() < 1e-5);
    }
}
