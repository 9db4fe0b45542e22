//! FileStorage XML: one pass of a tag lexer (line numbers counted as it
//! advances) feeding an explicit stack of open elements, so the work is
//! linear in the input and nesting is bounded by [`MAX_DEPTH`].
//!
//! An element holds a map (named children), a sequence (`<_>` children and
//! whitespace-separated text items, in document order), a matrix
//! (`type_id="opencv-matrix"`), base64 data (`type_id="binary"`) or text.

use std::collections::HashSet;

use super::matrix::mat_from_map;
use super::{decode_base64, too_deep, Node, MAX_DEPTH};

struct Open {
    name: String,
    line: usize,
    type_id: Option<String>,
    /// Children and text items in document order; text items have no name.
    items: Vec<(Option<String>, Node)>,
    names: HashSet<String>,
    /// Raw text, kept for base64 data.
    raw: String,
}

/// Parses FileStorage XML (root `<opencv_storage>`) into its top-level map.
pub(crate) fn parse_xml(text: &str) -> Result<Node, String> {
    let mut x = Lexer {
        s: text,
        i: 0,
        line: 1,
    };
    let mut stack: Vec<Open> = Vec::new();
    let mut root: Option<Node> = None;
    loop {
        let line = x.line;
        match x.next()? {
            Tok::Eof => break,
            Tok::Text(t) => match stack.last_mut() {
                Some(o) if o.type_id.as_deref() == Some("binary") => o.raw.push_str(&t),
                Some(o) => {
                    for tok in split_text(&t, line)? {
                        o.items.push((None, tok));
                    }
                }
                None if t.trim().is_empty() => {}
                None => return Err(format!("line {line}: text outside <opencv_storage>")),
            },
            Tok::Start {
                name,
                type_id,
                empty,
            } => {
                if root.is_some() {
                    return Err(format!("line {line}: content after </opencv_storage>"));
                }
                if stack.is_empty() && name != "opencv_storage" {
                    return Err(format!(
                        "line {line}: root element is <{name}>, expected <opencv_storage>"
                    ));
                }
                if stack.len() > MAX_DEPTH {
                    return Err(too_deep(line));
                }
                stack.push(Open {
                    name,
                    line,
                    type_id,
                    items: Vec::new(),
                    names: HashSet::new(),
                    raw: String::new(),
                });
                if empty {
                    close(&mut stack, &mut root)?;
                }
            }
            Tok::End(name) => {
                match stack.last() {
                    Some(o) if o.name == name => {}
                    Some(o) => {
                        return Err(format!(
                            "line {line}: </{name}> closes <{}> opened at line {}",
                            o.name, o.line
                        ))
                    }
                    None => return Err(format!("line {line}: stray </{name}>")),
                }
                close(&mut stack, &mut root)?;
            }
        }
    }
    if let Some(o) = stack.last() {
        return Err(format!(
            "the file ends inside <{}> opened at line {} (truncated?)",
            o.name, o.line
        ));
    }
    match root {
        Some(Node::Map(m)) => Ok(Node::Map(m)),
        Some(Node::Seq(v)) if v.is_empty() => Ok(Node::Map(Vec::new())),
        Some(_) => Err("<opencv_storage> must hold named elements".into()),
        None => Err("no <opencv_storage> element".into()),
    }
}

