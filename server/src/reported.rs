//! Bounds on what a worker sends over gRPC: names, counts and error texts, checked before
//! anything is stored (INVALID_ARGUMENT naming the field) or, for an error text, cut.
//!
//! A worker holds a token, not the operator's trust in every byte it sends: a 15 MiB
//! metric name or 600,000 result metrics would be stored, and shown, as given.

use relnav_worker::job::JobOutput;
use tonic::Status;

use crate::quote;

/// The longest name: a metric, an artifact, a kind, a worker's name or host (256 bytes).
pub const MAX_NAME_BYTES: usize = 256;
/// Job kinds one registration may list.
pub const MAX_KINDS: usize = 256;
/// Metric points one `ReportMetrics` call may carry (a worker sends 1,000 at most).
pub const MAX_POINTS_PER_CALL: usize = 10_000;
/// Metrics one result may hold (a `nav.eval` result has about 30).
pub const MAX_RESULT_METRICS: usize = 10_000;
/// The longest error text kept; a longer one is cut (8 KiB).
pub const MAX_ERROR_BYTES: usize = 8 << 10;

/// `value` is at most [`MAX_NAME_BYTES`] long.
pub fn check_name(field: &str, value: &str) -> Result<(), Status> {
    match value.len() <= MAX_NAME_BYTES {
        true => Ok(()),
        false => Err(Status::invalid_argument(format!("{field}: {} bytes, at most {MAX_NAME_BYTES}", value.len()))),
    }
}

/// The longest phase name a heartbeat may carry (32 bytes).
pub const MAX_PHASE_BYTES: usize = 32;

/// The phase a heartbeat names: none when empty, else a short lowercase name (the worker's
/// [`relnav_worker::job::Phase`] names; a newer worker's new phase is stored as sent).
pub fn check_phase(value: &str) -> Result<Option<&str>, Status> {
    let fits = value.len() <= MAX_PHASE_BYTES && value.bytes().all(|b| b.is_ascii_lowercase() || b == b'-');
    match (value.is_empty(), fits) {
        (true, _) => Ok(None),
        (false, true) => Ok(Some(value)),
        (false, false) => Err(Status::invalid_argument(format!(
            "phase {:?}: not at most {MAX_PHASE_BYTES} bytes of lowercase letters and '-'",
            quote::prefix(value, quote::QUOTED_BYTES)
        ))),
    }
}

/// `count` is at most `max`.
pub fn check_count(field: &str, count: usize, max: usize) -> Result<(), Status> {
    match count <= max {
        true => Ok(()),
        false => Err(Status::invalid_argument(format!("{field}: {count} entries, at most {max}"))),
    }
}

/// A result's metric names and count within bounds.
pub fn check_result(output: &JobOutput) -> Result<(), Status> {
    check_count("result_json.metrics", output.metrics.len(), MAX_RESULT_METRICS)?;
    output.metrics.keys().try_for_each(|name| check_name("result_json.metrics", name))
}

/// `error` cut to [`MAX_ERROR_BYTES`] at a character boundary, saying how much was cut.
pub fn cut_error(error: String) -> String {
    if error.len() <= MAX_ERROR_BYTES {
        return error;
    }
    let kept = quote::cut(&error, MAX_ERROR_BYTES);
    format!("{kept}… ({} more bytes cut)", error.len() - kept.len())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn long_names_and_counts_are_refused_naming_the_field() {
        assert!(check_name("name", &"n".repeat(MAX_NAME_BYTES)).is_ok());
        let refused = check_name("points.name", &"n".repeat(15 << 20)).expect_err("15 MiB");
        assert_eq!(refused.code(), tonic::Code::InvalidArgument);
        assert!(refused.message().starts_with("points.name: 15728640 bytes"), "{}", refused.message());
        assert!(check_count("kinds", MAX_KINDS + 1, MAX_KINDS).is_err());
        let mut output = JobOutput::default();
        output.metrics.extend((0..=MAX_RESULT_METRICS).map(|i| (format!("m{i}"), 1.0)));
        assert!(check_result(&output).is_err());
    }

    #[test]
    fn a_phase_is_every_name_a_worker_gives_and_nothing_else() {
        for phase in relnav_worker::job::Phase::ALL {
            assert_eq!(check_phase(phase.name()).expect("a worker's phase"), Some(phase.name()));
        }
        assert_eq!(check_phase("").expect("none"), None);
        for bad in ["Train", "train\n", "tr ain", &"p".repeat(MAX_PHASE_BYTES + 1), &"\u{7}".repeat(1 << 20)] {
            let refused = check_phase(bad).expect_err(bad);
            assert_eq!(refused.code(), tonic::Code::InvalidArgument);
            assert!(refused.message().starts_with("phase "), "{}", refused.message());
            assert!(refused.message().len() < 1024, "a bounded quote: {}", refused.message().len());
        }
    }

    #[test]
    fn a_long_error_is_cut_at_a_character_boundary() {
        assert_eq!(cut_error("short".into()), "short");
        let cut = cut_error("é".repeat(MAX_ERROR_BYTES));
        assert!(cut.len() < MAX_ERROR_BYTES + 40, "{}", cut.len());
        assert!(cut.ends_with(&format!("… ({} more bytes cut)", MAX_ERROR_BYTES)), "{}", &cut[cut.len() - 40..]);
    }
}
