//! The simple subset of XML 1.0: what [`super::parse`] can vouch is well-formed as it reads.
//!
//! ASCII names without `:`, attributes separated by whitespace, values without `<`, comments
//! without `--`, character data with only the predefined entities and references to valid
//! characters, no control characters, one root element with only whitespace around it, no
//! DOCTYPE, CDATA, BOM or processing instruction, and no declaration but a plain one at the very
//! start (`<?xml version="1.0" encoding="UTF-8"?>`, see [`declaration`]). A document in the subset
//! is well-formed XML 1.0; one outside it may still be (a strict parser must then decide).

/// Whether `name` is a simple-subset name (ASCII letters, digits, `_`, `-`, `.`; no `:`).
pub(crate) fn name(name: &str) -> bool {
    name.bytes().all(|b| b.is_ascii_alphanumeric() || matches!(b, b'_' | b'-' | b'.'))
}

/// Character data or an attribute value: valid characters, well-formed references, no `]]>`.
pub(crate) fn text(t: &[u8]) -> bool {
    // Most text has none of the bytes that need a closer look.
    let plain = |c: &u8| *c >= 0x20 && !matches!(c, b'&' | b']' | 0xEF) || matches!(c, b'\t' | b'\n' | b'\r');
    if t.iter().all(plain) {
        return true;
    }
    if !chars(t) || super::lenient::find(t, b"]]>").is_some() {
        return false;
    }
    let mut rest = t;
    while let Some(amp) = memchr::memchr(b'&', rest) {
        let Some(semi) = memchr::memchr(b';', &rest[amp..]) else { return false };
        if !reference(&rest[amp + 1..amp + semi]) {
            return false;
        }
        rest = &rest[amp + semi + 1..];
    }
    true
}

/// The body of a reference between `&` and `;`.
fn reference(body: &[u8]) -> bool {
    let code = match body {
        b"lt" | b"gt" | b"amp" | b"quot" | b"apos" => return true,
        [b'#', b'x', hex @ ..] if !hex.is_empty() && hex.len() <= 6 && hex.iter().all(u8::is_ascii_hexdigit) => {
            std::str::from_utf8(hex).ok().and_then(|h| u32::from_str_radix(h, 16).ok())
        }
        [b'#', dec @ ..] if !dec.is_empty() && dec.len() <= 7 && dec.iter().all(u8::is_ascii_digit) => {
            std::str::from_utf8(dec).ok().and_then(|d| d.parse().ok())
        }
        _ => None,
    };
    code.and_then(char::from_u32).is_some_and(is_xml_char)
}

fn is_xml_char(c: char) -> bool {
    matches!(c, '\t' | '\n' | '\r' | '\u{20}'..='\u{D7FF}' | '\u{E000}'..='\u{FFFD}' | '\u{10000}'..)
}

/// No control characters and no U+FFFE/U+FFFF (EF BF BE / EF BF BF, the only non-characters a
/// `&str` can hold).
pub(crate) fn chars(t: &[u8]) -> bool {
    t.iter().enumerate().all(|(i, &c)| match c {
        0x20.. if c != 0xEF => true,
        b'\t' | b'\n' | b'\r' => true,
        0xEF => !(t.get(i + 1) == Some(&0xBF) && matches!(t.get(i + 2), Some(0xBE | 0xBF))),
        _ => false,
    })
}

/// A comment body: valid characters, no `--`, not ending in `-`.
pub(crate) fn comment(body: &[u8]) -> bool {
    super::lenient::find(body, b"--").is_none() && body.last() != Some(&b'-') && chars(body)
}

/// The body of a `<?…?>` (between `<?` and `?>`) that is a plain XML declaration: `xml`, then
/// `version="1.0"`, optionally `encoding="UTF-8"` (any case) and `standalone="yes"` or `"no"`,
/// in that order, each pair with either quote and spaces around `=`.
pub(crate) fn declaration(body: &[u8]) -> bool {
    let Some(mut rest) = body.strip_prefix(b"xml") else { return false };
    if pair(&mut rest, b"version", &|v| v == b"1.0") != Some(true)
        || pair(&mut rest, b"encoding", &|v| v.eq_ignore_ascii_case(b"UTF-8")) == Some(false)
        || pair(&mut rest, b"standalone", &|v| v == b"yes" || v == b"no") == Some(false)
    {
        return false;
    }
    skip_space(rest).is_empty()
}

/// Reads ` name="value"` off the front of `rest`: `None` (and `rest` untouched) when it is not
/// there, otherwise whether `valid` accepts the value.
fn pair(rest: &mut &[u8], name: &[u8], valid: &dyn Fn(&[u8]) -> bool) -> Option<bool> {
    let after_space = skip_space(rest);
    if after_space.len() == rest.len() {
        return None;
    }
    let after_eq = skip_space(skip_space(after_space.strip_prefix(name)?).strip_prefix(b"=")?);
    let (&quote, value) = after_eq.split_first().filter(|(q, _)| matches!(q, b'"' | b'\''))?;
    let close = memchr::memchr(quote, value)?;
    *rest = &value[close + 1..];
    Some(valid(&value[..close]))
}

/// `text` without its leading XML whitespace (space, tab, CR, LF).
fn skip_space(text: &[u8]) -> &[u8] {
    let spaces = text.iter().take_while(|b| matches!(b, b' ' | b'\t' | b'\n' | b'\r')).count();
    &text[spaces..]
}

#[cfg(test)]
mod tests {
    use super::declaration;

    #[test]
    fn only_plain_declarations_are_simple() {
        for plain in
            ["xml version=\"1.0\"", "xml version='1.0' encoding='utf-8' ", "xml  version = \"1.0\" standalone=\"no\""]
        {
            assert!(declaration(plain.as_bytes()), "{plain}");
        }
        for other in [
            "xml",
            "xmlversion='1.0'",
            "xml version='1.1'",
            "xml version='1.0' encoding='latin1'",
            "xml encoding='UTF-8' version='1.0'",
            "xml version='1.0' standalone='maybe'",
            "xml version='1.0' other='x'",
            "xml version=\"1.0'",
            "xml-stylesheet href='a'",
        ] {
            assert!(!declaration(other.as_bytes()), "{other}");
        }
    }
}
