//! Length-prefixed blocks after a magic line: the container of every relnav checkpoint
//! (the predictor's of Section IV and the navigator's of Section V).
//!
//! Layout (little-endian): the magic, then each block as a u64 length and its bytes.

/// Why bytes are not a well-formed container.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{0}")]
pub struct FramingError(pub String);

/// `magic` followed by each of `blocks`, length-prefixed.
pub fn encode(magic: &[u8], blocks: &[&[u8]]) -> Vec<u8> {
    let len = magic.len() + blocks.iter().map(|b| 8 + b.len()).sum::<usize>();
    let mut out = Vec::with_capacity(len);
    out.extend_from_slice(magic);
    for block in blocks {
        out.extend_from_slice(&(block.len() as u64).to_le_bytes());
        out.extend_from_slice(block);
    }
    out
}

/// The first `names.len()` blocks after `magic` (named in errors), and what follows them.
pub fn split<'a>(
    bytes: &'a [u8],
    magic: &[u8],
    what: &str,
    names: &[&str],
) -> Result<(Vec<&'a [u8]>, &'a [u8]), FramingError> {
    let bad = |message: String| FramingError(message);
    let mut rest = bytes.strip_prefix(magic).ok_or_else(|| bad(format!("not a {what} (bad magic)")))?;
    let mut blocks = Vec::with_capacity(names.len());
    for name in names {
        let (len, tail) = rest.split_first_chunk::<8>().ok_or_else(|| bad(format!("truncated before the {name}")))?;
        let len = usize::try_from(u64::from_le_bytes(*len)).map_err(|_| bad("block length overflows".into()))?;
        if tail.len() < len {
            return Err(bad(format!("truncated {name}: {len} bytes announced, {} left", tail.len())));
        }
        blocks.push(&tail[..len]);
        rest = &tail[len..];
    }
    Ok((blocks, rest))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn blocks_round_trip_and_damage_is_named() {
        let bytes = encode(b"M\n", &[b"abc", b"", b"z"]);
        let (blocks, rest) = split(&bytes, b"M\n", "thing", &["a", "b", "c"]).expect("splits");
        assert_eq!(blocks, vec![&b"abc"[..], b"", b"z"]);
        assert!(rest.is_empty());
        let (first, rest) = split(&bytes, b"M\n", "thing", &["a"]).expect("splits");
        assert_eq!(first, vec![&b"abc"[..]]);
        assert_eq!(rest.len(), bytes.len() - 2 - 8 - 3);
        let err = split(b"X\n", b"M\n", "thing", &["a"]).expect_err("bad magic");
        assert!(err.0.contains("not a thing"), "{err}");
        let err = split(&bytes[..bytes.len() - 1], b"M\n", "thing", &["a", "b", "c"]).expect_err("truncated");
        assert!(err.0.contains("truncated c"), "{err}");
    }
}
