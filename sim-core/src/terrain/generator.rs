//! Per-kind tile generators, following Isaac Lab's sub-terrain functions
//! (`pyramid_stairs_terrain`, `inverted_pyramid_stairs_terrain`, `random_grid_terrain`,
//! `random_uniform_terrain`, `pyramid_sloped_terrain`) in tile-local coordinates.
//!
//! Heights (see also [`super::geometry`]): every tile's outer edge is at z = 0.
//! * Flat: one slab, top at 0.
//! * Stairs up with `n` rings of riser `h`: border band at 0, ring `k` (0 = outermost) at
//!   `(k+1)·h`, centre platform at `(n+1)·h` (upstream's convention: `n + 1` risers).
//! * Stairs down: the mirror image, ring `k` at `-(k+1)·h`, centre at `-(n+1)·h`.
//! * Boxes: edge band at 0, column tops uniform in `[-g, +g]` (as upstream), centre
//!   platform at `+g`, where `g` is the difficulty's grid height.
//! * Rough: edge vertices at 0, inner vertices on the levels `lo, lo+step, …, <= hi`.
//! * Slopes: edge at 0, rising (falling) with the configured rise/run to a flat platform.

use rand::Rng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use super::config::{lerp, TerrainConfig, TerrainKind};
use super::geometry::{BoxShape, TileGeometry};

/// Depth of every box tile's base below its lowest top (m) (Isaac Lab's `terrain_height`).
pub const BASE_DEPTH: f64 = 1.0;

/// Slack for "does a whole number of steps / boxes fit", so that e.g. 3.0 / 0.6 counts as 5
/// even though it is 4.999… in floating point.
const FIT_EPS: f64 = 1e-6;

/// The parameters a tile was actually built with (after mapping its difficulty).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum TileParams {
    Flat,
    RandomRough {
        noise_range: [f32; 2],
        noise_step: f32,
    },
    Boxes {
        /// Column tops are uniform in ±this; the centre platform is at +this.
        grid_height: f32,
        /// Columns along x and y.
        num_boxes: [usize; 2],
    },
    /// Both stairs kinds; the sign of the heights follows the kind.
    Stairs {
        step_height: f32,
        /// Rings of steps between the border band and the centre platform.
        num_steps: usize,
        /// Side of the centre platform along x and y.
        platform_size: [f32; 2],
    },
    /// Both slope kinds.
    Slope {
        /// Rise over run, signed: negative for `SlopeDown`.
        slope: f32,
        /// Height of the flat centre platform (after vertical rounding).
        platform_height: f32,
    },
}

/// Builds one tile of `kind` at `difficulty` using `rng` for its random parts.
pub(crate) fn generate_tile(
    config: &TerrainConfig,
    kind: TerrainKind,
    difficulty: f32,
    rng: &mut ChaCha8Rng,
) -> (TileGeometry, TileParams) {
    let size = config.tile_size.map(f64::from);
    match kind {
        TerrainKind::Flat => (flat(size), TileParams::Flat),
        TerrainKind::StairsUp | TerrainKind::StairsDown => {
            stairs(config, size, difficulty, kind == TerrainKind::StairsUp)
        }
        TerrainKind::Boxes => boxes(config, size, difficulty, rng),
        TerrainKind::RandomRough => rough(config, size, rng),
        TerrainKind::SlopeUp | TerrainKind::SlopeDown => {
            slope(config, size, difficulty, kind == TerrainKind::SlopeUp)
        }
    }
}

fn flat(size: [f64; 2]) -> TileGeometry {
    let [hx, hy] = size.map(|s| 0.5 * s);
    TileGeometry::Boxes(vec![BoxShape::from_bounds(
        [-hx, -hy, -BASE_DEPTH],
        [hx, hy, 0.0],
    )])
}

/// Pushes the (up to four, non-overlapping) boxes covering the square ring between the
/// half-extents `outer` and `inner`: two full-width strips along x, two shorter along y.
pub(crate) fn push_ring(out: &mut Vec<BoxShape>, outer: [f64; 2], inner: [f64; 2], z: [f64; 2]) {
    let [ox, oy] = outer;
    let [ix, iy] = inner;
    let mut push = |x0: f64, y0: f64, x1: f64, y1: f64| {
        if x1 - x0 > 0.0 && y1 - y0 > 0.0 {
            out.push(BoxShape::from_bounds([x0, y0, z[0]], [x1, y1, z[1]]));
        }
    };
    push(-ox, iy, ox, oy);
    push(-ox, -oy, ox, -iy);
    push(-ox, -iy, -ix, iy);
    push(ix, -iy, ox, iy);
}

