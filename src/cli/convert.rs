//! `genscan convert`: between EXR range images and PLY clouds, and from
//! either to glTF binary (GLB) for Blender and web viewers.
//!
//! EXR → PLY or GLB writes the valid pixels (with grid normals unless
//! `--no-normals`); a PLY mesh stays a mesh in GLB; PLY → EXR needs a grid:
//! a Stanford scan's `range_grid`, or `--calib` to project the cloud
//! through that calibration's camera.

use std::path::PathBuf;

use clap::Args;
use genscan_calibration::file::read_calibration;
use genscan_reconstruct::io::{
    read_ply_scan, read_range_exr, write_glb, write_ply, write_range_exr, GlbFrame, PlyFormat,
};
use genscan_reconstruct::merge::is_exr;
use genscan_reconstruct::normals::GridNormals;
use genscan_reconstruct::{PointCloud, RangeImage, TriangleMesh};

use super::CliResult;

#[derive(Args)]
pub struct ConvertArgs {
    /// Input: .exr range image or .ply cloud/scan.
    pub input: PathBuf,
    /// Output: .exr, .ply or .glb (glTF binary: a mesh, or the points).
    pub output: PathBuf,
    /// PLY encoding: ascii, binary_little_endian or binary_big_endian.
    #[arg(long, default_value = "binary_little_endian")]
    pub format: PlyFormat,
    /// EXR → PLY: leave out normals.
    #[arg(long)]
    pub no_normals: bool,
    /// PLY → EXR: project the cloud through this calibration's camera.
    #[arg(long, value_name = "FILE")]
    pub calib: Option<PathBuf>,
    /// Length unit of input PLY files that do not state one (no `comment
    /// unit` line), e.g. `m` for Stanford scans; default mm. Files that state
    /// a unit keep it.
    #[arg(long, value_name = "UNIT", value_parser = super::util::parse_unit)]
    pub unit: Option<String>,
    /// → GLB: the frame of the input, `camera` (OpenCV's y-down camera
    /// frame, as genscan writes; turned y-up in the file) or `y-up` (as
    /// Stanford scans; written as it is).
    #[arg(long, default_value = "camera")]
    pub frame: GlbFrame,
}

fn is_glb(p: &std::path::Path) -> bool {
    p.extension().is_some_and(|e| e.eq_ignore_ascii_case("glb"))
}

/// Writes a cloud or mesh to the PLY or GLB output (refusing, in the
/// input's name, what neither can hold).
fn write_points(args: &ConvertArgs, cloud: PointCloud, triangles: Vec<[u32; 3]>) -> CliResult {
    let finite = |p: &nalgebra::Point3<f64>| p.coords.iter().all(|v| v.is_finite());
    if !cloud.points.iter().any(finite) {
        return Err(format!("{}: no valid points to convert", args.input.display()).into());
    }
    let mesh = TriangleMesh {
        vertices: cloud,
        triangles,
    };
    if is_glb(&args.output) {
        if let Some(i) = mesh.vertices.points.iter().position(|p| !finite(p)) {
            return Err(format!(
                "{}: vertex {i} is not finite; a GLB file needs finite coordinates",
                args.input.display()
            )
            .into());
        }
        write_glb(&args.output, &mesh, args.frame)?;
    } else if mesh.triangles.is_empty() {
        write_ply(&args.output, &mesh.vertices, args.format)?;
    } else {
        genscan_reconstruct::io::write_mesh_ply(&args.output, &mesh, args.format)?;
    }
    Ok(())
}

pub fn run(args: ConvertArgs) -> CliResult {
    let mut inputs = vec![args.input.as_path()];
    inputs.extend(args.calib.as_deref());
    let pending =
        super::util::outputs(&[("OUTPUT", &args.output, &["exr", "ply", "glb"])], inputs)?;
    let (from_exr, to_exr) = (is_exr(&args.input), is_exr(&args.output));
    let count;
    match (from_exr, to_exr) {
        (true, false) => {
            let range = read_range_exr(&args.input)?;
            let cloud = if args.no_normals {
                range.to_cloud()
            } else {
                GridNormals::default()
                    .cloud(&range)
                    .map_err(|e| format!("{}: {e}", args.input.display()))?
            };
            count = cloud.len();
            write_points(&args, cloud, Vec::new())?;
        }
        (true, true) => {
            let range = read_range_exr(&args.input)?;
            count = range.valid_count();
            write_range_exr(&args.output, &range)?;
        }
        (false, to_exr) => {
            let mut scan = read_ply_scan(&args.input)?;
            if let Some(u) = &args.unit {
                scan.assume_unit(u);
            }
            if !to_exr {
                count = scan.cloud.len();
                write_points(&args, scan.cloud, scan.triangles)?;
            } else {
                let range = if let Some(calib) = &args.calib {
                    let cam = read_calibration(calib)?.camera;
                    RangeImage::from_cloud(&scan.cloud, &cam)?
                } else if let Some(grid) = &scan.grid {
                    RangeImage::from_grid(&scan.cloud, grid)?
                } else {
                    return Err(format!(
                        "{}: a PLY cloud without range_grid needs --calib to become a range image",
                        args.input.display()
                    )
                    .into());
                };
                count = range.valid_count();
                write_range_exr(&args.output, &range)?;
            }
        }
    }
    if count == 0 {
        return Err(format!("{}: no valid points to convert", args.input.display()).into());
    }
    pending.commit()?;
    crate::outln!("{count} points -> {}", args.output.display());
    Ok(())
}
