//! The scan report's content: every figure, table and word of
//! [`ScanReport`] from a finished scan's data.

use genscan_fit::file::{node_in_words, node_label};
use genscan_fit::recognise::FitResult;
use genscan_fit::Sensor;
use genscan_reconstruct::PointCloud;

use super::{
    distances_to_model, percentile, placement_text, relative_to, BoxError, CaptureOutcome,
    Placement, ScanConfig,
};
use crate::report::render::{self, View};
use crate::report::viewer::{even_subsample, Colouring, Layer, LayerKind, Scene3d};
use crate::report::{Figure, ScanReport, TreeNode};
use genscan_reconstruct::segment::Segmentation;

const MODEL_COLOUR: [f64; 3] = [0.93, 0.72, 0.45];
const TRUTH_COLOUR: [f64; 3] = [0.55, 0.75, 0.95];
/// The object's points in cloud pictures, and the support's, faded.
const OBJECT_COLOUR: [f64; 3] = render::CLOUD_COLOUR;
const FADED: [f64; 3] = [0.83, 0.85, 0.88];

/// Which view measured each object point (several views only).
pub(super) struct ViewLabels {
    pub names: Vec<String>,
    /// For each object point, an index into `names`.
    pub of_point: Vec<usize>,
}

/// Colours that stay apart from each other and from the canvas
/// (Tableau 10); views beyond ten reuse them.
const VIEW_COLOURS: [[u8; 3]; 10] = [
    [31, 119, 180],
    [255, 127, 14],
    [44, 160, 44],
    [214, 39, 40],
    [148, 103, 189],
    [140, 86, 75],
    [227, 119, 194],
    [127, 127, 127],
    [188, 189, 34],
    [23, 190, 207],
];

