//! The entries an [`super::XmlDocument`] stores: fixed-size records with 32-bit spans.

use crate::span::Span;

/// A byte range with 32-bit offsets (inputs are at most [`super::MAX_INPUT_LEN`] bytes).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) struct Span32 {
    start: u32,
    end: u32,
}

impl Span32 {
    /// No range: the side buffer is shorter than the input, so no range of it starts here.
    const NONE: Self = Self { start: u32::MAX, end: u32::MAX };

    /// The range `start..end`; both fit in 32 bits once the input length has been checked.
    pub(crate) fn new(start: usize, end: usize) -> Self {
        Self { start: start as u32, end: end as u32 }
    }

    /// The range as a [`Span`].
    pub(crate) fn get(self) -> Span {
        Span::new(self.start as usize, self.end as usize)
    }

    /// The bytes this range covers in `text`.
    pub(crate) fn bytes_of(self, text: &str) -> &[u8] {
        &text.as_bytes()[self.start as usize..self.end as usize]
    }

    /// The text this range covers in `text`.
    pub(crate) fn of(self, text: &str) -> &str {
        &text[self.start as usize..self.end as usize]
    }
}

/// What a node entry is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum EntryKind {
    /// An element; `name` is its tag name.
    Element,
    /// A comment; `name` is its text.
    Comment,
    /// Character data as written; `name` is its text.
    Text,
    /// Character data changed by entity or newline processing; `name` is its text in the
    /// document's side buffer.
    DecodedText,
    /// A `<?…?>` declaration.
    Declaration,
    /// A `<!…>` construct.
    Unknown,
}

/// One node. Nodes are stored in document order, so an element's children follow it, up to
/// `end`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub(crate) struct Entry {
    /// The start tag, or the whole node for the others.
    pub(crate) span: Span32,
    /// The tag name or the node's text (see [`EntryKind`]).
    pub(crate) name: Span32,
    /// The index of the element's first attribute; its attributes run up to the next entry's.
    pub(crate) first_attribute: u32,
    /// The index just past this node's last descendant: its next sibling, if it has one.
    pub(crate) end: u32,
    /// What the node is.
    pub(crate) kind: EntryKind,
}

/// One attribute.
#[derive(Debug, Clone, PartialEq, Eq)]
pub(crate) struct AttributeEntry {
    /// The name.
    pub(crate) name: Span32,
    /// The value as written, between the quotes.
    pub(crate) value: Span32,
    /// The value after entity and newline processing, in the side buffer, or [`Span32::NONE`]
    /// when that left it as written (a sentinel rather than an `Option`, which would take 4
    /// more bytes).
    decoded: Span32,
}

impl AttributeEntry {
    /// An attribute whose value, after decoding, is `decoded` in the side buffer (`None`: as
    /// written).
    pub(crate) fn new(name: Span32, value: Span32, decoded: Option<Span32>) -> Self {
        Self { name, value, decoded: decoded.unwrap_or(Span32::NONE) }
    }

    /// Where the decoded value is in the side buffer, when decoding changed it.
    pub(crate) fn decoded(&self) -> Option<Span32> {
        (self.decoded != Span32::NONE).then_some(self.decoded)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn entries_are_small() {
        use std::mem::size_of;
        // Besides its 18 bytes of text, `<GRASP obj="cup"/>` costs one entry and one attribute
        // entry here (and 8 bytes in the typed model): 70 bytes in all, under 5x.
        assert_eq!(size_of::<Entry>(), 28);
        assert_eq!(size_of::<AttributeEntry>(), 24);
    }
}
