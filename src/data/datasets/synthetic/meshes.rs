//! Polygon meshes for the 40 ModelNet40 classes, about as large as the real CAD files (a few
//! hundred to ten thousand vertices), for writing a synthetic ModelNet40.
//!
//! Each class is a fixed arrangement of 2-6 parts (boxes, cylinders, frustums, spheres) drawn
//! from the class's index: its meshes share that arrangement and differ in the parts'
//! proportions, the size, and how finely the parts are tessellated. The shapes are not what the
//! names say (a `chair` is not a chair), but a classifier can tell the classes apart. Parts are
//! written as the CAD exports in ModelNet are: separate, unwelded surfaces, in the file's own
//! units (not normalised), quadrilaterals in some meshes and triangles in others.

use crate::rng::SplitMix64;

/// ModelNet40's classes, as its folders name them (alphabetical).
pub const MODELNET40_CLASSES: [&str; 40] = [
    "airplane",
    "bathtub",
    "bed",
    "bench",
    "bookshelf",
    "bottle",
    "bowl",
    "car",
    "chair",
    "cone",
    "cup",
    "curtain",
    "desk",
    "door",
    "dresser",
    "flower_pot",
    "glass_box",
    "guitar",
    "keyboard",
    "lamp",
    "laptop",
    "mantel",
    "monitor",
    "night_stand",
    "person",
    "piano",
    "plant",
    "radio",
    "range_hood",
    "sink",
    "sofa",
    "stairs",
    "stool",
    "table",
    "tent",
    "toilet",
    "tv_stand",
    "vase",
    "wardrobe",
    "xbox",
];
/// Vertices per mesh when not given: drawn log-uniformly in this range.
pub const DEFAULT_MESH_VERTICES: (usize, usize) = (300, 10_000);

/// A mesh as an `.off` file holds it: vertices and polygons (3 or 4 vertex indices each).
#[derive(Clone, Debug, PartialEq)]
pub struct PolygonMesh {
    /// Vertex positions in the file's units.
    pub vertices: Vec<[f32; 3]>,
    /// Vertex indices of each face, counter-clockwise seen from outside.
    pub faces: Vec<Vec<u32>>,
}

impl PolygonMesh {
    /// The `.off` text: `OFF`, the counts, one vertex per line (six decimals, as ModelNet's
    /// files), one face per line. `glued` writes the counts on the header line (`OFF490 518 0`),
    /// as part of ModelNet's files do.
    pub fn to_off(&self, glued: bool) -> String {
        let mut text = String::with_capacity(self.vertices.len() * 30 + self.faces.len() * 20 + 32);
        let counts = format!("{} {} 0\n", self.vertices.len(), self.faces.len());
        text += if glued { "OFF" } else { "OFF\n" };
        text += &counts;
        for v in &self.vertices {
            text += &format!("{:.6} {:.6} {:.6}\n", v[0], v[1], v[2]);
        }
        for face in &self.faces {
            text += &face.len().to_string();
            for i in face {
                text += &format!(" {i}");
            }
            text.push('\n');
        }
        text
    }

    fn push_face(&mut self, face: [u32; 4], triangles: bool) {
        if triangles {
            self.faces.push(vec![face[0], face[1], face[2]]);
            self.faces.push(vec![face[0], face[2], face[3]]);
        } else {
            self.faces.push(face.to_vec());
        }
    }
}

#[derive(Clone, Copy, Debug, PartialEq)]
enum PartKind {
    Box,
    /// A cylinder or cone cut short: the far end's radius is `top` times the near one's.
    Frustum {
        top: f32,
    },
    Sphere,
}

/// One part of a class's arrangement, in units of the object's size.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Part {
    kind: PartKind,
    centre: [f32; 3],
    /// Half extents along x, y, z.
    half: [f32; 3],
    /// The axis a frustum runs along.
    axis: usize,
}

/// Meshes of the 40 classes.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct MeshGenerator {
    /// Seed of every mesh (the classes' arrangements do not depend on it).
    pub seed: u64,
    /// Target vertices per mesh; `None` draws each in [`DEFAULT_MESH_VERTICES`].
    pub vertices: Option<usize>,
}

