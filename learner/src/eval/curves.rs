//! Training scalars of a run directory: `metrics.csv` when it exists (`step,<tag>,<tag>,…`),
//! otherwise every TensorBoard event file under `tb/`.
//!
//! An event file is a sequence of TFRecords (`u64 LE length`, `u32 masked CRC-32C of the
//! length bytes`, data, `u32 masked CRC-32C of the data`); each record is an `Event` protobuf:
//! field 2 `step` (int64), field 5 `summary` → repeated field 1 `Value` { field 1 `tag`
//! (string), field 2 `simple_value` (float) }. Other fields are skipped. A record with a bad
//! checksum or a torn last record (a file still being written) ends the file's scalars there.

use std::collections::BTreeMap;
use std::path::Path;

use wbc_metrics::crc32c::masked_crc32c;

/// Tag → (step, value), sorted by step.
pub type Scalars = BTreeMap<String, Vec<(f64, f64)>>;

/// The scalars of a run directory and where they came from.
pub fn read_run_dir(dir: &Path) -> Result<(Scalars, String), String> {
    let csv = dir.join("metrics.csv");
    if csv.is_file() {
        let text = std::fs::read_to_string(&csv).map_err(|e| format!("{}: {e}", csv.display()))?;
        return Ok((parse_csv(&text)?, csv.display().to_string()));
    }
    let tb = dir.join("tb");
    let mut files: Vec<_> = std::fs::read_dir(&tb)
        .map_err(|e| {
            format!(
                "{}: neither metrics.csv nor tb/ is readable ({e})",
                dir.display()
            )
        })?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| {
            p.file_name()
                .and_then(|n| n.to_str())
                .is_some_and(|n| n.starts_with("events.out.tfevents"))
        })
        .collect();
    files.sort();
    if files.is_empty() {
        return Err(format!("{}: no event files", tb.display()));
    }
    let mut all = Scalars::new();
    for f in &files {
        let bytes = std::fs::read(f).map_err(|e| format!("{}: {e}", f.display()))?;
        let (s, problem) = parse_events(&bytes);
        if let Some(p) = problem {
            tracing::warn!(file = %f.display(), "{p}; using the scalars before it");
        }
        for (k, v) in s {
            all.entry(k).or_default().extend(v);
        }
    }
    for v in all.values_mut() {
        v.sort_by(|a, b| a.0.total_cmp(&b.0));
    }
    Ok((all, tb.display().to_string()))
}

/// `step,<tag>,…` with one row per logged step; empty or unparsable cells are skipped.
pub fn parse_csv(text: &str) -> Result<Scalars, String> {
    let mut lines = text.lines();
    let header: Vec<&str> = lines
        .next()
        .ok_or("metrics.csv is empty")?
        .split(',')
        .map(str::trim)
        .collect();
    if header.first() != Some(&"step") {
        return Err("metrics.csv: the first column must be `step`".into());
    }
    let mut out = Scalars::new();
    for line in lines.filter(|l| !l.trim().is_empty()) {
        let cells: Vec<&str> = line.split(',').collect();
        let Ok(step) = cells[0].trim().parse::<f64>() else {
            continue;
        };
        for (tag, cell) in header.iter().zip(&cells).skip(1) {
            if let Ok(v) = cell.trim().parse::<f64>() {
                out.entry(tag.to_string()).or_default().push((step, v));
            }
        }
    }
    for v in out.values_mut() {
        v.sort_by(|a, b| a.0.total_cmp(&b.0));
    }
    Ok(out)
}

/// Scalars of one event file, and why parsing stopped early, if it did.
pub fn parse_events(bytes: &[u8]) -> (Scalars, Option<String>) {
    let mut out = Scalars::new();
    let mut at = 0usize;
    while at < bytes.len() {
        if bytes.len() - at < 12 {
            return (out, Some(format!("torn record header at byte {at}")));
        }
        let len_bytes = &bytes[at..at + 8];
        let len = u64::from_le_bytes(len_bytes.try_into().unwrap()) as usize;
        let len_crc = u32::from_le_bytes(bytes[at + 8..at + 12].try_into().unwrap());
        if masked_crc32c(len_bytes) != len_crc {
            return (out, Some(format!("bad length checksum at byte {at}")));
        }
        let start = at + 12;
        if len > bytes.len() || bytes.len() - start < len + 4 {
            return (out, Some(format!("torn record at byte {at}")));
        }
        let data = &bytes[start..start + len];
        let crc = u32::from_le_bytes(bytes[start + len..start + len + 4].try_into().unwrap());
        if masked_crc32c(data) != crc {
            return (out, Some(format!("bad data checksum at byte {at}")));
        }
        if let Some((step, values)) = decode_event(data) {
            for (tag, v) in values {
                out.entry(tag).or_default().push((step as f64, v as f64));
            }
        }
        at = start + len + 4;
    }
    (out, None)
}

/// Protobuf wire reader over a byte slice.
struct Wire<'a> {
    b: &'a [u8],
    at: usize,
}

