//! URDF → [`RobotModel`]: validates the kinematic tree, merges fixed-joint chains into their
//! parent bodies and converts collision primitives. Works on any URDF with primitive collisions;
//! meshes are skipped with a warning (the simulator has no mesh colliders for robots).

use std::collections::{BTreeMap, HashMap};
use std::path::Path;

use nalgebra::{Isometry3, Matrix3, Translation3, Unit, UnitQuaternion, Vector3};

use super::error::{ModelError, Result};
use super::mass::MassProps;
use super::model::{Body, Collider, Frame, Joint, JointKind, RobotModel, Shape};

pub fn load_urdf_file(path: &Path) -> Result<RobotModel> {
    let text = std::fs::read_to_string(path).map_err(|source| ModelError::Io {
        path: path.to_owned(),
        source,
    })?;
    load_urdf_str(&text)
}

pub fn load_urdf_str(text: &str) -> Result<RobotModel> {
    let robot = urdf_rs::read_from_string(text).map_err(|e| ModelError::Parse(e.to_string()))?;
    build_model(&robot)
}

fn finite(element: &str, field: &str, values: &[f64]) -> Result<()> {
    if values.iter().all(|v| v.is_finite()) {
        Ok(())
    } else {
        Err(ModelError::NotFinite {
            element: element.to_owned(),
            field: field.to_owned(),
        })
    }
}

fn pose(element: &str, field: &str, p: &urdf_rs::Pose) -> Result<Isometry3<f64>> {
    finite(element, &format!("{field} xyz"), &p.xyz.0)?;
    finite(element, &format!("{field} rpy"), &p.rpy.0)?;
    let [x, y, z] = p.xyz.0;
    let [r, pi, ya] = p.rpy.0;
    // URDF rpy is fixed-axis roll, pitch, yaw: R = Rz(yaw) Ry(pitch) Rx(roll), which is exactly
    // nalgebra's `from_euler_angles`.
    Ok(Isometry3::from_parts(
        Translation3::new(x, y, z),
        UnitQuaternion::from_euler_angles(r, pi, ya),
    ))
}

fn link_mass(link: &urdf_rs::Link) -> Result<MassProps> {
    let el = format!("link `{}` inertial", link.name);
    let i = &link.inertial.inertia;
    finite(&el, "mass", &[link.inertial.mass.value])?;
    finite(&el, "inertia", &[i.ixx, i.ixy, i.ixz, i.iyy, i.iyz, i.izz])?;
    let origin = pose(&el, "origin", &link.inertial.origin)?;
    let props = MassProps {
        mass: link.inertial.mass.value,
        com: Vector3::zeros(),
        inertia: Matrix3::new(
            i.ixx, i.ixy, i.ixz, i.ixy, i.iyy, i.iyz, i.ixz, i.iyz, i.izz,
        ),
    };
    props
        .check_physical()
        .map_err(|reason| ModelError::BadInertia {
            link: link.name.clone(),
            reason,
        })?;
    Ok(props.transformed(&origin))
}

fn shape(link: &str, index: usize, g: &urdf_rs::Geometry) -> Result<Option<Shape>> {
    let bad = |reason: String| ModelError::BadCollision {
        link: link.to_owned(),
        index,
        reason,
    };
    let positive = |name: &str, v: f64| {
        if v.is_finite() && v > 0.0 {
            Ok(v)
        } else {
            Err(bad(format!("{name} must be finite and > 0, got {v}")))
        }
    };
    Ok(Some(match g {
        urdf_rs::Geometry::Box { size } => {
            let [x, y, z] = size.0;
            Shape::Box {
                half_extents: Vector3::new(
                    positive("box x", x)? / 2.0,
                    positive("box y", y)? / 2.0,
                    positive("box z", z)? / 2.0,
                ),
            }
        }
        urdf_rs::Geometry::Cylinder { radius, length } => Shape::Cylinder {
            radius: positive("cylinder radius", *radius)?,
            half_length: positive("cylinder length", *length)? / 2.0,
        },
        urdf_rs::Geometry::Capsule { radius, length } => Shape::Capsule {
            radius: positive("capsule radius", *radius)?,
            half_length: positive("capsule length", *length)? / 2.0,
        },
        urdf_rs::Geometry::Sphere { radius } => Shape::Sphere {
            radius: positive("sphere radius", *radius)?,
        },
        urdf_rs::Geometry::Mesh { filename, .. } => {
            tracing::warn!(
                link,
                index,
                filename,
                "mesh collision skipped: only primitives are simulated"
            );
            return Ok(None);
        }
    }))
}

