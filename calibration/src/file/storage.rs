//! A reader and writer for the subset of OpenCV FileStorage that calibration
//! files use: YAML (`%YAML:1.0`, block and flow maps/sequences, quoted and
//! plain scalars, `!!opencv-matrix`) and XML (`<opencv_storage>`, elements,
//! `type_id="opencv-matrix"`, whitespace-separated sequences).
//!
//! Generic YAML crates reject the `%YAML:1.0` directive (no space) that
//! OpenCV writes, and FileStorage XML is not a generic XML data model either,
//! so both are parsed here into one small [`Node`] tree.

/// One FileStorage value.
#[derive(Debug, Clone, PartialEq)]
pub(crate) enum Node {
    /// A scalar as written (numbers are parsed on use); `quoted` marks strings.
    Scalar {
        text: String,
        quoted: bool,
    },
    Seq(Vec<Node>),
    /// A map, in file order (FileStorage keys are unique; the first wins).
    Map(Vec<(String, Node)>),
    Mat(Mat),
}

/// An `opencv-matrix`: `rows × cols` elements of `channels` each, row-major.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Mat {
    pub rows: usize,
    pub cols: usize,
    pub dt: String,
    pub data: Vec<f64>,
}

impl Node {
    pub fn scalar(text: impl Into<String>) -> Node {
        Node::Scalar {
            text: text.into(),
            quoted: false,
        }
    }

    pub fn string(text: impl Into<String>) -> Node {
        Node::Scalar {
            text: text.into(),
            quoted: true,
        }
    }

    pub fn real(v: f64) -> Node {
        Node::scalar(fmt_f64(v))
    }
}

/// Shortest text that parses back to the same f64 bits, always with an
/// exponent so OpenCV reads it as a real, and OpenCV's spellings of the
/// non-finite values.
pub(crate) fn fmt_f64(v: f64) -> String {
    if v.is_nan() {
        ".nan".into()
    } else if v.is_infinite() {
        if v > 0.0 { ".Inf" } else { "-.Inf" }.into()
    } else {
        format!("{v:e}")
    }
}

/// Parses a FileStorage number (including `.nan`, `.inf`, `-.Inf`).
pub(crate) fn parse_f64(s: &str) -> Option<f64> {
    let t = s.trim();
    match t.to_ascii_lowercase().as_str() {
        ".nan" | "nan" => return Some(f64::NAN),
        ".inf" | "+.inf" | "inf" | "+inf" => return Some(f64::INFINITY),
        "-.inf" | "-inf" => return Some(f64::NEG_INFINITY),
        _ => {}
    }
    // Reject Rust-only spellings like "infinity" that parse() would accept.
    if t.is_empty() || !t.starts_with(|c: char| c.is_ascii_digit() || "+-.".contains(c)) {
        return None;
    }
    t.parse().ok()
}

fn mat_from_map(entries: &[(String, Node)], line: usize) -> Result<Mat, String> {
    let get = |k: &str| entries.iter().find(|(n, _)| n == k).map(|(_, v)| v);
    let int = |k: &str| -> Result<usize, String> {
        match get(k) {
            Some(Node::Scalar { text, .. }) => text.trim().parse().map_err(|_| {
                format!("opencv-matrix near line {line}: `{k}` must be a count, found `{text}`")
            }),
            Some(_) => Err(format!(
                "opencv-matrix near line {line}: `{k}` must be a number"
            )),
            None => Err(format!("opencv-matrix near line {line}: missing `{k}`")),
        }
    };
    let rows = int("rows")?;
    let cols = int("cols")?;
    let dt = match get("dt") {
        Some(Node::Scalar { text, .. }) => text.trim().to_string(),
        _ => return Err(format!("opencv-matrix near line {line}: missing `dt`")),
    };
    let channels: usize = {
        let digits: String = dt.chars().take_while(|c| c.is_ascii_digit()).collect();
        if digits.is_empty() {
            1
        } else {
            digits.parse().unwrap_or(1)
        }
    };
    let items: Vec<&Node> = match get("data") {
        Some(Node::Seq(v)) => v.iter().collect(),
        Some(n @ Node::Scalar { .. }) => vec![n],
        Some(_) => return Err(format!("opencv-matrix near line {line}: bad `data`")),
        None => return Err(format!("opencv-matrix near line {line}: missing `data`")),
    };
    let mut data = Vec::with_capacity(items.len());
    for it in items {
        match it {
            Node::Scalar { text, .. } => data.push(parse_f64(text).ok_or_else(|| {
                format!("opencv-matrix near line {line}: `{text}` is not a number")
            })?),
            _ => {
                return Err(format!(
                    "opencv-matrix near line {line}: data must hold numbers"
                ))
            }
        }
    }
    let want = rows * cols * channels;
    if data.len() != want {
        return Err(format!(
            "opencv-matrix near line {line}: rows × cols = {rows} × {cols} ({channels} channel(s)) needs {want} values, data has {}",
            data.len()
        ));
    }
    Ok(Mat {
        rows,
        cols: cols * channels,
        dt,
        data,
    })
}

