//! `genscan mesh`: a range image to a triangle mesh (PLY, OBJ or GLB).

use std::path::PathBuf;

use clap::{Args, ValueEnum};
use genscan_reconstruct::filters::{filter_confidence, DiscontinuityFilter};
use genscan_reconstruct::io::{write_mesh, PlyFormat, MESH_FILE_EXTENSIONS};
use genscan_reconstruct::merge::load_range;
use genscan_reconstruct::meshing::{MeshMethod, RangeMesher};

use super::CliResult;

#[derive(Clone, Copy, ValueEnum)]
pub enum Method {
    /// Grid for dense images, Delaunay for scattered pixels.
    Auto,
    /// Two triangles per 2x2 block of pixels.
    Grid,
    /// Delaunay triangulation of the valid pixels in the image plane.
    Delaunay,
}

#[derive(Args)]
pub struct MeshArgs {
    /// Range image: EXR, or a PLY scan with a range_grid.
    pub input: PathBuf,
    /// Output mesh: .ply, .obj or .glb (glTF binary).
    #[arg(short, long)]
    pub output: PathBuf,
    #[arg(long, value_enum, default_value = "auto")]
    pub method: Method,
    /// Longest edge kept (file units); default 5 x the median edge.
    #[arg(long, value_name = "L")]
    pub max_edge: Option<f64>,
    /// Drop pixels with confidence below this (0-1).
    #[arg(long, value_name = "C")]
    pub min_confidence: Option<f32>,
    /// Remove pixels at depth jumps larger than this fraction of the range.
    #[arg(long, value_name = "RATIO")]
    pub discontinuity: Option<f64>,
    /// PLY encoding: ascii, binary_little_endian or binary_big_endian.
    #[arg(long, default_value = "binary_little_endian")]
    pub format: PlyFormat,
}

pub fn run(args: MeshArgs) -> CliResult {
    let pending = super::util::outputs(
        &[("-o", &args.output, MESH_FILE_EXTENSIONS)],
        [args.input.as_path()],
    )?;
    let mut range = load_range(&args.input)?;
    if let Some(c) = args.min_confidence {
        filter_confidence(&mut range, c);
    }
    if let Some(r) = args.discontinuity {
        if r.is_nan() || r <= 0.0 {
            return Err(format!("--discontinuity {r} must be positive").into());
        }
        DiscontinuityFilter {
            max_jump_ratio: r,
            grow: 1,
        }
        .apply(&mut range);
    }
    let mesher = RangeMesher {
        method: match args.method {
            Method::Auto => MeshMethod::Auto,
            Method::Grid => MeshMethod::Grid,
            Method::Delaunay => MeshMethod::Delaunay,
        },
        max_edge: args.max_edge,
        ..Default::default()
    };
    let mesh = mesher
        .mesh(&range)
        .map_err(|e| format!("{}: {e}", args.input.display()))?;
    write_mesh(&args.output, &mesh, args.format)?;
    pending.commit()?;
    crate::outln!(
        "{} vertices, {} triangles -> {}",
        mesh.vertices.len(),
        mesh.triangles.len(),
        args.output.display()
    );
    Ok(())
}
