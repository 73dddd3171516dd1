//! PNG figures with plotters' bitmap backend.
//!
//! Text goes through plotters' `ab_glyph` feature, which reads no system font: we register a
//! TrueType file found at run time (`--font`, `$WBC_FONT`, or DejaVu Sans from the Debian
//! package `fonts-dejavu-core` and its usual places on other systems). Without one the figures
//! are still drawn, without any text, and a warning says so.

use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::register_font;

use sim_core::eval::CoursePoint;

use super::curves::Scalars;
use super::protocol::{ControllerKind, EvalRun, MassSpec, Setup};
use super::report::{PAPER_ORI_DEG, PAPER_POS_CM};

/// Where a sans-serif TTF usually is.
const FONT_CANDIDATES: &[&str] = &[
    "/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf",
    "/usr/share/fonts/dejavu/DejaVuSans.ttf",
    "/usr/share/fonts/TTF/DejaVuSans.ttf",
    "/usr/share/fonts/dejavu-sans-fonts/DejaVuSans.ttf",
    "/usr/local/share/fonts/DejaVuSans.ttf",
    "/System/Library/Fonts/Supplemental/Arial.ttf",
    "/Library/Fonts/Arial.ttf",
];

static FONT: OnceLock<Option<PathBuf>> = OnceLock::new();

/// Registers the font once (the first call decides); returns the file used, if any.
pub fn init_font(explicit: Option<&Path>) -> Option<PathBuf> {
    FONT.get_or_init(|| {
        let env = std::env::var_os("WBC_FONT").map(PathBuf::from);
        let candidates = explicit
            .map(Path::to_path_buf)
            .into_iter()
            .chain(env)
            .chain(FONT_CANDIDATES.iter().map(PathBuf::from));
        for p in candidates {
            let Ok(bytes) = std::fs::read(&p) else {
                continue;
            };
            // plotters keeps a `&'static` font: the bytes live for the whole process.
            let bytes: &'static [u8] = Box::leak(bytes.into_boxed_slice());
            if register_font("sans-serif", FontStyle::Normal, bytes).is_ok() {
                return Some(p);
            }
            tracing::warn!(path = %p.display(), "not a usable TrueType font");
        }
        tracing::warn!(
            "no TrueType font found (install fonts-dejavu-core, or pass --font / set WBC_FONT); \
             figures are drawn without text"
        );
        None
    })
    .clone()
}

fn has_text() -> bool {
    FONT.get().is_some_and(|f| f.is_some())
}

fn font(size: u32) -> TextStyle<'static> {
    ("sans-serif", size).into_font().into()
}

fn err<E: std::fmt::Display>(e: E) -> String {
    e.to_string()
}

pub fn color(c: ControllerKind) -> RGBColor {
    match c {
        ControllerKind::Policy => RGBColor(31, 119, 180),
        ControllerKind::PolicyBaseHeld => RGBColor(44, 160, 44),
        ControllerKind::ArmIk => RGBColor(255, 127, 14),
        ControllerKind::SmoothArmIk => RGBColor(188, 189, 34),
        ControllerKind::ArmRate => RGBColor(23, 190, 207),
        ControllerKind::WholeBodyIk => RGBColor(148, 103, 189),
        ControllerKind::Zero => RGBColor(110, 110, 110),
    }
}

/// The legend every figure draws: white box, black border, 14 px labels.
fn draw_legend<'a, DB: DrawingBackend + 'a, CT: CoordTranslate>(
    chart: &mut ChartContext<'a, DB, CT>,
    at: SeriesLabelPosition,
) -> Result<(), String> {
    chart
        .configure_series_labels()
        .label_font(font(14))
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .position(at)
        .draw()
        .map_err(err)
}

/// A legend key: a short line in the series' colour.
fn line_key(col: RGBColor) -> impl Fn((i32, i32)) -> PathElement<(i32, i32)> {
    move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], col.stroke_width(3))
}

const PAPER_COLOR: RGBColor = RGBColor(214, 39, 40);

