//! The metric window of a bird's-eye view and its mapping to pixels: x to the right, y up.

/// The metric window drawn and its scale.
///
/// A point `(x, y)` inside `[x_min, x_max] x [y_min, y_max]` lands in column
/// `floor((x - x_min) * pixels_per_metre)` and row `floor((y_max - y) * pixels_per_metre)`
/// (row 0 at the top, so y grows upwards in the picture); points on the far edges fall in
/// the last column or row.
#[derive(Clone, Copy, Debug)]
pub struct BevView {
    /// Left edge, metres.
    pub x_min: f32,
    /// Right edge, metres.
    pub x_max: f32,
    /// Bottom edge, metres.
    pub y_min: f32,
    /// Top edge, metres.
    pub y_max: f32,
    /// Scale.
    pub pixels_per_metre: f32,
}

/// Half the side of the window given to a cloud with no extent (one point, or none), metres.
const EMPTY_HALF_SIDE: f32 = 1.0;

impl BevView {
    /// The box around the x,y of `positions` (`[n, 3]` flat), scaled so the longer side is at
    /// most `max_pixels`. Ignores non-finite points; with no finite point the window is the
    /// 2 m square around the origin, and a zero extent along an axis is widened to 2 m.
    ///
    /// # Panics
    /// When `positions.len()` is not a multiple of 3 (a programming error).
    pub fn fit(positions: &[f32], max_pixels: u32) -> BevView {
        assert!(positions.len().is_multiple_of(3), "positions must be [n, 3] flat, got {} values", positions.len());
        let mut bounds: Option<[f32; 4]> = None;
        for p in positions.chunks_exact(3) {
            if !p.iter().all(|v| v.is_finite()) {
                continue;
            }
            let b = bounds.get_or_insert([p[0], p[0], p[1], p[1]]);
            b[0] = b[0].min(p[0]);
            b[1] = b[1].max(p[0]);
            b[2] = b[2].min(p[1]);
            b[3] = b[3].max(p[1]);
        }
        let [x_min, x_max, y_min, y_max] = bounds.unwrap_or([0.0; 4]);
        BevView::window(x_min, x_max, y_min, y_max, max_pixels)
    }

    /// A fixed window (e.g. the paper's crop), same scale rule as [`BevView::fit`]. Reversed
    /// bounds are swapped, an empty axis is widened to 2 m around its value, non-finite bounds
    /// are replaced by the 2 m window around the origin, and `max_pixels` of 0 counts as 1.
    pub fn window(x_min: f32, x_max: f32, y_min: f32, y_max: f32, max_pixels: u32) -> BevView {
        let (x_min, x_max) = sane_range(x_min, x_max);
        let (y_min, y_max) = sane_range(y_min, y_max);
        let longer = (x_max - x_min).max(y_max - y_min);
        let pixels_per_metre = max_pixels.max(1) as f32 / longer;
        BevView { x_min, x_max, y_min, y_max, pixels_per_metre }
    }

    /// `(width, height)` in pixels, each at least 1.
    pub fn size(&self) -> (u32, u32) {
        let side = |extent: f32| {
            let pixels = (extent * self.pixels_per_metre).round();
            if pixels.is_finite() { pixels.clamp(1.0, u32::MAX as f32) as u32 } else { 1 }
        };
        (side(self.x_max - self.x_min), side(self.y_max - self.y_min))
    }

    /// Pixel `(column, row)` of a point, `None` outside the window or when not finite.
    pub fn pixel(&self, x: f32, y: f32) -> Option<(u32, u32)> {
        if !(x >= self.x_min && x <= self.x_max && y >= self.y_min && y <= self.y_max) {
            return None; // also rejects NaN
        }
        let (width, height) = self.size();
        let column = (((x - self.x_min) * self.pixels_per_metre) as u32).min(width - 1);
        let row = (((self.y_max - y) * self.pixels_per_metre) as u32).min(height - 1);
        Some((column, row))
    }
}

/// An ordered, finite, non-empty range.
fn sane_range(a: f32, b: f32) -> (f32, f32) {
    if !(a.is_finite() && b.is_finite()) {
        return (-EMPTY_HALF_SIDE, EMPTY_HALF_SIDE);
    }
    let (low, high) = if a <= b { (a, b) } else { (b, a) };
    if high - low > 0.0 && (high - low).is_finite() {
        (low, high)
    } else {
        let centre = low / 2.0 + high / 2.0;
        (centre - EMPTY_HALF_SIDE, centre + EMPTY_HALF_SIDE)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fit_scales_the_longer_side() {
        let positions = [0.0, 0.0, 5.0, 10.0, 5.0, -1.0, f32::NAN, 100.0, 0.0];
        let view = BevView::fit(&positions, 200);
        assert_eq!((view.x_min, view.x_max, view.y_min, view.y_max), (0.0, 10.0, 0.0, 5.0));
        assert_eq!(view.pixels_per_metre, 20.0);
        assert_eq!(view.size(), (200, 100));
    }

    #[test]
    fn pixels_grow_right_and_down_as_y_falls() {
        let view = BevView::window(0.0, 10.0, 0.0, 5.0, 200);
        assert_eq!(view.pixel(0.0, 5.0), Some((0, 0))); // top-left
        assert_eq!(view.pixel(10.0, 0.0), Some((199, 99))); // far corner stays inside
        assert_eq!(view.pixel(2.51, 1.0), Some((50, 80)));
        assert_eq!(view.pixel(-0.1, 1.0), None);
        assert_eq!(view.pixel(1.0, 5.1), None);
        assert_eq!(view.pixel(f32::NAN, 1.0), None);
        assert_eq!(view.pixel(1.0, f32::INFINITY), None);
    }

    #[test]
    fn degenerate_windows_still_draw() {
        let empty = BevView::fit(&[], 100);
        assert_eq!(empty.size(), (100, 100));
        let one = BevView::fit(&[3.0, 4.0, 0.0], 50);
        assert_eq!(one.pixel(3.0, 4.0), Some((25, 25)));
        let reversed = BevView::window(10.0, 0.0, f32::NAN, 1.0, 0);
        assert_eq!((reversed.x_min, reversed.x_max), (0.0, 10.0));
        assert_eq!(reversed.size(), (1, 1));
        assert!(BevView::fit(&[f32::INFINITY, 0.0, 0.0], 10).pixel(0.0, 0.0).is_some());
    }
}