/// Closes the innermost element and hands its value to its parent.
fn close(stack: &mut Vec<Open>, root: &mut Option<Node>) -> Result<(), String> {
    let o = stack.pop().expect("an open element");
    let named = o
        .items
        .iter()
        .any(|(k, _)| k.as_deref().is_some_and(|k| k != "_"));
    let node = match o.type_id.as_deref() {
        Some(t @ ("opencv-matrix" | "opencv-nd-matrix")) => {
            let entries = map_entries(o.items, &o.name, o.line)?;
            Node::Mat(
                mat_from_map(&entries, o.line, t == "opencv-nd-matrix")
                    .map_err(|e| format!("<{}>: {e}", o.name))?,
            )
        }
        Some("binary") => Node::Binary(decode_base64(&o.raw, o.line)?),
        _ if named => Node::Map(map_entries(o.items, &o.name, o.line)?),
        _ if o.items.len() == 1 && o.items[0].0.is_none() => {
            o.items.into_iter().next().expect("one item").1
        }
        _ => Node::Seq(o.items.into_iter().map(|(_, v)| v).collect()),
    };
    match stack.last_mut() {
        Some(parent) => {
            // First wins for repeated keys; `_` items always add.
            if o.name == "_" || parent.names.insert(o.name.clone()) {
                parent.items.push((Some(o.name), node));
            }
        }
        None => *root = Some(node),
    }
    Ok(())
}

fn map_entries(
    items: Vec<(Option<String>, Node)>,
    name: &str,
    line: usize,
) -> Result<Vec<(String, Node)>, String> {
    items
        .into_iter()
        .map(|(k, v)| match k {
            Some(k) if k != "_" => Ok((k, v)),
            _ => Err(format!(
                "line {line}: <{name}> mixes named elements with sequence items"
            )),
        })
        .collect()
}

/// Splits element text into whitespace-separated items, `"quoted"` ones kept whole.
fn split_text(t: &str, line: usize) -> Result<Vec<Node>, String> {
    let mut out = Vec::new();
    let mut chars = t.chars().peekable();
    while let Some(&c) = chars.peek() {
        if c.is_whitespace() {
            chars.next();
            continue;
        }
        let mut s = String::new();
        if c == '"' {
            chars.next();
            let mut closed = false;
            while let Some(c) = chars.next() {
                match c {
                    '"' => {
                        closed = true;
                        break;
                    }
                    '\\' => match chars.next() {
                        Some('n') => s.push('\n'),
                        Some('t') => s.push('\t'),
                        Some(o) => s.push(o),
                        None => break,
                    },
                    c => s.push(c),
                }
            }
            if !closed {
                return Err(format!("line {line}: unterminated string"));
            }
            out.push(Node::string(s));
        } else {
            while let Some(&c) = chars.peek() {
                if c.is_whitespace() {
                    break;
                }
                s.push(c);
                chars.next();
            }
            out.push(Node::scalar(s));
        }
    }
    Ok(out)
}

enum Tok {
    Start {
        name: String,
        type_id: Option<String>,
        empty: bool,
    },
    End(String),
    Text(String),
    Eof,
}

struct Lexer<'a> {
    s: &'a str,
    i: usize,
    /// The line of byte `i`.
    line: usize,
}

