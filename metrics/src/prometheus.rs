//! Counters and gauges, rendered in the Prometheus text exposition format 0.0.4.

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::sync::{Arc, Mutex, MutexGuard};

/// The `# TYPE` of a metric family.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum MetricKind {
    /// Monotonic; only increased by [`Registry::counter_add`].
    Counter,
    /// Set (or moved) freely by [`Registry::gauge_set`] / [`Registry::gauge_add`].
    Gauge,
}

impl MetricKind {
    fn as_str(self) -> &'static str {
        match self {
            MetricKind::Counter => "counter",
            MetricKind::Gauge => "gauge",
        }
    }
}

/// Sorted, de-duplicated `(name, value)` label pairs: one sample of a family.
type LabelSet = Vec<(String, String)>;

#[derive(Debug)]
struct Family {
    kind: MetricKind,
    help: Option<String>,
    samples: BTreeMap<LabelSet, f64>,
    warned: bool,
}

/// Metric families by name. Cheap to clone (an `Arc` inside); every clone sees the same values.
///
/// Names are sanitised to the Prometheus alphabet (`[a-zA-Z_:][a-zA-Z0-9_:]*` for metrics,
/// `[a-zA-Z_][a-zA-Z0-9_]*` for labels; anything else becomes `_`, so `loss/policy` is
/// exported as `loss_policy`). Label order does not matter; a repeated label name keeps its
/// last value. Families and samples render in sorted order.
///
/// A family's kind is fixed by [`describe`](Self::describe) or by its first update; an update
/// of the other kind, a negative or NaN counter increment is ignored (with one warning per
/// family). The registry holds every label combination it is given: keep label values to a
/// small, fixed set.
#[derive(Clone, Debug, Default)]
pub struct Registry {
    inner: Arc<Mutex<BTreeMap<String, Family>>>,
}

impl Registry {
    /// An empty registry.
    pub fn new() -> Registry {
        Registry::default()
    }

    /// Sets the help text and kind of `name` (before or after its first sample).
    pub fn describe(&self, name: &str, help: &str, kind: MetricKind) {
        let mut families = self.lock();
        let family = families
            .entry(sanitize_metric_name(name))
            .or_insert_with(|| Family {
                kind,
                help: None,
                samples: BTreeMap::new(),
                warned: false,
            });
        if family.kind != kind {
            tracing::warn!(
                metric = name,
                from = family.kind.as_str(),
                to = kind.as_str(),
                "metric kind changed by describe"
            );
            family.kind = kind;
        }
        family.help = Some(help.to_string());
    }

    /// Adds `v` (finite, ≥ 0) to a counter.
    pub fn counter_add(&self, name: &str, labels: &[(&str, &str)], v: f64) {
        if v.is_nan() || v < 0.0 {
            self.warn_once(
                name,
                MetricKind::Counter,
                "counter increment is negative or NaN; ignored",
            );
            return;
        }
        self.update(name, labels, MetricKind::Counter, |x| *x += v);
    }

    /// Adds 1 to a counter.
    pub fn counter_inc(&self, name: &str, labels: &[(&str, &str)]) {
        self.counter_add(name, labels, 1.0);
    }

    /// Sets a gauge.
    pub fn gauge_set(&self, name: &str, labels: &[(&str, &str)], v: f64) {
        self.update(name, labels, MetricKind::Gauge, |x| *x = v);
    }

    /// Adds `v` (may be negative) to a gauge.
    pub fn gauge_add(&self, name: &str, labels: &[(&str, &str)], v: f64) {
        self.update(name, labels, MetricKind::Gauge, |x| *x += v);
    }

    /// The current value of one sample, if it exists.
    pub fn get(&self, name: &str, labels: &[(&str, &str)]) -> Option<f64> {
        let families = self.lock();
        families
            .get(&sanitize_metric_name(name))?
            .samples
            .get(&label_set(labels))
            .copied()
    }

    /// Renders every family in the text exposition format 0.0.4.
    pub fn render(&self) -> String {
        let families = self.lock();
        let mut out = String::with_capacity(families.len() * 96);
        for (name, family) in families.iter() {
            if let Some(help) = &family.help {
                let _ = writeln!(out, "# HELP {name} {}", escape_help(help));
            }
            let _ = writeln!(out, "# TYPE {name} {}", family.kind.as_str());
            for (labels, value) in &family.samples {
                out.push_str(name);
                if !labels.is_empty() {
                    out.push('{');
                    for (i, (k, v)) in labels.iter().enumerate() {
                        if i > 0 {
                            out.push(',');
                        }
                        let _ = write!(out, "{k}=\"{}\"", escape_label_value(v));
                    }
                    out.push('}');
                }
                out.push(' ');
                push_value(&mut out, *value);
                out.push('\n');
            }
        }
        out
    }

    fn update(
        &self,
        name: &str,
        labels: &[(&str, &str)],
        kind: MetricKind,
        f: impl FnOnce(&mut f64),
    ) {
        let mut families = self.lock();
        let family = families
            .entry(sanitize_metric_name(name))
            .or_insert_with(|| Family {
                kind,
                help: None,
                samples: BTreeMap::new(),
                warned: false,
            });
        if family.kind != kind {
            if !family.warned {
                family.warned = true;
                tracing::warn!(
                    metric = name,
                    kind = family.kind.as_str(),
                    update = kind.as_str(),
                    "metric updated as the wrong kind; ignored"
                );
            }
            return;
        }
        f(family.samples.entry(label_set(labels)).or_insert(0.0));
    }

