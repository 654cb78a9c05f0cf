//! Lidar-like scans of generated streets, the way a Velodyne HDL-64E on a car roof sees them
//! (the SemanticKITTI sensor): 64 beams from +2° to -24.8° in two blocks, about 2,000 azimuth
//! steps per revolution, the sensor 1.73 m above the road, returns up to 80 m, points in ring
//! order (top beam first, azimuth counter-clockwise from straight ahead) like the real files.
//!
//! Every ray is cast against a street drawn from a seed: road with lane markings, parking
//! lanes, curbs, sidewalks and terrain; buildings with gaps, fences and hedges; parked and
//! moving cars, standing and walking people, cyclists, parked bicycles, poles with signs and
//! trees. A point is labelled with the raw SemanticKITTI id of what it hit (lower 16 bits) and,
//! for things, an instance id unique in its sequence (upper 16 bits).
//!
//! A scan is a pure function of `(seed, sequence, frame)`: the street is drawn per sequence in
//! 25 m tiles along x (each from its own seed, so any stretch is drawn alone), the sensor
//! drives along x by about 1 m per frame, moving things keep their own speeds, and the range
//! noise, dropouts and azimuth phase are drawn per frame.

use rayon::prelude::*;

use crate::rng::SplitMix64;

/// Height of the sensor above the road, metres (KITTI's).
pub const SENSOR_HEIGHT: f32 = 1.73;
/// The farthest return, metres.
pub const MAX_RANGE: f32 = 80.0;
/// Seconds between frames (the HDL-64E spins at 10 Hz).
pub const FRAME_SECONDS: f32 = 0.1;

/// Raw SemanticKITTI semantic ids the generator labels points with.
pub const SCAN_SEMANTIC_IDS: [u16; 18] = [
    CAR,
    BICYCLE,
    PERSON,
    BICYCLIST,
    ROAD,
    PARKING,
    SIDEWALK,
    BUILDING,
    FENCE,
    LANE_MARKING,
    VEGETATION,
    TRUNK,
    TERRAIN,
    POLE,
    TRAFFIC_SIGN,
    MOVING_CAR,
    MOVING_BICYCLIST,
    MOVING_PERSON,
];
/// The ids of [`SCAN_SEMANTIC_IDS`] that are things: their points carry an instance id.
pub const SCAN_THING_IDS: [u16; 7] = [CAR, BICYCLE, PERSON, BICYCLIST, MOVING_CAR, MOVING_BICYCLIST, MOVING_PERSON];

const CAR: u16 = 10;
const BICYCLE: u16 = 11;
const PERSON: u16 = 30;
const BICYCLIST: u16 = 31;
const ROAD: u16 = 40;
const PARKING: u16 = 44;
const SIDEWALK: u16 = 48;
const BUILDING: u16 = 50;
const FENCE: u16 = 51;
const LANE_MARKING: u16 = 60;
const VEGETATION: u16 = 70;
const TRUNK: u16 = 71;
const TERRAIN: u16 = 72;
const POLE: u16 = 80;
const TRAFFIC_SIGN: u16 = 81;
const MOVING_CAR: u16 = 252;
const MOVING_BICYCLIST: u16 = 253;
const MOVING_PERSON: u16 = 254;

/// Standard deviation of the range noise, metres.
const RANGE_NOISE: f32 = 0.02;
/// Standard deviation of the intensity noise.
const INTENSITY_NOISE: f32 = 0.05;
/// Fraction of rays that return nothing (cars lose more: glass).
const DROPOUT: f32 = 0.005;
const CAR_DROPOUT: f32 = 0.04;
/// Rays that return a point in a typical generated street (measured over many scans): sets the
/// azimuth steps of a target point count.
const HIT_FRACTION: f32 = 0.965;
/// Length of a street tile along x, metres.
const TILE: f32 = 25.0;
/// Height of sidewalks and terrain above the road.
const CURB: f32 = 0.12;
const PARKING_WIDTH: f32 = 2.2;
/// Moving things are kept within this distance ahead or behind the sensor (they wrap around).
const MOVER_WINDOW: f32 = 90.0;
/// Azimuth bins of the candidate lists.
const BINS: usize = 720;
/// Instance ids of moving things start above those of the tiles' things.
const MOVER_INSTANCES: u32 = 60_001;
const TILE_INSTANCES: u32 = 20;

/// Beams and azimuth steps of one revolution.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct ScanPattern {
    /// Laser beams (rows of the range image), the top one first.
    pub beams: usize,
    /// Azimuth steps per revolution (columns).
    pub steps: usize,
}

impl ScanPattern {
    /// The HDL-64E as KITTI recorded it: 64 beams, 2,000 steps (about 122,000 points).
    pub const HDL64: ScanPattern = ScanPattern { beams: 64, steps: 2000 };

    /// The pattern whose scans hold about `points` points: 64 beams and as many steps as that
    /// takes, or, below 64 x 512 rays, fewer beams too (at least 4 x 8).
    pub fn for_points(points: usize) -> Self {
        let rays = points as f32 / HIT_FRACTION;
        if rays >= 64.0 * 512.0 {
            return ScanPattern { beams: 64, steps: (rays / 64.0).round() as usize };
        }
        let beams = ((rays / 8.0).sqrt().round() as usize).clamp(4, 64);
        ScanPattern { beams, steps: ((rays / beams as f32).round() as usize).max(8) }
    }

