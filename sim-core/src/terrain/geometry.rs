//! Tile geometry in the two forms the physics layer turns into colliders, plus the exact
//! height queries on them.
//!
//! # Tile-local frame
//! Origin at the tile centre, x/y along the world axes, z up. The tile spans
//! `[-sx/2, sx/2] × [-sy/2, sy/2]`. Every tile's outer edge is at z = 0 (the level of the
//! border band around the grid), so neighbouring tiles meet without cliffs.
//!
//! # Height-field layout (`TileGeometry::HeightField`)
//! `nx × ny` *vertices*, spacing `scale`, spanning the tile exactly:
//! vertex `(ix, iy)` sits at local `(-(nx-1)·scale/2 + ix·scale, -(ny-1)·scale/2 + iy·scale)`
//! and its height is `heights[ix + iy * nx]` (row-major with **x fastest**).
//! Each cell `(ix, iy)` is split into two triangles along the diagonal from vertex
//! `(ix+1, iy)` to vertex `(ix, iy+1)`: with cell fractions `(u, v)`, the triangle
//! `(ix,iy) (ix+1,iy) (ix,iy+1)` holds `u + v <= 1`, and `(ix+1,iy) (ix+1,iy+1) (ix,iy+1)`
//! the rest. That is parry/rapier's default (non-zigzag) split under this mapping:
//!
//! * `Array2::new(nx, ny, heights.clone())` (column-major, so `heights_zx[(ix, iy)]`),
//! * scale `Vector::new((ny-1)·scale, 1.0, (nx-1)·scale)`,
//! * collider rotation taking parry's local (x, y, z) to world (y, z, x): the quaternion
//!   `(x, y, z, w) = (0.5, 0.5, 0.5, 0.5)` (120° about (1,1,1)); translation = tile centre, z 0.
//!
//! A rotation that mirrors an axis instead (e.g. +90° about x) flips the diagonal, and the
//! physics would then disagree with [`TileGeometry::height_at_local`] inside cells.

use serde::{Deserialize, Serialize};

/// Points within this distance of a box footprint count as on it, and tile edges within it
/// count for both tiles. It makes the queries closed-set and robust to f32 rounding, and
/// never lowers a reported maximum.
pub(crate) const EDGE_EPS: f64 = 1e-5;

/// An axis-aligned box in tile-local coordinates (m).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct BoxShape {
    pub center: [f32; 3],
    pub half_extents: [f32; 3],
}

impl BoxShape {
    /// Box spanning `min..max` (computed in f64, stored in f32).
    pub(crate) fn from_bounds(min: [f64; 3], max: [f64; 3]) -> Self {
        let mut center = [0.0; 3];
        let mut half_extents = [0.0; 3];
        for a in 0..3 {
            center[a] = (0.5 * (min[a] + max[a])) as f32;
            half_extents[a] = (0.5 * (max[a] - min[a])) as f32;
        }
        Self {
            center,
            half_extents,
        }
    }

    /// z of the top face.
    pub fn top(&self) -> f32 {
        self.center[2] + self.half_extents[2]
    }

    /// z of the bottom face.
    pub fn bottom(&self) -> f32 {
        self.center[2] - self.half_extents[2]
    }

    /// Footprint `[x0, y0, x1, y1]` in f64.
    pub(crate) fn footprint(&self) -> [f64; 4] {
        let c = self.center.map(f64::from);
        let h = self.half_extents.map(f64::from);
        [c[0] - h[0], c[1] - h[1], c[0] + h[0], c[1] + h[1]]
    }

    /// Whether `(x, y)` is on the closed footprint, with [`EDGE_EPS`] slack.
    pub(crate) fn covers(&self, x: f64, y: f64) -> bool {
        let [x0, y0, x1, y1] = self.footprint();
        x >= x0 - EDGE_EPS && x <= x1 + EDGE_EPS && y >= y0 - EDGE_EPS && y <= y1 + EDGE_EPS
    }
}

/// The collision geometry of one tile, in tile-local coordinates.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum TileGeometry {
    /// Union of axis-aligned boxes (flat, stairs, boxes). Boxes may overlap; the surface is
    /// the highest top over each point. All share one bottom, at least
    /// [`super::BASE_DEPTH`] below the tile's lowest top, so there are no gaps or exposed
    /// undersides.
    Boxes(Vec<BoxShape>),
    /// Height field (rough, slopes); see the module docs for the vertex layout.
    HeightField {
        nx: usize,
        ny: usize,
        scale: f32,
        heights: Vec<f32>,
    },
}

