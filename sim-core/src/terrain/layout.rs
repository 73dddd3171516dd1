//! Where tiles sit in the world: Isaac Lab's layout, rows (difficulty levels) along world x,
//! columns (kinds) along world y, the whole grid centred on the world origin.

use super::config::TerrainConfig;

/// Tile grid placement, in f64 so world ↔ tile-local conversions do not lose precision.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct GridLayout {
    pub rows: usize,
    pub cols: usize,
    pub tile: [f64; 2],
    min: [f64; 2],
}

impl GridLayout {
    pub fn new(config: &TerrainConfig) -> Self {
        let tile = config.tile_size.map(f64::from);
        let (rows, cols) = (config.num_rows, config.num_cols);
        Self {
            rows,
            cols,
            tile,
            min: [-0.5 * rows as f64 * tile[0], -0.5 * cols as f64 * tile[1]],
        }
    }

    /// Min corner of the grid.
    pub fn min(&self) -> [f64; 2] {
        self.min
    }

    /// Max corner of the grid.
    pub fn max(&self) -> [f64; 2] {
        [-self.min[0], -self.min[1]]
    }

    /// Grid extent along x and y.
    pub fn size(&self) -> [f64; 2] {
        [
            self.rows as f64 * self.tile[0],
            self.cols as f64 * self.tile[1],
        ]
    }

    pub fn tile_center(&self, row: usize, col: usize) -> [f64; 2] {
        [
            self.min[0] + (row as f64 + 0.5) * self.tile[0],
            self.min[1] + (col as f64 + 0.5) * self.tile[1],
        ]
    }

    /// World rectangle `[x0, y0, x1, y1]` of a tile.
    pub fn tile_rect(&self, row: usize, col: usize) -> [f64; 4] {
        let x0 = self.min[0] + row as f64 * self.tile[0];
        let y0 = self.min[1] + col as f64 * self.tile[1];
        [x0, y0, x0 + self.tile[0], y0 + self.tile[1]]
    }

    /// Row and column ranges of the tiles whose closed rectangle lies within `eps` of
    /// `(x, y)`, or `None` if there is none.
    pub fn tiles_near(&self, x: f64, y: f64, eps: f64) -> Option<((usize, usize), (usize, usize))> {
        let rows = span(x - eps, x + eps, self.min[0], self.tile[0], self.rows)?;
        let cols = span(y - eps, y + eps, self.min[1], self.tile[1], self.cols)?;
        Some((rows, cols))
    }

    /// Whether `(x, y)` lies outside the grid or within `eps` of its edge.
    pub fn near_outside(&self, x: f64, y: f64, eps: f64) -> bool {
        let max = self.max();
        !(x > self.min[0] + eps && x < max[0] - eps && y > self.min[1] + eps && y < max[1] - eps)
    }

    /// The (row, col) of the tile holding `(x, y)`, if any (edges go to the higher index).
    pub fn tile_at(&self, x: f64, y: f64) -> Option<(usize, usize)> {
        let r = ((x - self.min[0]) / self.tile[0]).floor();
        let c = ((y - self.min[1]) / self.tile[1]).floor();
        let max = self.max();
        let inside = x >= self.min[0] && x <= max[0] && y >= self.min[1] && y <= max[1];
        inside.then(|| {
            (
                (r as usize).min(self.rows - 1),
                (c as usize).min(self.cols - 1),
            )
        })
    }
}

/// Indices `k` in `0..n` of the closed cells `[origin + k·step, origin + (k+1)·step]` that
/// meet the closed interval `[lo, hi]`, as an inclusive range, or `None` if none does.
pub(crate) fn span(lo: f64, hi: f64, origin: f64, step: f64, n: usize) -> Option<(usize, usize)> {
    if n == 0 || lo.is_nan() || hi.is_nan() || lo > hi {
        return None;
    }
    // Cell k meets [lo, hi] iff origin + k·step <= hi and origin + (k+1)·step >= lo.
    let first = ((lo - origin) / step - 1.0).ceil();
    let last = ((hi - origin) / step).floor();
    let top = (n - 1) as f64;
    if last < 0.0 || first > top {
        return None;
    }
    Some((first.max(0.0) as usize, last.min(top) as usize))
}