    /// Elevation of `beam` in radians: the upper half of the beams spans +2° to -8.33°, the
    /// lower half -8.83° to -24.8°, each evenly (the HDL-64E's two laser blocks).
    pub fn elevation(&self, beam: usize) -> f32 {
        let upper = self.beams / 2;
        let along = |i: usize, n: usize| if n > 1 { i as f32 / (n - 1) as f32 } else { 0.0 };
        let degrees = if beam < upper {
            2.0 + along(beam, upper) * (-8.33 - 2.0)
        } else {
            -8.83 + along(beam - upper, self.beams - upper) * (-24.8 + 8.83)
        };
        degrees.to_radians()
    }
}

/// One scan in the sensor frame.
#[derive(Clone, Debug, PartialEq)]
pub struct SyntheticScan {
    /// Row-major `[n, 4]`: x forward, y left, z up (metres, sensor at the origin), intensity in [0, 1].
    pub points: Vec<f32>,
    /// `[n]` labels: raw semantic id in the lower 16 bits, instance id in the upper 16.
    pub labels: Vec<u32>,
}

impl SyntheticScan {
    /// Number of points.
    pub fn len(&self) -> usize {
        self.labels.len()
    }

    /// True when no ray returned.
    pub fn is_empty(&self) -> bool {
        self.labels.is_empty()
    }
}

/// Scans of generated streets.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct ScanGenerator {
    /// Beams and steps of every scan.
    pub pattern: ScanPattern,
    /// Seed of every street.
    pub seed: u64,
}

impl ScanGenerator {
    /// Scans of about `points` points each.
    pub fn new(seed: u64, points: usize) -> Self {
        ScanGenerator { pattern: ScanPattern::for_points(points), seed }
    }

    /// Frame `frame` of sequence `sequence`: the same triple always gives the same scan.
    pub fn scan(&self, sequence: u32, frame: u32) -> SyntheticScan {
        let street = Street::new(self.seed, sequence);
        let sensor = street.sensor(frame);
        let primitives: Vec<Primitive> = street.primitives(frame).into_iter().filter(|p| p.shape.distance() < MAX_RANGE).collect();
        let bins = azimuth_bins(&primitives);
        let frame_seed = mix(street.seed, 0xF4A3_0000 + frame as u64);
        let phase = SplitMix64::new(frame_seed).uniform();
        let ScanPattern { beams, steps } = self.pattern;
        let elevations: Vec<(f32, f32)> = (0..beams).map(|b| self.pattern.elevation(b).sin_cos()).collect();

        // Column-major hits, cast in parallel; each column draws from its own seed.
        let mut hits: Vec<Option<([f32; 4], u32)>> = vec![None; beams * steps];
        hits.par_chunks_mut(beams).enumerate().with_min_len(16).for_each(|(column, out)| {
            let mut rng = SplitMix64::new(mix(frame_seed, column as u64));
            let azimuth = std::f32::consts::TAU * (column as f32 + phase) / steps as f32;
            let (sin_az, cos_az) = azimuth.sin_cos();
            let candidates = &bins[((azimuth / std::f32::consts::TAU * BINS as f32) as usize) % BINS];
            for (slot, &(sin_el, cos_el)) in out.iter_mut().zip(&elevations) {
                let d = [cos_el * cos_az, cos_el * sin_az, sin_el];
                *slot = street.cast(sensor, d, candidates, &primitives, &mut rng);
            }
        });

        // Ring order: the top beam's whole revolution first.
        let mut scan = SyntheticScan { points: Vec::with_capacity(beams * steps * 4), labels: Vec::with_capacity(beams * steps) };
        for beam in 0..beams {
            for column in 0..steps {
                if let Some((point, label)) = hits[column * beams + beam] {
                    scan.points.extend_from_slice(&point);
                    scan.labels.push(label);
                }
            }
        }
        scan
    }

    /// The things (objects whose points carry an instance id) of frame `frame` of `sequence`
    /// whose box comes within `range` metres of the sensor, in the sensor frame, in the order
    /// the street draws them: the parked things tile by tile, then the moving ones.
    ///
    /// Each is the box around its parts, so every point [`ScanGenerator::scan`] labels with its
    /// instance lies in it (up to the range noise), and between frames a thing's points move as
    /// its box does.
    pub fn things(&self, sequence: u32, frame: u32, range: f32) -> Vec<SceneThing> {
        let street = Street::new(self.seed, sequence);
        let mut things: Vec<SceneThing> = Vec::new();
        for p in street.primitives(frame) {
            let instance = p.label >> 16;
            if instance == 0 {
                continue;
            }
            let (min, max) = p.shape.bounds();
            let semantic = (p.label & 0xFFFF) as u16;
            // Parts of one thing come one after the other and touch; two things never share
            // an id and touch.
            match things.last_mut() {
                Some(last) if last.instance == instance && last.touches(min, max) => last.add(semantic, min, max),
                _ => {
                    let heading = match instance.checked_sub(MOVER_INSTANCES).and_then(|i| street.movers.get(i as usize)) {
                        Some(m) if m.speed < 0.0 => std::f32::consts::PI,
                        _ => 0.0,
                    };
                    let moving = instance >= MOVER_INSTANCES;
                    things.push(SceneThing { instance, kind: ThingKind::of(semantic), moving, heading, min, max });
                }
            }
        }
        things.retain(|t| Shape::Box { min: t.min, max: t.max }.distance() < range);
        things
    }

    /// The sensor's distance driven along x at `frame` of `sequence`, metres from frame 0.
    pub fn sensor_x(&self, sequence: u32, frame: u32) -> f32 {
        let street = Street::new(self.seed, sequence);
        street.sensor(frame)[0] - street.sensor(0)[0]
    }
}