#[allow(clippy::too_many_arguments)]
pub(super) fn build_report(
    cfg: &ScanConfig,
    outcomes: &[CaptureOutcome],
    cloud: &PointCloud,
    seg: &Segmentation,
    seg_text: &str,
    object: &PointCloud,
    fit: &FitResult,
    error: Option<f64>,
    stages: &[(String, f64, String)],
    seconds: f64,
    unit: &str,
    fit_points: usize,
    sensors: &[Sensor],
    views: Option<&ViewLabels>,
) -> Result<ScanReport, BoxError> {
    let view3 = |w, h| View::camera_frame(35.0, 25.0, w, h);
    // Frame the object and a little of its surroundings, not the whole
    // desk: points farther out are cropped, the desk faded flat.
    let (oc, or) = render::bounding_sphere(&object.points).ok_or("no object points")?;
    let frame = (oc, or * 1.35);
    let near: Vec<usize> = (0..cloud.len())
        .filter(|&i| (cloud.points[i] - oc).norm() <= frame.1 * 1.2)
        .collect();
    let shown = cloud.select(&near);
    let kept: Vec<bool> = near.iter().map(|&i| seg.keep[i]).collect();
    let shade_cols: Vec<[f64; 3]> = kept
        .iter()
        .map(|&k| if k { OBJECT_COLOUR } else { FADED })
        .collect();
    let flat = nalgebra::Vector3::zeros();
    let faded_normals: Vec<nalgebra::Vector3<f64>> = if shown.normals.len() == shown.len() {
        shown
            .normals
            .iter()
            .zip(&kept)
            .map(|(n, &k)| if k { *n } else { flat })
            .collect()
    } else {
        Vec::new()
    };
    let normals = (faded_normals.len() == shown.len()).then_some(faded_normals.as_slice());
    let cloud_fig = Figure::new(
        "merged cloud",
        render::render_points_framed(&shown.points, normals, &shade_cols, &view3(480, 360), frame)?,
        format!(
            "{} points ({} shown around the object, which is blue; the support faded), seen from 35° azimuth, 25° elevation{}",
            cloud.len(),
            shown.len(),
            if matches!(cfg.placement, Placement::Turntable { .. }) && outcomes.len() > 1 {
                "; the desk stood still while the object turned, so each view's desk appears turned by its angle (still one plane)"
            } else {
                ""
            }
        ),
    );
    let normals = (shown.normals.len() == shown.len()).then_some(shown.normals.as_slice());
    let seg_cols: Vec<[f64; 3]> = near
        .iter()
        .map(|&i| match seg.label[i] {
            0 => [0.95, 0.55, 0.15],
            1 => [0.70, 0.72, 0.75],
            2 => [0.35, 0.35, 0.40],
            _ => [0.60, 0.30, 0.80],
        })
        .collect();
    let seg_fig = Figure::new(
        "segmentation",
        render::render_points_framed(&shown.points, normals, &seg_cols, &view3(480, 360), frame)?,
        "orange: object (kept); grey: support plane; dark: behind it; purple: small clusters (dropped)".into(),
    );
    // Tree thumbnails (node models live in the normalised frame, which keeps
    // the data's orientation).
    let thumb_view = View::camera_frame(30.0, 25.0, 100, 75);
    let tree: Vec<TreeNode> = fit
        .tree
        .iter()
        .enumerate()
        .map(|(i, n)| TreeNode {
            parent: n.parent,
            label: node_label(&n.curves),
            d: n.d,
            cost: n.cost,
            parameters: n.parameters,
            seconds: n.seconds,
            chosen: n.chosen,
            thumbnail: fit.node_models.get(i).and_then(|m| {
                render::render_model(
                    m,
                    &thumb_view,
                    if n.chosen {
                        MODEL_COLOUR
                    } else {
                        [0.8, 0.8, 0.8]
                    },
                )
                .ok()
            }),
        })
        .collect();
    let mut model_figs = vec![
        Figure::new(
            "recovered model",
            render::render_model(&fit.model, &view3(420, 315), MODEL_COLOUR)?,
            format!("{} parameters", fit.stats.parameters),
        ),
        Figure::new(
            "recovered model, camera's view",
            render::render_model(
                &fit.model,
                &View::as_the_camera_saw_it(420, 315),
                MODEL_COLOUR,
            )?,
            "as the (first) camera saw it".into(),
        ),
    ];
    if let Some(t) = &cfg.truth {
        model_figs.insert(
            1,
            Figure::new(
                "ground truth",
                render::render_model(t, &view3(420, 315), TRUTH_COLOUR)?,
                "the synthetic scene's true model, same view".into(),
            ),
        );
    }
    let curves = crate::report::plot::plot_model_curves(&fit.model)?
        .into_iter()
        .map(|(name, img)| Figure::new(name.clone(), img, String::new()))
        .collect();
    // Data coloured by distance to the model.
    let dist = distances_to_model(&fit.model, &object.points);
    let hi = percentile(&dist, 0.98).max(1e-9);
    let cols: Vec<[f64; 3]> = dist.iter().map(|&d| render::colormap(d / hi)).collect();
    let onorm = (object.normals.len() == object.len()).then_some(object.normals.as_slice());
    let rms = (dist
        .iter()
        .filter(|d| d.is_finite())
        .map(|d| d * d)
        .sum::<f64>()
        / dist.len().max(1) as f64)
        .sqrt();
    let bar_label = format!("distance to the model ({unit})");
    let with_bar =
        |img: image::RgbImage| crate::report::plot::with_colour_bar(&img, 0.0, hi, &bar_label);
    let mut distance = vec![Figure::new(
        "object points by distance to the model",
        with_bar(render::render_points(
            &object.points,
            onorm,
            &cols,
            &view3(480, 360),
        )?)?,
        String::new(),
    )];
    if let Some(t) = &cfg.truth {
        let dt = distances_to_model(t, &object.points);
        let cols: Vec<[f64; 3]> = dt.iter().map(|&d| render::colormap(d / hi)).collect();
        distance.push(Figure::new(
            "object points by distance to the truth",
            with_bar(render::render_points(&object.points, onorm, &cols, &view3(480, 360))?)?,
            format!(
                "synthetic data: measurement and segmentation error before fitting, same colour scale (RMS {:.3} {unit})",
                (dt.iter().map(|d| d * d).sum::<f64>() / dt.len().max(1) as f64).sqrt()
            ),
        ));
    }
    let scene = scene3d(cfg, object, &dist, hi, fit, views);
    let distance_summary = format!(
        "{} object points: RMS {:.3} {unit}, median {:.3} {unit}, 98th percentile {:.3} {unit} (the colour scale's top), max {:.3} {unit} (distance to the model surface: nearest of 256 × 256 samples, refined along its normal)",
        dist.len(),
        rms,
        percentile(&dist, 0.5),
        hi,
        percentile(&dist, 1.0)
    );
    let mut summary = vec![
        (
            "hierarchy".into(),
            format!("{} — {}", cfg.hierarchy.name, cfg.hierarchy.description),
        ),
        (
            "chosen node".into(),
            node_in_words(&fit.model.node_names(), fit.stats.parameters, &fit.tree),
        ),
        (
            "fit D".into(),
            format!(
                "{:.4} {unit} ({:.5} at unit size), C = {:.5}",
                fit.stats.d, fit.stats.d_unit, fit.stats.cost
            ),
        ),
        (
            "points".into(),
            format!(
                "{} in the merged cloud, {} on the object, {} given to the fitter",
                cloud.len(),
                object.len(),
                fit_points
            ),
        ),
        (
            "views".into(),
            format!(
                "{} capture(s): {}",
                outcomes.len(),
                placement_text(&cfg.placement, outcomes.len(), unit, &cfg.out)
            ),
        ),
    ];
    let mut headline = vec![
        ("chosen node".into(), node_label(&fit.model.node_names())),
        ("parameters".into(), fit.stats.parameters.to_string()),
        ("total time".into(), format!("{seconds:.1} s")),
    ];
    if let Some(t) = &cfg.truth {
        summary.insert(2, ("true node".into(), node_label(&t.node_names())));
    }
    if let Some(e) = error {
        summary.insert(
            2,
            (
                "accuracy vs truth".into(),
                format!("{e:.3} % of the major axis (symmetric RMS distance between the true and the recovered surface)"),
            ),
        );
        headline.insert(
            1,
            (
                "accuracy vs truth".into(),
                format!("{e:.3} % of the major axis"),
            ),
        );
    }
    let o = &cfg.fit;
    let mut parameters = settings(cfg, outcomes, unit);
    parameters.push(("fitter".into(), fitter_words(o, sensors)));
    parameters.push((
        "fit stages".into(),
        fit.stages
            .iter()
            .map(|s| format!("{} {:.2} s (D {:.5})", s.stage, s.seconds, s.d))
            .collect::<Vec<_>>()
            .join("; "),
    ));
    let files = vec![
        ("model.json".into(), "the generative model (genscan-model v1): curves, extrinsics, fit statistics, recognition tree".into()),
        ("model.ply".into(), "the model tessellated (64 × 64)".into()),
        ("model.glb".into(), "the same mesh as glTF binary, for Blender and web viewers".into()),
        ("cloud.ply".into(), "the merged point cloud (all views; with the desk unless it was removed in each view before merging)".into()),
        ("object.ply".into(), "the object's points after segmentation".into()),
    ];
    let mut files: Vec<(String, String)> = files;
    for (i, o) in outcomes.iter().enumerate() {
        files.push((
            format!("range-{i:02}.exr"),
            format!("range image of {}", o.name),
        ));
    }
    Ok(ScanReport {
        title: cfg.title.clone(),
        headline,
        summary,
        captures: outcomes.iter().map(|o| o.section.clone()).collect(),
        cloud: vec![cloud_fig, seg_fig],
        segmentation: seg_text.to_string(),
        tree,
        q: o.q,
        search: search_words(o.search),
        model: model_figs,
        curves,
        distance,
        distance_summary,
        timings: stages.to_vec(),
        parameters,
        files,
        scene: Some(scene),
    })
}

