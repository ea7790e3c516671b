//! Decoding one JSON Lines record `{"id": .., "xml": ..}`.
//!
//! serde_json defines what a line means and what its errors say. Most lines are objects whose
//! values are plain strings, and those are read in one pass here instead ([`plain`]), the `xml`
//! string unescaped in one exact-size copy; a line that pass does not vouch for (any other value,
//! a duplicate or escaped key, a surrogate escape, anything malformed) is read by serde_json, so
//! that its result and its error are serde_json's own.

use serde::de::{Deserialize, Deserializer, IgnoredAny, MapAccess, SeqAccess, Visitor};
use std::borrow::Cow;

/// The fields bt-lint reads from a record.
pub struct RecordFields<'a> {
    /// `id` as text (a number as serde_json writes it); `None` when missing or of another type.
    pub id: Option<Cow<'a, str>>,
    /// `xml`.
    pub xml: Cow<'a, str>,
}

/// Why a line is not a record.
pub enum RecordError {
    /// Not JSON, or not an object serde_json reads as `{"id","xml"}`.
    Malformed(serde_json::Error),
    /// No string `xml` field.
    NoXml,
}

/// Reads one line.
pub fn record(line: &str) -> Result<RecordFields<'_>, RecordError> {
    if let Some(record) = plain(line) {
        return Ok(record);
    }
    let record: Record<'_> = serde_json::from_str(line).map_err(RecordError::Malformed)?;
    let Some(Field::Text(xml)) = record.xml else {
        return Err(RecordError::NoXml);
    };
    let id = match record.id {
        Some(Field::Text(s)) => Some(s),
        Some(Field::Number(n)) => Some(Cow::Owned(n.to_string())),
        _ => None,
    };
    Ok(RecordFields { id, xml })
}

/// The record of a line that is an object of string values with unescaped keys, each key once,
/// `xml` among them; `None` for any other line (serde_json then reads it).
fn plain(line: &str) -> Option<RecordFields<'_>> {
    let mut at = Cursor { text: line, at: 0 };
    let (mut id, mut xml) = (None, None);
    at.skip_whitespace();
    at.expect(b'{')?;
    at.skip_whitespace();
    if at.peek()? != b'}' {
        let mut keys_seen: Vec<&str> = Vec::new();
        loop {
            at.expect(b'"')?;
            let key = at.string()?;
            let Cow::Borrowed(key) = key else { return None };
            if keys_seen.contains(&key) {
                return None;
            }
            keys_seen.push(key);
            at.skip_whitespace();
            at.expect(b':')?;
            at.skip_whitespace();
            at.expect(b'"')?;
            let value = at.string()?;
            match key {
                "id" => id = Some(value),
                "xml" => xml = Some(value),
                _ => {}
            }
            at.skip_whitespace();
            match at.next()? {
                b',' => at.skip_whitespace(),
                b'}' => break,
                _ => return None,
            }
        }
    } else {
        at.at += 1;
    }
    at.skip_whitespace();
    (at.at == line.len()).then_some(())?;
    Some(RecordFields { id, xml: xml? })
}

/// A position in a line.
struct Cursor<'a> {
    text: &'a str,
    at: usize,
}

impl<'a> Cursor<'a> {
    fn peek(&self) -> Option<u8> {
        self.text.as_bytes().get(self.at).copied()
    }

    fn next(&mut self) -> Option<u8> {
        let byte = self.peek()?;
        self.at += 1;
        Some(byte)
    }

    fn expect(&mut self, byte: u8) -> Option<()> {
        (self.next()? == byte).then_some(())
    }

    /// JSON's whitespace, as serde_json skips it.
    fn skip_whitespace(&mut self) {
        while matches!(self.peek(), Some(b' ' | b'\t' | b'\n' | b'\r')) {
            self.at += 1;
        }
    }

