//! The scan report: one self-contained HTML file (every picture embedded as
//! a base64 PNG data URI) that opens in any browser. Sections: summary,
//! inputs and decoded maps per capture, range images, the merged cloud and
//! its segmentation, the recognition tree drawn like the paper's fig. 8
//! (thumbnail, D and C at every node, the chosen path highlighted), the
//! final curves with their control points (fig. 5), the data coloured by
//! distance to the model, timings and parameters; near the top an
//! interactive 3-D view ([`viewer`]) of the data, the model and the truth.
//! Large pictures show small and open full size on a click; the long
//! tables fold away, so a report stays a few screens long.

pub mod plot;
pub mod render;
pub mod viewer;

use base64::Engine;
use image::RgbImage;

/// A picture with a title and a caption.
#[derive(Debug, Clone)]
pub struct Figure {
    pub title: String,
    pub image: RgbImage,
    pub caption: String,
}

impl Figure {
    pub fn new(title: impl Into<String>, image: RgbImage, caption: String) -> Figure {
        Figure {
            title: title.into(),
            image,
            caption,
        }
    }
}

/// One capture's part of the report.
#[derive(Debug, Clone)]
pub struct CaptureSection {
    pub name: String,
    pub kind: String,
    pub summary: String,
    pub frames: Vec<Figure>,
    pub maps: Vec<Figure>,
    pub range: Figure,
}

/// A node of the recognition tree.
#[derive(Debug, Clone)]
pub struct TreeNode {
    pub parent: Option<usize>,
    pub label: String,
    pub d: f64,
    pub cost: f64,
    pub parameters: usize,
    pub seconds: f64,
    pub chosen: bool,
    pub thumbnail: Option<RgbImage>,
}

/// Everything the report shows.
#[derive(Debug, Clone)]
pub struct ScanReport {
    pub title: String,
    /// The few numbers shown large at the top: (what, short value).
    pub headline: Vec<(String, String)>,
    /// The summary table: (what, value in full).
    pub summary: Vec<(String, String)>,
    pub captures: Vec<CaptureSection>,
    pub cloud: Vec<Figure>,
    pub segmentation: String,
    pub tree: Vec<TreeNode>,
    pub q: f64,
    /// How the search moved through the tree, in words.
    pub search: String,
    pub model: Vec<Figure>,
    pub curves: Vec<Figure>,
    pub distance: Vec<Figure>,
    pub distance_summary: String,
    /// (stage, seconds, detail).
    pub timings: Vec<(String, f64, String)>,
    pub parameters: Vec<(String, String)>,
    /// Files beside the report: (name, what it holds).
    pub files: Vec<(String, String)>,
    /// The interactive 3-D view's layers (none: no 3-D view).
    pub scene: Option<viewer::Scene3d>,
}

