//! Lamp calibration from pencil shots (Bouguet & Perona, "3D photography on
//! your desk", ICCV 1998, §2.3): a pencil of known height h stands on the
//! desk; its base pixel b and the pixel s of its tip's shadow, back-projected
//! onto the desk plane, give the base B and shadow tip S; the tip is
//! T = B + h·n (n the desk normal towards the camera), and the lamp lies on
//! the line through S and T. The lamp is the least-squares intersection of
//! all such lines, min Σᵢ |(I − dᵢdᵢᵀ)(L − Sᵢ)|², with covariance
//! σ²·(Σᵢ (I − dᵢdᵢᵀ))⁻¹ from the residual distances.
//!
//! The pencil file (TOML) is what `genscan synth pencil` writes:
//!
//! ```toml
//! format = "genscan-pencil"
//! version = 1
//! unit = "mm"
//! height = 80.0
//! [[shot]]
//! image = "shot_00.png"   # optional
//! base = [190.5, 330.9]   # pixel of the pencil's foot
//! tip = [254.8, 377.9]    # pixel of the tip's shadow
//! ```

use std::path::Path;

use nalgebra::{Matrix3, Point2, Point3, Vector3};
use serde::Deserialize;

use crate::{CalibError, Camera, Plane};

/// One pencil shot.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PencilShot {
    #[serde(default)]
    pub image: Option<String>,
    pub base: [f64; 2],
    pub tip: [f64; 2],
}

/// A pencil file.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PencilFile {
    pub format: String,
    pub version: u32,
    pub unit: String,
    /// Pencil height, in `unit`.
    pub height: f64,
    #[serde(rename = "shot", default)]
    pub shots: Vec<PencilShot>,
}

/// The fewest shots accepted: two lines fix a point, a third checks it and
/// gives an uncertainty worth the name.
pub const MIN_SHOTS: usize = 3;

