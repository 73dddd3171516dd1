//! Bundles the runtime must refuse, each with the error variant that names the problem.
mod common;

use std::path::Path;

use common::{copy_bundle, data_dir, edit_manifest, read_safetensors, write_safetensors};
use serde_json::{json, Value};
use wbc_deploy::{Expectations, LoadError, Policy};

/// A copy of the committed smoke bundle, edited.
fn smoke_with(name: &str, edit: impl FnOnce(&mut Value)) -> common::TempDir {
    let d = copy_bundle(&data_dir("smoke"), name);
    edit_manifest(&d, edit);
    d
}

/// A copy of the smoke bundle whose weights went through `edit`.
fn smoke_weights_with(
    name: &str,
    edit: impl FnOnce(&mut Vec<(String, Vec<usize>, Vec<f32>)>),
) -> common::TempDir {
    let d = copy_bundle(&data_dir("smoke"), name);
    let p = d.join("policy.safetensors");
    let mut t = read_safetensors(&p);
    edit(&mut t);
    write_safetensors(&p, &t);
    d
}

fn load_err(dir: &Path) -> LoadError {
    let e = Policy::load(dir).expect_err("the bundle should be refused");
    eprintln!("{}: {e}", dir.file_name().unwrap().to_string_lossy());
    e
}

fn joints() -> Vec<String> {
    Policy::load(data_dir("smoke"))
        .unwrap()
        .joint_names()
        .to_vec()
}

#[test]
fn the_committed_bundles_load() {
    let p = Policy::load(data_dir("smoke")).unwrap();
    assert_eq!((p.obs_dim(), p.action_dim()), (54, 18));
    assert_eq!(p.network().dims(), vec![54, 64, 64, 18]);
    assert_eq!(p.manifest().robot, "alma");
    assert_eq!(p.action_scale(), &[0.5; 18]);
    assert_eq!(p.action_clip(), 100.0);
    let names: Vec<&str> = p.layout().iter().map(|g| g.0.name()).collect();
    assert_eq!(
        names,
        [
            "projected_gravity",
            "base_lin_vel",
            "base_ang_vel",
            "joint_pos",
            "prev_actions",
            "keypoint_error"
        ]
    );
    // Matching expectations pass.
    Policy::load_checked(
        data_dir("smoke"),
        &Expectations {
            robot: Some("alma".into()),
            joint_names: Some(joints()),
            policy_rate_hz: Some(50.0),
        },
    )
    .unwrap();
    assert!(Policy::load(data_dir("norm"))
        .unwrap()
        .network()
        .normalizer
        .is_some());
}

#[test]
fn wrong_format_version() {
    let d = smoke_with("version", |m| m["format_version"] = json!(2));
    assert!(matches!(
        load_err(&d),
        LoadError::UnsupportedFormatVersion {
            found: 2,
            supported: 1
        }
    ));
    // Checked before the rest is parsed: a future format with other fields still says so.
    let d = smoke_with("version-future", |m| {
        *m = json!({"format_version": 3, "something": "else"})
    });
    assert!(matches!(
        load_err(&d),
        LoadError::UnsupportedFormatVersion { found: 3, .. }
    ));
    let d = smoke_with("version-missing", |m| {
        m.as_object_mut().unwrap().remove("format_version");
    });
    assert!(
        matches!(load_err(&d), LoadError::InvalidManifest { field, .. } if field == "format_version")
    );
}

#[test]
fn unknown_privileged_duplicate_and_missized_groups() {
    let d = smoke_with("unknown-group", |m| {
        m["observation_layout"][1]["name"] = json!("height_scan")
    });
    let e = load_err(&d);
    assert!(matches!(&e, LoadError::UnknownObsGroup { index: 1, name } if name == "height_scan"));
    assert!(
        e.to_string().contains("keypoint_error"),
        "lists the known groups: {e}"
    );

    let d = smoke_with("privileged-group", |m| {
        m["observation_layout"][1]["name"] = json!("foot_forces")
    });
    assert!(
        matches!(load_err(&d), LoadError::PrivilegedObsGroup { name } if name == "foot_forces")
    );

    let d = smoke_with("duplicate-group", |m| {
        m["observation_layout"][2]["name"] = json!("base_lin_vel")
    });
    assert!(
        matches!(load_err(&d), LoadError::DuplicateObsGroup { name } if name == "base_lin_vel")
    );

    let d = smoke_with("group-size", |m| {
        m["observation_layout"][5]["size"] = json!(6);
        m["observation_layout"][4]["size"] = json!(21);
    });
    assert!(matches!(
        load_err(&d),
        LoadError::ObsGroupSize { name, expected: 18, found: 21 } if name == "prev_actions"
    ));
}