/// What kind of thing a [`SceneThing`] is.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ThingKind {
    /// A parked or moving car.
    Car,
    /// A standing or walking person.
    Pedestrian,
    /// A person riding a bicycle.
    Cyclist,
    /// A parked bicycle.
    Bicycle,
}

impl ThingKind {
    fn of(semantic: u16) -> Self {
        match semantic {
            CAR | MOVING_CAR => ThingKind::Car,
            PERSON | MOVING_PERSON => ThingKind::Pedestrian,
            BICYCLIST | MOVING_BICYCLIST => ThingKind::Cyclist,
            _ => ThingKind::Bicycle,
        }
    }
}

/// One thing of a scan: an axis-aligned box in the sensor frame (x forward, y left, z up).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SceneThing {
    /// The instance id its points carry (the upper 16 bits of their labels), the same in every
    /// frame of the sequence.
    pub instance: u32,
    /// What it is (a bicycle with a rider is a cyclist).
    pub kind: ThingKind,
    /// Whether it moves through the sequence (parked things do not).
    pub moving: bool,
    /// The direction it faces (and moves in, if it moves) about z: 0 along +x, π along -x.
    pub heading: f32,
    /// The box's lowest corner, metres.
    pub min: [f32; 3],
    /// The box's highest corner, metres.
    pub max: [f32; 3],
}

impl SceneThing {
    /// Whether a part's box touches this one's (a person's head floats 1 cm above its body).
    fn touches(&self, min: [f32; 3], max: [f32; 3]) -> bool {
        (0..3).all(|i| min[i] <= self.max[i] + 0.05 && max[i] >= self.min[i] - 0.05)
    }

    fn add(&mut self, semantic: u16, min: [f32; 3], max: [f32; 3]) {
        if matches!(ThingKind::of(semantic), ThingKind::Cyclist) {
            self.kind = ThingKind::Cyclist;
        }
        for i in 0..3 {
            self.min[i] = self.min[i].min(min[i]);
            self.max[i] = self.max[i].max(max[i]);
        }
    }
}

/// A seed from two values.
fn mix(a: u64, b: u64) -> u64 {
    SplitMix64::new(a ^ b.wrapping_add(1).wrapping_mul(0x9E37_79B9_7F4A_7C15)).next_u64()
}

/// The label of a point of class `semantic`, with an instance id for things.
fn label(semantic: u16, instance: u32) -> u32 {
    semantic as u32 | (instance << 16)
}

/// A solid, in world coordinates until a scan moves it into the sensor's.
#[derive(Clone, Copy, Debug)]
enum Shape {
    /// An axis-aligned box.
    Box {
        min: [f32; 3],
        max: [f32; 3],
    },
    Sphere {
        centre: [f32; 3],
        radius: f32,
    },
    /// A vertical cylinder around `(x, y)` from `z0` to `z1`.
    Cylinder {
        x: f32,
        y: f32,
        radius: f32,
        z0: f32,
        z1: f32,
    },
}

impl Shape {
    fn translated(self, origin: [f32; 3]) -> Shape {
        let sub = |p: [f32; 3]| [p[0] - origin[0], p[1] - origin[1], p[2] - origin[2]];
        match self {
            Shape::Box { min, max } => Shape::Box { min: sub(min), max: sub(max) },
            Shape::Sphere { centre, radius } => Shape::Sphere { centre: sub(centre), radius },
            Shape::Cylinder { x, y, radius, z0, z1 } => {
                Shape::Cylinder { x: x - origin[0], y: y - origin[1], radius, z0: z0 - origin[2], z1: z1 - origin[2] }
            }
        }
    }

    /// The axis-aligned box around the shape: lowest and highest corner.
    fn bounds(&self) -> ([f32; 3], [f32; 3]) {
        match *self {
            Shape::Box { min, max } => (min, max),
            Shape::Sphere { centre: c, radius: r } => ([c[0] - r, c[1] - r, c[2] - r], [c[0] + r, c[1] + r, c[2] + r]),
            Shape::Cylinder { x, y, radius, z0, z1 } => ([x - radius, y - radius, z0], [x + radius, y + radius, z1]),
        }
    }

    /// A lower bound of the distance from the origin.
    fn distance(&self) -> f32 {
        match *self {
            Shape::Box { min, max } => {
                let gap = |i: usize| (min[i].max(0.0) + (-max[i]).max(0.0)).max(0.0);
                (gap(0) * gap(0) + gap(1) * gap(1) + gap(2) * gap(2)).sqrt()
            }
            Shape::Sphere { centre: c, radius } => (c[0] * c[0] + c[1] * c[1] + c[2] * c[2]).sqrt() - radius,
            Shape::Cylinder { x, y, radius, .. } => x.hypot(y) - radius,
        }
    }

    /// The azimuths `[low, high]` (radians, `high - low < π`) the shape covers seen from the
    /// origin, or `None` when it surrounds the origin's vertical.
    fn azimuth_span(&self) -> Option<(f32, f32)> {
        let around = |x: f32, y: f32, radius: f32| {
            let d = x.hypot(y);
            (d > radius * 1.01).then(|| {
                let half = (radius / d).asin() + 1e-4;
                let centre = y.atan2(x);
                (centre - half, centre + half)
            })
        };
        match *self {
            Shape::Box { min, max } => {
                if min[0] <= 0.0 && max[0] >= 0.0 && min[1] <= 0.0 && max[1] >= 0.0 {
                    return None;
                }
                let centre = (0.5 * (min[1] + max[1])).atan2(0.5 * (min[0] + max[0]));
                let (mut low, mut high) = (0.0f32, 0.0f32);
                for (x, y) in [(min[0], min[1]), (min[0], max[1]), (max[0], min[1]), (max[0], max[1])] {
                    let delta = wrap_angle(y.atan2(x) - centre);
                    low = low.min(delta);
                    high = high.max(delta);
                }
                Some((centre + low - 1e-4, centre + high + 1e-4))
            }
            Shape::Sphere { centre, radius } => around(centre[0], centre[1], radius),
            Shape::Cylinder { x, y, radius, .. } => around(x, y, radius),
        }
    }

