//! Terrain configuration: which sub-terrain kinds appear, in which proportions, and how each
//! kind's parameters grow with difficulty.
//!
//! The defaults copy Isaac Lab's `ROUGH_TERRAINS_CFG` (8 × 8 m tiles, 10 difficulty rows ×
//! 20 columns, the stairs / boxes / rough / slope parameter ranges) with this project's own
//! kind proportions. All lengths are metres; slopes are rise over run (as the upstream
//! generator really uses them, whatever its docstring says).

use serde::{Deserialize, Serialize};
use thiserror::Error;

/// The kinds of sub-terrain a tile can hold.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum TerrainKind {
    /// A flat slab, top at z = 0.
    Flat,
    /// Uniform random height noise on the height-field vertices (ignores difficulty).
    RandomRough,
    /// Discrete obstacles: a regular grid of columns with random heights, centre platform.
    Boxes,
    /// Pyramid stairs: rings of steps rising towards a centre platform.
    StairsUp,
    /// Inverted pyramid stairs: rings of steps falling towards a centre pit.
    StairsDown,
    /// Pyramid slope rising towards a flat centre platform (height field).
    SlopeUp,
    /// Inverted pyramid slope falling towards a flat centre platform (height field).
    SlopeDown,
}

impl TerrainKind {
    /// Every kind, in declaration order.
    pub const ALL: [TerrainKind; 7] = [
        TerrainKind::Flat,
        TerrainKind::RandomRough,
        TerrainKind::Boxes,
        TerrainKind::StairsUp,
        TerrainKind::StairsDown,
        TerrainKind::SlopeUp,
        TerrainKind::SlopeDown,
    ];

    /// The snake_case name used in TOML.
    pub fn name(self) -> &'static str {
        match self {
            TerrainKind::Flat => "flat",
            TerrainKind::RandomRough => "random_rough",
            TerrainKind::Boxes => "boxes",
            TerrainKind::StairsUp => "stairs_up",
            TerrainKind::StairsDown => "stairs_down",
            TerrainKind::SlopeUp => "slope_up",
            TerrainKind::SlopeDown => "slope_down",
        }
    }

    /// Whether tiles of this kind are built as a height field (otherwise as boxes).
    pub fn uses_height_field(self) -> bool {
        matches!(
            self,
            TerrainKind::RandomRough | TerrainKind::SlopeUp | TerrainKind::SlopeDown
        )
    }
}

/// One entry of the kind mix: a kind and its (unnormalised) share of the columns.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SubTerrain {
    pub kind: TerrainKind,
    /// Non-negative weight; the list is normalised, so only ratios matter.
    pub proportion: f32,
}

/// Pyramid stairs (both up and down, as upstream shares one parameter set).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct StairsParams {
    /// Riser height at difficulty 0 and at difficulty 1 (m).
    pub step_height_range: [f32; 2],
    /// Tread depth of every ring (m).
    pub step_width: f32,
    /// Minimum side of the square centre platform (m).
    pub platform_width: f32,
    /// Flat band at z = 0 around the stairs, on each side of the tile (m).
    pub border_width: f32,
}

impl Default for StairsParams {
    fn default() -> Self {
        Self {
            step_height_range: [0.05, 0.23],
            step_width: 0.3,
            platform_width: 3.0,
            border_width: 1.0,
        }
    }
}

/// Discrete obstacles (Isaac Lab's mesh "random grid").
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct BoxesParams {
    /// Side of each square column (m).
    pub grid_width: f32,
    /// Maximum |column top| at difficulty 0 and 1 (m); tops are uniform in ±this.
    pub grid_height_range: [f32; 2],
    /// Side of the square centre platform, whose top is at +grid height (m).
    pub platform_width: f32,
}

impl Default for BoxesParams {
    fn default() -> Self {
        Self {
            grid_width: 0.45,
            grid_height_range: [0.05, 0.2],
            platform_width: 2.0,
        }
    }
}

