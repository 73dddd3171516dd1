//! The URDF loader: fixed-joint merging against a hand computation, generality on a second
//! robot, and a clear error (never a panic) for each kind of malformed input.

use sim_core::robot::{load_urdf_str, ModelError, Robot, Shape};
use std::path::Path;

const INERTIA: &str = r#"<inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/>"#;

fn link(name: &str, mass: f64) -> String {
    format!(
        r#"<link name="{name}"><inertial><origin xyz="0 0 0"/><mass value="{mass}"/>{INERTIA}</inertial></link>"#
    )
}

fn joint(name: &str, kind: &str, parent: &str, child: &str, xyz: &str) -> String {
    format!(
        r#"<joint name="{name}" type="{kind}"><origin xyz="{xyz}" rpy="0 0 0"/><parent link="{parent}"/><child link="{child}"/><axis xyz="0 1 0"/><limit lower="-1" upper="1" effort="10" velocity="5"/></joint>"#
    )
}

fn robot(parts: &[String]) -> String {
    format!(r#"<robot name="t">{}</robot>"#, parts.join("\n"))
}

#[test]
fn fixed_chain_merges_mass_com_and_inertia() {
    // base (2 kg at origin) + fixed child (1 kg at x = 0.3, rotated), + a moving leg.
    let text = robot(&[
        link("base", 2.0),
        r#"<link name="payload"><inertial><origin xyz="0.1 0 0" rpy="0 0 1.5707963267948966"/><mass value="1"/><inertia ixx="0.02" ixy="0" ixz="0" iyy="0.04" iyz="0" izz="0.05"/></inertial>
           <collision><origin xyz="0 0 0.1"/><geometry><box size="0.2 0.2 0.2"/></geometry></collision></link>"#.to_string(),
        joint("fix", "fixed", "base", "payload", "0.2 0 0"),
        link("leg", 0.5),
        joint("hip", "revolute", "payload", "leg", "0 0 -0.1"),
    ]);
    let m = load_urdf_str(&text).unwrap();
    assert_eq!(m.bodies.len(), 2, "payload merges into base");
    assert_eq!(m.bodies[0].links, vec!["base", "payload"]);
    let b = &m.bodies[0].mass;
    // Hand computation: payload COM at x = 0.3; total 3 kg; COM x = (2·0 + 1·0.3)/3 = 0.1.
    assert!((b.mass - 3.0).abs() < 1e-12);
    assert!((b.com.x - 0.1).abs() < 1e-12 && b.com.y.abs() < 1e-12);
    // Payload inertia rotated 90° about z: its (0.02, 0.04) moments swap to Ixx 0.04, Iyy 0.02.
    // Ixx = 0.01 + 0.04 = 0.05 (offset is along x);
    // Iyy = 0.01 + 2·0.1² + 0.02 + 1·0.2² = 0.09; Izz = 0.01 + 0.02 + 0.05 + 0.04 = 0.12.
    assert!((b.inertia[(0, 0)] - 0.05).abs() < 1e-9, "{}", b.inertia);
    assert!((b.inertia[(1, 1)] - 0.09).abs() < 1e-9, "{}", b.inertia);
    assert!((b.inertia[(2, 2)] - 0.12).abs() < 1e-9, "{}", b.inertia);
    // The payload's collider and the hip joint are re-expressed in the base body frame.
    let c = &m.bodies[0].colliders[0];
    assert!((c.pose.translation.vector - nalgebra::Vector3::new(0.2, 0.0, 0.1)).norm() < 1e-12);
    assert!(matches!(c.shape, Shape::Box { .. }));
    assert_eq!(m.joints[0].parent, 0);
    assert!(
        (m.joints[0].origin.translation.vector - nalgebra::Vector3::new(0.2, 0.0, -0.1)).norm()
            < 1e-12
    );
}

fn err(parts: &[String]) -> ModelError {
    load_urdf_str(&robot(parts)).expect_err("must be refused")
}

#[test]
fn missing_parent_is_named() {
    let e = err(&[
        link("base", 1.0),
        link("a", 1.0),
        joint("j", "revolute", "nowhere", "a", "0 0 0"),
    ]);
    assert!(
        matches!(&e, ModelError::MissingParent { joint, link } if joint == "j" && link == "nowhere"),
        "{e}"
    );
    assert!(e.to_string().contains("nowhere"));
}

#[test]
fn two_roots_are_named() {
    let e = err(&[link("base", 1.0), link("stray", 1.0)]);
    assert!(
        matches!(&e, ModelError::SeveralRoots(r) if r.contains(&"stray".to_string())),
        "{e}"
    );
}

#[test]
fn cycle_is_found() {
    let e = err(&[
        link("base", 1.0),
        link("a", 1.0),
        link("b", 1.0),
        joint("j0", "revolute", "base", "c0", "0 0 0"),
        link("c0", 1.0),
        joint("j1", "revolute", "a", "b", "0 0 0"),
        joint("j2", "revolute", "b", "a", "0 0 0"),
    ]);
    assert!(matches!(e, ModelError::Cycle(_)), "{e}");
}

#[test]
fn non_positive_definite_inertia_names_link() {
    let bad = r#"<link name="bad"><inertial><mass value="1"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="-0.01"/></inertial></link>"#;
    let e = err(&[
        link("base", 1.0),
        bad.to_string(),
        joint("j", "revolute", "base", "bad", "0 0 0"),
    ]);
    assert!(
        matches!(&e, ModelError::BadInertia { link, .. } if link == "bad"),
        "{e}"
    );
}

#[test]
fn nan_is_refused_with_element() {
    let e = err(&[
        link("base", 1.0),
        link("a", 1.0),
        joint("j", "revolute", "base", "a", "0 NaN 0"),
    ]);
    assert!(
        matches!(&e, ModelError::NotFinite { element, .. } if element.contains("`j`")),
        "{e}"
    );
}

#[test]
fn massless_moving_body_is_refused() {
    let e = err(&[
        link("base", 1.0),
        "<link name=\"ghost\"/>".into(),
        joint("j", "revolute", "base", "ghost", "0 0 0"),
    ]);
    assert!(
        matches!(&e, ModelError::BadInertia { link, .. } if link == "ghost"),
        "{e}"
    );
}

#[test]
fn malformed_xml_is_a_parse_error() {
    assert!(matches!(
        load_urdf_str("<robot name=\"x\"><link name=\"a\">"),
        Err(ModelError::Parse(_))
    ));
}

#[test]
fn revolute_without_limits_is_refused() {
    let j = r#"<joint name="j" type="revolute"><parent link="base"/><child link="a"/><axis xyz="1 0 0"/></joint>"#;
    let e = err(&[link("base", 1.0), link("a", 1.0), j.to_string()]);
    assert!(
        matches!(&e, ModelError::BadJoint { joint, .. } if joint == "j"),
        "{e}"
    );
}

fn assets() -> &'static Path {
    Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/../assets/robots"))
}

