//! `wbc-eval --compare`: one table of several policies (trained ablations, checkpoints of one
//! run) or baselines from their earlier evaluations' `results.json` and `commands.csv`. They
//! must have run the same command set (seed, count), so the table compares controllers, not
//! commands; besides each one's own statistics it gives the paired means over the commands
//! every one of them completed (failures differ between controllers, and a mean over
//! different subsets mixes a controller's accuracy with which commands it survived).

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use serde::Serialize;
use serde_json::Value;

use sim_core::eval::{Summary, SUCCESS_ORI_DEG, SUCCESS_POS_CM};

use super::protocol::ControllerKind;
use super::report::{percent, COMMANDS_CSV_CORE};

/// One evaluation to compare, `LABEL=DIR[:CONTROLLER]` on the command line: the policy of an
/// earlier `--out` directory, or one of its baselines (`DIR:arm_ik`).
#[derive(Clone, Debug)]
pub struct Input {
    pub label: String,
    pub dir: PathBuf,
    pub controller: ControllerKind,
}

impl Input {
    pub fn parse(s: &str) -> Result<Self, String> {
        let Some((l, d)) = s
            .split_once('=')
            .filter(|(l, d)| !l.trim().is_empty() && !d.trim().is_empty())
        else {
            return Err(format!(
                "--compare wants LABEL=DIR[:CONTROLLER] (an earlier --out directory), not {s:?}"
            ));
        };
        let (dir, controller) = match d.rsplit_once(':') {
            Some((dir, c)) => (
                dir,
                ControllerKind::from_name(c.trim()).ok_or_else(|| {
                    let names: Vec<_> = ControllerKind::ALL.iter().map(|c| c.name()).collect();
                    format!(
                        "--compare {s:?}: controller {c:?} is none of {}",
                        names.join(", ")
                    )
                })?,
            ),
            None => (d, ControllerKind::Policy),
        };
        Ok(Self {
            label: l.trim().to_string(),
            dir: PathBuf::from(dir.trim()),
            controller,
        })
    }
}

/// What a comparison's row holds for one controller at one payload (flat terrain).
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct Cell {
    pub label: String,
    pub mass: String,
    /// The controller's own statistics, as its evaluation reported them.
    #[serde(flatten)]
    pub summary: Summary,
    /// Means over the commands every compared controller completed at this payload.
    pub paired_commands: usize,
    pub paired_pos_mean_cm: f64,
    pub paired_ori_mean_deg: f64,
}

/// Per payload, per command id: the controller's (pos cm, ori deg), `None` when it failed.
type Scores = BTreeMap<String, BTreeMap<usize, Option<(f64, f64)>>>;

struct Loaded {
    label: String,
    seed: u64,
    commands: usize,
    masses: Vec<String>,
    /// Flat-terrain summaries of the controller, per payload.
    summaries: BTreeMap<String, Summary>,
    scores: Scores,
}

fn load(input: &Input) -> Result<Loaded, String> {
    let at = |f: &str| input.dir.join(f);
    let read = |p: &Path| std::fs::read_to_string(p).map_err(|e| format!("{}: {e}", p.display()));
    let json: Value = serde_json::from_str(&read(&at("results.json"))?)
        .map_err(|e| format!("{}: {e}", at("results.json").display()))?;
    let bad = |what: &str| format!("{}: no {what}", at("results.json").display());
    let protocol = &json["protocol"];
    let seed = protocol["seed"]
        .as_u64()
        .ok_or_else(|| bad("protocol.seed"))?;
    let commands = protocol["commands"]
        .as_u64()
        .ok_or_else(|| bad("protocol.commands"))? as usize;
    let masses: Vec<String> = protocol["masses"]
        .as_array()
        .ok_or_else(|| bad("protocol.masses"))?
        .iter()
        .filter_map(|m| m.as_str().map(str::to_string))
        .collect();
    let mut summaries = BTreeMap::new();
    for row in json["results"].as_array().ok_or_else(|| bad("results"))? {
        if row["controller"] == input.controller.name()
            && row["terrain"] == "flat"
            && row["level"].is_null()
        {
            let mass = row["mass"].as_str().ok_or_else(|| bad("results[].mass"))?;
            let summary = serde_json::from_value(row.clone()).map_err(|e| {
                format!("{}: results[] ({mass}): {e}", at("results.json").display())
            })?;
            summaries.insert(mass.to_string(), summary);
        }
    }
    if summaries.is_empty() {
        return Err(format!(
            "{}: no {} on flat terrain (evaluated with --policy, --checkpoint or --baselines?)",
            at("results.json").display(),
            input.controller.name()
        ));
    }
    Ok(Loaded {
        label: input.label.clone(),
        seed,
        commands,
        masses,
        summaries,
        scores: read_scores(&read(&at("commands.csv"))?, input.controller.name())
            .map_err(|e| format!("{}: {e}", at("commands.csv").display()))?,
    })
}

