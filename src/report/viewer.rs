//! The report's interactive 3-D view: layers (clouds, meshes) packed as
//! JSON into the page and drawn by the small canvas renderer of
//! `viewer.js`, embedded in the page too, so the one HTML file turns the
//! result around offline. Positions are quantised to 16 bits over the
//! scene's box (under 3 µm on a 150 mm object) and base64-encoded.

use base64::Engine;
use nalgebra::Point3;
use serde_json::json;

/// The renderer, embedded in every report that has a 3-D view.
pub const VIEWER_JS: &str = include_str!("viewer.js");

/// Background of the 3-D canvas (CSS colour).
pub const BACKGROUND: &str = "#f3f5f8";

/// What a layer draws.
#[derive(Debug, Clone, PartialEq)]
pub enum LayerKind {
    /// Each vertex a small square in its own colour; the first colouring
    /// shows at first, the others are offered beside it.
    Points { colourings: Vec<Colouring> },
    /// Triangles in one colour, shaded.
    Mesh {
        triangles: Vec<[u32; 3]>,
        colour: [u8; 3],
    },
}

/// One way to colour a points layer: a colour per vertex, and what the
/// colours mean (a scale's caption, or swatches named one by one).
#[derive(Debug, Clone, PartialEq)]
pub struct Colouring {
    pub name: String,
    pub colours: Vec<[u8; 3]>,
    /// Named swatches (e.g. one per view); empty for a continuous scale.
    pub legend: Vec<(String, [u8; 3])>,
}

/// One thing to show, with a checkbox of its own.
#[derive(Debug, Clone, PartialEq)]
pub struct Layer {
    pub name: String,
    pub vertices: Vec<Point3<f64>>,
    pub kind: LayerKind,
    pub visible: bool,
}

/// Everything the 3-D view shows, in one frame.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Scene3d {
    pub layers: Vec<Layer>,
}

/// At most `max` of `n` indices, evenly spread (all when n ≤ max).
pub fn even_subsample(n: usize, max: usize) -> Vec<usize> {
    if n <= max || max == 0 {
        return (0..n).collect();
    }
    (0..max).map(|k| k * n / max).collect()
}

fn b64(bytes: &[u8]) -> String {
    base64::engine::general_purpose::STANDARD.encode(bytes)
}

impl Scene3d {
    /// The scene as the JSON `viewer.js` reads, safe inside a `<script>`
    /// element. `None` when no layer has a vertex.
    pub fn to_json(&self) -> Option<String> {
        let all: Vec<Point3<f64>> = self
            .layers
            .iter()
            .flat_map(|l| l.vertices.iter().copied())
            .filter(|p| p.coords.iter().all(|c| c.is_finite()))
            .collect();
        let (centre, radius) = super::render::bounding_sphere(&all)?;
        let (mut lo, mut hi) = (all[0], all[0]);
        for p in &all {
            lo = lo.inf(p);
            hi = hi.sup(p);
        }
        let span = (hi - lo).map(|s| s.max(1e-9));
        let layers: Vec<serde_json::Value> = self
            .layers
            .iter()
            .map(|l| {
                let q: Vec<u8> = l
                    .vertices
                    .iter()
                    .flat_map(|p| {
                        (0..3).map(move |k| {
                            let t = ((p[k] - lo[k]) / span[k]).clamp(0.0, 1.0);
                            (t * 65535.0).round() as u16
                        })
                    })
                    .flat_map(u16::to_le_bytes)
                    .collect();
                let mut v = json!({
                    "name": l.name,
                    "visible": l.visible,
                    "positions": b64(&q),
                });
                match &l.kind {
                    LayerKind::Points { colourings } => {
                        v["kind"] = json!("points");
                        v["colorings"] = colourings
                            .iter()
                            .map(|c| {
                                json!({
                                    "name": c.name,
                                    "colors": b64(&c.colours.concat()),
                                    "legend": c.legend,
                                })
                            })
                            .collect();
                    }
                    LayerKind::Mesh { triangles, colour } => {
                        v["kind"] = json!("mesh");
                        v["color"] = json!(colour);
                        let idx: Vec<u8> = triangles
                            .iter()
                            .flatten()
                            .flat_map(|i| i.to_le_bytes())
                            .collect();
                        v["indices"] = json!(b64(&idx));
                    }
                }
                v
            })
            .collect();
        let doc = json!({
            "box": { "min": [lo.x, lo.y, lo.z], "max": [hi.x, hi.y, hi.z] },
            "centre": [centre.x, centre.y, centre.z],
            "radius": radius,
            "yaw": 0.6,
            "pitch": 0.45,
            "background": BACKGROUND,
            "layers": layers,
        });
        // "</" would end the <script> element early.
        Some(doc.to_string().replace("</", "<\\/"))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_scene_packs_every_layer_and_its_box() {
        let s = Scene3d {
            layers: vec![
                Layer {
                    name: "cloud </script>".into(),
                    vertices: vec![Point3::new(0.0, 0.0, 100.0), Point3::new(10.0, 5.0, 120.0)],
                    kind: LayerKind::Points {
                        colourings: vec![
                            Colouring {
                                name: "distance".into(),
                                colours: vec![[255, 0, 0], [0, 0, 255]],
                                legend: Vec::new(),
                            },
                            Colouring {
                                name: "view".into(),
                                colours: vec![[1, 2, 3], [4, 5, 6]],
                                legend: vec![("view 0".into(), [1, 2, 3])],
                            },
                        ],
                    },
                    visible: true,
                },
                Layer {
                    name: "model".into(),
                    vertices: vec![
                        Point3::new(0.0, 0.0, 100.0),
                        Point3::new(1.0, 0.0, 100.0),
                        Point3::new(0.0, 1.0, 100.0),
                    ],
                    kind: LayerKind::Mesh {
                        triangles: vec![[0, 1, 2]],
                        colour: [200, 150, 100],
                    },
                    visible: false,
                },
            ],
        };
        let text = s.to_json().unwrap();
        assert!(!text.contains("</"), "{text}");
        let v: serde_json::Value = serde_json::from_str(&text).unwrap();
        assert_eq!(v["box"]["max"][2], 120.0);
        let pos = base64::engine::general_purpose::STANDARD
            .decode(v["layers"][0]["positions"].as_str().unwrap())
            .unwrap();
        // Two points, three u16 each; the second is the box's far corner.
        assert_eq!(pos.len(), 12);
        assert_eq!(&pos[6..], &[255u8; 6]);
        let idx = base64::engine::general_purpose::STANDARD
            .decode(v["layers"][1]["indices"].as_str().unwrap())
            .unwrap();
        assert_eq!(idx.len(), 12);
        let by_view = &v["layers"][0]["colorings"][1];
        assert_eq!(by_view["legend"][0][0], "view 0");
        let cols = base64::engine::general_purpose::STANDARD
            .decode(by_view["colors"].as_str().unwrap())
            .unwrap();
        assert_eq!(cols, vec![1, 2, 3, 4, 5, 6]);
        assert_eq!(v["layers"][1]["visible"], false);
        assert!(Scene3d::default().to_json().is_none());
        assert_eq!(even_subsample(10, 4), vec![0, 2, 5, 7]);
        assert_eq!(even_subsample(3, 4), vec![0, 1, 2]);
    }
}