/// Successful commands' (position [cm], orientation [deg]) errors.
fn errors(runs: &[&EvalRun]) -> (Vec<f64>, Vec<f64>) {
    let mut p = Vec::new();
    let mut o = Vec::new();
    for r in runs {
        for e in r.records.iter().filter_map(|r| r.errors()) {
            p.push(e.0 * 100.0);
            o.push(e.1);
        }
    }
    (p, o)
}

/// A log axis range covering `values` (whole decades, at least one).
fn log_range(values: impl Iterator<Item = f64>) -> (f64, f64) {
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for v in values.filter(|v| v.is_finite() && *v > 0.0) {
        lo = lo.min(v);
        hi = hi.max(v);
    }
    if !lo.is_finite() {
        return (0.1, 100.0);
    }
    let lo = 10f64.powf(lo.max(1e-4).log10().floor());
    let hi = 10f64.powf(hi.log10().ceil()).max(lo * 10.0);
    (lo, hi)
}

fn quantile(sorted: &[f64], q: f64) -> f64 {
    if sorted.is_empty() {
        return f64::NAN;
    }
    let at = q * (sorted.len() - 1) as f64;
    let (a, b) = (at.floor() as usize, at.ceil() as usize);
    sorted[a] + (sorted[b] - sorted[a]) * (at - a as f64)
}

/// The set-up Table I uses: flat when it was run, otherwise the first.
fn primary_setup(runs: &[EvalRun]) -> Option<&Setup> {
    runs.iter()
        .map(|r| &r.setup)
        .find(|s| **s == Setup::Flat)
        .or(runs.first().map(|r| &r.setup))
}

/// What a figure's primary set-up is called in its captions.
fn setup_label(primary: &Setup) -> &'static str {
    if *primary == Setup::Flat {
        "flat"
    } else {
        "all terrains"
    }
}

fn controllers(runs: &[EvalRun]) -> Vec<ControllerKind> {
    let mut v: Vec<ControllerKind> = runs.iter().map(|r| r.controller).collect();
    v.sort();
    v.dedup();
    v
}

fn masses(runs: &[EvalRun]) -> Vec<MassSpec> {
    let mut v: Vec<MassSpec> = Vec::new();
    for r in runs {
        if !v.contains(&r.mass) {
            v.push(r.mass);
        }
    }
    v
}

fn mass_name(m: MassSpec) -> String {
    match m {
        MassSpec::Uniform(lo, hi) => format!("{lo}–{hi} kg"),
        MassSpec::Fixed(x) => format!("{x} kg"),
    }
}

type Area<'a> = DrawingArea<BitMapBackend<'a>, Shift>;

/// Histogram (fraction of commands per logarithmic bin) of each controller's errors.
fn histogram_panel(
    area: &Area,
    title: &str,
    unit: &str,
    series: &[(ControllerKind, Vec<f64>, usize)],
) -> Result<(), String> {
    let (lo, hi) = log_range(series.iter().flat_map(|s| s.1.iter().copied()));
    let bins = 30usize;
    let edge = |i: usize| lo * (hi / lo).powf(i as f64 / bins as f64);
    let mut hist = Vec::new();
    let mut ymax = 0.01f64;
    for (c, v, total) in series {
        let mut h = vec![0usize; bins];
        for &x in v {
            let i = (((x.max(lo) / lo).ln() / (hi / lo).ln()) * bins as f64).floor() as isize;
            h[i.clamp(0, bins as isize - 1) as usize] += 1;
        }
        let f: Vec<f64> = h
            .iter()
            .map(|&n| n as f64 / (*total).max(1) as f64)
            .collect();
        ymax = ymax.max(f.iter().cloned().fold(0.0, f64::max));
        hist.push((*c, f));
    }
    let text = has_text();
    let mut b = ChartBuilder::on(area);
    b.margin(12);
    if text {
        b.caption(title, font(20))
            .x_label_area_size(40)
            .y_label_area_size(55);
    }
    let mut chart = b
        .build_cartesian_2d((lo..hi).log_scale(), 0.0..ymax * 1.4)
        .map_err(err)?;
    let mut mesh = chart.configure_mesh();
    mesh.light_line_style(WHITE.mix(0.0));
    if text {
        mesh.x_desc(format!("error [{unit}] (log scale)"))
            .y_desc("fraction of commands")
            .label_style(font(14))
            .x_label_formatter(&|x| format!("{x}"));
    }
    mesh.draw().map_err(err)?;
    for (c, f) in &hist {
        let col = color(*c);
        chart
            .draw_series(
                f.iter()
                    .enumerate()
                    .filter(|(_, &y)| y > 0.0)
                    .map(|(i, &y)| {
                        Rectangle::new([(edge(i), 0.0), (edge(i + 1), y)], col.mix(0.25).filled())
                    }),
            )
            .map_err(err)?;
        let mut outline = vec![(edge(0), 0.0)];
        for (i, &y) in f.iter().enumerate() {
            outline.push((edge(i), y));
            outline.push((edge(i + 1), y));
        }
        outline.push((edge(bins), 0.0));
        let s = chart
            .draw_series(std::iter::once(PathElement::new(
                outline,
                col.stroke_width(2),
            )))
            .map_err(err)?;
        if text {
            s.label(c.title()).legend(line_key(col));
        }
    }
    if text {
        draw_legend(&mut chart, SeriesLabelPosition::UpperRight)?;
    }
    Ok(())
}