#[test]
fn layout_that_does_not_sum_to_the_network_input() {
    let d = smoke_with("layout-sum", |m| {
        m["observation_layout"].as_array_mut().unwrap().remove(1);
    });
    assert!(matches!(
        load_err(&d),
        LoadError::LayoutDimMismatch {
            layout_sum: 51,
            obs_dim: 54
        }
    ));
    // joint_vel added without retraining: the layout now sums to 72.
    let d = smoke_with("layout-sum-jv", |m| {
        m["observation_layout"]
            .as_array_mut()
            .unwrap()
            .insert(4, json!({"name": "joint_vel", "size": 18}));
    });
    assert!(matches!(
        load_err(&d),
        LoadError::LayoutDimMismatch {
            layout_sum: 72,
            obs_dim: 54
        }
    ));
}

#[test]
fn joint_expectations() {
    let mut swapped = joints();
    swapped.swap(12, 13);
    let e = Policy::load_checked(
        data_dir("smoke"),
        &Expectations {
            joint_names: Some(swapped),
            ..Default::default()
        },
    )
    .unwrap_err();
    eprintln!("{e}");
    assert!(matches!(
        &e,
        LoadError::JointOrderMismatch { index: 12, expected, found }
            if expected == "SH_FLE" && found == "SH_ROT"
    ));
    let e = Policy::load_checked(
        data_dir("smoke"),
        &Expectations {
            joint_names: Some(joints()[..12].to_vec()),
            ..Default::default()
        },
    )
    .unwrap_err();
    assert!(matches!(
        e,
        LoadError::JointCountMismatch {
            expected: 12,
            found: 18
        }
    ));
    let e = Policy::load_checked(
        data_dir("smoke"),
        &Expectations {
            robot: Some("go2".into()),
            ..Default::default()
        },
    )
    .unwrap_err();
    assert!(matches!(e, LoadError::RobotMismatch { .. }));
    let e = Policy::load_checked(
        data_dir("smoke"),
        &Expectations {
            policy_rate_hz: Some(100.0),
            ..Default::default()
        },
    )
    .unwrap_err();
    assert!(matches!(e, LoadError::PolicyRateMismatch { .. }));
    // Inside the manifest: joint list and network disagree, duplicate names.
    let d = smoke_with("joint-count", |m| {
        m["joint_names"].as_array_mut().unwrap().pop();
    });
    assert!(
        matches!(load_err(&d), LoadError::InvalidManifest { field, .. } if field == "joint_names")
    );
    let d = smoke_with("joint-dup", |m| m["joint_names"][3] = json!("LF_HAA"));
    assert!(
        matches!(load_err(&d), LoadError::InvalidManifest { field, .. } if field == "joint_names")
    );
}

