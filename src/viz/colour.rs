//! Colours: class palettes and the optical-flow colour wheel.

/// The 19 SemanticKITTI benchmark classes in pccn's order (car .. traffic-sign, see
/// `ClassMap::semantic_kitti_19`), in the benchmark's own colours (its `color_map`, RGB),
/// then one extra colour for class 19.
const SEMANTIC_KITTI_COLOURS: [[u8; 3]; 20] = [
    [100, 150, 245], // car
    [100, 230, 245], // bicycle
    [30, 60, 150],   // motorcycle
    [80, 30, 180],   // truck
    [0, 0, 255],     // other-vehicle
    [255, 30, 30],   // person
    [255, 40, 200],  // bicyclist
    [150, 30, 90],   // motorcyclist
    [255, 0, 255],   // road
    [255, 150, 255], // parking
    [75, 0, 75],     // sidewalk
    [175, 0, 75],    // other-ground
    [255, 200, 0],   // building
    [255, 120, 50],  // fence
    [0, 175, 0],     // vegetation
    [135, 60, 0],    // trunk
    [150, 240, 80],  // terrain
    [255, 240, 150], // pole
    [255, 0, 0],     // traffic-sign
    [0, 160, 160],   // class 19 (not a benchmark class)
];

/// The paper's 7 driving classes in pccn's order (vehicle, bicyclist, pedestrian, motorcycle,
/// animal, background, road; see `ClassMap::paper_7`), coloured like their SemanticKITTI
/// counterparts where there is one.
const PAPER_7_COLOURS: [[u8; 3]; 7] = [
    [100, 150, 245], // vehicle
    [255, 40, 200],  // bicyclist
    [255, 30, 30],   // pedestrian
    [150, 30, 90],   // motorcycle
    [255, 200, 0],   // animal
    [0, 150, 60],    // background
    [255, 0, 255],   // road
];

/// Colour of a class: distinct, stable colours for classes 0..=19 (0..=18 are the SemanticKITTI
/// benchmark colours of pccn's 19-class order), white beyond (including the ignore label).
pub fn class_palette(class: u32) -> [u8; 3] {
    SEMANTIC_KITTI_COLOURS.get(class as usize).copied().unwrap_or([255, 255, 255])
}

/// Colour of one of the paper's 7 driving classes (0..=6), white beyond.
pub fn paper_7_palette(class: u32) -> [u8; 3] {
    PAPER_7_COLOURS.get(class as usize).copied().unwrap_or([255, 255, 255])
}

/// Display colours of the 13 S3DIS classes, in `crate::data::INDOOR_CLASSES` order (sRGB).
const INDOOR_COLOURS: [[u8; 3]; 13] = [
    [0, 255, 0],     // ceiling
    [0, 0, 255],     // floor
    [0, 255, 255],   // wall
    [255, 255, 0],   // beam
    [255, 0, 255],   // column
    [100, 100, 255], // window
    [200, 200, 100], // door
    [255, 0, 0],     // chair
    [170, 120, 200], // table
    [10, 200, 100],  // bookcase
    [200, 100, 100], // sofa
    [200, 200, 200], // board
    [50, 50, 50],    // clutter
];

/// Colour of one of the 13 indoor classes (0..=12), white beyond.
pub fn indoor_palette(class: u32) -> [u8; 3] {
    INDOOR_COLOURS.get(class as usize).copied().unwrap_or([255, 255, 255])
}

/// Segments of the Middlebury colour wheel (Baker et al. 2011): red-yellow, yellow-green,
/// green-cyan, cyan-blue, blue-magenta, magenta-red.
const WHEEL_SEGMENTS: [usize; 6] = [15, 6, 4, 11, 13, 6];
const WHEEL_LEN: usize = 55;

/// Entry `index` (0..55) of the Middlebury colour wheel, channels in 0..=255.
fn wheel_entry(index: usize) -> [f32; 3] {
    let mut i = index % WHEEL_LEN;
    for (segment, &len) in WHEEL_SEGMENTS.iter().enumerate() {
        if i < len {
            let up = (255 * i / len) as f32;
            let down = 255.0 - up;
            return match segment {
                0 => [255.0, up, 0.0],
                1 => [down, 255.0, 0.0],
                2 => [0.0, 255.0, up],
                3 => [0.0, down, 255.0],
                4 => [up, 0.0, 255.0],
                _ => [255.0, 0.0, down],
            };
        }
        i -= len;
    }
    unreachable!("index reduced modulo the wheel length")
}