impl MeshGenerator {
    /// Mesh `index` of class `class` (an index into [`MODELNET40_CLASSES`]), and whether its
    /// file glues the counts to the header: the same arguments always give the same mesh.
    pub fn mesh(&self, class: usize, index: u64) -> (PolygonMesh, bool) {
        let (parts, unit) = arrangement(class);
        let mut rng = SplitMix64::new(self.seed ^ mix(class as u64 + 1, index + 1));
        let target = self.vertices.unwrap_or_else(|| {
            let (low, high) = DEFAULT_MESH_VERTICES;
            ((low as f32).ln() + rng.uniform() * ((high as f32).ln() - (low as f32).ln())).exp() as usize
        });
        let scale = unit * rng.uniform_in(0.75, 1.3);
        let triangles = rng.uniform() < 0.7;
        let glued = rng.uniform() < 0.1;
        let budget = (target / parts.len()).max(8);
        let mut mesh = PolygonMesh { vertices: Vec::with_capacity(target + 64), faces: Vec::new() };
        for part in &parts {
            let jitter = |rng: &mut SplitMix64, v: f32, by: f32| v * rng.uniform_in(1.0 - by, 1.0 + by);
            let half = part.half.map(|h| scale * jitter(&mut rng, h, 0.15));
            let centre = part.centre.map(|c| scale * (c + rng.uniform_in(-0.05, 0.05)));
            match part.kind {
                PartKind::Box => add_box(&mut mesh, centre, half, budget, triangles),
                PartKind::Frustum { top } => add_frustum(&mut mesh, centre, half, part.axis, top, budget, triangles),
                PartKind::Sphere => add_sphere(&mut mesh, centre, half, budget, triangles),
            }
        }
        (mesh, glued)
    }
}

fn mix(a: u64, b: u64) -> u64 {
    SplitMix64::new(a.wrapping_mul(0x9E37_79B9_7F4A_7C15) ^ b.wrapping_mul(0xC2B2_AE3D_27D4_EB4F)).next_u64()
}

/// The parts of class `class` and its size in file units.
fn arrangement(class: usize) -> (Vec<Part>, f32) {
    let mut rng = SplitMix64::new(mix(0x0C1A_55E5, class as u64));
    let unit = rng.uniform_in(5.0, 60.0);
    let count = 2 + rng.below(5);
    let parts = (0..count)
        .map(|i| {
            let kind = match rng.below(4) {
                0 | 1 => PartKind::Box,
                2 => PartKind::Frustum { top: if rng.uniform() < 0.5 { 1.0 } else { rng.uniform_in(0.05, 0.7) } },
                _ => PartKind::Sphere,
            };
            // The first part is the body; the others sit around it, smaller.
            let size = if i == 0 { (0.4, 1.0) } else { (0.05, 0.6) };
            let half = [0; 3].map(|_| rng.uniform_in(size.0, size.1));
            let centre =
                if i == 0 { [0.0, 0.0, half[2]] } else { [rng.uniform_in(-1.0, 1.0), rng.uniform_in(-1.0, 1.0), rng.uniform_in(0.0, 2.0)] };
            Part { kind, centre, half, axis: rng.below(3) }
        })
        .collect();
    (parts, unit)
}

/// A box of `6 (n + 1)^2` vertices, about `budget`: each side an `n x n` grid of its own.
fn add_box(mesh: &mut PolygonMesh, centre: [f32; 3], half: [f32; 3], budget: usize, triangles: bool) {
    let n = (((budget as f32 / 6.0).sqrt() - 1.0).round() as usize).max(1);
    for axis in 0..3 {
        for sign in [-1.0f32, 1.0] {
            let (u, v) = if sign > 0.0 { ((axis + 1) % 3, (axis + 2) % 3) } else { ((axis + 2) % 3, (axis + 1) % 3) };
            let first = mesh.vertices.len() as u32;
            for i in 0..=n {
                for j in 0..=n {
                    let mut p = centre;
                    p[axis] += sign * half[axis];
                    p[u] += half[u] * (2.0 * i as f32 / n as f32 - 1.0);
                    p[v] += half[v] * (2.0 * j as f32 / n as f32 - 1.0);
                    mesh.vertices.push(p);
                }
            }
            let at = |i: usize, j: usize| first + (i * (n + 1) + j) as u32;
            for i in 0..n {
                for j in 0..n {
                    mesh.push_face([at(i, j), at(i + 1, j), at(i + 1, j + 1), at(i, j + 1)], triangles);
                }
            }
        }
    }
}

/// Segments around and rings along a round part of about `budget` vertices.
fn rounds(budget: usize) -> (usize, usize) {
    let segments = ((2.0 * budget as f32).sqrt().round() as usize).clamp(8, 512);
    (segments, (budget / segments).max(2))
}

