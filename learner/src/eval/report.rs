//! The written results: `results.json` (every summary), `results.md` (a Table-I-like table and
//! per-terrain tables) and `commands.csv` (one row per scored command, for custom plots).
//! Nothing time- or machine-dependent goes into these files, so the same inputs and seed give
//! byte-identical files.

use std::fmt::Write as _;

use serde::Serialize;
use sim_core::eval::{summarize, CoursePoint, Summary, SUCCESS_ORI_DEG, SUCCESS_POS_CM};

use super::geometry::{self, GeometryRow, NeedRow};
use super::protocol::{groups, ControllerKind, EvalRun, MassSpec, Setup};

/// The paper's Table I figure we compare against: the policy at the training payload range.
pub const PAPER_MASS: &str = "0-2";
pub const PAPER_POS_CM: f64 = 0.83;
pub const PAPER_ORI_DEG: f64 = 3.45;
pub const PAPER_SOURCE: &str = "Portela et al., ICRA 2025, Table I (0-2 kg payload)";

#[derive(Clone, Debug, Serialize)]
pub struct ProtocolInfo {
    pub commands: usize,
    pub seed: u64,
    /// Envs run in parallel per set-up (the grid rounds up to a multiple of its cells).
    pub envs: Vec<(String, usize)>,
    pub masses: Vec<String>,
    pub terrains: Vec<String>,
    pub levels: usize,
    pub controllers: Vec<String>,
    pub command_period_s: f64,
    pub tracking_window_s: f64,
    pub randomization: String,
    pub observation_noise: bool,
    pub curriculum: bool,
    /// `RunConfig::hash` of the run config the evaluation was built from.
    pub run_config_hash: String,
}

#[derive(Clone, Debug, Default, Serialize)]
pub struct PolicyInfo {
    /// `bundle`, `checkpoint` or `none` (baselines only).
    pub kind: String,
    pub path: String,
    pub iteration: Option<u64>,
    pub training_config_hash: Option<String>,
    pub obs_dim: Option<usize>,
    pub hidden_dims: Option<Vec<usize>>,
    pub action_dim: Option<usize>,
}

#[derive(Clone, Debug, Serialize)]
pub struct Row {
    pub controller: ControllerKind,
    /// `"0-2"` (uniform per episode) or `"2.5"` (fixed) [kg].
    pub mass: String,
    pub mass_range_kg: [f64; 2],
    pub terrain: String,
    /// `null`: every level of the terrain.
    pub level: Option<usize>,
    #[serde(flatten)]
    pub summary: Summary,
}

#[derive(Clone, Debug, Serialize)]
pub struct PaperRef {
    pub mass: &'static str,
    pub pos_mean_cm: f64,
    pub ori_mean_deg: f64,
    pub source: &'static str,
}

#[derive(Clone, Debug, Serialize)]
pub struct Results {
    pub protocol: ProtocolInfo,
    pub policy: PolicyInfo,
    pub paper: PaperRef,
    pub results: Vec<Row>,
    /// Each run's error over command time at [`COURSE_TIMES`] (every step: `course.csv`).
    pub courses: Vec<CourseRow>,
    /// Each flat run's commands binned by where the target lay ([`geometry`]).
    pub geometry: Vec<GeometryRow>,
    /// Each flat run's commands by what they need of a robot that keeps its feet.
    pub needs: Vec<NeedRow>,
}

/// Times into a command [s] that `results.md` and `results.json` give the error at: the
/// command's start, 1 s, the window's opening (2 s), 3 s and its last step (any time past the
/// end gives the last step).
pub const COURSE_TIMES: [f64; 5] = [0.0, 1.0, 2.0, 3.0, f64::INFINITY];

#[derive(Clone, Debug, Serialize)]
pub struct CourseRow {
    pub controller: ControllerKind,
    pub mass: String,
    /// The set-up's name: `flat`, or the grid of the other terrain kinds.
    pub setup: String,
    /// At each of [`COURSE_TIMES`]; `null` where no command ran then.
    pub points: Vec<Option<CoursePoint>>,
}