    /// The rest of a string whose opening quote has been read, unescaped (borrowed when it has
    /// no escape); `None` for a control character, a surrogate escape or a string left open.
    fn string(&mut self) -> Option<Cow<'a, str>> {
        let bytes = self.text.as_bytes();
        let start = self.at;
        let mut out: Vec<u8> = Vec::new();
        let mut run = start;
        loop {
            let i = run + bytes[run..].iter().position(|&b| PLAIN[usize::from(b)] == 0)?;
            match bytes[i] {
                b'"' => {
                    self.at = i + 1;
                    if run == start {
                        return Some(Cow::Borrowed(&self.text[start..i]));
                    }
                    copy_run(&mut out, bytes, run, i);
                    // Runs end on ASCII bytes and escapes decode to whole characters.
                    return String::from_utf8(out).ok().map(Cow::Owned);
                }
                b'\\' => {
                    if out.capacity() == 0 {
                        out.reserve(bytes.len() - start);
                    }
                    copy_run(&mut out, bytes, run, i);
                    match bytes.get(i + 1).map(|&b| SIMPLE_ESCAPES[usize::from(b)]) {
                        Some(decoded) if decoded != 0 => {
                            out.push(decoded);
                            run = i + 2;
                        }
                        _ => {
                            // `\u`, or no escape at all.
                            let (decoded, len) = escape(&self.text[i + 1..])?;
                            out.extend_from_slice(decoded.encode_utf8(&mut [0; 4]).as_bytes());
                            run = i + 1 + len;
                        }
                    }
                }
                _ => return None,
            }
        }
    }
}

/// Appends `bytes[from..to]` to `out`. The runs between escapes are short: one of up to 16
/// bytes is copied as a fixed 16-byte block and the surplus cut off again (no call into memcpy).
fn copy_run(out: &mut Vec<u8>, bytes: &[u8], from: usize, to: usize) {
    match bytes.get(from..from + 16) {
        Some(block) if to - from <= 16 => {
            let len = out.len();
            out.extend_from_slice(block);
            out.truncate(len + (to - from));
        }
        _ => out.extend_from_slice(&bytes[from..to]),
    }
}

/// What each one-letter escape (the byte after the backslash) stands for; 0 for `u` and for
/// bytes that are no escape.
static SIMPLE_ESCAPES: [u8; 256] = {
    let mut table = [0; 256];
    table[b'"' as usize] = b'"';
    table[b'\\' as usize] = b'\\';
    table[b'/' as usize] = b'/';
    table[b'b' as usize] = 0x08;
    table[b'f' as usize] = 0x0c;
    table[b'n' as usize] = b'\n';
    table[b'r' as usize] = b'\r';
    table[b't' as usize] = b'\t';
    table
};

/// 1 for the bytes a JSON string holds as they are; 0 for the quote, the backslash and the
/// control characters.
static PLAIN: [u8; 256] = {
    let mut table = [1; 256];
    let mut b = 0;
    while b < 0x20 {
        table[b] = 0;
        b += 1;
    }
    table[b'"' as usize] = 0;
    table[b'\\' as usize] = 0;
    table
};

/// The character of the escape that `rest` (what follows a backslash) starts with, and the bytes
/// it takes; `None` for a surrogate or an invalid escape.
fn escape(rest: &str) -> Option<(char, usize)> {
    let first = *rest.as_bytes().first()?;
    match SIMPLE_ESCAPES[usize::from(first)] {
        0 if first == b'u' => {
            let hex = rest.get(1..5)?;
            if !hex.bytes().all(|b| b.is_ascii_hexdigit()) {
                return None;
            }
            Some((char::from_u32(u32::from_str_radix(hex, 16).ok()?)?, 5))
        }
        0 => None,
        decoded => Some((char::from(decoded), 1)),
    }
}

/// A record as serde_json reads it: only the fields bt-lint reads, borrowed where the text allows.
/// (serde_json's messages name the type: "expected struct Record".)
#[derive(serde::Deserialize)]
struct Record<'a> {
    #[serde(borrow)]
    xml: Option<Field<'a>>,
    #[serde(borrow)]
    id: Option<Field<'a>>,
}

/// A field's value as bt-lint tells them apart.
enum Field<'a> {
    Text(Cow<'a, str>),
    Number(serde_json::Number),
    /// Any other value (skipped over, not kept).
    Other,
}

impl<'de: 'a, 'a> Deserialize<'de> for Field<'a> {
    fn deserialize<D: Deserializer<'de>>(deserializer: D) -> Result<Self, D::Error> {
        deserializer.deserialize_any(FieldVisitor)
    }
}

/// Reads a [`Field`] straight from the parser (no intermediate buffering of the value).
struct FieldVisitor;

impl<'de> Visitor<'de> for FieldVisitor {
    type Value = Field<'de>;

    fn expecting(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("any JSON value")
    }

