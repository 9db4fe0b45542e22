//! FileStorage YAML: the lines are split once, then a recursive descent over
//! them whose depth is bounded by [`MAX_DEPTH`]. Flow collections that span
//! lines are joined with one incremental bracket scan, so every byte is
//! looked at a bounded number of times.

use std::collections::HashSet;

use super::matrix::mat_from_map;
use super::{decode_base64, too_deep, Node, MAX_DEPTH};

struct Line<'a> {
    no: usize,
    indent: usize,
    /// Without indentation, trailing space and comment.
    text: &'a str,
    /// Without indentation and trailing space (for block scalars).
    raw: &'a str,
}

/// Parses FileStorage YAML into its top-level map.
pub(crate) fn parse_yaml(text: &str) -> Result<Node, String> {
    let mut lines = Vec::new();
    for (i, full) in text.lines().enumerate() {
        let no = i + 1;
        let raw_end = full.trim_end();
        let body = strip_comment(raw_end).trim_end();
        let trimmed = body.trim_start();
        if trimmed.is_empty() {
            continue;
        }
        let lead = &body[..body.len() - trimmed.len()];
        if lead.contains('\t') {
            return Err(format!(
                "line {no}: tab in indentation (YAML indents with spaces)"
            ));
        }
        if lead.is_empty() && (trimmed.starts_with('%') || trimmed == "...") {
            // %YAML:1.0 (OpenCV 2–4), %YAML 1.2 (OpenCV 5), document end.
            continue;
        }
        if lead.is_empty() && (trimmed == "---" || trimmed.starts_with("--- ")) {
            let rest = trimmed[3..].trim_start();
            if rest.is_empty() || rest.starts_with("!!") {
                continue;
            }
        }
        lines.push(Line {
            no,
            indent: lead.len(),
            text: trimmed,
            raw: raw_end.trim_start(),
        });
    }
    if lines.is_empty() {
        return Err("empty file".into());
    }
    let mut p = Parser { lines, pos: 0 };
    let first_indent = p.lines[0].indent;
    let root = p.node(first_indent, 0)?;
    if let Some(l) = p.peek() {
        return Err(format!("line {}: unexpected `{}`", l.no, l.text));
    }
    match root {
        Node::Map(_) => Ok(root),
        _ => Err("the top level must be a map of `key: value` lines".into()),
    }
}

/// Drops a `#` comment that is not inside quotes.
fn strip_comment(line: &str) -> &str {
    let mut quote: Option<char> = None;
    let mut prev_space = true;
    for (i, c) in line.char_indices() {
        match quote {
            Some(q) if c == q => quote = None,
            Some(_) => {}
            None if c == '"' || c == '\'' => quote = Some(c),
            None if c == '#' && prev_space => return &line[..i],
            None => {}
        }
        prev_space = c.is_whitespace();
    }
    line
}

struct Parser<'a> {
    lines: Vec<Line<'a>>,
    pos: usize,
}

