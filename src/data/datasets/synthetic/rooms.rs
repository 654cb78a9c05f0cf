//! Procedurally generated indoor rooms in the S3DIS class set, made on the fly from a seed:
//! floor, ceiling, walls with doors, windows and boards cut into them, tables, chairs,
//! bookcases and clutter, each with its own colour, sampled area-weighted (the big planes at a
//! lower density) with scanner-like position noise and colour noise.
//!
//! Features per point: `x - cx, y - cy, z, r, g, b` (positions relative to the room's centre
//! on the floor, colour in [0, 1]).

use crate::data::datasets::s3dis::class_index;
use crate::data::segmentation_batch::SegmentationCloud;
use crate::rng::SplitMix64;

/// Features per generated point.
pub const ROOM_FEATURES: usize = 6;

/// Standard deviation of the position noise, metres.
const POSITION_NOISE: f32 = 0.005;
/// Standard deviation of the colour noise per channel.
const COLOUR_NOISE: f32 = 0.04;
/// Sampling density of the room's big planes (floor, ceiling, walls) relative to objects: a
/// scanner standing in the room sees nearby furniture at a higher density than far planes, and
/// the small classes get enough points to be learnt from a few thousand per room.
const PLANE_DENSITY: f32 = 0.4;

/// A planar rectangle `origin + a * u + b * v` (`a, b` in [0, 1]) with holes in (a, b).
#[derive(Clone, Debug)]
struct Patch {
    class: usize,
    origin: [f32; 3],
    u: [f32; 3],
    v: [f32; 3],
    colour: [f32; 3],
    /// Rectangles `[a0, a1, b0, b1]` not sampled (openings for doors, windows, boards).
    holes: Vec<[f32; 4]>,
}

impl Patch {
    fn area(&self) -> f32 {
        let (u, v) = (self.u, self.v);
        let cross = [u[1] * v[2] - u[2] * v[1], u[2] * v[0] - u[0] * v[2], u[0] * v[1] - u[1] * v[0]];
        let hole_fraction: f32 = self.holes.iter().map(|h| (h[1] - h[0]) * (h[3] - h[2])).sum();
        (cross[0] * cross[0] + cross[1] * cross[1] + cross[2] * cross[2]).sqrt() * (1.0 - hole_fraction).max(0.0)
    }

    fn sample(&self, rng: &mut SplitMix64) -> [f32; 3] {
        loop {
            let (a, b) = (rng.uniform(), rng.uniform());
            if self.holes.iter().any(|h| a >= h[0] && a <= h[1] && b >= h[2] && b <= h[3]) {
                continue;
            }
            return [0, 1, 2].map(|i| self.origin[i] + a * self.u[i] + b * self.v[i] + POSITION_NOISE * rng.normal());
        }
    }
}

/// The five visible faces of an axis-aligned box (no bottom), all of one class and colour.
fn box_faces(class: usize, min: [f32; 3], size: [f32; 3], colour: [f32; 3], out: &mut Vec<Patch>) {
    let [x, y, z] = min;
    let [sx, sy, sz] = size;
    let patch = |origin, u, v| Patch { class, origin, u, v, colour, holes: vec![] };
    out.push(patch([x, y, z + sz], [sx, 0.0, 0.0], [0.0, sy, 0.0]));
    out.push(patch([x, y, z], [sx, 0.0, 0.0], [0.0, 0.0, sz]));
    out.push(patch([x, y + sy, z], [sx, 0.0, 0.0], [0.0, 0.0, sz]));
    out.push(patch([x, y, z], [0.0, sy, 0.0], [0.0, 0.0, sz]));
    out.push(patch([x + sx, y, z], [0.0, sy, 0.0], [0.0, 0.0, sz]));
}

fn jitter_colour(rng: &mut SplitMix64, base: [f32; 3], spread: f32) -> [f32; 3] {
    base.map(|c| (c + spread * (rng.uniform() - 0.5)).clamp(0.0, 1.0))
}

/// Generates rooms from a seed.
#[derive(Clone, Debug)]
pub struct RoomGenerator {
    /// Points sampled per room.
    pub points_per_room: usize,
}

