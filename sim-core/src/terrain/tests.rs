//! Terrain tests: coarse map vs brute force, stairs geometry, difficulty mapping, config
//! validation, determinism, column allocation, and a cross-check of the height-field layout
//! against parry's own `HeightField`.

use std::collections::BTreeMap;
use std::sync::OnceLock;

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::*;

/// 2 levels × 7 columns, one column per kind, 4 m tiles (parameters shrunk to fit).
fn small_config() -> TerrainConfig {
    let mut c = TerrainConfig {
        tile_size: [4.0, 4.0],
        num_rows: 2,
        num_cols: 7,
        sub_terrains: TerrainKind::ALL
            .iter()
            .map(|&kind| SubTerrain {
                kind,
                proportion: 1.0,
            })
            .collect(),
        seed: 42,
        ..TerrainConfig::default()
    };
    c.stairs.platform_width = 1.0;
    c.stairs.border_width = 0.5;
    c.boxes.platform_width = 1.0;
    c.slope.platform_width = 1.0;
    c
}

fn small_terrain() -> &'static Terrain {
    static T: OnceLock<Terrain> = OnceLock::new();
    T.get_or_init(|| Terrain::generate(&small_config()).expect("small config is valid"))
}

fn default_terrain() -> &'static Terrain {
    static T: OnceLock<Terrain> = OnceLock::new();
    T.get_or_init(|| Terrain::generate(&TerrainConfig::default()).expect("default is valid"))
}

/// World height at a tile-local point of `tile`.
fn local_height(t: &Terrain, tile: &Tile, x: f64, y: f64) -> f32 {
    t.height_at(
        (f64::from(tile.center[0]) + x) as f32,
        (f64::from(tile.center[1]) + y) as f32,
    )
}

fn boxes_of(tile: &Tile) -> &[BoxShape] {
    match &tile.geometry {
        TileGeometry::Boxes(b) => b,
        TileGeometry::HeightField { .. } => panic!("{:?} tile is not made of boxes", tile.kind),
    }
}

#[test]
fn coarse_map_matches_brute_force_scan_for_every_kind() {
    assert_coarse_matches_brute_force(small_terrain());
}

/// Height-field vertices (0.125 m) off the patch lattice (0.2 m): patch maxima then sit on
/// triangle edges crossing patch borders, which only exact clipping finds.
#[test]
fn coarse_map_matches_brute_force_scan_off_lattice() {
    let c = TerrainConfig {
        horizontal_scale: 0.125,
        vertical_scale: 0.0,
        ..small_config()
    };
    assert_coarse_matches_brute_force(&Terrain::generate(&c).unwrap());
}

/// Scans 9 × 9 points per patch (edges included) with `height_at` and compares with the map.
/// The sample lattice (patch / 8) holds every vertex of triangle ∩ patch for the configs
/// used here, so the scan is exact and the map must match it, not just bound it.
fn assert_coarse_matches_brute_force(t: &Terrain) {
    let kinds: Vec<_> = (0..7).map(|c| t.tile(0, c).kind).collect();
    assert_eq!(kinds, TerrainKind::ALL.to_vec());
    let m = t.coarse();
    assert_eq!(m.dims(), (40, 140));
    let p = f64::from(m.patch_size());
    let o = m.origin().map(f64::from);
    let k = 8; // 9 × 9 samples per patch, patch edges included
    let mut worst: BTreeMap<TerrainKind, f32> = BTreeMap::new();
    let (nx, ny) = m.dims();
    for j in 0..ny {
        for i in 0..nx {
            let (x0, y0) = (o[0] + i as f64 * p, o[1] + j as f64 * p);
            let mut brute = f32::NEG_INFINITY;
            for a in 0..=k {
                for b in 0..=k {
                    let x = x0 + a as f64 * p / k as f64;
                    let y = y0 + b as f64 * p / k as f64;
                    brute = brute.max(t.height_at(x as f32, y as f32));
                }
            }
            let (cx, cy) = ((x0 + 0.5 * p) as f32, (y0 + 0.5 * p) as f32);
            let coarse = m.max_height_at(cx, cy);
            let (r, c) = t.tile_at(cx, cy).expect("patch centre is on the grid");
            let kind = t.tile(r, c).kind;
            let err = (coarse - brute).abs();
            assert!(
                err <= 1e-4,
                "patch ({i}, {j}) on {kind:?}: coarse {coarse} vs brute force {brute}"
            );
            let w = worst.entry(kind).or_insert(0.0);
            *w = w.max(err);
        }
    }
    assert_eq!(worst.len(), 7, "every kind was scanned");
}

