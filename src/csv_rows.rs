//! CSV files of study rows with a fixed header (`runs.csv`, `boxes.csv`) and their journals:
//! rows appended and flushed as runs finish, so an interrupted study loses none.

use std::path::{Path, PathBuf};

use serde::Serialize;
use serde::de::DeserializeOwned;

/// A row type of a CSV file with a fixed header.
pub trait CsvRow: Serialize + DeserializeOwned {
    /// The header: the row's fields in order.
    const HEADER: &'static [&'static str];
    /// What the file is, for errors (e.g. "`study depal` runs.csv").
    const WHAT: &'static str;
    /// The command that writes it, for errors.
    const WRITER: &'static str;
    /// How many leading columns of [`CsvRow::HEADER`] a file written before the later ones
    /// existed holds; such a file reads with the later fields at their serde defaults.
    const LEGACY_LEN: Option<usize> = None;
}

/// Whether `found` is `T`'s header, or the shorter one of an older file ([`CsvRow::LEGACY_LEN`]).
fn header_matches<T: CsvRow>(found: &csv::StringRecord) -> bool {
    let expected = T::HEADER;
    let legacy = T::LEGACY_LEN.is_some_and(|n| found.iter().eq(expected[..n].iter().copied()));
    legacy || found.iter().eq(expected.iter().copied())
}

/// Write `rows` as CSV to `path` (header first, also with no rows).
pub fn write_rows<T: CsvRow>(path: &Path, rows: &[T]) -> Result<(), String> {
    let err = |e: &dyn std::fmt::Display| format!("{}: {e}", path.display());
    let mut w = csv::WriterBuilder::new()
        .has_headers(false)
        .from_path(path)
        .map_err(|e| err(&e))?;
    w.write_record(T::HEADER).map_err(|e| err(&e))?;
    for r in rows {
        w.serialize(r).map_err(|e| err(&e))?;
    }
    w.flush().map_err(|e| err(&e))
}

/// Read a file written by [`write_rows`] (or a journal). Errors name the file, the line and
/// the field.
pub fn read_rows<T: CsvRow>(path: &Path) -> Result<Vec<T>, String> {
    let file = path.display();
    let mut r = csv::ReaderBuilder::new()
        .has_headers(true)
        .from_path(path)
        .map_err(|e| format!("{file}: {e}"))?;
    let header = r.headers().map_err(|e| format!("{file}: line 1: {e}"))?;
    let expected = T::HEADER;
    if !header_matches::<T>(header) {
        let found: Vec<&str> = header.iter().collect();
        let first_diff = expected
            .iter()
            .zip(found.iter())
            .position(|(a, b)| a != b)
            .unwrap_or(expected.len().min(found.len()));
        return Err(format!(
            "{file}: line 1: not a {} header: column {} is `{}`, expected `{}` \
             (expected {} columns: {}); rerun `{}` to write it",
            T::WHAT,
            first_diff + 1,
            found.get(first_diff).copied().unwrap_or("(missing)"),
            expected.get(first_diff).copied().unwrap_or("(none)"),
            expected.len(),
            expected.join(","),
            T::WRITER,
        ));
    }
    let mut rows = Vec::new();
    for rec in r.deserialize::<T>() {
        rows.push(rec.map_err(|e| csv_error(&file.to_string(), T::HEADER, &e))?);
    }
    Ok(rows)
}

fn csv_error(file: &str, header: &[&str], e: &csv::Error) -> String {
    let line =
        |p: Option<&csv::Position>| p.map_or(String::new(), |p| format!("line {}: ", p.line()));
    match e.kind() {
        csv::ErrorKind::Deserialize { pos, err } => {
            let field = err
                .field()
                .and_then(|i| header.get(i as usize))
                .map_or(String::new(), |f| format!("field `{f}`: "));
            format!("{file}: {}{field}{}", line(pos.as_ref()), err.kind())
        }
        csv::ErrorKind::UnequalLengths {
            pos,
            expected_len,
            len,
        } => format!(
            "{file}: {}{len} fields, expected {expected_len}",
            line(pos.as_ref())
        ),
        _ => format!("{file}: {e}"),
    }
}

/// The journal of a study in progress: rows appended (and flushed) as runs finish.
pub struct Journal<T> {
    path: PathBuf,
    writer: std::sync::Mutex<csv::Writer<std::fs::File>>,
    rows: std::marker::PhantomData<fn(&T)>,
}

impl<T: CsvRow> Journal<T> {
    /// Open `path` for appending (the header is written when the file is new or empty) and
    /// return the rows it already holds.
    pub fn open(path: &Path) -> Result<(Journal<T>, Vec<T>), String> {
        let existing = if path.exists() && std::fs::metadata(path).map_or(0, |m| m.len()) > 0 {
            let rows = read_rows(path)?;
            // An older journal (fewer columns) is rewritten with today's header first, so
            // that the rows appended below line up with it; its rows keep every field.
            let current = csv::Reader::from_path(path)
                .and_then(|mut r| r.headers().map(|h| h.iter().eq(T::HEADER.iter().copied())))
                .map_err(|e| format!("{}: {e}", path.display()))?;
            if !current {
                // Beside it first, then over it: an interrupted rewrite loses no row.
                let fresh = path.with_extension("csv.rewrite");
                write_rows(&fresh, &rows)?;
                std::fs::rename(&fresh, path).map_err(|e| format!("{}: {e}", path.display()))?;
            }
            rows
        } else {
            Vec::new()
        };
        let file = std::fs::OpenOptions::new()
            .create(true)
            .append(true)
            .open(path)
            .map_err(|e| format!("{}: {e}", path.display()))?;
        let is_new = file.metadata().map_or(true, |m| m.len() == 0);
        let mut writer = csv::WriterBuilder::new()
            .has_headers(false)
            .from_writer(file);
        if is_new {
            writer
                .write_record(T::HEADER)
                .and_then(|()| writer.flush().map_err(csv::Error::from))
                .map_err(|e| format!("{}: {e}", path.display()))?;
        }
        let journal = Journal {
            path: path.to_path_buf(),
            writer: std::sync::Mutex::new(writer),
            rows: std::marker::PhantomData,
        };
        Ok((journal, existing))
    }

    /// Append rows (one run's) and flush them to disk.
    pub fn append(&self, rows: &[T]) -> Result<(), String> {
        let mut w = self.writer.lock().unwrap_or_else(|e| e.into_inner());
        rows.iter()
            .try_for_each(|r| w.serialize(r))
            .and_then(|()| w.flush().map_err(csv::Error::from))
            .map_err(|e| format!("{}: {e}", self.path.display()))
    }

    /// The journal's path.
    pub fn path(&self) -> &Path {
        &self.path
    }
}
