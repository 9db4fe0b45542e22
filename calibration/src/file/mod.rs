//! Calibration files: the genscan format (`*.calib.json`), OpenCV
//! FileStorage YAML/XML with any tool's key names (see [`KEY_STYLES`]), and
//! the Bouguet toolbox's `Calib_Results.m`, chosen by the file's extension.
//!
//! Every reader validates what it read (finite numbers, positive focal
//! lengths, sizes > 0, rotations orthonormal with det +1 within 1e-6) and
//! names the file and field in its errors. Writers validate first and write
//! to a temporary file in the target folder that is then renamed into place.

use std::path::{Path, PathBuf};

use crate::{CalibError, Calibration};

mod bouguet;
mod json;
mod keys;
mod opencv;
mod storage;

pub use json::{FORMAT_NAME, FORMAT_VERSION};
pub use keys::{KeyStyle, KEY_STYLES};

/// Which calibration file format a path holds.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FileKind {
    /// genscan's own `*.calib.json` (any `.json`).
    Genscan,
    /// OpenCV FileStorage YAML (`.yml`, `.yaml`).
    OpenCvYaml,
    /// OpenCV FileStorage XML (`.xml`).
    OpenCvXml,
    /// The Camera Calibration Toolbox for Matlab's `Calib_Results.m` or
    /// `Calib_Results_stereo.m` (`.m`).
    Bouguet,
}

/// The extensions [`FileKind::from_path`] knows, lower case.
pub const CALIBRATION_EXTENSIONS: &[&str] = &["json", "yml", "yaml", "xml", "m"];

impl FileKind {
    /// The kind a file name implies, by extension (case-insensitive).
    pub fn from_path(path: &Path) -> Result<Self, CalibError> {
        let ext = path
            .extension()
            .and_then(|e| e.to_str())
            .map(|e| e.to_ascii_lowercase());
        match ext.as_deref() {
            Some("json") => Ok(Self::Genscan),
            Some("yml") | Some("yaml") => Ok(Self::OpenCvYaml),
            Some("xml") => Ok(Self::OpenCvXml),
            Some("m") => Ok(Self::Bouguet),
            _ => Err(CalibError::UnknownFileType {
                path: path.to_path_buf(),
            }),
        }
    }
}

/// What an import may fill in when the file does not carry it (OpenCV files
/// often lack image sizes; a projector's size is almost never stored).
/// Sizes found in the file take precedence.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct ImportOptions {
    /// Camera image size (width, height).
    pub image_size: Option<(u32, u32)>,
    /// Projector image size (width, height).
    pub projector_size: Option<(u32, u32)>,
}

/// Reads and validates a calibration file; the format follows the extension
/// (`.json`/`.calib.json` genscan, `.yml`/`.yaml`/`.xml` OpenCV FileStorage,
/// `.m` Bouguet toolbox).
pub fn read_calibration(path: &Path) -> Result<Calibration, CalibError> {
    read_calibration_with(path, &ImportOptions::default())
}

