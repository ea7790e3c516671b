//! Strict XML 1.0 well-formedness in one pass over the text, building no tree.
//!
//! The check keeps only what the decision needs: where each open element's name starts, the
//! attribute names of the tag being read and the internal entities of the DTD, all as offsets
//! into the text. Its memory follows the nesting depth, not the size of the document.
//!
//! It decides as roxmltree 0.21 decides and reports roxmltree's first error (the same
//! [`roxmltree::Error`], so the same message and position), except that namespace rules (bound
//! prefixes, `xmlns` declarations) are not checked: they are not part of XML 1.0. Where XML 1.0
//! leaves a parser room, the rules are roxmltree's:
//!
//! * names are qualified names (at most one `:`, each part starting like a name);
//! * an entity's replacement text is its literal value, read as content where the reference is in
//!   text (it may open elements that the text after the reference closes) and scanned for further
//!   references where it is in an attribute value;
//! * references nest at most [`MAX_NESTING`] deep, and one reference may lead to at most 255 nested
//!   ones;
//! * entities declared outside the document (`SYSTEM`, `PUBLIC`) are not read, so a reference to one
//!   is to an unknown entity.
//!
//! The entity-expansion budget ([`super::expansion`]) runs first, so reading replacement texts
//! costs at most that budget.

use super::expansion::MAX_NESTING;
use memchr::{memchr, memchr2, memmem};
use roxmltree::{Error, TextPos};
use std::collections::{HashMap, HashSet};
use std::ops::Range;

type Result<T> = std::result::Result<T, Error>;

/// References one reference may lead to through the entities it names.
const MAX_NESTED_REFERENCES: u8 = u8::MAX;

/// Attributes a tag may have before repeated names are looked up in a hash set.
const LINEAR_ATTRIBUTES: usize = 16;

const BYTE_ORDER_MARK: &[u8] = b"\xEF\xBB\xBF";

/// Whether roxmltree reports `error` for a namespace rule, which this check leaves out: a text
/// that roxmltree stops on for such a rule gets this check's own verdict.
pub fn namespace_rule(error: &Error) -> bool {
    matches!(
        error,
        Error::UnknownNamespace(..)
            | Error::DuplicatedNamespace(..)
            | Error::InvalidElementNamePrefix(..)
            | Error::InvalidXmlPrefixUri(..)
            | Error::UnexpectedXmlUri(..)
            | Error::UnexpectedXmlnsUri(..)
    )
}

/// Checks that `text` is well-formed; the error is the first one roxmltree would report.
pub fn check(text: &str) -> Result<()> {
    Checker {
        text,
        entities: HashMap::new(),
        open: Vec::new(),
        tag_seen: false,
        nesting: 0,
        nested: 0,
        tag: Vec::new(),
    }
    .document()
}

/// The state of one check.
struct Checker<'t> {
    text: &'t str,
    /// Internal general entities: the value of each name's first declaration.
    entities: HashMap<&'t str, Range<usize>>,
    /// Where the name of each open element starts, outermost first.
    open: Vec<usize>,
    /// Whether a start tag was read since the current entity's text began; an end tag first in an
    /// entity's text is refused.
    tag_seen: bool,
    /// Entity references being read inside one another.
    nesting: u32,
    /// References read inside the outermost one being read.
    nested: u8,
    /// The attributes of the tag being read: where each starts, and its name.
    tag: Vec<(usize, Range<usize>)>,
}

/// How a start tag ended.
#[derive(PartialEq)]
enum TagEnd {
    /// `>`: content and an end tag follow.
    Open,
    /// `/>`.
    Empty,
    /// The text ended inside the tag (roxmltree lets this pass; the missing element is reported
    /// later).
    Unterminated,
}

/// A reference after `&`.
enum Reference<'t> {
    /// A character reference or one of the five predefined entities.
    Char(char),
    /// A named entity.
    Entity(&'t str),
}

impl<'t> Checker<'t> {
    /// `document ::= prolog element Misc*`.
    fn document(mut self) -> Result<()> {
        let mut s = Cursor { text: self.text, pos: 0, end: self.text.len() };
        if s.starts_with(BYTE_ORDER_MARK) {
            s.pos += BYTE_ORDER_MARK.len();
        }
        s.declaration()?;
        s.misc()?;
        s.skip_spaces();
        if s.starts_with(b"<!DOCTYPE") {
            self.doctype(&mut s)?;
            s.misc()?;
        }
        s.skip_spaces();
        let mut rooted = false;
        if s.peek() == Some(b'<') {
            match self.start_tag(&mut s)? {
                TagEnd::Open => {
                    rooted = true;
                    self.content(&mut s)?;
                }
                TagEnd::Empty => rooted = true,
                TagEnd::Unterminated => {}
            }
        }
        s.misc()?;
        if !s.at_end() {
            return Err(Error::UnknownToken(s.here()));
        }
        if !rooted {
            return Err(Error::NoRootNode);
        }
        if !self.open.is_empty() {
            return Err(Error::UnclosedRootNode);
        }
        Ok(())
    }