// ---------------------------------------------------------------- YAML read

struct Line {
    no: usize,
    indent: usize,
    text: String,
}

/// Parses FileStorage YAML into its top-level map.
pub(crate) fn parse_yaml(text: &str) -> Result<Node, String> {
    let mut lines = Vec::new();
    let mut seen_header = false;
    for (i, raw) in text.lines().enumerate() {
        let no = i + 1;
        let body = strip_comment(raw);
        let trimmed = body.trim_end();
        if trimmed.trim().is_empty() {
            continue;
        }
        if trimmed.starts_with('%') {
            // %YAML:1.0 (OpenCV) or %YAML 1.0
            seen_header = true;
            continue;
        }
        if trimmed == "---" || trimmed == "..." || trimmed.starts_with("--- ") {
            continue;
        }
        if trimmed.contains('\t') && trimmed.trim_start().len() != trimmed.len() {
            let lead = &trimmed[..trimmed.len() - trimmed.trim_start().len()];
            if lead.contains('\t') {
                return Err(format!(
                    "line {no}: tab in indentation (YAML indents with spaces)"
                ));
            }
        }
        let indent = trimmed.len() - trimmed.trim_start().len();
        lines.push(Line {
            no,
            indent,
            text: trimmed.trim_start().to_string(),
        });
    }
    let _ = seen_header; // the header is optional for reading
    if lines.is_empty() {
        return Err("empty file".into());
    }
    let mut p = YamlParser { lines, pos: 0 };
    let first_indent = p.lines[0].indent;
    let root = p.block(first_indent)?;
    if p.pos < p.lines.len() {
        let l = &p.lines[p.pos];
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

struct YamlParser {
    lines: Vec<Line>,
    pos: usize,
}

impl YamlParser {
    fn peek(&self) -> Option<&Line> {
        self.lines.get(self.pos)
    }

    /// A block node whose lines are indented exactly `indent`.
    fn block(&mut self, indent: usize) -> Result<Node, String> {
        let Some(l) = self.peek() else {
            return Ok(Node::scalar(""));
        };
        if is_seq_item(&l.text) {
            self.block_seq(indent)
        } else {
            self.block_map(indent)
        }
    }

    fn block_map(&mut self, indent: usize) -> Result<Node, String> {
        let mut entries: Vec<(String, Node)> = Vec::new();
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
            if is_seq_item(&l.text) {
                break;
            }
            let no = l.no;
            let (key, rest) = split_key(&l.text)
                .map(|(k, r)| (k, r.to_string()))
                .ok_or_else(|| format!("line {no}: expected `key: value`, found `{}`", l.text))?;
            self.pos += 1;
            let value = self.value_after_key(&rest, indent, no)?;
            if !entries.iter().any(|(k, _)| *k == key) {
                entries.push((key, value));
            }
        }
        Ok(Node::Map(entries))
    }

    fn block_seq(&mut self, indent: usize) -> Result<Node, String> {
        let mut items = Vec::new();
        while let Some(l) = self.peek() {
            if l.indent != indent || !is_seq_item(&l.text) {
                if l.indent > indent {
                    return Err(format!(
                        "line {}: unexpected indentation before `{}`",
                        l.no, l.text
                    ));
                }
                break;
            }
            let no = l.no;
            let rest = l.text[1..].trim_start().to_string();
            if rest.is_empty() {
                self.pos += 1;
                items.push(self.nested(indent, no)?);
            } else if split_key(&rest).is_some() && !rest.starts_with(['[', '{', '"', '\'']) {
                // "- key: value": a map whose keys sit where `key` starts.
                let inner = indent + (l.text.len() - rest.len());
                self.lines[self.pos].indent = inner;
                self.lines[self.pos].text = rest;
                items.push(self.block_map(inner)?);
            } else {
                self.pos += 1;
                items.push(self.inline_value(&rest, no)?);
            }
        }
        Ok(Node::Seq(items))
    }

    /// The block nested under a key or `-` at `indent`, or an empty scalar.
    fn nested(&mut self, indent: usize, no: usize) -> Result<Node, String> {
        match self.peek() {
            Some(n) if n.indent > indent => {
                let i = n.indent;
                self.block(i)
            }
            Some(n) if n.indent == indent && is_seq_item(&n.text) => self.block_seq(indent),
            _ => {
                let _ = no;
                Ok(Node::scalar(""))
            }
        }
    }

    fn value_after_key(&mut self, rest: &str, indent: usize, no: usize) -> Result<Node, String> {
        let mut rest = rest.trim();
        let mut tag = None;
        if let Some(t) = rest.strip_prefix("!!") {
            let end = t.find(char::is_whitespace).unwrap_or(t.len());
            tag = Some(t[..end].to_string());
            rest = t[end..].trim();
        }
        let node = if rest.is_empty() {
            self.nested(indent, no)?
        } else {
            self.inline_value(rest, no)?
        };
        match tag.as_deref() {
            Some("opencv-matrix") => match &node {
                Node::Map(m) => Ok(Node::Mat(mat_from_map(m, no)?)),
                _ => Err(format!(
                    "line {no}: !!opencv-matrix must be followed by rows, cols, dt and data"
                )),
            },
            _ => Ok(node),
        }
    }

    /// A value on the same line: flow collection (possibly continued on the
    /// following lines) or scalar.
    fn inline_value(&mut self, rest: &str, no: usize) -> Result<Node, String> {
        if rest.starts_with('[') || rest.starts_with('{') {
            let mut text = rest.to_string();
            loop {
                match flow_balance(&text) {
                    Ok(true) => break,
                    Ok(false) => {}
                    Err(e) => return Err(format!("line {no}: {e}")),
                }
                let Some(next) = self.lines.get(self.pos) else {
                    let open = &rest[..1];
                    return Err(format!(
                        "line {no}: unterminated `{open}` (the file ends inside it)"
                    ));
                };
                text.push(' ');
                text.push_str(&next.text);
                self.pos += 1;
            }
            let mut fp = FlowParser {
                s: text.as_bytes(),
                i: 0,
                no,
            };
            let node = fp.value()?;
            fp.ws();
            if fp.i < fp.s.len() {
                return Err(format!(
                    "line {no}: unexpected text after the closing bracket"
                ));
            }
            Ok(node)
        } else {
            scalar_text(rest, no)
        }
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
    let mut idx = None;
    for (i, c) in t.char_indices() {
        if c == ':' {
            let next = t[i + 1..].chars().next();
            if next.is_none() || next.is_some_and(char::is_whitespace) {
                idx = Some(i);
                break;
            }
        }
    }
    let i = idx?;
    let key = t[..i].trim();
    if key.is_empty() {
        return None;
    }
    Some((key.to_string(), &t[i + 1..]))
}

fn scalar_text(t: &str, no: usize) -> Result<Node, String> {
    let t = t.trim();
    if let Some(q) = t.chars().next().filter(|c| *c == '"' || *c == '\'') {
        let mut fp = FlowParser {
            s: t.as_bytes(),
            i: 0,
            no,
        };
        let s = fp.quoted(q as u8)?;
        fp.ws();
        if fp.i < fp.s.len() {
            return Err(format!("line {no}: text after a closing quote"));
        }
        return Ok(Node::string(s));
    }
    Ok(Node::scalar(t))
}

/// Whether brackets in a flow collection are closed (quotes respected).
fn flow_balance(s: &str) -> Result<bool, String> {
    let mut depth: i32 = 0;
    let mut quote: Option<char> = None;
    let mut escape = false;
    for c in s.chars() {
        if let Some(q) = quote {
            if escape {
                escape = false;
            } else if c == '\\' && q == '"' {
                escape = true;
            } else if c == q {
                quote = None;
            }
            continue;
        }
        match c {
            '"' | '\'' => quote = Some(c),
            '[' | '{' => depth += 1,
            ']' | '}' => {
                depth -= 1;
                if depth < 0 {
                    return Err(format!("unbalanced `{c}`"));
                }
            }
            _ => {}
        }
    }
    Ok(depth == 0 && quote.is_none())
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

    fn value(&mut self) -> Result<Node, String> {
        self.ws();
        // Tags inside flow collections carry no meaning we need.
        if self.s[self.i..].starts_with(b"!!") {
            while self.i < self.s.len() && !self.s[self.i].is_ascii_whitespace() {
                self.i += 1;
            }
            self.ws();
        }
        match self.s.get(self.i) {
            Some(b'[') => {
                self.i += 1;
                let mut items = Vec::new();
                loop {
                    self.ws();
                    if self.s.get(self.i) == Some(&b']') {
                        self.i += 1;
                        return Ok(Node::Seq(items));
                    }
                    items.push(self.value()?);
                    self.ws();
                    match self.s.get(self.i) {
                        Some(b',') => self.i += 1,
                        Some(b']') => {}
                        _ => return Err(format!("line {}: expected `,` or `]`", self.no)),
                    }
                }
            }
            Some(b'{') => {
                self.i += 1;
                let mut entries: Vec<(String, Node)> = Vec::new();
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
                            while self.i < self.s.len() && self.s[self.i] != b':' {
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
                    let v = self.value()?;
                    if !entries.iter().any(|(k, _)| *k == key) {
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
            Some(&q @ (b'"' | b'\'')) => Ok(Node::string(self.quoted(q)?)),
            Some(_) => {
                let st = self.i;
                while self.i < self.s.len() && !b",]}".contains(&self.s[self.i]) {
                    self.i += 1;
                }
                let t = String::from_utf8_lossy(&self.s[st..self.i])
                    .trim()
                    .to_string();
                Ok(Node::scalar(t))
            }
            None => Err(format!("line {}: expected a value", self.no)),
        }
    }

    /// A quoted string starting at the quote; `"` strings take C escapes.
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

// ---------------------------------------------------------------- XML read

/// Parses FileStorage XML (root `<opencv_storage>`) into its top-level map.
pub(crate) fn parse_xml(text: &str) -> Result<Node, String> {
    let mut x = XmlLexer { s: text, i: 0 };
    struct Open {
        name: String,
        line: usize,
        matrix: bool,
        children: Vec<(String, Node)>,
        text: String,
    }
    let mut stack: Vec<Open> = Vec::new();
    let mut root: Option<Node> = None;
    loop {
        let tok = x.next()?;
        match tok {
            XmlTok::Eof => break,
            XmlTok::Text(t) => match stack.last_mut() {
                Some(o) => o.text.push_str(&t),
                None if t.trim().is_empty() => {}
                None => return Err(format!("line {}: text outside <opencv_storage>", x.line())),
            },
            XmlTok::Start {
                name,
                type_id,
                empty,
            } => {
                if root.is_some() {
                    return Err(format!(
                        "line {}: content after </opencv_storage>",
                        x.line()
                    ));
                }
                if stack.is_empty() && name != "opencv_storage" {
                    return Err(format!(
                        "line {}: root element is <{name}>, expected <opencv_storage>",
                        x.line()
                    ));
                }
                stack.push(Open {
                    name,
                    line: x.line(),
                    matrix: type_id.as_deref() == Some("opencv-matrix"),
                    children: Vec::new(),
                    text: String::new(),
                });
                if empty {
                    close(&mut stack, &mut root)?;
                }
            }
            XmlTok::End(name) => {
                match stack.last() {
                    Some(o) if o.name == name => {}
                    Some(o) => {
                        return Err(format!(
                            "line {}: </{name}> closes <{}> opened at line {}",
                            x.line(),
                            o.name,
                            o.line
                        ))
                    }
                    None => return Err(format!("line {}: stray </{name}>", x.line())),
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
    return root.ok_or_else(|| "no <opencv_storage> element".to_string());

    fn close(stack: &mut Vec<Open>, root: &mut Option<Node>) -> Result<(), String> {
        let o = stack.pop().expect("an open element");
        let node = if o.matrix {
            Node::Mat(mat_from_map(&o.children, o.line).map_err(|e| format!("<{}>: {e}", o.name))?)
        } else if !o.children.is_empty() {
            if o.children.iter().all(|(k, _)| k == "_") {
                Node::Seq(o.children.into_iter().map(|(_, v)| v).collect())
            } else {
                Node::Map(o.children)
            }
        } else {
            let toks = split_xml_text(&o.text, o.line)?;
            if toks.len() == 1 {
                toks.into_iter().next().expect("one token")
            } else if toks.is_empty() {
                Node::scalar("")
            } else {
                Node::Seq(toks)
            }
        };
        match stack.last_mut() {
            Some(parent) => {
                if !parent.children.iter().any(|(k, _)| *k == o.name) || o.name == "_" {
                    parent.children.push((o.name, node));
                }
            }
            None => *root = Some(node),
        }
        Ok(())
    }
}

/// Splits element text into whitespace-separated tokens, `"quoted"` ones kept whole.
fn split_xml_text(t: &str, line: usize) -> Result<Vec<Node>, String> {
    let mut out = Vec::new();
    let mut chars = t.chars().peekable();
    while let Some(&c) = chars.peek() {
        if c.is_whitespace() {
            chars.next();
            continue;
        }
        if c == '"' {
            chars.next();
            let mut s = String::new();
            let mut closed = false;
            while let Some(c) = chars.next() {
                if c == '"' {
                    closed = true;
                    break;
                }
                if c == '\\' {
                    match chars.next() {
                        Some('n') => s.push('\n'),
                        Some(o) => s.push(o),
                        None => break,
                    }
                    continue;
                }
                s.push(c);
            }
            if !closed {
                return Err(format!("line {line}: unterminated string"));
            }
            out.push(Node::string(s));
        } else {
            let mut s = String::new();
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

enum XmlTok {
    Start {
        name: String,
        type_id: Option<String>,
        empty: bool,
    },
    End(String),
    Text(String),
    Eof,
}

struct XmlLexer<'a> {
    s: &'a str,
    i: usize,
}

impl XmlLexer<'_> {
    fn line(&self) -> usize {
        self.s[..self.i].bytes().filter(|&b| b == b'\n').count() + 1
    }

    fn skip_past(&mut self, end: &str, what: &str) -> Result<usize, String> {
        match self.s[self.i..].find(end) {
            Some(k) => {
                let start = self.i;
                self.i += k + end.len();
                Ok(start)
            }
            None => Err(format!("line {}: unterminated {what}", self.line())),
        }
    }

    fn next(&mut self) -> Result<XmlTok, String> {
        loop {
            if self.i >= self.s.len() {
                return Ok(XmlTok::Eof);
            }
            let rest = &self.s[self.i..];
            if !rest.starts_with('<') {
                let k = rest.find('<').unwrap_or(rest.len());
                let raw = &rest[..k];
                let line = self.line();
                self.i += k;
                return Ok(XmlTok::Text(unescape(raw, line)?));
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
                let body = &self.s[start + 9..self.i - 3];
                return Ok(XmlTok::Text(body.to_string()));
            }
            if rest.starts_with("<!") {
                self.skip_past(">", "<! ... > declaration")?;
                continue;
            }
            let line = self.line();
            let Some(k) = find_tag_end(rest) else {
                return Err(format!("line {line}: unterminated tag (truncated file?)"));
            };
            let inner = &rest[1..k];
            self.i += k + 1;
            if let Some(name) = inner.strip_prefix('/') {
                return Ok(XmlTok::End(name.trim().to_string()));
            }
            let (inner, empty) = match inner.strip_suffix('/') {
                Some(i) => (i, true),
                None => (inner, false),
            };
            let name_end = inner
                .find(|c: char| c.is_whitespace())
                .unwrap_or(inner.len());
            let name = inner[..name_end].to_string();
            if name.is_empty()
                || !name
                    .chars()
                    .all(|c| c.is_alphanumeric() || "_-.:".contains(c))
            {
                return Err(format!("line {line}: bad element name `<{name}`"));
            }
            let type_id = parse_attr(&inner[name_end..], "type_id", line)?;
            return Ok(XmlTok::Start {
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
        if name == want {
            return Ok(Some(unescape(&after[1..end], line)?));
        }
        rest = after[end + 1..].trim_start();
    }
    Ok(None)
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

// ---------------------------------------------------------------- writers

/// Writes a top-level map as OpenCV FileStorage YAML.
pub(crate) fn write_yaml(root: &[(String, Node)]) -> String {
    let mut s = String::from("%YAML:1.0\n---\n");
    for (k, v) in root {
        match v {
            Node::Scalar { .. } => s.push_str(&format!("{k}: {}\n", yaml_scalar(v))),
            Node::Seq(items) => {
                let parts: Vec<String> = items.iter().map(yaml_scalar).collect();
                s.push_str(&format!("{k}: [ {} ]\n", parts.join(", ")));
            }
            Node::Mat(m) => {
                s.push_str(&format!(
                    "{k}: !!opencv-matrix\n   rows: {}\n   cols: {}\n   dt: {}\n   data: [ ",
                    m.rows, m.cols, m.dt
                ));
                for (i, v) in m.data.iter().enumerate() {
                    if i > 0 {
                        s.push_str(if i % 4 == 0 { ",\n       " } else { ", " });
                    }
                    s.push_str(&fmt_f64(*v));
                }
                s.push_str(" ]\n");
            }
            Node::Map(entries) => {
                s.push_str(&format!("{k}:\n"));
                for (k2, v2) in entries {
                    s.push_str(&format!("   {k2}: {}\n", yaml_scalar(v2)));
                }
            }
        }
    }
    s
}

fn yaml_scalar(n: &Node) -> String {
    match n {
        Node::Scalar { text, quoted: true } => {
            format!("\"{}\"", text.replace('\\', "\\\\").replace('"', "\\\""))
        }
        Node::Scalar { text, .. } => text.clone(),
        // Nested collections only appear at the top level in what we write.
        _ => String::from("\"\""),
    }
}

/// Writes a top-level map as OpenCV FileStorage XML.
pub(crate) fn write_xml(root: &[(String, Node)]) -> String {
    let mut s = String::from("<?xml version=\"1.0\"?>\n<opencv_storage>\n");
    for (k, v) in root {
        match v {
            Node::Scalar { .. } => s.push_str(&format!("<{k}>{}</{k}>\n", xml_scalar(v))),
            Node::Seq(items) => {
                let parts: Vec<String> = items.iter().map(xml_scalar).collect();
                s.push_str(&format!("<{k}>\n  {}</{k}>\n", parts.join(" ")));
            }
            Node::Mat(m) => {
                s.push_str(&format!(
                    "<{k} type_id=\"opencv-matrix\">\n  <rows>{}</rows>\n  <cols>{}</cols>\n  <dt>{}</dt>\n  <data>\n   ",
                    m.rows, m.cols, m.dt
                ));
                for (i, v) in m.data.iter().enumerate() {
                    s.push_str(if i > 0 && i % 4 == 0 { "\n    " } else { " " });
                    s.push_str(&fmt_f64(*v));
                }
                s.push_str(&format!("</data></{k}>\n"));
            }
            Node::Map(entries) => {
                s.push_str(&format!("<{k}>\n"));
                for (k2, v2) in entries {
                    s.push_str(&format!("  <{k2}>{}</{k2}>\n", xml_scalar(v2)));
                }
                s.push_str(&format!("</{k}>\n"));
            }
        }
    }
    s.push_str("</opencv_storage>\n");
    s
}

fn xml_scalar(n: &Node) -> String {
    let esc = |t: &str| {
        t.replace('&', "&amp;")
            .replace('<', "&lt;")
            .replace('>', "&gt;")
    };
    match n {
        Node::Scalar { text, quoted: true } => {
            format!(
                "\"{}\"",
                esc(text).replace('\\', "\\\\").replace('"', "\\\"")
            )
        }
        Node::Scalar { text, .. } => esc(text),
        _ => String::new(),
    }
}
