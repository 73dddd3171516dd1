//! TensorBoard event files (scalars).
//!
//! A file is a sequence of TFRecords: `u64 LE length`, `u32 LE masked CRC-32C of the length
//! bytes`, `data`, `u32 LE masked CRC-32C of the data`. Each record's data is an `Event`
//! protobuf, hand-encoded here (only the few fields scalars need):
//!
//! ```text
//! Event   { double wall_time = 1; int64 step = 2; string file_version = 3; Summary summary = 5; }
//! Summary { repeated Value value = 1; }
//! Value   { string tag = 1; float simple_value = 2; }
//! ```

use std::fs::{self, File, OpenOptions};
use std::io::{self, BufWriter, Write};
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

use crate::crc32c::masked_crc32c;

/// The `file_version` of the first event, which TensorBoard checks.
pub const FILE_VERSION: &str = "brain.Event:2";

/// Buffered data is written out at least this often (checked when an event is added), so a
/// running TensorBoard sees progress without explicit flushes.
pub const DEFAULT_FLUSH_INTERVAL: Duration = Duration::from_secs(5);

/// Writes scalar summaries to `events.out.tfevents.<unix secs>.<hostname>` in a directory.
///
/// Writes are buffered and flushed on [`flush`](Self::flush), every
/// [`DEFAULT_FLUSH_INTERVAL`] (see [`set_flush_interval`](Self::set_flush_interval)) and on
/// drop. I/O errors never panic: the first one is logged (`tracing::warn!`) and returned by the
/// next `flush`; after it the writer stops writing (a torn record in the middle of the file
/// would hide everything after it from TensorBoard) and counts the events it drops.
#[derive(Debug)]
pub struct EventWriter {
    path: PathBuf,
    out: BufWriter<File>,
    scratch: Vec<u8>,
    record: Vec<u8>,
    failed: Option<io::ErrorKind>,
    pending_error: Option<io::Error>,
    nan_count: u64,
    dropped_events: u64,
    flush_interval: Duration,
    last_flush: Instant,
}

impl EventWriter {
    /// Creates `dir` (and parents) and a new event file in it, and writes the `file_version`
    /// event. If a file of the same name exists (two writers in one second), `.1`, `.2`, … is
    /// appended rather than overwriting it.
    pub fn create(dir: &Path) -> io::Result<EventWriter> {
        fs::create_dir_all(dir)?;
        let now = SystemTime::now();
        let secs = now
            .duration_since(UNIX_EPOCH)
            .map(|d| d.as_secs())
            .unwrap_or(0);
        let base = format!("events.out.tfevents.{secs}.{}", hostname());
        let (path, file) = create_unique(dir, &base)?;
        let mut writer = EventWriter {
            path,
            out: BufWriter::with_capacity(64 * 1024, file),
            scratch: Vec::with_capacity(256),
            record: Vec::with_capacity(256),
            failed: None,
            pending_error: None,
            nan_count: 0,
            dropped_events: 0,
            flush_interval: DEFAULT_FLUSH_INTERVAL,
            last_flush: Instant::now(),
        };
        writer.scratch.clear();
        encode_event_header(&mut writer.scratch, wall_time(now), 0);
        put_key(&mut writer.scratch, 3, WIRE_LEN);
        put_bytes(&mut writer.scratch, FILE_VERSION.as_bytes());
        writer.write_scratch();
        writer.flush()?;
        Ok(writer)
    }

    /// The event file's path.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Adds one scalar (stored as `f32`, TensorBoard's `simple_value`).
    pub fn add_scalar(&mut self, tag: &str, value: f64, step: i64) {
        self.add_scalars(step, &[(tag, value)]);
    }