impl TileGeometry {
    /// Exact surface height at a tile-local point, as the physics sees it.
    ///
    /// Boxes: the highest top among boxes whose closed footprint holds the point; `None` if
    /// no box does. Height field: the triangle surface, with the point clamped into the
    /// field's extent.
    pub fn height_at_local(&self, x: f32, y: f32) -> Option<f32> {
        self.height_at_local_f64(f64::from(x), f64::from(y))
            .map(|h| h as f32)
    }

    pub(crate) fn height_at_local_f64(&self, x: f64, y: f64) -> Option<f64> {
        match self {
            TileGeometry::Boxes(boxes) => boxes
                .iter()
                .filter(|b| b.covers(x, y))
                .map(|b| f64::from(b.top()))
                .reduce(f64::max),
            TileGeometry::HeightField {
                nx,
                ny,
                scale,
                heights,
            } => Some(HeightFieldView::new(*nx, *ny, *scale, heights)?.height_at(x, y)),
        }
    }

    /// Highest surface point over the closed local rectangle `[x0, y0, x1, y1]`; `None` when
    /// nothing of the tile lies there. Boxes count if their footprint (with [`EDGE_EPS`]
    /// slack) meets the rectangle; height-field triangles are clipped to it exactly.
    pub(crate) fn max_height_in_rect(&self, rect: [f64; 4]) -> Option<f64> {
        match self {
            TileGeometry::Boxes(boxes) => boxes
                .iter()
                .filter(|b| {
                    let [bx0, by0, bx1, by1] = b.footprint();
                    bx0 - EDGE_EPS <= rect[2]
                        && bx1 + EDGE_EPS >= rect[0]
                        && by0 - EDGE_EPS <= rect[3]
                        && by1 + EDGE_EPS >= rect[1]
                })
                .map(|b| f64::from(b.top()))
                .reduce(f64::max),
            TileGeometry::HeightField {
                nx,
                ny,
                scale,
                heights,
            } => HeightFieldView::new(*nx, *ny, *scale, heights)?.max_in_rect(rect),
        }
    }

    /// Lowest and highest surface z over the whole tile (box tops / height-field vertices).
    pub fn height_bounds(&self) -> Option<[f32; 2]> {
        let tops: Box<dyn Iterator<Item = f32> + '_> = match self {
            TileGeometry::Boxes(boxes) => Box::new(boxes.iter().map(BoxShape::top)),
            TileGeometry::HeightField { heights, .. } => Box::new(heights.iter().copied()),
        };
        tops.fold(None, |acc, h| match acc {
            None => Some([h, h]),
            Some([lo, hi]) => Some([lo.min(h), hi.max(h)]),
        })
    }
}

/// Borrowed height field with the query maths; `new` rejects inconsistent data instead of
/// panicking on an out-of-bounds index.
struct HeightFieldView<'a> {
    nx: usize,
    ny: usize,
    scale: f64,
    heights: &'a [f32],
}

impl<'a> HeightFieldView<'a> {
    fn new(nx: usize, ny: usize, scale: f32, heights: &'a [f32]) -> Option<Self> {
        (nx >= 2 && ny >= 2 && scale > 0.0 && heights.len() == nx * ny).then_some(Self {
            nx,
            ny,
            scale: f64::from(scale),
            heights,
        })
    }

    fn h(&self, ix: usize, iy: usize) -> f64 {
        f64::from(self.heights[ix + iy * self.nx])
    }

    /// Local x (or y) of vertex 0.
    fn x0(&self) -> f64 {
        -0.5 * (self.nx - 1) as f64 * self.scale
    }

    fn y0(&self) -> f64 {
        -0.5 * (self.ny - 1) as f64 * self.scale
    }

    /// Cell index and fraction along one axis, with clamping into the field.
    fn locate(coord: f64, origin: f64, scale: f64, n: usize) -> (usize, f64) {
        let f = ((coord - origin) / scale).clamp(0.0, (n - 1) as f64);
        // NaN clamps to NaN; `as usize` turns it into 0, which is harmless here.
        let i = (f.floor() as usize).min(n - 2);
        (i, f - i as f64)
    }