/// Box plots: one group per category, one box per controller (box = quartiles, line = median,
/// whiskers = 5th–95th percentile, × = mean). `data[category][controller]`.
fn box_panel(
    area: &Area,
    title: &str,
    unit: &str,
    categories: &[String],
    ctrls: &[ControllerKind],
    data: &[Vec<Vec<f64>>],
) -> Result<(), String> {
    let (lo, hi) = log_range(data.iter().flatten().flatten().copied());
    // A decade of headroom for the legend.
    let hi = hi * 10.0;
    let n = categories.len().max(1);
    let text = has_text();
    let mut b = ChartBuilder::on(area);
    b.margin(12);
    if text {
        b.caption(title, font(20))
            .x_label_area_size(40)
            .y_label_area_size(55);
    }
    let mut chart = b
        .build_cartesian_2d(-0.5..n as f64 - 0.5, (lo..hi).log_scale())
        .map_err(err)?;
    let cats = categories.to_vec();
    let fmt = move |x: &f64| {
        let i = x.round();
        if (x - i).abs() < 1e-6 && i >= 0.0 && (i as usize) < cats.len() {
            cats[i as usize].clone()
        } else {
            String::new()
        }
    };
    let mut mesh = chart.configure_mesh();
    mesh.disable_x_mesh().x_labels(n);
    if text {
        mesh.y_desc(format!("error [{unit}] (log scale)"))
            .label_style(font(14))
            .x_label_formatter(&fmt)
            .y_label_formatter(&|y| format!("{y}"));
    }
    mesh.draw().map_err(err)?;
    let w = 0.8 / ctrls.len().max(1) as f64;
    for (ci, &c) in ctrls.iter().enumerate() {
        let col = color(c);
        let mut elements: Vec<DynElement<'static, BitMapBackend, (f64, f64)>> = Vec::new();
        for (k, per) in data.iter().enumerate() {
            let mut v: Vec<f64> = per[ci].iter().map(|x| x.max(lo)).collect();
            if v.is_empty() {
                continue;
            }
            v.sort_by(f64::total_cmp);
            let x0 = k as f64 - 0.4 + ci as f64 * w + 0.1 * w;
            let x1 = x0 + 0.8 * w;
            let xm = 0.5 * (x0 + x1);
            let (q1, med, q3) = (quantile(&v, 0.25), quantile(&v, 0.5), quantile(&v, 0.75));
            let (p5, p95) = (quantile(&v, 0.05), quantile(&v, 0.95));
            let mean = v.iter().sum::<f64>() / v.len() as f64;
            elements.push(Rectangle::new([(x0, q1), (x1, q3)], col.mix(0.35).filled()).into_dyn());
            elements.push(Rectangle::new([(x0, q1), (x1, q3)], col.stroke_width(2)).into_dyn());
            elements.push(
                PathElement::new(vec![(x0, med), (x1, med)], BLACK.stroke_width(2)).into_dyn(),
            );
            elements
                .push(PathElement::new(vec![(xm, q3), (xm, p95)], col.stroke_width(2)).into_dyn());
            elements
                .push(PathElement::new(vec![(xm, q1), (xm, p5)], col.stroke_width(2)).into_dyn());
            for y in [p5, p95] {
                elements.push(
                    PathElement::new(
                        vec![(xm - 0.25 * w, y), (xm + 0.25 * w, y)],
                        col.stroke_width(2),
                    )
                    .into_dyn(),
                );
            }
            elements.push(Cross::new((xm, mean.max(lo)), 5, BLACK.stroke_width(2)).into_dyn());
        }
        let s = chart.draw_series(elements).map_err(err)?;
        if text {
            s.label(c.title()).legend(move |(x, y)| {
                Rectangle::new([(x, y - 5), (x + 20, y + 5)], col.mix(0.5).filled())
            });
        }
    }
    if text {
        draw_legend(&mut chart, SeriesLabelPosition::UpperLeft)?;
    }
    Ok(())
}