    /// Adds several scalars at one step, as one event.
    pub fn add_scalars(&mut self, step: i64, values: &[(&str, f64)]) {
        if values.is_empty() {
            return;
        }
        self.nan_count += values.iter().filter(|(_, v)| v.is_nan()).count() as u64;
        if self.failed.is_some() {
            self.dropped_events += 1;
            return;
        }
        // Summary { value: [Value { tag, simple_value }] }, built in `record`, then wrapped.
        self.record.clear();
        for (tag, value) in values {
            let tag = tag.as_bytes();
            // Value = key(1) len tag  key(2) f32
            let value_len = 1 + varint_len(tag.len() as u64) + tag.len() + 1 + 4;
            put_key(&mut self.record, 1, WIRE_LEN);
            put_varint(&mut self.record, value_len as u64);
            put_key(&mut self.record, 1, WIRE_LEN);
            put_bytes(&mut self.record, tag);
            put_key(&mut self.record, 2, WIRE_FIXED32);
            self.record
                .extend_from_slice(&(*value as f32).to_le_bytes());
        }
        self.scratch.clear();
        encode_event_header(&mut self.scratch, wall_time(SystemTime::now()), step);
        put_key(&mut self.scratch, 5, WIRE_LEN);
        put_bytes(&mut self.scratch, &self.record);
        self.write_scratch();
        if self.last_flush.elapsed() >= self.flush_interval {
            // Errors are recorded by `flush` itself and surface on the next explicit flush.
            if let Err(e) = self.flush_inner() {
                self.pending_error.get_or_insert(e);
            }
        }
    }

    /// Writes buffered events to the file. Returns the first I/O error since the last call,
    /// if any; once the writer has failed, every call returns an error.
    pub fn flush(&mut self) -> io::Result<()> {
        if let Some(e) = self.pending_error.take() {
            return Err(e);
        }
        self.flush_inner()
    }

    /// How many NaN values have been written (they are written as NaN, which TensorBoard shows).
    pub fn nan_count(&self) -> u64 {
        self.nan_count
    }

    /// How many events were dropped because an earlier I/O error disabled the writer.
    pub fn dropped_events(&self) -> u64 {
        self.dropped_events
    }

    /// Whether an I/O error has disabled the writer.
    pub fn has_failed(&self) -> bool {
        self.failed.is_some()
    }

    /// How often buffered events are written out while adding (default
    /// [`DEFAULT_FLUSH_INTERVAL`]); `Duration::ZERO` writes every event through.
    pub fn set_flush_interval(&mut self, interval: Duration) {
        self.flush_interval = interval;
    }

    fn flush_inner(&mut self) -> io::Result<()> {
        if let Some(kind) = self.failed {
            return Err(io::Error::new(
                kind,
                format!(
                    "event writer for {} disabled after an earlier I/O error",
                    self.path.display()
                ),
            ));
        }
        self.last_flush = Instant::now();
        let result = self.out.flush();
        if let Err(e) = &result {
            self.fail(e);
        }
        result
    }

    /// Frames `scratch` as one TFRecord and writes it.
    fn write_scratch(&mut self) {
        let len = (self.scratch.len() as u64).to_le_bytes();
        let mut header = [0u8; 12];
        header[..8].copy_from_slice(&len);
        header[8..].copy_from_slice(&masked_crc32c(&len).to_le_bytes());
        let footer = masked_crc32c(&self.scratch).to_le_bytes();
        let result = self
            .out
            .write_all(&header)
            .and_then(|()| self.out.write_all(&self.scratch))
            .and_then(|()| self.out.write_all(&footer));
        if let Err(e) = result {
            self.fail(&e);
            self.pending_error.get_or_insert(e);
        }
    }

    fn fail(&mut self, e: &io::Error) {
        if self.failed.is_none() {
            tracing::warn!(path = %self.path.display(), error = %e, "TensorBoard event writer failed; no further events are written");
            self.failed = Some(e.kind());
        }
    }
}

impl Drop for EventWriter {
    fn drop(&mut self) {
        if self.failed.is_none() {
            // `flush_inner` logs a failure itself.
            let _ = self.flush_inner();
        }
    }
}

