//! One-line terminal progress: iteration, throughput, caller-supplied fields, ETA.

use std::collections::VecDeque;
use std::time::{Duration, Instant};

/// Iteration intervals kept for the ETA's moving average.
pub const DEFAULT_WINDOW: usize = 20;

/// Builds lines like
/// `it   120/1500 |  45.3k samples/s | pos 4.21 cm | ori 6.3° | ETA 1h02m`.
///
/// [`tick`](Self::tick) records when an iteration finished; the ETA is the mean time per
/// iteration over the last [`DEFAULT_WINDOW`] tick intervals (ticks may skip iterations: an
/// interval covering `k` iterations counts `k` times) times the iterations left.
#[derive(Clone, Debug)]
pub struct Progress {
    total: u64,
    window: usize,
    /// `(elapsed, iterations covered)` per tick interval, oldest first.
    intervals: VecDeque<(Duration, u64)>,
    last: Option<(u64, Instant)>,
}

impl Progress {
    /// Progress towards `total_iterations`, with the default averaging window.
    pub fn new(total_iterations: u64) -> Progress {
        Progress::with_window(total_iterations, DEFAULT_WINDOW)
    }

    /// Progress with a moving average over the last `window` tick intervals (at least 1).
    pub fn with_window(total_iterations: u64, window: usize) -> Progress {
        let window = window.max(1);
        Progress {
            total: total_iterations,
            window,
            intervals: VecDeque::with_capacity(window),
            last: None,
        }
    }

    /// The iteration count this progress runs to.
    pub fn total(&self) -> u64 {
        self.total
    }

    /// Records that `iteration` finished now.
    pub fn tick(&mut self, iteration: u64) {
        self.tick_at(iteration, Instant::now());
    }

    /// Records that `iteration` finished at `now` ([`tick`](Self::tick) with an explicit
    /// clock). A tick at or below the previous iteration (a resume, a repeated tick) restarts
    /// the interval without adding one.
    pub fn tick_at(&mut self, iteration: u64, now: Instant) {
        if let Some((last_it, last_t)) = self.last {
            if iteration > last_it {
                if self.intervals.len() == self.window {
                    self.intervals.pop_front();
                }
                self.intervals
                    .push_back((now.saturating_duration_since(last_t), iteration - last_it));
            }
        }
        self.last = Some((iteration, now));
    }

    /// Mean time per iteration over the window; `None` before two ticks.
    pub fn mean_iteration_time(&self) -> Option<Duration> {
        let iterations: u64 = self.intervals.iter().map(|&(_, k)| k).sum();
        if iterations == 0 {
            return None;
        }
        let secs: f64 = self.intervals.iter().map(|(d, _)| d.as_secs_f64()).sum();
        Some(Duration::from_secs_f64(secs / iterations as f64))
    }

    /// Estimated time to reach the total from `iteration`; `None` while unknown.
    pub fn eta(&self, iteration: u64) -> Option<Duration> {
        let remaining = self.total.saturating_sub(iteration);
        if remaining == 0 {
            return Some(Duration::ZERO);
        }
        let secs = self.mean_iteration_time()?.as_secs_f64() * remaining as f64;
        Some(Duration::try_from_secs_f64(secs).unwrap_or(Duration::MAX))
    }

    /// One line (no newline): `it <iteration>/<total> | <rate> samples/s | <k> <v> … | ETA …`.
    pub fn line(&self, iteration: u64, samples_per_s: f64, extra: &[(&str, String)]) -> String {
        let total = self.total.to_string();
        let width = total.len().max(5);
        let mut out = format!(
            "it {iteration:>width$}/{total} | {:>6} samples/s",
            format_rate(samples_per_s)
        );
        for (key, value) in extra {
            out.push_str(" | ");
            out.push_str(key);
            out.push(' ');
            out.push_str(value);
        }
        out.push_str(" | ETA ");
        match self.eta(iteration) {
            Some(eta) => out.push_str(&format_eta(eta)),
            None => out.push_str("--"),
        }
        out
    }
}

/// Compact duration: `45s`, `12m05s`, `1h02m`, `2d03h` (rounded to the second, then truncated
/// to the two units shown).
pub fn format_eta(d: Duration) -> String {
    let secs = d
        .as_secs()
        .saturating_add(u64::from(d.subsec_millis() >= 500));
    let (days, hours, minutes, seconds) =
        (secs / 86_400, secs / 3600 % 24, secs / 60 % 60, secs % 60);
    if secs < 60 {
        format!("{seconds}s")
    } else if secs < 3600 {
        format!("{minutes}m{seconds:02}s")
    } else if secs < 86_400 {
        format!("{hours}h{minutes:02}m")
    } else {
        format!("{days}d{hours:02}h")
    }
}