/// How many rings of `step_width` fit between the border and a platform of at least
/// `platform_width` (Isaac Lab adds one more ring, which would shrink the platform below
/// `platform_width`; its float floor-division happens to cancel that at the default numbers,
/// 5 rings and a 3 m platform, which is what this gives too).
fn num_stair_rings(inner: f64, step_width: f64, platform_width: f64) -> usize {
    (((inner - platform_width) / (2.0 * step_width)) + FIT_EPS)
        .floor()
        .max(0.0) as usize
}

fn stairs(
    config: &TerrainConfig,
    size: [f64; 2],
    difficulty: f32,
    up: bool,
) -> (TileGeometry, TileParams) {
    let p = &config.stairs;
    let h = lerp(p.step_height_range, difficulty);
    let w = f64::from(p.step_width);
    let b = f64::from(p.border_width);
    let inner = size.map(|s| s - 2.0 * b);
    let n = num_stair_rings(inner[0].min(inner[1]), w, f64::from(p.platform_width));
    let sign = if up { 1.0 } else { -1.0 };
    let lowest = if up { 0.0 } else { -((n + 1) as f64) * h };
    let bottom = lowest - BASE_DEPTH;

    let mut boxes = Vec::with_capacity(4 * (n + 1) + 1);
    let half_tile = size.map(|s| 0.5 * s);
    let half_inner = inner.map(|s| 0.5 * s);
    push_ring(&mut boxes, half_tile, half_inner, [bottom, 0.0]);
    for k in 0..n {
        let outer = half_inner.map(|s| s - k as f64 * w);
        let inner_k = half_inner.map(|s| s - (k + 1) as f64 * w);
        let top = sign * (k + 1) as f64 * h;
        push_ring(&mut boxes, outer, inner_k, [bottom, top]);
    }
    let centre = half_inner.map(|s| s - n as f64 * w);
    let top = sign * (n + 1) as f64 * h;
    boxes.push(BoxShape::from_bounds(
        [-centre[0], -centre[1], bottom],
        [centre[0], centre[1], top],
    ));
    let params = TileParams::Stairs {
        step_height: h as f32,
        num_steps: n,
        platform_size: centre.map(|c| (2.0 * c) as f32),
    };
    (TileGeometry::Boxes(boxes), params)
}

fn boxes(
    config: &TerrainConfig,
    size: [f64; 2],
    difficulty: f32,
    rng: &mut ChaCha8Rng,
) -> (TileGeometry, TileParams) {
    let p = &config.boxes;
    let g = lerp(p.grid_height_range, difficulty);
    let gw = f64::from(p.grid_width);
    let counts = size.map(|s| ((s / gw) + FIT_EPS).floor().max(1.0) as usize);
    let half_grid = [counts[0] as f64 * gw * 0.5, counts[1] as f64 * gw * 0.5];
    let half_tile = size.map(|s| 0.5 * s);
    let half_platform = 0.5 * f64::from(p.platform_width);
    let bottom = -g - BASE_DEPTH;

    let mut out = Vec::with_capacity(counts[0] * counts[1] + 5);
    // Edge band between the grid and the tile edge (upstream always has one; here it is
    // empty when the grid exactly fills the tile).
    push_ring(&mut out, half_tile, half_grid, [bottom, 0.0]);
    for iy in 0..counts[1] {
        for ix in 0..counts[0] {
            let x0 = -half_grid[0] + ix as f64 * gw;
            let y0 = -half_grid[1] + iy as f64 * gw;
            let (x1, y1) = (x0 + gw, y0 + gw);
            // Draw for every column, hidden or not, so the stream does not depend on the
            // platform size.
            let top = if g > 0.0 {
                rng.random_range(-g..=g)
            } else {
                0.0
            };
            let hidden = x0 >= -half_platform
                && x1 <= half_platform
                && y0 >= -half_platform
                && y1 <= half_platform;
            if !hidden {
                out.push(BoxShape::from_bounds([x0, y0, bottom], [x1, y1, top]));
            }
        }
    }
    if half_platform > 0.0 {
        out.push(BoxShape::from_bounds(
            [-half_platform, -half_platform, bottom],
            [half_platform, half_platform, g],
        ));
    }
    let params = TileParams::Boxes {
        grid_height: g as f32,
        num_boxes: counts,
    };
    (TileGeometry::Boxes(out), params)
}