/// The flat-terrain rows of `controller` in a `commands.csv`.
fn read_scores(csv: &str, controller: &str) -> Result<Scores, String> {
    let mut lines = csv.lines();
    let head = lines.next().ok_or("empty file")?;
    // Later columns were added over time; the ones read here have stayed first.
    if head
        .strip_prefix(COMMANDS_CSV_CORE)
        .is_none_or(|rest| !rest.is_empty() && !rest.starts_with(','))
    {
        return Err(format!(
            "header {head:?}, expected it to begin {COMMANDS_CSV_CORE:?}"
        ));
    }
    let mut out = Scores::new();
    for (n, line) in lines.enumerate() {
        let f: Vec<&str> = line.split(',').collect();
        if f.len() < 7 {
            return Err(format!("line {}: {} fields", n + 2, f.len()));
        }
        if f[0] != controller || f[2] != "flat" {
            continue;
        }
        let id: usize = f[4]
            .parse()
            .map_err(|_| format!("line {}: command {:?}", n + 2, f[4]))?;
        let num = |s: &str| {
            s.parse::<f64>()
                .map_err(|_| format!("line {}: {s:?} is not a number", n + 2))
        };
        let score = match (f[5], f[6]) {
            ("", "") => None,
            (p, o) => Some((num(p)?, num(o)?)),
        };
        out.entry(f[1].to_string()).or_default().insert(id, score);
    }
    Ok(out)
}

/// Builds the comparison; refuses evaluations of different command sets.
pub fn compare(inputs: &[Input]) -> Result<Vec<Cell>, String> {
    if inputs.len() < 2 {
        return Err("--compare needs at least two LABEL=DIR[:CONTROLLER] evaluations".into());
    }
    let runs = inputs.iter().map(load).collect::<Result<Vec<_>, _>>()?;
    let first = &runs[0];
    for r in &runs[1..] {
        if (r.seed, r.commands) != (first.seed, first.commands) {
            return Err(format!(
                "{} ran {} commands of seed {}, {} {} of seed {}: compare evaluations of the same \
                 command set",
                first.label, first.commands, first.seed, r.label, r.commands, r.seed
            ));
        }
    }
    let mut cells = Vec::new();
    for mass in &first.masses {
        if !runs.iter().all(|r| r.summaries.contains_key(mass)) {
            continue;
        }
        // The score of run `r` on command `id` at this payload, when it completed it (a
        // commands.csv may lack a payload its results.json has: nothing is then shared).
        let score = |r: &Loaded, id: &usize| {
            r.scores
                .get(mass)
                .and_then(|s| s.get(id).copied())
                .flatten()
        };
        // Commands every controller completed at this payload.
        let shared: Vec<usize> = first.scores.get(mass).map_or(Vec::new(), |s| {
            s.keys()
                .copied()
                .filter(|id| runs.iter().all(|r| score(r, id).is_some()))
                .collect()
        });
        for r in &runs {
            let paired: Vec<(f64, f64)> = shared.iter().filter_map(|id| score(r, id)).collect();
            let mean =
                |g: fn(&(f64, f64)) -> f64| paired.iter().map(g).sum::<f64>() / paired.len() as f64;
            cells.push(Cell {
                label: r.label.clone(),
                mass: mass.clone(),
                summary: r.summaries[mass].clone(),
                paired_commands: paired.len(),
                paired_pos_mean_cm: mean(|e| e.0),
                paired_ori_mean_deg: mean(|e| e.1),
            });
        }
    }
    if cells.is_empty() {
        return Err("the evaluations share no payload".into());
    }
    Ok(cells)
}

