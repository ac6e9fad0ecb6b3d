/// Default `k` in `k·n` tiles (the notes recommend 10..100).
pub const DEFAULT_TILES_PER_THREAD: u32 = 32;

/// Square tiles of edge `edge` (a multiple of 8) over a `width × height` image, row-major; the
/// last column and row may be partial. Hits are stored tile-major: tile `i` owns
/// `i·edge²..(i+1)·edge²`, its pixels row-major within the tile's actual width.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct TileLayout {
    pub width: u32,
    pub height: u32,
    pub edge: u32,
    pub cols: u32,
    pub rows: u32,
}

impl TileLayout {
    /// About `target` tiles, edge a multiple of 8 (at least 8, at most 256).
    pub fn new(width: u32, height: u32, target: u32) -> Self {
        let area = width as f64 * height as f64;
        let ideal = (area / target.max(1) as f64).sqrt();
        let edge = (((ideal / 8.0).round() as u32).max(1) * 8).min(256);
        Self::with_edge(width, height, edge)
    }

    /// Tiles of exactly `edge` pixels (rounded up to a multiple of 8).
    pub fn with_edge(width: u32, height: u32, edge: u32) -> Self {
        let edge = edge.max(8).div_ceil(8) * 8;
        Self {
            width,
            height,
            edge,
            cols: width.div_ceil(edge),
            rows: height.div_ceil(edge),
        }
    }

    /// Number of tiles.
    pub fn tiles(&self) -> usize {
        (self.cols * self.rows) as usize
    }

    /// Pixels reserved per tile (`edge²`).
    pub fn tile_pixels(&self) -> usize {
        (self.edge * self.edge) as usize
    }

    /// `(x0, y0, w, h)` of tile `i`.
    pub fn tile_rect(&self, i: usize) -> (u32, u32, u32, u32) {
        let (tx, ty) = (i as u32 % self.cols, i as u32 / self.cols);
        let (x0, y0) = (tx * self.edge, ty * self.edge);
        (
            x0,
            y0,
            self.edge.min(self.width - x0),
            self.edge.min(self.height - y0),
        )
    }

    /// Index of pixel `(x, y)` in the tile-major buffer.
    #[inline]
    pub fn index_of(&self, x: u32, y: u32) -> usize {
        let (tx, ty) = (x / self.edge, y / self.edge);
        let ti = (ty * self.cols + tx) as usize;
        let x0 = tx * self.edge;
        let w = self.edge.min(self.width - x0);
        ti * self.tile_pixels() + ((y - ty * self.edge) * w + (x - x0)) as usize
    }

    /// The runs of row `y` in the tile-major buffer, one per tile column: `(x0, start, len)`
    /// says that pixels `x0..x0 + len` of the row sit at `start..start + len` (a tile's rows are
    /// contiguous), so a row-major copy needs no per-pixel index arithmetic.
    pub fn row_spans(&self, y: u32) -> impl Iterator<Item = (usize, usize, usize)> {
        let l = *self;
        let ty = y / l.edge;
        (0..l.cols).map(move |tx| {
            let x0 = tx * l.edge;
            let w = l.edge.min(l.width - x0);
            let ti = (ty * l.cols + tx) as usize;
            let start = ti * l.tile_pixels() + ((y - ty * l.edge) * w) as usize;
            (x0 as usize, start, w as usize)
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The row spans cover every pixel of every row once, at the index `index_of` gives it, on
    /// layouts with partial last tiles.
    #[test]
    fn row_spans_agree_with_index_of() {
        for (w, h, edge) in [(37, 29, 8), (64, 64, 16), (100, 7, 24), (8, 8, 8)] {
            let l = TileLayout::with_edge(w, h, edge);
            for y in 0..h {
                let mut next = 0;
                for (x0, start, len) in l.row_spans(y) {
                    assert_eq!(x0, next, "{w}x{h}/{edge} row {y}");
                    for k in 0..len {
                        assert_eq!(start + k, l.index_of((x0 + k) as u32, y));
                    }
                    next = x0 + len;
                }
                assert_eq!(next, w as usize);
            }
        }
    }
}
