//! The Camera Calibration Toolbox for Matlab (J.-Y. Bouguet): the
//! `Calib_Results.m` and `Calib_Results_stereo.m` scripts it saves.
//!
//! Single camera: `fc = [fx ; fy]`, `cc = [cx ; cy]`, `alpha_c` (skew as a
//! fraction of fx: K[0][1] = alpha_c·fc(1)), `kc = [k1 ; k2 ; p1 ; p2 ; k3]`
//! (OpenCV's order), `nx`, `ny`. The toolbox puts pixel (0, 0) at the centre
//! of the top-left pixel, as OpenCV and genscan do, so no shift is needed.
//!
//! Stereo: the same names with `_left` and `_right`, and `om` (Rodrigues) /
//! `R`, `T` with X_right = R·X_left + T. genscan reads the left camera as
//! the camera and the right one as the projector, so R, T are exactly
//! `Projector::pose` (`T_proj_cam`). The toolbox stores one image size for
//! both; a projector's own size comes from `nx_right`/`ny_right` (genscan
//! writes them) or `--projector-size`, else it is taken to be `nx`×`ny`.
//!
//! Each statement is `name = value;` on one line; values are numbers or
//! `[ … ]` matrices (`;` separates rows). Other statements (expressions,
//! strings) are skipped: only the names above are read, and the per-view
//! board poses `omc_k` (Rodrigues) / `Tc_k` (X_cam = R·X_board + T, genscan's
//! `T_cam_board`) for k = 1…`n_ima`, as views named `Image_k`; a view the
//! toolbox left inactive (NaN pose) is skipped. The toolbox keeps no
//! per-view error, so these views have none.

use std::collections::HashMap;
use std::fmt::Write as _;
use std::path::Path;

use nalgebra::{Matrix3, Rotation3, Vector3};

use super::ImportOptions;
use crate::{CalibError, Calibration, CalibrationView, Camera, Distortion, Pose, Projector};

/// The numeric assignments of a Matlab script, by name.
struct Script<'a> {
    vars: HashMap<String, Vec<f64>>,
    path: &'a Path,
}

fn parse_script<'a>(text: &str, path: &'a Path) -> Script<'a> {
    let mut vars = HashMap::new();
    for line in text.lines() {
        let code = line.split('%').next().unwrap_or("");
        let Some((name, value)) = code.split_once('=') else {
            continue;
        };
        let name = name.trim();
        if name.is_empty() || !name.chars().all(|c| c.is_alphanumeric() || c == '_') {
            continue;
        }
        let value = value.trim().trim_end_matches(';').trim();
        let inner = value
            .strip_prefix('[')
            .and_then(|v| v.strip_suffix(']'))
            .unwrap_or(value);
        let nums: Option<Vec<f64>> = inner
            .split(|c: char| c.is_whitespace() || c == ';' || c == ',')
            .filter(|t| !t.is_empty())
            .map(|t| t.parse::<f64>().ok())
            .collect();
        if let Some(nums) = nums.filter(|n| !n.is_empty()) {
            vars.entry(name.to_string()).or_insert(nums);
        }
    }
    Script { vars, path }
}