#[test]
fn coarse_map_is_never_below_exact_height() {
    let off_lattice = Terrain::generate(&TerrainConfig {
        horizontal_scale: 0.125,
        coarse_patch_size: 0.3,
        ..small_config()
    })
    .unwrap();
    for t in [small_terrain(), &off_lattice] {
        assert_never_below(t);
    }
}

/// Random points anywhere (on and off the grid): the map bounds the exact height.
fn assert_never_below(t: &Terrain) {
    let [x0, y0, x1, y1] = t.extent();
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    for _ in 0..100_000 {
        // Include points off the grid, which clamp to the edge patches.
        let x = rng.random_range(x0 - 1.0..x1 + 1.0);
        let y = rng.random_range(y0 - 1.0..y1 + 1.0);
        let (h, m) = (t.height_at(x, y), t.max_height_near(x, y));
        assert!(m >= h - 1e-6, "({x}, {y}): coarse {m} below exact {h}");
    }
}

#[test]
fn coarse_map_reports_the_highest_point_of_a_patch() {
    // A patch straddling a riser must report the upper step even when queried on the lower.
    let t = small_terrain();
    let tile = t.tile(1, 3);
    assert_eq!(tile.kind, TerrainKind::StairsUp);
    let TileParams::Stairs { step_height, .. } = tile.params else {
        panic!("stairs params expected");
    };
    // First riser at local x = -1.5 (border 0.5 from the -2.0 edge), inside patch [-1.6, -1.4].
    let (x, y) = (tile.center[0] - 1.55, tile.center[1]);
    assert!(t.height_at(x, y).abs() < 1e-6);
    assert!((t.max_height_near(x, y) - step_height).abs() < 1e-5);
}

#[test]
fn stairs_step_by_the_configured_height() {
    let mut c = TerrainConfig {
        num_cols: 2,
        sub_terrains: vec![
            SubTerrain {
                kind: TerrainKind::StairsUp,
                proportion: 1.0,
            },
            SubTerrain {
                kind: TerrainKind::StairsDown,
                proportion: 1.0,
            },
        ],
        ..TerrainConfig::default()
    };
    c.seed = 3;
    let t = Terrain::generate(&c).unwrap();
    // Defaults: (8 - 2·1.0 - 3.0) / (2·0.3) = 5 rings, so a 3.0 m centre platform.
    let expected_rings = 5;
    for tile in t.tiles() {
        let sign = match tile.kind {
            TerrainKind::StairsUp => 1.0,
            TerrainKind::StairsDown => -1.0,
            k => panic!("unexpected kind {k:?}"),
        };
        let TileParams::Stairs {
            step_height,
            num_steps,
            platform_size,
        } = tile.params
        else {
            panic!("stairs params expected");
        };
        let h = step_height;
        let want_h = 0.05 + tile.difficulty * (0.23 - 0.05);
        assert!((h - want_h).abs() < 1e-5, "step height {h} vs {want_h}");
        assert_eq!(num_steps, expected_rings);
        assert!((platform_size[0] - 3.0).abs() < 1e-5 && (platform_size[1] - 3.0).abs() < 1e-5);

        // Walk from the tile edge to the centre along local y = 0.
        let mut prev = local_height(&t, tile, -3.995, 0.0);
        assert!(prev.abs() < 1e-6, "border band at z = 0");
        let mut risers = Vec::new();
        let mut x = -3.995;
        while x <= 0.0 {
            let z = local_height(&t, tile, x, 0.0);
            if (z - prev).abs() > 1e-6 {
                assert!(
                    (z - prev - sign * h).abs() < 1e-5,
                    "{:?}: step of {} at x = {x}, expected {}",
                    tile.kind,
                    z - prev,
                    sign * h
                );
                risers.push(x);
            }
            prev = z;
            x += 0.01;
        }
        assert_eq!(risers.len(), expected_rings + 1, "risers at {risers:?}");
        // Risers sit at the border (-3.0) and then every tread width (0.3 m).
        for (k, rx) in risers.iter().enumerate() {
            let want = -3.0 + 0.3 * k as f64;
            assert!(
                (rx - want).abs() <= 0.011,
                "riser {k} at {rx}, expected {want}"
            );
        }
        let centre = local_height(&t, tile, 0.0, 0.0);
        assert!((centre - sign * (expected_rings + 1) as f32 * h).abs() < 1e-5);
        assert_eq!(tile.origin[2], centre);

        // The centre platform is the extreme of the whole tile.
        let [lo, hi] = tile.geometry.height_bounds().unwrap();
        if sign > 0.0 {
            assert_eq!(hi, centre);
            assert!(lo.abs() < 1e-6);
        } else {
            assert_eq!(lo, centre);
            assert!(hi.abs() < 1e-6);
        }
        // 4 border boxes + 4 per ring + the centre.
        assert_eq!(boxes_of(tile).len(), 4 + 4 * expected_rings + 1);
    }
}