    /// `<!DOCTYPE name ExternalID? [ internal subset ]>`: records the internal general entities.
    fn doctype(&mut self, s: &mut Cursor<'t>) -> Result<()> {
        let start = s.pos;
        s.pos += b"<!DOCTYPE".len();
        s.spaces()?;
        s.skip_name()?;
        s.skip_spaces();
        s.external_id()?;
        s.skip_spaces();
        match s.byte()? {
            b'>' => {
                s.pos += 1;
                return Ok(());
            }
            b'[' => s.pos += 1,
            other => return Err(Error::InvalidChar2("'[' or '>'", other, s.here())),
        }
        while !s.at_end() {
            s.skip_spaces();
            if s.starts_with(b"<!ENTITY") {
                self.entity_declaration(s)?;
            } else if s.starts_with(b"<!--") {
                s.comment()?;
            } else if s.starts_with(b"<?") {
                s.processing_instruction()?;
            } else if s.starts_with(b"]") {
                s.pos += 1;
                s.skip_spaces();
                return match s.peek() {
                    Some(b'>') => {
                        s.pos += 1;
                        Ok(())
                    }
                    Some(other) => Err(Error::InvalidChar2("'>'", other, s.here())),
                    None => Err(Error::UnexpectedEndOfStream),
                };
            } else if [b"<!ELEMENT".as_slice(), b"<!ATTLIST", b"<!NOTATION"].iter().any(|d| s.starts_with(d)) {
                match memchr(b'>', s.rest()) {
                    Some(gt) => s.pos += gt + 1,
                    None => return Err(Error::UnknownToken(position(self.text, start))),
                }
            } else {
                return Err(Error::UnknownToken(s.here()));
            }
        }
        Ok(())
    }

    /// `<!ENTITY name "value">`, `<!ENTITY % name …>` or an external entity.
    fn entity_declaration(&mut self, s: &mut Cursor<'t>) -> Result<()> {
        s.pos += b"<!ENTITY".len();
        s.spaces()?;
        let general = !s.eat(b'%');
        if !general {
            s.spaces()?;
        }
        let name = s.name()?;
        s.spaces()?;
        match s.byte()? {
            quote @ (b'"' | b'\'') => {
                s.pos += 1;
                let value = s.pos..s.pos + memchr(quote, s.rest()).unwrap_or(s.rest().len());
                s.pos = value.end;
                s.expect(quote)?;
                if general {
                    self.entities.entry(name).or_insert(value);
                }
            }
            b'S' | b'P' => {
                if !s.external_id()? {
                    return Err(Error::InvalidExternalID(s.here()));
                }
                if general {
                    s.skip_spaces();
                    if s.starts_with(b"NDATA") {
                        s.pos += b"NDATA".len();
                        s.spaces()?;
                        s.skip_name()?;
                    }
                }
            }
            other => return Err(Error::InvalidChar2("a quote, SYSTEM or PUBLIC", other, s.here())),
        }
        s.skip_spaces();
        s.expect(b'>')
    }

    /// `content ::= CharData? ((element | Reference | CDSect | PI | Comment) CharData?)*`, up to
    /// the end tag of the element it is the content of (or the end of the cursor's range). Nested
    /// elements are counted, not recursed into.
    fn content(&mut self, s: &mut Cursor<'t>) -> Result<()> {
        let mut depth: u32 = 0;
        while let Some(byte) = s.peek() {
            if byte != b'<' {
                self.text_run(s)?;
                continue;
            }
            match s.peek_at(1) {
                None => return Err(Error::UnknownToken(s.here())),
                Some(b'!') if s.starts_with(b"<!--") => s.comment()?,
                Some(b'!') if s.starts_with(b"<![CDATA[") => s.cdata()?,
                Some(b'!') => return Err(Error::UnknownToken(s.here())),
                Some(b'?') => s.processing_instruction()?,
                Some(b'/') => {
                    self.end_tag(s)?;
                    if depth == 0 {
                        break;
                    }
                    depth -= 1;
                }
                Some(_) => {
                    if self.start_tag(s)? == TagEnd::Open {
                        depth = depth.checked_add(1).ok_or(Error::NodesLimitReached)?;
                    }
                }
            }
        }
        Ok(())
    }

    /// A start tag, from its `<`; an open element is pushed on the stack.
    fn start_tag(&mut self, s: &mut Cursor<'t>) -> Result<TagEnd> {
        s.pos += 1;
        let name = s.qname()?;
        self.tag_seen = true;
        self.tag.clear();
        while !s.at_end() {
            let spaced = s.starts_with_space();
            s.skip_spaces();
            let at = s.pos;
            match s.byte()? {
                b'/' => {
                    s.pos += 1;
                    s.expect(b'>')?;
                    self.no_repeated_attribute()?;
                    return Ok(TagEnd::Empty);
                }
                b'>' => {
                    s.pos += 1;
                    self.no_repeated_attribute()?;
                    self.open.push(name.start);
                    return Ok(TagEnd::Open);
                }
                other if !spaced => return Err(Error::InvalidChar2("a whitespace", other, s.here())),
                _ => {
                    let attribute = s.qname()?;
                    s.equals()?;
                    let quote = s.quote()?;
                    let value_start = s.pos;
                    let Some(stop) = memchr2(quote, b'<', s.rest()) else { return Err(Error::UnexpectedEndOfStream) };
                    let value = value_start..value_start + stop;
                    s.valid_chars(value.clone())?;
                    s.pos = value.end;
                    s.expect(quote)?;
                    self.references(value, Place::Attribute)?;
                    self.tag.push((at, attribute));
                }
            }
        }
        Ok(TagEnd::Unterminated)
    }