    fn height_at(&self, x: f64, y: f64) -> f64 {
        let (ix, u) = Self::locate(x, self.x0(), self.scale, self.nx);
        let (iy, v) = Self::locate(y, self.y0(), self.scale, self.ny);
        let h00 = self.h(ix, iy);
        let h10 = self.h(ix + 1, iy);
        let h01 = self.h(ix, iy + 1);
        let h11 = self.h(ix + 1, iy + 1);
        if u + v <= 1.0 {
            h00 + u * (h10 - h00) + v * (h01 - h00)
        } else {
            h11 + (1.0 - u) * (h01 - h11) + (1.0 - v) * (h10 - h11)
        }
    }

    /// The two triangles of cell `(ix, iy)` as local 3-D points.
    fn cell_triangles(&self, ix: usize, iy: usize) -> [[[f64; 3]; 3]; 2] {
        let (x0, y0, s) = (self.x0(), self.y0(), self.scale);
        let p = |i: usize, j: usize| [x0 + i as f64 * s, y0 + j as f64 * s, self.h(i, j)];
        let (p00, p10, p01, p11) = (p(ix, iy), p(ix + 1, iy), p(ix, iy + 1), p(ix + 1, iy + 1));
        [[p00, p10, p01], [p10, p11, p01]]
    }

    fn max_in_rect(&self, rect: [f64; 4]) -> Option<f64> {
        let (x0, y0, s) = (self.x0(), self.y0(), self.scale);
        let (x1, y1) = (-x0, -y0);
        // Clip the query to the field; a rectangle that misses it entirely has no surface.
        let r = [
            rect[0].max(x0),
            rect[1].max(y0),
            rect[2].min(x1),
            rect[3].min(y1),
        ];
        if !(r[0] <= r[2] && r[1] <= r[3]) {
            return None;
        }
        let cells = |lo: f64, hi: f64, origin: f64, n: usize| {
            let a = ((lo - origin) / s).floor() as isize - 1;
            let b = ((hi - origin) / s).floor() as isize + 1;
            let last = n as isize - 2;
            (a.clamp(0, last) as usize, b.clamp(0, last) as usize)
        };
        let (ix_lo, ix_hi) = cells(r[0], r[2], x0, self.nx);
        let (iy_lo, iy_hi) = cells(r[1], r[3], y0, self.ny);
        let mut best: Option<f64> = None;
        for iy in iy_lo..=iy_hi {
            for ix in ix_lo..=ix_hi {
                for tri in self.cell_triangles(ix, iy) {
                    if let Some(m) = clipped_max_z(&tri, r) {
                        best = Some(best.map_or(m, |b| b.max(m)));
                    }
                }
            }
        }
        best
    }
}

/// Highest z of a 3-D triangle restricted to the closed xy rectangle `[x0, y0, x1, y1]`,
/// or `None` if they do not meet.
///
/// z is linear over the triangle, so its maximum over the convex polygon
/// triangle ∩ rectangle is at one of that polygon's vertices; Sutherland–Hodgman clipping
/// produces exactly those vertices (with interpolated z).
pub(crate) fn clipped_max_z(tri: &[[f64; 3]; 3], rect: [f64; 4]) -> Option<f64> {
    // A triangle clipped by four half-planes has at most 3 + 4 vertices; fixed buffers keep
    // this allocation-free, as it runs for every triangle under every coarse patch.
    const CAP: usize = 8;
    let mut poly = [[0.0f64; 3]; CAP];
    poly[..3].copy_from_slice(tri);
    let mut len = 3;
    // (axis, bound, keep points with coordinate >= bound)
    let planes = [
        (0, rect[0], true),
        (0, rect[2], false),
        (1, rect[1], true),
        (1, rect[3], false),
    ];
    for (axis, bound, keep_ge) in planes {
        let inside = |p: &[f64; 3]| {
            if keep_ge {
                p[axis] >= bound
            } else {
                p[axis] <= bound
            }
        };
        let mut out = [[0.0f64; 3]; CAP];
        let mut out_len = 0;
        for i in 0..len {
            let a = poly[i];
            let b = poly[(i + 1) % len];
            let (ina, inb) = (inside(&a), inside(&b));
            if ina && out_len < CAP {
                out[out_len] = a;
                out_len += 1;
            }
            if ina != inb && out_len < CAP {
                let t = (bound - a[axis]) / (b[axis] - a[axis]);
                let mut p = [0.0; 3];
                for k in 0..3 {
                    p[k] = a[k] + t * (b[k] - a[k]);
                }
                p[axis] = bound;
                out[out_len] = p;
                out_len += 1;
            }
        }
        poly = out;
        len = out_len;
        if len == 0 {
            return None;
        }
    }
    poly[..len].iter().map(|p| p[2]).reduce(f64::max)
}