/// `error_distribution.png` (after the paper's Fig. 3): histograms of position and orientation
/// error per controller at the first payload on flat ground; box plots per payload; and, when
/// other terrains were run, box plots per terrain kind.
pub fn error_distribution(runs: &[EvalRun], path: &Path) -> Result<(), String> {
    let Some(primary) = primary_setup(runs) else {
        return Err("no runs to plot".into());
    };
    let ctrls = controllers(runs);
    let ms = masses(runs);
    let kinds: Vec<String> = {
        let mut v = Vec::new();
        for r in runs {
            match &r.setup {
                Setup::Flat => {
                    if !v.contains(&"flat".to_string()) {
                        v.push("flat".to_string())
                    }
                }
                Setup::Grid { kinds, .. } => {
                    for k in kinds {
                        if !v.contains(&k.name().to_string()) {
                            v.push(k.name().to_string());
                        }
                    }
                }
            }
        }
        v
    };
    let rows = 2 + usize::from(kinds.len() > 1);
    let root = BitMapBackend::new(path, (1400, 460 * rows as u32)).into_drawing_area();
    root.fill(&WHITE).map_err(err)?;
    let panels = root.split_evenly((rows, 2));
    let of = |c: ControllerKind, m: MassSpec, s: &Setup| -> Vec<&EvalRun> {
        runs.iter()
            .filter(|r| r.controller == c && r.mass == m && r.setup == *s)
            .collect()
    };
    let where_ = setup_label(primary);
    // Row 1: histograms at the first payload.
    let m0 = ms[0];
    for (j, (what, unit)) in [("position", "cm"), ("orientation", "deg")]
        .into_iter()
        .enumerate()
    {
        let series: Vec<(ControllerKind, Vec<f64>, usize)> = ctrls
            .iter()
            .map(|&c| {
                let rs = of(c, m0, primary);
                let (p, o) = errors(&rs);
                let total = rs.iter().map(|r| r.records.len()).sum();
                (c, if j == 0 { p } else { o }, total)
            })
            .collect();
        histogram_panel(
            &panels[j],
            &format!("{what} error, {where_}, payload {}", mass_name(m0)),
            unit,
            &series,
        )?;
    }
    // Row 2: per payload.
    let cats: Vec<String> = ms.iter().map(|&m| mass_name(m)).collect();
    for (j, (what, unit)) in [("position", "cm"), ("orientation", "deg")]
        .into_iter()
        .enumerate()
    {
        let data: Vec<Vec<Vec<f64>>> = ms
            .iter()
            .map(|&m| {
                ctrls
                    .iter()
                    .map(|&c| {
                        let (p, o) = errors(&of(c, m, primary));
                        if j == 0 {
                            p
                        } else {
                            o
                        }
                    })
                    .collect()
            })
            .collect();
        box_panel(
            &panels[2 + j],
            &format!("{what} error per payload, {where_}"),
            unit,
            &cats,
            &ctrls,
            &data,
        )?;
    }
    // Row 3: per terrain kind at the first payload.
    if rows == 3 {
        for (j, (what, unit)) in [("position", "cm"), ("orientation", "deg")]
            .into_iter()
            .enumerate()
        {
            let data: Vec<Vec<Vec<f64>>> = kinds
                .iter()
                .map(|k| {
                    ctrls
                        .iter()
                        .map(|&c| {
                            let mut v = Vec::new();
                            for r in runs.iter().filter(|r| r.controller == c && r.mass == m0) {
                                for rec in &r.records {
                                    if r.setup.kind_of(rec.col).name() == k {
                                        if let Some(e) = rec.errors() {
                                            v.push(if j == 0 { e.0 * 100.0 } else { e.1 });
                                        }
                                    }
                                }
                            }
                            v
                        })
                        .collect()
                })
                .collect();
            box_panel(
                &panels[4 + j],
                &format!(
                    "{what} error per terrain (all levels), payload {}",
                    mass_name(m0)
                ),
                unit,
                &kinds,
                &ctrls,
                &data,
            )?;
        }
    }
    root.present().map_err(err)?;
    Ok(())
}