fn create_unique(dir: &Path, base: &str) -> io::Result<(PathBuf, File)> {
    let mut n = 0u32;
    loop {
        let name = if n == 0 {
            base.to_string()
        } else {
            format!("{base}.{n}")
        };
        let path = dir.join(name);
        match OpenOptions::new().write(true).create_new(true).open(&path) {
            Ok(file) => return Ok((path, file)),
            Err(e) if e.kind() == io::ErrorKind::AlreadyExists && n < 10_000 => n += 1,
            Err(e) => return Err(e),
        }
    }
}

/// The host name, restricted to characters safe in a file name; `localhost` if unknown.
fn hostname() -> String {
    let raw = fs::read_to_string("/proc/sys/kernel/hostname")
        .or_else(|_| fs::read_to_string("/etc/hostname"))
        .ok()
        .or_else(|| std::env::var("HOSTNAME").ok())
        .or_else(|| std::env::var("COMPUTERNAME").ok())
        .unwrap_or_default();
    let name: String = raw
        .trim()
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || c == '-' || c == '_' || c == '.' {
                c
            } else {
                '_'
            }
        })
        .collect();
    if name.is_empty() {
        "localhost".to_string()
    } else {
        name
    }
}

fn wall_time(t: SystemTime) -> f64 {
    t.duration_since(UNIX_EPOCH)
        .map(|d| d.as_secs_f64())
        .unwrap_or(0.0)
}

const WIRE_VARINT: u8 = 0;
const WIRE_FIXED64: u8 = 1;
const WIRE_LEN: u8 = 2;
const WIRE_FIXED32: u8 = 5;

/// `wall_time` (field 1, double) and `step` (field 2, int64).
fn encode_event_header(buf: &mut Vec<u8>, wall_time: f64, step: i64) {
    put_key(buf, 1, WIRE_FIXED64);
    buf.extend_from_slice(&wall_time.to_le_bytes());
    put_key(buf, 2, WIRE_VARINT);
    // int64 is encoded as the two's-complement u64 (10 bytes when negative).
    put_varint(buf, step as u64);
}

fn put_key(buf: &mut Vec<u8>, field: u32, wire: u8) {
    put_varint(buf, (u64::from(field) << 3) | u64::from(wire));
}

fn put_varint(buf: &mut Vec<u8>, mut v: u64) {
    while v >= 0x80 {
        buf.push((v as u8) | 0x80);
        v >>= 7;
    }
    buf.push(v as u8);
}

fn varint_len(v: u64) -> usize {
    (64 - (v | 1).leading_zeros() as usize).div_ceil(7)
}