pub fn course_rows(runs: &[EvalRun]) -> Vec<CourseRow> {
    runs.iter()
        .map(|r| CourseRow {
            controller: r.controller,
            mass: r.mass.to_string(),
            setup: r.setup.name(),
            points: COURSE_TIMES.iter().map(|&t| r.course.at(t)).collect(),
        })
        .collect()
}

/// The columns of `course.csv`.
pub const COURSE_CSV_HEADER: &str = "controller,mass,setup,time_s,pos_cm,ori_deg,commands";

/// One row per run and control step of a command: the mean error of the commands running at
/// that time since their start (`sim_core::eval::Course`).
pub fn course_csv(runs: &[EvalRun]) -> String {
    let mut s = format!("{COURSE_CSV_HEADER}\n");
    for r in runs {
        for p in r.course.points() {
            let _ = writeln!(
                s,
                "{},{},\"{}\",{:.2},{:.4},{:.4},{}",
                r.controller.name(),
                r.mass,
                r.setup.name(),
                p.time,
                p.pos_mean_cm,
                p.ori_mean_deg,
                p.commands
            );
        }
    }
    s
}

pub fn rows(runs: &[EvalRun]) -> Vec<Row> {
    let mut v = Vec::new();
    for r in runs {
        for g in groups(r) {
            v.push(Row {
                controller: r.controller,
                mass: r.mass.to_string(),
                mass_range_kg: r.mass.range(),
                terrain: g.terrain,
                level: g.level,
                summary: summarize(&g.records),
            });
        }
    }
    v
}

pub fn results(protocol: ProtocolInfo, policy: PolicyInfo, runs: &[EvalRun]) -> Results {
    Results {
        protocol,
        policy,
        paper: PaperRef {
            mass: PAPER_MASS,
            pos_mean_cm: PAPER_POS_CM,
            ori_mean_deg: PAPER_ORI_DEG,
            source: PAPER_SOURCE,
        },
        results: rows(runs),
        courses: course_rows(runs),
        geometry: geometry::geometry_rows(runs),
        needs: geometry::need_rows(runs),
    }
}

/// The first columns of `commands.csv`, the ones `compare` reads back: every file written
/// since they were set (before session 22 added the trunk speeds, session 23 the command's
/// geometry) starts with them.
pub const COMMANDS_CSV_CORE: &str =
    "controller,mass,terrain,level,command,pos_cm,ori_deg,added_mass_kg";

/// The columns of `commands.csv`: [`COMMANDS_CSV_CORE`], the trunk's window speeds, where
/// the command lay when it was drawn (`CommandStart`), and what it needs (`reach`).
pub const COMMANDS_CSV_HEADER: &str = "controller,mass,terrain,level,command,pos_cm,ori_deg,\
     added_mass_kg,trunk_cm_s,trunk_deg_s,reach_cm,turn_deg,radius_cm,height_cm,needs,\
     first_pos_cm,first_ori_deg,last_pos_cm,last_ori_deg,trunk_plan_cm,trunk_plan_deg";

