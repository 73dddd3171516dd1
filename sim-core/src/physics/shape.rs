//! Model collision primitives → parry shapes: the one place that knows parry cylinders are
//! y-aligned while URDF's are z-aligned.

use nalgebra::{Isometry3, UnitQuaternion, Vector3};
use rapier3d::math::{Pose, Real, Vector};
use rapier3d::parry::bounding_volume::{Aabb, BoundingSphere};
use rapier3d::parry::mass_properties::MassProperties;
use rapier3d::parry::query::{PointProjection, PointQuery, Ray, RayCast, RayIntersection};
use rapier3d::parry::shape::{
    Cylinder, FeatureId, PolygonalFeatureMap, Shape as ParryShape, ShapeType, SupportMap,
    TypedShape,
};
use rapier3d::prelude::SharedShape;

use crate::robot::Shape;

/// The parry shape for `shape` and the pose to give it, for a primitive at `pose` in its body.
pub fn parry_shape(shape: &Shape, pose: &Isometry3<f64>) -> (SharedShape, Isometry3<f64>) {
    match shape {
        Shape::Box { half_extents: h } => (
            SharedShape::cuboid(h.x as f32, h.y as f32, h.z as f32),
            *pose,
        ),
        Shape::Cylinder {
            radius,
            half_length,
        } => (
            SharedShape::new(FastCylinder(Cylinder::new(
                *half_length as f32,
                *radius as f32,
            ))),
            pose * UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::FRAC_PI_2),
        ),
        Shape::Capsule {
            radius,
            half_length,
        } => (
            SharedShape::capsule_z(*half_length as f32, *radius as f32),
            *pose,
        ),
        Shape::Sphere { radius } => (SharedShape::ball(*radius as f32), *pose),
    }
}

/// A parry cylinder (axis along local y) whose world-space AABB is computed in closed form.
/// parry bounds a cylinder with six support-point queries, each normalising a vector: for
/// ALMA's 35 cylinder colliders that was 13 % of a flat-ground physics step (`perf`,
/// docs/RESULTS.md). The closed form gives the same box (the support map's extreme along each
/// world axis is exactly `h·|a_i| + r·√(1 − a_i²)` for the unit axis `a`); every other query
/// (contacts, distances, rays, mass) is the inner cylinder's, reached through
/// `as_support_map`/`as_polygonal_feature_map` exactly as parry dispatches a `Cylinder`.
#[derive(Clone, Copy, Debug)]
pub struct FastCylinder(pub Cylinder);

impl FastCylinder {
    /// Half extents of the world AABB of the cylinder whose axis is the unit vector `axis`.
    fn half_extents(&self, axis: Vector) -> Vector {
        let radial = (Vector::ONE - axis * axis).max(Vector::ZERO);
        axis.abs() * self.0.half_height
            + Vector::new(radial.x.sqrt(), radial.y.sqrt(), radial.z.sqrt()) * self.0.radius
    }
}

impl ParryShape for FastCylinder {
    fn compute_local_aabb(&self) -> Aabb {
        self.0.local_aabb()
    }

    fn compute_local_bounding_sphere(&self) -> BoundingSphere {
        self.0.local_bounding_sphere()
    }

    fn clone_dyn(&self) -> Box<dyn ParryShape> {
        Box::new(*self)
    }

    fn scale_dyn(&self, scale: Vector, num_subdivisions: u32) -> Option<Box<dyn ParryShape>> {
        self.0.scale_dyn(scale, num_subdivisions)
    }

    fn compute_aabb(&self, position: &Pose) -> Aabb {
        let e = self.half_extents(position.rotation * Vector::Y);
        Aabb::new(position.translation - e, position.translation + e)
    }

    fn mass_properties(&self, density: Real) -> MassProperties {
        self.0.mass_properties(density)
    }

    fn shape_type(&self) -> ShapeType {
        ShapeType::Custom
    }

    fn as_typed_shape(&self) -> TypedShape<'_> {
        TypedShape::Custom(self)
    }

    fn ccd_thickness(&self) -> Real {
        self.0.ccd_thickness()
    }

    fn ccd_angular_thickness(&self) -> Real {
        self.0.ccd_angular_thickness()
    }

    fn is_convex(&self) -> bool {
        true
    }

    fn as_support_map(&self) -> Option<&dyn SupportMap> {
        Some(&self.0 as &dyn SupportMap)
    }

    fn as_polygonal_feature_map(&self) -> Option<(&dyn PolygonalFeatureMap, Real)> {
        Some((&self.0 as &dyn PolygonalFeatureMap, 0.0))
    }
}

impl RayCast for FastCylinder {
    fn cast_local_ray_and_get_normal(
        &self,
        ray: &Ray,
        max_time_of_impact: Real,
        solid: bool,
    ) -> Option<RayIntersection> {
        self.0
            .cast_local_ray_and_get_normal(ray, max_time_of_impact, solid)
    }
}

impl PointQuery for FastCylinder {
    fn project_local_point(&self, pt: Vector, solid: bool) -> PointProjection {
        self.0.project_local_point(pt, solid)
    }

    fn project_local_point_and_get_feature(&self, pt: Vector) -> (PointProjection, FeatureId) {
        self.0.project_local_point_and_get_feature(pt)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rapier3d::math::Rotation;

    #[test]
    fn fast_cylinder_aabb_matches_parrys_support_map_aabb() {
        let cylinder = Cylinder::new(0.17, 0.045);
        let fast = FastCylinder(cylinder);
        for (i, axis) in [
            Vector::X,
            Vector::new(0.3, -0.8, 0.5).normalize(),
            Vector::new(-1.0, 2.0, 0.1).normalize(),
            Vector::Z,
        ]
        .into_iter()
        .enumerate()
        {
            let pose = Pose::from_parts(
                Vector::new(0.4 * i as f32, -1.0, 0.25),
                Rotation::from_scaled_axis(axis * (0.3 + i as f32)),
            );
            let exact = cylinder.aabb(&pose);
            let fast = fast.compute_aabb(&pose);
            for k in 0..3 {
                assert!(
                    (exact.mins[k] - fast.mins[k]).abs() < 1e-5,
                    "{i}: {exact:?} vs {fast:?}"
                );
                assert!(
                    (exact.maxs[k] - fast.maxs[k]).abs() < 1e-5,
                    "{i}: {exact:?} vs {fast:?}"
                );
            }
        }
    }
}