/// [`read_calibration`] with sizes to use where the file lacks them.
pub fn read_calibration_with(
    path: &Path,
    options: &ImportOptions,
) -> Result<Calibration, CalibError> {
    let kind = FileKind::from_path(path)?;
    let bytes = std::fs::read(path).map_err(|source| CalibError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    let text = String::from_utf8(bytes).map_err(|e| CalibError::Parse {
        path: path.to_path_buf(),
        format: kind_name(kind),
        message: format!("not UTF-8 text ({e})"),
    })?;
    parse_calibration(&text, kind, path, options)
}

/// Parses calibration text of a known kind; `path` only names the source in
/// errors.
pub fn parse_calibration(
    text: &str,
    kind: FileKind,
    path: &Path,
    options: &ImportOptions,
) -> Result<Calibration, CalibError> {
    let calib = match kind {
        FileKind::Genscan => json::parse(text, path)?,
        FileKind::OpenCvYaml => {
            let doc = storage::parse_yaml(text).map_err(|e| parse_err(path, kind, e))?;
            opencv::from_storage(&doc, path, options)?
        }
        FileKind::OpenCvXml => {
            let doc = storage::parse_xml(text).map_err(|e| parse_err(path, kind, e))?;
            opencv::from_storage(&doc, path, options)?
        }
        FileKind::Bouguet => bouguet::parse(text, path, options)?,
    };
    calib.validate().map_err(|e| CalibError::InFile {
        path: path.to_path_buf(),
        source: Box::new(e),
    })?;
    Ok(calib)
}

/// Serialises a calibration in the given format (validating it first).
pub fn calibration_to_string(calib: &Calibration, kind: FileKind) -> Result<String, CalibError> {
    calibration_to_string_styled(calib, kind, None)
}

/// [`calibration_to_string`] with OpenCV keys in a tool's style (`None`:
/// genscan's own; ignored for the other formats).
pub fn calibration_to_string_styled(
    calib: &Calibration,
    kind: FileKind,
    style: Option<&KeyStyle>,
) -> Result<String, CalibError> {
    calib.validate()?;
    Ok(match kind {
        FileKind::Genscan => json::to_string(calib),
        FileKind::OpenCvYaml => storage::write_yaml(&opencv::to_storage(calib, style)),
        FileKind::OpenCvXml => storage::write_xml(&opencv::to_storage(calib, style)),
        FileKind::Bouguet => {
            // The toolbox's kc holds the five Brown–Conrady terms only.
            let cams = std::iter::once(&calib.camera)
                .chain(calib.projector.as_ref().map(|p| &p.intrinsics));
            for c in cams {
                if c.distortion.model != crate::DistortionModel::BrownConrady {
                    return Err(CalibError::InvalidModel {
                        what: "Bouguet export".into(),
                        message: format!(
                            "the toolbox's kc has only k1 k2 p1 p2 k3; this camera has the {} model: write .calib.json, .yml or .xml instead",
                            c.distortion.model.name()
                        ),
                    });
                }
            }
            bouguet::to_string(calib)
        }
    })
}

/// Writes a calibration file, format by extension, atomically (temporary
/// file in the same folder, then rename). The calibration is validated first
/// so an invalid rig is never written.
pub fn write_calibration(path: &Path, calib: &Calibration) -> Result<(), CalibError> {
    write_calibration_styled(path, calib, None)
}

/// [`write_calibration`] with OpenCV keys in a tool's style.
pub fn write_calibration_styled(
    path: &Path,
    calib: &Calibration,
    style: Option<&KeyStyle>,
) -> Result<(), CalibError> {
    let kind = FileKind::from_path(path)?;
    let text =
        calibration_to_string_styled(calib, kind, style).map_err(|e| CalibError::InFile {
            path: path.to_path_buf(),
            source: Box::new(e),
        })?;
    write_atomic(path, text.as_bytes())
}

/// Writes bytes to `path` through a temporary file in the same folder.
pub(crate) fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), CalibError> {
    use std::io::Write;
    genscan_acquire::write_atomic_with(path, |w| w.write_all(bytes)).map_err(|source| {
        CalibError::Io {
            path: path.to_path_buf(),
            source,
        }
    })
}

fn kind_name(kind: FileKind) -> &'static str {
    match kind {
        FileKind::Genscan => "genscan calibration JSON",
        FileKind::OpenCvYaml => "OpenCV FileStorage YAML",
        FileKind::OpenCvXml => "OpenCV FileStorage XML",
        FileKind::Bouguet => "Bouguet toolbox Calib_Results.m",
    }
}

fn parse_err(path: &Path, kind: FileKind, message: String) -> CalibError {
    CalibError::Parse {
        path: PathBuf::from(path),
        format: kind_name(kind),
        message,
    }
}

#[cfg(test)]
mod tests;

#[cfg(test)]
mod tool_tests;