#[test]
fn missing_misshaped_unexpected_and_non_finite_tensors() {
    let d = smoke_weights_with("missing-tensor", |t| t.retain(|x| x.0 != "actor.2.bias"));
    assert!(matches!(load_err(&d), LoadError::MissingTensor { name } if name == "actor.2.bias"));

    let d = smoke_with("shape", |m| m["network"]["hidden_dims"] = json!([64, 32]));
    assert!(matches!(
        load_err(&d),
        LoadError::TensorShape { name, expected, found }
            if name == "actor.2.weight" && expected == [32, 64] && found == [64, 64]
    ));

    let d = smoke_weights_with("unexpected", |t| {
        t.push(("actor.6.weight".into(), vec![18, 18], vec![0.0; 18 * 18]))
    });
    assert!(
        matches!(load_err(&d), LoadError::UnexpectedTensor { name, layers: 3 } if name == "actor.6.weight")
    );

    let d = smoke_weights_with("nan", |t| {
        let w = t.iter_mut().find(|x| x.0 == "actor.2.weight").unwrap();
        w.2[100] = f32::NAN;
    });
    assert!(
        matches!(load_err(&d), LoadError::NonFiniteTensor { name, index: 100 } if name == "actor.2.weight")
    );
    let d = smoke_weights_with("inf", |t| {
        let w = t.iter_mut().find(|x| x.0 == "actor.0.bias").unwrap();
        w.2[3] = f32::NEG_INFINITY;
    });
    assert!(
        matches!(load_err(&d), LoadError::NonFiniteTensor { name, index: 3 } if name == "actor.0.bias")
    );

    // A tensor of another dtype (I32 bytes under the same name).
    let d = copy_bundle(&data_dir("smoke"), "dtype");
    let p = d.join("policy.safetensors");
    let t = read_safetensors(&p);
    let bytes: Vec<Vec<u8>> = t
        .iter()
        .map(|x| x.2.iter().flat_map(|v| v.to_le_bytes()).collect())
        .collect();
    let views: Vec<(String, safetensors::tensor::TensorView)> = t
        .iter()
        .zip(&bytes)
        .map(|(x, b)| {
            let dtype = if x.0 == "actor.4.bias" {
                safetensors::Dtype::I32
            } else {
                safetensors::Dtype::F32
            };
            (
                x.0.clone(),
                safetensors::tensor::TensorView::new(dtype, x.1.clone(), b).unwrap(),
            )
        })
        .collect();
    std::fs::write(&p, safetensors::serialize(views, None).unwrap()).unwrap();
    assert!(matches!(load_err(&d), LoadError::TensorDtype { name, .. } if name == "actor.4.bias"));

    // Not safetensors at all.
    let d = copy_bundle(&data_dir("smoke"), "garbage");
    std::fs::write(
        d.join("policy.safetensors"),
        b"\xff\xff\xff\xff\xff\xff\xff\x7fjunk",
    )
    .unwrap();
    assert!(matches!(load_err(&d), LoadError::Safetensors { .. }));
}

#[test]
fn normaliser_and_manifest_disagreements() {
    // Manifest promises a normaliser, weights have none.
    let d = smoke_with("norm-missing", |m| {
        m["network"]["obs_normalization_eps"] = json!(0.01)
    });
    assert!(matches!(load_err(&d), LoadError::MissingTensor { name } if name == "obs_norm.mean"));
    // Weights have one, manifest says none: the statistics would silently be skipped.
    let d = copy_bundle(&data_dir("norm"), "norm-ignored");
    edit_manifest(&d, |m| m["network"]["obs_normalization_eps"] = Value::Null);
    assert!(matches!(load_err(&d), LoadError::NormalizerMismatch(_)));
    let d = smoke_with("activation", |m| m["network"]["activation"] = json!("gelu"));
    assert!(matches!(load_err(&d), LoadError::UnknownActivation(a) if a == "gelu"));
}