/// Random uniform height-field noise.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RoughParams {
    /// Lowest and highest vertex height (m) (absolute, not relative to anything).
    pub noise_range: [f32; 2],
    /// Spacing of the allowed height levels inside `noise_range` (m).
    pub noise_step: f32,
    /// Vertices within this distance of the tile edge stay at z = 0 (m).
    pub border_width: f32,
}

impl Default for RoughParams {
    fn default() -> Self {
        Self {
            noise_range: [0.02, 0.10],
            noise_step: 0.02,
            border_width: 0.25,
        }
    }
}

/// Pyramid slopes (both up and down).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SlopeParams {
    /// Rise over run at difficulty 0 and 1 (0.4 ≈ 21.8°).
    pub slope_range: [f32; 2],
    /// Side of the flat square centre platform (m).
    pub platform_width: f32,
    /// Vertices within this distance of the tile edge stay at z = 0 (m).
    pub border_width: f32,
}

impl Default for SlopeParams {
    fn default() -> Self {
        Self {
            slope_range: [0.0, 0.4],
            platform_width: 2.0,
            border_width: 0.25,
        }
    }
}

/// Everything needed to generate a [`crate::terrain::Terrain`] deterministically.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct TerrainConfig {
    /// Tile side along world x and y (m); each must be a whole multiple of `horizontal_scale`.
    pub tile_size: [f32; 2],
    /// Number of difficulty levels (rows, laid out along world x).
    pub num_rows: usize,
    /// Number of columns (laid out along world y); each column holds one kind.
    pub num_cols: usize,
    /// Kind mix; columns are allocated by cumulative proportion.
    pub sub_terrains: Vec<SubTerrain>,
    /// Height-field vertex spacing (m).
    pub horizontal_scale: f32,
    /// Height-field heights are rounded to multiples of this (m); 0 disables rounding.
    pub vertical_scale: f32,
    /// Flat band at z = 0 around the whole tile grid (m).
    pub border_width: f32,
    /// Side of the square patches of the coarse max-height map (m).
    pub coarse_patch_size: f32,
    /// Master seed; each tile uses its own ChaCha8 stream of it.
    pub seed: u64,
    /// Difficulty interval that the rows are spread over (within [0, 1]).
    pub difficulty_range: [f32; 2],
    pub stairs: StairsParams,
    pub boxes: BoxesParams,
    pub rough: RoughParams,
    pub slope: SlopeParams,
}

impl Default for TerrainConfig {
    fn default() -> Self {
        let mix = [
            (TerrainKind::Flat, 0.1),
            (TerrainKind::RandomRough, 0.2),
            (TerrainKind::Boxes, 0.2),
            (TerrainKind::StairsUp, 0.2),
            (TerrainKind::StairsDown, 0.2),
            (TerrainKind::SlopeUp, 0.05),
            (TerrainKind::SlopeDown, 0.05),
        ];
        Self {
            tile_size: [8.0, 8.0],
            num_rows: 10,
            num_cols: 20,
            sub_terrains: mix
                .iter()
                .map(|&(kind, proportion)| SubTerrain { kind, proportion })
                .collect(),
            horizontal_scale: 0.1,
            vertical_scale: 0.005,
            border_width: 20.0,
            coarse_patch_size: 0.2,
            seed: 0,
            difficulty_range: [0.0, 1.0],
            stairs: StairsParams::default(),
            boxes: BoxesParams::default(),
            rough: RoughParams::default(),
            slope: SlopeParams::default(),
        }
    }
}

/// A configuration value that cannot produce a terrain; `field` is the dotted TOML path.
#[derive(Debug, Clone, PartialEq, Eq, Error)]
#[error("invalid terrain config: `{field}` {problem}")]
pub struct TerrainConfigError {
    /// Dotted path of the offending field, e.g. `stairs.step_width` or `sub_terrains[2].proportion`.
    pub field: String,
    /// What is wrong with it.
    pub problem: String,
}

