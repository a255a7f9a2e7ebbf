//! 8-bit grey images (row-major, 0 black, 255 white) and a binary PGM writer for
//! looking at them.

/// An 8-bit grey image, row-major: the value of column `i`, row `j` is
/// `data[j * width + i]`; the centre of that pixel is at image coordinates `(i, j)`.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct GrayImage {
    /// Width (pixels).
    pub width: usize,
    /// Height (pixels).
    pub height: usize,
    /// Grey levels, `width * height` of them.
    pub data: Vec<u8>,
}

impl GrayImage {
    /// An image of `width × height` pixels, all of level `level`.
    pub fn filled(width: usize, height: usize, level: u8) -> Self {
        GrayImage {
            width,
            height,
            data: vec![level; width * height],
        }
    }

    /// The level of column `i`, row `j` (`None` outside the image).
    pub fn get(&self, i: usize, j: usize) -> Option<u8> {
        (i < self.width && j < self.height).then(|| self.data[j * self.width + i])
    }

    /// The image as a binary PGM file (`P5`), which any image viewer opens.
    pub fn to_pgm(&self) -> Vec<u8> {
        let mut out = format!("P5\n{} {}\n255\n", self.width, self.height).into_bytes();
        out.extend_from_slice(&self.data);
        out
    }
}