/// Escapes text for HTML.
pub fn esc(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

/// An image as a data URI.
pub fn data_uri(img: &RgbImage) -> String {
    format!(
        "data:image/png;base64,{}",
        base64::engine::general_purpose::STANDARD.encode(render::png_bytes(img))
    )
}

fn img_tag(img: &RgbImage, alt: &str) -> String {
    format!(
        "<img src=\"{}\" width=\"{}\" height=\"{}\" alt=\"{}\">",
        data_uri(img),
        img.width(),
        img.height(),
        esc(alt)
    )
}

/// Pictures wider than this show at this width and open full size on a
/// click.
const SMALL_WIDTH: u32 = 200;

/// A caption longer than this under a small picture would stretch its row
/// down; it goes below the row instead, where it has the page's width.
const SHORT_CAPTION: usize = 60;

fn figure(f: &Figure, caption_below: bool) -> String {
    let cap = if f.caption.is_empty() || caption_below {
        format!("<b>{}</b>", esc(&f.title))
    } else {
        format!("<b>{}</b><br>{}", esc(&f.title), esc(&f.caption))
    };
    let zoom = if f.image.width() > SMALL_WIDTH {
        " class=\"zoom\" title=\"click to open full size\""
    } else {
        ""
    };
    format!(
        "<figure{zoom}>{}<figcaption>{cap}</figcaption></figure>\n",
        img_tag(&f.image, &f.title)
    )
}

/// A row of pictures. Long captions of small pictures are set below the
/// row, each after its picture's title.
fn figures(fs: &[Figure]) -> String {
    let below =
        |f: &Figure| f.image.width() > SMALL_WIDTH && f.caption.chars().count() > SHORT_CAPTION;
    let mut s = format!(
        "<div class=\"row\">\n{}</div>\n",
        fs.iter().map(|f| figure(f, below(f))).collect::<String>()
    );
    let long: Vec<String> = fs
        .iter()
        .filter(|f| below(f))
        .map(|f| format!("<b>{}</b>: {}", esc(&f.title), esc(&f.caption)))
        .collect();
    if !long.is_empty() {
        s += &format!("<p class=\"captions\">{}</p>\n", long.join(" · "));
    }
    s
}

/// The 3-D view: a canvas, one checkbox per layer, the scene's JSON.
fn view3d_html(scene: &viewer::Scene3d) -> String {
    let Some(json) = scene.to_json() else {
        return String::new();
    };
    format!(
        "<h2 id=\"view\">3-D view</h2>\n\
         <div class=\"view3d\"><canvas id=\"view3d\" width=\"680\" height=\"400\" style=\"background:{bg}\"></canvas>\
         <div class=\"layers\"><p class=\"note\">Drag to turn, scroll to zoom, double-click to reset; the boxes show or hide each layer. \
         The cloud is subsampled for the page; the full data are in the files beside this report.</p><div id=\"layers3d\"></div></div></div>\n\
         <script type=\"application/json\" id=\"scene3d\">{json}</script>\n",
        bg = viewer::BACKGROUND
    )
}

fn table(rows: &[(String, String)]) -> String {
    let mut s = String::from("<table class=\"kv\">\n");
    for (k, v) in rows {
        s += &format!("<tr><th>{}</th><td>{}</td></tr>\n", esc(k), esc(v));
    }
    s + "</table>\n"
}

/// The recognition tree as nested lists drawn as an org chart (fig. 8).
fn tree_html(nodes: &[TreeNode]) -> String {
    fn node(nodes: &[TreeNode], i: usize, out: &mut String) {
        let n = &nodes[i];
        let thumb = n
            .thumbnail
            .as_ref()
            .map(|t| img_tag(t, &n.label))
            .unwrap_or_default();
        *out += &format!(
            "<li><div class=\"node{}\">{thumb}<div class=\"label\">{}</div><div class=\"dc\">D {:.4} · C {:.4}</div><div class=\"meta\">{} params · {:.1} s</div></div>",
            if n.chosen { " chosen" } else { "" },
            esc(&n.label),
            n.d,
            n.cost,
            n.parameters,
            n.seconds
        );
        let kids: Vec<usize> = (0..nodes.len())
            .filter(|&j| nodes[j].parent == Some(i))
            .collect();
        if !kids.is_empty() {
            *out += "<ul>";
            for k in kids {
                node(nodes, k, out);
            }
            *out += "</ul>";
        }
        *out += "</li>";
    }
    let mut s = String::from("<div class=\"tree\"><ul>");
    if let Some(root) = nodes.iter().position(|n| n.parent.is_none()) {
        node(nodes, root, &mut s);
    }
    s + "</ul></div>\n"
}

const STYLE: &str = r#"
body { font-family: system-ui, -apple-system, "Segoe UI", Roboto, sans-serif; margin: 0 auto; max-width: 1240px; padding: 16px 24px 48px; color: #1d232b; background: #fafbfc; }
h1 { font-size: 26px; margin: 8px 0 4px; }
h2 { font-size: 20px; margin: 32px 0 8px; padding-bottom: 4px; border-bottom: 2px solid #d8dee6; }
h3 { font-size: 16px; margin: 18px 0 6px; }
p.note { color: #4a5563; margin: 4px 0 10px; max-width: 980px; }
.row { display: flex; flex-wrap: wrap; gap: 14px; align-items: flex-start; }
figure { margin: 0; background: #fff; border: 1px solid #dde2e8; border-radius: 6px; padding: 6px; }
figure img { display: block; max-width: 100%; height: auto; image-rendering: auto; }
figcaption { font-size: 12.5px; color: #3a4350; margin-top: 4px; max-width: 480px; }
table.kv { border-collapse: collapse; font-size: 14px; background: #fff; }
table.kv th { text-align: left; padding: 4px 14px 4px 8px; vertical-align: top; color: #3a4350; white-space: nowrap; border-bottom: 1px solid #eceff3; }
table.kv td { padding: 4px 8px; border-bottom: 1px solid #eceff3; }
table.times td.s { text-align: right; font-variant-numeric: tabular-nums; white-space: nowrap; }
.headline { display: flex; gap: 18px; flex-wrap: wrap; margin: 10px 0 4px; }
.headline div { background: #fff; border: 1px solid #dde2e8; border-radius: 6px; padding: 8px 14px; }
.headline b { display: block; font-size: 20px; }
.pair { display: flex; flex-wrap: wrap; gap: 0 28px; align-items: flex-start; }
.pair > section { min-width: 0; max-width: 100%; }
.pair > .modelbox { flex: 1 1 420px; }
.tree { overflow-x: auto; padding: 8px 0 16px; }
.tree > ul { width: max-content; margin: 0 auto; }
.tree ul { padding-top: 12px; position: relative; display: flex; justify-content: center; margin: 0; padding-left: 0; }
.tree li { list-style: none; position: relative; padding: 12px 4px 0; text-align: center; }
.tree li::before, .tree li::after { content: ""; position: absolute; top: 0; right: 50%; width: 50%; height: 12px; border-top: 2px solid #b9c1cc; }
.tree li::after { right: auto; left: 50%; border-left: 2px solid #b9c1cc; }
.tree li:only-child::before, .tree li:only-child::after { display: none; }
.tree li:only-child { padding-top: 0; }
.tree li:first-child::before, .tree li:last-child::after { border: 0 none; }
.tree li:last-child::before { border-right: 2px solid #b9c1cc; }
.tree ul ul::before { content: ""; position: absolute; top: 0; left: 50%; height: 12px; border-left: 2px solid #b9c1cc; }
.tree > ul { padding-top: 0; }
.node { display: inline-block; background: #fff; border: 2px solid #c9d0d9; border-radius: 8px; padding: 6px; min-width: 124px; opacity: 0.78; }
.node.chosen { border: 3px solid #e07b1a; background: #fff6ec; opacity: 1; box-shadow: 0 1px 6px rgba(224,123,26,0.35); }
.node .label { font-weight: 600; font-size: 13.5px; margin-top: 3px; }
.node .dc { font-size: 12.5px; font-variant-numeric: tabular-nums; }
.node .meta { font-size: 11.5px; color: #5b6573; }
.legend span { display: inline-block; padding: 1px 8px; border-radius: 4px; margin-right: 8px; font-size: 13px; }
code { background: #eef1f5; padding: 1px 4px; border-radius: 3px; }
figure.zoom img { max-width: 200px; cursor: zoom-in; }
figure.zoom figcaption { max-width: 200px; }
p.captions { font-size: 12.5px; color: #3a4350; margin: 6px 0 0; max-width: 1190px; }
figure.zoom.big img { max-width: 100%; cursor: zoom-out; }
figure.zoom.big figcaption { max-width: 480px; }
.view3d { display: flex; gap: 14px; align-items: flex-start; }
.view3d .layers { max-width: 380px; }
.view3d canvas { border: 1px solid #dde2e8; border-radius: 6px; cursor: grab; max-width: 100%; touch-action: none; }
.layers label { display: block; font-size: 14px; margin: 4px 0; }
.layers .colourings { margin-left: 22px; }
.layers .colourings label { font-size: 13px; }
.layers .legend span { color: #fff; text-shadow: 0 0 2px #000; margin: 2px 4px 2px 0; }
details { margin: 6px 0; }
details > summary { cursor: pointer; font-weight: 600; }
@media print { figure.zoom img { max-width: 100%; } details { display: block; } }
"#;

/// The whole report as one HTML document.
pub fn to_html(r: &ScanReport) -> String {
    let mut s = String::with_capacity(1 << 20);
    s += "<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n";
    s += &format!(
        "<title>{}</title>\n<style>{STYLE}</style>\n</head>\n<body>\n",
        esc(&r.title)
    );
    s += &format!("<h1>{}</h1>\n", esc(&r.title));
    // Headline numbers first: what a reader wants to know at a glance.
    s += "<div class=\"headline\">";
    for (k, v) in &r.headline {
        s += &format!("<div>{}<b>{}</b></div>", esc(k), esc(v));
    }
    s += "</div>\n";
    s += &table(&r.summary);
    s += "<p class=\"note\">Contents: <a href=\"#view\">3-D view</a> · <a href=\"#inputs\">inputs and decoding</a> · <a href=\"#cloud\">cloud and segmentation</a> · <a href=\"#tree\">recognition tree</a> · <a href=\"#model\">model and curves</a> · <a href=\"#distance\">fit quality</a> · <a href=\"#times\">timings and parameters</a></p>\n";

    if let Some(scene) = &r.scene {
        s += &view3d_html(scene);
    }

    s += "<h2 id=\"inputs\">Inputs and decoding</h2>\n";
    s += &captures_html(&r.captures);

    s += "<h2 id=\"cloud\">Merged cloud and segmentation</h2>\n";
    s += &format!(
        "<details><summary>How the object was separated, in numbers</summary><p class=\"note\">The object is separated from its support: the dominant planes (RANSAC, refined by least squares; \
         points within a few noise σ removed, σ from the MAD of the plane's inliers), then the largest connected cluster \
         above them is kept. This scan: {}</p></details>\n",
        esc(&r.segmentation)
    );
    s += &figures(&r.cloud);

    // The tree and the model side by side when the tree is narrow; a wide
    // tree takes the whole width and the model follows below it.
    s += "<div class=\"pair\"><section class=\"treebox\">\n<h2 id=\"tree\">Recognition tree</h2>\n";
    s += &format!(
        "<details><summary>How to read the tree</summary><p class=\"note\">As in fig. 8 of Ramamoorthi &amp; Arvo (1999): each node is a model with one more parameter turned \
         into a curve; D is the error of fit (eq. 5) and C its cost (eq. 1, Q = {}): D + N·Q, or with the floor-corrected cost \
         (the default) D less the floor F that the true surface would score on these data, + N·Q, N the level (a level that \
         only frees a held global, such as a superquadric's taper, counts as a fraction of a curve); all at unit size (major axis \
         spanning [−1, 1]). Search: {}; the chosen path is outlined \
         in orange.</p></details>\n",
        r.q,
        esc(&r.search)
    );
    s += &tree_html(&r.tree);
    s += "</section>\n<section class=\"modelbox\">\n<h2 id=\"model\">Recovered model and its curves</h2>\n";
    s += "<p class=\"note\">The model, then every curve of the final model (as fig. 5): the curve in blue, its control points in orange joined by the control polygon (scalar curves: control points at their Greville abscissae).</p>\n";
    let mut row = r.model.clone();
    row.extend(r.curves.iter().cloned());
    s += &figures(&row);
    s += "</section></div>\n";

    s += "<h2 id=\"distance\">Fit quality: data coloured by distance to the model</h2>\n";
    s += &format!("<p class=\"note\">{}</p>\n", esc(&r.distance_summary));
    s += &figures(&r.distance);

    let total: f64 = r.timings.iter().map(|t| t.1).sum();
    s += &format!(
        "<h2 id=\"times\">Timings, parameters and files</h2>\n<details><summary>Timings of {} stages ({total:.1} s)</summary>\n<table class=\"kv times\">\n",
        r.timings.len()
    );
    for (name, secs, detail) in &r.timings {
        s += &format!(
            "<tr><th>{}</th><td class=\"s\">{secs:.2} s</td><td>{}</td></tr>\n",
            esc(name),
            esc(detail)
        );
    }
    s += "</table>\n</details>\n<details><summary>Parameters</summary>\n";
    s += &table(&r.parameters);
    s += "</details>\n";
    s += &format!(
        "<details><summary>Files beside this report ({})</summary>\n<table class=\"kv\">\n",
        r.files.len()
    );
    for (f, what) in &r.files {
        s += &format!(
            "<tr><th><a href=\"{0}\">{0}</a></th><td>{1}</td></tr>\n",
            esc(f),
            esc(what)
        );
    }
    s += &format!(
        "</table>\n</details>\n<script>{}</script>\n</body>\n</html>\n",
        viewer::VIEWER_JS
    );
    s
}

/// The inputs section: the first capture of each kind in full (frames,
/// decoded maps, range image); further views of a kind look like their
/// first, so they share one row of range images, their numbers folded.
fn captures_html(captures: &[CaptureSection]) -> String {
    let mut s = String::new();
    let mut further: Vec<&CaptureSection> = Vec::new();
    for (i, c) in captures.iter().enumerate() {
        if captures[..i].iter().any(|p| p.kind == c.kind) {
            further.push(c);
            continue;
        }
        s += &format!(
            "<h3>{} — {}</h3>\n<p class=\"note\">{}</p>\n",
            esc(&c.name),
            esc(&c.kind),
            esc(&c.summary)
        );
        s += &figures(&c.frames);
        s += "<p class=\"note\">Decoded maps (false colour, each with its scale) and the triangulated range image:</p>\n";
        let mut maps = c.maps.clone();
        maps.push(c.range.clone());
        s += &figures(&maps);
    }
    if !further.is_empty() {
        s += &format!("<h3>Further views ({})</h3>\n", further.len());
        let ranges: Vec<Figure> = further
            .iter()
            .map(|c| Figure {
                title: format!("{}: range image", c.name),
                caption: String::new(),
                ..c.range.clone()
            })
            .collect();
        s += &figures(&ranges);
        s += "<details><summary>Decoding numbers of each further view</summary>\n";
        let rows: Vec<(String, String)> = further
            .iter()
            .map(|c| (c.name.clone(), c.summary.clone()))
            .collect();
        s += &table(&rows);
        s += "</details>\n";
    }
    s
}
