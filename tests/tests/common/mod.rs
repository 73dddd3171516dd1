//! Starting real `wbc` learner and `wbc-actor` processes and watching their output.
#![allow(dead_code)]

use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::mpsc::{channel, Receiver};
use std::sync::OnceLock;
use std::time::{Duration, Instant};

pub const TOKEN: &str = "system-test-token-0123456789abcdef";

fn workspace() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .unwrap()
        .to_path_buf()
}

/// The `wbc` and `wbc-actor` binaries of this build profile (built once per test binary).
pub fn bins() -> &'static (PathBuf, PathBuf) {
    static BINS: OnceLock<(PathBuf, PathBuf)> = OnceLock::new();
    BINS.get_or_init(|| {
        let exe = std::env::current_exe().unwrap();
        let dir = exe.parent().unwrap().parent().unwrap().to_path_buf(); // target/<profile>
        let release = dir.file_name().unwrap() == "release";
        let mut cmd = Command::new(env!("CARGO"));
        cmd.current_dir(workspace()).args([
            "build",
            "-p",
            "learner",
            "--bin",
            "wbc",
            "-p",
            "actor",
            "--bin",
            "wbc-actor",
        ]);
        if release {
            cmd.arg("--release");
        }
        let status = cmd.status().expect("running cargo build");
        assert!(status.success(), "building wbc and wbc-actor failed");
        (dir.join("wbc"), dir.join("wbc-actor"))
    })
}

/// A process whose stderr lines arrive on a channel.
pub struct Proc {
    pub child: Child,
    pub lines: Receiver<String>,
    pub seen: Vec<String>,
}

impl Proc {
    fn spawn(mut cmd: Command) -> Proc {
        cmd.stdout(Stdio::null())
            .stderr(Stdio::piped())
            .env("RUST_LOG", "info")
            .env("NO_COLOR", "1");
        let mut child = cmd.spawn().expect("spawning a test process");
        let err = child.stderr.take().unwrap();
        let (tx, rx) = channel();
        std::thread::spawn(move || {
            for line in BufReader::new(err).lines().map_while(Result::ok) {
                if tx.send(line).is_err() {
                    break;
                }
            }
        });
        Proc {
            child,
            lines: rx,
            seen: Vec::new(),
        }
    }

    /// Waits until a line satisfies `pred`; panics with the output so far after `timeout`.
    pub fn wait_for(
        &mut self,
        timeout: Duration,
        what: &str,
        pred: impl Fn(&str) -> bool,
    ) -> String {
        let end = Instant::now() + timeout;
        loop {
            let left = end.saturating_duration_since(Instant::now());
            match self
                .lines
                .recv_timeout(left.min(Duration::from_millis(200)))
            {
                Ok(l) => {
                    self.seen.push(l.clone());
                    if pred(&l) {
                        return l;
                    }
                }
                Err(_) if Instant::now() >= end => {
                    let tail: Vec<&String> = self.seen.iter().rev().take(30).collect();
                    panic!(
                        "timed out waiting for {what}; last output:\n{}",
                        tail.into_iter()
                            .rev()
                            .cloned()
                            .collect::<Vec<_>>()
                            .join("\n")
                    );
                }
                Err(_) => {
                    if let Ok(Some(s)) = self.child.try_wait() {
                        // Drain what is left, then fail with it.
                        while let Ok(l) = self.lines.try_recv() {
                            self.seen.push(l.clone());
                            if pred(&l) {
                                return l;
                            }
                        }
                        panic!(
                            "process exited ({s}) before {what}:\n{}",
                            self.seen.join("\n")
                        );
                    }
                }
            }
        }
    }

    /// Waits for the progress line of iteration `n` (or later).
    pub fn wait_iteration(&mut self, n: u64, timeout: Duration) -> u64 {
        let line = self.wait_for(timeout, &format!("iteration {n}"), |l| {
            iteration_of(l).is_some_and(|i| i >= n)
        });
        iteration_of(&line).unwrap()
    }