impl<'a> Parser<'a> {
    fn peek(&self) -> Option<&Line<'a>> {
        self.lines.get(self.pos)
    }

    /// The block node starting at the current line, indented `indent`.
    fn node(&mut self, indent: usize, depth: usize) -> Result<Node, String> {
        let Some(l) = self.peek() else {
            return Ok(Node::scalar(""));
        };
        if depth > MAX_DEPTH {
            return Err(too_deep(l.no));
        }
        let (no, text) = (l.no, l.text);
        if is_seq_item(text) {
            self.block_seq(indent, depth)
        } else if !text.starts_with(['[', '{']) && split_key(text).is_some() {
            self.block_map(indent, depth)
        } else {
            // A lone value: `key:` then `[]` or a scalar on the next line.
            self.pos += 1;
            let node = self.value(text, indent, no, depth)?;
            match self.peek() {
                Some(n) if n.indent == indent => Err(format!(
                    "line {}: unexpected `{}` after the value on line {no} at the same indentation",
                    n.no, n.text
                )),
                _ => Ok(node),
            }
        }
    }

    fn block_map(&mut self, indent: usize, depth: usize) -> Result<Node, String> {
        let mut entries: Vec<(String, Node)> = Vec::new();
        let mut seen = HashSet::new();
        while let Some(l) = self.peek() {
            if l.indent < indent {
                break;
            }
            if l.indent > indent {
                return Err(format!(
                    "line {}: unexpected indentation before `{}`",
                    l.no, l.text
                ));
            }
            if is_seq_item(l.text) {
                break;
            }
            let (no, text) = (l.no, l.text);
            let (key, rest) = split_key(text)
                .ok_or_else(|| format!("line {no}: expected `key: value`, found `{text}`"))?;
            self.pos += 1;
            let value = self.value_or_nested(rest, indent, no, depth + 1, true)?;
            if seen.insert(key.clone()) {
                entries.push((key, value));
            }
        }
        Ok(Node::Map(entries))
    }

    fn block_seq(&mut self, indent: usize, depth: usize) -> Result<Node, String> {
        let mut items = Vec::new();
        while let Some(l) = self.peek() {
            if l.indent != indent || !is_seq_item(l.text) {
                if l.indent > indent {
                    return Err(format!(
                        "line {}: unexpected indentation before `{}`",
                        l.no, l.text
                    ));
                }
                break;
            }
            let (no, text) = (l.no, l.text);
            let rest = text[1..].trim_start();
            if is_seq_item(rest) {
                // "- - x": a sequence nested in this item.
                let inner = indent + (text.len() - rest.len());
                self.lines[self.pos].indent = inner;
                self.lines[self.pos].text = rest;
                if depth + 1 > MAX_DEPTH {
                    return Err(too_deep(no));
                }
                items.push(self.block_seq(inner, depth + 1)?);
            } else if !rest.starts_with(['[', '{', '"', '\'', '!']) && split_key(rest).is_some() {
                // "- key: value": a map whose keys sit where `key` starts.
                let inner = indent + (text.len() - rest.len());
                self.lines[self.pos].indent = inner;
                self.lines[self.pos].text = rest;
                if depth + 1 > MAX_DEPTH {
                    return Err(too_deep(no));
                }
                items.push(self.block_map(inner, depth + 1)?);
            } else {
                self.pos += 1;
                items.push(self.value_or_nested(rest, indent, no, depth + 1, false)?);
            }
        }
        Ok(Node::Seq(items))
    }

    /// The value after `key:` or `-`: on the same line, or the block nested
    /// under it (`same_indent_seq`: a map key's sequence may sit at the
    /// key's own indentation).
    fn value_or_nested(
        &mut self,
        rest: &'a str,
        indent: usize,
        no: usize,
        depth: usize,
        same_indent_seq: bool,
    ) -> Result<Node, String> {
        if depth > MAX_DEPTH {
            return Err(too_deep(no));
        }
        if rest.trim().is_empty() {
            self.nested(indent, depth, same_indent_seq)
        } else {
            self.value(rest, indent, no, depth)
        }
    }

    fn nested(
        &mut self,
        indent: usize,
        depth: usize,
        same_indent_seq: bool,
    ) -> Result<Node, String> {
        match self.peek() {
            Some(n) if n.indent > indent => {
                let i = n.indent;
                self.node(i, depth)
            }
            Some(n) if same_indent_seq && n.indent == indent && is_seq_item(n.text) => {
                self.block_seq(indent, depth)
            }
            _ => Ok(Node::scalar("")),
        }
    }

    /// A value written after a key (tag, block scalar, flow collection or
    /// scalar); an empty `rest` gives an empty scalar for the caller to
    /// replace with the nested block.
    fn value(
        &mut self,
        rest: &'a str,
        indent: usize,
        no: usize,
        depth: usize,
    ) -> Result<Node, String> {
        let mut rest = rest.trim();
        let mut tag = None;
        if let Some(t) = rest.strip_prefix("!!") {
            let end = t.find(char::is_whitespace).unwrap_or(t.len());
            tag = Some(&t[..end]);
            rest = t[end..].trim();
        }
        let node = if rest.starts_with(['|', '>']) {
            let folded = rest.starts_with('>');
            Node::string(self.block_scalar(indent, folded))
        } else if rest.is_empty() {
            if tag.is_some() {
                self.nested(indent, depth, false)?
            } else {
                Node::scalar("")
            }
        } else {
            self.inline_value(rest, no, depth)?
        };
        match tag {
            Some(t @ ("opencv-matrix" | "opencv-nd-matrix")) => match &node {
                Node::Map(m) => Ok(Node::Mat(mat_from_map(m, no, t == "opencv-nd-matrix")?)),
                _ => Err(format!(
                    "line {no}: !!{t} must be followed by rows, cols (or sizes), dt and data"
                )),
            },
            Some("binary") => match &node {
                Node::Scalar { text, .. } => Ok(Node::Binary(decode_base64(text, no)?)),
                _ => Err(format!(
                    "line {no}: !!binary must be followed by base64 text"
                )),
            },
            _ => Ok(node),
        }
    }

    /// The lines of a `|` or `>` block scalar: those indented deeper than
    /// the line that opened it.
    fn block_scalar(&mut self, indent: usize, folded: bool) -> String {
        let mut out = String::new();
        while let Some(l) = self.peek() {
            if l.indent <= indent {
                break;
            }
            if !out.is_empty() {
                out.push(if folded { ' ' } else { '\n' });
            }
            out.push_str(l.raw);
            self.pos += 1;
        }
        out
    }

    /// A value on the same line: a flow collection (possibly continued on
    /// the following lines) or a scalar.
    fn inline_value(&mut self, rest: &str, no: usize, depth: usize) -> Result<Node, String> {
        if !rest.starts_with(['[', '{']) {
            return scalar_text(rest, no);
        }
        let mut scan = FlowScan::default();
        scan.feed(rest).map_err(|e| format!("line {no}: {e}"))?;
        let mut text = String::from(rest);
        while !scan.closed() {
            let Some(next) = self.peek() else {
                return Err(format!(
                    "line {no}: unterminated `{}` (the file ends inside it)",
                    &rest[..1]
                ));
            };
            let (nt, nno) = (next.text, next.no);
            scan.feed(" ").map_err(|e| format!("line {nno}: {e}"))?;
            scan.feed(nt).map_err(|e| format!("line {nno}: {e}"))?;
            text.push(' ');
            text.push_str(nt);
            self.pos += 1;
        }
        let mut fp = FlowParser {
            s: text.as_bytes(),
            i: 0,
            no,
        };
        let node = fp.value(depth)?;
        fp.ws();
        if fp.i < fp.s.len() {
            return Err(format!(
                "line {no}: unexpected text after the closing bracket"
            ));
        }
        Ok(node)
    }
}