impl RoomGenerator {
    /// Room number `index` of the stream seeded by `seed` (the same pair always gives the same room).
    pub fn room(&self, seed: u64, index: u64) -> SegmentationCloud {
        let mut rng = SplitMix64::new(seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) ^ index.wrapping_add(1).wrapping_mul(0xD1B5_4A32_D192_ED03));
        let patches = layout(&mut rng);
        let planes = [class_index("floor"), class_index("ceiling"), class_index("wall")];
        let areas: Vec<f32> = patches.iter().map(|p| p.area() * if planes.contains(&p.class) { PLANE_DENSITY } else { 1.0 }).collect();
        let total: f32 = areas.iter().sum();
        let mut cumulative = Vec::with_capacity(areas.len());
        let mut acc = 0.0;
        for a in &areas {
            acc += a / total;
            cumulative.push(acc);
        }
        let n = self.points_per_room;
        let (mut positions, mut features, mut labels) =
            (Vec::with_capacity(n * 3), Vec::with_capacity(n * ROOM_FEATURES), Vec::with_capacity(n));
        let (cx, cy) = room_centre(&patches);
        for _ in 0..n {
            let u = rng.uniform();
            let p = &patches[cumulative.partition_point(|&c| c < u).min(patches.len() - 1)];
            let xyz = p.sample(&mut rng);
            let rgb = p.colour.map(|c| (c + COLOUR_NOISE * rng.normal()).clamp(0.0, 1.0));
            positions.extend(xyz);
            features.extend([xyz[0] - cx, xyz[1] - cy, xyz[2], rgb[0], rgb[1], rgb[2]]);
            labels.push(p.class as u32);
        }
        SegmentationCloud {
            name: format!("room_s{seed}_{index:04}"),
            positions,
            features,
            feature_dim: ROOM_FEATURES,
            xyz_feature_origin: Some([cx, cy, 0.0]),
            labels,
        }
    }
}

/// `count` rooms of the stream `seed`.
pub fn generate_rooms(points_per_room: usize, seed: u64, count: usize) -> Vec<SegmentationCloud> {
    let generator = RoomGenerator { points_per_room };
    (0..count as u64).map(|i| generator.room(seed, i)).collect()
}

/// The floor patch is always first: its centre is the room's.
fn room_centre(patches: &[Patch]) -> (f32, f32) {
    let floor = &patches[0];
    (floor.origin[0] + 0.5 * floor.u[0], floor.origin[1] + 0.5 * floor.v[1])
}

/// Every surface of one random room: the floor first (its centre is the room's), then the
/// ceiling, the walls with their doors, windows and boards, bookcases, tables with chairs and
/// clutter, and clutter on the floor. The random draws come in that order.
fn layout(rng: &mut SplitMix64) -> Vec<Patch> {
    let (w, d, h) = (rng.uniform_in(4.0, 8.0), rng.uniform_in(4.0, 8.0), rng.uniform_in(2.7, 3.3));
    let mut patches = floor_and_ceiling(rng, w, d, h);
    walls(rng, w, d, h, &mut patches);
    bookcases(rng, w, d, &mut patches);
    tables_with_chairs(rng, w, d, &mut patches);
    floor_clutter(rng, w, d, &mut patches);
    patches
}

/// The floor and the ceiling of a `w x d x h` room.
fn floor_and_ceiling(rng: &mut SplitMix64, w: f32, d: f32, h: f32) -> Vec<Patch> {
    let mut patches = Vec::new();
    let floor_colour = jitter_colour(rng, [0.45, 0.4, 0.35], 0.2);
    patches.push(Patch {
        class: class_index("floor"),
        origin: [0.0, 0.0, 0.0],
        u: [w, 0.0, 0.0],
        v: [0.0, d, 0.0],
        colour: floor_colour,
        holes: vec![],
    });
    patches.push(Patch {
        class: class_index("ceiling"),
        origin: [0.0, 0.0, h],
        u: [w, 0.0, 0.0],
        v: [0.0, d, 0.0],
        colour: jitter_colour(rng, [0.9, 0.9, 0.88], 0.08),
        holes: vec![],
    });
    patches
}

