//! `genscan calib show|convert`: inspect and convert calibration files.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use clap::Subcommand;
use genscan_calibration::file::{
    read_calibration_with, write_calibration_styled, ImportOptions, KeyStyle,
};
use genscan_calibration::{Calibration, Camera, DistortionModel};

use super::util::parse_size;
use super::CliResult;

#[derive(Subcommand)]
pub enum CalibCommand {
    /// Print the rig in words: focal lengths, principal point, distortion,
    /// field of view, projector baseline, lamp and planes.
    Show {
        /// A .calib.json, OpenCV .yml/.yaml or .xml file.
        file: PathBuf,
        /// Camera image size to assume when an OpenCV file lacks it.
        #[arg(long, value_name = "WxH", value_parser = parse_size)]
        image_size: Option<(u32, u32)>,
        /// Projector size to assume when an OpenCV procam file lacks it.
        #[arg(long, value_name = "WxH", value_parser = parse_size)]
        projector_size: Option<(u32, u32)>,
    },
    /// Convert between .calib.json, OpenCV .yml/.yaml and .xml, and the
    /// Bouguet toolbox's Calib_Results.m (by extension). OpenCV files of
    /// any tool below are read; `--keys` picks the names written. In all of
    /// them R, T map camera to projector coordinates, X_p = R·X_c + T.
    ///
    /// genscan: cam_int cam_dist proj_int proj_dist rotation translation;
    /// opencv: camera_matrix distortion_coefficients (calibration sample);
    /// opencv-stereo: M1 D1 M2 D2 R T (stereo_calib sample);
    /// scan3d: cam_K cam_kc proj_K proj_kc R T (Moreno & Taubin);
    /// procam: cam_K cam_kc pro_K pro_kc cam_size pro_size R T;
    /// kamino410: cam_int cam_dist proj_int proj_dist roration translation img_shape.
    #[command(verbatim_doc_comment)]
    Convert {
        /// Input file.
        input: PathBuf,
        /// Output file (never the input).
        output: PathBuf,
        /// Camera image size, for inputs that lack it.
        #[arg(long, value_name = "WxH", value_parser = parse_size)]
        image_size: Option<(u32, u32)>,
        /// Projector size, for procam inputs that lack it.
        #[arg(long, value_name = "WxH", value_parser = parse_size)]
        projector_size: Option<(u32, u32)>,
        /// Key names of the OpenCV file written: genscan (default), opencv,
        /// opencv-stereo, scan3d, procam or kamino410.
        #[arg(long, value_name = "STYLE", value_parser = parse_style)]
        keys: Option<&'static KeyStyle>,
    },
}

fn parse_style(s: &str) -> Result<&'static KeyStyle, String> {
    KeyStyle::by_name(s)
        .ok_or_else(|| format!("unknown key style `{s}` (known: {})", KeyStyle::names()))
}

pub fn run(c: CalibCommand) -> CliResult {
    match c {
        CalibCommand::Show {
            file,
            image_size,
            projector_size,
        } => {
            let opts = ImportOptions {
                image_size,
                projector_size,
            };
            let calib = read_calibration_with(&file, &opts)?;
            crate::out!("{}", describe(&file, &calib));
            Ok(())
        }
        CalibCommand::Convert {
            input,
            output,
            image_size,
            projector_size,
            keys,
        } => {
            if keys.is_some() && !is_opencv(&output) {
                return Err(format!(
                    "{}: --keys names OpenCV keys; the output must be .yml, .yaml or .xml",
                    output.display()
                )
                .into());
            }
            let pending = super::util::outputs(
                &[(
                    "OUTPUT",
                    &output,
                    genscan_calibration::file::CALIBRATION_EXTENSIONS,
                )],
                [input.as_path()],
            )?;
            let opts = ImportOptions {
                image_size,
                projector_size,
            };
            let calib = read_calibration_with(&input, &opts)?;
            write_calibration_styled(&output, &calib, keys)?;
            pending.commit()?;
            if !calib.views.is_empty() && !output_is_json(&output) {
                eprintln!(
                    "note: {} per-view poses are not carried by OpenCV files and were left out",
                    calib.views.len()
                );
            }
            crate::outln!("wrote {}", output.display());
            Ok(())
        }
    }
}

fn is_opencv(p: &Path) -> bool {
    p.extension()
        .and_then(|e| e.to_str())
        .is_some_and(|e| ["yml", "yaml", "xml"].contains(&e.to_ascii_lowercase().as_str()))
}

fn output_is_json(p: &Path) -> bool {
    p.extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("json"))
}