fn movable_joint(j: &urdf_rs::Joint) -> Result<Option<(JointKind, Unit<Vector3<f64>>)>> {
    let kind = match j.joint_type {
        urdf_rs::JointType::Fixed => return Ok(None),
        urdf_rs::JointType::Revolute => JointKind::Revolute,
        urdf_rs::JointType::Continuous => JointKind::Continuous,
        urdf_rs::JointType::Prismatic => JointKind::Prismatic,
        ref other => {
            return Err(ModelError::BadJoint {
                joint: j.name.clone(),
                reason: format!("joint type {other:?} is not supported (only revolute, continuous, prismatic, fixed)"),
            })
        }
    };
    let el = format!("joint `{}`", j.name);
    finite(&el, "axis", &j.axis.xyz.0)?;
    let l = &j.limit;
    finite(&el, "limit", &[l.lower, l.upper, l.effort, l.velocity])?;
    let axis = Vector3::from(j.axis.xyz.0);
    let axis = Unit::try_new(axis, 1e-9).ok_or_else(|| ModelError::BadJoint {
        joint: j.name.clone(),
        reason: "axis has zero length".into(),
    })?;
    if kind != JointKind::Continuous && l.lower >= l.upper {
        return Err(ModelError::BadJoint {
            joint: j.name.clone(),
            reason: format!(
                "limit lower {} must be below upper {} (a missing <limit> reads as 0, 0)",
                l.lower, l.upper
            ),
        });
    }
    if l.effort < 0.0 || l.velocity < 0.0 {
        return Err(ModelError::BadJoint {
            joint: j.name.clone(),
            reason: "negative effort or velocity limit".into(),
        });
    }
    Ok(Some((kind, axis)))
}

/// Validates the link/joint graph and returns the root link and, per link, its children joints.
fn tree(robot: &urdf_rs::Robot) -> Result<(usize, Vec<Vec<usize>>)> {
    if robot.links.is_empty() {
        return Err(ModelError::Empty);
    }
    let mut link_index = HashMap::new();
    for (i, l) in robot.links.iter().enumerate() {
        if link_index.insert(l.name.as_str(), i).is_some() {
            return Err(ModelError::DuplicateLink(l.name.clone()));
        }
    }
    let mut joint_names = HashMap::new();
    let mut parent_joint: Vec<Option<usize>> = vec![None; robot.links.len()];
    let mut children = vec![Vec::new(); robot.links.len()];
    for (ji, j) in robot.joints.iter().enumerate() {
        if joint_names.insert(j.name.as_str(), ji).is_some() {
            return Err(ModelError::DuplicateJoint(j.name.clone()));
        }
        let p =
            *link_index
                .get(j.parent.link.as_str())
                .ok_or_else(|| ModelError::MissingParent {
                    joint: j.name.clone(),
                    link: j.parent.link.clone(),
                })?;
        let c = *link_index
            .get(j.child.link.as_str())
            .ok_or_else(|| ModelError::MissingChild {
                joint: j.name.clone(),
                link: j.child.link.clone(),
            })?;
        if let Some(first) = parent_joint[c] {
            return Err(ModelError::TwoParents {
                link: j.child.link.clone(),
                first: robot.joints[first].name.clone(),
                second: j.name.clone(),
            });
        }
        parent_joint[c] = Some(ji);
        children[p].push(ji);
    }
    let roots: Vec<usize> = (0..robot.links.len())
        .filter(|&i| parent_joint[i].is_none())
        .collect();
    match roots.len() {
        1 => {}
        // Every link has a parent: the graph is one or more cycles.
        0 => return Err(ModelError::Cycle(robot.links[0].name.clone())),
        _ => {
            return Err(ModelError::SeveralRoots(
                roots.iter().map(|&i| robot.links[i].name.clone()).collect(),
            ))
        }
    }
    // With one parent per link and one root, any link not reached from the root lies on a cycle.
    let mut seen = vec![false; robot.links.len()];
    let mut stack = vec![roots[0]];
    while let Some(l) = stack.pop() {
        seen[l] = true;
        for &ji in &children[l] {
            stack.push(link_index[robot.joints[ji].child.link.as_str()]);
        }
    }
    if let Some(i) = seen.iter().position(|s| !s) {
        return Err(ModelError::Cycle(robot.links[i].name.clone()));
    }
    Ok((roots[0], children))
}