#[test]
fn alma_loads_with_expected_structure() {
    let r = Robot::load(&assets().join("alma/robot.toml")).unwrap();
    assert_eq!(r.num_joints(), 18);
    assert_eq!(r.group("legs"), 0..12);
    assert_eq!(r.group("arm"), 12..18);
    // 12 leg bodies + 6 arm bodies + the base: every fixed link merged away.
    assert_eq!(r.model.bodies.len(), 19);
    let m = r.model.total_mass();
    assert!((m - (51.539 + 9.165)).abs() < 0.6, "total mass {m}");
    assert_eq!(r.feet.len(), 4);
}

#[test]
fn second_robot_loads_and_skips_meshes() {
    let r = Robot::load(&assets().join("go2/robot.toml")).unwrap();
    assert_eq!(r.num_joints(), 12);
    assert_eq!(r.model.bodies.len(), 13);
    let colliders: usize = r.model.bodies.iter().map(|b| b.colliders.len()).sum();
    assert!(colliders >= 5);
    assert!(r.model.total_mass() > 10.0 && r.model.total_mass() < 20.0);
}

#[test]
fn config_with_unknown_joint_is_named() {
    let dir = tempdir();
    let alma = std::fs::read_to_string(assets().join("alma/robot.toml")).unwrap();
    let urdf = assets().join("alma/alma.urdf");
    let bad = alma
        .replace(
            "urdf = \"alma.urdf\"",
            &format!("urdf = {:?}", urdf.to_str().unwrap()),
        )
        .replacen("\"SH_ROT\"", "\"SH_ROTT\"", 1);
    let p = dir.join("robot.toml");
    std::fs::write(&p, bad).unwrap();
    let e = Robot::load(&p).unwrap_err();
    assert!(e.to_string().contains("SH_ROTT"), "{e}");
}

fn tempdir() -> std::path::PathBuf {
    let d = std::env::temp_dir().join(format!("wbc-urdf-test-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d
}

#[test]
fn builtin_robot_equals_the_asset_files() {
    let builtin = sim_core::setup::load_robot("builtin:alma").unwrap();
    let files = Robot::load(&assets().join("alma/robot.toml")).unwrap();
    assert_eq!(format!("{:?}", builtin.model), format!("{:?}", files.model));
    assert_eq!(
        format!("{:?}", builtin.joints),
        format!("{:?}", files.joints)
    );
}