fn put_bytes(buf: &mut Vec<u8>, bytes: &[u8]) {
    put_varint(buf, bytes.len() as u64);
    buf.extend_from_slice(bytes);
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::crc32c::masked_crc32c;

    fn temp_dir(name: &str) -> PathBuf {
        let dir = std::env::temp_dir().join(format!("wbc-metrics-{name}-{}", std::process::id()));
        let _ = fs::remove_dir_all(&dir);
        dir
    }

    /// Splits a file into records, checking both CRCs of each.
    fn records(bytes: &[u8]) -> Vec<Vec<u8>> {
        let mut out = Vec::new();
        let mut at = 0;
        while at < bytes.len() {
            let len_bytes = &bytes[at..at + 8];
            let len = u64::from_le_bytes(len_bytes.try_into().unwrap()) as usize;
            let len_crc = u32::from_le_bytes(bytes[at + 8..at + 12].try_into().unwrap());
            assert_eq!(len_crc, masked_crc32c(len_bytes));
            let data = &bytes[at + 12..at + 12 + len];
            let data_crc =
                u32::from_le_bytes(bytes[at + 12 + len..at + 16 + len].try_into().unwrap());
            assert_eq!(data_crc, masked_crc32c(data));
            out.push(data.to_vec());
            at += 16 + len;
        }
        out
    }

    #[test]
    fn varints() {
        for v in [
            0u64,
            1,
            127,
            128,
            300,
            16_383,
            16_384,
            u32::MAX as u64,
            u64::MAX,
        ] {
            let mut buf = Vec::new();
            put_varint(&mut buf, v);
            assert_eq!(buf.len(), varint_len(v), "{v}");
        }
        let mut buf = Vec::new();
        put_varint(&mut buf, 300);
        assert_eq!(buf, [0xAC, 0x02]);
        let mut buf = Vec::new();
        put_varint(&mut buf, -1i64 as u64);
        assert_eq!(buf.len(), 10);
    }

    #[test]
    fn file_layout_and_encoding() {
        let dir = temp_dir("layout");
        let mut w = EventWriter::create(&dir).unwrap();
        let name = w.path().file_name().unwrap().to_str().unwrap().to_string();
        assert!(name.starts_with("events.out.tfevents."), "{name}");
        w.add_scalar("loss", 0.5, 3);
        w.add_scalars(4, &[("a", 1.0), ("b", f64::NAN)]);
        w.add_scalars(5, &[]);
        assert_eq!(w.nan_count(), 1);
        w.flush().unwrap();
        let path = w.path().to_path_buf();
        drop(w);

        let recs = records(&fs::read(&path).unwrap());
        assert_eq!(recs.len(), 3);
        // file_version event: wall_time, step 0, file_version.
        let first = &recs[0];
        assert_eq!(first[0], 0x09);
        let wall = f64::from_le_bytes(first[1..9].try_into().unwrap());
        assert!(wall > 1.6e9, "{wall}");
        assert_eq!(&first[9..11], &[0x10, 0x00]);
        assert_eq!(first[11], 0x1A);
        assert_eq!(first[12] as usize, FILE_VERSION.len());
        assert_eq!(&first[13..], FILE_VERSION.as_bytes());
        // scalar event: ... step 3, summary { value { tag "loss", simple_value 0.5 } }.
        let second = &recs[1];
        assert_eq!(&second[9..11], &[0x10, 0x03]);
        let mut expect = vec![0x2A, 13, 0x0A, 11, 0x0A, 4];
        expect.extend_from_slice(b"loss");
        expect.push(0x15);
        expect.extend_from_slice(&0.5f32.to_le_bytes());
        assert_eq!(&second[11..], &expect[..]);
        // Two values in one event.
        let third = &recs[2];
        assert_eq!(&third[9..11], &[0x10, 0x04]);
        assert_eq!(third[11], 0x2A);
        assert_eq!(third[12] as usize, third.len() - 13);
        let nan = f32::from_le_bytes(third[third.len() - 4..].try_into().unwrap());
        assert!(nan.is_nan());
        let _ = fs::remove_dir_all(&dir);
    }

    #[test]
    fn same_second_does_not_overwrite() {
        let dir = temp_dir("unique");
        let a = EventWriter::create(&dir).unwrap();
        let b = EventWriter::create(&dir).unwrap();
        assert_ne!(a.path(), b.path());
        drop((a, b));
        let _ = fs::remove_dir_all(&dir);
    }

    #[test]
    fn create_fails_cleanly_on_bad_dir() {
        let dir = temp_dir("notadir");
        fs::create_dir_all(dir.parent().unwrap()).unwrap();
        fs::write(&dir, b"file, not a directory").unwrap();
        assert!(EventWriter::create(&dir).is_err());
        let _ = fs::remove_file(&dir);
    }

    #[cfg(target_os = "linux")]
    #[test]
    fn io_errors_are_reported_not_panicked() {
        // /dev/full fails every write with ENOSPC.
        let Ok(file) = OpenOptions::new().write(true).open("/dev/full") else {
            return;
        };
        let mut w = EventWriter {
            path: PathBuf::from("/dev/full"),
            out: BufWriter::with_capacity(16, file),
            scratch: Vec::new(),
            record: Vec::new(),
            failed: None,
            pending_error: None,
            nan_count: 0,
            dropped_events: 0,
            flush_interval: DEFAULT_FLUSH_INTERVAL,
            last_flush: Instant::now(),
        };
        w.add_scalar("x", 1.0, 0);
        assert!(w.has_failed());
        w.add_scalar("x", 2.0, 1);
        assert_eq!(w.dropped_events(), 1);
        assert!(w.flush().is_err());
        assert!(w.flush().is_err());
        drop(w);
    }
}