fn describe_camera(s: &mut String, what: &str, c: &Camera) {
    let (hfov, vfov) = c.field_of_view_deg();
    let d = &c.distortion;
    let _ = writeln!(s, "{what}: {} × {} pixels", c.width, c.height);
    let _ = writeln!(
        s,
        "  focal length   fx = {:.3} px, fy = {:.3} px (aspect fy/fx = {:.5})",
        c.fx,
        c.fy,
        c.fy / c.fx
    );
    let _ = writeln!(
        s,
        "  principal point ({:.3}, {:.3}) px, {:+.1}, {:+.1} px from the image centre",
        c.cx,
        c.cy,
        c.cx - (c.width as f64 - 1.0) / 2.0,
        c.cy - (c.height as f64 - 1.0) / 2.0
    );
    if c.skew != 0.0 {
        let _ = writeln!(s, "  skew           {:.6}", c.skew);
    }
    if d.is_zero() {
        let _ = writeln!(s, "  distortion     none");
    } else {
        match d.model {
            DistortionModel::BrownConrady => {
                let _ = writeln!(
                    s,
                    "  distortion     radial k1 = {:.6}, k2 = {:.6}, k3 = {:.6}; tangential p1 = {:.6}, p2 = {:.6}",
                    d.k1, d.k2, d.k3, d.p1, d.p2
                );
            }
            DistortionModel::Rational => {
                let _ = writeln!(
                    s,
                    "  distortion     rational: numerator k1 = {:.6}, k2 = {:.6}, k3 = {:.6}; denominator k4 = {:.6}, k5 = {:.6}, k6 = {:.6}; tangential p1 = {:.6}, p2 = {:.6}",
                    d.k1, d.k2, d.k3, d.k4, d.k5, d.k6, d.p1, d.p2
                );
            }
            DistortionModel::Fisheye => {
                let _ = writeln!(
                    s,
                    "  distortion     fisheye (equidistant): k1 = {:.6}, k2 = {:.6}, k3 = {:.6}, k4 = {:.6}",
                    d.k1, d.k2, d.k3, d.k4
                );
            }
        }
        // The displacement at the image corner says more than the coefficients.
        let corner = nalgebra::Point2::new(0.0, 0.0);
        if let Ok(n) = c.undistort(corner) {
            let ideal = nalgebra::Point2::new(c.fx * n.x + c.skew * n.y + c.cx, c.fy * n.y + c.cy);
            let _ = writeln!(
                s,
                "                 moves the top-left corner pixel by {:.1} px",
                (ideal - corner).norm()
            );
        }
    }
    let _ = writeln!(
        s,
        "  field of view  {hfov:.2}° horizontal × {vfov:.2}° vertical"
    );
}

/// The rig in words.
pub fn describe(file: &Path, c: &Calibration) -> String {
    let mut s = String::new();
    let u = &c.unit;
    let _ = writeln!(s, "{} (lengths in {u})", file.display());
    describe_camera(&mut s, "camera", &c.camera);
    if let Some(p) = &c.projector {
        describe_camera(&mut s, "projector", &p.intrinsics);
        let centre = p.center_in_camera();
        let _ = writeln!(
            s,
            "  baseline       {:.3} {u}; projector centre at ({:.3}, {:.3}, {:.3}) {u} in the camera frame",
            centre.coords.norm(),
            centre.x,
            centre.y,
            centre.z
        );
        let _ = writeln!(
            s,
            "  relative rotation {:.3}° (X_proj = R·X_cam + T, T = ({:.3}, {:.3}, {:.3}) {u})",
            p.pose.angle().to_degrees(),
            p.pose.translation.x,
            p.pose.translation.y,
            p.pose.translation.z
        );
    }
    if let Some(l) = &c.lamp {
        let p = l.position;
        let _ = write!(
            s,
            "lamp at ({:.2}, {:.2}, {:.2}) {u}, {:.1} {u} from the camera",
            p.x,
            p.y,
            p.z,
            p.coords.norm()
        );
        if let Some(sd) = &l.std {
            let _ = write!(s, " (± {:.2}, {:.2}, {:.2})", sd.x, sd.y, sd.z);
        }
        s.push('\n');
    }
    for rp in &c.planes {
        let n = rp.plane.normal;
        let _ = writeln!(
            s,
            "plane `{}`: normal ({:.4}, {:.4}, {:.4}), {:.2} {u} from the camera",
            rp.name,
            n.x,
            n.y,
            n.z,
            rp.plane.offset.abs()
        );
    }
    if let Some(r) = c.rms {
        let _ = writeln!(s, "reprojection error (RMS) {r:.4} px");
    }
    if !c.views.is_empty() {
        let _ = writeln!(s, "{} calibration views:", c.views.len());
        for v in &c.views {
            let _ = writeln!(
                s,
                "  {:<24} {}board {:.1} {u} away",
                v.name,
                v.rms.map_or(String::new(), |r| format!("RMS {r:.4} px, ")),
                v.pose.translation.norm()
            );
        }
    }
    s
}