    /// No attribute of the tag just read repeats an earlier one's name (prefix and local part).
    fn no_repeated_attribute(&self) -> Result<()> {
        // Local parts first: they usually differ in length, which needs no byte comparison.
        let name = |i: usize| {
            let (prefix, local) = split_qname(&self.text[self.tag[i].1.clone()]);
            (local, prefix)
        };
        let repeated = if self.tag.len() <= LINEAR_ATTRIBUTES {
            let mut names = [("", ""); LINEAR_ATTRIBUTES];
            for (i, slot) in names.iter_mut().take(self.tag.len()).enumerate() {
                *slot = name(i);
            }
            (1..self.tag.len()).find(|&i| names[..i].contains(&names[i]))
        } else {
            let mut seen = HashSet::with_capacity(self.tag.len());
            (0..self.tag.len()).find(|&i| !seen.insert(name(i)))
        };
        match repeated {
            None => Ok(()),
            Some(i) => Err(Error::DuplicatedAttribute(name(i).0.to_owned(), position(self.text, self.tag[i].0))),
        }
    }

    /// An end tag, from its `</`; it must close the innermost open element.
    fn end_tag(&mut self, s: &mut Cursor<'t>) -> Result<()> {
        let at = s.pos;
        s.pos += 2;
        let name = s.qname()?;
        s.skip_spaces();
        s.expect(b'>')?;
        if !self.tag_seen {
            return Err(Error::UnexpectedEntityCloseTag(position(self.text, at)));
        }
        let Some(opened) = self.open.pop() else {
            return Err(Error::UnexpectedEntityCloseTag(position(self.text, at)));
        };
        let mut reread = Cursor { text: self.text, pos: opened, end: self.text.len() };
        let expected = split_qname(&self.text[reread.qname()?]);
        let actual = split_qname(&self.text[name]);
        if expected != actual {
            return Err(Error::UnexpectedCloseTag(joined(expected), joined(actual), position(self.text, at)));
        }
        Ok(())
    }

    /// Character data up to the next `<`, with its references.
    fn text_run(&mut self, s: &mut Cursor<'t>) -> Result<()> {
        let start = s.pos;
        let end = memchr(b'<', s.rest()).map_or(s.end, |lt| start + lt);
        s.valid_chars(start..end)?;
        s.pos = end;
        let run = &self.text.as_bytes()[start..end];
        if memchr(b'>', run).is_some() && memmem::find(run, b"]]>").is_some() {
            return Err(Error::InvalidCharacterData(s.here()));
        }
        self.references(start..end, Place::Text)
    }

    /// Reads each reference in `range` (text or an attribute value), entities included.
    fn references(&mut self, range: Range<usize>, place: Place) -> Result<()> {
        let mut from = range.start;
        while let Some(amp) = memchr(b'&', &self.text.as_bytes()[from..range.end]) {
            let at = from + amp;
            let mut s = Cursor { text: self.text, pos: at, end: range.end };
            match s.reference() {
                None => return Err(Error::MalformedEntityReference(position(self.text, at))),
                Some(Reference::Char('<')) if place == Place::Attribute && self.nesting > 0 => {
                    return Err(Error::InvalidAttributeValue(position(self.text, at)));
                }
                Some(Reference::Char(_)) => {}
                Some(Reference::Entity(name)) => {
                    let Some(value) = self.entities.get(name).cloned() else {
                        return Err(Error::UnknownEntityReference(name.to_owned(), position(self.text, at)));
                    };
                    self.enter_entity(s.pos)?;
                    match place {
                        Place::Attribute => self.references(value, Place::Attribute)?,
                        Place::Text => {
                            let outer_tag_seen = std::mem::replace(&mut self.tag_seen, false);
                            self.content(&mut Cursor { text: self.text, pos: value.start, end: value.end })?;
                            self.tag_seen = outer_tag_seen;
                        }
                    }
                    self.leave_entity();
                }
            }
            from = s.pos;
        }
        Ok(())
    }

    /// Counts a reference being read at nesting level `self.nesting`; `after` is where it ends.
    fn enter_entity(&mut self, after: usize) -> Result<()> {
        if self.nesting > 0 {
            if self.nested == MAX_NESTED_REFERENCES {
                return Err(Error::EntityReferenceLoop(position(self.text, after)));
            }
            self.nested += 1;
        }
        if self.nesting >= MAX_NESTING {
            return Err(Error::EntityReferenceLoop(position(self.text, after)));
        }
        self.nesting += 1;
        Ok(())
    }

    fn leave_entity(&mut self) {
        self.nesting = self.nesting.saturating_sub(1);
        if self.nesting == 0 {
            self.nested = 0;
        }
    }
}