fn build_model(robot: &urdf_rs::Robot) -> Result<RobotModel> {
    let (root, children) = tree(robot)?;
    let link_index: HashMap<&str, usize> = robot
        .links
        .iter()
        .enumerate()
        .map(|(i, l)| (l.name.as_str(), i))
        .collect();

    let mut bodies: Vec<Body> = Vec::new();
    let mut joints: Vec<Joint> = Vec::new();
    let mut frames = BTreeMap::new();

    // Depth-first from the root; a fixed joint keeps the walk on the same body, a movable joint
    // starts a new one. Parents are always pushed before their children.
    let mut stack = vec![(root, None::<(usize, Isometry3<f64>)>, None::<usize>)];
    while let Some((li, via_fixed, via_joint)) = stack.pop() {
        let link = &robot.links[li];
        let frame = match via_fixed {
            Some((body, pose)) => Frame { body, pose },
            None => {
                bodies.push(Body {
                    name: link.name.clone(),
                    links: Vec::new(),
                    mass: MassProps::zero(),
                    colliders: Vec::new(),
                    parent_joint: via_joint,
                });
                let body = bodies.len() - 1;
                if let Some(j) = via_joint {
                    joints[j].child = body;
                }
                Frame {
                    body,
                    pose: Isometry3::identity(),
                }
            }
        };
        frames.insert(link.name.clone(), frame);
        let body = &mut bodies[frame.body];
        body.links.push(link.name.clone());
        body.mass = body
            .mass
            .combine(&link_mass(link)?.transformed(&frame.pose));
        for (ci, c) in link.collision.iter().enumerate() {
            let origin = pose(
                &format!("link `{}` collision {ci}", link.name),
                "origin",
                &c.origin,
            )?;
            if let Some(shape) = shape(&link.name, ci, &c.geometry)? {
                body.colliders.push(Collider {
                    link: link.name.clone(),
                    shape,
                    pose: frame.pose * origin,
                });
            }
        }
        // Reverse so the first declared child is visited first.
        for &ji in children[li].iter().rev() {
            let j = &robot.joints[ji];
            let origin = frame.pose * pose(&format!("joint `{}`", j.name), "origin", &j.origin)?;
            let child = link_index[j.child.link.as_str()];
            match movable_joint(j)? {
                None => stack.push((child, Some((frame.body, origin)), None)),
                Some((kind, axis)) => {
                    joints.push(Joint {
                        name: j.name.clone(),
                        kind,
                        parent: frame.body,
                        child: usize::MAX, // set when the child body is created
                        origin,
                        axis,
                        lower: j.limit.lower,
                        upper: j.limit.upper,
                        effort: j.limit.effort,
                        velocity: j.limit.velocity,
                    });
                    stack.push((child, None, Some(joints.len() - 1)));
                }
            }
        }
    }

    for b in &bodies {
        // A body without mass cannot be simulated (the multibody mass matrix turns singular).
        if b.mass.mass <= 0.0 {
            return Err(ModelError::BadInertia {
                link: b.name.clone(),
                reason: format!(
                    "body (links {:?}) has no mass after merging fixed joints",
                    b.links
                ),
            });
        }
        b.mass
            .check_physical()
            .map_err(|reason| ModelError::BadInertia {
                link: b.name.clone(),
                reason: format!("merged body: {reason}"),
            })?;
    }

    Ok(RobotModel {
        name: robot.name.clone(),
        bodies,
        joints,
        frames,
    })
}
