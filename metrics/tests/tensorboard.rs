//! Reads an `EventWriter` file back with TensorBoard's own `EventAccumulator`.
//!
//! Needs the project venv (`scripts/setup.sh`) with the `tensorboard` pip package.

use std::path::{Path, PathBuf};
use std::process::Command;

use wbc_metrics::EventWriter;

const READER: &str = r#"
import json, sys
from tensorboard.backend.event_processing.event_accumulator import EventAccumulator
acc = EventAccumulator(sys.argv[1], size_guidance={"scalars": 0})
acc.Reload()
print(json.dumps({"file_version": acc.file_version}))
for tag in sorted(acc.Tags()["scalars"]):
    for ev in acc.Scalars(tag):
        print(json.dumps([tag, ev.step, ev.value, ev.wall_time]))
"#;

fn python() -> PathBuf {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .expect("workspace root")
        .to_path_buf();
    let python = root.join(".venv/bin/python");
    assert!(
        python.exists(),
        "{} is missing: run scripts/setup.sh to create the project venv",
        python.display()
    );
    let check = Command::new(&python)
        .args(["-c", "import tensorboard"])
        .output()
        .expect("running the venv python");
    assert!(
        check.status.success(),
        "the `tensorboard` pip package is missing from {}: run scripts/setup.sh (or `.venv/bin/pip install tensorboard`)\n{}",
        python.display(),
        String::from_utf8_lossy(&check.stderr)
    );
    python
}

/// One printed JSON array `["tag", step, value, wall_time]`; tags in this test contain no `,` or `"`.
fn parse_line(line: &str) -> (String, i64, f64, f64) {
    let inner = line
        .trim()
        .strip_prefix('[')
        .and_then(|l| l.strip_suffix(']'))
        .expect(line);
    let fields: Vec<&str> = inner.split(", ").collect();
    assert_eq!(fields.len(), 4, "{line}");
    let tag = fields[0].trim_matches('"').to_string();
    (
        tag,
        fields[1].parse().expect(line),
        fields[2].parse().expect(line),
        fields[3].parse().expect(line),
    )
}

#[test]
fn tensorboard_reads_our_scalars() {
    let python = python();
    let dir = std::env::temp_dir().join(format!("wbc-metrics-tb-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);

    let mut expected: Vec<(String, i64, f64)> = Vec::new();
    {
        let mut w = EventWriter::create(&dir).unwrap();
        for step in 0..5i64 {
            let loss = 1.0 / (step as f64 + 1.0);
            w.add_scalar("train/loss", loss, step * 10);
            expected.push(("train/loss".into(), step * 10, loss));
        }
        let many = [
            ("eval/pos_err_cm", 4.21),
            ("eval/ori_err_deg", 6.3),
            ("eval/reward", -123.456),
        ];
        w.add_scalars(1_000_000_007, &many);
        for (tag, v) in many {
            expected.push((tag.into(), 1_000_000_007, v));
        }
        w.add_scalar("weird/nan", f64::NAN, 3);
        w.add_scalar("weird/big", 1e30, 4);
        expected.push(("weird/nan".into(), 3, f64::NAN));
        expected.push(("weird/big".into(), 4, 1e30));
        // Negative steps are int64 varints of 10 bytes.
        w.add_scalar("weird/neg_step", 0.125, -5);
        expected.push(("weird/neg_step".into(), -5, 0.125));
        assert_eq!(w.nan_count(), 1);
        w.flush().unwrap();
        // Dropping flushes too; the rest is checked after the writer is gone.
    }

    let out = Command::new(&python)
        .args(["-c", READER])
        .arg(&dir)
        .output()
        .expect("running the reader");
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "reader failed:\n{stdout}\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let mut lines = stdout.lines();
    // EventAccumulator parses "brain.Event:2" into the float 2.0.
    assert_eq!(lines.next(), Some(r#"{"file_version": 2.0}"#));

    let mut got: Vec<(String, i64, f64, f64)> = lines.map(parse_line).collect();
    got.sort_by(|a, b| (&a.0, a.1).cmp(&(&b.0, b.1)));
    expected.sort_by(|a, b| (&a.0, a.1).cmp(&(&b.0, b.1)));
    assert_eq!(got.len(), expected.len(), "got {got:?}");
    let now = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .unwrap()
        .as_secs_f64();
    for ((tag, step, value, wall), (etag, estep, evalue)) in got.iter().zip(&expected) {
        assert_eq!((tag, step), (etag, estep));
        // TensorBoard stores simple_value as f32 and reports it as a Python float.
        let want = *evalue as f32 as f64;
        assert!(
            value.to_bits() == want.to_bits() || (value.is_nan() && want.is_nan()),
            "{tag}@{step}: {value} != {want}"
        );
        assert!((now - wall).abs() < 600.0, "wall_time {wall} vs now {now}");
    }
    let _ = std::fs::remove_dir_all(&dir);
}