/// `error_vs_mass.png`: mean position and orientation error vs added end-effector mass per
/// controller (a uniform range is drawn at its middle with a bar over the range), with the
/// paper's 0–2 kg figure.
pub fn error_vs_mass(runs: &[EvalRun], path: &Path) -> Result<(), String> {
    let Some(primary) = primary_setup(runs) else {
        return Err("no runs to plot".into());
    };
    let ctrls = controllers(runs);
    let ms = masses(runs);
    let root = BitMapBackend::new(path, (1400, 520)).into_drawing_area();
    root.fill(&WHITE).map_err(err)?;
    let panels = root.split_evenly((1, 2));
    let text = has_text();
    let xmin = ms
        .iter()
        .map(|m| m.range()[0])
        .fold(f64::INFINITY, f64::min)
        - 0.3;
    let xmax = ms
        .iter()
        .map(|m| m.range()[1])
        .fold(f64::NEG_INFINITY, f64::max)
        + 0.3;
    for (j, (what, unit, paper)) in [
        ("position", "cm", PAPER_POS_CM),
        ("orientation", "deg", PAPER_ORI_DEG),
    ]
    .into_iter()
    .enumerate()
    {
        // (controller, [(mass, mean)]).
        let mut lines: Vec<(ControllerKind, Vec<(MassSpec, f64)>)> = Vec::new();
        for &c in &ctrls {
            let mut pts = Vec::new();
            for &m in &ms {
                let rs: Vec<&EvalRun> = runs
                    .iter()
                    .filter(|r| r.controller == c && r.mass == m && r.setup == *primary)
                    .collect();
                let (p, o) = errors(&rs);
                let v = if j == 0 { p } else { o };
                if !v.is_empty() {
                    pts.push((m, v.iter().sum::<f64>() / v.len() as f64));
                }
            }
            lines.push((c, pts));
        }
        let (lo, hi) = log_range(
            lines
                .iter()
                .flat_map(|l| l.1.iter().map(|p| p.1))
                .chain(std::iter::once(paper)),
        );
        let mut b = ChartBuilder::on(&panels[j]);
        b.margin(12);
        if text {
            b.caption(
                format!("mean {what} error vs payload ({})", setup_label(primary)),
                font(20),
            )
            .x_label_area_size(40)
            .y_label_area_size(55);
        }
        let mut chart = b
            .build_cartesian_2d(xmin..xmax, (lo..hi).log_scale())
            .map_err(err)?;
        let mut mesh = chart.configure_mesh();
        if text {
            mesh.x_desc("added end-effector mass [kg]")
                .y_desc(format!("mean error [{unit}] (log scale)"))
                .label_style(font(14))
                .y_label_formatter(&|y| format!("{y}"));
        }
        mesh.draw().map_err(err)?;
        for (c, pts) in &lines {
            let col = color(*c);
            let fixed: Vec<(f64, f64)> = pts
                .iter()
                .filter(|p| !p.0.is_uniform())
                .map(|p| (p.0.x(), p.1))
                .collect();
            let s = chart
                .draw_series(LineSeries::new(fixed.clone(), col.stroke_width(2)))
                .map_err(err)?;
            if text {
                s.label(c.title()).legend(line_key(col));
            }
            chart
                .draw_series(fixed.iter().map(|&p| Circle::new(p, 5, col.filled())))
                .map_err(err)?;
            for (m, v) in pts.iter().filter(|p| p.0.is_uniform()) {
                let [a, b] = m.range();
                chart
                    .draw_series([
                        PathElement::new(vec![(a, *v), (b, *v)], col.stroke_width(2)),
                        PathElement::new(vec![(a, *v * 0.9), (a, *v / 0.9)], col.stroke_width(2)),
                        PathElement::new(vec![(b, *v * 0.9), (b, *v / 0.9)], col.stroke_width(2)),
                    ])
                    .map_err(err)?;
                chart
                    .draw_series(std::iter::once(Rectangle::new(
                        [(m.x() - 0.06, *v * 0.93), (m.x() + 0.06, *v / 0.93)],
                        col.filled(),
                    )))
                    .map_err(err)?;
            }
        }
        if ms.contains(&MassSpec::Uniform(0.0, 2.0)) {
            let s = chart
                .draw_series(std::iter::once(TriangleMarker::new(
                    (1.0, paper),
                    8,
                    PAPER_COLOR.filled(),
                )))
                .map_err(err)?;
            if text {
                s.label("paper, policy, 0–2 kg")
                    .legend(|(x, y)| TriangleMarker::new((x + 10, y), 6, PAPER_COLOR.filled()));
            }
        }
        if text {
            draw_legend(&mut chart, SeriesLabelPosition::UpperLeft)?;
        }
    }
    root.present().map_err(err)?;
    Ok(())
}

