//! A syntax checker for BehaviorTree.CPP's scripting language (hooks like `_skipIf`, `Script.code`,
//! `Precondition.if`), which BT.CPP 4.8.2 parses when the tree loads.
//!
//! Grammar (BT.CPP 4.x, checked against 4.8.2 with the oracle): statements separated by `;` (a
//! trailing `;` is an error); an expression is an assignment (`a := expr`, `=`, `+=`, `-=`, `*=`,
//! `/=`, any operand on the left) or a ternary `c ? a : b` over `||`, `&&`, the bitwise
//! `|`, `^`, `&`, the comparisons `== != < <= > >=`, `..` (concatenation), `+ -`, `* /`, and the
//! unary `- ! ~`. Operands: identifiers (`@` allowed first, for the root blackboard; non-ASCII
//! letters accepted), numbers (decimal, hexadecimal, real with exponent), `'single'` or `"double"`
//! quoted strings and parentheses.

/// Checks `code`; `Err` explains the first syntax error.
pub fn check(code: &str) -> Result<(), String> {
    let tokens = lex(code)?;
    let mut parser = Parser { tokens, pos: 0 };
    parser.script()
}

#[derive(Debug, Clone, PartialEq)]
enum Token {
    Ident,
    Number,
    Str,
    Op(&'static str),
    Semicolon,
    Open,
    Close,
}

const OPERATORS: [&str; 27] = [
    ":=", "+=", "-=", "*=", "/=", "==", "!=", "<=", ">=", "&&", "||", "..", "=", "<", ">", "+", "-", "*", "/", "&",
    "|", "^", "!", "~", "?", ":", ".",
];

fn lex(code: &str) -> Result<Vec<Token>, String> {
    let bytes = code.as_bytes();
    let mut tokens = Vec::new();
    let mut i = 0;
    while i < bytes.len() {
        let b = bytes[i];
        if b.is_ascii_whitespace() {
            i += 1;
        } else if b.is_ascii_alphabetic() || b == b'_' || b == b'@' || b >= 0x80 {
            i += 1;
            while i < bytes.len() && (bytes[i].is_ascii_alphanumeric() || bytes[i] == b'_' || bytes[i] >= 0x80) {
                i += 1;
            }
            tokens.push(Token::Ident);
        } else if b.is_ascii_digit() {
            i = number_end(bytes, i).ok_or_else(|| format!("malformed number at offset {i}"))?;
            tokens.push(Token::Number);
        } else if b == b'\'' || b == b'"' {
            let close = code[i + 1..].find(b as char).ok_or("unterminated string literal")?;
            i += close + 2;
            tokens.push(Token::Str);
        } else if b == b';' {
            i += 1;
            tokens.push(Token::Semicolon);
        } else if b == b'(' {
            i += 1;
            tokens.push(Token::Open);
        } else if b == b')' {
            i += 1;
            tokens.push(Token::Close);
        } else if let Some(op) = OPERATORS.iter().find(|op| code[i..].starts_with(**op)) {
            if *op == "." {
                return Err(format!("unexpected '.' at offset {i}"));
            }
            i += op.len();
            tokens.push(Token::Op(op));
        } else {
            let c = code[i..].chars().next().unwrap_or('?');
            return Err(format!("unexpected character '{c}' at offset {i}"));
        }
    }
    Ok(tokens)
}

/// End of the number literal starting at `start`: `0x1F`, `42`, `3.5`, `1e-3`.
fn number_end(bytes: &[u8], start: usize) -> Option<usize> {
    let mut i = start;
    if bytes[i] == b'0' && bytes.get(i + 1).is_some_and(|&b| b == b'x' || b == b'X') {
        i += 2;
        let digits = i;
        while i < bytes.len() && bytes[i].is_ascii_hexdigit() {
            i += 1;
        }
        return (i > digits).then_some(i);
    }
    while i < bytes.len() && bytes[i].is_ascii_digit() {
        i += 1;
    }
    // A '.' followed by a digit makes a real; `1..2` stays a concatenation.
    if bytes.get(i) == Some(&b'.') && bytes.get(i + 1).is_some_and(u8::is_ascii_digit) {
        i += 1;
        while i < bytes.len() && bytes[i].is_ascii_digit() {
            i += 1;
        }
    }
    if bytes.get(i).is_some_and(|&b| b == b'e' || b == b'E') {
        let mut j = i + 1;
        if bytes.get(j).is_some_and(|&b| b == b'+' || b == b'-') {
            j += 1;
        }
        if bytes.get(j).is_some_and(u8::is_ascii_digit) {
            i = j;
            while i < bytes.len() && bytes[i].is_ascii_digit() {
                i += 1;
            }
        }
    }
    if bytes.get(i).is_some_and(|&b| b.is_ascii_alphabetic() || b == b'_') {
        return None;
    }
    Some(i)
}

struct Parser {
    tokens: Vec<Token>,
    pos: usize,
}

/// Binary operators by precedence level, loosest first.
const LEVELS: [&[&str]; 8] =
    [&["||"], &["&&"], &["|"], &["^"], &["&"], &["==", "!=", "<", "<=", ">", ">="], &["..", "+", "-"], &["*", "/"]];

impl Parser {
    fn peek(&self) -> Option<&Token> {
        self.tokens.get(self.pos)
    }