/// Reads and checks a pencil file.
pub fn read_pencil_file(path: &Path) -> Result<PencilFile, CalibError> {
    let text = std::fs::read_to_string(path).map_err(|source| CalibError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    let f: PencilFile = toml::from_str(&text).map_err(|e| CalibError::Parse {
        path: path.to_path_buf(),
        format: "genscan pencil TOML",
        message: genscan_acquire::toml_error_line(&text, &e),
    })?;
    let bad = |field: String, message: String| CalibError::Field {
        path: path.to_path_buf(),
        field,
        message,
    };
    if f.format != "genscan-pencil" || f.version != 1 {
        return Err(CalibError::UnsupportedVersion {
            path: path.to_path_buf(),
            expected: "format `genscan-pencil` version 1".into(),
            found: format!("format `{}` version {}", f.format, f.version),
        });
    }
    if !(f.height.is_finite() && f.height > 0.0) {
        return Err(bad(
            "height".into(),
            format!("must be a positive length, found {}", f.height),
        ));
    }
    if f.shots.len() < MIN_SHOTS {
        return Err(bad(
            "shot".into(),
            format!("has {} shots; lamp calibration needs at least {MIN_SHOTS} (more, spread over the desk, are better)", f.shots.len()),
        ));
    }
    for (i, s) in f.shots.iter().enumerate() {
        if !s.base.iter().chain(&s.tip).all(|v| v.is_finite()) {
            return Err(bad(
                format!("shot[{i}]"),
                "base and tip must be finite pixels".into(),
            ));
        }
    }
    Ok(f)
}

/// The calibrated lamp.
#[derive(Debug, Clone, PartialEq)]
pub struct LampCalibration {
    /// In the camera frame.
    pub position: Point3<f64>,
    /// 1-σ per coordinate.
    pub std: Vector3<f64>,
    /// Distance of the lamp from each shot's line.
    pub line_distances: Vec<f64>,
    /// RMS of those distances.
    pub rms_distance: f64,
}

/// Back-projects a pixel onto a plane.
fn on_plane(
    cam: &Camera,
    plane: &Plane,
    px: [f64; 2],
    what: &str,
) -> Result<Point3<f64>, CalibError> {
    let ray = cam.unproject(Point2::new(px[0], px[1]))?;
    let s = plane.intersect_ray(&Point3::origin(), &ray).map_err(|_| {
        CalibError::Input(format!("{what}: the pixel's ray is parallel to the desk"))
    })?;
    if s <= 0.0 {
        return Err(CalibError::Input(format!(
            "{what}: the desk is behind the camera at this pixel"
        )));
    }
    Ok(Point3::from(ray * s))
}

/// The least-squares lamp position from pencil shots on `desk`.
pub fn calibrate_lamp(
    cam: &Camera,
    desk: &Plane,
    pencil: &PencilFile,
) -> Result<LampCalibration, CalibError> {
    if pencil.shots.len() < MIN_SHOTS {
        return Err(CalibError::Input(format!(
            "{} pencil shots; lamp calibration needs at least {MIN_SHOTS}",
            pencil.shots.len()
        )));
    }
    // "Up": the desk normal on the camera's side.
    let up = if desk.signed_distance(&Point3::origin()) >= 0.0 {
        desk.normal
    } else {
        -desk.normal
    };
    let mut lines = Vec::new();
    for (i, s) in pencil.shots.iter().enumerate() {
        let name = s.image.clone().unwrap_or_else(|| format!("shot[{i}]"));
        let base = on_plane(cam, desk, s.base, &format!("{name} base"))?;
        let shadow = on_plane(cam, desk, s.tip, &format!("{name} shadow tip"))?;
        let tip = base + up * pencil.height;
        let d = tip - shadow;
        if d.norm() < 1e-9 {
            return Err(CalibError::Input(format!(
                "{name}: shadow tip coincides with the pencil tip"
            )));
        }
        lines.push((shadow, d.normalize()));
    }
    let mut a = Matrix3::zeros();
    let mut b = Vector3::zeros();
    for (p, d) in &lines {
        let m = Matrix3::identity() - d * d.transpose();
        a += m;
        b += m * p.coords;
    }
    let ainv = a.try_inverse().ok_or_else(|| {
        CalibError::Input(
            "the shadow lines are (nearly) parallel: place the pencil at more varied spots".into(),
        )
    })?;
    let l = ainv * b;
    // A well-conditioned intersection needs lines that are not all parallel.
    let eig = a.symmetric_eigen();
    let min_eig = eig
        .eigenvalues
        .iter()
        .copied()
        .fold(f64::INFINITY, f64::min);
    if min_eig < 1e-6 {
        return Err(CalibError::Input(
            "the shadow lines are (nearly) parallel: place the pencil at more varied spots".into(),
        ));
    }
    let dists: Vec<f64> = lines
        .iter()
        .map(|(p, d)| {
            let v = l - p.coords;
            (v - d * d.dot(&v)).norm()
        })
        .collect();
    let ss: f64 = dists.iter().map(|x| x * x).sum();
    // Each line constrains two directions: 2N equations, 3 unknowns.
    let dof = (2 * lines.len()).saturating_sub(3).max(1) as f64;
    let cov = ainv * (ss / dof);
    Ok(LampCalibration {
        position: Point3::from(l),
        std: Vector3::new(cov[(0, 0)].sqrt(), cov[(1, 1)].sqrt(), cov[(2, 2)].sqrt()),
        rms_distance: (ss / lines.len() as f64).sqrt(),
        line_distances: dists,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::camera_calib::tests::Noise;
    use crate::{Distortion, Pose};

    fn scene() -> (Camera, Plane, Point3<f64>, Pose) {
        let cam = Camera::new(640, 480, 686.0, 686.0, 319.5, 239.5).with_distortion(Distortion {
            k1: -0.08,
            k2: 0.02,
            ..Default::default()
        });
        // Camera 420 mm from the desk, looking down at it obliquely.
        let t_cam_world = Pose::look_at(
            Point3::new(0.0, -300.0, 300.0),
            Point3::new(0.0, 0.0, 0.0),
            Vector3::z(),
        );
        let desk = Plane::new(Vector3::z(), 0.0)
            .unwrap()
            .transformed(&t_cam_world);
        let lamp_w = Point3::new(-350.0, 100.0, 380.0);
        (cam, desk, t_cam_world.apply(&lamp_w), t_cam_world)
    }

    fn shots(n: usize, sigma: f64) -> (Camera, Plane, Point3<f64>, PencilFile) {
        let (cam, desk, lamp_c, t) = scene();
        let lamp_w = t.inverse().apply(&lamp_c);
        let h = 80.0;
        let mut noise = Noise::new(3);
        let shots = (0..n)
            .map(|i| {
                let a = i as f64 * 2.4;
                let foot = Point3::new(80.0 * a.cos(), 60.0 * a.sin(), 0.0);
                let tip = foot + Vector3::z() * h;
                let st = lamp_w + (tip - lamp_w) * (lamp_w.z / (lamp_w.z - tip.z));
                let px = |p: &Point3<f64>, n: &mut Noise| {
                    let q = cam.project(&t.apply(p)).unwrap();
                    [q.x + sigma * n.gauss(), q.y + sigma * n.gauss()]
                };
                PencilShot {
                    image: None,
                    base: px(&foot, &mut noise),
                    tip: px(&st, &mut noise),
                }
            })
            .collect();
        (
            cam,
            desk,
            lamp_c,
            PencilFile {
                format: "genscan-pencil".into(),
                version: 1,
                unit: "mm".into(),
                height: h,
                shots,
            },
        )
    }

    #[test]
    fn exact_shots_give_the_lamp() {
        let (cam, desk, lamp, p) = shots(5, 0.0);
        let r = calibrate_lamp(&cam, &desk, &p).unwrap();
        assert!(
            (r.position - lamp).norm() < 1e-6,
            "{} vs {lamp}",
            r.position
        );
    }

    #[test]
    fn noisy_shots_within_one_percent_and_honest_std() {
        let (cam, desk, lamp, p) = shots(8, 0.2);
        let r = calibrate_lamp(&cam, &desk, &p).unwrap();
        let err = (r.position - lamp).norm();
        assert!(
            err < 0.01 * lamp.coords.norm(),
            "lamp off by {err} mm of {}",
            lamp.coords.norm()
        );
        assert!(err < 4.0 * r.std.norm(), "error {err} vs std {}", r.std);
    }

    #[test]
    fn too_few_shots_and_parallel_lines_are_errors() {
        let (cam, desk, _, mut p) = shots(5, 0.0);
        p.shots.truncate(2);
        assert!(calibrate_lamp(&cam, &desk, &p)
            .unwrap_err()
            .to_string()
            .contains("at least 3"));
        // Every shot at the same spot: all lines coincide.
        let (cam, desk, _, mut p) = shots(4, 0.0);
        let s0 = p.shots[0].clone();
        for s in &mut p.shots {
            *s = s0.clone();
        }
        assert!(calibrate_lamp(&cam, &desk, &p)
            .unwrap_err()
            .to_string()
            .contains("parallel"));
    }

    #[test]
    fn pencil_file_is_checked() {
        let d = tempfile::tempdir().unwrap();
        let f = d.path().join("pencil.toml");
        let head = "format = \"genscan-pencil\"\nversion = 1\nunit = \"mm\"\nheight = 80.0\n";
        let shot = "[[shot]]\nbase = [1.0, 2.0]\ntip = [3.0, 4.0]\n";
        std::fs::write(&f, format!("{head}{shot}{shot}")).unwrap();
        let e = read_pencil_file(&f).unwrap_err().to_string();
        assert!(
            e.contains("pencil.toml") && e.contains("2 shots") && e.contains("at least 3"),
            "{e}"
        );
        std::fs::write(&f, format!("{head}{shot}{shot}{shot}")).unwrap();
        assert_eq!(read_pencil_file(&f).unwrap().shots.len(), 3);
        std::fs::write(&f, head.replace("80.0", "-1.0") + shot + shot + shot).unwrap();
        assert!(read_pencil_file(&f)
            .unwrap_err()
            .to_string()
            .contains("height"));
        std::fs::write(
            &f,
            head.replace("version = 1", "version = 9") + shot + shot + shot,
        )
        .unwrap();
        assert!(read_pencil_file(&f)
            .unwrap_err()
            .to_string()
            .contains("version 9"));
        std::fs::write(
            &f,
            format!("{head}[[shot]]\nbase = [1.0]\ntip = [3.0, 4.0]\n"),
        )
        .unwrap();
        let e = read_pencil_file(&f).unwrap_err().to_string();
        assert!(e.contains("pencil.toml") && e.contains("malformed"), "{e}");
    }
}