    /// Where the unit ray `d` from the origin first enters the shape, before `t_max`: the
    /// distance and the cosine of the angle between the ray and the surface normal.
    fn hit(&self, d: [f32; 3], t_max: f32) -> Option<(f32, f32)> {
        match *self {
            Shape::Box { min, max } => {
                let (mut near, mut far, mut axis) = (0.0f32, t_max, 3);
                for i in 0..3 {
                    let inv = 1.0 / d[i];
                    let (a, b) = (min[i] * inv, max[i] * inv);
                    let (a, b) = if a <= b { (a, b) } else { (b, a) };
                    if a > near {
                        near = a;
                        axis = i;
                    }
                    if b < far {
                        far = b;
                    }
                }
                // axis 3: the origin is inside the box (seen from inside: nothing).
                (axis < 3 && near <= far).then(|| (near, d[axis].abs()))
            }
            Shape::Sphere { centre: c, radius } => {
                let b = d[0] * c[0] + d[1] * c[1] + d[2] * c[2];
                let inside = c[0] * c[0] + c[1] * c[1] + c[2] * c[2] - radius * radius;
                let disc = b * b - inside;
                if inside <= 0.0 || b <= 0.0 || disc < 0.0 {
                    return None;
                }
                let t = b - disc.sqrt();
                let n = [0, 1, 2].map(|i| (t * d[i] - c[i]) / radius);
                (t < t_max).then(|| (t, (d[0] * n[0] + d[1] * n[1] + d[2] * n[2]).abs()))
            }
            Shape::Cylinder { x, y, radius, z0, z1 } => {
                let a = d[0] * d[0] + d[1] * d[1];
                let b = d[0] * x + d[1] * y;
                let outside = x * x + y * y - radius * radius;
                let disc = b * b - a * outside;
                if outside > 0.0 && a > 1e-12 && b > 0.0 && disc >= 0.0 {
                    let t = (b - disc.sqrt()) / a;
                    let z = t * d[2];
                    if z >= z0 && z <= z1 {
                        let (nx, ny) = ((t * d[0] - x) / radius, (t * d[1] - y) / radius);
                        return (t < t_max).then(|| (t, (d[0] * nx + d[1] * ny).abs()));
                    }
                }
                // The top, seen from above.
                if d[2] < 0.0 && z1 < 0.0 {
                    let t = z1 / d[2];
                    let (px, py) = (t * d[0] - x, t * d[1] - y);
                    if px * px + py * py <= radius * radius && t < t_max {
                        return Some((t, -d[2]));
                    }
                }
                None
            }
        }
    }
}

/// `angle` in `(-π, π]`.
fn wrap_angle(angle: f32) -> f32 {
    use std::f32::consts::{PI, TAU};
    let a = (angle + PI).rem_euclid(TAU) - PI;
    if a <= -PI { a + TAU } else { a }
}

/// A solid with its label and how strongly it reflects.
#[derive(Clone, Copy, Debug)]
struct Primitive {
    shape: Shape,
    label: u32,
    reflectance: f32,
}

/// For each of [`BINS`] azimuth bins, the primitives that may be hit in it.
fn azimuth_bins(primitives: &[Primitive]) -> Vec<Vec<u32>> {
    let mut bins = vec![Vec::new(); BINS];
    let per_radian = BINS as f32 / std::f32::consts::TAU;
    for (i, p) in primitives.iter().enumerate() {
        match p.shape.azimuth_span() {
            None => bins.iter_mut().for_each(|b| b.push(i as u32)),
            Some((low, high)) => {
                for bin in (low * per_radian).floor() as i64..=(high * per_radian).floor() as i64 {
                    bins[bin.rem_euclid(BINS as i64) as usize].push(i as u32);
                }
            }
        }
    }
    bins
}

/// What moves through a sequence.
#[derive(Clone, Copy, Debug)]
enum MoverKind {
    /// A car in the sensor's lane, keeping its distance (`x0` ahead or behind).
    Following,
    /// A car in the other lane, coming the other way.
    Oncoming,
    Cyclist,
    Pedestrian,
}

#[derive(Clone, Copy, Debug)]
struct Mover {
    kind: MoverKind,
    /// Position along x at frame 0 (for `Following`: the distance to the sensor).
    x0: f32,
    y: f32,
    /// Metres per second along x.
    speed: f32,
    /// Length, width, height.
    size: [f32; 3],
    reflectance: f32,
    phase: f32,
}

/// One sequence's street, in world coordinates: x along the street, y to the left, z up from
/// the road.
#[derive(Clone, Debug)]
struct Street {
    seed: u64,
    /// Half width of the two driving lanes.
    lanes_half: f32,
    /// A parking lane on the right (y < 0) and on the left.
    parking: [bool; 2],
    sidewalk: f32,
    /// Metres the sensor drives per frame.
    speed: f32,
    movers: Vec<Mover>,
}

