//! Mapping between OpenCV FileStorage documents and [`Calibration`].
//!
//! Read: any tool's key names from the table in `keys.rs` (OpenCV's
//! samples and tutorial, stereo_calib's M1 D1 M2 D2 R T, scan3d-capture,
//! procam files, kamino410's procam-calibration — including its misspelt
//! `roration`), matched ignoring case and underscores. In every one of them
//! R and T map camera to projector coordinates, X_p = R·X_c + T (as
//! `cv::stereoCalibrate` returns them with the camera first), which is
//! exactly our `Projector::pose` (`T_proj_cam`).
//!
//! Write: one tool's key names (genscan's own by default), plus genscan
//! extras OpenCV ignores (`unit`, sizes the tool has no key for,
//! `lamp_position`, `plane_names` + `planes`). Per-view poses are not
//! exported.

use std::path::Path;

use nalgebra::{Matrix3, Point3, Rotation3, Vector3};

use super::keys::{aliases, norm, Field, KeyStyle};
use super::storage::{parse_f64, Mat, Node};
use super::ImportOptions;
use crate::{
    CalibError, Calibration, Camera, Distortion, DistortionModel, Lamp, Plane, Pose, Projector,
    ReferencePlane,
};

struct Doc<'a> {
    entries: &'a [(String, Node)],
    /// The entries' keys, normalised once.
    normed: Vec<String>,
    path: &'a Path,
}

impl<'a> Doc<'a> {
    /// The first entry whose normalised key is one of `names`, with its
    /// spelling in the file.
    fn find(&self, names: &[&str]) -> Option<(&'a str, &'a Node)> {
        for want in names {
            if let Some(i) = self.normed.iter().position(|k| k == want) {
                let (k, v) = &self.entries[i];
                return Some((k.as_str(), v));
            }
        }
        None
    }

    /// The first entry holding `field` under any tool's name.
    fn field(&self, field: Field) -> Option<(&'a str, &'a Node)> {
        let names = aliases(field);
        let names: Vec<&str> = names.iter().map(String::as_str).collect();
        self.find(&names)
    }

    fn bad(&self, field: &str, message: impl Into<String>) -> CalibError {
        CalibError::Field {
            path: self.path.to_path_buf(),
            field: field.to_string(),
            message: message.into(),
        }
    }

    fn missing(&self, field: &str) -> CalibError {
        CalibError::MissingField {
            path: self.path.to_path_buf(),
            field: field.to_string(),
        }
    }

    /// The numbers of a matrix, sequence or scalar.
    fn numbers(&self, key: &str, node: &Node) -> Result<Vec<f64>, CalibError> {
        match node {
            Node::Mat(m) => Ok(m.data.clone()),
            Node::Seq(items) => items.iter().map(|n| self.number(key, n)).collect(),
            Node::Scalar { .. } => Ok(vec![self.number(key, node)?]),
            Node::Map(_) => Err(self.bad(key, "expected a matrix or numbers, found a map")),
            Node::Binary(_) => {
                Err(self.bad(key, "expected a matrix or numbers, found base64 data"))
            }
        }
    }

    fn number(&self, key: &str, node: &Node) -> Result<f64, CalibError> {
        match node {
            Node::Scalar {
                text,
                quoted: false,
            } => parse_f64(text).ok_or_else(|| self.bad(key, format!("`{text}` is not a number"))),
            Node::Scalar { text, .. } => Err(self.bad(
                key,
                format!("expected a number, found the string \"{text}\""),
            )),
            _ => Err(self.bad(key, "expected a single number")),
        }
    }

    fn size_value(&self, key: &str, node: &Node) -> Result<u32, CalibError> {
        let v = self.number(key, node)?;
        if !(v.is_finite() && v >= 1.0 && v.fract() == 0.0 && v <= u32::MAX as f64) {
            return Err(self.bad(
                key,
                format!("expected a positive whole number of pixels, found {v}"),
            ));
        }
        Ok(v as u32)
    }