    pub fn kill(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

impl Drop for Proc {
    fn drop(&mut self) {
        self.kill();
    }
}

/// `it    12/30 | ...` → 12.
pub fn iteration_of(line: &str) -> Option<u64> {
    let rest = line.strip_prefix("it")?.trim_start();
    rest.split('/').next()?.trim().parse().ok()
}

pub fn free_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port()
}

/// A scratch run directory with the smoke config (with `overrides` appended) and a token file.
pub struct Run {
    pub dir: PathBuf,
    pub config: PathBuf,
    pub token_file: PathBuf,
    pub port: u16,
}

impl Run {
    pub fn new(name: &str, overrides: &str) -> Run {
        let dir = std::env::temp_dir().join(format!("wbc-system-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        let smoke = std::fs::read_to_string(workspace().join("configs/smoke.toml")).unwrap();
        let config = dir.join("config.toml");
        let cache = workspace().join(".cache/wbc");
        let text = smoke.replace(
            "workspace_cache = \".cache/wbc\"",
            &format!("workspace_cache = {:?}", cache.to_str().unwrap()),
        );
        std::fs::write(&config, merge(&text, overrides)).unwrap();
        let token_file = dir.join("token");
        std::fs::write(&token_file, TOKEN).unwrap();
        Run {
            dir: dir.clone(),
            config,
            token_file,
            port: free_port(),
        }
    }

    pub fn learner(&self) -> Proc {
        let mut cmd = Command::new(&bins().0);
        cmd.current_dir(&self.dir)
            .arg("learner")
            .arg("--config")
            .arg(&self.config)
            .arg("--run-dir")
            .arg(self.dir.join("run"));
        cmd.args(["--bind", &format!("127.0.0.1:{}", self.port)])
            .arg("--token")
            .arg(format!("file:{}", self.token_file.display()));
        Proc::spawn(cmd)
    }

    pub fn actor(&self, name: &str, envs: usize) -> Proc {
        let mut cmd = Command::new(&bins().1);
        cmd.current_dir(&self.dir).args([
            "--learner",
            &format!("http://127.0.0.1:{}", self.port),
            "--envs",
            &envs.to_string(),
            "--name",
            name,
        ]);
        cmd.arg("--token")
            .arg(format!("file:{}", self.token_file.display()));
        Proc::spawn(cmd)
    }
}

/// Replaces `key = value` lines of `base` by those in `overrides` (same `[section]`), appending
/// keys the base lacks to their section.
fn merge(base: &str, overrides: &str) -> String {
    let mut doc: toml::Table = base.parse().unwrap();
    let over: toml::Table = overrides.parse().unwrap();
    fn deep(a: &mut toml::Table, b: toml::Table) {
        for (k, v) in b {
            match (a.get_mut(&k), v) {
                (Some(toml::Value::Table(x)), toml::Value::Table(y)) => deep(x, y),
                (_, v) => {
                    a.insert(k, v);
                }
            }
        }
    }
    deep(&mut doc, over);
    toml::to_string(&doc).unwrap()
}

/// A `wbc train --local` run with the smoke config and `overrides`.
pub fn local_train(run: &Run, iterations: u64) -> Proc {
    let mut cmd = Command::new(&bins().0);
    cmd.current_dir(&run.dir)
        .args(["train", "--local", "--iterations", &iterations.to_string()]);
    cmd.arg("--config")
        .arg(&run.config)
        .arg("--run-dir")
        .arg(run.dir.join("run"));
    Proc::spawn(cmd)
}

/// Pids of live processes whose command line holds `--exit-with-parent <parent>`.
pub fn children_of(parent: u32) -> Vec<u32> {
    let mut out = Vec::new();
    for e in std::fs::read_dir("/proc").into_iter().flatten().flatten() {
        let Ok(pid) = e.file_name().to_string_lossy().parse::<u32>() else {
            continue;
        };
        let Ok(cmd) = std::fs::read(e.path().join("cmdline")) else {
            continue;
        };
        let args: Vec<&[u8]> = cmd.split(|&b| b == 0).collect();
        let is_child = args
            .windows(2)
            .any(|w| w[0] == b"--exit-with-parent" && w[1] == parent.to_string().as_bytes());
        let zombie = std::fs::read_to_string(e.path().join("stat"))
            .map(|s| s.contains(") Z "))
            .unwrap_or(false);
        if is_child && !zombie {
            out.push(pid);
        }
    }
    out
}