fn yes_no(b: bool) -> &'static str {
    if b {
        "yes"
    } else {
        "no"
    }
}

/// The settings of the stages this scan ran, in words: a setting of a
/// stage that did not run (the Gray-code decoder in a shadow scan, ICP with
/// one view) is left out.
fn settings(cfg: &ScanConfig, outcomes: &[CaptureOutcome], unit: &str) -> Vec<(String, String)> {
    let mut rows: Vec<(String, String)> = vec![
        (
            "captures".into(),
            cfg.captures
                .iter()
                .map(|c| relative_to(&cfg.out, c))
                .collect::<Vec<_>>()
                .join(", "),
        ),
        ("calibration".into(), relative_to(&cfg.out, &cfg.calib)),
        (
            "placement".into(),
            placement_text(&cfg.placement, outcomes.len(), unit, &cfg.out),
        ),
    ];
    let gray = outcomes.iter().any(|o| o.section.kind.starts_with("Gray"));
    if gray {
        let d = &cfg.decoder;
        rows.push((
            "Gray-code decoder".into(),
            format!(
                "a pixel is decoded when white − black ≥ {} (0–1 scale); a bit is uncertain when pattern and inverse differ by less than {}, and at most {} uncertain bit(s) per axis are tolerated; robust direct/global classification: {}; sub-pixel stripe edges: {}",
                d.contrast_threshold, d.margin, d.max_uncertain_bits, yes_no(d.robust), yes_no(!d.no_subpixel)
            ),
        ));
    }
    if outcomes.iter().any(|o| !o.section.kind.starts_with("Gray")) {
        let s = &cfg.shadow;
        rows.push((
            "shadow sweep".into(),
            format!(
                "entering and leaving points may differ by at most {}; pixels whose intensity dips twice by more than {} of their contrast dropped; shadow planes {}{}",
                s.max_enter_leave.map_or("the manifest's limit (default 2 units)".to_string(), |m| format!("{m} {unit}")),
                s.second_dip.map_or("15 %".to_string(), |d| format!("{:.0} %", 100.0 * d)),
                if s.lamp_when_needed { "use the lamp only where the shadow edges alone do not fix them" } else { "all pass through the lamp" },
                s.fiducials.as_ref().map_or(String::new(), |f| format!("; reference planes from {}", relative_to(&cfg.out, f))),
            ),
        ));
    }
    if outcomes.len() > 1 {
        rows.push((
            "multi-view ICP".into(),
            if cfg.icp {
                "on: every view's pose refined by point-to-plane ICP against the others".into()
            } else {
                "off: the views placed by their poses as given".into()
            },
        ));
    }
    rows.push((
        "discontinuity filter".into(),
        cfg.discontinuity.map_or("off".into(), |f| {
            format!("a 4-neighbour farther than {} × the range marks a jump; {} pixel(s) around it dropped", f.max_jump_ratio, f.grow)
        }),
    ));
    rows.push((
        "voxel grid".into(),
        cfg.voxel.map_or("none: every point kept".into(), |v| {
            format!("{v} {unit} cells, one averaged point per cell")
        }),
    ));
    rows.push((
        "outlier filter".into(),
        cfg.outliers.map_or("off".into(), |f| {
            format!("drop object points whose mean distance to their {} nearest neighbours is over {}σ above the mean", f.k, f.std_ratio)
        }),
    ));
    let sg = &cfg.segmenter;
    rows.push((
        "segmentation".into(),
        format!(
            "at most {} support planes of at least {:.0} % of the points, RANSAC {} hypotheses (seed {}), cut at {}σ, clusters linked within {}× the spacing",
            sg.max_planes,
            100.0 * sg.min_plane_fraction,
            sg.ransac_iterations,
            sg.seed,
            sg.plane_sigma_factor,
            sg.cluster_spacing_factor
        ),
    ));
    rows.push((
        "fit points".into(),
        format!(
            "at most {} (voxel-grid averaged to an even density when there are more)",
            cfg.max_fit_points
        ),
    ));
    rows
}