/// `comparison.md`.
pub fn markdown(inputs: &[Input], cells: &[Cell]) -> String {
    let mut s = String::from("# wbc-eval comparison (flat terrain)\n\n");
    for i in inputs {
        let _ = writeln!(s, "- {}: `{}`", i.label, i.dir.display());
    }
    let _ = writeln!(
        s,
        "\nPaired: means over the commands every compared controller completed at that payload.\n\n\
         | payload [kg] | controller | pos [cm] mean / median / p90 | ori [°] mean / median / p90 | \
         failed | within {SUCCESS_POS_CM} cm & {SUCCESS_ORI_DEG}° (of all) | \
         paired pos [cm] / ori [°] (commands) |\n|---|---|---|---|---|---|---|"
    );
    let n = |v: f64| {
        if v.is_finite() {
            format!("{v:.2}")
        } else {
            "—".into()
        }
    };
    for c in cells {
        let q = &c.summary;
        let _ = writeln!(
            s,
            "| {} | {} | {} / {} / {} | {} / {} / {} | {}/{} | {} | {} / {} ({}) |",
            c.mass,
            c.label,
            n(q.pos_mean_cm),
            n(q.pos_median_cm),
            n(q.pos_p90_cm),
            n(q.ori_mean_deg),
            n(q.ori_median_deg),
            n(q.ori_p90_deg),
            q.failed,
            q.commands,
            percent(q.success),
            n(c.paired_pos_mean_cm),
            n(c.paired_ori_mean_deg),
            c.paired_commands
        );
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::eval::report::COMMANDS_CSV_HEADER;

    fn eval_dir(name: &str, seed: u64, scores: &[Option<(f64, f64)>]) -> Input {
        let dir = std::env::temp_dir().join(format!("wbc-compare-{name}-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let mut csv = format!("{COMMANDS_CSV_HEADER}\n");
        for (i, s) in scores.iter().enumerate() {
            let (p, o) = s.map_or((String::new(), String::new()), |(p, o)| {
                (p.to_string(), o.to_string())
            });
            csv += &format!(
                "policy,0-2,flat,,{i},{p},{o},1.0,2.5,3.0,40,30,60,50\n\
                 arm_ik,0-2,flat,,{i},9,9,1.0,1.5,2.0,40,30,60,50\n"
            );
        }
        std::fs::write(dir.join("commands.csv"), csv).unwrap();
        let ok: Vec<f64> = scores.iter().flatten().map(|e| e.0).collect();
        let json = serde_json::json!({
            "protocol": { "seed": seed, "commands": scores.len(), "masses": ["0-2"] },
            "results": [{
                "controller": "policy", "mass": "0-2", "terrain": "flat", "level": null,
                "commands": scores.len(), "failed": scores.len() - ok.len(),
                "pos_mean_cm": ok.iter().sum::<f64>() / ok.len() as f64,
                "pos_median_cm": 0.0, "pos_p90_cm": 0.0,
                "ori_mean_deg": 0.0, "ori_median_deg": 0.0, "ori_p90_deg": 0.0,
                "success": 0.25
            }, {
                "controller": "arm_ik", "mass": "0-2", "terrain": "flat", "level": null,
                "commands": scores.len(), "failed": 0, "pos_mean_cm": 9.0,
                "pos_median_cm": 9.0, "pos_p90_cm": 9.0,
                "ori_mean_deg": 9.0, "ori_median_deg": 9.0, "ori_p90_deg": 9.0
            }]
        });
        std::fs::write(dir.join("results.json"), json.to_string()).unwrap();
        Input {
            label: name.into(),
            dir,
            controller: ControllerKind::Policy,
        }
    }

    #[test]
    fn pairs_over_the_commands_all_completed() {
        let a = eval_dir("a", 0, &[Some((1.0, 10.0)), Some((3.0, 30.0)), None]);
        let b = eval_dir("b", 0, &[None, Some((5.0, 50.0)), Some((7.0, 70.0))]);
        let cells = compare(&[a.clone(), b.clone()]).unwrap();
        assert_eq!(cells.len(), 2);
        // Own means over different subsets; paired over command 1 alone.
        assert_eq!(cells[0].summary.pos_mean_cm, 2.0);
        assert_eq!(cells[1].summary.pos_mean_cm, 6.0);
        assert_eq!(cells[0].paired_commands, 1);
        assert_eq!(
            (cells[0].paired_pos_mean_cm, cells[0].paired_ori_mean_deg),
            (3.0, 30.0)
        );
        assert_eq!(
            (cells[1].paired_pos_mean_cm, cells[1].paired_ori_mean_deg),
            (5.0, 50.0)
        );
        let md = markdown(&[a.clone(), b.clone()], &cells);
        assert!(
            md.contains("| 0-2 | b |") && md.contains("| 25.0 % | 5.00 / 50.00 (1)"),
            "{md}"
        );
        // A baseline of the same evaluation: every command completed, scored 9.
        let ik = Input {
            label: "ik".into(),
            controller: ControllerKind::ArmIk,
            ..a.clone()
        };
        let cells = compare(&[a.clone(), ik.clone()]).unwrap();
        assert_eq!(
            (cells[1].summary.pos_mean_cm, cells[1].summary.failed),
            (9.0, 0)
        );
        assert_eq!(cells[1].paired_commands, 2);
        assert_eq!(cells[1].paired_pos_mean_cm, 9.0);
        // Its results.json predates the success share: unknown, shown as a dash.
        assert!(cells[1].summary.success.is_nan());
        assert!(markdown(&[a.clone(), ik], &cells).contains("| 0/3 | — |"));
        // A commands.csv written before the trunk-speed and geometry columns reads the same.
        let csv = std::fs::read_to_string(b.dir.join("commands.csv")).unwrap();
        let v1: String = std::iter::once(COMMANDS_CSV_CORE.to_string())
            .chain(csv.lines().skip(1).map(|l| {
                let f: Vec<&str> = l.split(',').collect();
                f[..8].join(",")
            }))
            .map(|l| l + "\n")
            .collect();
        std::fs::write(b.dir.join("commands.csv"), v1).unwrap();
        let again = compare(&[a.clone(), b.clone()]).unwrap();
        assert_eq!(again[1].paired_pos_mean_cm, 5.0);
        assert_eq!(again[1].summary.pos_mean_cm, 6.0);
        // A header that only shares a prefix with the core columns is not one of ours.
        let renamed = csv.replacen("added_mass_kg", "added_mass_kgs", 1);
        std::fs::write(b.dir.join("commands.csv"), renamed).unwrap();
        let e = compare(&[a, b]).unwrap_err();
        assert!(e.contains("expected it to begin"), "{e}");
    }

    #[test]
    fn a_controller_that_failed_everything_compares_as_nan() {
        let a = eval_dir("ok", 0, &[Some((1.0, 1.0)), Some((2.0, 2.0))]);
        let b = eval_dir("none", 0, &[None, None]);
        let cells = compare(&[a, b]).unwrap();
        // results.json holds null for the failed policy's statistics (JSON has no NaN).
        assert!(cells[1].summary.pos_mean_cm.is_nan());
        assert_eq!(cells[1].summary.failed, 2);
        assert_eq!(cells[0].paired_commands, 0);
        assert!(cells[0].paired_pos_mean_cm.is_nan());
    }

    #[test]
    fn a_payload_missing_from_commands_csv_shares_nothing() {
        let a = eval_dir("full", 0, &[Some((1.0, 1.0))]);
        let b = eval_dir("rows-lost", 0, &[Some((2.0, 2.0))]);
        std::fs::write(
            b.dir.join("commands.csv"),
            format!("{COMMANDS_CSV_HEADER}\n"),
        )
        .unwrap();
        let cells = compare(&[a, b]).unwrap();
        assert_eq!(cells[0].paired_commands, 0);
        assert_eq!(cells[1].summary.pos_mean_cm, 2.0);
    }

    #[test]
    fn refuses_different_command_sets_and_bad_input() {
        let a = eval_dir("s0", 0, &[Some((1.0, 1.0))]);
        let b = eval_dir("s1", 1, &[Some((1.0, 1.0))]);
        let e = compare(&[a.clone(), b]).unwrap_err();
        assert!(e.contains("same command set"), "{e}");
        assert!(compare(std::slice::from_ref(&a)).is_err());
        assert!(Input::parse("nodir").is_err());
        assert!(Input::parse("=x").is_err());
        let i = Input::parse("pos-only = runs/x").unwrap();
        assert_eq!(
            (i.label.as_str(), i.dir.as_path()),
            ("pos-only", Path::new("runs/x"))
        );
        assert!(Input::parse("x=runs/x:lqr").unwrap_err().contains("arm_ik"));
        let ik = Input::parse("ik=runs/x:arm_ik").unwrap();
        assert_eq!(
            (ik.dir.as_path(), ik.controller),
            (Path::new("runs/x"), ControllerKind::ArmIk)
        );
        let missing = Input::parse("m=/nonexistent/eval").unwrap();
        let e = compare(&[a, missing]).unwrap_err();
        assert!(e.contains("/nonexistent/eval/results.json"), "{e}");
    }
}