    /// Width and height from separate width/height keys, a `[w, h]` size,
    /// or a numpy-style `[h, w]` shape.
    fn size(&self, fields: [Field; 4]) -> Result<Option<(u32, u32)>, CalibError> {
        let [width, height, size, shape] = fields;
        if let (Some((kw, w)), Some((kh, h))) = (self.field(width), self.field(height)) {
            return Ok(Some((self.size_value(kw, w)?, self.size_value(kh, h)?)));
        }
        for (field, swap) in [(size, false), (shape, true)] {
            if let Some((k, n)) = self.field(field) {
                let v = self.numbers(k, n)?;
                if v.len() != 2 {
                    return Err(self.bad(k, format!("expected 2 numbers, found {}", v.len())));
                }
                let as_px = |x: f64| {
                    if x.is_finite() && x >= 1.0 && x.fract() == 0.0 && x <= u32::MAX as f64 {
                        Ok(x as u32)
                    } else {
                        Err(self.bad(k, format!("expected positive whole pixels, found {x}")))
                    }
                };
                let (a, b) = (as_px(v[0])?, as_px(v[1])?);
                return Ok(Some(if swap { (b, a) } else { (a, b) }));
            }
        }
        Ok(None)
    }

    fn intrinsics(&self, key: &str, node: &Node) -> Result<[f64; 4 + 1], CalibError> {
        let v = self.numbers(key, node)?;
        if v.len() != 9 {
            return Err(self.bad(
                key,
                format!("expected a 3×3 camera matrix, found {} values", v.len()),
            ));
        }
        for (i, name) in [(3, "K[1][0]"), (6, "K[2][0]"), (7, "K[2][1]")] {
            if v[i] != 0.0 {
                return Err(self.bad(key, format!("{name} must be 0, found {}", v[i])));
            }
        }
        if v[8] != 1.0 {
            return Err(self.bad(key, format!("K[2][2] must be 1, found {}", v[8])));
        }
        // fx, fy, cx, cy, skew
        Ok([v[0], v[4], v[2], v[5], v[1]])
    }

    /// The distortion under `key`, of the model named under `model_field`
    /// when the file names one.
    fn distortion(
        &self,
        key: &str,
        node: &Node,
        model_field: Field,
    ) -> Result<Distortion, CalibError> {
        let v = self.numbers(key, node)?;
        let named = match self.field(model_field) {
            Some((mk, mn)) => Some(self.model(mk, mn)?),
            None => None,
        };
        if named == Some(DistortionModel::Fisheye) {
            if v.len() != 4 {
                return Err(self.bad(
                    key,
                    format!(
                        "the fisheye model has 4 coefficients (k1 k2 k3 k4), found {}",
                        v.len()
                    ),
                ));
            }
            return Ok(Distortion::from_coefficients(DistortionModel::Fisheye, &v));
        }
        if ![4, 5, 8, 12, 14].contains(&v.len()) {
            return Err(self.bad(
                key,
                format!(
                    "expected 4, 5, 8, 12 or 14 distortion coefficients, found {}",
                    v.len()
                ),
            ));
        }
        // The thin-prism and tilt terms are in none of our models: refuse
        // rather than silently drop them.
        if let Some((i, c)) = v.iter().enumerate().skip(8).find(|(_, c)| **c != 0.0) {
            return Err(self.bad(
                key,
                format!(
                    "coefficient {} = {c} is non-zero: a thin-prism or tilt term, but genscan models only k1 k2 p1 p2 k3 (and k4 k5 k6 of the rational model)",
                    i + 1
                ),
            ));
        }
        let rational_terms = v.iter().skip(5).take(3).any(|c| *c != 0.0);
        let model = match named {
            Some(m) => m,
            None if rational_terms => DistortionModel::Rational,
            None => DistortionModel::BrownConrady,
        };
        if model == DistortionModel::BrownConrady && rational_terms {
            return Err(self.bad(
                key,
                "k4 k5 k6 are non-zero but the file names the Brown–Conrady model (plumb_bob); name it rational_polynomial",
            ));
        }
        Ok(Distortion::from_coefficients(model, &v))
    }