/// The fitter's settings in words.
/// How the recognition search moved through the tree, in words.
fn search_words(search: genscan_fit::recognise::Search) -> String {
    use genscan_fit::recognise::Search;
    match search {
        Search::Greedy => {
            "greedy (the paper's: to the cheapest child while it beats its parent)".to_string()
        }
        Search::Beam { width } => {
            format!("beam search keeping the {width} cheapest nodes of each level; the cheapest node seen wins")
        }
        Search::Exhaustive => {
            "exhaustive (every reachable set of curves, pruned by cost bounds); the cheapest node wins".to_string()
        }
    }
}

fn fitter_words(o: &genscan_fit::recognise::FitOptions, sensors: &[Sensor]) -> String {
    use genscan_fit::objective::{Residual, RobustLoss};
    use genscan_fit::optimize::Optimizer;
    let search = search_words(o.search);
    let optimiser = match o.optimizer {
        Optimizer::ConjugateGradient => "conjugate gradients (the paper's)",
        Optimizer::LevenbergMarquardt => "Levenberg–Marquardt",
    };
    let residual = match o.final_residual {
        Residual::PointToPoint => "point to point (eq. 8)",
        Residual::PointToPlane => "along the model's normal (point to plane)",
    };
    let robust = match o.robust {
        RobustLoss::None => "plain least squares".to_string(),
        RobustLoss::Huber { delta } => format!("Huber loss beyond {delta} (unit size)"),
        RobustLoss::Trimmed { fraction } => {
            format!(
                "the farthest {:.0} % of the points left out",
                100.0 * fraction
            )
        }
    };
    let visibility = match &o.visibility {
        Some(_) => {
            let lit = sensors.iter().filter(|s| s.light.is_some()).count();
            format!(
                "on: model surface none of the {} view(s) could have measured (seen by the camera{}) is left out of the model→data half of Φ",
                sensors.len(),
                match lit {
                    0 => String::new(),
                    n if n == sensors.len() => " and lit by the view's projector or lamp".into(),
                    n => format!("; for {n} of them also lit by their projector or lamp"),
                }
            )
        }
        None => "off (the paper's Φ)".into(),
    };
    format!(
        "Q = {} (a level freeing a held global counts {} of a curve); search: {search}; optimiser: {optimiser}; {} × {} model samples while recognising, {} × {} when refining; τ = {}; smoothness K = {}; final residual {residual}; {robust}; cost {}; visibility {visibility}",
        o.q,
        o.global_level_weight,
        o.samples.0,
        o.samples.1,
        o.final_samples.0,
        o.final_samples.1,
        o.tau,
        o.smoothness_k,
        if o.floor_corrected_cost { "with D's floor taken out" } else { "the paper's D + N·Q" },
    )
}