#[test]
fn stair_boxes_reach_a_common_base() {
    let t = small_terrain();
    for tile in t.tiles().iter().filter(|t| !t.kind.uses_height_field()) {
        let boxes = boxes_of(tile);
        let lowest_top = boxes
            .iter()
            .map(BoxShape::top)
            .fold(f32::INFINITY, f32::min);
        let bottom = match tile.params {
            // Columns may sit anywhere in ±g, so the base is below -g.
            TileParams::Boxes { grid_height, .. } => -grid_height - BASE_DEPTH as f32,
            _ => lowest_top - BASE_DEPTH as f32,
        };
        for b in boxes {
            assert!((b.bottom() - bottom).abs() < 1e-5, "{:?}: {b:?}", tile.kind);
            assert!(b.half_extents.iter().all(|&e| e > 0.0));
        }
    }
}

#[test]
fn difficulty_grows_from_first_to_last_row() {
    let t = default_terrain();
    let last = t.num_levels() - 1;
    for tile in t.tiles() {
        let lo = tile.level as f32 / t.num_levels() as f32;
        let hi = (tile.level + 1) as f32 / t.num_levels() as f32;
        assert!(tile.difficulty >= lo && tile.difficulty < hi);
    }
    for col in 0..t.num_cols() {
        let (easy, hard) = (t.tile(0, col), t.tile(last, col));
        match (easy.params, hard.params) {
            (
                TileParams::Stairs { step_height: a, .. },
                TileParams::Stairs { step_height: b, .. },
            ) => {
                assert!(a < b, "step height {a} !< {b}");
                assert!(easy.origin[2].abs() < hard.origin[2].abs());
            }
            (
                TileParams::Boxes { grid_height: a, .. },
                TileParams::Boxes { grid_height: b, .. },
            ) => {
                assert!(a < b, "grid height {a} !< {b}");
                // Platform top is +g; columns stay within ±g and the hardest reach higher.
                assert!((easy.origin[2] - a).abs() < 1e-6 && (hard.origin[2] - b).abs() < 1e-6);
                let column_max = |tile: &Tile, g: f32| {
                    boxes_of(tile)
                        .iter()
                        .map(BoxShape::top)
                        .inspect(|&z| assert!(z.abs() <= g + 1e-6))
                        .filter(|&z| z != g && z != 0.0)
                        .fold(f32::NEG_INFINITY, f32::max)
                };
                assert!(column_max(easy, a) < column_max(hard, b));
            }
            (TileParams::Slope { slope: a, .. }, TileParams::Slope { slope: b, .. }) => {
                assert!(a.abs() < b.abs(), "slope {a} vs {b}");
                assert!(easy.origin[2].abs() < hard.origin[2].abs());
                assert!(a.signum() * b.signum() >= 0.0);
            }
            (TileParams::RandomRough { .. }, TileParams::RandomRough { .. }) => {
                // Upstream's random_uniform_terrain ignores difficulty.
                assert_eq!(easy.params, hard.params);
            }
            (TileParams::Flat, TileParams::Flat) => {}
            other => panic!("column {col} mixes kinds: {other:?}"),
        }
    }
    // Slopes actually slope: the hardest slope-up centre is 0.4 · 3.75 · (1 - 1/3.75)² ≈ 0.8 m.
    let up = (0..t.num_cols())
        .find(|&c| t.tile(0, c).kind == TerrainKind::SlopeUp)
        .unwrap();
    let TileParams::Slope {
        slope,
        platform_height,
    } = t.tile(last, up).params
    else {
        panic!()
    };
    let want = slope * 3.75 * (1.0 - 1.0 / 3.75f32).powi(2);
    assert!(
        (platform_height - want).abs() <= 0.003,
        "{platform_height} vs {want}"
    );
}