/// The four walls, each with the doors, windows and boards placed on it (at most 20 tries
/// each to find a free span).
fn walls(rng: &mut SplitMix64, w: f32, d: f32, h: f32, patches: &mut Vec<Patch>) {
    // Walls: (origin, along, length); inward normal is to the left of `along` in the xy plane.
    type Wall = ([f32; 3], [f32; 3], f32, [f32; 3]);
    let walls: [Wall; 4] = [
        ([0.0, 0.0, 0.0], [1.0, 0.0, 0.0], w, [0.0, 1.0, 0.0]),
        ([w, d, 0.0], [-1.0, 0.0, 0.0], w, [0.0, -1.0, 0.0]),
        ([0.0, d, 0.0], [0.0, -1.0, 0.0], d, [1.0, 0.0, 0.0]),
        ([w, 0.0, 0.0], [0.0, 1.0, 0.0], d, [-1.0, 0.0, 0.0]),
    ];
    let wall_colour = jitter_colour(rng, [0.8, 0.76, 0.68], 0.15);
    let mut wall_patches: Vec<Patch> = walls
        .iter()
        .map(|(origin, along, length, _)| Patch {
            class: class_index("wall"),
            origin: *origin,
            u: along.map(|a| a * length),
            v: [0.0, 0.0, h],
            colour: wall_colour,
            holes: vec![],
        })
        .collect();
    // Openings on the walls: spans [start, end] in metres along each wall already taken.
    let mut taken: Vec<Vec<(f32, f32)>> = vec![vec![]; 4];
    let mut wall_items = Vec::new();
    let doors = 1 + rng.below(2);
    let windows = rng.below(3);
    let boards = rng.below(2);
    let items =
        std::iter::repeat_n("door", doors).chain(std::iter::repeat_n("window", windows)).chain(std::iter::repeat_n("board", boards));
    for item in items {
        let (width, bottom, height, base, offset) = match item {
            // Offsets along the inward normal: doors and windows sit recessed in the wall's
            // thickness, boards hang in front of it.
            "door" => (rng.uniform_in(0.8, 1.0), 0.0, rng.uniform_in(2.0, 2.2), [0.5, 0.33, 0.2], -0.08),
            "window" => (rng.uniform_in(1.0, 2.0), rng.uniform_in(0.8, 1.0), rng.uniform_in(1.0, 1.4), [0.55, 0.7, 0.85], -0.15),
            _ => (rng.uniform_in(1.5, 3.0), rng.uniform_in(0.8, 1.0), rng.uniform_in(0.9, 1.2), [0.97, 0.97, 0.97], 0.03),
        };
        for _attempt in 0..20 {
            let wall = rng.below(4);
            let length = walls[wall].2;
            if width + 0.4 > length {
                continue;
            }
            let start = rng.uniform_in(0.2, length - width - 0.2);
            if taken[wall].iter().any(|&(s, e)| start < e + 0.1 && start + width > s - 0.1) {
                continue;
            }
            taken[wall].push((start, start + width));
            let (origin, along, _, normal) = walls[wall];
            wall_patches[wall].holes.push([start / length, (start + width) / length, bottom / h, (bottom + height) / h]);
            let corner = [0, 1, 2].map(|i| origin[i] + along[i] * start + normal[i] * offset + if i == 2 { bottom } else { 0.0 });
            wall_items.push(Patch {
                class: class_index(item),
                origin: corner,
                u: along.map(|a| a * width),
                v: [0.0, 0.0, height],
                colour: jitter_colour(rng, base, 0.12),
                holes: vec![],
            });
            break;
        }
    }
    patches.extend(wall_patches);
    patches.extend(wall_items);
}

/// Bookcases against the walls.
fn bookcases(rng: &mut SplitMix64, w: f32, d: f32, patches: &mut Vec<Patch>) {
    // Bookcases against the walls (x = 0 side or y = 0 side), tall and dark.
    for _ in 0..1 + rng.below(2) {
        let (bw, bd, bh) = (rng.uniform_in(0.8, 1.6), 0.35, rng.uniform_in(1.8, 2.2));
        let colour = jitter_colour(rng, [0.35, 0.22, 0.12], 0.1);
        let min = if rng.below(2) == 0 {
            [0.03, rng.uniform_in(0.3, (d - bw - 0.3).max(0.31)), 0.0]
        } else {
            [rng.uniform_in(0.3, (w - bw - 0.3).max(0.31)), 0.03, 0.0]
        };
        let size = if min[0] < 0.1 { [bd, bw, bh] } else { [bw, bd, bh] };
        box_faces(class_index("bookcase"), min, size, colour, patches);
    }
}