impl<'a> Wire<'a> {
    fn varint(&mut self) -> Option<u64> {
        let mut v = 0u64;
        for shift in (0..64).step_by(7) {
            let byte = *self.b.get(self.at)?;
            self.at += 1;
            v |= u64::from(byte & 0x7f) << shift;
            if byte & 0x80 == 0 {
                return Some(v);
            }
        }
        None
    }

    fn take(&mut self, n: usize) -> Option<&'a [u8]> {
        let s = self.b.get(self.at..self.at.checked_add(n)?)?;
        self.at += n;
        Some(s)
    }

    /// Next field: (number, wire type, payload for length-delimited, varint/fixed value).
    fn field(&mut self) -> Option<(u64, Field<'a>)> {
        let key = self.varint()?;
        let (num, wt) = (key >> 3, key & 7);
        let f = match wt {
            0 => Field::Varint(self.varint()?),
            1 => Field::Fixed64(u64::from_le_bytes(self.take(8)?.try_into().ok()?)),
            2 => {
                let n = self.varint()? as usize;
                Field::Bytes(self.take(n)?)
            }
            5 => Field::Fixed32(u32::from_le_bytes(self.take(4)?.try_into().ok()?)),
            _ => return None,
        };
        Some((num, f))
    }

    fn done(&self) -> bool {
        self.at >= self.b.len()
    }
}

enum Field<'a> {
    Varint(u64),
    Fixed64(#[allow(dead_code)] u64),
    Bytes(&'a [u8]),
    Fixed32(u32),
}

/// `(step, [(tag, simple_value)])` of an Event; `None` if it is malformed.
fn decode_event(data: &[u8]) -> Option<(i64, Vec<(String, f32)>)> {
    let mut w = Wire { b: data, at: 0 };
    let mut step = 0i64;
    let mut values = Vec::new();
    while !w.done() {
        match w.field()? {
            (2, Field::Varint(v)) => step = v as i64,
            (5, Field::Bytes(summary)) => {
                let mut s = Wire { b: summary, at: 0 };
                while !s.done() {
                    if let (1, Field::Bytes(value)) = s.field()? {
                        let mut v = Wire { b: value, at: 0 };
                        let (mut tag, mut simple) = (None, None);
                        while !v.done() {
                            match v.field()? {
                                (1, Field::Bytes(t)) => {
                                    tag = Some(String::from_utf8_lossy(t).into_owned())
                                }
                                (2, Field::Fixed32(x)) => simple = Some(f32::from_bits(x)),
                                _ => {}
                            }
                        }
                        if let (Some(t), Some(x)) = (tag, simple) {
                            values.push((t, x));
                        }
                    }
                }
            }
            _ => {}
        }
    }
    Some((step, values))
}

#[cfg(test)]
mod tests {
    use super::*;
    use wbc_metrics::EventWriter;

    #[test]
    fn reads_what_the_event_writer_writes() {
        let dir = std::env::temp_dir().join(format!("wbc-eval-tb-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        let path = {
            let mut w = EventWriter::create(&dir.join("tb")).unwrap();
            w.add_scalars(
                100,
                &[("episode/return", 1.5), ("command/pos_error_m", 0.5)],
            );
            w.add_scalars(200, &[("episode/return", 2.5)]);
            w.add_scalar("curriculum/level", 3.0, 200);
            w.flush().unwrap();
            w.path().to_path_buf()
        };
        let (s, from) = read_run_dir(&dir).unwrap();
        assert!(from.ends_with("tb"));
        assert_eq!(s["episode/return"], vec![(100.0, 1.5), (200.0, 2.5)]);
        assert_eq!(s["command/pos_error_m"], vec![(100.0, 0.5)]);
        assert_eq!(s["curriculum/level"], vec![(200.0, 3.0)]);
        // A torn tail (file being written) keeps the complete records.
        let bytes = std::fs::read(&path).unwrap();
        let (t, problem) = parse_events(&bytes[..bytes.len() - 3]);
        assert!(problem.is_some());
        assert_eq!(t["episode/return"].len(), 2);
        assert!(!t.contains_key("curriculum/level"));
        // A flipped bit stops at the damaged record.
        let mut bad = bytes.clone();
        let n = bad.len();
        bad[n - 6] ^= 1;
        let (t, problem) = parse_events(&bad);
        assert!(problem.unwrap().contains("checksum"));
        assert_eq!(t["episode/return"].len(), 2);
        // metrics.csv wins when present.
        std::fs::write(
            dir.join("metrics.csv"),
            "step,episode/return,curriculum/level\n10,1.0,\n20,2.0,1\n",
        )
        .unwrap();
        let (s, from) = read_run_dir(&dir).unwrap();
        assert!(from.ends_with("metrics.csv"));
        assert_eq!(s["episode/return"], vec![(10.0, 1.0), (20.0, 2.0)]);
        assert_eq!(s["curriculum/level"], vec![(20.0, 1.0)]);
        let _ = std::fs::remove_dir_all(&dir);
    }
}