impl Script<'_> {
    fn get(&self, name: &str, len: usize) -> Result<Option<&[f64]>, CalibError> {
        match self.vars.get(name) {
            None => Ok(None),
            Some(v) if v.len() == len => Ok(Some(v)),
            Some(v) => Err(CalibError::Field {
                path: self.path.to_path_buf(),
                field: name.to_string(),
                message: format!("expected {len} numbers, found {}", v.len()),
            }),
        }
    }

    fn need(&self, name: &str, len: usize) -> Result<&[f64], CalibError> {
        self.get(name, len)?
            .ok_or_else(|| CalibError::MissingField {
                path: self.path.to_path_buf(),
                field: name.to_string(),
            })
    }

    fn size(&self, v: f64, name: &str) -> Result<u32, CalibError> {
        if v.is_finite() && v >= 1.0 && v.fract() == 0.0 && v <= u32::MAX as f64 {
            Ok(v as u32)
        } else {
            Err(CalibError::Field {
                path: self.path.to_path_buf(),
                field: name.to_string(),
                message: format!("expected a positive whole number of pixels, found {v}"),
            })
        }
    }

    /// The camera whose names end in `suffix` (`""`, `"_left"`, `"_right"`).
    fn camera(&self, suffix: &str, size: (u32, u32)) -> Result<Camera, CalibError> {
        let fc = self.need(&format!("fc{suffix}"), 2)?;
        let cc = self.need(&format!("cc{suffix}"), 2)?;
        let alpha = self
            .get(&format!("alpha_c{suffix}"), 1)?
            .map_or(0.0, |a| a[0]);
        let kname = format!("kc{suffix}");
        let kc = match self.vars.get(&kname) {
            None => vec![0.0; 5],
            Some(k) if k.len() == 4 || k.len() == 5 => k.clone(),
            Some(k) => {
                return Err(CalibError::Field {
                    path: self.path.to_path_buf(),
                    field: kname,
                    message: format!("expected 4 or 5 coefficients, found {}", k.len()),
                })
            }
        };
        let mut c = Camera::new(size.0, size.1, fc[0], fc[1], cc[0], cc[1])
            .with_distortion(Distortion::from_slice(&kc));
        c.skew = alpha * fc[0];
        Ok(c)
    }

    /// The per-view board poses `omc_k`, `Tc_k`, k = 1…`n_ima`.
    fn views(&self) -> Result<Vec<CalibrationView>, CalibError> {
        let n = match self.get("n_ima", 1)? {
            Some(n) => self.size(n[0], "n_ima")?,
            None => return Ok(Vec::new()),
        };
        let mut views = Vec::new();
        for k in 1..=n {
            let (Some(om), Some(t)) = (
                self.get(&format!("omc_{k}"), 3)?,
                self.get(&format!("Tc_{k}"), 3)?,
            ) else {
                continue;
            };
            if om.iter().chain(t).any(|v| !v.is_finite()) {
                continue;
            }
            views.push(CalibrationView {
                name: format!("Image_{k}"),
                pose: Pose::new(
                    *Rotation3::new(Vector3::from_column_slice(om)).matrix(),
                    Vector3::from_column_slice(t),
                ),
                rms: None,
            });
        }
        Ok(views)
    }

    fn image_size(&self, options: &ImportOptions) -> Result<(u32, u32), CalibError> {
        match (self.get("nx", 1)?, self.get("ny", 1)?) {
            (Some(w), Some(h)) => Ok((self.size(w[0], "nx")?, self.size(h[0], "ny")?)),
            _ => options.image_size.ok_or_else(|| CalibError::MissingField {
                path: self.path.to_path_buf(),
                field: "nx/ny (the file has no image size: pass --image-size WxH)".into(),
            }),
        }
    }
}

/// Reads `Calib_Results.m` or `Calib_Results_stereo.m` text.
pub(super) fn parse(
    text: &str,
    path: &Path,
    options: &ImportOptions,
) -> Result<Calibration, CalibError> {
    let s = parse_script(text, path);
    let size = s.image_size(options)?;
    if !s.vars.contains_key("fc_left") {
        let mut calib = Calibration::new(s.camera("", size)?);
        calib.views = s.views()?;
        return Ok(calib);
    }
    let mut calib = Calibration::new(s.camera("_left", size)?);
    let psize = match (s.get("nx_right", 1)?, s.get("ny_right", 1)?) {
        (Some(w), Some(h)) => (s.size(w[0], "nx_right")?, s.size(h[0], "ny_right")?),
        _ => options.projector_size.unwrap_or(size),
    };
    let rotation = match s.get("R", 9)? {
        // Matlab literals are row by row.
        Some(r) => Matrix3::from_row_slice(r),
        None => *Rotation3::new(Vector3::from_column_slice(s.need("om", 3)?)).matrix(),
    };
    let t = s.need("T", 3)?;
    calib.projector = Some(Projector {
        intrinsics: s.camera("_right", psize)?,
        pose: Pose::new(rotation, Vector3::from_column_slice(t)),
    });
    Ok(calib)
}