/// Tables away from the walls, with clutter on them and chairs along their long sides.
fn tables_with_chairs(rng: &mut SplitMix64, w: f32, d: f32, patches: &mut Vec<Patch>) {
    // Tables with chairs around them, away from the walls.
    let table_count = 1 + rng.below(2);
    for _ in 0..table_count {
        let (tw, td, th) = (rng.uniform_in(1.2, 2.0), rng.uniform_in(0.7, 1.0), rng.uniform_in(0.72, 0.78));
        let x = rng.uniform_in(1.0, (w - tw - 1.0).max(1.01));
        let y = rng.uniform_in(1.0, (d - td - 1.0).max(1.01));
        let base = if rng.below(2) == 0 { [0.6, 0.45, 0.3] } else { [0.85, 0.85, 0.82] };
        let colour = jitter_colour(rng, base, 0.1);
        let table = class_index("table");
        box_faces(table, [x, y, th - 0.04], [tw, td, 0.04], colour, patches);
        for (lx, ly) in [(x, y), (x + tw - 0.05, y), (x, y + td - 0.05), (x + tw - 0.05, y + td - 0.05)] {
            box_faces(table, [lx, ly, 0.0], [0.05, 0.05, th - 0.04], colour, patches);
        }
        // Clutter on the table.
        for _ in 0..rng.below(4) {
            let size = [rng.uniform_in(0.1, 0.35), rng.uniform_in(0.1, 0.35), rng.uniform_in(0.05, 0.3)];
            let at = [x + rng.uniform_in(0.0, tw - size[0]), y + rng.uniform_in(0.0, td - size[1]), th];
            let colour = [rng.uniform(), rng.uniform(), rng.uniform()];
            box_faces(class_index("clutter"), at, size, colour, patches);
        }
        // Chairs along the long sides.
        let chair_base = [[0.1, 0.1, 0.12], [0.15, 0.25, 0.6], [0.6, 0.15, 0.12]][rng.below(3)];
        let chair_colour = jitter_colour(rng, chair_base, 0.1);
        for side in 0..2 {
            for _ in 0..1 + rng.below(3) {
                let cx = x + rng.uniform_in(0.0, tw - 0.45);
                let (cy, back_y) = if side == 0 { (y - 0.55, y - 0.55) } else { (y + td + 0.1, y + td + 0.5) };
                chair(cx, cy, back_y, chair_colour, patches);
            }
        }
    }
}

/// Clutter on the floor along two walls.
fn floor_clutter(rng: &mut SplitMix64, w: f32, d: f32, patches: &mut Vec<Patch>) {
    // Clutter on the floor along the walls.
    for _ in 0..2 + rng.below(5) {
        let size = [rng.uniform_in(0.2, 0.6), rng.uniform_in(0.2, 0.6), rng.uniform_in(0.1, 0.8)];
        let along_x = rng.below(2) == 0;
        let at = if along_x {
            [rng.uniform_in(0.3, w - 0.9), d - size[1] - 0.05, 0.0]
        } else {
            [w - size[0] - 0.05, rng.uniform_in(0.3, d - 0.9), 0.0]
        };
        let colour = [rng.uniform(), rng.uniform(), rng.uniform()];
        box_faces(class_index("clutter"), at, size, colour, patches);
    }
}

/// A chair: seat at 0.45 m, four legs, a backrest on the far side (`back_y`).
fn chair(x: f32, y: f32, back_y: f32, colour: [f32; 3], out: &mut Vec<Patch>) {
    let class = class_index("chair");
    box_faces(class, [x, y, 0.42], [0.45, 0.45, 0.04], colour, out);
    for (lx, ly) in [(x, y), (x + 0.41, y), (x, y + 0.41), (x + 0.41, y + 0.41)] {
        box_faces(class, [lx, ly, 0.0], [0.04, 0.04, 0.42], colour, out);
    }
    box_faces(class, [x, back_y, 0.46], [0.45, 0.04, 0.45], colour, out);
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rooms_are_reproducible_and_hold_the_indoor_classes() {
        let a = generate_rooms(4000, 7, 3);
        let b = generate_rooms(4000, 7, 3);
        assert_eq!(a, b, "same seed, same rooms");
        assert_ne!(a[0].positions, a[1].positions);
        let mut seen = [0usize; 13];
        for room in &a {
            assert_eq!(room.len(), 4000);
            assert_eq!(room.features.len(), 4000 * ROOM_FEATURES);
            assert!(room.positions.iter().all(|v| v.is_finite()));
            for &l in &room.labels {
                seen[l as usize] += 1;
            }
        }
        for name in ["ceiling", "floor", "wall", "door", "chair", "table", "bookcase", "clutter"] {
            assert!(seen[class_index(name)] > 0, "no {name} points");
        }
        for name in ["beam", "column", "sofa"] {
            assert_eq!(seen[class_index(name)], 0, "{name} is not generated");
        }
    }
}