/// `error_vs_time.png`: each controller's mean error over command time (the commands still
/// running at each step) on the primary set-up at the first payload, the tracking window
/// (from `window_from` [s]) shaded.
pub fn error_vs_time(runs: &[EvalRun], window_from: f64, path: &Path) -> Result<(), String> {
    let Some(primary) = primary_setup(runs) else {
        return Err("no runs to plot".into());
    };
    let mass = masses(runs)[0];
    // (controller, its course's points), each course read once.
    let picked: Vec<(ControllerKind, Vec<CoursePoint>)> = runs
        .iter()
        .filter(|r| r.setup == *primary && r.mass == mass)
        .map(|r| (r.controller, r.course.points()))
        .collect();
    let end = picked
        .iter()
        .filter_map(|(_, pts)| pts.last().map(|p| p.time))
        .fold(0.0, f64::max)
        .max(window_from)
        + 0.1;
    let root = BitMapBackend::new(path, (1400, 520)).into_drawing_area();
    root.fill(&WHITE).map_err(err)?;
    let panels = root.split_evenly((1, 2));
    let text = has_text();
    for (j, (what, unit)) in [("position", "cm"), ("orientation", "deg")]
        .into_iter()
        .enumerate()
    {
        let lines: Vec<(ControllerKind, Vec<(f64, f64)>)> = picked
            .iter()
            .map(|(c, pts)| {
                let v = |p: &CoursePoint| {
                    if j == 0 {
                        p.pos_mean_cm
                    } else {
                        p.ori_mean_deg
                    }
                };
                (*c, pts.iter().map(|p| (p.time, v(p))).collect())
            })
            .collect();
        let top = lines
            .iter()
            .flat_map(|l| l.1.iter().map(|p| p.1))
            .filter(|v| v.is_finite())
            .fold(1.0, f64::max)
            * 1.05;
        let mut b = ChartBuilder::on(&panels[j]);
        b.margin(12);
        if text {
            b.caption(
                format!(
                    "mean {what} error over the command ({}, {})",
                    setup_label(primary),
                    mass_name(mass)
                ),
                font(20),
            )
            .x_label_area_size(40)
            .y_label_area_size(55);
        }
        let mut chart = b.build_cartesian_2d(0.0..end, 0.0..top).map_err(err)?;
        let mut mesh = chart.configure_mesh();
        if text {
            mesh.x_desc("time since the command was drawn [s] (shaded: tracking window)")
                .y_desc(format!("mean error [{unit}]"))
                .label_style(font(14));
        }
        mesh.draw().map_err(err)?;
        chart
            .draw_series(std::iter::once(Rectangle::new(
                [(window_from, 0.0), (end, top)],
                RGBColor(200, 200, 200).mix(0.3).filled(),
            )))
            .map_err(err)?;
        for (c, pts) in &lines {
            let col = color(*c);
            let s = chart
                .draw_series(LineSeries::new(pts.clone(), col.stroke_width(2)))
                .map_err(err)?;
            if text {
                s.label(c.title()).legend(line_key(col));
            }
        }
        if text {
            draw_legend(&mut chart, SeriesLabelPosition::UpperRight)?;
        }
    }
    root.present().map_err(err)?;
    Ok(())
}