impl Street {
    fn new(seed: u64, sequence: u32) -> Self {
        let seed = mix(seed, sequence as u64);
        let mut rng = SplitMix64::new(mix(seed, 0x5EED));
        let lanes_half = rng.uniform_in(3.0, 3.8);
        let parking = [rng.uniform() < 0.6, rng.uniform() < 0.4];
        let sidewalk = rng.uniform_in(2.0, 4.0);
        let speed = rng.uniform_in(0.8, 1.2);
        let mut street = Street { seed, lanes_half, parking, sidewalk, speed, movers: Vec::new() };
        let car = |rng: &mut SplitMix64| [rng.uniform_in(3.9, 4.9), rng.uniform_in(1.7, 1.9), rng.uniform_in(1.4, 1.6)];
        for _ in 0..rng.below(3) {
            let distance = rng.uniform_in(10.0, 45.0) * if rng.uniform() < 0.6 { 1.0 } else { -1.0 };
            let size = car(&mut rng);
            street.add_mover(&mut rng, MoverKind::Following, distance, -0.5 * lanes_half, 0.0, size, 0.15);
        }
        for _ in 0..1 + rng.below(4) {
            let (x0, speed, size) = (rng.uniform_in(-MOVER_WINDOW, MOVER_WINDOW), -rng.uniform_in(8.0, 14.0), car(&mut rng));
            street.add_mover(&mut rng, MoverKind::Oncoming, x0, 0.5 * lanes_half, speed, size, 0.15);
        }
        for _ in 0..rng.below(3) {
            let (x0, speed) = (rng.uniform_in(-MOVER_WINDOW, MOVER_WINDOW), rng.uniform_in(3.0, 6.0));
            street.add_mover(&mut rng, MoverKind::Cyclist, x0, -(lanes_half - 0.6), speed, [1.75, 0.5, 1.75], 0.2);
        }
        for _ in 0..2 + rng.below(4) {
            let side = rng.below(2);
            let y = street.side_sign(side) * (street.road_half(side) + street.sidewalk * rng.uniform_in(0.3, 0.7));
            let speed = rng.uniform_in(0.8, 1.6) * if rng.uniform() < 0.5 { 1.0 } else { -1.0 };
            let (x0, height) = (rng.uniform_in(-MOVER_WINDOW, MOVER_WINDOW), rng.uniform_in(1.55, 1.9));
            street.add_mover(&mut rng, MoverKind::Pedestrian, x0, y, speed, [0.45, 0.35, height], 0.2);
        }
        street
    }

    #[allow(clippy::too_many_arguments)]
    fn add_mover(&mut self, rng: &mut SplitMix64, kind: MoverKind, x0: f32, y: f32, speed: f32, size: [f32; 3], reflectance: f32) {
        let reflectance = (reflectance + rng.uniform_in(-0.08, 0.15)).clamp(0.03, 1.0);
        self.movers.push(Mover { kind, x0, y, speed, size, reflectance, phase: rng.uniform_in(0.0, 6.3) });
    }

    fn side_sign(&self, side: usize) -> f32 {
        if side == 0 { -1.0 } else { 1.0 }
    }

    /// |y| of the curb on `side`.
    fn road_half(&self, side: usize) -> f32 {
        self.lanes_half + if self.parking[side] { PARKING_WIDTH } else { 0.0 }
    }

    /// The sensor at `frame`: in the right-hand lane, 1.73 m up.
    fn sensor(&self, frame: u32) -> [f32; 3] {
        [frame as f32 * self.speed, -0.5 * self.lanes_half, SENSOR_HEIGHT]
    }

    /// Everything near the sensor at `frame`, in the sensor frame: the tiles within range,
    /// then the moving things.
    fn primitives(&self, frame: u32) -> Vec<Primitive> {
        let sensor = self.sensor(frame);
        let mut primitives = Vec::new();
        let first = ((sensor[0] - MAX_RANGE) / TILE).floor() as i64 - 1;
        let last = ((sensor[0] + MAX_RANGE) / TILE).floor() as i64 + 1;
        for tile in first..=last {
            self.tile(tile, &mut primitives);
        }
        self.movers(frame, &mut primitives);
        primitives.into_iter().map(|p| Primitive { shape: p.shape.translated(sensor), ..p }).collect()
    }