#[test]
fn slope_rises_at_the_configured_rate() {
    let t = default_terrain();
    let last = t.num_levels() - 1;
    for kind in [TerrainKind::SlopeUp, TerrainKind::SlopeDown] {
        let col = (0..t.num_cols())
            .find(|&c| t.tile(0, c).kind == kind)
            .unwrap();
        let tile = t.tile(last, col);
        let TileParams::Slope { slope, .. } = tile.params else {
            panic!()
        };
        // Along the axis, between the border and the platform, dz/dx = slope (± rounding).
        let (z1, z2) = (
            local_height(t, tile, -3.0, 0.0),
            local_height(t, tile, -2.0, 0.0),
        );
        assert!(
            ((z2 - z1) - slope).abs() <= 0.006,
            "{kind:?}: {z1} → {z2}, slope {slope}"
        );
    }
}

#[test]
fn tiles_meet_at_the_border_level() {
    let t = small_terrain();
    for tile in t.tiles() {
        for s in 0..=40 {
            let a = -2.0 + 0.1 * s as f64;
            for (x, y) in [(a, -1.999), (a, 1.999), (-1.999, a), (1.999, a)] {
                let z = local_height(t, tile, x, y);
                assert!(z.abs() < 1e-6, "{:?} edge at ({x}, {y}) is {z}", tile.kind);
            }
        }
    }
    // Off the grid: the border band.
    let [x0, y0, _, _] = t.extent();
    assert_eq!(t.height_at(x0 - 5.0, y0 - 5.0), 0.0);
    assert_eq!(t.border_boxes().len(), 4);
    for b in t.border_boxes() {
        assert!(b.top().abs() < 1e-6);
    }
}

#[test]
fn height_field_triangles_split_along_the_anti_diagonal() {
    // 2 × 2 vertices, 1 m apart, only vertex (0, 0) raised.
    let g = TileGeometry::HeightField {
        nx: 2,
        ny: 2,
        scale: 1.0,
        heights: vec![1.0, 0.0, 0.0, 0.0],
    };
    // Cell fractions (u, v) = (x + 0.5, y + 0.5).
    let h = |u: f32, v: f32| g.height_at_local(u - 0.5, v - 0.5).unwrap();
    assert!((h(0.25, 0.25) - 0.5).abs() < 1e-6); // triangle (00, 10, 01)
    assert!(h(0.75, 0.75).abs() < 1e-6); // triangle (10, 11, 01): vertex 00 has no say
    assert!((h(0.0, 0.0) - 1.0).abs() < 1e-6);
    assert!((h(0.5, 0.0) - 0.5).abs() < 1e-6);
    // Inconsistent data is reported as "no surface", not a panic.
    let broken = TileGeometry::HeightField {
        nx: 3,
        ny: 3,
        scale: 1.0,
        heights: vec![0.0; 4],
    };
    assert_eq!(broken.height_at_local(0.0, 0.0), None);
}