/// A rate with one decimal and an SI suffix: `950.0`, `45.3k`, `1.2M`, `3.0G`; `--` when not
/// finite or negative.
pub fn format_rate(v: f64) -> String {
    if !v.is_finite() || v < 0.0 {
        return "--".to_string();
    }
    const UNITS: [&str; 5] = ["", "k", "M", "G", "T"];
    let mut scaled = v;
    let mut unit = 0;
    // Compare the value as it will print, so 999.96 becomes `1.0k` rather than `1000.0`.
    while unit + 1 < UNITS.len() && (scaled * 10.0).round() / 10.0 >= 1000.0 {
        scaled /= 1000.0;
        unit += 1;
    }
    format!("{scaled:.1}{}", UNITS[unit])
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ms(n: u64) -> Duration {
        Duration::from_millis(n)
    }

    #[test]
    fn eta_formatting() {
        assert_eq!(format_eta(Duration::ZERO), "0s");
        assert_eq!(format_eta(ms(400)), "0s");
        assert_eq!(format_eta(ms(500)), "1s");
        assert_eq!(format_eta(Duration::from_secs(45)), "45s");
        assert_eq!(format_eta(ms(59_600)), "1m00s");
        assert_eq!(format_eta(Duration::from_secs(12 * 60 + 5)), "12m05s");
        assert_eq!(format_eta(Duration::from_secs(3599)), "59m59s");
        assert_eq!(format_eta(Duration::from_secs(3600)), "1h00m");
        assert_eq!(format_eta(Duration::from_secs(3600 + 2 * 60 + 59)), "1h02m");
        assert_eq!(
            format_eta(Duration::from_secs(23 * 3600 + 59 * 60 + 59)),
            "23h59m"
        );
        assert_eq!(
            format_eta(Duration::from_secs(2 * 86_400 + 3 * 3600 + 1)),
            "2d03h"
        );
        assert_eq!(
            format_eta(Duration::MAX),
            format!("{}d{:02}h", u64::MAX / 86_400, u64::MAX / 3600 % 24)
        );
    }

    #[test]
    fn rate_formatting() {
        assert_eq!(format_rate(0.0), "0.0");
        assert_eq!(format_rate(950.04), "950.0");
        assert_eq!(format_rate(999.96), "1.0k");
        assert_eq!(format_rate(45_300.0), "45.3k");
        assert_eq!(format_rate(1_234_567.0), "1.2M");
        assert_eq!(format_rate(3e9), "3.0G");
        assert_eq!(format_rate(5e15), "5000.0T");
        assert_eq!(format_rate(f64::NAN), "--");
        assert_eq!(format_rate(-1.0), "--");
    }

    #[test]
    fn moving_average() {
        let t0 = Instant::now();
        let mut p = Progress::with_window(100, 3);
        assert_eq!(p.mean_iteration_time(), None);
        p.tick_at(0, t0);
        assert_eq!(p.mean_iteration_time(), None);
        p.tick_at(1, t0 + ms(100));
        assert_eq!(p.mean_iteration_time(), Some(ms(100)));
        p.tick_at(2, t0 + ms(300));
        assert_eq!(p.mean_iteration_time(), Some(ms(150)));
        // An interval covering 2 iterations weighs twice: (100 + 200 + 600) / 4.
        p.tick_at(4, t0 + ms(900));
        assert_eq!(p.mean_iteration_time(), Some(ms(225)));
        // Window of 3: the 100 ms interval drops out: (200 + 600 + 100) / 4.
        p.tick_at(5, t0 + ms(1000));
        assert_eq!(p.mean_iteration_time(), Some(ms(225)));
        // A repeated or earlier iteration restarts the interval, adds none.
        p.tick_at(5, t0 + ms(5000));
        p.tick_at(6, t0 + ms(5100));
        assert_eq!(p.mean_iteration_time(), Some(ms(200)));
        // ETA = mean × remaining.
        assert_eq!(p.eta(6), Some(ms(200 * 94)));
        assert_eq!(p.eta(100), Some(Duration::ZERO));
        assert_eq!(p.eta(150), Some(Duration::ZERO));
    }

    #[test]
    fn line_layout() {
        let t0 = Instant::now();
        let mut p = Progress::new(1500);
        assert_eq!(
            p.line(0, f64::NAN, &[]),
            "it     0/1500 |     -- samples/s | ETA --"
        );
        p.tick_at(100, t0);
        p.tick_at(120, t0 + Duration::from_secs(50)); // 2.5 s per iteration, 1380 left.
        let line = p.line(
            120,
            45_300.0,
            &[("pos", "4.21 cm".to_string()), ("ori", "6.3°".to_string())],
        );
        assert_eq!(
            line,
            "it   120/1500 |  45.3k samples/s | pos 4.21 cm | ori 6.3° | ETA 57m30s"
        );
        let wide = Progress::new(1_000_000);
        assert!(wide
            .line(7, 1.0, &[])
            .starts_with("it       7/1000000 |    1.0 samples/s"));
    }
}