/// One row per command: controller, mass, terrain, level, command index, errors (empty when
/// the command failed), the added mass of its episode, the trunk's mean linear and angular
/// speed over the window (empty when the command failed), and the command's geometry when it
/// was drawn: end effector to target distance and angle, the target's horizontal distance
/// from the trunk and its height above the ground; then what it needs of a robot that keeps
/// its feet (`arm`, `trunk`, `step`; empty off flat ground), and the errors at the window's
/// first and last step (empty when the command failed), and the trunk's distance from the
/// command's planned trunk pose at the window's last step (empty when the run's config plans
/// none: its `trunk_plan` reward term off).
pub fn commands_csv(runs: &[EvalRun]) -> String {
    let mut s = format!("{COMMANDS_CSV_HEADER}\n");
    for r in runs {
        for rec in &r.records {
            let (terrain, level) = match &r.setup {
                Setup::Flat => ("flat".to_string(), String::new()),
                s @ Setup::Grid { .. } => (s.kind_of(rec.col).name().into(), rec.level.to_string()),
            };
            let [p, o, v, w, fp, fo, lp, lo] = match rec.window {
                Some(m) => [
                    m.pos * 100.0,
                    m.ori_deg,
                    m.trunk_lin * 100.0,
                    m.trunk_ang.to_degrees(),
                    m.first_pos * 100.0,
                    m.first_ori_deg,
                    m.last_pos * 100.0,
                    m.last_ori_deg,
                ]
                .map(|x| format!("{x:.4}")),
                None => Default::default(),
            };
            let [tp, tr] = match rec.window.and_then(|m| m.trunk_plan_last) {
                Some((p, r)) => [format!("{:.4}", p * 100.0), format!("{r:.4}")],
                None => Default::default(),
            };
            let g = &rec.start;
            let _ = writeln!(
                s,
                "{},{},{terrain},{level},{},{p},{o},{:.4},{v},{w},{:.2},{:.2},{:.2},{:.2},{},{fp},{fo},{lp},{lo},{tp},{tr}",
                r.controller.name(),
                r.mass,
                rec.id.map(|i| i.to_string()).unwrap_or_default(),
                rec.added_mass,
                g.reach * 100.0,
                g.turn.to_degrees(),
                g.radius * 100.0,
                g.height * 100.0,
                rec.id
                    .and_then(|i| r.needs.get(i))
                    .map(|n| n.name())
                    .unwrap_or_default(),
            );
        }
    }
    s
}

/// The error over command time on flat ground, one row per controller and payload.
fn course_table(s: &mut String, res: &Results) {
    let flat: Vec<&CourseRow> = res.courses.iter().filter(|c| c.setup == "flat").collect();
    if flat.is_empty() {
        return;
    }
    let _ = writeln!(
        s,
        "## Error over command time, flat terrain: mean pos [cm] / ori [°] of the commands \
         running\n"
    );
    let head: Vec<String> = COURSE_TIMES
        .iter()
        .map(|&t| {
            if t == 0.0 {
                "start".to_string()
            } else if t.is_finite() {
                format!("{t} s")
            } else {
                "last step".into()
            }
        })
        .collect();
    let _ = writeln!(s, "| controller | payload [kg] | {} |", head.join(" | "));
    let _ = writeln!(s, "|---|---|{}", "---|".repeat(head.len()));
    for c in flat {
        let cells: Vec<String> = c
            .points
            .iter()
            .map(|p| match p {
                Some(p) => format!("{} / {}", num(p.pos_mean_cm), num(p.ori_mean_deg)),
                None => "—".into(),
            })
            .collect();
        let _ = writeln!(
            s,
            "| {} | {} | {} |",
            c.controller.title(),
            mass_label(&c.mass),
            cells.join(" | ")
        );
    }
    let _ = writeln!(
        s,
        "\nThe start is each command's error when it is drawn; the tracking window is the last {} s \
         of {} s. A command that fails drops out from then on.\n",
        res.protocol.tracking_window_s, res.protocol.command_period_s
    );
}

pub(crate) fn num(v: f64) -> String {
    if v.is_finite() {
        format!("{v:.2}")
    } else {
        "—".into()
    }
}

fn mass_label(m: &str) -> String {
    match MassSpec::parse(m) {
        Ok(MassSpec::Uniform(lo, hi)) => format!("{lo}–{hi} (uniform)"),
        _ => m.to_string(),
    }
}

/// `0–2 kg (uniform)`, `2.5 kg`.
pub(crate) fn mass_label_kg(m: &str) -> String {
    match MassSpec::parse(m) {
        Ok(MassSpec::Uniform(lo, hi)) => format!("{lo}–{hi} kg (uniform)"),
        _ => format!("{m} kg"),
    }
}

fn find<'a>(
    rows: &'a [Row],
    c: ControllerKind,
    mass: &str,
    terrain: &str,
    level: Option<usize>,
) -> Option<&'a Row> {
    rows.iter()
        .find(|r| r.controller == c && r.mass == mass && r.terrain == terrain && r.level == level)
}

/// The columns after the policy's own, in order: every other controller.
const BASELINE_COLUMNS: &[ControllerKind] = ControllerKind::ALL.split_at(1).1;