/// The training curves `training_curves.png` shows: (tag, title, scale).
pub const CURVES: [(&str, &str, f64); 4] = [
    ("command/pos_error_m", "command position error [cm]", 100.0),
    (
        "command/ori_error_deg",
        "command orientation error [deg]",
        1.0,
    ),
    ("episode/return", "episode return", 1.0),
    ("curriculum/level", "mean terrain level", 1.0),
];

/// `training_curves.png`: the four curves vs samples; a tag that was not logged gets an empty
/// panel saying so. Returns the tags found.
pub fn training_curves(scalars: &Scalars, path: &Path) -> Result<Vec<String>, String> {
    let root = BitMapBackend::new(path, (1400, 900)).into_drawing_area();
    root.fill(&WHITE).map_err(err)?;
    let panels = root.split_evenly((2, 2));
    let text = has_text();
    let mut found = Vec::new();
    for ((tag, title, scale), area) in CURVES.iter().zip(&panels) {
        let pts: Vec<(f64, f64)> = scalars
            .get(*tag)
            .map(|v| {
                v.iter()
                    .filter(|p| p.1.is_finite())
                    .map(|&(s, y)| (s, y * scale))
                    .collect()
            })
            .unwrap_or_default();
        if pts.is_empty() {
            if text {
                area.draw(&Text::new(
                    format!("{title}: not logged ({tag})"),
                    (40, 40),
                    font(18),
                ))
                .map_err(err)?;
            }
            continue;
        }
        found.push(tag.to_string());
        let (mut x0, mut x1) = (pts[0].0, pts[pts.len() - 1].0);
        if x1 - x0 < 1e-9 {
            let pad = (0.1 * x0.abs()).max(1.0);
            (x0, x1) = (x0 - pad, x1 + pad);
        }
        let (mut y0, mut y1) = pts.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |a, p| {
            (a.0.min(p.1), a.1.max(p.1))
        });
        if y1 - y0 < 1e-9 {
            y0 -= 0.5;
            y1 += 0.5;
        }
        let pad = 0.05 * (y1 - y0);
        let mut b = ChartBuilder::on(area);
        b.margin(12);
        if text {
            b.caption(*title, font(20))
                .x_label_area_size(40)
                .y_label_area_size(60);
        }
        let mut chart = b
            .build_cartesian_2d(x0..x1, (y0 - pad)..(y1 + pad))
            .map_err(err)?;
        let mut mesh = chart.configure_mesh();
        if text {
            mesh.x_desc("samples")
                .label_style(font(14))
                .x_label_formatter(&|x| fmt_count(*x));
        }
        mesh.draw().map_err(err)?;
        let col = color(ControllerKind::Policy);
        if pts.len() < 40 {
            chart
                .draw_series(pts.iter().map(|&p| Circle::new(p, 4, col.filled())))
                .map_err(err)?;
        }
        chart
            .draw_series(LineSeries::new(pts, col.stroke_width(2)))
            .map_err(err)?;
    }
    root.present().map_err(err)?;
    Ok(found)
}

/// `1.2M`, `350k`, `12`.
fn fmt_count(x: f64) -> String {
    let a = x.abs();
    if a >= 1e9 {
        format!("{:.1}G", x / 1e9)
    } else if a >= 1e6 {
        format!("{:.1}M", x / 1e6)
    } else if a >= 1e3 {
        format!("{:.0}k", x / 1e3)
    } else {
        format!("{x:.0}")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn log_ranges_cover_whole_decades() {
        assert_eq!(log_range([0.5, 3.0].into_iter()), (0.1, 10.0));
        assert_eq!(log_range([2.0].into_iter()), (1.0, 10.0));
        assert_eq!(log_range(std::iter::empty()), (0.1, 100.0));
        assert_eq!(fmt_count(1_500_000.0), "1.5M");
    }
}