/// Failure to load a terrain configuration from TOML.
#[derive(Debug, Error)]
pub enum TerrainError {
    #[error("terrain config is not valid TOML: {0}")]
    Toml(#[from] toml::de::Error),
    #[error(transparent)]
    Config(#[from] TerrainConfigError),
}

/// Guards against configurations that would need absurd amounts of memory.
const MAX_TILES: usize = 1_000_000;
const MAX_COARSE_PATCHES: f64 = 1e8;
const MAX_HEIGHT_FIELD_VERTICES: f64 = 1e7;
const MAX_BOXES_PER_TILE: f64 = 1e6;

fn bad(field: impl Into<String>, problem: impl Into<String>) -> TerrainConfigError {
    TerrainConfigError {
        field: field.into(),
        problem: problem.into(),
    }
}

fn finite(field: &str, v: f32) -> Result<f64, TerrainConfigError> {
    if v.is_finite() {
        Ok(f64::from(v))
    } else {
        Err(bad(field, format!("must be a finite number, got {v}")))
    }
}

fn positive(field: &str, v: f32) -> Result<f64, TerrainConfigError> {
    let x = finite(field, v)?;
    if x > 0.0 {
        Ok(x)
    } else {
        Err(bad(field, format!("must be > 0, got {v}")))
    }
}

fn non_negative(field: &str, v: f32) -> Result<f64, TerrainConfigError> {
    let x = finite(field, v)?;
    if x >= 0.0 {
        Ok(x)
    } else {
        Err(bad(field, format!("must be >= 0, got {v}")))
    }
}

/// A `[lo, hi]` pair with finite ends, lo <= hi, and lo >= `min` when given.
fn range(field: &str, r: [f32; 2], min: Option<f32>) -> Result<[f64; 2], TerrainConfigError> {
    let lo = finite(field, r[0])?;
    let hi = finite(field, r[1])?;
    if lo > hi {
        return Err(bad(field, format!("must have lo <= hi, got [{lo}, {hi}]")));
    }
    if let Some(m) = min {
        if lo < f64::from(m) {
            return Err(bad(
                field,
                format!("must not go below {m}, got [{lo}, {hi}]"),
            ));
        }
    }
    Ok([lo, hi])
}

impl TerrainConfig {
    /// A grid with one column per kind in `kinds` and `num_rows` levels, other settings
    /// default: the small terrains of tests and benchmarks.
    pub fn one_column_per_kind(kinds: &[TerrainKind], num_rows: usize) -> Self {
        Self {
            num_rows,
            num_cols: kinds.len(),
            sub_terrains: kinds
                .iter()
                .map(|&kind| SubTerrain {
                    kind,
                    proportion: 1.0,
                })
                .collect(),
            ..Default::default()
        }
    }

    /// Parses a TOML document holding exactly a terrain config (missing fields take defaults)
    /// and validates it.
    pub fn from_toml_str(text: &str) -> Result<Self, TerrainError> {
        let config: TerrainConfig = toml::from_str(text)?;
        config.validate()?;
        Ok(config)
    }

    /// Checks every field; the error names the first offending one.
    ///
    /// Plain value checks (finite, sign, ordering) apply to every parameter block; the
    /// "does it fit in a tile" checks only apply to kinds that have a non-zero proportion,
    /// so a config with small tiles need not tune the parameters of kinds it never uses.
    pub fn validate(&self) -> Result<(), TerrainConfigError> {
        let sx = positive("tile_size", self.tile_size[0])?;
        let sy = positive("tile_size", self.tile_size[1])?;
        if self.num_rows == 0 {
            return Err(bad("num_rows", "must be >= 1"));
        }
        if self.num_cols == 0 {
            return Err(bad("num_cols", "must be >= 1"));
        }
        if self.num_rows.saturating_mul(self.num_cols) > MAX_TILES {
            return Err(bad(
                "num_rows",
                format!("num_rows × num_cols must be <= {MAX_TILES}"),
            ));
        }
        let hs = positive("horizontal_scale", self.horizontal_scale)?;
        for s in [sx, sy] {
            let cells = s / hs;
            if (cells - cells.round()).abs() > 1e-4 * cells.max(1.0) || cells.round() < 1.0 {
                return Err(bad(
                    "tile_size",
                    format!("must be a whole (>= 1) multiple of horizontal_scale ({hs}), got {s}"),
                ));
            }
        }
        if (sx / hs + 1.0) * (sy / hs + 1.0) > MAX_HEIGHT_FIELD_VERTICES {
            return Err(bad(
                "horizontal_scale",
                "gives more than 1e7 height-field vertices per tile",
            ));
        }
        non_negative("vertical_scale", self.vertical_scale)?;
        non_negative("border_width", self.border_width)?;
        let patch = positive("coarse_patch_size", self.coarse_patch_size)?;
        let patches =
            (sx * self.num_rows as f64 / patch).ceil() * (sy * self.num_cols as f64 / patch).ceil();
        if patches > MAX_COARSE_PATCHES {
            return Err(bad(
                "coarse_patch_size",
                format!("gives {patches:.0} patches, more than the limit of 1e8"),
            ));
        }
        let d = range("difficulty_range", self.difficulty_range, Some(0.0))?;
        if d[1] > 1.0 {
            return Err(bad("difficulty_range", "must lie within [0, 1]"));
        }
        self.validate_mix()?;
        self.validate_params(sx.min(sy))
    }

    fn validate_mix(&self) -> Result<(), TerrainConfigError> {
        if self.sub_terrains.is_empty() {
            return Err(bad("sub_terrains", "must list at least one kind"));
        }
        let mut sum = 0.0;
        for (i, s) in self.sub_terrains.iter().enumerate() {
            sum += non_negative(&format!("sub_terrains[{i}].proportion"), s.proportion)?;
        }
        if sum <= 0.0 {
            return Err(bad("sub_terrains", "proportions must not sum to 0"));
        }
        Ok(())
    }

    fn validate_params(&self, size: f64) -> Result<(), TerrainConfigError> {
        let used = |k: TerrainKind| {
            self.sub_terrains
                .iter()
                .any(|s| s.kind == k && s.proportion > 0.0)
        };

        let st = &self.stairs;
        range("stairs.step_height_range", st.step_height_range, Some(0.0))?;
        let w = positive("stairs.step_width", st.step_width)?;
        let p = non_negative("stairs.platform_width", st.platform_width)?;
        let b = non_negative("stairs.border_width", st.border_width)?;
        if used(TerrainKind::StairsUp) || used(TerrainKind::StairsDown) {
            if 2.0 * b >= size {
                return Err(bad(
                    "stairs.border_width",
                    format!("leaves no room inside a {size} m tile"),
                ));
            }
            if p > size - 2.0 * b {
                return Err(bad(
                    "stairs.platform_width",
                    format!("does not fit inside the {} m stairs area", size - 2.0 * b),
                ));
            }
            if (size - 2.0 * b - p) / (2.0 * w) * 4.0 > MAX_BOXES_PER_TILE {
                return Err(bad("stairs.step_width", "gives too many steps per tile"));
            }
        }

        let bx = &self.boxes;
        let gw = positive("boxes.grid_width", bx.grid_width)?;
        range("boxes.grid_height_range", bx.grid_height_range, Some(0.0))?;
        let bp = non_negative("boxes.platform_width", bx.platform_width)?;
        if used(TerrainKind::Boxes) {
            if gw > size {
                return Err(bad(
                    "boxes.grid_width",
                    format!("is wider than the {size} m tile"),
                ));
            }
            if (size / gw).powi(2) > MAX_BOXES_PER_TILE {
                return Err(bad("boxes.grid_width", "gives too many boxes per tile"));
            }
            if bp > size {
                return Err(bad(
                    "boxes.platform_width",
                    format!("is wider than the {size} m tile"),
                ));
            }
        }

        let r = &self.rough;
        range("rough.noise_range", r.noise_range, None)?;
        positive("rough.noise_step", r.noise_step)?;
        let rb = non_negative("rough.border_width", r.border_width)?;
        if used(TerrainKind::RandomRough) && 2.0 * rb >= size {
            return Err(bad(
                "rough.border_width",
                format!("leaves no room inside a {size} m tile"),
            ));
        }

        let sl = &self.slope;
        range("slope.slope_range", sl.slope_range, Some(0.0))?;
        let sp = non_negative("slope.platform_width", sl.platform_width)?;
        let sb = non_negative("slope.border_width", sl.border_width)?;
        if used(TerrainKind::SlopeUp) || used(TerrainKind::SlopeDown) {
            if 2.0 * sb >= size {
                return Err(bad(
                    "slope.border_width",
                    format!("leaves no room inside a {size} m tile"),
                ));
            }
            if sp > size - 2.0 * sb {
                return Err(bad(
                    "slope.platform_width",
                    format!("does not fit inside the {} m slope area", size - 2.0 * sb),
                ));
            }
        }
        Ok(())
    }

    /// The kind mix with proportions normalised to sum to 1 (order kept).
    ///
    /// Only meaningful for a validated config; an all-zero mix yields all zeros.
    pub fn normalized_proportions(&self) -> Vec<(TerrainKind, f32)> {
        let sum: f64 = self
            .sub_terrains
            .iter()
            .map(|s| f64::from(s.proportion))
            .sum();
        self.sub_terrains
            .iter()
            .map(|s| {
                let p = if sum > 0.0 {
                    f64::from(s.proportion) / sum
                } else {
                    0.0
                };
                (s.kind, p as f32)
            })
            .collect()
    }

    /// The kind of every column, allocated like Isaac Lab's curriculum mode: column `c` gets
    /// the first entry whose cumulative proportion exceeds `c / num_cols + 0.001`.
    ///
    /// Deterministic (no sampling), so every run sees the same column layout.
    pub fn column_kinds(&self) -> Result<Vec<TerrainKind>, TerrainConfigError> {
        self.validate_mix()?;
        if self.num_cols == 0 {
            return Err(bad("num_cols", "must be >= 1"));
        }
        let sum: f64 = self
            .sub_terrains
            .iter()
            .map(|s| f64::from(s.proportion))
            .sum();
        let mut cumulative = Vec::with_capacity(self.sub_terrains.len());
        let mut acc = 0.0;
        for s in &self.sub_terrains {
            acc += f64::from(s.proportion) / sum;
            cumulative.push(acc);
        }
        // Rounding can leave the last cumulative value a hair under 1; the fallback is the
        // last kind that has a non-zero share.
        let fallback = self
            .sub_terrains
            .iter()
            .rev()
            .find(|s| s.proportion > 0.0)
            .map_or(self.sub_terrains[0].kind, |s| s.kind);
        Ok((0..self.num_cols)
            .map(|c| {
                let t = c as f64 / self.num_cols as f64 + 0.001;
                cumulative
                    .iter()
                    .position(|&cum| t < cum)
                    .map_or(fallback, |i| self.sub_terrains[i].kind)
            })
            .collect())
    }

    /// Difficulty of a tile on `row` given a uniform draw `u` in [0, 1): `(row + u) / num_rows`
    /// mapped linearly into `difficulty_range`, so rows never overlap and row 0 is easiest.
    pub fn difficulty(&self, row: usize, u: f32) -> f32 {
        let [lo, hi] = self.difficulty_range;
        let t = (row as f32 + u) / self.num_rows.max(1) as f32;
        lo + (hi - lo) * t
    }
}

/// Linear interpolation of a `[at 0, at 1]` parameter range.
pub(crate) fn lerp(range: [f32; 2], t: f32) -> f64 {
    let [a, b] = range.map(f64::from);
    a + (b - a) * f64::from(t)
}
