//! Byte spans into the source text.
//!
//! Every AST node carries a [`Span`]: the half-open byte range `start..end`
//! of the text it was parsed from. Spans are plain data (two `u32`s would do,
//! but `usize` keeps indexing free of casts); line/column numbers are only
//! computed when a diagnostic is rendered (see [`crate::diag`]).

use std::fmt;

/// A half-open byte range `start..end` into one source file.
#[derive(Clone, Copy, PartialEq, Eq, Hash, Default, PartialOrd, Ord)]
pub struct Span {
    pub start: usize,
    pub end: usize,
}

impl Span {
    /// A span from `start` to `end` (swapped if given backwards).
    pub fn new(start: usize, end: usize) -> Span {
        if start <= end {
            Span { start, end }
        } else {
            Span {
                start: end,
                end: start,
            }
        }
    }

    /// An empty span at `pos`.
    pub fn point(pos: usize) -> Span {
        Span {
            start: pos,
            end: pos,
        }
    }

    /// The smallest span covering both `self` and `other`.
    pub fn to(self, other: Span) -> Span {
        Span {
            start: self.start.min(other.start),
            end: self.end.max(other.end),
        }
    }

    pub fn len(self) -> usize {
        self.end - self.start
    }

    pub fn is_empty(self) -> bool {
        self.start == self.end
    }

    /// Whether `pos` lies in `start..end`.
    pub fn contains(self, pos: usize) -> bool {
        self.start <= pos && pos < self.end
    }

    /// The text this span covers, if it is in range and on char boundaries.
    pub fn text(self, source: &str) -> Option<&str> {
        source.get(self.start..self.end)
    }
}

impl fmt::Debug for Span {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}..{}", self.start, self.end)
    }
}

impl From<pest::Span<'_>> for Span {
    fn from(s: pest::Span<'_>) -> Span {
        Span {
            start: s.start(),
            end: s.end(),
        }
    }
}

/// 1-based line and column (in chars) of byte offset `pos` in `source`.
/// Offsets past the end map to the end; offsets inside a multi-byte char map
/// to that char.
pub fn line_col(source: &str, pos: usize) -> (usize, usize) {
    let pos = floor_char_boundary(source, pos.min(source.len()));
    let before = &source[..pos];
    let line = before.bytes().filter(|&b| b == b'\n').count() + 1;
    let line_start = before.rfind('\n').map(|i| i + 1).unwrap_or(0);
    let col = source[line_start..pos].chars().count() + 1;
    (line, col)
}

/// Line starts and char counts of one source text, built once in `O(n)`,
/// so that each [`LineIndex::line_col`] costs `O(log n)` plus at most one
/// block of bytes (rendering 200 000 diagnostics of one file stays linear).
pub struct LineIndex<'a> {
    source: &'a str,
    /// Byte offset of the start of each line.
    starts: Vec<usize>,
    /// Number of chars before each `BLOCK`-byte block.
    chars_before: Vec<usize>,
}

const BLOCK: usize = 1024;

impl<'a> LineIndex<'a> {
    pub fn new(source: &'a str) -> LineIndex<'a> {
        let bytes = source.as_bytes();
        let mut starts = vec![0];
        starts.extend(
            bytes
                .iter()
                .enumerate()
                .filter(|(_, &b)| b == b'\n')
                .map(|(i, _)| i + 1),
        );
        let mut chars_before = Vec::with_capacity(bytes.len() / BLOCK + 1);
        let mut n = 0;
        for block in bytes.chunks(BLOCK) {
            chars_before.push(n);
            n += count_chars(block);
        }
        LineIndex {
            source,
            starts,
            chars_before,
        }
    }

    /// Chars in `source[..pos]` (`pos` on a char boundary).
    fn chars_to(&self, pos: usize) -> usize {
        let b = pos / BLOCK;
        match self.chars_before.get(b) {
            Some(&n) => n + count_chars(&self.source.as_bytes()[b * BLOCK..pos]),
            None => count_chars(&self.source.as_bytes()[..pos]),
        }
    }

    /// The same as [`line_col`].
    pub fn line_col(&self, pos: usize) -> (usize, usize) {
        let pos = floor_char_boundary(self.source, pos.min(self.source.len()));
        let line = self.starts.partition_point(|&s| s <= pos);
        let start = self.starts[line - 1];
        (line, self.chars_to(pos) - self.chars_to(start) + 1)
    }

    /// 1-based line of `pos`.
    pub fn line(&self, pos: usize) -> usize {
        self.starts
            .partition_point(|&s| s <= pos.min(self.source.len()))
    }
}

/// Chars in UTF-8 bytes (bytes that do not continue a char).
fn count_chars(bytes: &[u8]) -> usize {
    bytes.iter().filter(|&&b| (b & 0xC0) != 0x80).count()
}

/// The smallest char boundary `>= pos`.
pub fn ceil_char_boundary(s: &str, pos: usize) -> usize {
    let mut p = pos.min(s.len());
    while p < s.len() && !s.is_char_boundary(p) {
        p += 1;
    }
    p
}

/// The largest char boundary `<= pos` (std's version is unstable).
pub fn floor_char_boundary(s: &str, pos: usize) -> usize {
    let mut p = pos.min(s.len());
    while p > 0 && !s.is_char_boundary(p) {
        p -= 1;
    }
    p
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn line_col_counts_chars() {
        let s = "ab\nc≤d\n";
        assert_eq!(line_col(s, 0), (1, 1));
        assert_eq!(line_col(s, 3), (2, 1));
        assert_eq!(line_col(s, 4), (2, 2));
        // 'd' comes after the 3-byte '≤'
        assert_eq!(line_col(s, 7), (2, 3));
        // inside '≤' maps to '≤'
        assert_eq!(line_col(s, 5), (2, 2));
        assert_eq!(line_col(s, 100), (3, 1));
    }

    #[test]
    fn line_index_agrees_with_line_col() {
        let mut s = String::from("ab\nc≤d\n\u{1F600}x\n");
        for k in 0..3000 {
            s.push_str(if k % 7 == 0 { "é" } else { "a" });
            if k % 500 == 0 {
                s.push('\n');
            }
        }
        let ix = LineIndex::new(&s);
        for pos in (0..s.len() + 3).chain([5, 6, 12]) {
            assert_eq!(ix.line_col(pos), line_col(&s, pos), "at {pos}");
            assert_eq!(ix.line(pos), line_col(&s, pos).0, "at {pos}");
        }
    }

    #[test]
    fn to_covers_both() {
        assert_eq!(Span::new(3, 5).to(Span::new(1, 4)), Span::new(1, 5));
        assert_eq!(Span::new(5, 3), Span::new(3, 5));
    }
}
