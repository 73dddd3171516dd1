//! Where the error is: a flat-ground evaluation's commands binned by where each target lay
//! when it was drawn (`sim_core::task::CommandStart`), its height above the ground and its
//! horizontal radius from the trunk. Far targets need the trunk and legs, low ones a crouch;
//! these bins are where sessions 23–26 (docs/RESULTS.md) found the policy's error, and
//! `results.md` now gives them for every evaluation instead of a script over `commands.csv`.

use std::fmt::Write as _;

use serde::Serialize;
use sim_core::eval::{summarize, Summary, SUCCESS_ORI_DEG, SUCCESS_POS_CM};
use sim_core::task::{CommandRecord, CommandStart};

use super::protocol::{ControllerKind, EvalRun, Setup};
use super::report::{mass_label_kg, num, percent};

/// What a command is binned by.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Measure {
    /// The target above the highest ground near it [cm].
    Height,
    /// The target's horizontal distance from the trunk [cm].
    Radius,
}

impl Measure {
    pub const ALL: [Measure; 2] = [Measure::Height, Measure::Radius];

    /// Lower edges [cm]; each bin runs to the next edge, the last one is open. Values below the
    /// first edge (a target under the ground's highest point nearby) fall in the first bin.
    pub fn edges(self) -> &'static [f64] {
        match self {
            Measure::Height => &[0.0, 20.0, 40.0, 60.0, 80.0, 100.0],
            Measure::Radius => &[0.0, 40.0, 60.0, 80.0, 100.0],
        }
    }

    fn of(self, s: &CommandStart) -> f64 {
        100.0
            * match self {
                Measure::Height => s.height,
                Measure::Radius => s.radius,
            }
    }

    fn title(self) -> &'static str {
        match self {
            Measure::Height => "target's height above the ground [cm]",
            Measure::Radius => "target's radius from the trunk [cm]",
        }
    }

    /// The bin `v` falls in.
    fn bin(self, v: f64) -> usize {
        let e = self.edges();
        e.iter().rposition(|&lo| v >= lo).unwrap_or(0)
    }
}

/// One bin of one flat run.
#[derive(Clone, Debug, Serialize)]
pub struct GeometryRow {
    pub controller: ControllerKind,
    pub mass: String,
    pub measure: Measure,
    /// `[lo, hi)` [cm]; `hi` is `null` for the last, open bin.
    pub bin_cm: (f64, Option<f64>),
    #[serde(flatten)]
    pub summary: Summary,
    /// This bin's part of the run's summed position error over completed commands: where the
    /// mean comes from.
    pub pos_error_share: f64,
}

/// Every bin of every flat run, in run order, then measure, then bin.
pub fn geometry_rows(runs: &[EvalRun]) -> Vec<GeometryRow> {
    let mut v = Vec::new();
    for r in runs.iter().filter(|r| matches!(r.setup, Setup::Flat)) {
        let total: f64 = r
            .records
            .iter()
            .filter_map(|c| c.errors())
            .map(|e| e.0)
            .sum();
        for m in Measure::ALL {
            let edges = m.edges();
            let mut bins: Vec<Vec<CommandRecord>> = vec![Vec::new(); edges.len()];
            for c in &r.records {
                bins[m.bin(m.of(&c.start))].push(c.clone());
            }
            for (k, recs) in bins.iter().enumerate() {
                let pos: f64 = recs.iter().filter_map(|c| c.errors()).map(|e| e.0).sum();
                v.push(GeometryRow {
                    controller: r.controller,
                    mass: r.mass.to_string(),
                    measure: m,
                    bin_cm: (edges[k], edges.get(k + 1).copied()),
                    summary: summarize(recs),
                    pos_error_share: if total > 0.0 { pos / total } else { f64::NAN },
                });
            }
        }
    }
    v
}

fn bin_label((lo, hi): (f64, Option<f64>)) -> String {
    match hi {
        Some(hi) if lo == 0.0 => format!("< {hi}"),
        Some(hi) => format!("{lo}–{hi}"),
        None => format!("≥ {lo}"),
    }
}