/// The documented mapping onto parry's `HeightField` gives the same surface as `height_at`.
#[test]
fn height_field_layout_matches_parry() {
    use rapier3d::parry::math::{Pose, Rotation, Vector};
    use rapier3d::parry::query::{Ray, RayCast};
    use rapier3d::parry::shape::HeightField;
    use rapier3d::parry::utils::Array2;

    let t = small_terrain();
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    let mut checked = 0;
    for tile in t.tiles() {
        let TileGeometry::HeightField {
            nx,
            ny,
            scale,
            heights,
        } = &tile.geometry
        else {
            continue;
        };
        let shape = HeightField::new(
            Array2::new(*nx, *ny, heights.clone()),
            Vector::new((ny - 1) as f32 * scale, 1.0, (nx - 1) as f32 * scale),
        );
        let pose = Pose::from_parts(
            Vector::new(tile.center[0], tile.center[1], 0.0),
            Rotation::from_xyzw(0.5, 0.5, 0.5, 0.5),
        );
        for _ in 0..2000 {
            let x = tile.center[0] + rng.random_range(-1.99..1.99);
            let y = tile.center[1] + rng.random_range(-1.99..1.99);
            // Slightly tilted: parry can miss an exactly vertical ray that grazes a vertex
            // line (its cell walk has no direction to step in). Compare at the hit point.
            let dir = Vector::new(1e-3, 2e-3, -1.0);
            let ray = Ray::new(Vector::new(x, y, 2.0), dir);
            let toi = shape
                .cast_ray(&pose, &ray, 100.0, true)
                .expect("ray hits the height field");
            let hit = ray.origin + dir * toi;
            let ours = t.height_at(hit.x, hit.y);
            assert!(
                (hit.z - ours).abs() < 1e-4,
                "{:?} at ({}, {}): parry {} vs height_at {ours}",
                tile.kind,
                hit.x,
                hit.y,
                hit.z
            );
            checked += 1;
        }
    }
    assert_eq!(checked, 3 * 2 * 2000, "rough + two slopes on two levels");
}

#[test]
fn validation_names_the_bad_field() {
    type Mutation = Box<dyn Fn(&mut TerrainConfig)>;
    let cases: Vec<(&str, Mutation)> = vec![
        ("tile_size", Box::new(|c| c.tile_size = [-8.0, 8.0])),
        ("tile_size", Box::new(|c| c.tile_size = [8.05, 8.0])),
        ("num_rows", Box::new(|c| c.num_rows = 0)),
        ("num_cols", Box::new(|c| c.num_cols = 0)),
        (
            "horizontal_scale",
            Box::new(|c| c.horizontal_scale = f32::NAN),
        ),
        ("vertical_scale", Box::new(|c| c.vertical_scale = -0.1)),
        ("border_width", Box::new(|c| c.border_width = f32::INFINITY)),
        ("coarse_patch_size", Box::new(|c| c.coarse_patch_size = 0.0)),
        (
            "coarse_patch_size",
            Box::new(|c| c.coarse_patch_size = 1e-6),
        ),
        (
            "difficulty_range",
            Box::new(|c| c.difficulty_range = [0.8, 0.2]),
        ),
        (
            "difficulty_range",
            Box::new(|c| c.difficulty_range = [0.0, 1.5]),
        ),
        ("sub_terrains", Box::new(|c| c.sub_terrains.clear())),
        (
            "sub_terrains",
            Box::new(|c| c.sub_terrains.iter_mut().for_each(|s| s.proportion = 0.0)),
        ),
        (
            "sub_terrains[1].proportion",
            Box::new(|c| c.sub_terrains[1].proportion = -1.0),
        ),
        (
            "sub_terrains[2].proportion",
            Box::new(|c| c.sub_terrains[2].proportion = f32::NAN),
        ),
        ("stairs.step_width", Box::new(|c| c.stairs.step_width = 0.0)),
        (
            "stairs.step_height_range",
            Box::new(|c| c.stairs.step_height_range = [0.2, 0.1]),
        ),
        (
            "stairs.border_width",
            Box::new(|c| c.stairs.border_width = 4.0),
        ),
        (
            "stairs.platform_width",
            Box::new(|c| c.stairs.platform_width = 7.0),
        ),
        ("boxes.grid_width", Box::new(|c| c.boxes.grid_width = -0.45)),
        (
            "boxes.grid_height_range",
            Box::new(|c| c.boxes.grid_height_range = [f32::NAN, 0.2]),
        ),
        (
            "boxes.platform_width",
            Box::new(|c| c.boxes.platform_width = 9.0),
        ),
        ("rough.noise_step", Box::new(|c| c.rough.noise_step = 0.0)),
        (
            "rough.noise_range",
            Box::new(|c| c.rough.noise_range = [0.1, 0.0]),
        ),
        (
            "rough.border_width",
            Box::new(|c| c.rough.border_width = 5.0),
        ),
        (
            "slope.slope_range",
            Box::new(|c| c.slope.slope_range = [-0.1, 0.4]),
        ),
        (
            "slope.platform_width",
            Box::new(|c| c.slope.platform_width = 7.9),
        ),
    ];
    assert!(TerrainConfig::default().validate().is_ok());
    for (field, mutate) in cases {
        let mut c = TerrainConfig::default();
        mutate(&mut c);
        let err = c.validate().expect_err(field);
        assert_eq!(err.field, field, "{err}");
        assert!(err.to_string().contains(field), "{err}");
        // Generation refuses the same config with the same error instead of panicking.
        assert_eq!(Terrain::generate(&c).unwrap_err(), err);
    }
    // Fit checks only apply to kinds in use.
    let mut c = TerrainConfig::default();
    c.stairs.platform_width = 7.0;
    for s in &mut c.sub_terrains {
        if matches!(s.kind, TerrainKind::StairsUp | TerrainKind::StairsDown) {
            s.proportion = 0.0;
        }
    }
    assert!(c.validate().is_ok());
}