/// A share as a percentage; `—` where it is not known (NaN).
pub(crate) fn percent(v: f64) -> String {
    if v.is_finite() {
        format!("{:.1} %", v * 100.0)
    } else {
        "—".into()
    }
}

fn failed(s: &Summary) -> String {
    format!("{}/{}", s.failed, s.commands)
}

/// `results.md`.
pub fn markdown(res: &Results) -> String {
    let p = &res.protocol;
    let rows = &res.results;
    let has = |c: ControllerKind| p.controllers.iter().any(|n| n == c.name());
    let mut s = String::new();
    let _ = writeln!(s, "# wbc-eval results\n");
    let source = match res.policy.kind.as_str() {
        "none" => "none (baselines only)".to_string(),
        k => format!(
            "{k} `{}`{}{}",
            res.policy.path,
            res.policy
                .iteration
                .map(|i| format!(", iteration {i}"))
                .unwrap_or_default(),
            res.policy
                .hidden_dims
                .as_ref()
                .map(|h| format!(", actor MLP {h:?}"))
                .unwrap_or_default()
        ),
    };
    let _ = writeln!(s, "- Policy: {source}");
    let _ = writeln!(
        s,
        "- Protocol: {} commands (seed {}), each scored by its mean position and orientation error \
         over the last {} s of its {} s; randomization {}; observation noise {}; curriculum {}.",
        p.commands,
        p.seed,
        p.tracking_window_s,
        p.command_period_s,
        p.randomization,
        if p.observation_noise { "on" } else { "off" },
        if p.curriculum { "on" } else { "off" },
    );
    let _ = writeln!(
        s,
        "- Envs: {}; run config `{}`.",
        p.envs
            .iter()
            .map(|(n, e)| format!("{e} on {n}"))
            .collect::<Vec<_>>()
            .join(", "),
        p.run_config_hash
    );
    let _ = writeln!(
        s,
        "- Failed: commands whose episode ended (knee or base contact, physics failure) before \
         their window closed; they are excluded from the error statistics, and count as misses \
         in the share within {SUCCESS_POS_CM} cm & {SUCCESS_ORI_DEG}°.\n"
    );

    let masses = &p.masses;
    if p.terrains.iter().any(|t| t == "flat") {
        let _ = writeln!(
            s,
            "## Table I: end-effector tracking error vs payload, flat terrain\n"
        );
        let mut head = vec!["payload [kg]".to_string()];
        if has(ControllerKind::Policy) {
            head.push("policy pos [cm] mean / median / p90".into());
            head.push("policy ori [°] mean / median / p90".into());
            head.push("policy failed".into());
            head.push(format!(
                "policy within {SUCCESS_POS_CM} cm & {SUCCESS_ORI_DEG}° (of all)"
            ));
        }
        for &c in BASELINE_COLUMNS {
            if has(c) {
                head.push(format!(
                    "{} pos [cm] / ori [°] (failed; within {SUCCESS_POS_CM} cm & {SUCCESS_ORI_DEG}°)",
                    c.title()
                ));
            }
        }
        head.push("paper pos [cm] / ori [°]".into());
        let _ = writeln!(s, "| {} |", head.join(" | "));
        let _ = writeln!(s, "|{}", "---|".repeat(head.len()));
        for m in masses {
            let mut cells = vec![mass_label(m)];
            if has(ControllerKind::Policy) {
                match find(rows, ControllerKind::Policy, m, "flat", None) {
                    Some(r) => {
                        let q = &r.summary;
                        cells.push(format!(
                            "{} / {} / {}",
                            num(q.pos_mean_cm),
                            num(q.pos_median_cm),
                            num(q.pos_p90_cm)
                        ));
                        cells.push(format!(
                            "{} / {} / {}",
                            num(q.ori_mean_deg),
                            num(q.ori_median_deg),
                            num(q.ori_p90_deg)
                        ));
                        cells.push(failed(q));
                        cells.push(percent(q.success));
                    }
                    None => cells.extend(["—".into(), "—".into(), "—".into(), "—".into()]),
                }
            }
            for &c in BASELINE_COLUMNS {
                if has(c) {
                    cells.push(match find(rows, c, m, "flat", None) {
                        Some(r) => format!(
                            "{} / {} ({}; {})",
                            num(r.summary.pos_mean_cm),
                            num(r.summary.ori_mean_deg),
                            failed(&r.summary),
                            percent(r.summary.success)
                        ),
                        None => "—".into(),
                    });
                }
            }
            cells.push(if m == PAPER_MASS {
                format!("{PAPER_POS_CM} / {PAPER_ORI_DEG}")
            } else {
                "—".into()
            });
            let _ = writeln!(s, "| {} |", cells.join(" | "));
        }
        let _ = writeln!(
            s,
            "\nThe paper's figure ({PAPER_SOURCE}) is the policy's mean error; its other rows are \
             not reproduced here.\n"
        );
    }

    let grid_terrains: Vec<&String> = p.terrains.iter().filter(|t| *t != "flat").collect();
    if !grid_terrains.is_empty() {
        let ctrls: Vec<ControllerKind> = std::iter::once(ControllerKind::Policy)
            .chain(BASELINE_COLUMNS.iter().copied().filter(|c| !c.holds_base()))
            .filter(|&c| has(c))
            .collect();
        let _ = writeln!(
            s,
            "## Per terrain kind (all {} levels), mean pos [cm] / ori [°] (failed)\n",
            p.levels
        );
        for m in masses {
            let _ = writeln!(s, "### payload {}\n", mass_label_kg(m));
            let _ = writeln!(
                s,
                "| terrain | {} |",
                ctrls
                    .iter()
                    .map(|c| c.title())
                    .collect::<Vec<_>>()
                    .join(" | ")
            );
            let _ = writeln!(s, "|---|{}", "---|".repeat(ctrls.len()));
            for t in &grid_terrains {
                let cells: Vec<String> = ctrls
                    .iter()
                    .map(|&c| match find(rows, c, m, t, None) {
                        Some(r) => format!(
                            "{} / {} ({})",
                            num(r.summary.pos_mean_cm),
                            num(r.summary.ori_mean_deg),
                            failed(&r.summary)
                        ),
                        None => "—".into(),
                    })
                    .collect();
                let _ = writeln!(s, "| {t} | {} |", cells.join(" | "));
            }
            let _ = writeln!(s);
        }
        let m = &masses[0];
        for &c in &ctrls {
            let _ = writeln!(
                s,
                "### {} per level, payload {}: mean pos [cm] / ori [°] (failed)\n",
                c.title(),
                mass_label_kg(m)
            );
            let _ = writeln!(
                s,
                "| terrain | {} |",
                (0..p.levels)
                    .map(|l| format!("level {l}"))
                    .collect::<Vec<_>>()
                    .join(" | ")
            );
            let _ = writeln!(s, "|---|{}", "---|".repeat(p.levels));
            for t in &grid_terrains {
                let cells: Vec<String> = (0..p.levels)
                    .map(|l| match find(rows, c, m, t, Some(l)) {
                        Some(r) if r.summary.commands > 0 => format!(
                            "{} / {} ({})",
                            num(r.summary.pos_mean_cm),
                            num(r.summary.ori_mean_deg),
                            failed(&r.summary)
                        ),
                        _ => "—".into(),
                    })
                    .collect();
                let _ = writeln!(s, "| {t} | {} |", cells.join(" | "));
            }
            let _ = writeln!(s);
        }
        let _ = writeln!(
            s,
            "Evaluation commands are used as drawn (the env applies no terrain-clearance \
             resampling to queued commands), so on rough terrain some targets may lie close to or \
             below the ground.\n"
        );
    }
    course_table(&mut s, res);
    geometry::markdown(&mut s, &res.geometry, &res.needs);
    let _ = writeln!(
        s,
        "Figures: `error_distribution.png`, `error_vs_mass.png`, `error_vs_time.png` (and \
         `training_curves.png` with --run-dir). Every summary: `results.json`; every command: \
         `commands.csv`; the error at every step of a command: `course.csv`."
    );
    s
}
