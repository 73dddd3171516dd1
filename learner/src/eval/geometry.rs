//! Where the error is: a flat-ground evaluation's commands binned by where each target lay
//! when it was drawn (`sim_core::task::CommandStart`), its height above the ground and its
//! horizontal radius from the trunk. Far targets need the trunk and legs, low ones a crouch;
//! these bins are where sessions 23–26 (docs/RESULTS.md) found the policy's error, and
//! `results.md` now gives them for every evaluation instead of a script over `commands.csv`.
//! The commands are also grouped by what each needs of a robot that keeps its feet
//! (`sim_core::task::reach`): the arm alone, the trunk too, or a step.

use std::fmt::Write as _;

use serde::Serialize;
use sim_core::eval::{summarize, Summary, SUCCESS_ORI_DEG, SUCCESS_POS_CM};
use sim_core::task::reach::Need;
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

/// One [`Need`] class of one flat run.
#[derive(Clone, Debug, Serialize)]
pub struct NeedRow {
    pub controller: ControllerKind,
    pub mass: String,
    pub need: Need,
    #[serde(flatten)]
    pub summary: Summary,
    /// This class's part of the run's summed position error over completed commands.
    pub pos_error_share: f64,
    /// The mean error [cm], [°] of its completed commands at their window's first and last
    /// step: arriving late or settling off (NaN when none completed).
    pub first_pos_cm: f64,
    pub first_ori_deg: f64,
    pub last_pos_cm: f64,
    pub last_ori_deg: f64,
}

/// A group's summary and its part of `total`, the run's summed position error.
fn summarize_share(recs: &[CommandRecord], total: f64) -> (Summary, f64) {
    let pos: f64 = recs.iter().filter_map(|c| c.errors()).map(|e| e.0).sum();
    let share = if total > 0.0 { pos / total } else { f64::NAN };
    (summarize(recs), share)
}

fn total_pos(r: &EvalRun) -> f64 {
    r.records
        .iter()
        .filter_map(|c| c.errors())
        .map(|e| e.0)
        .sum()
}

/// Every bin of every flat run, in run order, then measure, then bin.
pub fn geometry_rows(runs: &[EvalRun]) -> Vec<GeometryRow> {
    let mut v = Vec::new();
    for r in runs.iter().filter(|r| matches!(r.setup, Setup::Flat)) {
        let total = total_pos(r);
        for m in Measure::ALL {
            let edges = m.edges();
            let mut bins: Vec<Vec<CommandRecord>> = vec![Vec::new(); edges.len()];
            for c in &r.records {
                bins[m.bin(m.of(&c.start))].push(c.clone());
            }
            for (k, recs) in bins.iter().enumerate() {
                let (summary, pos_error_share) = summarize_share(recs, total);
                v.push(GeometryRow {
                    controller: r.controller,
                    mass: r.mass.to_string(),
                    measure: m,
                    bin_cm: (edges[k], edges.get(k + 1).copied()),
                    summary,
                    pos_error_share,
                });
            }
        }
    }
    v
}