#[test]
fn same_seed_same_terrain_different_seed_different_rough() {
    let a = default_terrain();
    let b = Terrain::generate(&TerrainConfig::default()).unwrap();
    assert_eq!(*a, b);

    let rough_heights = |t: &Terrain| -> Vec<f32> {
        t.tiles()
            .iter()
            .filter(|t| t.kind == TerrainKind::RandomRough)
            .flat_map(|t| match &t.geometry {
                TileGeometry::HeightField { heights, .. } => heights.clone(),
                TileGeometry::Boxes(_) => unreachable!(),
            })
            .collect()
    };
    let c = Terrain::generate(&TerrainConfig {
        seed: 1,
        ..TerrainConfig::default()
    })
    .unwrap();
    let (ha, hc) = (rough_heights(a), rough_heights(&c));
    assert_eq!(ha.len(), hc.len());
    let differing = ha.iter().zip(&hc).filter(|(x, y)| x != y).count();
    assert!(
        differing > ha.len() / 2,
        "only {differing} of {} differ",
        ha.len()
    );

    // Tiles use independent streams: two rough tiles of one terrain differ too.
    let r0 = a.tile(0, 2);
    let r1 = a.tile(1, 2);
    assert_eq!(r0.kind, TerrainKind::RandomRough);
    assert_ne!(r0.geometry, r1.geometry);
}

#[test]
fn rough_heights_use_the_configured_levels() {
    let t = default_terrain();
    let levels = [0.0, 0.02, 0.04, 0.06, 0.08, 0.10];
    let mut seen = [false; 6];
    for tile in t
        .tiles()
        .iter()
        .filter(|t| t.kind == TerrainKind::RandomRough)
    {
        let TileGeometry::HeightField {
            nx, ny, heights, ..
        } = &tile.geometry
        else {
            panic!()
        };
        assert_eq!((*nx, *ny), (81, 81));
        for (i, h) in heights.iter().enumerate() {
            let k = levels
                .iter()
                .position(|l| (l - h).abs() < 1e-6)
                .unwrap_or_else(|| panic!("height {h} is not a level"));
            seen[k] = true;
            // Vertices within the 0.25 m border (3 per side at 0.1 m) stay at 0.
            let (ix, iy) = (i % nx, i / nx);
            let edge = ix.min(nx - 1 - ix).min(iy).min(ny - 1 - iy);
            assert_eq!(edge <= 2, k == 0, "vertex ({ix}, {iy}) = {h}");
        }
    }
    assert!(seen.iter().all(|&s| s), "every level appears: {seen:?}");
}

