//! Static ground colliders for one env's world: its terrain tile (in tile-local coordinates)
//! plus a flat band around it, so a robot that wanders off its tile steps onto level ground
//! (every tile's outer edge is at z = 0) instead of falling out of the world.

use rapier3d::prelude::*;

use crate::terrain::{BoxShape, TileGeometry};

/// Width of the flat band around the tile [m].
const BORDER: f32 = 20.0;
/// Depth of the border slab below z = 0 [m].
const BORDER_DEPTH: f32 = 1.0;

/// A flat tile `size` metres wide with its top at z = 0.
pub fn flat_tile(size: f32) -> TileGeometry {
    let h = size / 2.0;
    TileGeometry::Boxes(vec![BoxShape {
        center: [0.0, 0.0, -BORDER_DEPTH / 2.0],
        half_extents: [h, h, BORDER_DEPTH / 2.0],
    }])
}

/// Half extents of the tile's footprint.
fn footprint(tile: &TileGeometry) -> [f32; 2] {
    match tile {
        TileGeometry::Boxes(boxes) => boxes.iter().fold([0.0f32; 2], |m, b| {
            [0, 1].map(|a| m[a].max(b.center[a].abs() + b.half_extents[a]))
        }),
        TileGeometry::HeightField { nx, ny, scale, .. } => [
            (*nx as f32 - 1.0) * scale / 2.0,
            (*ny as f32 - 1.0) * scale / 2.0,
        ],
    }
}

pub(crate) fn insert_ground(
    world: &mut PhysicsWorld,
    tile: &TileGeometry,
    groups: InteractionGroups,
    friction: f32,
    user_data: u128,
) -> Vec<ColliderHandle> {
    let material = |b: ColliderBuilder| {
        b.friction(friction)
            .restitution(0.0)
            .friction_combine_rule(CoefficientCombineRule::Multiply)
            .collision_groups(groups)
            .user_data(user_data)
    };
    let mut handles = Vec::new();
    let cuboid =
        |world: &mut PhysicsWorld, handles: &mut Vec<ColliderHandle>, c: [f32; 3], h: [f32; 3]| {
            let col = material(ColliderBuilder::cuboid(h[0], h[1], h[2]))
                .translation(Vector::new(c[0], c[1], c[2]));
            handles.push(world.insert_collider(col, None));
        };
    match tile {
        TileGeometry::Boxes(boxes) => {
            for b in boxes {
                cuboid(world, &mut handles, b.center, b.half_extents);
            }
        }
        TileGeometry::HeightField {
            nx,
            ny,
            scale,
            heights,
        } => {
            // Mapping documented in `terrain::geometry`: parry's height field is y-up with
            // rows along its z; the (x, y, z) → (y, z, x) rotation keeps the triangle split
            // that `TileGeometry::height_at_local` assumes.
            let data = rapier3d::parry::utils::Array2::new(*nx, *ny, heights.clone());
            let scale = Vector::new((*ny as f32 - 1.0) * scale, 1.0, (*nx as f32 - 1.0) * scale);
            let rot = Rotation::from_xyzw(0.5, 0.5, 0.5, 0.5);
            let col = material(ColliderBuilder::heightfield(data, scale))
                .position(Pose::from_parts(Vector::ZERO, rot));
            handles.push(world.insert_collider(col, None));
        }
    }
    // The flat band: four slabs framing the tile, tops at z = 0.
    let [hx, hy] = footprint(tile);
    let z = -BORDER_DEPTH / 2.0;
    let (bx, bz) = (hx + BORDER, BORDER_DEPTH / 2.0);
    cuboid(
        world,
        &mut handles,
        [0.0, hy + BORDER / 2.0, z],
        [bx, BORDER / 2.0, bz],
    );
    cuboid(
        world,
        &mut handles,
        [0.0, -hy - BORDER / 2.0, z],
        [bx, BORDER / 2.0, bz],
    );
    cuboid(
        world,
        &mut handles,
        [hx + BORDER / 2.0, 0.0, z],
        [BORDER / 2.0, hy, bz],
    );
    cuboid(
        world,
        &mut handles,
        [-hx - BORDER / 2.0, 0.0, z],
        [BORDER / 2.0, hy, bz],
    );
    handles
}