fn is_seq_item(t: &str) -> bool {
    t == "-" || t.starts_with("- ")
}

/// Splits `key: rest` (the key possibly quoted); `None` if not a map line.
fn split_key(t: &str) -> Option<(String, &str)> {
    if let Some(q) = t.chars().next().filter(|c| *c == '"' || *c == '\'') {
        let end = t[1..].find(q)? + 1;
        let after = t[end + 1..].trim_start();
        let rest = after.strip_prefix(':')?;
        return Some((t[1..end].to_string(), rest));
    }
    let bytes = t.as_bytes();
    let i = (0..bytes.len())
        .find(|&i| bytes[i] == b':' && bytes.get(i + 1).is_none_or(|c| c.is_ascii_whitespace()))?;
    let key = t[..i].trim();
    if key.is_empty() {
        return None;
    }
    Some((key.to_string(), &t[i + 1..]))
}

fn scalar_text(t: &str, no: usize) -> Result<Node, String> {
    let t = t.trim();
    if let Some(q) = t.bytes().next().filter(|c| *c == b'"' || *c == b'\'') {
        let mut fp = FlowParser {
            s: t.as_bytes(),
            i: 0,
            no,
        };
        let s = fp.quoted(q)?;
        fp.ws();
        if fp.i < fp.s.len() {
            return Err(format!("line {no}: text after a closing quote"));
        }
        return Ok(Node::string(s));
    }
    Ok(Node::scalar(t))
}

/// Incremental bracket balance of a flow collection, quotes respected.
#[derive(Default)]
struct FlowScan {
    depth: u64,
    started: bool,
    quote: Option<char>,
    escape: bool,
}

impl FlowScan {
    fn feed(&mut self, s: &str) -> Result<(), String> {
        for c in s.chars() {
            if let Some(q) = self.quote {
                if self.escape {
                    self.escape = false;
                } else if c == '\\' && q == '"' {
                    self.escape = true;
                } else if c == q {
                    self.quote = None;
                }
                continue;
            }
            match c {
                '"' | '\'' => self.quote = Some(c),
                '[' | '{' => {
                    self.depth += 1;
                    self.started = true;
                }
                ']' | '}' => {
                    if self.depth == 0 {
                        return Err(format!("unbalanced `{c}`"));
                    }
                    self.depth -= 1;
                }
                _ => {}
            }
        }
        Ok(())
    }

