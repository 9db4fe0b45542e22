//! The key names other tools give calibration values in OpenCV FileStorage
//! files: one table, read when importing (any tool's names are accepted)
//! and when exporting in a chosen tool's style.
//!
//! Every tool here stores the projector (or second camera) pose as
//! cv::stereoCalibrate returns it with the camera first: X_p = R·X_c + T,
//! camera coordinates into projector coordinates — genscan's
//! `Projector::pose` (`T_proj_cam`) as it is. The `rt` text of each style
//! says where that comes from.

/// A value a calibration file may carry.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Field {
    CameraMatrix,
    CameraDistortion,
    CameraWidth,
    CameraHeight,
    /// `[w, h]`.
    CameraSize,
    /// numpy's `[h, w]`.
    CameraShape,
    /// The lens model of the camera's coefficients (a name; absent:
    /// Brown–Conrady, or rational for 8 numbers whose k4–k6 are set).
    CameraDistortionModel,
    ProjectorMatrix,
    ProjectorDistortion,
    ProjectorDistortionModel,
    ProjectorWidth,
    ProjectorHeight,
    ProjectorSize,
    ProjectorShape,
    Rotation,
    Translation,
    Rms,
}

/// A tool's spelling of the fields.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct KeyStyle {
    /// The name used on the command line (`--keys NAME`).
    pub name: &'static str,
    /// The tool, and the files it writes.
    pub tool: &'static str,
    /// The direction of R, T in this tool's files.
    pub rt: &'static str,
    keys: &'static [(Field, &'static str)],
}

use Field::*;

/// Tools whose files genscan reads and writes, genscan's own style first.
pub const KEY_STYLES: &[KeyStyle] = &[
    KeyStyle {
        name: "genscan",
        tool: "genscan: camera_matrix … for a camera, cam_int … for a projector–camera rig",
        rt: "X_proj = R·X_cam + T (genscan's T_proj_cam)",
        keys: &[
            (CameraWidth, "image_width"),
            (CameraHeight, "image_height"),
            (CameraMatrix, "cam_int"),
            (CameraDistortion, "cam_dist"),
            (ProjectorWidth, "projector_width"),
            (ProjectorHeight, "projector_height"),
            (ProjectorMatrix, "proj_int"),
            (ProjectorDistortion, "proj_dist"),
            (Rotation, "rotation"),
            (Translation, "translation"),
            (Rms, "rms"),
        ],
    },
    KeyStyle {
        name: "opencv",
        tool: "OpenCV's calibration sample and tutorial (camera_matrix, distortion_coefficients; \
               Camera_Matrix, Distortion_Coefficients); projector as a second camera M2 D2",
        rt: "cv::stereoCalibrate(camera, projector): X_2 = R·X_1 + T",
        keys: &[
            (CameraWidth, "image_width"),
            (CameraHeight, "image_height"),
            (CameraMatrix, "camera_matrix"),
            (CameraDistortion, "distortion_coefficients"),
            (ProjectorWidth, "projector_width"),
            (ProjectorHeight, "projector_height"),
            (ProjectorMatrix, "M2"),
            (ProjectorDistortion, "D2"),
            (Rotation, "R"),
            (Translation, "T"),
            (Rms, "avg_reprojection_error"),
        ],
    },
    KeyStyle {
        name: "opencv-stereo",
        tool:
            "OpenCV's stereo_calib sample (intrinsics M1 D1 M2 D2 and extrinsics R T in one file); \
               camera 1 is the camera, camera 2 the projector",
        rt: "cv::stereoCalibrate: X_2 = R·X_1 + T",
        keys: &[
            (CameraWidth, "image_width"),
            (CameraHeight, "image_height"),
            (CameraMatrix, "M1"),
            (CameraDistortion, "D1"),
            (ProjectorWidth, "projector_width"),
            (ProjectorHeight, "projector_height"),
            (ProjectorMatrix, "M2"),
            (ProjectorDistortion, "D2"),
            (Rotation, "R"),
            (Translation, "T"),
            (Rms, "rms"),
        ],
    },
    KeyStyle {
        name: "scan3d",
        tool: "Moreno & Taubin's scan3d-capture calibration.yml (cam_K cam_kc proj_K proj_kc R T)",
        rt: "stereoCalibrate(camera, projector) in scan3d-capture: X_proj = R·X_cam + T",
        keys: &[
            (CameraWidth, "cam_width"),
            (CameraHeight, "cam_height"),
            (CameraMatrix, "cam_K"),
            (CameraDistortion, "cam_kc"),
            (ProjectorWidth, "proj_width"),
            (ProjectorHeight, "proj_height"),
            (ProjectorMatrix, "proj_K"),
            (ProjectorDistortion, "proj_kc"),
            (Rotation, "R"),
            (Translation, "T"),
            (Rms, "stereo_error"),
        ],
    },
    KeyStyle {
        name: "procam",
        tool: "procam calibration files with cam_K cam_kc pro_K pro_kc cam_size pro_size R T",
        rt: "stereoCalibrate(camera, projector): X_proj = R·X_cam + T",
        keys: &[
            (CameraSize, "cam_size"),
            (CameraMatrix, "cam_K"),
            (CameraDistortion, "cam_kc"),
            (ProjectorSize, "pro_size"),
            (ProjectorMatrix, "pro_K"),
            (ProjectorDistortion, "pro_kc"),
            (Rotation, "R"),
            (Translation, "T"),
            (Rms, "rms"),
        ],
    },
    KeyStyle {
        name: "kamino410",
        tool: "kamino410's procam-calibration calibration_result.xml (cam_int cam_dist proj_int \
               proj_dist roration translation img_shape)",
        rt: "cv2.stereoCalibrate(camera, projector): X_proj = R·X_cam + T",
        keys: &[
            (CameraShape, "img_shape"),
            (CameraMatrix, "cam_int"),
            (CameraDistortion, "cam_dist"),
            (ProjectorShape, "proj_shape"),
            (ProjectorMatrix, "proj_int"),
            (ProjectorDistortion, "proj_dist"),
            // Sic: the tool writes "roration".
            (Rotation, "roration"),
            (Translation, "translation"),
            (Rms, "rms"),
        ],
    },
];