fn col(v: &[f64]) -> String {
    let parts: Vec<String> = v.iter().map(|x| format!("{x:e}")).collect();
    format!("[ {} ]", parts.join(" ; "))
}

fn write_camera(s: &mut String, c: &Camera, suffix: &str, what: &str) {
    let _ = writeln!(
        s,
        "%-- Focal length{what}:\nfc{suffix} = {};",
        col(&[c.fx, c.fy])
    );
    let _ = writeln!(
        s,
        "%-- Principal point{what}:\ncc{suffix} = {};",
        col(&[c.cx, c.cy])
    );
    let _ = writeln!(
        s,
        "%-- Skew coefficient{what}:\nalpha_c{suffix} = {:e};",
        c.skew / c.fx
    );
    let _ = writeln!(
        s,
        "%-- Distortion coefficients{what}:\nkc{suffix} = {};\n",
        col(&c.distortion.as_array())
    );
}

/// Writes `Calib_Results.m` (camera only) or, with a projector,
/// `Calib_Results_stereo.m` (camera left, projector right) text. The
/// projector's own size, which the toolbox cannot hold, is written as
/// `nx_right`/`ny_right` (Matlab ignores them; genscan reads them back).
pub(super) fn to_string(calib: &Calibration) -> String {
    let c = &calib.camera;
    let mut s = String::from(
        "% Intrinsic camera parameters (Camera Calibration Toolbox for Matlab layout), written by genscan\n\n",
    );
    match &calib.projector {
        None => write_camera(&mut s, c, "", ""),
        Some(p) => {
            write_camera(&mut s, c, "_left", " (left camera)");
            write_camera(
                &mut s,
                &p.intrinsics,
                "_right",
                " (right camera: the projector)",
            );
            let r = &p.pose.rotation;
            let om = Rotation3::from_matrix_unchecked(*r).scaled_axis();
            let _ = writeln!(
                s,
                "%-- Extrinsic parameters (position of right camera wrt left camera):\n%-- Rotation vector:\nom = {};",
                col(om.as_slice())
            );
            let rows: Vec<String> = (0..3)
                .map(|i| format!("{:e} {:e} {:e}", r[(i, 0)], r[(i, 1)], r[(i, 2)]))
                .collect();
            let _ = writeln!(s, "R = [ {} ];", rows.join(" ; "));
            let _ = writeln!(
                s,
                "%-- Translation vector:\nT = {};\n",
                col(p.pose.translation.as_slice())
            );
            let _ = writeln!(
                s,
                "nx_right = {};\nny_right = {};",
                p.intrinsics.width, p.intrinsics.height
            );
        }
    }
    let _ = writeln!(s, "%-- Image size:\nnx = {};\nny = {};", c.width, c.height);
    if calib.projector.is_none() && !calib.views.is_empty() {
        write_views(&mut s, &calib.views);
    }
    s
}

/// The views as the toolbox's `n_ima`, `omc_k`, `Tc_k` (k from 1, in order;
/// their names are not kept).
fn write_views(s: &mut String, views: &[CalibrationView]) {
    let _ = writeln!(
        s,
        "\n%-- The rotation (omc_kk) and the translation (Tc_kk) vectors for every calibration image\nn_ima = {};",
        views.len()
    );
    for (k, v) in views.iter().enumerate() {
        let om = Rotation3::from_matrix_unchecked(v.pose.rotation).scaled_axis();
        let _ = writeln!(
            s,
            "omc_{n} = {};\nTc_{n}  = {};",
            col(om.as_slice()),
            col(v.pose.translation.as_slice()),
            n = k + 1
        );
    }
}