    /// A lens model name: ours (brown-conrady, rational, fisheye) or ROS's
    /// (plumb_bob, rational_polynomial, equidistant).
    fn model(&self, key: &str, node: &Node) -> Result<DistortionModel, CalibError> {
        let text = match node {
            Node::Scalar { text, .. } => text.trim().trim_matches('"').to_ascii_lowercase(),
            _ => String::new(),
        };
        let model = match text.as_str() {
            "plumb_bob" => Some(DistortionModel::BrownConrady),
            "rational_polynomial" => Some(DistortionModel::Rational),
            "equidistant" => Some(DistortionModel::Fisheye),
            t => DistortionModel::from_name(t),
        };
        model.ok_or_else(|| {
            self.bad(
                key,
                format!(
                    "unknown lens model `{text}`; expected brown-conrady, rational or fisheye (or ROS's plumb_bob, rational_polynomial, equidistant)"
                ),
            )
        })
    }
}

fn camera_from(k: [f64; 5], d: Distortion, size: (u32, u32)) -> Camera {
    let mut c = Camera::new(size.0, size.1, k[0], k[1], k[2], k[3]).with_distortion(d);
    c.skew = k[4];
    c
}

pub(super) fn from_storage(
    root: &Node,
    path: &Path,
    options: &ImportOptions,
) -> Result<Calibration, CalibError> {
    let Node::Map(entries) = root else {
        return Err(CalibError::Parse {
            path: path.to_path_buf(),
            format: "OpenCV FileStorage",
            message: "the top level must be a map".into(),
        });
    };
    let doc = Doc {
        entries,
        normed: entries.iter().map(|(k, _)| norm(k)).collect(),
        path,
    };

    let (kk, kn) = doc.field(Field::CameraMatrix).ok_or_else(|| {
        doc.missing("camera_matrix (or cam_int, cam_K, M1, K; see `genscan calib convert --help`)")
    })?;
    let k = doc.intrinsics(kk, kn)?;
    let dist = match doc.field(Field::CameraDistortion) {
        Some((dk, dn)) => doc.distortion(dk, dn, Field::CameraDistortionModel)?,
        None => return Err(doc.missing("distortion_coefficients (or cam_dist, cam_kc, D1, D)")),
    };
    let size = doc
        .size([
            Field::CameraWidth,
            Field::CameraHeight,
            Field::CameraSize,
            Field::CameraShape,
        ])?
        .or(options.image_size)
        .ok_or_else(|| {
            doc.missing("image_width/image_height (the file has no camera image size: pass --image-size WxH)")
        })?;
    let mut calib = Calibration::new(camera_from(k, dist, size));

    if let Some((uk, un)) = doc.find(&["unit"]) {
        match un {
            Node::Scalar { text, .. } if !text.trim().is_empty() => {
                calib.unit = text.trim().to_string()
            }
            _ => return Err(doc.bad(uk, "expected a unit name such as \"mm\"")),
        }
    }
    if let Some((rk, rn)) = doc.field(Field::Rms) {
        calib.rms = Some(doc.number(rk, rn)?);
    }

    let proj_k = doc.field(Field::ProjectorMatrix);
    let rot = doc.field(Field::Rotation);
    let trans = doc.field(Field::Translation);
    if let Some((pk, pn)) = proj_k {
        let pk = doc.intrinsics(pk, pn)?;
        let pd = match doc.field(Field::ProjectorDistortion) {
            Some((dk, dn)) => doc.distortion(dk, dn, Field::ProjectorDistortionModel)?,
            None => return Err(doc.missing("proj_dist (or proj_kc, pro_kc, D2)")),
        };
        let psize = doc
            .size([
                Field::ProjectorWidth,
                Field::ProjectorHeight,
                Field::ProjectorSize,
                Field::ProjectorShape,
            ])?
            .or(options.projector_size)
            .ok_or_else(|| {
                doc.missing("projector_width/projector_height (the file has no projector size: pass --projector-size WxH)")
            })?;
        let (rk, rn) = rot.ok_or_else(|| doc.missing("rotation (or R, roration)"))?;
        let (tk, tn) = trans.ok_or_else(|| doc.missing("translation (or T)"))?;
        let r = doc.numbers(rk, rn)?;
        let rotation = match r.len() {
            9 => Matrix3::from_row_slice(&r),
            // A Rodrigues vector, as cv::stereoCalibrate users often store.
            3 => *Rotation3::new(Vector3::new(r[0], r[1], r[2])).matrix(),
            n => {
                return Err(doc.bad(
                    rk,
                    format!("expected a 3×3 matrix or a 3-vector, found {n} values"),
                ))
            }
        };
        let t = doc.numbers(tk, tn)?;
        if t.len() != 3 {
            return Err(doc.bad(tk, format!("expected 3 values, found {}", t.len())));
        }
        let pose = Pose::new(rotation, Vector3::new(t[0], t[1], t[2]));
        if !pose.rotation.iter().all(|v| v.is_finite()) || !pose.is_rigid(1e-6) {
            let (e, d) = pose.orthonormality();
            return Err(doc.bad(
                rk,
                format!("rotation is not orthonormal with det +1 within 1e-6 (|RᵀR − I| = {e:.2e}, det = {d:.6})"),
            ));
        }
        calib.projector = Some(Projector {
            intrinsics: camera_from(pk, pd, psize),
            pose,
        });
    }

    if let Some((lk, ln)) = doc.find(&["lampposition"]) {
        let v = doc.numbers(lk, ln)?;
        if v.len() != 3 {
            return Err(doc.bad(lk, format!("expected 3 values, found {}", v.len())));
        }
        let std = match doc.find(&["lampstd"]) {
            Some((sk, sn)) => {
                let s = doc.numbers(sk, sn)?;
                if s.len() != 3 {
                    return Err(doc.bad(sk, format!("expected 3 values, found {}", s.len())));
                }
                Some(Vector3::new(s[0], s[1], s[2]))
            }
            None => None,
        };
        calib.lamp = Some(Lamp {
            position: Point3::new(v[0], v[1], v[2]),
            std,
        });
    }

    if let Some((pk, pn)) = doc.find(&["planes"]) {
        let v = doc.numbers(pk, pn)?;
        let names: Vec<String> = match doc.find(&["planenames"]) {
            Some((_, Node::Seq(items))) => items
                .iter()
                .map(|n| match n {
                    Node::Scalar { text, .. } => text.clone(),
                    _ => String::new(),
                })
                .collect(),
            Some((_, Node::Scalar { text, .. })) => vec![text.clone()],
            _ => Vec::new(),
        };
        if v.len() % 4 != 0 || v.len() / 4 != names.len() {
            return Err(doc.bad(
                pk,
                format!(
                    "expected 4 numbers (nx ny nz d) per name in plane_names ({} names), found {}",
                    names.len(),
                    v.len()
                ),
            ));
        }
        for (i, name) in names.into_iter().enumerate() {
            let c = &v[4 * i..4 * i + 4];
            calib.planes.push(ReferencePlane {
                name,
                plane: Plane {
                    normal: Vector3::new(c[0], c[1], c[2]),
                    offset: c[3],
                },
            });
        }
    }
    Ok(calib)
}

