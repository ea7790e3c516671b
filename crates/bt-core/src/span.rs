//! Byte spans into the input text and their conversion to line and column.

use serde::Serialize;

/// A half-open byte range `start..end` into the text a document was parsed from.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Hash, Serialize)]
pub struct Span {
    /// First byte of the range.
    pub start: usize,
    /// One past the last byte of the range.
    pub end: usize,
}

impl Span {
    /// The range `start..end`.
    pub const fn new(start: usize, end: usize) -> Self {
        Self { start, end }
    }

    /// An empty range at `at`.
    pub const fn point(at: usize) -> Self {
        Self { start: at, end: at }
    }

    /// This span moved forward by `offset` bytes (for text that was cut out of a larger input).
    pub const fn shifted(self, offset: usize) -> Self {
        Self { start: self.start + offset, end: self.end + offset }
    }
}

/// A 1-based line and column; the column counts characters, not bytes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub struct LineColumn {
    /// 1-based line number.
    pub line: usize,
    /// 1-based column, in characters.
    pub column: usize,
}

/// The line and column of one offset, by a scan of `text` up to it (no index, no allocation).
pub fn line_column(text: &str, offset: usize) -> LineColumn {
    line_columns_sorted(text, std::iter::once(offset)).next().expect("one offset")
}

/// Lines and columns of ascending offsets, lazily, in one pass.
fn line_columns_sorted(text: &str, offsets: impl Iterator<Item = usize>) -> impl Iterator<Item = LineColumn> {
    let (mut at, mut line, mut column) = (0, 1, 1);
    offsets.map(move |offset| {
        let mut target = offset.clamp(at, text.len());
        while !text.is_char_boundary(target) {
            target -= 1;
        }
        for c in text[at..target].chars() {
            if c == '\n' {
                line += 1;
                column = 1;
            } else {
                column += 1;
            }
        }
        at = target;
        LineColumn { line, column }
    })
}

/// Lines and columns of many offsets in one pass over `text`, linear however long its lines are.
/// The result is in the order of `offsets`.
pub fn line_columns(text: &str, offsets: &[usize]) -> Vec<LineColumn> {
    let mut order: Vec<usize> = (0..offsets.len()).collect();
    order.sort_by_key(|&i| offsets[i]);
    let mut result = vec![LineColumn { line: 1, column: 1 }; offsets.len()];
    for (&i, at) in order.iter().zip(line_columns_sorted(text, order.iter().map(|&i| offsets[i]))) {
        result[i] = at;
    }
    result
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn line_and_column_count_characters() {
        let text = "ab\nçd\n\nx";
        let at = |line, column| LineColumn { line, column };
        assert_eq!(line_column(text, 0), at(1, 1));
        assert_eq!(line_column(text, 3), at(2, 1));
        // 'd' sits after the two-byte 'ç'.
        assert_eq!(line_column(text, 5), at(2, 2));
        assert_eq!(line_column(text, 7), at(3, 1));
        assert_eq!(line_column(text, 8), at(4, 1));
        assert_eq!(line_column(text, 99), at(4, 2));
        // Many offsets, in any order, in one pass.
        assert_eq!(line_columns(text, &[8, 0, 5, 3]), [at(4, 1), at(1, 1), at(2, 2), at(2, 1)]);
    }
}