/// A frustum along `axis` with closed ends (a fan of triangles each).
fn add_frustum(mesh: &mut PolygonMesh, centre: [f32; 3], half: [f32; 3], axis: usize, top: f32, budget: usize, triangles: bool) {
    let (segments, rings) = rounds(budget);
    let (u, v) = ((axis + 1) % 3, (axis + 2) % 3);
    let first = mesh.vertices.len() as u32;
    for ring in 0..rings {
        let t = ring as f32 / (rings - 1) as f32;
        let radius = 1.0 + (top - 1.0) * t;
        for s in 0..segments {
            let angle = std::f32::consts::TAU * s as f32 / segments as f32;
            let mut p = centre;
            p[axis] += half[axis] * (2.0 * t - 1.0);
            p[u] += half[u] * radius * angle.cos();
            p[v] += half[v] * radius * angle.sin();
            mesh.vertices.push(p);
        }
    }
    let at = |ring: usize, s: usize| first + (ring * segments + s % segments) as u32;
    for ring in 0..rings - 1 {
        for s in 0..segments {
            mesh.push_face([at(ring, s), at(ring, s + 1), at(ring + 1, s + 1), at(ring + 1, s)], triangles);
        }
    }
    for (ring, end) in [(0, -1.0f32), (rings - 1, 1.0)] {
        let mut p = centre;
        p[axis] += end * half[axis];
        let hub = mesh.vertices.len() as u32;
        mesh.vertices.push(p);
        for s in 0..segments {
            let (a, b) = if end > 0.0 { (at(ring, s), at(ring, s + 1)) } else { (at(ring, s + 1), at(ring, s)) };
            mesh.faces.push(vec![hub, a, b]);
        }
    }
}

/// An ellipsoid of latitude rings, its poles closed by fans of triangles.
fn add_sphere(mesh: &mut PolygonMesh, centre: [f32; 3], half: [f32; 3], budget: usize, triangles: bool) {
    let (segments, rings) = rounds(budget);
    let rings = rings.max(3);
    let first = mesh.vertices.len() as u32;
    for ring in 1..rings {
        let polar = std::f32::consts::PI * ring as f32 / rings as f32;
        for s in 0..segments {
            let angle = std::f32::consts::TAU * s as f32 / segments as f32;
            let d = [polar.sin() * angle.cos(), polar.sin() * angle.sin(), polar.cos()];
            mesh.vertices.push([0, 1, 2].map(|k| centre[k] + half[k] * d[k]));
        }
    }
    let at = |ring: usize, s: usize| first + ((ring - 1) * segments + s % segments) as u32;
    for ring in 1..rings - 1 {
        for s in 0..segments {
            mesh.push_face([at(ring, s), at(ring + 1, s), at(ring + 1, s + 1), at(ring, s + 1)], triangles);
        }
    }
    for (ring, z) in [(1, 1.0f32), (rings - 1, -1.0)] {
        let hub = mesh.vertices.len() as u32;
        mesh.vertices.push([centre[0], centre[1], centre[2] + z * half[2]]);
        for s in 0..segments {
            let (a, b) = if z > 0.0 { (at(ring, s), at(ring, s + 1)) } else { (at(ring, s + 1), at(ring, s)) };
            mesh.faces.push(vec![hub, a, b]);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::io::TriangleMesh;

    #[test]
    fn class_names_are_modelnet40s_in_folder_order() {
        let mut sorted = MODELNET40_CLASSES.to_vec();
        sorted.sort();
        sorted.dedup();
        assert_eq!(sorted, MODELNET40_CLASSES.to_vec());
    }

    #[test]
    fn meshes_parse_back_with_their_sizes_and_differ() {
        let dir = std::env::temp_dir().join(format!("pccn-synthetic-mesh-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let generator = MeshGenerator { seed: 4, vertices: None };
        let mut sizes = Vec::new();
        for class in [0, 17, 39] {
            for index in 1..=4 {
                let (mesh, glued) = generator.mesh(class, index);
                assert_eq!(generator.mesh(class, index).0, mesh, "the same arguments, the same mesh");
                let file = dir.join(format!("{class}_{index}.off"));
                std::fs::write(&file, mesh.to_off(glued)).unwrap();
                let parsed: TriangleMesh = crate::io::read_off(&file).unwrap();
                assert_eq!((parsed.vertices.len(), parsed.faces), (mesh.vertices.len(), mesh.faces.len()));
                assert!(parsed.area() > 0.0 && parsed.sample_surface(64, 1).is_some());
                sizes.push(mesh.vertices.len());
            }
        }
        assert!(sizes.iter().all(|&n| (150..=20_000).contains(&n)), "{sizes:?}");
        assert!(sizes.iter().any(|&n| n != sizes[0]), "{sizes:?}");
        let fixed = MeshGenerator { seed: 4, vertices: Some(2_000) }.mesh(5, 1).0.vertices.len();
        assert!((1_000..4_000).contains(&fixed), "{fixed} vertices for a target of 2,000");
        assert_ne!(generator.mesh(3, 1).0, generator.mesh(4, 1).0);
        std::fs::remove_dir_all(&dir).ok();
    }
}