    fn warn_once(&self, name: &str, kind: MetricKind, message: &'static str) {
        let mut families = self.lock();
        let family = families
            .entry(sanitize_metric_name(name))
            .or_insert_with(|| Family {
                kind,
                help: None,
                samples: BTreeMap::new(),
                warned: false,
            });
        if !family.warned {
            family.warned = true;
            tracing::warn!(metric = name, "{message}");
        }
    }

    fn lock(&self) -> MutexGuard<'_, BTreeMap<String, Family>> {
        // A panic elsewhere while holding the lock leaves consistent data (single-field
        // updates), so poisoning is ignored rather than propagated.
        self.inner
            .lock()
            .unwrap_or_else(|poisoned| poisoned.into_inner())
    }
}

fn label_set(labels: &[(&str, &str)]) -> LabelSet {
    let map: BTreeMap<String, String> = labels
        .iter()
        .map(|(k, v)| (sanitize_label_name(k), (*v).to_string()))
        .collect();
    map.into_iter().collect()
}

fn sanitize(name: &str, allow_colon: bool) -> String {
    let mut out: String = name
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || c == '_' || (allow_colon && c == ':') {
                c
            } else {
                '_'
            }
        })
        .collect();
    if out.is_empty() || out.starts_with(|c: char| c.is_ascii_digit()) {
        out.insert(0, '_');
    }
    out
}

fn sanitize_metric_name(name: &str) -> String {
    sanitize(name, true)
}

fn sanitize_label_name(name: &str) -> String {
    sanitize(name, false)
}

/// HELP text escapes `\` and newline.
fn escape_help(s: &str) -> String {
    s.replace('\\', "\\\\").replace('\n', "\\n")
}

/// Label values escape `\`, `"` and newline.
fn escape_label_value(s: &str) -> String {
    let mut out = String::with_capacity(s.len());
    for c in s.chars() {
        match c {
            '\\' => out.push_str("\\\\"),
            '"' => out.push_str("\\\""),
            '\n' => out.push_str("\\n"),
            c => out.push(c),
        }
    }
    out
}

fn push_value(out: &mut String, v: f64) {
    if v.is_nan() {
        out.push_str("NaN");
    } else if v == f64::INFINITY {
        out.push_str("+Inf");
    } else if v == f64::NEG_INFINITY {
        out.push_str("-Inf");
    } else {
        let _ = write!(out, "{v}");
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn renders_exposition_format() {
        let r = Registry::new();
        r.describe(
            "wbc_samples_total",
            "Samples received.\nFrom all actors \\ envs.",
            MetricKind::Counter,
        );
        r.counter_add("wbc_samples_total", &[("actor", "b")], 5.0);
        r.counter_add("wbc_samples_total", &[("actor", "a")], 2.0);
        r.counter_inc("wbc_samples_total", &[("actor", "a")]);
        r.gauge_set("wbc/loss", &[], 0.25);
        r.gauge_set("wbc_odd", &[("z", "1"), ("a", "q\"u\\o\nte")], f64::NAN);
        r.gauge_set("wbc_inf", &[], f64::NEG_INFINITY);
        let clone = r.clone();
        clone.gauge_add("wbc/loss", &[], 0.5);

        let text = r.render();
        let expected = "\
# TYPE wbc_inf gauge
wbc_inf -Inf
# TYPE wbc_loss gauge
wbc_loss 0.75
# TYPE wbc_odd gauge
wbc_odd{a=\"q\\\"u\\\\o\\nte\",z=\"1\"} NaN
# HELP wbc_samples_total Samples received.\\nFrom all actors \\\\ envs.
# TYPE wbc_samples_total counter
wbc_samples_total{actor=\"a\"} 3
wbc_samples_total{actor=\"b\"} 5
";
        assert_eq!(text, expected);
        assert_eq!(r.get("wbc_samples_total", &[("actor", "a")]), Some(3.0));
        assert_eq!(r.get("wbc_samples_total", &[("actor", "c")]), None);
    }

    #[test]
    fn label_order_and_duplicates() {
        let r = Registry::new();
        r.counter_add("c", &[("x", "1"), ("y", "2")], 1.0);
        r.counter_add("c", &[("y", "2"), ("x", "1")], 1.0);
        r.counter_add("c", &[("x", "0"), ("y", "2"), ("x", "1")], 1.0);
        assert_eq!(r.get("c", &[("x", "1"), ("y", "2")]), Some(3.0));
        assert_eq!(r.render(), "# TYPE c counter\nc{x=\"1\",y=\"2\"} 3\n");
    }

    #[test]
    fn wrong_kind_and_bad_increments_are_ignored() {
        let r = Registry::new();
        r.gauge_set("g", &[], 1.0);
        r.counter_add("g", &[], 1.0);
        assert_eq!(r.get("g", &[]), Some(1.0));
        r.counter_add("c", &[], 2.0);
        r.counter_add("c", &[], -1.0);
        r.counter_add("c", &[], f64::NAN);
        r.gauge_set("c", &[], 10.0);
        assert_eq!(r.get("c", &[]), Some(2.0));
    }

    #[test]
    fn names_are_sanitised() {
        assert_eq!(sanitize_metric_name("loss/policy"), "loss_policy");
        assert_eq!(sanitize_metric_name("ns:sub"), "ns:sub");
        assert_eq!(sanitize_metric_name("9lives"), "_9lives");
        assert_eq!(sanitize_metric_name(""), "_");
        assert_eq!(sanitize_metric_name("é"), "_");
        assert_eq!(sanitize_label_name("a:b"), "a_b");
    }

    #[test]
    fn described_family_without_samples_renders_metadata() {
        let r = Registry::new();
        r.describe("up", "1 when serving.", MetricKind::Gauge);
        assert_eq!(r.render(), "# HELP up 1 when serving.\n# TYPE up gauge\n");
    }
}