/// Every need class of every run that carries the classes (flat ones), in run order.
/// Commands without a class (none from the command set) are left out of the classes but not
/// of the total the shares are of.
pub fn need_rows(runs: &[EvalRun]) -> Vec<NeedRow> {
    let mut v = Vec::new();
    for r in runs.iter().filter(|r| !r.needs.is_empty()) {
        let total = total_pos(r);
        for need in Need::ALL {
            let recs: Vec<CommandRecord> = r
                .records
                .iter()
                .filter(|c| c.id.and_then(|i| r.needs.get(i)) == Some(&need))
                .cloned()
                .collect();
            let (summary, pos_error_share) = summarize_share(&recs, total);
            let windows: Vec<_> = recs.iter().filter_map(|c| c.window).collect();
            let mean = |f: fn(&sim_core::task::WindowMeans) -> f64| {
                windows.iter().map(f).sum::<f64>() / windows.len() as f64
            };
            v.push(NeedRow {
                controller: r.controller,
                mass: r.mass.to_string(),
                need,
                summary,
                pos_error_share,
                first_pos_cm: 100.0 * mean(|w| w.first_pos),
                first_ori_deg: mean(|w| w.first_ori_deg),
                last_pos_cm: 100.0 * mean(|w| w.last_pos),
                last_ori_deg: mean(|w| w.last_ori_deg),
            });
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

/// One table's group (a bin or a class) for each controller: its label, and per controller
/// (the lead first) the summary and share if it has the group.
struct Group<'a> {
    label: String,
    of: Vec<Option<(&'a Summary, f64)>>,
    /// A cell after the lead's share, where the table has that column.
    extra: Option<String>,
}

/// A table of `groups`: the lead controller's full figures, every other controller's means.
fn table(
    s: &mut String,
    first: &str,
    extra: Option<&str>,
    ctrls: &[ControllerKind],
    groups: &[Group],
) {
    let (lead, others) = ctrls.split_first().expect("a table has a controller");
    let mut head = vec![
        first.to_string(),
        "commands".into(),
        format!("{} pos mean / median [cm]", lead.title()),
        "ori mean [°]".into(),
        "failed".into(),
        format!("within {SUCCESS_POS_CM} cm & {SUCCESS_ORI_DEG}°"),
        "share of pos error".into(),
    ];
    head.extend(extra.map(String::from));
    head.extend(others.iter().map(|c| format!("{} pos / ori", c.title())));
    let _ = writeln!(s, "| {} |", head.join(" | "));
    let _ = writeln!(s, "|{}", "---|".repeat(head.len()));
    for g in groups {
        let Some((q, share)) = g.of[0] else { continue };
        let mut cells = vec![
            g.label.clone(),
            q.commands.to_string(),
            format!("{} / {}", num(q.pos_mean_cm), num(q.pos_median_cm)),
            num(q.ori_mean_deg),
            q.failed.to_string(),
            percent(q.success),
            percent(share),
        ];
        if extra.is_some() {
            cells.push(g.extra.clone().unwrap_or_else(|| "—".into()));
        }
        for o in &g.of[1..] {
            cells.push(match o {
                Some((o, _)) => format!("{} / {}", num(o.pos_mean_cm), num(o.ori_mean_deg)),
                None => "—".into(),
            });
        }
        let _ = writeln!(s, "| {} |", cells.join(" | "));
    }
    let _ = writeln!(s);
}

/// The controllers of `mass`'s rows in order of appearance.
fn controllers<'a>(
    rows: impl Iterator<Item = (&'a str, ControllerKind)>,
    mass: &str,
) -> Vec<ControllerKind> {
    let mut v = Vec::new();
    for (m, c) in rows {
        if m == mass && !v.contains(&c) {
            v.push(c);
        }
    }
    v
}

/// The `results.md` section: per payload and measure, one row per bin with the policy's
/// figures (or the first controller's, for baselines only) and every other controller's mean;
/// then per payload the same by what the command needs.
pub fn markdown(s: &mut String, rows: &[GeometryRow], needs: &[NeedRow]) {
    if rows.is_empty() && needs.is_empty() {
        return;
    }
    let _ = writeln!(
        s,
        "## Where the error is, flat terrain: by where each target lay when it was drawn\n"
    );
    let mut masses: Vec<&str> = Vec::new();
    for m in rows
        .iter()
        .map(|r| &r.mass)
        .chain(needs.iter().map(|r| &r.mass))
    {
        if !masses.contains(&m.as_str()) {
            masses.push(m);
        }
    }
    for mass in masses {
        let ctrls = controllers(rows.iter().map(|r| (r.mass.as_str(), r.controller)), mass);
        for m in Measure::ALL.into_iter().filter(|_| !ctrls.is_empty()) {
            let _ = writeln!(s, "### payload {}, {}\n", mass_label_kg(mass), m.title());
            let bins = rows.iter().filter(|r| r.mass == mass && r.measure == m);
            let groups: Vec<Group> = bins
                .clone()
                .filter(|r| r.controller == ctrls[0])
                .map(|r| Group {
                    label: bin_label(r.bin_cm),
                    of: ctrls
                        .iter()
                        .map(|c| {
                            bins.clone()
                                .find(|o| o.controller == *c && o.bin_cm == r.bin_cm)
                                .map(|o| (&o.summary, o.pos_error_share))
                        })
                        .collect(),
                    extra: None,
                })
                .collect();
            table(s, "bin", None, &ctrls, &groups);
        }
        let ctrls = controllers(needs.iter().map(|r| (r.mass.as_str(), r.controller)), mass);
        if !ctrls.is_empty() {
            let _ = writeln!(
                s,
                "### payload {}, what the command needs of a robot that keeps its feet\n",
                mass_label_kg(mass)
            );
            let of_mass = needs.iter().filter(|r| r.mass == mass);
            let groups: Vec<Group> = Need::ALL
                .iter()
                .map(|&need| {
                    let of = |c: ControllerKind| {
                        of_mass
                            .clone()
                            .find(|o| o.controller == c && o.need == need)
                    };
                    Group {
                        label: need.title().into(),
                        of: ctrls
                            .iter()
                            .map(|&c| of(c).map(|o| (&o.summary, o.pos_error_share)))
                            .collect(),
                        extra: of(ctrls[0]).map(|o| {
                            format!(
                                "{} / {} → {} / {}",
                                num(o.first_pos_cm),
                                num(o.first_ori_deg),
                                num(o.last_pos_cm),
                                num(o.last_ori_deg)
                            )
                        }),
                    }
                })
                .collect();
            table(
                s,
                "needs",
                Some("window's first → last step, pos [cm] / ori [°]"),
                &ctrls,
                &groups,
            );
        }
    }
    let _ = writeln!(
        s,
        "Each command is binned by its own controller's trunk and ground when it was drawn, so \
         a bin's count can differ by a few commands between controllers; the count shown is \
         the first column's. What a command needs is solved kinematically (no control) for the \
         robot in its default stance on flat ground, the same for every controller: met within \
         {} cm and {}° by the arm alone, by the whole body with every foot kept, or by neither \
         (`sim_core::task::reach`; `cargo run --release -p sim-core --example reach` prints \
         the solves).\n",
        sim_core::task::reach::MET_POS * 100.0,
        sim_core::task::reach::MET_ORI_DEG,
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
                first_pos: 2.0 * pos,
                first_ori_deg: 3.0,
                last_pos: 0.5 * pos,
                last_ori_deg: 0.5,
                ..Default::default()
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

    /// The policy's run on flat ground at 0–2 kg.
    fn flat_run(records: Vec<CommandRecord>, needs: Vec<Need>) -> EvalRun {
        EvalRun {
            controller: ControllerKind::Policy,
            mass: MassSpec::Uniform(0.0, 2.0),
            setup: Setup::Flat,
            records,
            missing: 0,
            course: Course::new(200, 0.02),
            needs,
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
        let run = flat_run(records, Vec::new());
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
        markdown(&mut md, &rows, &[]);
        assert!(!md.contains("needs of a robot"), "{md}");
        assert!(
            md.contains("| < 20 | 2 | 6.00 / 6.00 | 1.00 | 0 | 50.0 % | 75.0 % |"),
            "{md}"
        );
        assert!(
            md.contains("| ≥ 100 | 2 | 4.00 / 4.00 | 1.00 | 1 | 50.0 % | 25.0 % |"),
            "{md}"
        );
    }

    #[test]
    fn commands_are_grouped_by_what_their_index_needs() {
        let with_id = |id: Option<usize>, pos: Option<f64>| CommandRecord {
            id,
            ..record(0.5, 0.5, pos)
        };
        let records = vec![
            with_id(Some(0), Some(0.02)),
            with_id(Some(1), Some(0.10)),
            with_id(Some(2), None), // failed: counted, not in the means
            with_id(Some(3), Some(0.08)),
            with_id(None, Some(0.20)), // not from the set: no class, still in the total
        ];
        let run = flat_run(
            records,
            vec![Need::Arm, Need::Step, Need::Step, Need::Trunk],
        );
        let rows = need_rows(std::slice::from_ref(&run));
        let by: Vec<(Need, usize, usize)> = rows
            .iter()
            .map(|r| (r.need, r.summary.commands, r.summary.failed))
            .collect();
        assert_eq!(
            by,
            [(Need::Arm, 1, 0), (Need::Trunk, 1, 0), (Need::Step, 2, 1)]
        );
        // Shares of 0.40 m summed: 0.02, 0.08 and 0.10.
        let shares: Vec<f64> = rows.iter().map(|r| r.pos_error_share).collect();
        for (got, want) in shares.iter().zip([0.05, 0.2, 0.25]) {
            assert!((got - want).abs() < 1e-12, "{shares:?}");
        }
        // A run without classes (off flat ground) has no rows.
        let bare = EvalRun {
            needs: Vec::new(),
            ..run
        };
        assert!(need_rows(std::slice::from_ref(&bare)).is_empty());

        let mut md = String::new();
        markdown(&mut md, &[], &rows);
        assert!(
            md.contains("what the command needs of a robot that keeps its feet"),
            "{md}"
        );
        assert!(
            md.contains(
                "| a step | 2 | 10.00 / 10.00 | 1.00 | 1 | 0.0 % | 25.0 % | 20.00 / 3.00 → 5.00 / 0.50 |"
            ),
            "{md}"
        );
    }
}
