//! `genscan show FILE -o view.png [--azimuth A --elevation E]`: renders a
//! model file (tessellated and ray-cast), a PLY mesh or cloud, or an EXR
//! range image to a PNG.

use std::path::PathBuf;

use super::CliResult;
use crate::report::render::{self, View};
use clap::Args;
use genscan_fit::file::ModelFile;

#[derive(Args, Debug)]
pub struct ShowArgs {
    /// A model file (*.model.json / .json), a PLY mesh or cloud, or an EXR
    /// range image.
    pub file: PathBuf,
    /// Output PNG.
    #[arg(short, long)]
    pub output: PathBuf,
    /// Turn the view about the up direction (degrees; with elevation 0: from
    /// where the camera that took the data stood).
    #[arg(long, default_value_t = 0.0, allow_negative_numbers = true)]
    pub azimuth: f64,
    /// Raise the view toward the up direction (degrees, −90…90).
    #[arg(long, default_value_t = 0.0, allow_negative_numbers = true)]
    pub elevation: f64,
    /// Picture size WIDTHxHEIGHT.
    #[arg(long, value_parser = super::util::parse_size, default_value = "640x480")]
    pub size: (u32, u32),
}

fn ext(p: &std::path::Path) -> String {
    p.extension()
        .and_then(|e| e.to_str())
        .map(|e| e.to_ascii_lowercase())
        .unwrap_or_default()
}

pub fn run(a: ShowArgs) -> CliResult {
    if !(a.azimuth.is_finite() && a.elevation.is_finite() && (-90.0..=90.0).contains(&a.elevation))
    {
        return Err(format!(
            "--azimuth {} --elevation {}: expected finite angles in degrees, elevation within −90…90",
            a.azimuth, a.elevation
        )
        .into());
    }
    if !a.file.is_file() {
        return Err(format!("{}: no such file", a.file.display()).into());
    }
    let pending = super::util::outputs(&[("-o", &a.output, &["png"])], [a.file.as_path()])?;
    let (w, h) = a.size;
    // Azimuth = elevation = 0: from where the camera that took the data
    // stood (genscan's files are in its frame), turned to frame the object.
    let view = if a.azimuth == 0.0 && a.elevation == 0.0 {
        View::as_the_camera_saw_it(w, h)
    } else {
        View::camera_frame(a.azimuth, a.elevation, w, h)
    };
    let colour = [0.93, 0.72, 0.45];
    let what;
    let img = match ext(&a.file).as_str() {
        "json" => {
            let m = ModelFile::read(&a.file)?;
            what = format!("model ({} hierarchy)", m.hierarchy);
            render::render_model(&m.model, &view, colour).map_err(|e| format!("{}: {e}", a.file.display()))?
        }
        "ply" => {
            let mesh = genscan_reconstruct::io::read_ply_mesh(&a.file)?;
            let pts = &mesh.vertices.points;
            if !pts.iter().any(|p| p.coords.iter().all(|v| v.is_finite())) {
                return Err(format!("{}: the PLY file has no finite vertices", a.file.display()).into());
            }
            if mesh.triangles.is_empty() {
                what = format!("cloud of {} points", pts.len());
                let n = &mesh.vertices.normals;
                let n = (n.len() == pts.len()).then_some(n.as_slice());
                render::render_points(pts, n, &render::cloud_colours(pts, n), &view)
            } else {
                what = format!("mesh of {} triangles", mesh.triangles.len());
                render::render_mesh(pts, &mesh.triangles, &view, colour)
            }
            .map_err(|e| format!("{}: {e}", a.file.display()))?
        }
        "exr" => {
            let r = genscan_reconstruct::io::read_range_exr(&a.file)?;
            what = format!("range image {}x{} with {} points", r.width, r.height, r.valid_count());
            if r.valid_count() == 0 {
                return Err(format!("{}: the range image holds no points", a.file.display()).into());
            }
            if a.azimuth == 0.0 && a.elevation == 0.0 {
                // The camera's own view: every pixel as it was measured,
                // scaled to the requested size.
                let img = render::render_range(&r, None);
                image::imageops::resize(&img, w, h, image::imageops::FilterType::Triangle)
            } else {
                let c = genscan_reconstruct::normals::GridNormals::default()
                    .cloud(&r)
                    .map_err(|e| format!("{}: {e}", a.file.display()))?;
                let n = (c.normals.len() == c.len()).then_some(c.normals.as_slice());
                render::render_points(&c.points, n, &render::cloud_colours(&c.points, n), &view).map_err(|e| format!("{}: {e}", a.file.display()))?
            }
        }
        other => {
            return Err(format!(
                "{}: unknown kind `.{other}`: expected a model file (.json), a PLY mesh or cloud (.ply) or a range image (.exr)",
                a.file.display()
            )
            .into())
        }
    };
    super::util::write_atomic(&a.output, &render::png_bytes(&img))
        .map_err(|e| format!("{}: {e}", a.output.display()))?;
    pending.commit()?;
    crate::outln!("rendered {what} → {}", a.output.display());
    Ok(())
}
