//! Where each view sits: poses `T_common_view` from a genscan poses file
//! (JSON), from a Stanford `.conf` file, or from a turntable axis and angles.
//!
//! Poses file (`*.poses.json`):
//! ```json
//! { "format": "genscan-poses", "version": 1, "unit": "mm",
//!   "views": [ { "scan": "view0.exr",
//!                "rotation": [[1,0,0],[0,1,0],[0,0,1]], "translation": [0,0,0] },
//!              { "scan": "view1.exr", "quaternion": [0.966, 0, 0.259, 0],
//!                "translation": [10, 0, 0] } ] }
//! ```
//! `rotation` is row-major; `quaternion` is (w, x, y, z); scan paths are
//! relative to the poses file. A view point p maps to the common frame as
//! R·p + t.
//!
//! A turntable file (`genscan-turntable`, as `genscan synth turntable`
//! writes beside its views) is read as a poses file too: each view names its
//! capture folder (`capture`) and its pose in view 0's frame
//! (`pose_view0_view`); nothing else in it is read.

use std::path::{Path, PathBuf};

use genscan_calibration::Pose;
use nalgebra::{Matrix3, Point3, Quaternion, Rotation3, Unit, UnitQuaternion, Vector3};
use serde::{Deserialize, Serialize};

use crate::io::{format_err, read_all, write_atomic};
use crate::ReconstructError;

pub const POSES_FORMAT: &str = "genscan-poses";
pub const POSES_VERSION: u32 = 1;

/// One view's scan and pose.
#[derive(Debug, Clone, PartialEq)]
pub struct ViewPose {
    /// The scan file (resolved against the poses file's folder).
    pub scan: PathBuf,
    /// `T_common_view`.
    pub pose: Pose,
}

#[derive(Serialize, Deserialize)]
struct PosesFile {
    format: String,
    version: u32,
    #[serde(default)]
    unit: Option<String>,
    views: Vec<PoseEntry>,
}

#[derive(Serialize, Deserialize)]
struct PoseEntry {
    scan: String,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    rotation: Option<[[f64; 3]; 3]>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    quaternion: Option<[f64; 4]>,
    translation: [f64; 3],
}

fn resolve(base: &Path, scan: &str) -> PathBuf {
    let p = Path::new(scan);
    if p.is_absolute() {
        p.to_path_buf()
    } else {
        base.parent().unwrap_or(Path::new("")).join(p)
    }
}

fn check_rigid(path: &Path, what: &str, pose: &Pose) -> Result<(), ReconstructError> {
    let finite = pose
        .rotation
        .iter()
        .chain(pose.translation.iter())
        .all(|v| v.is_finite());
    if !finite || !pose.is_rigid(1e-6) {
        let (e, d) = pose.orthonormality();
        return Err(format_err(
            path,
            format!("{what}: rotation is not a rotation (|RᵀR − I| = {e:.2e}, det = {d:.6})"),
        ));
    }
    Ok(())
}

/// The turntable file's format name.
pub const TURNTABLE_FORMAT: &str = "genscan-turntable";

#[derive(Deserialize)]
struct TurntableFile {
    version: u32,
    views: Vec<TurntableView>,
}

#[derive(Deserialize)]
struct TurntableView {
    capture: String,
    pose_view0_view: Pose,
}

/// What a pose listing names per view.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Listed {
    /// Scan files (range images, point clouds): a poses file.
    Scans,
    /// Capture folders: a turntable file.
    Captures,
}

/// A pose listing as read, before anything it names is opened.
#[derive(Debug, Clone, PartialEq)]
pub struct PoseListing {
    pub listed: Listed,
    pub views: Vec<ViewPose>,
}

/// Reads a genscan poses file. Every scan it names must exist.
pub fn read_poses(path: impl AsRef<Path>) -> Result<Vec<ViewPose>, ReconstructError> {
    let path = path.as_ref();
    let listing = read_pose_listing(path)?;
    for (i, v) in listing.views.iter().enumerate() {
        if !v.scan.exists() {
            return Err(format_err(
                path,
                format!("view {i}: {} does not exist", v.scan.display()),
            ));
        }
    }
    Ok(listing.views)
}

