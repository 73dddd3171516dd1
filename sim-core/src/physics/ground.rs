//! Static ground colliders for one env's world.

use rapier3d::prelude::*;

use super::convert::vec_to_glam;

/// Terrain as the physics sees it, in the env's local frame (z up).
#[derive(Clone, Debug)]
pub enum Ground {
    /// Axis-aligned boxes: (centre, half extents).
    Boxes(Vec<([f32; 3], [f32; 3])>),
    /// A height field of `nx × ny` vertices spaced `spacing` apart, centred on the origin;
    /// `heights[iy * nx + ix]` is the height of the vertex at
    /// x = (ix − (nx−1)/2)·spacing, y = (iy − (ny−1)/2)·spacing.
    HeightField {
        nx: usize,
        ny: usize,
        spacing: f32,
        heights: Vec<f32>,
    },
}

impl Ground {
    /// An infinite-looking flat floor with its top at z = 0.
    pub fn flat() -> Self {
        Ground::Boxes(vec![([0.0, 0.0, -0.5], [50.0, 50.0, 0.5])])
    }
}

pub(crate) fn insert_ground(
    world: &mut PhysicsWorld,
    ground: &Ground,
    groups: InteractionGroups,
    friction: f32,
) -> Vec<ColliderHandle> {
    let material = |b: ColliderBuilder| {
        b.friction(friction)
            .restitution(0.0)
            .friction_combine_rule(CoefficientCombineRule::Multiply)
            .collision_groups(groups)
            .user_data(u128::MAX)
    };
    match ground {
        Ground::Boxes(boxes) => boxes
            .iter()
            .map(|(c, h)| {
                let col = material(ColliderBuilder::cuboid(h[0], h[1], h[2]))
                    .translation(Vector::new(c[0], c[1], c[2]));
                world.insert_collider(col, None)
            })
            .collect(),
        Ground::HeightField {
            nx,
            ny,
            spacing,
            heights,
        } => {
            // parry's height field is y-up with rows along z and columns along x. We rotate it
            // a quarter turn about x (local y → world z, local z → world −y), so local row i
            // (z increasing) is world y decreasing: row i ↔ our iy = ny − 1 − i.
            let mut data = rapier3d::parry::utils::Array2::zeros(*ny, *nx);
            for i in 0..*ny {
                for j in 0..*nx {
                    data[(i, j)] = heights[(ny - 1 - i) * nx + j];
                }
            }
            let scale = vec_to_glam(&nalgebra::Vector3::new(
                (*nx as f64 - 1.0) * *spacing as f64,
                1.0,
                (*ny as f64 - 1.0) * *spacing as f64,
            ));
            let col = material(ColliderBuilder::heightfield(data, scale))
                .rotation(Vector::new(std::f32::consts::FRAC_PI_2, 0.0, 0.0));
            vec![world.insert_collider(col, None)]
        }
    }
}
