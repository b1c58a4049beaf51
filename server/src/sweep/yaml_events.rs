//! A safe, minimal walk over libyaml's event stream (the parser under serde_yaml_ng),
//! so a YAML body's shape can be bounded before serde_yaml_ng loads it whole.
//!
//! Only what the bounds need is exposed: the kind of each event and where it starts.
//! The walk stops at the first syntax error; serde_yaml_ng then reports that error itself.

use std::marker::PhantomData;
use std::mem::MaybeUninit;

use unsafe_libyaml as unsafe_sys;

/// What one event is, as far as the bounds care.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum EventKind {
    /// A document starts.
    DocumentStart,
    /// A sequence or a mapping opens.
    CollectionStart,
    /// A sequence or a mapping closes.
    CollectionEnd,
    /// A scalar of this many bytes.
    Scalar(usize),
    /// An alias (`*name`).
    Alias,
    /// Stream and document ends and starts that carry nothing.
    Other,
}

/// Where an event starts, 1-based as editors count.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Position {
    /// The line.
    pub line: u64,
    /// The column.
    pub column: u64,
}

/// libyaml's parser over one input, yielding events until the stream ends or an
/// error stops it.
pub struct Events<'input> {
    /// Boxed because libyaml keeps a pointer to the parser itself as its string
    /// reader's data: it must not move once the input is set.
    parser: Box<MaybeUninit<unsafe_sys::yaml_parser_t>>,
    finished: bool,
    input: PhantomData<&'input [u8]>,
}

impl<'input> Events<'input> {
    /// A parser over `input` (UTF-8, as serde_yaml_ng sets it), or `None` if libyaml
    /// cannot allocate its buffers.
    pub fn new(input: &'input [u8]) -> Option<Self> {
        let mut parser = Box::new(MaybeUninit::<unsafe_sys::yaml_parser_t>::uninit());
        // SAFETY: `yaml_parser_initialize` fills the whole struct (or fails, and then
        // nothing else touches it). The parser stays in its box, and `input` outlives
        // `Events` through the `'input` marker, so libyaml's pointers stay valid.
        unsafe {
            if unsafe_sys::yaml_parser_initialize(parser.as_mut_ptr()).fail {
                return None;
            }
            unsafe_sys::yaml_parser_set_encoding(parser.as_mut_ptr(), unsafe_sys::YAML_UTF8_ENCODING);
            unsafe_sys::yaml_parser_set_input_string(parser.as_mut_ptr(), input.as_ptr(), input.len() as u64);
        }
        Some(Self { parser, finished: false, input: PhantomData })
    }

    /// The next event, or `None` after the stream's end or a syntax error.
    pub fn next_event(&mut self) -> Option<(EventKind, Position)> {
        if self.finished {
            return None;
        }
        let mut event = MaybeUninit::<unsafe_sys::yaml_event_t>::uninit();
        // SAFETY: the parser was initialised in `new`; a successful `yaml_parser_parse`
        // initialises `event`, which is read once and then deleted (freeing its strings).
        unsafe {
            if unsafe_sys::yaml_parser_parse(self.parser.as_mut_ptr(), event.as_mut_ptr()).fail {
                self.finished = true;
                return None;
            }
            let event = event.as_mut_ptr();
            let kind = match (*event).type_ {
                unsafe_sys::YAML_DOCUMENT_START_EVENT => EventKind::DocumentStart,
                unsafe_sys::YAML_SEQUENCE_START_EVENT | unsafe_sys::YAML_MAPPING_START_EVENT => {
                    EventKind::CollectionStart
                }
                unsafe_sys::YAML_SEQUENCE_END_EVENT | unsafe_sys::YAML_MAPPING_END_EVENT => EventKind::CollectionEnd,
                unsafe_sys::YAML_SCALAR_EVENT => EventKind::Scalar((*event).data.scalar.length as usize),
                unsafe_sys::YAML_ALIAS_EVENT => EventKind::Alias,
                unsafe_sys::YAML_STREAM_END_EVENT => {
                    self.finished = true;
                    EventKind::Other
                }
                _ => EventKind::Other,
            };
            let mark = (*event).start_mark;
            unsafe_sys::yaml_event_delete(event);
            Some((kind, Position { line: mark.line + 1, column: mark.column + 1 }))
        }
    }
}

impl Drop for Events<'_> {
    fn drop(&mut self) {
        // SAFETY: an `Events` exists only with an initialised parser, deleted once here.
        unsafe { unsafe_sys::yaml_parser_delete(self.parser.as_mut_ptr()) }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn kinds(yaml: &str) -> Vec<EventKind> {
        let mut events = Events::new(yaml.as_bytes()).expect("a parser");
        std::iter::from_fn(|| events.next_event().map(|(kind, _)| kind)).filter(|k| *k != EventKind::Other).collect()
    }

    #[test]
    fn events_follow_the_document() {
        use EventKind::*;
        assert_eq!(
            kinds("a: [1, bc]\n---\n*x"),
            vec![
                DocumentStart,
                CollectionStart,
                Scalar(1),
                CollectionStart,
                Scalar(1),
                Scalar(2),
                CollectionEnd,
                CollectionEnd,
                DocumentStart,
                Alias
            ]
        );
    }

    #[test]
    fn a_syntax_error_ends_the_walk() {
        let mut events = Events::new(b"a: [1, 2").expect("a parser");
        let mut count = 0;
        while events.next_event().is_some() {
            count += 1;
        }
        assert!(count < 10);
        assert_eq!(events.next_event(), None);
    }
}