/// Colour of a bird's-eye flow vector `(dx, dy)` (metres, y up) in the standard optical-flow
/// colour wheel (Middlebury; as `flow_vis` draws it), for the picture where y points up:
/// motion to the right is red, up blue-violet, to the left cyan, down yellow. The hue comes
/// from `atan2(dy, dx)`; the saturation grows with the magnitude from white (no motion) to the
/// full wheel colour at `max_magnitude` and stays there beyond (saturating, where the
/// Middlebury code would darken). Non-finite vectors, or a `max_magnitude` that is not
/// positive and finite, give `None`.
pub fn flow_colour(dx: f32, dy: f32, max_magnitude: f32) -> Option<[u8; 3]> {
    if !(dx.is_finite() && dy.is_finite() && max_magnitude.is_finite() && max_magnitude > 0.0) {
        return None;
    }
    // Image coordinates: u right, v down. flow_vis: a = atan2(-v, -u) / pi.
    let (u, v) = (dx, -dy);
    let radius = ((u * u + v * v).sqrt() / max_magnitude).min(1.0);
    let a = (-v).atan2(-u) / std::f32::consts::PI;
    let fk = (a + 1.0) / 2.0 * (WHEEL_LEN - 1) as f32;
    let k0 = (fk.floor() as usize).min(WHEEL_LEN - 1);
    let f = fk - k0 as f32;
    let (c0, c1) = (wheel_entry(k0), wheel_entry(k0 + 1));
    let mut out = [0u8; 3];
    for ch in 0..3 {
        let col = ((1.0 - f) * c0[ch] + f * c1[ch]) / 255.0;
        let col = 1.0 - radius * (1.0 - col);
        out[ch] = (255.0 * col).floor().clamp(0.0, 255.0) as u8;
    }
    Some(out)
}

/// The largest finite magnitude of the x,y part of `flow` (`[n, 3]` flat), 0 when none.
pub fn max_flow_magnitude(flow: &[f32]) -> f32 {
    flow.chunks_exact(3).map(|f| (f[0] * f[0] + f[1] * f[1]).sqrt()).filter(|m| m.is_finite()).fold(0.0, f32::max)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn palettes_are_distinct_and_white_beyond() {
        for (table, len) in [(class_palette as fn(u32) -> [u8; 3], 20u32), (paper_7_palette, 7)] {
            let colours: Vec<_> = (0..len).map(table).collect();
            for (i, a) in colours.iter().enumerate() {
                assert!(colours[i + 1..].iter().all(|b| b != a), "class {i} shares its colour");
            }
            assert_eq!(table(len), [255, 255, 255]);
            assert_eq!(table(u32::MAX), [255, 255, 255]);
        }
    }

    #[test]
    fn wheel_hues_at_cardinal_directions() {
        let right = flow_colour(1.0, 0.0, 1.0).unwrap();
        let up = flow_colour(0.0, 1.0, 1.0).unwrap();
        let left = flow_colour(-1.0, 0.0, 1.0).unwrap();
        let down = flow_colour(0.0, -1.0, 1.0).unwrap();
        // Right: red.
        assert!(right[0] == 255 && right[1] == 0 && right[2] < 50, "{right:?}");
        // Up: blue with some red (blue-violet), no green.
        assert!(up[2] == 255 && up[1] == 0 && (60..120).contains(&up[0]), "{up:?}");
        // Left: cyan-blue.
        assert!(left[0] == 0 && left[1] > 180 && left[2] == 255, "{left:?}");
        // Down: yellow.
        assert!(down[0] == 255 && down[1] > 200 && down[2] == 0, "{down:?}");
    }

    #[test]
    fn magnitude_sets_saturation_and_saturates() {
        assert_eq!(flow_colour(0.0, 0.0, 2.0), Some([255, 255, 255]));
        let half = flow_colour(1.0, 0.0, 2.0).unwrap();
        assert!(half[0] == 255 && (120..135).contains(&half[1]), "{half:?}");
        assert_eq!(flow_colour(5.0, 0.0, 2.0), flow_colour(2.0, 0.0, 2.0));
        assert_eq!(flow_colour(f32::NAN, 0.0, 1.0), None);
        assert_eq!(flow_colour(1.0, 0.0, 0.0), None);
        assert_eq!(max_flow_magnitude(&[3.0, 4.0, 9.0, f32::NAN, 0.0, 0.0]), 5.0);
    }
}