    /// The static things of tile `tile` (x in `[tile, tile + 1) * TILE`).
    fn tile(&self, tile: i64, out: &mut Vec<Primitive>) {
        let mut rng = SplitMix64::new(mix(self.seed, tile as u64 ^ 0x7113_0000_0000));
        let x0 = tile as f32 * TILE;
        let mut things = 0;
        let mut instance = || {
            things += 1;
            1 + tile.rem_euclid(3000) as u32 * TILE_INSTANCES + (things - 1).min(TILE_INSTANCES - 1)
        };
        let reflect = |rng: &mut SplitMix64, base: f32| (base + rng.uniform_in(-0.08, 0.08)).clamp(0.03, 1.0);
        for side in 0..2 {
            let sign = self.side_sign(side);
            let curb = self.road_half(side);
            let walk = curb + self.sidewalk;
            let span = |a: f32, b: f32| (sign * a).min(sign * b)..(sign * a).max(sign * b);

            // A building set back 10-18 m, with gaps at the tile's ends; a fence or a hedge in front of some.
            let setback = rng.uniform_in(10.0, 18.0).max(walk + 1.5);
            if rng.uniform() < 0.85 {
                let (start, end) = (x0 + rng.uniform_in(0.0, 5.0), x0 + TILE - rng.uniform_in(0.0, 5.0));
                let (depth, height) = (rng.uniform_in(8.0, 15.0), rng.uniform_in(6.0, 20.0));
                let y = span(setback, setback + depth);
                let building = reflect(&mut rng, 0.45);
                out.push(solid([start, y.start, 0.0], [end, y.end, height], label(BUILDING, 0), building));
                if rng.uniform() < 0.5 {
                    let y = span(setback - 1.2, setback - 0.2);
                    let hedge = reflect(&mut rng, 0.35);
                    let top = CURB + rng.uniform_in(0.8, 1.5);
                    out.push(solid([start, y.start, 0.0], [end, y.end, top], label(VEGETATION, 0), hedge));
                }
            } else if rng.uniform() < 0.5 {
                let y = span(setback, setback + 0.05);
                let fence = reflect(&mut rng, 0.3);
                out.push(solid([x0, y.start, 0.0], [x0 + TILE, y.end, CURB + rng.uniform_in(1.0, 2.0)], label(FENCE, 0), fence));
            }

            // Trees between the sidewalk and the buildings, or at the curb.
            for _ in 0..1 + rng.below(4) {
                let x = x0 + rng.uniform_in(1.0, TILE - 1.0);
                let y = sign * if rng.uniform() < 0.5 { curb + 0.6 } else { rng.uniform_in(walk + 0.5, setback - 0.5).max(walk) };
                let (radius, height, crown) = (rng.uniform_in(0.12, 0.3), rng.uniform_in(2.0, 3.5), rng.uniform_in(1.8, 3.5));
                let trunk = reflect(&mut rng, 0.3);
                let shape = Shape::Cylinder { x, y, radius, z0: 0.0, z1: CURB + height };
                out.push(Primitive { shape, label: label(TRUNK, 0), reflectance: trunk });
                let leaves = reflect(&mut rng, 0.33);
                let centre = [x, y, CURB + height + 0.7 * crown];
                let shape = Shape::Sphere { centre, radius: crown };
                out.push(Primitive { shape, label: label(VEGETATION, 0), reflectance: leaves });
            }

            // Poles at the curb, some with a sign facing the traffic.
            for _ in 0..rng.below(3) {
                let (x, y) = (x0 + rng.uniform_in(0.5, TILE - 0.5), sign * (curb + 0.4));
                let (radius, height) = (rng.uniform_in(0.05, 0.12), rng.uniform_in(3.0, 8.0));
                let pole = reflect(&mut rng, 0.22);
                let shape = Shape::Cylinder { x, y, radius, z0: 0.0, z1: CURB + height };
                out.push(Primitive { shape, label: label(POLE, 0), reflectance: pole });
                if rng.uniform() < 0.5 {
                    let z = CURB + rng.uniform_in(2.0, height.min(3.0));
                    let sign_y = span(curb + 0.1, curb + 0.8);
                    let board = reflect(&mut rng, 0.85);
                    let (min, max) = ([x + radius, sign_y.start, z], [x + radius + 0.04, sign_y.end, z + 0.6]);
                    out.push(solid(min, max, label(TRAFFIC_SIGN, 0), board));
                }
            }

            // Parked cars along the parking lane.
            if self.parking[side] {
                let y = sign * (curb - 0.5 * PARKING_WIDTH);
                let mut x = x0 + rng.uniform_in(0.0, 2.0);
                loop {
                    let length = rng.uniform_in(3.9, 4.9);
                    if x + length > x0 + TILE {
                        break;
                    }
                    if rng.uniform() < 0.4 {
                        let size = [length, rng.uniform_in(1.7, 1.9), rng.uniform_in(1.4, 1.6)];
                        let paint = reflect(&mut rng, 0.15);
                        car(x, y, size, label(CAR, instance()), paint, out);
                    }
                    x += length + rng.uniform_in(0.5, 2.5);
                }
            }

            // Standing people and parked bicycles on the sidewalk.
            if rng.uniform() < 0.35 {
                let (x, y) = (x0 + rng.uniform_in(0.0, TILE), sign * (curb + self.sidewalk * rng.uniform_in(0.2, 0.8)));
                let (height, clothes) = (rng.uniform_in(1.55, 1.9), reflect(&mut rng, 0.2));
                person(x, y, CURB, height, label(PERSON, instance()), clothes, out);
            }
            if rng.uniform() < 0.25 {
                let (x, y) = (x0 + rng.uniform_in(1.0, TILE - 1.0), sign * (walk - 0.4));
                let frame = reflect(&mut rng, 0.25);
                bicycle(x, y, CURB, label(BICYCLE, instance()), frame, out);
            }
        }
    }

    /// The moving things at `frame`.
    fn movers(&self, frame: u32, out: &mut Vec<Primitive>) {
        let sensor_x = self.sensor(frame)[0];
        let seconds = frame as f32 * FRAME_SECONDS;
        for (i, m) in self.movers.iter().enumerate() {
            let x = match m.kind {
                MoverKind::Following => sensor_x + m.x0 + 2.0 * (0.05 * frame as f32 + m.phase).sin(),
                MoverKind::Oncoming | MoverKind::Cyclist | MoverKind::Pedestrian => {
                    let ahead = m.x0 + m.speed * seconds - sensor_x;
                    sensor_x + (ahead + MOVER_WINDOW).rem_euclid(2.0 * MOVER_WINDOW) - MOVER_WINDOW
                }
            };
            let instance = MOVER_INSTANCES + i as u32;
            match m.kind {
                MoverKind::Following | MoverKind::Oncoming => car(x, m.y, m.size, label(MOVING_CAR, instance), m.reflectance, out),
                MoverKind::Cyclist => {
                    bicycle(x, m.y, 0.0, label(BICYCLE, instance), m.reflectance, out);
                    person(x, m.y, 0.9, m.size[2] - 0.9, label(MOVING_BICYCLIST, instance), m.reflectance, out);
                }
                MoverKind::Pedestrian => person(x, m.y, CURB, m.size[2], label(MOVING_PERSON, instance), m.reflectance, out),
            }
        }
    }