    fn peek_op(&self) -> Option<&'static str> {
        match self.peek() {
            Some(Token::Op(op)) => Some(op),
            _ => None,
        }
    }

    fn script(&mut self) -> Result<(), String> {
        if self.tokens.is_empty() {
            return Err("Empty Script".into());
        }
        loop {
            self.expression()?;
            match self.peek() {
                None => return Ok(()),
                Some(Token::Semicolon) => {
                    self.pos += 1;
                    if self.peek().is_none() {
                        return Err("unexpected trailing separator".into());
                    }
                }
                Some(t) => return Err(format!("unexpected {} after an expression", describe(t))),
            }
        }
    }

    /// Assignment binds loosest and to the right; BT.CPP accepts any operand on its left.
    fn expression(&mut self) -> Result<(), String> {
        self.ternary()?;
        if matches!(self.peek_op(), Some(":=" | "=" | "+=" | "-=" | "*=" | "/=")) {
            self.pos += 1;
            return self.expression();
        }
        Ok(())
    }

    fn ternary(&mut self) -> Result<(), String> {
        self.binary(0)?;
        if self.peek_op() == Some("?") {
            self.pos += 1;
            self.expression()?;
            if self.peek_op() != Some(":") {
                return Err("expected ':' in a ternary expression".into());
            }
            self.pos += 1;
            self.expression()?;
        }
        Ok(())
    }

    fn binary(&mut self, level: usize) -> Result<(), String> {
        if level == LEVELS.len() {
            return self.unary();
        }
        self.binary(level + 1)?;
        while self.peek_op().is_some_and(|op| LEVELS[level].contains(&op)) {
            self.pos += 1;
            self.binary(level + 1)?;
        }
        Ok(())
    }

    fn unary(&mut self) -> Result<(), String> {
        // Prefix operators are consumed in a loop so `!!!!x` cannot recurse deeply.
        while matches!(self.peek_op(), Some("-" | "!" | "~")) {
            self.pos += 1;
        }
        match self.peek().cloned() {
            Some(Token::Ident | Token::Number | Token::Str) => {
                self.pos += 1;
                Ok(())
            }
            Some(Token::Open) => {
                self.pos += 1;
                self.expression()?;
                if self.peek() != Some(&Token::Close) {
                    return Err("expected ')'".into());
                }
                self.pos += 1;
                Ok(())
            }
            Some(t) => Err(format!("expected an operand, found {}", describe(&t))),
            None => Err("the expression ends where an operand is expected".into()),
        }
    }
}

fn describe(token: &Token) -> String {
    match token {
        Token::Ident => "an identifier".into(),
        Token::Number => "a number".into(),
        Token::Str => "a string".into(),
        Token::Op(op) => format!("'{op}'"),
        Token::Semicolon => "';'".into(),
        Token::Open => "'('".into(),
        Token::Close => "')'".into(),
    }
}

#[cfg(test)]
mod tests {
    use super::check;

    #[test]
    fn valid_scripts() {
        for code in [
            "x := 1",
            "x := 1; y := x + 2",
            "a == b && c != 'text' || !d",
            "counter += 1",
            "1 := x",
            "@",
            "val > 3 ? 'big' : 'small'",
            "msg := 'a' .. 'b'",
            "x = (1 + 2) * -3 / 0x1F",
            "@global := 3.5e2",
            "state == RUNNING",
            "x := été",
            "msg := \"double\"",
        ] {
            assert!(check(code).is_ok(), "{code}: {:?}", check(code));
        }
    }

    #[test]
    fn invalid_scripts() {
        for code in
            ["", "   ", "x := 1;", "x = ", "x :=", "a + ", "'unterminated", "x := (1", "1 2", "x := 3abc", "#", "a ? b"]
        {
            assert!(check(code).is_err(), "{code} should fail");
        }
    }
}
