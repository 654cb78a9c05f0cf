//! A plain RGB raster: the canvas every figure is drawn on.

/// An RGB image, row-major, `width * height * 3` bytes.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct RgbImage {
    /// Columns.
    pub width: u32,
    /// Rows.
    pub height: u32,
    /// `width * height` pixels, each `[r, g, b]`, row 0 at the top.
    pub pixels: Vec<u8>,
}

/// The colour of the gaps between panels in [`RgbImage::side_by_side`].
pub const GAP_COLOUR: [u8; 3] = [60, 60, 66];

impl RgbImage {
    /// A `width x height` image filled with `background`.
    pub fn new(width: u32, height: u32, background: [u8; 3]) -> Self {
        let count = width as usize * height as usize;
        let mut pixels = Vec::with_capacity(count * 3);
        for _ in 0..count {
            pixels.extend_from_slice(&background);
        }
        RgbImage { width, height, pixels }
    }

    /// Sets pixel `(x, y)` (x from the left, y from the top); pixels outside the image are
    /// ignored, so callers may draw shapes that cross the border.
    pub fn put(&mut self, x: u32, y: u32, colour: [u8; 3]) {
        if x < self.width && y < self.height {
            let at = (y as usize * self.width as usize + x as usize) * 3;
            self.pixels[at..at + 3].copy_from_slice(&colour);
        }
    }

    /// The colour at `(x, y)`, `None` outside the image.
    pub fn get(&self, x: u32, y: u32) -> Option<[u8; 3]> {
        (x < self.width && y < self.height).then(|| {
            let at = (y as usize * self.width as usize + x as usize) * 3;
            [self.pixels[at], self.pixels[at + 1], self.pixels[at + 2]]
        })
    }

    /// Fills the `size x size` square centred on `(x, y)` (for even sizes, the extra row and
    /// column go right and down), clipped to the image. A size of 0 draws one pixel.
    pub fn fill_square(&mut self, x: u32, y: u32, size: u32, colour: [u8; 3]) {
        let size = size.max(1);
        let x0 = x.saturating_sub((size - 1) / 2);
        let y0 = y.saturating_sub((size - 1) / 2);
        let x1 = (x + size / 2).min(self.width.saturating_sub(1));
        let y1 = (y + size / 2).min(self.height.saturating_sub(1));
        for yy in y0..=y1 {
            for xx in x0..=x1 {
                self.put(xx, yy, colour);
            }
        }
    }

    /// The images placed left to right, top-aligned, `gap` columns of [`GAP_COLOUR`] between
    /// neighbours; panels shorter than the tallest are padded below with the gap colour.
    /// No images give a 0 x 0 image.
    pub fn side_by_side(images: &[RgbImage], gap: u32) -> RgbImage {
        if images.is_empty() {
            return RgbImage::new(0, 0, GAP_COLOUR);
        }
        let height = images.iter().map(|i| i.height).max().unwrap_or(0);
        let width = images.iter().map(|i| i.width).sum::<u32>() + gap * (images.len() as u32 - 1);
        let mut out = RgbImage::new(width, height, GAP_COLOUR);
        let row_bytes = width as usize * 3;
        let mut left = 0usize;
        for image in images {
            let w = image.width as usize * 3;
            for y in 0..image.height as usize {
                let from = y * w;
                let to = y * row_bytes + left * 3;
                out.pixels[to..to + w].copy_from_slice(&image.pixels[from..from + w]);
            }
            left += image.width as usize + gap as usize;
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn new_fills_and_put_sets_one_pixel() {
        let mut image = RgbImage::new(3, 2, [1, 2, 3]);
        assert_eq!(image.pixels.len(), 18);
        image.put(2, 1, [9, 9, 9]);
        image.put(3, 0, [7, 7, 7]); // outside: ignored
        assert_eq!(image.get(2, 1), Some([9, 9, 9]));
        assert_eq!(image.get(0, 0), Some([1, 2, 3]));
        assert_eq!(&image.pixels[15..18], &[9, 9, 9]);
        assert_eq!(image.get(3, 0), None);
    }

    #[test]
    fn squares_are_centred_and_clipped() {
        let mut image = RgbImage::new(5, 5, [0; 3]);
        image.fill_square(2, 2, 3, [1; 3]);
        let set = image.pixels.chunks(3).filter(|p| p[0] == 1).count();
        assert_eq!(set, 9);
        assert_eq!(image.get(1, 1), Some([1; 3]));
        assert_eq!(image.get(0, 0), Some([0; 3]));
        let mut corner = RgbImage::new(5, 5, [0; 3]);
        corner.fill_square(0, 4, 3, [1; 3]);
        assert_eq!(corner.pixels.chunks(3).filter(|p| p[0] == 1).count(), 4);
    }

    #[test]
    fn side_by_side_places_panels_with_gaps() {
        let a = RgbImage::new(2, 2, [10; 3]);
        let b = RgbImage::new(1, 3, [20; 3]);
        let joined = RgbImage::side_by_side(&[a, b], 2);
        assert_eq!((joined.width, joined.height), (5, 3));
        assert_eq!(joined.get(1, 1), Some([10; 3]));
        assert_eq!(joined.get(2, 0), Some(GAP_COLOUR));
        assert_eq!(joined.get(1, 2), Some(GAP_COLOUR)); // padding under the shorter panel
        assert_eq!(joined.get(4, 2), Some([20; 3]));
        assert_eq!(RgbImage::side_by_side(&[], 3).pixels.len(), 0);
    }
}