/// Where references are read: their entities are content in text, more value in attributes.
#[derive(Clone, Copy, PartialEq)]
enum Place {
    Text,
    Attribute,
}

/// A position in a range of the text (the whole text, or an entity's value).
struct Cursor<'t> {
    text: &'t str,
    pos: usize,
    end: usize,
}

impl<'t> Cursor<'t> {
    fn at_end(&self) -> bool {
        self.pos >= self.end
    }

    fn rest(&self) -> &'t [u8] {
        &self.text.as_bytes()[self.pos..self.end]
    }

    fn peek(&self) -> Option<u8> {
        self.peek_at(0)
    }

    fn peek_at(&self, ahead: usize) -> Option<u8> {
        self.rest().get(ahead).copied()
    }

    fn peek_char(&self) -> Option<char> {
        self.text[self.pos..self.end].chars().next()
    }

    /// The current byte; the end of the range is an error.
    fn byte(&self) -> Result<u8> {
        self.peek().ok_or(Error::UnexpectedEndOfStream)
    }

    fn starts_with(&self, prefix: &[u8]) -> bool {
        self.rest().starts_with(prefix)
    }

    fn starts_with_space(&self) -> bool {
        self.peek().is_some_and(is_space)
    }

    fn here(&self) -> TextPos {
        position(self.text, self.pos)
    }

    /// Consumes `byte` if it is next.
    fn eat(&mut self, byte: u8) -> bool {
        let next = self.peek() == Some(byte);
        self.pos += usize::from(next);
        next
    }

    /// Consumes `byte`, which must be next.
    fn expect(&mut self, byte: u8) -> Result<()> {
        let next = self.byte()?;
        if next != byte {
            return Err(Error::InvalidChar(byte, next, self.here()));
        }
        self.pos += 1;
        Ok(())
    }

    /// Consumes `literal`, which must be next.
    fn expect_str(&mut self, literal: &'static str) -> Result<()> {
        if !self.starts_with(literal.as_bytes()) {
            return Err(Error::InvalidString(literal, self.here()));
        }
        self.pos += literal.len();
        Ok(())
    }

    fn skip_spaces(&mut self) {
        self.pos += self.rest().iter().take_while(|&&b| is_space(b)).count();
    }

    /// Whitespace, at least one.
    fn spaces(&mut self) -> Result<()> {
        let next = self.byte()?;
        if !is_space(next) {
            return Err(Error::InvalidChar2("a whitespace", next, self.here()));
        }
        self.skip_spaces();
        Ok(())
    }

    /// `S? '=' S?`.
    fn equals(&mut self) -> Result<()> {
        self.skip_spaces();
        self.expect(b'=')?;
        self.skip_spaces();
        Ok(())
    }

    /// An opening quote; it is returned.
    fn quote(&mut self) -> Result<u8> {
        match self.byte()? {
            quote @ (b'"' | b'\'') => {
                self.pos += 1;
                Ok(quote)
            }
            other => Err(Error::InvalidChar2("a quote", other, self.here())),
        }
    }

    /// No character in `range` is outside XML 1.0's `Char`.
    fn valid_chars(&self, range: Range<usize>) -> Result<()> {
        // Only control bytes and the lead byte of U+FFFE/U+FFFF need a closer look.
        let suspect = |b: &u8| (*b < 0x20 && !is_space(*b)) || *b == 0xEF;
        let mut from = range.start;
        while let Some(i) = self.text.as_bytes()[from..range.end].iter().position(suspect) {
            let at = from + i;
            let Some(c) = self.text[at..].chars().next() else { break };
            if !is_xml_char(c) {
                return Err(Error::NonXmlChar(c, position(self.text, at)));
            }
            from = at + c.len_utf8();
        }
        Ok(())
    }

    /// `Name`, possibly empty at the end of the range.
    fn skip_name(&mut self) -> Result<()> {
        let start = self.pos;
        let Some(first) = self.peek_char() else { return Ok(()) };
        if !is_name_start(first) {
            return Err(Error::InvalidName(position(self.text, start)));
        }
        self.pos += first.len_utf8();
        while let Some(c) = self.peek_char().filter(|&c| is_name_char(c)) {
            self.pos += c.len_utf8();
        }
        Ok(())
    }

    /// `Name`, not empty.
    fn name(&mut self) -> Result<&'t str> {
        let start = self.pos;
        self.skip_name()?;
        if self.pos == start {
            return Err(Error::InvalidName(position(self.text, start)));
        }
        Ok(&self.text[start..self.pos])
    }

    /// A qualified name (`prefix:local` or `local`, each starting like a name), as a range.
    fn qname(&mut self) -> Result<Range<usize>> {
        let start = self.pos;
        let mut colon = None;
        while let Some(byte) = self.peek() {
            let len = match byte {
                b':' if colon.is_some() => return Err(Error::InvalidName(position(self.text, start))),
                b':' => {
                    colon = Some(self.pos);
                    1
                }
                // ASCII without a character decode: most names are.
                ..0x80 if byte.is_ascii_alphanumeric() || matches!(byte, b'_' | b'-' | b'.') => 1,
                ..0x80 => break,
                _ => match self.peek_char() {
                    Some(c) if is_name_char(c) => c.len_utf8(),
                    _ => break,
                },
            };
            self.pos += len;
        }
        let local_start = colon.map_or(start, |c| c + 1);
        let starts_well = |from: usize| self.text[from..self.pos].chars().next().is_some_and(is_name_start);
        if colon.is_some_and(|c| c > start && !starts_well(start)) || !starts_well(local_start) {
            return Err(Error::InvalidName(position(self.text, start)));
        }
        Ok(start..self.pos)
    }

    /// `ExternalID` if one is next (`SYSTEM "…"` or `PUBLIC "…" "…"`); whether it was.
    fn external_id(&mut self) -> Result<bool> {
        let public = self.starts_with(b"PUBLIC");
        if !public && !self.starts_with(b"SYSTEM") {
            return Ok(false);
        }
        self.pos += b"SYSTEM".len();
        for _ in 0..1 + usize::from(public) {
            self.spaces()?;
            let quote = self.quote()?;
            self.pos += memchr(quote, self.rest()).unwrap_or(self.rest().len());
            self.expect(quote)?;
        }
        Ok(true)
    }

    /// `XMLDecl`, when the text starts with `<?xml ` (after a byte-order mark).
    fn declaration(&mut self) -> Result<()> {
        if !self.starts_with(b"<?xml ") {
            return Ok(());
        }
        self.pos += b"<?xml".len();
        self.declaration_space()?;
        if !self.starts_with(b"version") {
            return Err(Error::InvalidString("version", self.here()));
        }
        self.pseudo_attribute()?;
        self.declaration_space()?;
        if self.starts_with(b"encoding") {
            self.pseudo_attribute()?;
            self.declaration_space()?;
        }
        if self.starts_with(b"standalone") {
            self.pseudo_attribute()?;
        }
        self.skip_spaces();
        self.expect_str("?>")
    }

    /// Whitespace between the declaration's parts, unless `?>` or the end is next.
    fn declaration_space(&mut self) -> Result<()> {
        match self.peek() {
            Some(b) if is_space(b) => self.skip_spaces(),
            Some(b) if !self.starts_with(b"?>") => return Err(Error::InvalidChar2("a whitespace", b, self.here())),
            _ => {}
        }
        Ok(())
    }

    /// `name="value"` inside the XML declaration (the value's characters checked, not its meaning).
    fn pseudo_attribute(&mut self) -> Result<()> {
        self.qname()?;
        self.equals()?;
        let quote = self.quote()?;
        let start = self.pos;
        let stop = memchr2(quote, b'<', self.rest()).map_or(self.end, |i| start + i);
        self.valid_chars(start..stop)?;
        self.pos = stop;
        self.expect(quote)
    }

    /// `Misc*`: whitespace, comments and processing instructions.
    fn misc(&mut self) -> Result<()> {
        while !self.at_end() {
            self.skip_spaces();
            if self.starts_with(b"<!--") {
                self.comment()?;
            } else if self.starts_with(b"<?") {
                self.processing_instruction()?;
            } else {
                break;
            }
        }
        Ok(())
    }

    /// The body from the cursor up to `terminator`, its characters checked; the cursor ends after
    /// the terminator. A missing terminator is reported at the end of the range.
    fn body_until(&mut self, terminator: &'static str) -> Result<Range<usize>> {
        let start = self.pos;
        let found = memmem::find(self.rest(), terminator.as_bytes()).map(|i| start + i);
        self.valid_chars(start..found.unwrap_or(self.end))?;
        self.pos = found.unwrap_or(self.end);
        self.expect_str(terminator)?;
        Ok(start..self.pos - terminator.len())
    }

    /// `<!-- … -->`, without `--` inside or `-` at the end.
    fn comment(&mut self) -> Result<()> {
        let start = self.pos;
        self.pos += b"<!--".len();
        let body = &self.text.as_bytes()[self.body_until("-->")?];
        if memmem::find(body, b"--").is_some() || body.last() == Some(&b'-') {
            return Err(Error::InvalidComment(position(self.text, start)));
        }
        Ok(())
    }

    /// `<?target …?>`, whose target is not `xml` in any case.
    fn processing_instruction(&mut self) -> Result<()> {
        if self.starts_with(b"<?xml ") {
            return Err(Error::UnexpectedDeclaration(self.here()));
        }
        self.pos += b"<?".len();
        let target_start = self.pos;
        if self.name()?.eq_ignore_ascii_case("xml") {
            return Err(Error::InvalidName(position(self.text, target_start)));
        }
        self.skip_spaces();
        self.body_until("?>").map(drop)
    }

    /// `<![CDATA[ … ]]>`.
    fn cdata(&mut self) -> Result<()> {
        self.pos += b"<![CDATA[".len();
        self.body_until("]]>").map(drop)
    }

    /// A reference from its `&`: `None` when it is malformed (no name or digits, no `;`, or a
    /// character that XML does not allow).
    fn reference(&mut self) -> Option<Reference<'t>> {
        self.pos += 1;
        let reference = if self.eat(b'#') {
            let radix = if self.eat(b'x') { 16 } else { 10 };
            let digits = self.rest().iter().take_while(|b| b.is_ascii_digit() || radix == 16 && b.is_ascii_hexdigit());
            let len = digits.count();
            let code = u32::from_str_radix(&self.text[self.pos..self.pos + len], radix).ok()?;
            self.pos += len;
            Reference::Char(char::from_u32(code).filter(|&c| is_xml_char(c))?)
        } else {
            match self.name().ok()? {
                "lt" => Reference::Char('<'),
                "gt" => Reference::Char('>'),
                "amp" => Reference::Char('&'),
                "apos" => Reference::Char('\''),
                "quot" => Reference::Char('"'),
                name => Reference::Entity(name),
            }
        };
        self.eat(b';').then_some(reference)
    }
}