/// Vertex counts and spacing of a tile's height field.
fn grid(config: &TerrainConfig, size: [f64; 2]) -> (usize, usize, f64) {
    let hs = f64::from(config.horizontal_scale);
    let n = size.map(|s| (s / hs).round().max(1.0) as usize + 1);
    (n[0], n[1], hs)
}

/// Distance of vertex `i` (of `n`) from the nearer edge of its axis.
fn edge_distance(i: usize, n: usize, hs: f64) -> f64 {
    i.min(n - 1 - i) as f64 * hs
}

fn quantize(h: f64, vertical_scale: f32) -> f32 {
    let vs = f64::from(vertical_scale);
    if vs > 0.0 {
        ((h / vs).round() * vs) as f32
    } else {
        h as f32
    }
}

fn rough(
    config: &TerrainConfig,
    size: [f64; 2],
    rng: &mut ChaCha8Rng,
) -> (TileGeometry, TileParams) {
    let p = &config.rough;
    let (nx, ny, hs) = grid(config, size);
    let [lo, hi] = p.noise_range.map(f64::from);
    let step = f64::from(p.noise_step);
    let levels = (((hi - lo) / step) + FIT_EPS).floor().max(0.0) as usize + 1;
    let border = f64::from(p.border_width) + FIT_EPS;
    let mut heights = vec![0.0f32; nx * ny];
    for iy in 0..ny {
        for ix in 0..nx {
            let d = edge_distance(ix, nx, hs).min(edge_distance(iy, ny, hs));
            // Edge vertices (and the border band) stay at 0, like upstream's zero padding.
            if d > border {
                let level = rng.random_range(0..levels);
                heights[ix + iy * nx] = quantize(lo + level as f64 * step, config.vertical_scale);
            }
        }
    }
    let params = TileParams::RandomRough {
        noise_range: p.noise_range,
        noise_step: p.noise_step,
    };
    let geometry = TileGeometry::HeightField {
        nx,
        ny,
        scale: hs as f32,
        heights,
    };
    (geometry, params)
}

fn slope(
    config: &TerrainConfig,
    size: [f64; 2],
    difficulty: f32,
    up: bool,
) -> (TileGeometry, TileParams) {
    let p = &config.slope;
    let (nx, ny, hs) = grid(config, size);
    let s = lerp(p.slope_range, difficulty) * if up { 1.0 } else { -1.0 };
    let b = f64::from(p.border_width);
    // Half-extents of the sloped area; the tent functions reach 0 at distance b from the edge.
    let ax = 0.5 * (nx - 1) as f64 * hs - b;
    let ay = 0.5 * (ny - 1) as f64 * hs - b;
    // Peak such that the slope along each axis through the centre is exactly `s`.
    let peak = s * ax;
    let half_platform = 0.5 * f64::from(p.platform_width);
    let tent = |d: f64, a: f64| (1.0 - d / a).clamp(0.0, 1.0);
    // Upstream's surface is peak · tent_x · tent_y, cut flat at its value on the platform
    // corner.
    let cap = peak * tent(half_platform, ax) * tent(half_platform, ay);
    let (cap_lo, cap_hi) = (cap.min(0.0), cap.max(0.0));
    let mut heights = vec![0.0f32; nx * ny];
    for iy in 0..ny {
        let y = -0.5 * (ny - 1) as f64 * hs + iy as f64 * hs;
        for ix in 0..nx {
            let x = -0.5 * (nx - 1) as f64 * hs + ix as f64 * hs;
            let h = (peak * tent(x.abs(), ax) * tent(y.abs(), ay)).clamp(cap_lo, cap_hi);
            heights[ix + iy * nx] = quantize(h, config.vertical_scale);
        }
    }
    let params = TileParams::Slope {
        slope: s as f32,
        platform_height: quantize(cap, config.vertical_scale),
    };
    let geometry = TileGeometry::HeightField {
        nx,
        ny,
        scale: hs as f32,
        heights,
    };
    (geometry, params)
}
