//! The genscan calibration file: JSON with a `format` name and `version`.
//!
//! ```json
//! { "format": "genscan-calibration", "version": 1, "unit": "mm",
//!   "camera": { "width": 640, "height": 480, "fx": 800.0, ... } }
//! ```

use std::path::Path;

use serde::Serialize;

use crate::{CalibError, Calibration};

/// The `format` value of a genscan calibration file.
pub const FORMAT_NAME: &str = "genscan-calibration";
/// The `version` this build reads and writes.
pub const FORMAT_VERSION: u64 = 1;

/// Top-level keys a version-1 file may hold; anything else is a typo worth
/// reporting rather than silently ignoring.
const KNOWN_KEYS: [&str; 9] = [
    "format",
    "version",
    "unit",
    "camera",
    "projector",
    "lamp",
    "planes",
    "views",
    "rms",
];

#[derive(Serialize)]
struct FileOut<'a> {
    format: &'static str,
    version: u64,
    #[serde(flatten)]
    calib: &'a Calibration,
}

pub(super) fn to_string(calib: &Calibration) -> String {
    let out = FileOut {
        format: FORMAT_NAME,
        version: FORMAT_VERSION,
        calib,
    };
    // Serialising plain structs of finite numbers cannot fail.
    let mut s = serde_json::to_string_pretty(&out).expect("calibration serialises");
    s.push('\n');
    s
}

pub(super) fn parse(text: &str, path: &Path) -> Result<Calibration, CalibError> {
    let value: serde_json::Value = serde_json::from_str(text).map_err(|e| {
        // serde_json's message carries line and column; quote the line too so
        // the user sees which field it is (e.g. `"fx": NaN,`).
        let line = text
            .lines()
            .nth(e.line().saturating_sub(1))
            .map(str::trim)
            .filter(|l| !l.is_empty());
        CalibError::Parse {
            path: path.to_path_buf(),
            format: "genscan calibration JSON",
            message: match line {
                Some(l) => format!("{e} (in `{}`)", truncate(l, 80)),
                None => e.to_string(),
            },
        }
    })?;
    let serde_json::Value::Object(mut obj) = value else {
        return Err(CalibError::Parse {
            path: path.to_path_buf(),
            format: "genscan calibration JSON",
            message: "the top level must be an object".into(),
        });
    };
    let missing = |field: &str| CalibError::MissingField {
        path: path.to_path_buf(),
        field: field.into(),
    };
    let expected = format!("format `{FORMAT_NAME}` version {FORMAT_VERSION}");
    match obj.remove("format") {
        None => return Err(missing("format")),
        Some(serde_json::Value::String(f)) if f == FORMAT_NAME => {}
        Some(other) => {
            return Err(CalibError::UnsupportedVersion {
                path: path.to_path_buf(),
                expected,
                found: format!("format {other}"),
            })
        }
    }
    match obj.remove("version") {
        None => return Err(missing("version")),
        Some(v) if v.as_u64() == Some(FORMAT_VERSION) => {}
        Some(other) => {
            return Err(CalibError::UnsupportedVersion {
                path: path.to_path_buf(),
                expected,
                found: format!("version {other}"),
            })
        }
    }
    if let Some(k) = obj.keys().find(|k| !KNOWN_KEYS.contains(&k.as_str())) {
        return Err(CalibError::Field {
            path: path.to_path_buf(),
            field: k.clone(),
            message: format!("unknown field (known: {})", KNOWN_KEYS.join(", ")),
        });
    }
    let value = serde_json::Value::Object(obj);
    serde_path_to_error::deserialize::<_, Calibration>(value).map_err(|e| {
        let at = e.path().to_string();
        let inner = e.into_inner().to_string();
        // serde reports a missing field as "missing field `x`" at its parent.
        if let Some(name) = inner
            .strip_prefix("missing field `")
            .and_then(|r| r.strip_suffix('`'))
        {
            let field = if at == "." || at.is_empty() {
                name.to_string()
            } else {
                format!("{at}.{name}")
            };
            return missing(&field);
        }
        CalibError::Field {
            path: path.to_path_buf(),
            field: at,
            message: inner,
        }
    })
}

fn truncate(s: &str, n: usize) -> String {
    if s.chars().count() <= n {
        s.to_string()
    } else {
        let t: String = s.chars().take(n).collect();
        format!("{t}…")
    }
}