/// A qualified name's prefix (empty when it has none, or when the name starts with `:`) and
/// local part.
fn split_qname(name: &str) -> (&str, &str) {
    name.split_once(':').unwrap_or(("", name))
}

/// A qualified name written back from its parts.
fn joined((prefix, local): (&str, &str)) -> String {
    if prefix.is_empty() { local.to_owned() } else { format!("{prefix}:{local}") }
}

/// The 1-based row and column (in characters) of byte offset `at`, as roxmltree counts them.
fn position(text: &str, at: usize) -> TextPos {
    let before = &text[..at];
    let line_start = memchr::memrchr(b'\n', before.as_bytes()).map_or(0, |nl| nl + 1);
    let row = memchr::memchr_iter(b'\n', before.as_bytes()).count() + 1;
    let col = before[line_start..].chars().count() + 1;
    TextPos::new(u32::try_from(row).unwrap_or(u32::MAX), u32::try_from(col).unwrap_or(u32::MAX))
}

fn is_space(b: u8) -> bool {
    matches!(b, b' ' | b'\t' | b'\n' | b'\r')
}

/// XML 1.0's `Char` (a `char` is never a surrogate).
fn is_xml_char(c: char) -> bool {
    match c {
        '\t' | '\n' | '\r' => true,
        '\0'..'\u{20}' | '\u{FFFE}' | '\u{FFFF}' => false,
        _ => true,
    }
}