#[test]
fn invalid_robot_fields() {
    type Edit = Box<dyn FnOnce(&mut Value)>;
    let cases: Vec<(&str, Edit, &str)> = vec![
        (
            "scale-len",
            Box::new(|m| m["action_scale"] = json!([0.5, 0.5, 0.5])),
            "action_scale",
        ),
        (
            "scale-zero",
            Box::new(|m| m["action_scale"] = json!([0.0])),
            "action_scale",
        ),
        (
            "default-len",
            Box::new(|m| {
                m["default_joint_positions"].as_array_mut().unwrap().pop();
            }),
            "default_joint_positions",
        ),
        (
            "clip-missing",
            Box::new(|m| {
                m["extra"].as_object_mut().unwrap().remove("action_clip");
            }),
            "extra.action_clip",
        ),
        (
            "clip-zero",
            Box::new(|m| m["extra"]["action_clip"] = json!(0.0)),
            "extra.action_clip",
        ),
        (
            "clip-string",
            Box::new(|m| m["extra"]["action_clip"] = json!("100")),
            "extra.action_clip",
        ),
        (
            "side-missing",
            Box::new(|m| {
                m["extra"]
                    .as_object_mut()
                    .unwrap()
                    .remove("keypoint_cube_side");
            }),
            "extra.keypoint_cube_side",
        ),
        (
            "near-scale-zero",
            Box::new(|m| m["extra"]["near_keypoint_scale"] = json!(0.0)),
            "extra.near_keypoint_scale",
        ),
        (
            "rate",
            Box::new(|m| m["policy_rate_hz"] = json!(0.0)),
            "policy_rate_hz",
        ),
        (
            "weights-path",
            Box::new(|m| m["files"]["weights"] = json!("../policy.safetensors")),
            "files.weights",
        ),
        (
            "max-rate-negative",
            Box::new(|m| m["extra"]["target_max_rate"] = json!(-1.0)),
            "extra.target_max_rate",
        ),
        (
            "max-rate-array-short",
            Box::new(|m| m["extra"]["target_max_rate"] = json!([1.8, 3.5])),
            "extra.target_max_rate",
        ),
        (
            "max-rate-array-zero",
            Box::new(|m| {
                let n = m["joint_names"].as_array().unwrap().len();
                let mut r = vec![json!(1.8); n];
                r[n - 1] = json!(0.0);
                m["extra"]["target_max_rate"] = json!(r);
            }),
            "extra.target_max_rate",
        ),
        (
            "max-rate-array-text",
            Box::new(|m| {
                let n = m["joint_names"].as_array().unwrap().len();
                let mut r = vec![json!(1.8); n];
                r[0] = json!("fast");
                m["extra"]["target_max_rate"] = json!(r);
            }),
            "extra.target_max_rate",
        ),
        (
            "limits-missing",
            Box::new(|m| m["extra"]["target_max_rate"] = json!(1.8)),
            "extra.joint_position_limits",
        ),
        (
            "limits-short",
            Box::new(|m| {
                m["extra"]["target_max_rate"] = json!(1.8);
                m["extra"]["joint_position_limits"] = json!([[-1.0, 1.0]]);
            }),
            "extra.joint_position_limits",
        ),
        (
            "limits-inverted",
            Box::new(|m| {
                let n = m["joint_names"].as_array().unwrap().len();
                let mut l = vec![json!([null, null]); n];
                l[2] = json!([1.0, -1.0]);
                m["extra"]["target_max_rate"] = json!(1.8);
                m["extra"]["joint_position_limits"] = json!(l);
            }),
            "extra.joint_position_limits[2]",
        ),
        (
            "hidden-zero",
            Box::new(|m| m["network"]["hidden_dims"] = json!([64, 0])),
            "network.hidden_dims[1]",
        ),
    ];
    for (name, edit, field) in cases {
        let d = smoke_with(name, edit);
        let e = load_err(&d);
        assert!(
            matches!(&e, LoadError::InvalidManifest { field: f, .. } if f == field),
            "{name}: {e:?}"
        );
    }
}

#[test]
fn unreadable_bundles() {
    let e = Policy::load("/nonexistent/bundle").unwrap_err();
    assert!(matches!(e, LoadError::Io { .. }));
    assert!(e.to_string().contains("/nonexistent/bundle/manifest.json"));
    let d = copy_bundle(&data_dir("smoke"), "bad-json");
    std::fs::write(d.join("manifest.json"), "{ not json").unwrap();
    assert!(matches!(load_err(&d), LoadError::ManifestJson { .. }));
    let d = smoke_with("no-network", |m| {
        m.as_object_mut().unwrap().remove("network");
    });
    assert!(matches!(load_err(&d), LoadError::ManifestJson { .. }));
    let d = copy_bundle(&data_dir("smoke"), "no-weights");
    std::fs::remove_file(d.join("policy.safetensors")).unwrap();
    assert!(
        matches!(load_err(&d), LoadError::Io { path, .. } if path.ends_with("policy.safetensors"))
    );
}
