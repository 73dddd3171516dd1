//! Rough-terrain generator with Isaac Lab's curriculum semantics, as pure geometry.
//!
//! The physics layer turns each tile's [`TileGeometry`] into colliders; this module only
//! decides what the ground looks like and answers height queries about it.
//!
//! # Layout and frames
//! * World frame: z up. Tiles form a `num_rows × num_cols` grid centred on the world origin;
//!   row (difficulty level) `r` runs along world x, column (kind) `c` along world y. Tile
//!   `(r, c)` has its centre at `x = (r + ½)·sx − rows·sx/2`, `y = (c + ½)·sy − cols·sy/2`.
//! * A flat band at z = 0, `border_width` wide, surrounds the grid ([`Terrain::border_boxes`]).
//! * Tile geometry is in tile-local coordinates: origin at the tile centre (z = 0 is world
//!   z = 0), axes parallel to the world's. Place each tile's colliders at
//!   `(center[0], center[1], 0)` without rotation (height fields: see [`geometry`] docs).
//! * **Every tile's outer edge is at z = 0**, the border level, so tiles meet without
//!   cliffs and a robot walking off its tile steps onto level ground. Centre platforms are
//!   therefore *not* at 0: stairs up at `(n+1)·h`, stairs down at `−(n+1)·h`, boxes at `+g`,
//!   slopes at ± the platform height. [`Terrain::tile_origin`] gives the spawn point on top.
//!
//! # Determinism
//! Tile `(r, c)` (index `r·num_cols + c`) draws from `ChaCha8Rng::seed_from_u64(seed)` on
//! stream `index`, first its difficulty offset, then its geometry; the same config always
//! gives the same terrain, independent of generation order.

pub mod config;
pub mod generator;
pub mod geometry;
pub mod heightmap;
mod layout;

#[cfg(test)]
mod tests;

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

pub use config::{
    BoxesParams, RoughParams, SlopeParams, StairsParams, SubTerrain, TerrainConfig,
    TerrainConfigError, TerrainError, TerrainKind,
};
pub use generator::{TileParams, BASE_DEPTH};
pub use geometry::{BoxShape, TileGeometry};
pub use heightmap::CoarseHeightMap;

use geometry::EDGE_EPS;
use layout::GridLayout;

/// One generated sub-terrain.
#[derive(Debug, Clone, PartialEq)]
pub struct Tile {
    /// Difficulty level (row), 0 = easiest.
    pub level: usize,
    /// Column; all tiles of a column share a kind.
    pub col: usize,
    pub kind: TerrainKind,
    /// Difficulty in `difficulty_range`: `(level + U(0,1)) / num_rows`, mapped.
    pub difficulty: f32,
    /// World (x, y) of the tile centre = origin of its local frame.
    pub center: [f32; 2],
    /// Spawn point: the tile centre at the terrain height there.
    pub origin: [f32; 3],
    /// The parameters the tile was built with.
    pub params: TileParams,
    /// Collision geometry in tile-local coordinates.
    pub geometry: TileGeometry,
}

/// The generated grid of tiles plus its precomputed coarse max-height map.
#[derive(Debug, Clone, PartialEq)]
pub struct Terrain {
    config: TerrainConfig,
    layout: GridLayout,
    /// Row-major: index `level * num_cols + col`.
    tiles: Vec<Tile>,
    coarse: CoarseHeightMap,
}

impl Terrain {
    /// Validates `config` and generates every tile and the coarse height map.
    pub fn generate(config: &TerrainConfig) -> Result<Self, TerrainConfigError> {
        config.validate()?;
        let kinds = config.column_kinds()?;
        let layout = GridLayout::new(config);
        let mut tiles = Vec::with_capacity(config.num_rows * config.num_cols);
        for level in 0..config.num_rows {
            for (col, &kind) in kinds.iter().enumerate() {
                let index = level * config.num_cols + col;
                let mut rng = ChaCha8Rng::seed_from_u64(config.seed);
                rng.set_stream(index as u64);
                let difficulty = config.difficulty(level, rng.random::<f32>());
                let (geometry, params) =
                    generator::generate_tile(config, kind, difficulty, &mut rng);
                let center = layout.tile_center(level, col).map(|v| v as f32);
                let z = geometry.height_at_local(0.0, 0.0).unwrap_or(0.0);
                tiles.push(Tile {
                    level,
                    col,
                    kind,
                    difficulty,
                    center,
                    origin: [center[0], center[1], z],
                    params,
                    geometry,
                });
            }
        }
        let coarse = CoarseHeightMap::build(&layout, &tiles, f64::from(config.coarse_patch_size));
        Ok(Self {
            config: config.clone(),
            layout,
            tiles,
            coarse,
        })
    }

