//! Coarse max-height map: for every square patch (0.2 m by default) the highest terrain point
//! inside it, precomputed so command sampling can reject targets that sit below
//! "terrain + margin" in O(1) (the paper's terrain check).
//!
//! Patches tile the grid from its min corner: patch `(i, j)` covers the closed square
//! `[x0 + i·p, x0 + (i+1)·p] × [y0 + j·p, y0 + (j+1)·p]`. Its value is never below the true
//! maximum of [`super::Terrain::height_at`] over that square: box tops count where the
//! footprint touches the patch, height-field triangles are clipped to the patch exactly, the
//! border level 0 counts for patches touching the grid edge, and the f64 result is rounded
//! up to f32.

use super::geometry::{TileGeometry, EDGE_EPS};
use super::layout::{span, GridLayout};
use super::Tile;

/// Per-patch maximum terrain height over the tile grid, queried in O(1).
#[derive(Debug, Clone, PartialEq)]
pub struct CoarseHeightMap {
    origin: [f64; 2],
    patch_size: f64,
    nx: usize,
    ny: usize,
    /// x fastest: `values[i + j * nx]`.
    values: Vec<f32>,
}

impl CoarseHeightMap {
    pub(crate) fn build(layout: &GridLayout, tiles: &[Tile], patch_size: f64) -> Self {
        let extent = layout.size();
        let nx = ((extent[0] / patch_size) - 1e-9).ceil().max(1.0) as usize;
        let ny = ((extent[1] / patch_size) - 1e-9).ceil().max(1.0) as usize;
        let mut map = Self {
            origin: layout.min(),
            patch_size,
            nx,
            ny,
            values: Vec::new(),
        };
        let mut best = vec![f64::NEG_INFINITY; nx * ny];
        for tile in tiles {
            map.add_tile(layout, tile, &mut best);
        }
        // Patches on the outer ring touch (or overhang) the grid edge, where the border
        // band at z = 0 begins.
        let grid_max = layout.max();
        for j in 0..ny {
            for i in 0..nx {
                let r = map.patch_rect(i, j);
                let touches_edge = r[0] <= map.origin[0] + EDGE_EPS
                    || r[1] <= map.origin[1] + EDGE_EPS
                    || r[2] >= grid_max[0] - EDGE_EPS
                    || r[3] >= grid_max[1] - EDGE_EPS;
                let v = &mut best[i + j * nx];
                if touches_edge || *v == f64::NEG_INFINITY {
                    *v = v.max(0.0);
                }
            }
        }
        map.values = best.into_iter().map(round_up_f32).collect();
        map
    }

    fn add_tile(&self, layout: &GridLayout, tile: &Tile, best: &mut [f64]) {
        let [cx, cy] = layout.tile_center(tile.level, tile.col);
        let t = layout.tile_rect(tile.level, tile.col);
        match &tile.geometry {
            TileGeometry::Boxes(boxes) => {
                for b in boxes {
                    let [x0, y0, x1, y1] = b.footprint();
                    // Box footprint with slack, against patches with slack: a box that
                    // touches a patch edge counts for it, as `height_at` counts it there.
                    let slack = 2.0 * EDGE_EPS;
                    let top = f64::from(b.top());
                    self.for_patches(
                        [
                            cx + x0 - slack,
                            cy + y0 - slack,
                            cx + x1 + slack,
                            cy + y1 + slack,
                        ],
                        |idx, _| best[idx] = best[idx].max(top),
                    );
                }
            }
            TileGeometry::HeightField { .. } => {
                let slack = EDGE_EPS;
                self.for_patches(
                    [t[0] - slack, t[1] - slack, t[2] + slack, t[3] + slack],
                    |idx, p| {
                        // The patch (with slack) clipped to the tile, in tile-local coordinates.
                        let r = [
                            (p[0] - slack).max(t[0]) - cx,
                            (p[1] - slack).max(t[1]) - cy,
                            (p[2] + slack).min(t[2]) - cx,
                            (p[3] + slack).min(t[3]) - cy,
                        ];
                        if r[0] <= r[2] && r[1] <= r[3] {
                            if let Some(m) = tile.geometry.max_height_in_rect(r) {
                                best[idx] = best[idx].max(m);
                            }
                        }
                    },
                );
            }
        }
    }

    /// Calls `f(index, patch_rect)` for every patch whose closed square meets `rect`.
    fn for_patches(&self, rect: [f64; 4], mut f: impl FnMut(usize, [f64; 4])) {
        let (Some((i0, i1)), Some((j0, j1))) = (
            span(rect[0], rect[2], self.origin[0], self.patch_size, self.nx),
            span(rect[1], rect[3], self.origin[1], self.patch_size, self.ny),
        ) else {
            return;
        };
        for j in j0..=j1 {
            for i in i0..=i1 {
                f(i + j * self.nx, self.patch_rect(i, j));
            }
        }
    }

    /// World rectangle `[x0, y0, x1, y1]` of patch `(i, j)`.
    fn patch_rect(&self, i: usize, j: usize) -> [f64; 4] {
        let p = self.patch_size;
        let x0 = self.origin[0] + i as f64 * p;
        let y0 = self.origin[1] + j as f64 * p;
        [x0, y0, x0 + p, y0 + p]
    }

    /// Highest terrain point in the patch holding world `(x, y)`; points off the map use the
    /// nearest edge patch.
    #[inline]
    pub fn max_height_at(&self, x: f32, y: f32) -> f32 {
        let (i, j) = self.patch_index(x, y);
        self.values[i + j * self.nx]
    }

    /// Patch indices `(i, j)` of world `(x, y)`, clamped onto the map (NaN maps to 0).
    #[inline]
    pub fn patch_index(&self, x: f32, y: f32) -> (usize, usize) {
        let clamp = |v: f32, o: f64, n: usize| {
            let k = ((f64::from(v) - o) / self.patch_size).floor();
            // `as usize` saturates: negatives and NaN become 0.
            (k as usize).min(n - 1)
        };
        (
            clamp(x, self.origin[0], self.nx),
            clamp(y, self.origin[1], self.ny),
        )
    }

    /// World rectangle `[x0, y0, x1, y1]` of patch `(i, j)` (indices are not checked).
    pub fn patch_bounds(&self, i: usize, j: usize) -> [f32; 4] {
        self.patch_rect(i, j).map(|v| v as f32)
    }

    /// Number of patches along x and y.
    pub fn dims(&self) -> (usize, usize) {
        (self.nx, self.ny)
    }

    /// Side of a patch (m).
    pub fn patch_size(&self) -> f32 {
        self.patch_size as f32
    }

    /// World (x, y) of the min corner of patch (0, 0).
    pub fn origin(&self) -> [f32; 2] {
        self.origin.map(|v| v as f32)
    }

    /// All patch maxima, x fastest (`values()[i + j * nx]`).
    pub fn values(&self) -> &[f32] {
        &self.values
    }
}

/// The smallest f32 that is >= `v`, so converting never lowers a maximum.
fn round_up_f32(v: f64) -> f32 {
    let f = v as f32;
    if f64::from(f) < v {
        f.next_up()
    } else {
        f
    }
}
