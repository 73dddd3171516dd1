//! A one-line progress bar on stderr: `[=====>    ] 1234/10000 commands  policy 0-2 kg flat  ETA 3m12s`.
//! On a terminal the line is redrawn in place at most 4 times a second; otherwise (a log file,
//! a test) a plain line is written every 10 s and at the end of each run.

use std::io::{IsTerminal, Write};
use std::time::{Duration, Instant};

pub struct ProgressBar {
    total: usize,
    /// Commands of the runs already finished.
    base: usize,
    done: usize,
    label: String,
    start: Instant,
    last: Option<Instant>,
    tty: bool,
    enabled: bool,
}

const WIDTH: usize = 30;

impl ProgressBar {
    /// `total` commands over every run; `enabled = false` prints nothing.
    pub fn new(total: usize, enabled: bool) -> Self {
        Self {
            total: total.max(1),
            base: 0,
            done: 0,
            label: String::new(),
            start: Instant::now(),
            last: None,
            tty: std::io::stderr().is_terminal(),
            enabled,
        }
    }

    /// Starts a run of `n` commands described by `label`.
    pub fn begin(&mut self, label: &str) {
        self.label = label.to_string();
        self.done = 0;
        // A terminal shows the new label at once; a log gets a line every 10 s and per run.
        self.last = if self.tty { None } else { Some(Instant::now()) };
    }

    /// Commands of the current run scored so far.
    pub fn update(&mut self, done: usize) {
        self.done = done;
        let every = if self.tty {
            Duration::from_millis(250)
        } else {
            Duration::from_secs(10)
        };
        if self.last.is_none_or(|t| t.elapsed() >= every) {
            self.draw(false);
        }
    }

    /// Ends the current run (its `n` commands count as done).
    pub fn finish(&mut self, n: usize) {
        self.done = n;
        self.draw(true);
        self.base += n;
        self.done = 0;
    }

    /// The line for the current state (without `\r` or newline).
    pub fn line(&self) -> String {
        let all = (self.base + self.done).min(self.total);
        let frac = all as f64 / self.total as f64;
        let filled = ((frac * WIDTH as f64) as usize).min(WIDTH);
        let mut bar = "=".repeat(filled);
        if filled < WIDTH {
            bar.push('>');
            bar.push_str(&" ".repeat(WIDTH - filled - 1));
        }
        let elapsed = self.start.elapsed().as_secs_f64();
        let eta = if all > 0 && all < self.total {
            format!(
                "ETA {}",
                format_duration(elapsed / all as f64 * (self.total - all) as f64)
            )
        } else if all >= self.total {
            format!("done in {}", format_duration(elapsed))
        } else {
            "ETA --".into()
        };
        format!(
            "[{bar}] {all}/{} commands  {}  {eta}",
            self.total, self.label
        )
    }

    fn draw(&mut self, end: bool) {
        self.last = Some(Instant::now());
        if !self.enabled {
            return;
        }
        let mut err = std::io::stderr().lock();
        let line = self.line();
        let _ = if self.tty {
            write!(err, "\r{line:<110}{}", if end { "\n" } else { "" })
        } else {
            writeln!(err, "{line}")
        };
        let _ = err.flush();
    }
}

/// `42s`, `3m12s`, `2h05m`.
pub fn format_duration(s: f64) -> String {
    if !s.is_finite() {
        return "--".into();
    }
    let s = s.round() as u64;
    if s < 60 {
        format!("{s}s")
    } else if s < 3600 {
        format!("{}m{:02}s", s / 60, s % 60)
    } else {
        format!("{}h{:02}m", s / 3600, (s % 3600) / 60)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bar_counts_over_runs() {
        let mut p = ProgressBar::new(20, false);
        p.begin("a");
        p.update(5);
        assert!(p.line().contains(" 5/20 commands  a"), "{}", p.line());
        p.finish(10);
        p.begin("b");
        p.update(5);
        assert!(p.line().contains("15/20"), "{}", p.line());
        assert!(p.line().starts_with("[======================>"));
        assert_eq!(format_duration(192.0), "3m12s");
        assert_eq!(format_duration(7500.0), "2h05m");
    }
}