/// The `results.md` section: per payload and measure, one row per bin with the policy's
/// figures (or the first controller's, for baselines only) and every other controller's mean.
pub fn markdown(s: &mut String, rows: &[GeometryRow]) {
    if rows.is_empty() {
        return;
    }
    let _ = writeln!(
        s,
        "## Where the error is, flat terrain: by where each target lay when it was drawn\n"
    );
    let mut masses: Vec<&str> = Vec::new();
    for r in rows {
        if !masses.contains(&r.mass.as_str()) {
            masses.push(&r.mass);
        }
    }
    for mass in masses {
        let of_mass: Vec<&GeometryRow> = rows.iter().filter(|r| r.mass == mass).collect();
        let mut ctrls: Vec<ControllerKind> = Vec::new();
        for r in &of_mass {
            if !ctrls.contains(&r.controller) {
                ctrls.push(r.controller);
            }
        }
        let (lead, others) = ctrls.split_first().expect("rows of this mass exist");
        for m in Measure::ALL {
            let _ = writeln!(s, "### payload {}, {}\n", mass_label_kg(mass), m.title());
            let mut head = vec![
                "bin".to_string(),
                "commands".into(),
                format!("{} pos mean / median [cm]", lead.title()),
                "ori mean [°]".into(),
                "failed".into(),
                format!("within {SUCCESS_POS_CM} cm & {SUCCESS_ORI_DEG}°"),
                "share of pos error".into(),
            ];
            head.extend(others.iter().map(|c| format!("{} pos / ori", c.title())));
            let _ = writeln!(s, "| {} |", head.join(" | "));
            let _ = writeln!(s, "|{}", "---|".repeat(head.len()));
            let bins = of_mass.iter().filter(|r| r.measure == m);
            for r in bins.clone().filter(|r| r.controller == *lead) {
                let q = &r.summary;
                let mut cells = vec![
                    bin_label(r.bin_cm),
                    q.commands.to_string(),
                    format!("{} / {}", num(q.pos_mean_cm), num(q.pos_median_cm)),
                    num(q.ori_mean_deg),
                    q.failed.to_string(),
                    percent(q.success),
                    percent(r.pos_error_share),
                ];
                for c in others {
                    cells.push(
                        match bins
                            .clone()
                            .find(|o| o.controller == *c && o.bin_cm == r.bin_cm)
                        {
                            Some(o) => format!(
                                "{} / {}",
                                num(o.summary.pos_mean_cm),
                                num(o.summary.ori_mean_deg)
                            ),
                            None => "—".into(),
                        },
                    );
                }
                let _ = writeln!(s, "| {} |", cells.join(" | "));
            }
            let _ = writeln!(s);
        }
    }
    let _ = writeln!(
        s,
        "Each command is binned by its own controller's trunk and ground when it was drawn, so \
         a bin's count can differ by a few commands between controllers; the count shown is \
         the first column's.\n"
    );
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::eval::protocol::MassSpec;
    use sim_core::eval::Course;
    use sim_core::task::WindowMeans;

    fn record(height: f64, radius: f64, pos: Option<f64>) -> CommandRecord {
        CommandRecord {
            id: None,
            window: pos.map(|pos| WindowMeans {
                pos,
                ori_deg: 1.0,
                trunk_lin: 0.0,
                trunk_ang: 0.0,
            }),
            level: 0,
            col: 0,
            added_mass: 0.0,
            start: CommandStart {
                height,
                radius,
                ..Default::default()
            },
        }
    }

    #[test]
    fn commands_fall_in_the_bin_of_their_geometry_and_shares_sum_to_one() {
        let records = vec![
            record(-0.05, 0.3, Some(0.10)), // under the ground's top: first height bin
            record(0.15, 0.5, Some(0.02)),
            record(1.5, 1.2, Some(0.04)),
            record(1.0, 1.0, None), // exactly on an edge: the upper bin; failed
        ];
        let run = EvalRun {
            controller: ControllerKind::Policy,
            mass: MassSpec::Uniform(0.0, 2.0),
            setup: Setup::Flat,
            records,
            missing: 0,
            course: Course::new(200, 0.02),
        };
        let rows = geometry_rows(std::slice::from_ref(&run));
        let height: Vec<&GeometryRow> = rows
            .iter()
            .filter(|r| r.measure == Measure::Height)
            .collect();
        assert_eq!(height.len(), Measure::Height.edges().len());
        let counts: Vec<usize> = height.iter().map(|r| r.summary.commands).collect();
        assert_eq!(counts, [2, 0, 0, 0, 0, 2]);
        assert_eq!(height[5].summary.failed, 1);
        assert_eq!(height[5].bin_cm, (100.0, None));
        // 0.10 + 0.02 of 0.16 in the first bin, 0.04 in the last.
        assert!((height[0].pos_error_share - 0.75).abs() < 1e-12);
        assert!((height[0].summary.pos_mean_cm - 6.0).abs() < 1e-9);
        let radius: Vec<usize> = rows
            .iter()
            .filter(|r| r.measure == Measure::Radius)
            .map(|r| r.summary.commands)
            .collect();
        assert_eq!(radius, [1, 1, 0, 0, 2]);
        let share: f64 = rows
            .iter()
            .filter(|r| r.measure == Measure::Radius && r.pos_error_share.is_finite())
            .map(|r| r.pos_error_share)
            .sum();
        assert!((share - 1.0).abs() < 1e-12);

        let mut md = String::new();
        markdown(&mut md, &rows);
        assert!(
            md.contains("| < 20 | 2 | 6.00 / 6.00 | 1.00 | 0 | 50.0 % | 75.0 % |"),
            "{md}"
        );
        assert!(
            md.contains("| ≥ 100 | 2 | 4.00 / 4.00 | 1.00 | 1 | 50.0 % | 25.0 % |"),
            "{md}"
        );
    }
}
