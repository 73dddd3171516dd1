//! A CSV of scalars with a fixed column list, for plotting (`pandas.read_csv`, gnuplot, …).

use std::fs::{self, File};
use std::io::{self, BufWriter, Write};
use std::path::{Path, PathBuf};

/// Writes `step,<col>,<col>,…` rows; the column list is fixed at creation.
///
/// Values use Rust's shortest round-trip formatting; non-finite values are written as `NaN`,
/// `inf` and `-inf` (all parsed by pandas and numpy). Each row is flushed to the OS as it is
/// written, so the file can be plotted while training runs.
#[derive(Debug)]
pub struct CsvWriter {
    path: PathBuf,
    out: BufWriter<File>,
    columns: usize,
    line: String,
}

impl CsvWriter {
    /// Creates (truncating) `path`, creating its parent directories, and writes the header.
    pub fn create(path: &Path, columns: &[&str]) -> io::Result<CsvWriter> {
        if let Some(parent) = path.parent().filter(|p| !p.as_os_str().is_empty()) {
            fs::create_dir_all(parent)?;
        }
        let mut out = BufWriter::new(File::create(path)?);
        let mut header = String::from("step");
        for col in columns {
            header.push(',');
            push_field(&mut header, col);
        }
        header.push('\n');
        out.write_all(header.as_bytes())?;
        out.flush()?;
        Ok(CsvWriter {
            path: path.to_path_buf(),
            out,
            columns: columns.len(),
            line: String::new(),
        })
    }

    /// The file's path.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Number of value columns (not counting `step`).
    pub fn columns(&self) -> usize {
        self.columns
    }

    /// Writes one row. `values` must have one entry per column (`InvalidInput` otherwise,
    /// and nothing is written).
    pub fn write_row(&mut self, step: i64, values: &[f64]) -> io::Result<()> {
        if values.len() != self.columns {
            return Err(io::Error::new(
                io::ErrorKind::InvalidInput,
                format!(
                    "CSV row has {} values, the header has {} columns",
                    values.len(),
                    self.columns
                ),
            ));
        }
        use std::fmt::Write as _;
        self.line.clear();
        let _ = write!(self.line, "{step}");
        for v in values {
            let _ = write!(self.line, ",{v}");
        }
        self.line.push('\n');
        self.out.write_all(self.line.as_bytes())?;
        self.out.flush()
    }

    /// Flushes buffered output (rows are already flushed as written).
    pub fn flush(&mut self) -> io::Result<()> {
        self.out.flush()
    }
}

impl Drop for CsvWriter {
    fn drop(&mut self) {
        if let Err(e) = self.out.flush() {
            tracing::warn!(path = %self.path.display(), error = %e, "flushing CSV metrics failed");
        }
    }
}

/// RFC 4180 quoting when needed.
fn push_field(out: &mut String, field: &str) {
    if field.contains([',', '"', '\n', '\r']) {
        out.push('"');
        out.push_str(&field.replace('"', "\"\""));
        out.push('"');
    } else {
        out.push_str(field);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn header_rows_and_mismatch() {
        let dir = std::env::temp_dir().join(format!("wbc-metrics-csv-{}", std::process::id()));
        let path = dir.join("sub").join("metrics.csv");
        let mut w = CsvWriter::create(&path, &["loss", "reward, mean", "q\"x"]).unwrap();
        w.write_row(0, &[0.5, -1.25, 3.0]).unwrap();
        w.write_row(10, &[f64::NAN, f64::INFINITY, 1e-7]).unwrap();
        let err = w.write_row(11, &[1.0]).unwrap_err();
        assert_eq!(err.kind(), io::ErrorKind::InvalidInput);
        drop(w);
        let text = fs::read_to_string(&path).unwrap();
        assert_eq!(
            text,
            "step,loss,\"reward, mean\",\"q\"\"x\"\n0,0.5,-1.25,3\n10,NaN,inf,0.0000001\n"
        );
        let _ = fs::remove_dir_all(&dir);
    }
}
