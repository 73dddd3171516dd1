//! The runtime links neither tokio nor libtorch: `cargo tree -p wbc-deploy -e normal` (all
//! targets) must not list tokio, tch or torch-sys (nor sim-core, which is a dev-dependency).
use std::path::Path;
use std::process::Command;

#[test]
fn normal_dependency_tree_has_no_tokio_and_no_torch() {
    let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
    let manifest = Path::new(env!("CARGO_MANIFEST_DIR")).join("Cargo.toml");
    let out = Command::new(cargo)
        .args([
            "tree",
            "-p",
            "wbc-deploy",
            "-e",
            "normal",
            "--target",
            "all",
        ])
        .args(["--prefix", "none", "--format", "{p}", "--manifest-path"])
        .arg(&manifest)
        .output()
        .expect("running cargo tree");
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "cargo tree failed:\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let crates: Vec<&str> = stdout
        .lines()
        .filter_map(|l| l.split_whitespace().next())
        .collect();
    assert!(
        crates.contains(&"wbc-deploy") && crates.contains(&"safetensors"),
        "{stdout}"
    );
    for banned in ["tokio", "tch", "torch-sys", "sim-core", "rapier3d"] {
        assert!(
            !crates.contains(&banned),
            "{banned} is in the normal dependency tree of wbc-deploy:\n{stdout}"
        );
    }
    let mut unique: Vec<&str> = crates.clone();
    unique.sort();
    unique.dedup();
    eprintln!(
        "normal dependencies ({}): {}",
        unique.len(),
        unique.join(" ")
    );
}