    /// The first thing the unit ray `d` from `sensor` (world) hits within range, as a point in
    /// the sensor frame with its intensity, and its label; `None` for no return.
    fn cast(
        &self,
        sensor: [f32; 3],
        d: [f32; 3],
        candidates: &[u32],
        primitives: &[Primitive],
        rng: &mut SplitMix64,
    ) -> Option<([f32; 4], u32)> {
        let mut best = self.ground(sensor, d);
        for &i in candidates {
            let p = &primitives[i as usize];
            let t_max = best.map_or(MAX_RANGE, |b| b.0);
            if let Some((t, cos)) = p.shape.hit(d, t_max) {
                best = Some((t, cos, p.label, p.reflectance));
            }
        }
        let (t, cos, label, reflectance) = best?;
        let semantic = (label & 0xFFFF) as u16;
        let dropout = if semantic == CAR || semantic == MOVING_CAR { CAR_DROPOUT } else { DROPOUT };
        let range = t + RANGE_NOISE * rng.normal();
        if rng.uniform() < dropout || range > MAX_RANGE || range <= 0.0 {
            return None;
        }
        let intensity = (reflectance * (0.6 + 0.4 * cos) + INTENSITY_NOISE * rng.normal()).clamp(0.0, 1.0);
        Some(([range * d[0], range * d[1], range * d[2], intensity], label))
    }

    /// Where the ray meets the ground (road, curb, sidewalk or terrain): distance, cosine of
    /// incidence, label, reflectance.
    fn ground(&self, sensor: [f32; 3], d: [f32; 3]) -> Option<(f32, f32, u32, f32)> {
        if d[2] >= 0.0 {
            return None;
        }
        let at = |t: f32| (sensor[0] + t * d[0], sensor[1] + t * d[1]);
        let curb_at = |y: f32| self.road_half(if y < 0.0 { 0 } else { 1 });
        // Raised ground first: the ray is above it until it reaches its height.
        let t_raised = (sensor[2] - CURB) / -d[2];
        let y = at(t_raised).1;
        if y.abs() >= curb_at(y) {
            let (class, reflectance) = if y.abs() < curb_at(y) + self.sidewalk { (SIDEWALK, 0.3) } else { (TERRAIN, 0.32) };
            return (t_raised < MAX_RANGE).then_some((t_raised, -d[2], label(class, 0), reflectance));
        }
        let t_road = sensor[2] / -d[2];
        let (x_road, y_road) = at(t_road);
        if y_road.abs() >= curb_at(y_road) {
            // Below the sidewalk's height past the curb: the curb's face.
            let edge = curb_at(y_road).copysign(y_road);
            let t = (edge - sensor[1]) / d[1];
            return (t < MAX_RANGE).then_some((t, d[1].abs(), label(SIDEWALK, 0), 0.3));
        }
        let (class, reflectance) = self.road_surface(x_road, y_road);
        (t_road < MAX_RANGE).then_some((t_road, -d[2], label(class, 0), reflectance))
    }

    /// The road at `(x, y)`: a dashed centre line and solid edge lines, lanes, parking lanes.
    fn road_surface(&self, x: f32, y: f32) -> (u16, f32) {
        let a = y.abs();
        let centre_line = a < 0.075 && x.rem_euclid(9.0) < 3.0;
        let edge_line = a > self.lanes_half - 0.15 && a < self.lanes_half;
        if centre_line || edge_line {
            (LANE_MARKING, 0.6)
        } else if a < self.lanes_half {
            (ROAD, 0.22)
        } else {
            (PARKING, 0.3)
        }
    }
}

fn solid(min: [f32; 3], max: [f32; 3], label: u32, reflectance: f32) -> Primitive {
    Primitive { shape: Shape::Box { min, max }, label, reflectance }
}

/// A car heading along x, its rear at `x`: a body and a narrower cabin.
fn car(x: f32, y: f32, [length, width, height]: [f32; 3], label: u32, reflectance: f32, out: &mut Vec<Primitive>) {
    let w = 0.5 * width;
    out.push(solid([x, y - w, 0.2], [x + length, y + w, 0.2 + 0.5 * height], label, reflectance));
    out.push(solid([x + 0.25 * length, y - w + 0.1, 0.2 + 0.5 * height], [x + 0.8 * length, y + w - 0.1, height], label, reflectance));
}

/// A person standing at `(x, y)` on a surface at height `z`: a body and a head.
fn person(x: f32, y: f32, z: f32, height: f32, label: u32, reflectance: f32, out: &mut Vec<Primitive>) {
    out.push(solid([x - 0.2, y - 0.15, z], [x + 0.2, y + 0.15, z + height - 0.24], label, reflectance));
    out.push(Primitive { shape: Shape::Sphere { centre: [x, y, z + height - 0.12], radius: 0.11 }, label, reflectance });
}