    fn closed(&self) -> bool {
        self.started && self.depth == 0 && self.quote.is_none()
    }
}

struct FlowParser<'a> {
    s: &'a [u8],
    i: usize,
    no: usize,
}

impl FlowParser<'_> {
    fn ws(&mut self) {
        while self.i < self.s.len() && self.s[self.i].is_ascii_whitespace() {
            self.i += 1;
        }
    }

    fn value(&mut self, depth: usize) -> Result<Node, String> {
        if depth > MAX_DEPTH {
            return Err(too_deep(self.no));
        }
        self.ws();
        // Tags inside flow collections carry no meaning we need.
        if self.s[self.i..].starts_with(b"!!") {
            while self.i < self.s.len() && !self.s[self.i].is_ascii_whitespace() {
                self.i += 1;
            }
            self.ws();
        }
        match self.s.get(self.i) {
            Some(b'[') => self.seq(depth),
            Some(b'{') => self.map(depth),
            Some(&q @ (b'"' | b'\'')) => Ok(Node::string(self.quoted(q)?)),
            Some(_) => {
                let st = self.i;
                while self.i < self.s.len() && !b",]}".contains(&self.s[self.i]) {
                    self.i += 1;
                }
                let t = String::from_utf8_lossy(&self.s[st..self.i]);
                Ok(Node::scalar(t.trim()))
            }
            None => Err(format!("line {}: expected a value", self.no)),
        }
    }

    fn seq(&mut self, depth: usize) -> Result<Node, String> {
        self.i += 1;
        let mut items = Vec::new();
        loop {
            self.ws();
            if self.s.get(self.i) == Some(&b']') {
                self.i += 1;
                return Ok(Node::Seq(items));
            }
            items.push(self.value(depth + 1)?);
            self.ws();
            match self.s.get(self.i) {
                Some(b',') => self.i += 1,
                Some(b']') => {}
                _ => return Err(format!("line {}: expected `,` or `]`", self.no)),
            }
        }
    }

    fn map(&mut self, depth: usize) -> Result<Node, String> {
        self.i += 1;
        let mut entries: Vec<(String, Node)> = Vec::new();
        let mut seen = HashSet::new();
        loop {
            self.ws();
            if self.s.get(self.i) == Some(&b'}') {
                self.i += 1;
                return Ok(Node::Map(entries));
            }
            let key = match self.s.get(self.i) {
                Some(&q @ (b'"' | b'\'')) => self.quoted(q)?,
                _ => {
                    let st = self.i;
                    while self.i < self.s.len() && !b":,}".contains(&self.s[self.i]) {
                        self.i += 1;
                    }
                    String::from_utf8_lossy(&self.s[st..self.i])
                        .trim()
                        .to_string()
                }
            };
            self.ws();
            if self.s.get(self.i) != Some(&b':') {
                return Err(format!("line {}: expected `:` after `{key}`", self.no));
            }
            self.i += 1;
            let v = self.value(depth + 1)?;
            if seen.insert(key.clone()) {
                entries.push((key, v));
            }
            self.ws();
            match self.s.get(self.i) {
                Some(b',') => self.i += 1,
                Some(b'}') => {}
                _ => return Err(format!("line {}: expected `,` or `}}`", self.no)),
            }
        }
    }

    /// A quoted string starting at the quote; `"` strings take C escapes,
    /// `'` strings double the quote.
    fn quoted(&mut self, q: u8) -> Result<String, String> {
        self.i += 1;
        let mut out = Vec::new();
        while let Some(&c) = self.s.get(self.i) {
            self.i += 1;
            if c == q {
                if q == b'\'' && self.s.get(self.i) == Some(&b'\'') {
                    out.push(b'\'');
                    self.i += 1;
                    continue;
                }
                return String::from_utf8(out)
                    .map_err(|_| format!("line {}: string is not UTF-8", self.no));
            }
            if c == b'\\' && q == b'"' {
                let e = *self
                    .s
                    .get(self.i)
                    .ok_or_else(|| format!("line {}: unterminated string", self.no))?;
                self.i += 1;
                out.push(match e {
                    b'n' => b'\n',
                    b't' => b'\t',
                    b'r' => b'\r',
                    other => other,
                });
                continue;
            }
            out.push(c);
        }
        Err(format!("line {}: unterminated string", self.no))
    }
}