fn mat(rows: usize, cols: usize, data: Vec<f64>) -> Node {
    Node::Mat(Mat {
        rows,
        cols,
        dt: "d".into(),
        data,
    })
}

fn k_node(c: &Camera) -> Node {
    mat(
        3,
        3,
        vec![c.fx, c.skew, c.cx, 0.0, c.fy, c.cy, 0.0, 0.0, 1.0],
    )
}

/// OpenCV's distortion vector of the camera's model (5, 8 or 4 numbers).
fn d_node(c: &Camera) -> Node {
    let d = c.distortion.coefficients();
    mat(1, d.len(), d)
}

/// The model's name where it is not OpenCV's default (which files without
/// the key mean).
fn model_node(c: &Camera) -> Option<Node> {
    (c.distortion.model != DistortionModel::BrownConrady)
        .then(|| Node::string(c.distortion.model.name().to_string()))
}

/// The document for a calibration, keys in `style` (`None`: genscan's own,
/// OpenCV's sample names for a camera alone).
pub(super) fn to_storage(calib: &Calibration, style: Option<&KeyStyle>) -> Vec<(String, Node)> {
    let style = style.unwrap_or_else(|| {
        let name = if calib.projector.is_some() {
            "genscan"
        } else {
            "opencv"
        };
        KeyStyle::by_name(name).expect("a built-in style")
    });
    let mut out: Vec<(String, Node)> = Vec::new();
    let mut put = |k: &str, n: Node| out.push((k.to_string(), n));
    let c = &calib.camera;
    // Sizes under the style's own keys, else genscan's.
    let sizes = |w: Field,
                 h: Field,
                 size: Field,
                 shape: Field,
                 dw: &str,
                 dh: &str,
                 (pw, ph): (u32, u32)| {
        let px = |v: u32| Node::scalar(v.to_string());
        match (
            style.key(w),
            style.key(h),
            style.key(size),
            style.key(shape),
        ) {
            (Some(kw), Some(kh), _, _) => vec![(kw.to_string(), px(pw)), (kh.to_string(), px(ph))],
            (_, _, Some(k), _) => vec![(k.to_string(), Node::Seq(vec![px(pw), px(ph)]))],
            (_, _, _, Some(k)) => vec![(k.to_string(), Node::Seq(vec![px(ph), px(pw)]))],
            _ => vec![(dw.to_string(), px(pw)), (dh.to_string(), px(ph))],
        }
    };
    let key = |f: Field, default: &'static str| style.key(f).unwrap_or(default);
    let cam_sizes = sizes(
        Field::CameraWidth,
        Field::CameraHeight,
        Field::CameraSize,
        Field::CameraShape,
        "image_width",
        "image_height",
        (c.width, c.height),
    );
    for (k, n) in cam_sizes {
        put(&k, n);
    }
    put(key(Field::CameraMatrix, "camera_matrix"), k_node(c));
    put(
        key(Field::CameraDistortion, "distortion_coefficients"),
        d_node(c),
    );
    if let Some(m) = model_node(c) {
        put(key(Field::CameraDistortionModel, "distortion_model"), m);
    }
    if let Some(p) = &calib.projector {
        let pi = &p.intrinsics;
        let proj_sizes = sizes(
            Field::ProjectorWidth,
            Field::ProjectorHeight,
            Field::ProjectorSize,
            Field::ProjectorShape,
            "projector_width",
            "projector_height",
            (pi.width, pi.height),
        );
        for (k, n) in proj_sizes {
            put(&k, n);
        }
        put(key(Field::ProjectorMatrix, "proj_int"), k_node(pi));
        put(key(Field::ProjectorDistortion, "proj_dist"), d_node(pi));
        if let Some(m) = model_node(pi) {
            put(
                key(
                    Field::ProjectorDistortionModel,
                    "projector_distortion_model",
                ),
                m,
            );
        }
        let r = &p.pose.rotation;
        put(
            key(Field::Rotation, "rotation"),
            mat(3, 3, (0..9).map(|i| r[(i / 3, i % 3)]).collect()),
        );
        put(
            key(Field::Translation, "translation"),
            mat(3, 1, p.pose.translation.iter().copied().collect()),
        );
    }
    if let Some(rms) = calib.rms {
        put(key(Field::Rms, "rms"), Node::real(rms));
    }
    put("unit", Node::string(calib.unit.clone()));
    if let Some(l) = &calib.lamp {
        put(
            "lamp_position",
            mat(3, 1, l.position.iter().copied().collect()),
        );
        if let Some(s) = &l.std {
            put("lamp_std", mat(3, 1, s.iter().copied().collect()));
        }
    }
    if !calib.planes.is_empty() {
        put(
            "plane_names",
            Node::Seq(
                calib
                    .planes
                    .iter()
                    .map(|p| Node::string(p.name.clone()))
                    .collect(),
            ),
        );
        let data = calib
            .planes
            .iter()
            .flat_map(|p| {
                [
                    p.plane.normal.x,
                    p.plane.normal.y,
                    p.plane.normal.z,
                    p.plane.offset,
                ]
            })
            .collect();
        put("planes", mat(calib.planes.len(), 4, data));
    }
    out
}
