//! A run's metric series as a bundle stores it: `metrics.tsv.gz`, the `step name value`
//! lines of `relnav run --out`'s `metrics.tsv`, gzip with no name and no timestamp.

use std::collections::BTreeMap;
use std::io::{BufRead as _, BufReader, Read as _, Write as _};

use anyhow::Context as _;
use flate2::read::GzDecoder;
use flate2::{Compression, GzBuilder};

/// The series' file name in each run's folder.
pub const SERIES_FILE: &str = "metrics.tsv.gz";
/// The header line.
const HEADER: &str = "step\tname\tvalue";
/// The longest line read (a metric name is at most a few dozen bytes).
const MAX_LINE_BYTES: u64 = 1024;

/// One metric point: step, name, value.
pub type Point = (u64, String, f64);

/// The points, names sorted, each name's points in report order, as gzip bytes.
pub fn encode(points: &BTreeMap<String, Vec<(u64, f64)>>) -> anyhow::Result<Vec<u8>> {
    let mut text = format!("{HEADER}\n");
    for (name, line) in points {
        for (step, value) in line {
            // f64's Display round-trips exactly.
            text.push_str(&format!("{step}\t{name}\t{value}\n"));
        }
    }
    // mtime 0 and no file name: equal points give equal bytes.
    let mut encoder = GzBuilder::new().mtime(0).write(Vec::new(), Compression::best());
    encoder.write_all(text.as_bytes()).context("compressing")?;
    encoder.finish().context("compressing")
}

/// `line` cut to at most `max` points (at least 2), evenly spaced by index, its first
/// and last kept: a curve's shape and its end survive, its sampling becomes coarser.
pub fn thin(line: &[(u64, f64)], max: usize) -> Vec<(u64, f64)> {
    let (n, max) = (line.len(), max.max(2));
    if n <= max {
        return line.to_vec();
    }
    // Index i (n-1) / (max-1): strictly increasing because n > max, ends at n - 1.
    (0..max).map(|i| line[i * (n - 1) / (max - 1)]).collect()
}

/// The points of `gzip`, in file order; refused past `max_points`, or at a line that
/// is not `step name value` (the message names the line), without reading further.
pub fn decode(gzip: &[u8], max_points: usize) -> Result<Vec<Point>, String> {
    let mut reader = BufReader::new(GzDecoder::new(gzip));
    let mut line = String::new();
    let mut points = Vec::new();
    for number in 1.. {
        line.clear();
        let read = reader.by_ref().take(MAX_LINE_BYTES + 1).read_line(&mut line).map_err(|err| {
            format!(
                "line {number}: {}",
                if err.kind() == std::io::ErrorKind::InvalidData { "not UTF-8" } else { "not gzip" }
            )
        })?;
        if read == 0 {
            break;
        }
        if MAX_LINE_BYTES < read as u64 {
            return Err(format!("line {number} is longer than {MAX_LINE_BYTES} bytes"));
        }
        let text = line.strip_suffix('\n').ok_or_else(|| format!("line {number} does not end"))?;
        if number == 1 {
            if text != HEADER {
                return Err(format!("line 1 is not the header `{}`", HEADER.replace('\t', " ")));
            }
            continue;
        }
        if points.len() == max_points {
            return Err(format!("more than {max_points} metric points"));
        }
        points.push(point(text).ok_or_else(|| format!("line {number} is not `step name value`"))?);
    }
    Ok(points)
}

/// A `step\tname\tvalue` line: a step within i64, a name of printable characters.
fn point(text: &str) -> Option<Point> {
    let mut fields = text.split('\t');
    let (step, name, value) = (fields.next()?, fields.next()?, fields.next()?);
    let step: u64 = step.parse().ok().filter(|&step| i64::try_from(step).is_ok())?;
    let printable = !name.is_empty() && !name.chars().any(char::is_control);
    (fields.next().is_none() && printable).then_some(())?;
    Some((step, name.to_owned(), value.parse().ok()?))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn points_round_trip_exactly_and_equal_points_give_equal_bytes() {
        let mut points = BTreeMap::new();
        points.insert("b".to_owned(), vec![(0, 0.1 + 0.2), (5, f64::NAN)]);
        points.insert("a".to_owned(), vec![(3, -1e-300)]);
        let bytes = encode(&points).unwrap();
        assert_eq!(bytes, encode(&points).unwrap());
        let back = decode(&bytes, 3).unwrap();
        assert_eq!(back[0], (3, "a".into(), -1e-300));
        assert_eq!(back[1], (0, "b".into(), 0.1 + 0.2));
        assert!(back[2].2.is_nan());
    }

    #[test]
    fn thinning_keeps_the_ends_and_evenly_spaced_points_in_order() {
        let line: Vec<(u64, f64)> = (0..10).map(|i| (i * 480, i as f64)).collect();
        assert_eq!(thin(&line, 10), line);
        assert_eq!(thin(&line[..3], 5), line[..3]);
        let steps = |kept: Vec<(u64, f64)>| kept.iter().map(|p| p.0 / 480).collect::<Vec<_>>();
        assert_eq!(steps(thin(&line, 2)), [0, 9]);
        assert_eq!(steps(thin(&line, 4)), [0, 3, 6, 9]);
        assert_eq!(steps(thin(&line, 1)), [0, 9], "fewer than two is read as two");
        for max in 2..10 {
            let kept = steps(thin(&line, max));
            assert_eq!(kept.len(), max);
            assert!(kept.windows(2).all(|w| w[0] < w[1]), "{kept:?}");
            assert_eq!((kept[0], kept[max - 1]), (0, 9));
        }
    }

    #[test]
    fn too_many_points_and_bad_lines_are_refused_by_line() {
        let mut points = BTreeMap::new();
        points.insert("loss".to_owned(), vec![(0, 1.0), (1, 2.0)]);
        assert_eq!(decode(&encode(&points).unwrap(), 1).unwrap_err(), "more than 1 metric points");
        let gzip = |text: &str| {
            let mut encoder = GzBuilder::new().write(Vec::new(), Compression::fast());
            encoder.write_all(text.as_bytes()).unwrap();
            encoder.finish().unwrap()
        };
        assert_eq!(decode(&gzip("step\tname\tvalue\n1\tx\n"), 9).unwrap_err(), "line 2 is not `step name value`");
        assert_eq!(decode(&gzip("step\tname\tvalue\n-1\tx\t2\n"), 9).unwrap_err(), "line 2 is not `step name value`");
        assert_eq!(decode(&gzip("x\n"), 9).unwrap_err(), "line 1 is not the header `step name value`");
        assert!(decode(&gzip(&format!("step\tname\tvalue\n1\t{}\t2\n", "n".repeat(2000))), 9).is_err());
        assert_eq!(decode(b"not gzip at all", 9).unwrap_err(), "line 1: not gzip");
    }
}