/// Object points shown in the 3-D view at most (an even subsample): about
/// 200 kB of the page.
const VIEW_POINTS: usize = 15_000;

fn mesh_layer(
    name: &str,
    m: &genscan_fit::GenerativeModel,
    colour: [f64; 3],
    visible: bool,
) -> Layer {
    let t = m.tessellate(48, 48);
    Layer {
        name: name.into(),
        vertices: t
            .vertices
            .iter()
            .map(|&p| nalgebra::Point3::from(p))
            .collect(),
        kind: LayerKind::Mesh {
            triangles: t.triangles,
            colour: colour.map(|c| (c * 255.0) as u8),
        },
        visible,
    }
}

/// The 3-D view: the object's points by distance to the model (the
/// colours of the fit-quality pictures) or, with several views, by the view
/// that measured them; the model and, when known, the truth (hidden at
/// first).
fn scene3d(
    cfg: &ScanConfig,
    object: &PointCloud,
    dist: &[f64],
    hi: f64,
    fit: &FitResult,
    views: Option<&ViewLabels>,
) -> Scene3d {
    let pick = even_subsample(object.len(), VIEW_POINTS);
    let mut colourings = vec![Colouring {
        name: "distance to the model".into(),
        colours: pick
            .iter()
            .map(|&i| render::colormap(dist[i] / hi).map(|c| (c * 255.0) as u8))
            .collect(),
        legend: Vec::new(),
    }];
    if let Some(v) = views.filter(|v| v.of_point.len() == object.len()) {
        let colour = |k: usize| VIEW_COLOURS[k % VIEW_COLOURS.len()];
        colourings.push(Colouring {
            name: "view".into(),
            colours: pick.iter().map(|&i| colour(v.of_point[i])).collect(),
            legend: v
                .names
                .iter()
                .enumerate()
                .map(|(k, n)| (n.clone(), colour(k)))
                .collect(),
        });
    }
    let mut layers = vec![
        Layer {
            name: format!("object points ({} of {})", pick.len(), object.len()),
            vertices: pick.iter().map(|&i| object.points[i]).collect(),
            kind: LayerKind::Points { colourings },
            visible: true,
        },
        mesh_layer("recovered model", &fit.model, MODEL_COLOUR, true),
    ];
    if let Some(t) = &cfg.truth {
        layers.push(mesh_layer("ground truth", t, TRUTH_COLOUR, false));
    }
    Scene3d { layers }
}