/// XML 1.0's `NameStartChar`.
fn is_name_start(c: char) -> bool {
    matches!(c,
        ':' | 'A'..='Z' | '_' | 'a'..='z'
        | '\u{C0}'..='\u{D6}' | '\u{D8}'..='\u{F6}' | '\u{F8}'..='\u{2FF}' | '\u{370}'..='\u{37D}'
        | '\u{37F}'..='\u{1FFF}' | '\u{200C}'..='\u{200D}' | '\u{2070}'..='\u{218F}'
        | '\u{2C00}'..='\u{2FEF}' | '\u{3001}'..='\u{D7FF}' | '\u{F900}'..='\u{FDCF}'
        | '\u{FDF0}'..='\u{FFFD}' | '\u{10000}'..='\u{EFFFF}')
}

/// XML 1.0's `NameChar`.
fn is_name_char(c: char) -> bool {
    is_name_start(c) || matches!(c, '-' | '.' | '0'..='9' | '\u{B7}' | '\u{300}'..='\u{36F}' | '\u{203F}'..='\u{2040}')
}

#[cfg(test)]
mod tests {
    use super::check;
    use proptest::prelude::*;

    /// roxmltree's verdict with its message; `None` when it stopped on a namespace rule, which
    /// this check leaves out.
    fn roxmltree_verdict(text: &str) -> Option<Result<(), String>> {
        let options = roxmltree::ParsingOptions { allow_dtd: true, ..roxmltree::ParsingOptions::default() };
        match roxmltree::Document::parse_with_options(text, options) {
            Ok(_) => Some(Ok(())),
            Err(e) if super::namespace_rule(&e) => None,
            Err(e) => Some(Err(e.to_string())),
        }
    }

    fn verdict(text: &str) -> Result<(), String> {
        check(text).map_err(|e| e.to_string())
    }

    fn agrees(text: &str) -> Result<(), TestCaseError> {
        if let Some(expected) = roxmltree_verdict(text) {
            prop_assert_eq!(verdict(text), expected, "{:?}", text);
        }
        Ok(())
    }