impl Lexer<'_> {
    /// Moves to byte `to`, counting the newlines passed.
    fn advance(&mut self, to: usize) {
        self.line += self.s.as_bytes()[self.i..to]
            .iter()
            .filter(|&&b| b == b'\n')
            .count();
        self.i = to;
    }

    /// Skips past the next `end`; returns where the skipped part began.
    fn skip_past(&mut self, end: &str, what: &str) -> Result<usize, String> {
        match self.s[self.i..].find(end) {
            Some(k) => {
                let start = self.i;
                self.advance(self.i + k + end.len());
                Ok(start)
            }
            None => Err(format!("line {}: unterminated {what}", self.line)),
        }
    }

    fn next(&mut self) -> Result<Tok, String> {
        loop {
            if self.i >= self.s.len() {
                return Ok(Tok::Eof);
            }
            let rest = &self.s[self.i..];
            if !rest.starts_with('<') {
                let k = rest.find('<').unwrap_or(rest.len());
                let line = self.line;
                let raw = &rest[..k];
                self.advance(self.i + k);
                return Ok(Tok::Text(unescape(raw, line)?));
            }
            if rest.starts_with("<?") {
                self.skip_past("?>", "<? ... ?> declaration")?;
                continue;
            }
            if rest.starts_with("<!--") {
                self.skip_past("-->", "comment")?;
                continue;
            }
            if rest.starts_with("<![CDATA[") {
                let start = self.skip_past("]]>", "CDATA section")?;
                return Ok(Tok::Text(self.s[start + 9..self.i - 3].to_string()));
            }
            if rest.starts_with("<!") {
                self.skip_past(">", "<! ... > declaration")?;
                continue;
            }
            let line = self.line;
            let Some(k) = find_tag_end(rest) else {
                return Err(format!("line {line}: unterminated tag (truncated file?)"));
            };
            let inner = &rest[1..k];
            self.advance(self.i + k + 1);
            if let Some(name) = inner.strip_prefix('/') {
                return Ok(Tok::End(name.trim().to_string()));
            }
            let (inner, empty) = match inner.strip_suffix('/') {
                Some(i) => (i, true),
                None => (inner, false),
            };
            let name_end = inner.find(char::is_whitespace).unwrap_or(inner.len());
            let name = inner[..name_end].to_string();
            if name.is_empty()
                || !name
                    .chars()
                    .all(|c| c.is_alphanumeric() || "_-.:".contains(c))
            {
                return Err(format!("line {line}: bad element name `<{name}`"));
            }
            let type_id = parse_attr(&inner[name_end..], "type_id", line)?;
            return Ok(Tok::Start {
                name,
                type_id,
                empty,
            });
        }
    }
}

/// The `>` closing a tag, skipping quoted attribute values.
fn find_tag_end(s: &str) -> Option<usize> {
    let mut quote = None;
    for (i, c) in s.char_indices().skip(1) {
        match quote {
            Some(q) if c == q => quote = None,
            Some(_) => {}
            None if c == '"' || c == '\'' => quote = Some(c),
            None if c == '>' => return Some(i),
            None if c == '<' => return None,
            None => {}
        }
    }
    None
}

fn parse_attr(attrs: &str, want: &str, line: usize) -> Result<Option<String>, String> {
    let mut rest = attrs.trim();
    let mut found = None;
    while !rest.is_empty() {
        let eq = rest
            .find('=')
            .ok_or_else(|| format!("line {line}: malformed attribute `{rest}`"))?;
        let name = rest[..eq].trim();
        let after = rest[eq + 1..].trim_start();
        let q = after
            .chars()
            .next()
            .filter(|c| *c == '"' || *c == '\'')
            .ok_or_else(|| format!("line {line}: attribute `{name}` value must be quoted"))?;
        let end = after[1..]
            .find(q)
            .ok_or_else(|| format!("line {line}: unterminated attribute `{name}`"))?
            + 1;
        if name == want && found.is_none() {
            found = Some(unescape(&after[1..end], line)?);
        }
        rest = after[end + 1..].trim_start();
    }
    Ok(found)
}

fn unescape(raw: &str, line: usize) -> Result<String, String> {
    if !raw.contains('&') {
        return Ok(raw.to_string());
    }
    let mut out = String::with_capacity(raw.len());
    let mut rest = raw;
    while let Some(k) = rest.find('&') {
        out.push_str(&rest[..k]);
        let after = &rest[k + 1..];
        let end = after
            .find(';')
            .ok_or_else(|| format!("line {line}: `&` without `;`"))?;
        let ent = &after[..end];
        let ch = match ent {
            "lt" => '<',
            "gt" => '>',
            "amp" => '&',
            "quot" => '"',
            "apos" => '\'',
            _ => {
                let code = if let Some(h) = ent.strip_prefix("#x") {
                    u32::from_str_radix(h, 16).ok()
                } else if let Some(d) = ent.strip_prefix('#') {
                    d.parse().ok()
                } else {
                    None
                };
                code.and_then(char::from_u32)
                    .ok_or_else(|| format!("line {line}: unknown entity `&{ent};`"))?
            }
        };
        out.push(ch);
        rest = &after[end + 1..];
    }
    out.push_str(rest);
    Ok(out)
}