#[test]
fn columns_follow_the_proportions() {
    let c = TerrainConfig::default();
    let kinds = c.column_kinds().unwrap();
    assert_eq!(kinds.len(), 20);
    let count = |k| kinds.iter().filter(|&&x| x == k).count();
    use TerrainKind::*;
    let want = [
        (Flat, 2),
        (RandomRough, 4),
        (Boxes, 4),
        (StairsUp, 4),
        (StairsDown, 4),
        (SlopeUp, 1),
        (SlopeDown, 1),
    ];
    for (k, n) in want {
        assert_eq!(count(k), n, "{k:?} in {kinds:?}");
    }
    // Contiguous, in list order, like upstream's cumulative allocation.
    let mut sorted = kinds.clone();
    sorted.sort();
    assert_eq!(kinds, sorted);
    // Unnormalised weights give the same allocation; zero-weight kinds get no column.
    let mut scaled = c.clone();
    scaled
        .sub_terrains
        .iter_mut()
        .for_each(|s| s.proportion *= 7.0);
    assert_eq!(scaled.column_kinds().unwrap(), kinds);
    let mut zero = c.clone();
    zero.sub_terrains[0].proportion = 0.0;
    assert!(!zero.column_kinds().unwrap().contains(&Flat));
    let total: f32 = c.normalized_proportions().iter().map(|p| p.1).sum();
    assert!((total - 1.0).abs() < 1e-6);
    // And the generated terrain uses them.
    let t = default_terrain();
    for (col, &k) in kinds.iter().enumerate() {
        for level in 0..t.num_levels() {
            assert_eq!(t.tile(level, col).kind, k);
        }
    }
}

#[test]
fn tile_index_origin_and_layout() {
    let t = default_terrain();
    assert_eq!(t.tiles().len(), 200);
    assert_eq!(t.extent(), [-40.0, -80.0, 40.0, 80.0]);
    assert_eq!(t.tile_index(3, 7), 3 * 20 + 7);
    assert_eq!(
        t.tile_index(99, 99),
        t.tile_index(9, 19),
        "out of range clamps"
    );
    let tile = t.tile(3, 7);
    assert_eq!((tile.level, tile.col), (3, 7));
    assert_eq!(tile.center, [-40.0 + 3.5 * 8.0, -80.0 + 7.5 * 8.0]);
    let o = t.tile_origin(3, 7);
    assert_eq!(o, [tile.center[0], tile.center[1], t.height_at(o[0], o[1])]);
    assert_eq!(t.tile_at(o[0], o[1]), Some((3, 7)));
    assert_eq!(t.tile_at(41.0, 0.0), None);
    // Stairs-up spawn is on the centre platform at (n + 1) · h.
    let col = (0..20)
        .find(|&c| t.tile(0, c).kind == TerrainKind::StairsUp)
        .unwrap();
    let s = t.tile(5, col);
    let TileParams::Stairs {
        step_height,
        num_steps,
        ..
    } = s.params
    else {
        panic!()
    };
    assert!((s.origin[2] - (num_steps + 1) as f32 * step_height).abs() < 1e-5);
    assert_eq!(t.coarse().dims(), (400, 800));
}

#[test]
fn config_round_trips_through_toml() {
    let c = TerrainConfig::default();
    let text = toml::to_string(&c).unwrap();
    assert!(text.contains("kind = \"random_rough\""), "{text}");
    assert!(text.contains("kind = \"stairs_down\""), "{text}");
    assert_eq!(TerrainConfig::from_toml_str(&text).unwrap(), c);

    let partial = TerrainConfig::from_toml_str("seed = 7\n[stairs]\nstep_width = 0.35\n").unwrap();
    assert_eq!(partial.seed, 7);
    assert_eq!(partial.stairs.step_width, 0.35);
    assert_eq!(partial.stairs.platform_width, 3.0);
    assert_eq!(partial.num_cols, 20);

    let mix = "[[sub_terrains]]\nkind = \"slope_up\"\nproportion = 1.0\n";
    let only_slopes = TerrainConfig::from_toml_str(mix).unwrap();
    assert_eq!(
        only_slopes.column_kinds().unwrap(),
        vec![TerrainKind::SlopeUp; 20]
    );

    assert!(matches!(
        TerrainConfig::from_toml_str("[[sub_terrains]]\nkind = \"lava\"\nproportion = 1.0\n"),
        Err(TerrainError::Toml(_))
    ));
    match TerrainConfig::from_toml_str("tile_size = [0.0, 8.0]\n") {
        Err(TerrainError::Config(e)) => assert_eq!(e.field, "tile_size"),
        other => panic!("expected a config error, got {other:?}"),
    }
}