    fn visit_borrowed_str<E>(self, v: &'de str) -> Result<Self::Value, E> {
        Ok(Field::Text(Cow::Borrowed(v)))
    }

    fn visit_str<E>(self, v: &str) -> Result<Self::Value, E> {
        Ok(Field::Text(Cow::Owned(v.to_owned())))
    }

    fn visit_string<E>(self, v: String) -> Result<Self::Value, E> {
        Ok(Field::Text(Cow::Owned(v)))
    }

    fn visit_u64<E>(self, v: u64) -> Result<Self::Value, E> {
        Ok(Field::Number(v.into()))
    }

    fn visit_i64<E>(self, v: i64) -> Result<Self::Value, E> {
        Ok(Field::Number(v.into()))
    }

    fn visit_f64<E>(self, v: f64) -> Result<Self::Value, E> {
        Ok(serde_json::Number::from_f64(v).map_or(Field::Other, Field::Number))
    }

    fn visit_bool<E>(self, _: bool) -> Result<Self::Value, E> {
        Ok(Field::Other)
    }

    fn visit_unit<E>(self) -> Result<Self::Value, E> {
        Ok(Field::Other)
    }

    fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<Self::Value, A::Error> {
        while seq.next_element::<IgnoredAny>()?.is_some() {}
        Ok(Field::Other)
    }

    fn visit_map<A: MapAccess<'de>>(self, mut map: A) -> Result<Self::Value, A::Error> {
        while map.next_entry::<IgnoredAny, IgnoredAny>()?.is_some() {}
        Ok(Field::Other)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// What serde_json alone makes of a line: (id, xml) or the error's text.
    fn by_serde(line: &str) -> Result<(Option<String>, String), String> {
        let record: Record<'_> = serde_json::from_str(line).map_err(|e| e.to_string())?;
        let Some(Field::Text(xml)) = record.xml else { return Err("no xml".into()) };
        let id = match record.id {
            Some(Field::Text(s)) => Some(s.into_owned()),
            Some(Field::Number(n)) => Some(n.to_string()),
            _ => None,
        };
        Ok((id, xml.into_owned()))
    }

    #[test]
    fn the_one_pass_read_agrees_with_serde_json_wherever_it_answers() {
        let lines = [
            r#"{"id": "a", "xml": "<root/>"}"#,
            r#"  {"xml":"<a b=\"c\">\n\t</a>","id":"x\"y"}  "#,
            r#"{"id":"e","xml":"\u00e9\u2028\/\b\f\r\\","note":"\n"}"#,
            r#"{"xml":"<root/>"}"#,
            r#"{}"#,
            r#"{"id":"only"}"#,
            r#"{"id":7,"xml":"<root/>"}"#,
            r#"{"id":"dup","xml":"a","xml":"b"}"#,
            r#"{"x\u006dl":"<root/>"}"#,
            r#"{"id":"s","xml":"\ud83d\ude00"}"#,
            r#"{"id":"lone","xml":"\ud800"}"#,
            r#"{"id":"bad","xml":"\q"}"#,
            r#"{"id":"hex","xml":"\u12G4"}"#,
            "{\"id\":\"ctl\",\"xml\":\"a\u{1}b\"}",
            r#"{"id":"trail","xml":"a"} x"#,
            r#"{"id":"open","xml":"a"#,
            r#"{"id":"comma","xml":"a",}"#,
            r#"{"id":null,"xml":"a"}"#,
            r#"{"id":["a"],"xml":"a"}"#,
            r#"["a","b"]"#,
            r#""str""#,
            r#"{"id" : "sp" , "xml" : "a" }"#,
        ];
        let mut answered = 0;
        for line in lines {
            let serde = by_serde(line);
            if let Some(record) = plain(line) {
                answered += 1;
                let fast = (record.id.map(Cow::into_owned), record.xml.into_owned());
                assert_eq!(serde.as_ref(), Ok(&fast), "{line}");
            }
            let full = record(line).map(|r| (r.id.map(Cow::into_owned), r.xml.into_owned()));
            let full = full.map_err(|e| match e {
                RecordError::Malformed(e) => e.to_string(),
                RecordError::NoXml => "no xml".into(),
            });
            assert_eq!(full, serde, "{line}");
        }
        assert_eq!(answered, 5, "the one-pass read answers the five plain lines");
    }
}