/// Reads a poses or turntable file and checks its poses, without opening
/// the scans or captures it names (so a scan can check its arguments before
/// decoding).
pub fn read_pose_listing(path: impl AsRef<Path>) -> Result<PoseListing, ReconstructError> {
    let path = path.as_ref();
    let bytes = read_all(path)?;
    let value: serde_json::Value = serde_json::from_slice(&bytes)
        .map_err(|e| format_err(path, format!("not a poses file: {e}")))?;
    let format = value.get("format").and_then(|f| f.as_str()).unwrap_or("");
    if format == TURNTABLE_FORMAT {
        return read_turntable(path, value);
    }
    if format != POSES_FORMAT {
        return Err(format_err(
            path,
            format!(
                "format is {format:?}, expected {POSES_FORMAT:?} (or a {TURNTABLE_FORMAT:?} file)"
            ),
        ));
    }
    let file: PosesFile = serde_json::from_value(value)
        .map_err(|e| format_err(path, format!("not a poses file: {e}")))?;
    if file.version > POSES_VERSION {
        return Err(format_err(
            path,
            format!(
                "version {} is newer than this reader ({POSES_VERSION})",
                file.version
            ),
        ));
    }
    if file.views.is_empty() {
        return Err(format_err(path, "poses file lists no views"));
    }
    let mut out = Vec::new();
    for (i, v) in file.views.iter().enumerate() {
        let what = format!("view {i} ({})", v.scan);
        let rotation = match (v.rotation, v.quaternion) {
            (Some(r), None) => Matrix3::from_fn(|i, j| r[i][j]),
            (None, Some([w, x, y, z])) => {
                let q = Quaternion::new(w, x, y, z);
                if q.norm() == 0.0 || !q.norm().is_finite() {
                    return Err(format_err(path, format!("{what}: zero quaternion")));
                }
                *UnitQuaternion::from_quaternion(q)
                    .to_rotation_matrix()
                    .matrix()
            }
            _ => {
                return Err(format_err(
                    path,
                    format!("{what}: give exactly one of rotation or quaternion"),
                ))
            }
        };
        let pose = Pose::new(rotation, Vector3::from(v.translation));
        check_rigid(path, &what, &pose)?;
        out.push(ViewPose {
            scan: resolve(path, &v.scan),
            pose,
        });
    }
    Ok(PoseListing {
        listed: Listed::Scans,
        views: out,
    })
}

fn read_turntable(path: &Path, value: serde_json::Value) -> Result<PoseListing, ReconstructError> {
    let file: TurntableFile = serde_json::from_value(value)
        .map_err(|e| format_err(path, format!("not a turntable file: {e}")))?;
    if file.version > 1 {
        return Err(format_err(
            path,
            format!("version {} is newer than this reader (1)", file.version),
        ));
    }
    if file.views.is_empty() {
        return Err(format_err(path, "turntable file lists no views"));
    }
    let mut views = Vec::new();
    for (i, v) in file.views.into_iter().enumerate() {
        check_rigid(
            path,
            &format!("view {i} ({})", v.capture),
            &v.pose_view0_view,
        )?;
        views.push(ViewPose {
            scan: resolve(path, &v.capture),
            pose: v.pose_view0_view,
        });
    }
    Ok(PoseListing {
        listed: Listed::Captures,
        views,
    })
}

/// Writes a genscan poses file (scan paths as given, relative or absolute).
pub fn write_poses(
    path: impl AsRef<Path>,
    views: &[ViewPose],
    unit: &str,
) -> Result<(), ReconstructError> {
    let path = path.as_ref();
    let file = PosesFile {
        format: POSES_FORMAT.into(),
        version: POSES_VERSION,
        unit: Some(unit.into()),
        views: views
            .iter()
            .map(|v| {
                let r = v.pose.rotation;
                PoseEntry {
                    scan: v.scan.to_string_lossy().into_owned(),
                    rotation: Some([0, 1, 2].map(|i| [r[(i, 0)], r[(i, 1)], r[(i, 2)]])),
                    quaternion: None,
                    translation: v.pose.translation.into(),
                }
            })
            .collect(),
    };
    let json = serde_json::to_string_pretty(&file)
        .map_err(|e| format_err(path, format!("cannot encode poses: {e}")))?;
    write_atomic(path, |w| {
        use std::io::Write;
        w.write_all(json.as_bytes())?;
        w.write_all(b"\n")
    })
}