/// A bicycle along x centred at `(x, y)`, its wheels on a surface at height `z`.
fn bicycle(x: f32, y: f32, z: f32, label: u32, reflectance: f32, out: &mut Vec<Primitive>) {
    out.push(solid([x - 0.85, y - 0.04, z + 0.05], [x + 0.85, y + 0.04, z + 1.0], label, reflectance));
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn scans_are_reproducible_and_differ_between_frames() {
        let generator = ScanGenerator::new(3, 20_000);
        let a = generator.scan(8, 5);
        assert_eq!(a, generator.scan(8, 5), "same (seed, sequence, frame), same scan");
        assert_ne!(a.points, generator.scan(8, 6).points);
        assert_ne!(a.points, generator.scan(9, 5).points);
        assert_ne!(a.points, ScanGenerator::new(4, 20_000).scan(8, 5).points);
        assert!((generator.sensor_x(8, 5) - 5.0 * generator.sensor_x(8, 1)).abs() < 1e-3);
        assert!((0.7..1.3).contains(&generator.sensor_x(8, 1)));
    }

    #[test]
    fn full_size_scans_hold_about_the_target_and_look_like_the_sensor() {
        let generator = ScanGenerator::new(11, 120_000);
        assert_eq!(generator.pattern.beams, 64);
        assert!((1800..=2100).contains(&generator.pattern.steps), "{:?}", generator.pattern);
        for (sequence, frame) in [(0, 0), (8, 40), (3, 7)] {
            let scan = generator.scan(sequence, frame);
            let n = scan.len();
            assert!((102_000..138_000).contains(&n), "sequence {sequence} frame {frame}: {n} points");
            assert_eq!(scan.points.len(), 4 * n);
            let mut ground = 0;
            for p in scan.points.chunks_exact(4) {
                let range = (p[0] * p[0] + p[1] * p[1] + p[2] * p[2]).sqrt();
                assert!(range <= MAX_RANGE && (0.0..=1.0).contains(&p[3]), "{p:?}");
                let elevation = p[2].atan2(p[0].hypot(p[1])).to_degrees();
                assert!((-25.5..2.5).contains(&elevation), "{p:?} at {elevation}°");
                ground += usize::from((p[2] + SENSOR_HEIGHT).abs() < 0.2);
            }
            assert!(ground > n / 4, "ground points {ground} of {n}");
            // Ring order: the first points are the top beam's, the last the bottom one's.
            assert!(scan.points[2] > scan.points[4 * n - 2]);
        }
    }

    #[test]
    fn labels_are_semantic_kitti_ids_and_things_carry_instances() {
        let map = crate::data::ClassMap::semantic_kitti_19();
        let scan = ScanGenerator::new(5, 60_000).scan(1, 3);
        let mut seen = std::collections::BTreeMap::<u16, usize>::new();
        for &l in &scan.labels {
            let (semantic, instance) = ((l & 0xFFFF) as u16, l >> 16);
            assert!(SCAN_SEMANTIC_IDS.contains(&semantic), "id {semantic}");
            assert_ne!(map.class_of(semantic), crate::data::IGNORE_LABEL, "id {semantic} maps to no class");
            assert_eq!(SCAN_THING_IDS.contains(&semantic), instance > 0, "id {semantic} instance {instance}");
            *seen.entry(semantic).or_default() += 1;
        }
        for id in [ROAD, SIDEWALK, BUILDING, VEGETATION, TERRAIN] {
            assert!(seen.get(&id).copied().unwrap_or(0) > 500, "few points of id {id}: {seen:?}");
        }
        assert!(seen.keys().filter(|id| SCAN_THING_IDS.contains(id)).count() >= 2, "{seen:?}");
        // Different cars, different instances.
        let is_car = |l: u32| [CAR, MOVING_CAR].contains(&((l & 0xFFFF) as u16));
        let mut cars: Vec<u32> = scan.labels.iter().filter(|&&l| is_car(l)).map(|&l| l >> 16).collect();
        cars.sort();
        cars.dedup();
        assert!(cars.len() >= 3, "car instances {cars:?}");
    }

    #[test]
    fn every_shape_is_hit_where_it_is() {
        let ahead = [1.0, 0.0, 0.0];
        let cube = Shape::Box { min: [4.0, -1.0, -1.0], max: [6.0, 1.0, 1.0] };
        assert_eq!(cube.hit(ahead, 80.0), Some((4.0, 1.0)));
        assert_eq!(cube.hit(ahead, 3.0), None, "beyond t_max");
        assert_eq!(cube.hit([-1.0, 0.0, 0.0], 80.0), None, "behind");
        assert_eq!(Shape::Box { min: [-1.0; 3], max: [1.0; 3] }.hit(ahead, 80.0), None, "around the origin");
        let ball = Shape::Sphere { centre: [10.0, 0.0, 0.0], radius: 2.0 };
        assert_eq!(ball.hit(ahead, 80.0), Some((8.0, 1.0)));
        let pole = Shape::Cylinder { x: 5.0, y: 0.0, radius: 0.5, z0: -2.0, z1: 2.0 };
        assert_eq!(pole.hit(ahead, 80.0), Some((4.5, 1.0)));
        let down = [0.0, 0.0, -1.0];
        assert_eq!(Shape::Cylinder { x: 0.0, y: 0.0, radius: 0.5, z0: -3.0, z1: -1.0 }.hit(down, 80.0), Some((1.0, 1.0)));
        let (low, high) = cube.azimuth_span().unwrap();
        assert!((low + 0.245).abs() < 1e-2 && (high - 0.245).abs() < 1e-2, "{low} {high}");
        let behind = Shape::Box { min: [-6.0, -1.0, 0.0], max: [-4.0, 1.0, 1.0] }.azimuth_span().unwrap();
        assert!(behind.1 - behind.0 < 1.0 && behind.0.cos() < 0.0, "{behind:?}");
    }

    #[test]
    fn small_targets_get_fewer_beams() {
        let p = ScanPattern::for_points(20_000);
        assert!(p.beams < 64 && p.beams >= 4);
        let n = (p.beams * p.steps) as f32 * HIT_FRACTION;
        assert!((n - 20_000.0).abs() < 1_000.0, "{p:?}");
        assert!((ScanPattern::HDL64.elevation(0).to_degrees() - 2.0).abs() < 1e-4);
        assert!((ScanPattern::HDL64.elevation(63).to_degrees() + 24.8).abs() < 1e-4);
    }
}
