//! Entity and newline processing of attribute values and text, as tinyxml2 does it.
//!
//! The five predefined entities and decimal/hexadecimal character references are replaced; any
//! other `&` is kept as written (tinyxml2 does not reject undefined entities). `\r\n` and `\r`
//! become `\n`. A reference to code point 0 ends the value, since tinyxml2 stores C strings.

const PREDEFINED: [(&str, char); 5] = [("quot", '"'), ("amp", '&'), ("apos", '\''), ("lt", '<'), ("gt", '>')];

/// Decodes `raw` as tinyxml2 decodes an attribute value or a text node, appending the result to
/// `out`; `false`, with `out` untouched, when `raw` holds nothing to decode.
pub(crate) fn decode(raw: &str, out: &mut String) -> bool {
    if !needs_decoding(raw.as_bytes()) {
        return false;
    }
    out.reserve(raw.len());
    let mut rest = raw;
    while let Some(c) = rest.chars().next() {
        match c {
            '\r' => {
                out.push('\n');
                rest = rest.strip_prefix("\r\n").unwrap_or(&rest[1..]);
            }
            '&' => match expand(rest) {
                Expansion::Char(ch, consumed) => {
                    out.push(ch);
                    rest = &rest[consumed..];
                }
                Expansion::Nul => return true,
                Expansion::Literal => {
                    out.push('&');
                    rest = &rest[1..];
                }
            },
            _ => {
                out.push(c);
                rest = &rest[c.len_utf8()..];
            }
        }
    }
    true
}

/// Below this length a plain loop finds `&` or `\r` sooner than a call into memchr (most
/// attribute values are a few bytes).
const SHORT: usize = 32;

/// Whether `raw` holds a `&` or a `\r`.
fn needs_decoding(raw: &[u8]) -> bool {
    if raw.len() < SHORT {
        raw.iter().any(|&b| b == b'&' || b == b'\r')
    } else {
        memchr::memchr2(b'&', b'\r', raw).is_some()
    }
}

enum Expansion {
    /// Replace the reference by the character; the reference is this many bytes long.
    Char(char, usize),
    /// `&#0;`: the C string ends here.
    Nul,
    /// Not a reference tinyxml2 understands: keep the `&`.
    Literal,
}

fn expand(at: &str) -> Expansion {
    let body = &at[1..];
    if let Some(numeric) = body.strip_prefix('#') {
        return character_reference(numeric);
    }
    for (name, ch) in PREDEFINED {
        if body.strip_prefix(name).is_some_and(|tail| tail.starts_with(';')) {
            return Expansion::Char(ch, name.len() + 2);
        }
    }
    Expansion::Literal
}

/// `numeric` follows `&#`. tinyxml2 reads up to the *first* `;` anywhere after it and requires every
/// byte before it to be a digit of the base.
fn character_reference(numeric: &str) -> Expansion {
    let (digits_from, radix) = if numeric.starts_with('x') { (1, 16) } else { (0, 10) };
    let Some(semicolon) = numeric.find(';') else { return Expansion::Literal };
    if semicolon < digits_from {
        return Expansion::Literal;
    }
    let digits = &numeric[digits_from..semicolon];
    let mut code: u64 = 0;
    for d in digits.chars() {
        let Some(v) = d.to_digit(radix) else { return Expansion::Literal };
        // tinyxml2 accumulates in an unsigned long; saturate instead of wrapping (same outcome:
        // anything this large is rejected below).
        code = code.saturating_mul(u64::from(radix)).saturating_add(u64::from(v));
    }
    let consumed = 2 + semicolon + 1;
    match code {
        0 => Expansion::Nul,
        // tinyxml2 cannot encode these in UTF-8 and keeps the `&`.
        c if c >= 0x20_0000 => Expansion::Literal,
        c => Expansion::Char(char::from_u32(c as u32).unwrap_or(char::REPLACEMENT_CHARACTER), consumed),
    }
}

#[cfg(test)]
mod tests {
    fn decode(raw: &str) -> String {
        let mut out = String::new();
        if !super::decode(raw, &mut out) {
            out.push_str(raw);
        }
        out
    }

    #[test]
    fn predefined_and_numeric_references() {
        assert_eq!(decode("a &lt; b &amp;&amp; c &gt; d"), "a < b && c > d");
        assert_eq!(decode("&quot;x&apos;"), "\"x'");
        assert_eq!(decode("&#51;&#x34;"), "34");
        assert_eq!(decode("&#233;"), "é");
    }

    #[test]
    fn unknown_references_are_kept() {
        assert_eq!(decode("&foo; & &amp"), "&foo; & &amp");
        assert_eq!(decode("&#12a;"), "&#12a;");
        // An empty reference is code point 0 to tinyxml2.
        assert_eq!(decode("x&#;y"), "x");
    }

    #[test]
    fn newlines_are_normalised_and_nul_ends_the_value() {
        assert_eq!(decode("a\r\nb\rc"), "a\nb\nc");
        assert_eq!(decode("ab&#0;cd"), "ab");
    }
}