/// Reads a Stanford 3D Scanning Repository `.conf` file: lines
/// `bmesh NAME tx ty tz qx qy qz qw` (other lines, such as `camera`, are
/// ignored). A scan point p maps to the common frame as R(q)⁻¹·p + t — the
/// repository's convention (see its `bun.conf` and the data README).
pub fn read_stanford_conf(path: impl AsRef<Path>) -> Result<Vec<ViewPose>, ReconstructError> {
    let path = path.as_ref();
    let bytes = read_all(path)?;
    let text = std::str::from_utf8(&bytes).map_err(|_| format_err(path, "not a text file"))?;
    let mut out = Vec::new();
    for (lno, line) in text.lines().enumerate() {
        let w: Vec<&str> = line.split_whitespace().collect();
        if w.first() != Some(&"bmesh") {
            continue;
        }
        let bad = |m: String| format_err(path, format!("line {}: {m}", lno + 1));
        if w.len() != 9 {
            return Err(bad(format!(
                "expected: bmesh NAME tx ty tz qx qy qz qw ({} fields found)",
                w.len()
            )));
        }
        let mut v = [0.0f64; 7];
        for k in 0..7 {
            v[k] = w[k + 2]
                .parse()
                .map_err(|_| bad(format!("{:?} is not a number", w[k + 2])))?;
        }
        let q = Quaternion::new(v[6], v[3], v[4], v[5]);
        if q.norm() == 0.0 || !v.iter().all(|x| x.is_finite()) {
            return Err(bad("zero or non-finite quaternion".into()));
        }
        let r = UnitQuaternion::from_quaternion(q).inverse();
        let pose = Pose::new(
            *r.to_rotation_matrix().matrix(),
            Vector3::new(v[0], v[1], v[2]),
        );
        let scan = resolve(path, w[1]);
        if !scan.exists() {
            return Err(bad(format!("scan {} does not exist", scan.display())));
        }
        out.push(ViewPose { scan, pose });
    }
    if out.is_empty() {
        return Err(format_err(
            path,
            "no bmesh lines: not a Stanford .conf file?",
        ));
    }
    Ok(out)
}

/// Turntable poses: view k's points map to the common frame (view 0's, at
/// angle 0) as R(axis, −angle_k)·(p − centre) + centre, i.e. the object turned
/// by angle_k (right-handed about `axis`) between view 0 and view k, and the
/// camera stayed put.
pub fn turntable_poses(
    axis: Vector3<f64>,
    centre: Point3<f64>,
    angles_deg: &[f64],
) -> Result<Vec<Pose>, ReconstructError> {
    let len = axis.norm();
    if !(len > 0.0 && len.is_finite()) {
        return Err(ReconstructError::Invalid(format!(
            "turntable axis {axis:?} must be a non-zero vector"
        )));
    }
    if let Some(a) = angles_deg.iter().find(|a| !a.is_finite()) {
        return Err(ReconstructError::Invalid(format!(
            "turntable angle {a} is not a number"
        )));
    }
    let axis = Unit::new_normalize(axis);
    Ok(angles_deg
        .iter()
        .map(|a| {
            let r = *Rotation3::from_axis_angle(&axis, -a.to_radians()).matrix();
            Pose::new(r, centre.coords - r * centre.coords)
        })
        .collect())
}

