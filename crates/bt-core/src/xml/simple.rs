//! The simple subset of XML 1.0: what [`super::parse`] can vouch is well-formed as it reads.
//!
//! ASCII names without `:`, attributes separated by whitespace, values without `<`, comments
//! without `--`, character data with only the predefined entities and references to valid
//! characters, no control characters, one root element with only whitespace around it, and no
//! declaration, DOCTYPE, CDATA, BOM or processing instruction. A document in the subset is
//! well-formed XML 1.0; one outside it may still be (a strict parser must then decide).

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