    /// Pieces of documents, right and wrong, that the generated texts are made of.
    fn piece() -> impl Strategy<Value = String> {
        prop_oneof![
            4 => prop::sample::select(vec![
                "<a>", "</a>", "<b/>", "<a x='1'>", "<a x=\"&amp;\" y='&#x41;'>", "<p:a xmlns:p='urn:p'>", "</p:a>",
                "<p:b/>", "<:c/>", "</c>", "<a:b:c/>", "<é ü='1'/>", "<a\tx = '1' />", "<a x='1'x='2'/>",
                "<a x='1' x='2'/>", "<a p:x='1' xmlns:p='u' p:x='2'/>", "<a x='<'/>", "<a x='&e;'/>",
                "<a x='&lt;'/>", "<a x='&m;'/>", "<a x='\u{1}'/>", "<a x=1/>", "<a x/>", "< a/>", "</a >", "</ a>",
                "<a", "<a ", "<a x='1'", "<a/", "text", " ", "\n", "\r\n", "&amp;", "&lt;", "&#60;", "&#x3C;",
                "&#0;", "&#xD800;", "&#x110000;", "&#X41;", "&#;", "&#x;", "&foo;", "&e;", "&m;", "&t;", "&u;",
                "&x;", "&lp;", "&amp", "& ", "&:a;", "]]>", "]]", ">", "<!-- c -->", "<!--a--b-->", "<!--a--->",
                "<!---->", "<!--", "-->", "<![CDATA[x<y]]>", "<![CDATA[", "<?pi data?>", "<?pi?>", "<?xml-stylesheet a?>",
                "<?XmL x?>", "<?xml version='1.0'?>", "<?", "?>", "<!DOCTYPE a>", "<!ELEMENT a ANY>", "<!x>", "<",
                "\u{0}", "\u{b}", "\u{FFFE}", "\u{FEFF}", "é", "\u{10000}", "'", "\"", "=", "/",
            ]).prop_map(str::to_owned),
            1 => "[a-c<>&;'\"/=!?:# \\[\\]x-]{0,5}",
        ]
    }

    /// Document type declarations, with entities of every kind.
    fn doctype() -> impl Strategy<Value = String> {
        prop::sample::select(vec![
            "",
            "<!DOCTYPE a>",
            "<!DOCTYPE a [<!ENTITY e 'txt'>]>",
            "<!DOCTYPE a [<!ENTITY e \"t<b/>t\"><!ENTITY m \"<a>\"><!ENTITY t '</a>'><!ENTITY u '&e;&e;'>]>",
            "<!DOCTYPE a [<!ENTITY e '&#60;'><!ENTITY x '&x;'><!ENTITY lp '<'>]>",
            "<!DOCTYPE a [<!ENTITY e '<b x=\"&#60;\"/>'><!ENTITY m 'a&#0;'>]>",
            "<!DOCTYPE a [<!ENTITY e SYSTEM 'f.xml'><!ENTITY % p 'x'><!ENTITY t PUBLIC 'p' 's' NDATA n>]>",
            "<!DOCTYPE a SYSTEM 'a.dtd' [<!ELEMENT a ANY><!ATTLIST a x CDATA #IMPLIED><!-- c --><?pi x?>]>",
            "<!DOCTYPE a [<!ENTITY e 'one'><!ENTITY e 'two'><!NOTATION n SYSTEM 'x'>]>",
            "<!DOCTYPE a [<!ENTITY e '<!-- &u; -->'><!ENTITY u '<a/>'><!ENTITY m '<?pi?>&u;<![CDATA[&]]>'>]>",
            "<!DOCTYPE a [<!ENTITY e 'x' >] >",
            "<!DOCTYPE a [<!ENTITY e 'x'",
            "<!DOCTYPE a [<!ENTITY e x>]>",
            "<!DOCTYPE a [<!ENTITY e SYS>]>",
            "<!DOCTYPE a [<!ELEMENT a",
            "<!DOCTYPE a [ junk ]>",
            "<!DOCTYPE a [] x>",
            "<!DOCTYPE [",
            "<!DOCTYPE a PUBLIC 'x'>",
            "<!DOCTYPE a [",
            "<!DOCTYPEa>",
        ])
        .prop_map(str::to_owned)
    }

    fn prolog() -> impl Strategy<Value = String> {
        (
            prop::sample::select(vec!["", "\u{FEFF}", " "]),
            prop::sample::select(vec![
                "",
                "<?xml version='1.0'?>",
                "<?xml version=\"1.0\" encoding=\"UTF-8\" standalone='yes' ?>\n",
                "<?xml version='1.0'encoding='x'?>",
                "<?xml encoding='x'?>",
                "<?xml version='1<'?>",
                "<?xml version='1.0' x='y'?>",
                "<?xml version='1.0'",
                "<?xml?>",
                "<!-- head -->\n",
            ]),
            doctype(),
            prop::sample::select(vec!["", "\n", "<!-- c -->", "<?pi x?>", "x"]),
        )
            .prop_map(|(bom, declaration, doctype, misc)| format!("{bom}{declaration}{doctype}{misc}"))
    }

    proptest! {
        #![proptest_config(ProptestConfig { cases: 6000, ..ProptestConfig::default() })]

        /// Random runs of pieces, with and without a prolog and a root around them.
        #[test]
        fn agrees_with_roxmltree(
            prolog in prolog(),
            root in any::<bool>(),
            body in prop::collection::vec(piece(), 0..10),
            tail in prop::sample::select(vec!["", " ", "<!-- t -->", "x", "<b/>", "<?pi?>"]),
        ) {
            let body = body.concat();
            let text = if root { format!("{prolog}<a>{body}</a>{tail}") } else { format!("{prolog}{body}{tail}") };
            agrees(&text)?;
        }
    }

