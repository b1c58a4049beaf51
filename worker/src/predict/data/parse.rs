//! Small text-parsing helpers shared by the loaders: numbered lines and typed fields.
//! Part of the data pipeline for the paper's Section VI-B benchmarks.
//!
//! Every failure becomes a [`DataError`] naming the file and the 1-based line.

use std::path::{Path, PathBuf};

use super::DataError;

/// Reads a whole file as UTF-8, naming the path on failure.
pub(crate) fn read_text(path: &Path) -> Result<String, DataError> {
    std::fs::read_to_string(path).map_err(|err| match err.kind() {
        std::io::ErrorKind::NotFound => DataError::Missing { path: path.to_owned(), what: "data file".into() },
        _ => DataError::io(path, err),
    })
}

/// The files in `dir` whose names end with `suffix`, sorted by name.
pub(crate) fn list_files(dir: &Path, suffix: &str, what: &str) -> Result<Vec<PathBuf>, DataError> {
    if !dir.is_dir() {
        return Err(DataError::Missing { path: dir.to_owned(), what: what.into() });
    }
    let entries = std::fs::read_dir(dir).map_err(|err| DataError::io(dir, err))?;
    let mut files = Vec::new();
    for entry in entries {
        let entry = entry.map_err(|err| DataError::io(dir, err))?;
        let path = entry.path();
        let matches = path.file_name().and_then(|name| name.to_str()).is_some_and(|name| name.ends_with(suffix));
        if matches && path.is_file() {
            files.push(path);
        }
    }
    files.sort();
    Ok(files)
}

/// Non-blank lines with their 1-based numbers; a trailing `\r` is dropped.
pub(crate) fn numbered_lines(text: &str) -> impl Iterator<Item = (usize, &str)> {
    text.lines()
        .enumerate()
        .map(|(index, line)| (index + 1, line.strip_suffix('\r').unwrap_or(line)))
        .filter(|(_, line)| !line.trim().is_empty())
}

/// Splits `line` on `separator` (whitespace when `None`) into exactly `N` fields.
pub(crate) fn fields<'a, const N: usize>(
    path: &Path,
    line_no: usize,
    line: &'a str,
    separator: Option<char>,
) -> Result<[&'a str; N], DataError> {
    let mut out = [""; N];
    let mut count = 0;
    let mut put = |field: &'a str| {
        if count < N {
            out[count] = field.trim();
        }
        count += 1;
    };
    match separator {
        Some(separator) => line.split(separator).for_each(&mut put),
        None => line.split_whitespace().for_each(&mut put),
    }
    if count != N {
        return Err(DataError::parse(path, line_no, format!("expected {N} fields, found {count}")));
    }
    Ok(out)
}

/// A finite float.
pub(crate) fn float(path: &Path, line_no: usize, name: &str, field: &str) -> Result<f64, DataError> {
    match field.parse::<f64>() {
        Ok(value) if value.is_finite() => Ok(value),
        Ok(_) => Err(DataError::parse(path, line_no, format!("{name} is not finite"))),
        Err(_) => Err(DataError::parse(path, line_no, format!("{name} is not a number"))),
    }
}

/// An integer, also accepted when written as an integral float (`12.0`).
pub(crate) fn integer(path: &Path, line_no: usize, name: &str, field: &str) -> Result<i64, DataError> {
    if let Ok(value) = field.parse::<i64>() {
        return Ok(value);
    }
    let value = float(path, line_no, name, field)?;
    if value.fract() != 0.0 || value.abs() > 2f64.powi(53) {
        return Err(DataError::parse(path, line_no, format!("{name} is not an integer")));
    }
    Ok(value as i64)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A dataset file's text never reaches an error message (a worker may be pointed at a
    /// file it should not show): errors name the file, the line and the field only.
    #[test]
    fn errors_name_the_line_and_field_never_the_text() {
        let path = Path::new("data/train.txt");
        for err in [
            float(path, 3, "x", "SECRET-42").expect_err("not a number"),
            integer(path, 3, "frame", "SECRET").expect_err("not an integer"),
            integer(path, 3, "frame", "0.5").expect_err("not integral"),
        ] {
            let text = err.to_string();
            assert!(text.starts_with("data/train.txt:3: "), "{text}");
            assert!(!text.contains("SECRET") && !text.contains("0.5"), "{text}");
        }
    }
}