    /// The configuration this terrain was generated from.
    pub fn config(&self) -> &TerrainConfig {
        &self.config
    }

    /// Number of difficulty levels (rows).
    pub fn num_levels(&self) -> usize {
        self.layout.rows
    }

    /// Number of columns.
    pub fn num_cols(&self) -> usize {
        self.layout.cols
    }

    /// All tiles, row-major (`tile_index` order).
    pub fn tiles(&self) -> &[Tile] {
        &self.tiles
    }

    /// Index of tile `(level, col)` into [`Terrain::tiles`]: `level * num_cols + col`.
    ///
    /// Out-of-range levels or columns are clamped to the last one, so a curriculum that
    /// overshoots the top level lands on the hardest tile rather than panicking (upstream
    /// sends such robots to a random level; that choice belongs to the caller).
    pub fn tile_index(&self, level: usize, col: usize) -> usize {
        level.min(self.layout.rows - 1) * self.layout.cols + col.min(self.layout.cols - 1)
    }

    /// Tile `(level, col)`, clamped like [`Terrain::tile_index`].
    pub fn tile(&self, level: usize, col: usize) -> &Tile {
        &self.tiles[self.tile_index(level, col)]
    }

    /// Spawn point of tile `(level, col)` (clamped like [`Terrain::tile_index`]): its centre,
    /// at the terrain height there.
    pub fn tile_origin(&self, level: usize, col: usize) -> [f32; 3] {
        self.tile(level, col).origin
    }

    /// `(level, col)` of the tile under world `(x, y)`, or `None` off the grid.
    pub fn tile_at(&self, x: f32, y: f32) -> Option<(usize, usize)> {
        self.layout.tile_at(f64::from(x), f64::from(y))
    }

    /// World `[x_min, y_min, x_max, y_max]` of the tile grid (the border band lies outside).
    pub fn extent(&self) -> [f32; 4] {
        let (a, b) = (self.layout.min(), self.layout.max());
        [a[0], a[1], b[0], b[1]].map(|v| v as f32)
    }

    /// The border band around the grid as world-frame boxes (top at z = 0, [`BASE_DEPTH`]
    /// thick); empty when `border_width` is 0.
    pub fn border_boxes(&self) -> Vec<BoxShape> {
        let b = f64::from(self.config.border_width);
        let mut out = Vec::new();
        if b > 0.0 {
            let half = self.layout.max();
            generator::push_ring(
                &mut out,
                [half[0] + b, half[1] + b],
                half,
                [-BASE_DEPTH, 0.0],
            );
        }
        out
    }

    /// Exact terrain height at world `(x, y)`, as the colliders present it.
    ///
    /// Box tiles: the highest top among boxes whose closed footprint holds the point (so a
    /// point on a riser edge reports the upper step). Height fields: the triangle surface
    /// described in [`geometry`]. On a tile edge (within 10 µm) the higher of the tiles
    /// counts; off the grid the border level 0 is returned (also beyond the border band,
    /// where there is no ground at all).
    pub fn height_at(&self, x: f32, y: f32) -> f32 {
        let (x, y) = (f64::from(x), f64::from(y));
        let mut best = self.layout.near_outside(x, y, EDGE_EPS).then_some(0.0f64);
        if let Some(((r0, r1), (c0, c1))) = self.layout.tiles_near(x, y, EDGE_EPS) {
            for r in r0..=r1 {
                for c in c0..=c1 {
                    let t = self.layout.tile_rect(r, c);
                    let [cx, cy] = self.layout.tile_center(r, c);
                    let lx = x.clamp(t[0], t[2]) - cx;
                    let ly = y.clamp(t[1], t[3]) - cy;
                    let tile = &self.tiles[r * self.layout.cols + c];
                    if let Some(h) = tile.geometry.height_at_local_f64(lx, ly) {
                        best = Some(best.map_or(h, |b| b.max(h)));
                    }
                }
            }
        }
        best.unwrap_or(0.0) as f32
    }

    /// The precomputed per-patch max-height map.
    pub fn coarse(&self) -> &CoarseHeightMap {
        &self.coarse
    }

    /// Highest terrain point in the coarse patch holding world `(x, y)`, in O(1)
    /// (shorthand for `self.coarse().max_height_at(x, y)`).
    pub fn max_height_near(&self, x: f32, y: f32) -> f32 {
        self.coarse.max_height_at(x, y)
    }
}