    proptest! {
        #![proptest_config(ProptestConfig { cases: 3000, ..ProptestConfig::default() })]

        /// Mostly well-formed bodies that lean on entities: in text, in attribute values, inside
        /// one another, opening and closing elements.
        #[test]
        fn agrees_with_roxmltree_on_entities(
            entities in prop::collection::vec(prop::sample::select(vec![
                "<!ENTITY e 'txt'>", "<!ENTITY e '<b/>t'>", "<!ENTITY m '<a>'>", "<!ENTITY t '</a>'>",
                "<!ENTITY u '&e;&e;'>", "<!ENTITY x '&x;'>", "<!ENTITY lp '<'>", "<!ENTITY c '&#60;'>",
                "<!ENTITY v '<b y=\"&c;\"/>'>", "<!ENTITY w '<a>&t;'>", "<!ENTITY z '&m;x&t;'>",
                "<!ENTITY q '&#38;#60;'>", "<!ENTITY n '&undefined;'>", "<!ENTITY k '<!--&e;-->'>",
            ]), 0..6),
            body in prop::collection::vec(prop::sample::select(vec![
                "<b/>", "<a>", "</a>", "text", " ", "&e;", "&m;", "&t;", "&u;", "&x;", "&lp;", "&c;", "&v;",
                "&w;", "&z;", "&q;", "&n;", "&k;", "<d p='&e;'/>", "<d p='&c;'/>", "<d p='&lp;'/>",
                "<d p='&u;'/>", "<d p='&q;'/>", "<d p='&m;'/>", "&#60;", "&amp;",
            ]), 0..8),
        ) {
            let text = format!("<!DOCTYPE a [{}]><a>{}</a>", entities.concat(), body.concat());
            agrees(&text)?;
        }
    }

    #[test]
    fn quirks_that_follow_roxmltree() {
        let dtd = "<!DOCTYPE r [<!ENTITY open '<a>'><!ENTITY close '</a>'><!ENTITY both '<b/></r>'><!ENTITY less '&#60;'><!ENTITY raw '<'>]>";
        for (body, expected) in [
            // An entity may open an element that the text after it closes…
            ("<r>&open;</a></r>", Err("unknown token at 1:135")),
            // …but not close one that was opened before it.
            ("<r><a>&close;</r>", Err("unexpected close tag at 1:50")),
            ("<r>&both;", Ok(())),
            ("<r a='&less;'/>", Err("unescaped '<' found at 1:96")),
            ("<r a='&raw;'/>", Ok(())),
            ("<r>&less;</r>", Ok(())),
            ("<r", Err("the document does not have a root node")),
            ("<r ", Err("unexpected end of stream")),
            ("<r><a", Err("the root node was opened but never closed")),
        ] {
            let text = format!("{dtd}{body}");
            assert_eq!(verdict(&text), expected.map_err(str::to_owned), "{text}");
            assert_eq!(roxmltree_verdict(&text), Some(verdict(&text)), "{text}");
        }
    }

    #[test]
    fn reference_limits_are_roxmltrees() {
        let chain = |height: usize| {
            let links: String = (1..height).map(|i| format!("<!ENTITY e{i} '&e{};'>", i + 1)).collect();
            format!("<!DOCTYPE r [{links}<!ENTITY e{height} 'end'>]><r a='&e1;'>&e1;</r>")
        };
        let fan_out = |references: usize| {
            format!("<!DOCTYPE r [<!ENTITY b 'x'><!ENTITY a '{}'>]><r>&a;</r>", "&b;".repeat(references))
        };
        for (text, well_formed) in [(chain(10), true), (chain(11), false), (fan_out(255), true), (fan_out(256), false)]
        {
            assert_eq!(verdict(&text).is_ok(), well_formed, "{text}");
            assert_eq!(roxmltree_verdict(&text), Some(verdict(&text)));
        }
    }

    #[test]
    fn namespace_rules_are_not_xml_1_0() {
        for (text, expected) in [
            ("<p:r/>", Ok(())),
            ("<r xmlns='a' xmlns:x='b'><xmlns:a/></r>", Ok(())),
            // roxmltree stops at the unbound prefix and never sees these.
            ("<p:r></q>", Err("expected 'p:r' tag, not 'q' at 1:6")),
            ("<r p:a='1' p:a='2'/>", Err("attribute 'a' at 1:12 is already defined")),
            ("<r xmlns:p='1' xmlns:p='2'/>", Err("attribute 'p' at 1:16 is already defined")),
        ] {
            assert_eq!(verdict(text), expected.map_err(str::to_owned), "{text}");
        }
    }

    #[test]
    fn positions_count_characters_and_rows() {
        let text = "<r>\n  <é>\u{1}</é></r>";
        assert_eq!(verdict(text), Err("a non-XML character '\\u{1}' found at 2:6".to_owned()));
        assert_eq!(roxmltree_verdict(text), Some(verdict(text)));
    }

    #[test]
    fn the_validation_cases_agree() {
        let cases = include_str!("../../../tests/fixtures/cases.jsonl");
        let mut compared = 0;
        for line in cases.lines() {
            let case: serde_json::Value = serde_json::from_str(line).unwrap();
            let Some(text) = case["xml"].as_str() else { continue };
            if let Some(expected) = roxmltree_verdict(text) {
                assert_eq!(verdict(text), expected, "{}", case["id"]);
                compared += 1;
            }
        }
        assert!(compared > 400, "only {compared} cases compared");
    }
}