/// Parses a turntable axis: `x`, `y`, `z` (optionally signed, `-y`) or
/// three comma-separated numbers.
pub fn parse_axis(s: &str) -> Result<Vector3<f64>, String> {
    let (sign, name) = match s.strip_prefix('-') {
        Some(r) => (-1.0, r),
        None => (1.0, s.strip_prefix('+').unwrap_or(s)),
    };
    let v = match name {
        "x" | "X" => Vector3::x(),
        "y" | "Y" => Vector3::y(),
        "z" | "Z" => Vector3::z(),
        _ => {
            let n: Result<Vec<f64>, _> = s.split(',').map(|t| t.trim().parse::<f64>()).collect();
            match n {
                Ok(n) if n.len() == 3 => return Ok(Vector3::new(n[0], n[1], n[2])),
                _ => {
                    return Err(format!(
                        "axis {s:?}: expected x, y, z or three numbers a,b,c"
                    ))
                }
            }
        }
    };
    Ok(v * sign)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn poses_file_round_trips_and_names_missing_scans() {
        let dir = tempfile::tempdir().unwrap();
        std::fs::write(dir.path().join("a.ply"), b"x").unwrap();
        std::fs::write(dir.path().join("b.ply"), b"x").unwrap();
        let views = vec![
            ViewPose {
                scan: "a.ply".into(),
                pose: Pose::identity(),
            },
            ViewPose {
                scan: "b.ply".into(),
                pose: Pose::from_axis_angle(
                    Vector3::new(0.1, 0.2, -0.3),
                    Vector3::new(1.0, 2.0, 3.0),
                ),
            },
        ];
        let p = dir.path().join("p.poses.json");
        write_poses(&p, &views, "mm").unwrap();
        let back = read_poses(&p).unwrap();
        assert_eq!(back.len(), 2);
        assert_eq!(back[1].scan, dir.path().join("b.ply"));
        assert!((back[1].pose.rotation - views[1].pose.rotation).abs().max() < 1e-15);
        std::fs::remove_file(dir.path().join("b.ply")).unwrap();
        let e = read_poses(&p).unwrap_err().to_string();
        assert!(e.contains("b.ply") && e.contains("does not exist"), "{e}");
        // A quaternion entry and a non-rotation.
        std::fs::write(
            &p,
            r#"{"format":"genscan-poses","version":1,"views":[
                {"scan":"a.ply","quaternion":[1,0,0,0],"translation":[0,0,0]},
                {"scan":"a.ply","rotation":[[2,0,0],[0,1,0],[0,0,1]],"translation":[0,0,0]}]}"#,
        )
        .unwrap();
        let e = read_poses(&p).unwrap_err().to_string();
        assert!(e.contains("view 1") && e.contains("not a rotation"), "{e}");
    }

    #[test]
    fn stanford_conf_uses_the_inverse_quaternion() {
        let dir = tempfile::tempdir().unwrap();
        std::fs::write(dir.path().join("s.ply"), b"x").unwrap();
        let p = dir.path().join("s.conf");
        // 90° about z: q = (cos45, 0, 0, sin45).
        let h = std::f64::consts::FRAC_1_SQRT_2;
        std::fs::write(
            &p,
            format!("camera 0 0 0 0 0 0 1\nbmesh s.ply 1 2 3 0 0 {h} {h}\n"),
        )
        .unwrap();
        let v = read_stanford_conf(&p).unwrap();
        let q = v[0].pose.apply(&Point3::new(1.0, 0.0, 0.0));
        // R(q)⁻¹ turns x to −y, then + t.
        assert!((q - Point3::new(1.0, 1.0, 3.0)).norm() < 1e-12, "{q}");
        std::fs::write(&p, "bmesh missing.ply 0 0 0 0 0 0 1\n").unwrap();
        assert!(read_stanford_conf(&p)
            .unwrap_err()
            .to_string()
            .contains("missing.ply"));
    }

    #[test]
    fn turntable_poses_undo_the_turn() {
        let c = Point3::new(0.0, 0.0, 500.0);
        let poses = turntable_poses(Vector3::y(), c, &[0.0, 90.0]).unwrap();
        assert!((poses[0].rotation - Matrix3::identity()).abs().max() < 1e-15);
        // A point turned by +90° about y (through c) comes back.
        let p0 = Point3::new(10.0, 0.0, 500.0);
        let turned = Rotation3::from_axis_angle(&Vector3::y_axis(), 90f64.to_radians()) * (p0 - c);
        let back = poses[1].apply(&(c + turned));
        assert!((back - p0).norm() < 1e-12);
        assert!(turntable_poses(Vector3::zeros(), c, &[1.0]).is_err());
        assert_eq!(parse_axis("-y").unwrap(), -Vector3::y());
        assert_eq!(parse_axis("0,0.5,1").unwrap(), Vector3::new(0.0, 0.5, 1.0));
        assert!(parse_axis("w").is_err());
    }

    #[test]
    fn turntable_files_list_captures() {
        let dir = tempfile::tempdir().unwrap();
        let turn = Pose::from_axis_angle(Vector3::new(0.0, 0.5, 0.0), Vector3::new(3.0, 0.0, -1.0));
        let p = dir.path().join("turntable.json");
        let v = serde_json::json!({
            "format": "genscan-turntable", "version": 1, "unit": "mm", "step_deg": 30.0,
            "views": [
                {"capture": "view_00", "angle_deg": 0.0, "pose_view0_view": Pose::identity()},
                {"capture": "view_01", "angle_deg": 30.0, "pose_view0_view": turn},
            ],
        });
        std::fs::write(&p, serde_json::to_vec(&v).unwrap()).unwrap();
        let l = read_pose_listing(&p).unwrap();
        assert_eq!(l.listed, Listed::Captures);
        assert_eq!(l.views[1].scan, dir.path().join("view_01"));
        assert_eq!(l.views[1].pose, turn);
        // The folders do not exist: a listing is fine, opening them is not.
        let e = read_poses(&p).unwrap_err().to_string();
        assert!(e.contains("view_00") && e.contains("does not exist"), "{e}");
        std::fs::write(&p, r#"{"format":"other","views":[]}"#).unwrap();
        let e = read_pose_listing(&p).unwrap_err().to_string();
        assert!(
            e.contains("\"other\"") && e.contains("genscan-turntable"),
            "{e}"
        );
    }
}