/// Spellings seen in the wild beyond the styles above (tutorials, hand
/// edits, numpy users).
const LOOSE: &[(Field, &str)] = &[
    (CameraMatrix, "intrinsic"),
    (CameraMatrix, "K"),
    (CameraMatrix, "camera_matrix"),
    (CameraDistortion, "distortion_coefficients"),
    (CameraDistortion, "dist_coeffs"),
    (CameraDistortion, "distortion"),
    (CameraDistortion, "D"),
    // OpenCV has no key for the model; ROS's camera_info names it so.
    (CameraDistortionModel, "distortion_model"),
    (ProjectorDistortionModel, "projector_distortion_model"),
    (ProjectorDistortionModel, "proj_distortion_model"),
    (CameraWidth, "width"),
    (CameraHeight, "height"),
    (CameraSize, "image_size"),
    (CameraShape, "image_shape"),
    (ProjectorMatrix, "projector_matrix"),
    (ProjectorMatrix, "proj_matrix"),
    (ProjectorDistortion, "projector_distortion"),
    (ProjectorDistortion, "proj_distortion"),
    (ProjectorWidth, "proj_width"),
    (ProjectorHeight, "proj_height"),
    (ProjectorSize, "projector_size"),
    (ProjectorSize, "proj_size"),
    (ProjectorShape, "projector_shape"),
    (Rotation, "rotation"),
    (Translation, "translation"),
];

/// Normalises a key for lookup: lower case, no underscores.
pub(crate) fn norm(k: &str) -> String {
    k.chars()
        .filter(|c| *c != '_')
        .flat_map(char::to_lowercase)
        .collect()
}

/// Every accepted spelling of a field, normalised, most specific first
/// (the styles' names before the loose ones; single letters last).
pub(crate) fn aliases(field: Field) -> Vec<String> {
    let mut out: Vec<String> = Vec::new();
    let all = KEY_STYLES
        .iter()
        .flat_map(|s| s.keys.iter())
        .chain(LOOSE.iter());
    for (f, k) in all {
        let n = norm(k);
        if *f == field && !out.contains(&n) {
            out.push(n);
        }
    }
    out.sort_by_key(|k| k.len() <= 1);
    out
}

impl KeyStyle {
    /// The style called `name`.
    pub fn by_name(name: &str) -> Option<&'static KeyStyle> {
        KEY_STYLES
            .iter()
            .find(|s| s.name.eq_ignore_ascii_case(name))
    }

    /// This style's key for a field, if it has one.
    pub(crate) fn key(&self, field: Field) -> Option<&'static str> {
        self.keys.iter().find(|(f, _)| *f == field).map(|(_, k)| *k)
    }

    /// The style's names, for messages.
    pub fn names() -> String {
        KEY_STYLES
            .iter()
            .map(|s| s.name)
            .collect::<Vec<_>>()
            .join(", ")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_style_names_the_core_fields_once() {
        for s in KEY_STYLES {
            for f in [
                CameraMatrix,
                CameraDistortion,
                ProjectorMatrix,
                ProjectorDistortion,
                Rotation,
                Translation,
            ] {
                assert_eq!(
                    s.keys.iter().filter(|(g, _)| *g == f).count(),
                    1,
                    "{} {f:?}",
                    s.name
                );
            }
        }
    }

    #[test]
    fn no_key_means_two_fields() {
        let all: Vec<(Field, String)> = KEY_STYLES
            .iter()
            .flat_map(|s| s.keys.iter())
            .chain(LOOSE.iter())
            .map(|(f, k)| (*f, norm(k)))
            .collect();
        for (f, k) in &all {
            for (g, l) in &all {
                assert!(k != l || f == g, "`{k}` is both {f:?} and {g:?}");
            }
        }
        assert_eq!(aliases(CameraMatrix).last().map(String::as_str), Some("k"));
    }
}
