//! Plots of a model's final curves with their control points (the paper's
//! fig. 5), drawn with `plotters` on its bitmap backend. Text uses the
//! Noto Sans font shipped in the `ttf-noto-sans` crate through plotters'
//! `ab_glyph` feature, so no system font or fontconfig is needed.

use genscan_fit::hierarchy::Param;
use genscan_fit::{BSpline, GenerativeModel, SlotValue};
use image::RgbImage;
use plotters::prelude::*;

/// Registers the shipped font once (plotters looks fonts up by family name).
fn ensure_font() {
    static ONCE: std::sync::Once = std::sync::Once::new();
    ONCE.call_once(|| {
        // The font is valid TrueType; a failure would only lose the labels.
        let _ =
            plotters::style::register_font("sans-serif", FontStyle::Normal, ttf_noto_sans::REGULAR);
    });
}

/// Greville abscissae of an open cubic curve: where each control point
/// "sits" along the parameter (the mean of its three interior knots).
fn greville(c: &BSpline) -> Vec<f64> {
    (0..c.len())
        .map(|i| (c.knot(i as isize + 1) + c.knot(i as isize + 2) + c.knot(i as isize + 3)) / 3.0)
        .collect()
}

type PlotResult = Result<RgbImage, String>;

fn err<E: std::fmt::Display>(e: E) -> String {
    format!("plot: {e}")
}

fn padded(lo: f64, hi: f64) -> (f64, f64) {
    let span = (hi - lo).abs().max(1e-6);
    (lo - 0.08 * span, hi + 0.08 * span)
}

/// One curve slot as a picture: a scalar curve c(t) over its parameter with
/// the control polygon at the Greville abscissae, or a closed planar curve
/// (cross-section) in its plane with its control polygon.
pub fn plot_curve(
    name: &str,
    param: Param,
    curve: &BSpline,
    width: u32,
    height: u32,
) -> PlotResult {
    ensure_font();
    let mut buf = vec![255u8; (width * height * 3) as usize];
    {
        let root = BitMapBackend::with_buffer(&mut buf, (width, height)).into_drawing_area();
        root.fill(&WHITE).map_err(err)?;
        let n = 200;
        let curve_colour = RGBColor(31, 91, 168);
        let ctrl_colour = RGBColor(214, 96, 20);
        let pname = match param {
            Param::U => "u",
            Param::V => "v",
        };
        if curve.dim == 2 {
            let pts: Vec<(f64, f64)> = (0..=n)
                .map(|i| {
                    let p = curve.eval(i as f64 / n as f64);
                    (p[0], p[1])
                })
                .collect();
            let ctrl: Vec<(f64, f64)> = curve.control.chunks(2).map(|c| (c[0], c[1])).collect();
            let all = pts.iter().chain(&ctrl);
            let (x0, x1) = all
                .clone()
                .fold((f64::INFINITY, f64::NEG_INFINITY), |a, p| {
                    (a.0.min(p.0), a.1.max(p.0))
                });
            let (y0, y1) = all.fold((f64::INFINITY, f64::NEG_INFINITY), |a, p| {
                (a.0.min(p.1), a.1.max(p.1))
            });
            // Same scale on both axes so the section keeps its shape.
            let half = ((x1 - x0).max(y1 - y0) / 2.0) * 1.1;
            let (cx, cy) = ((x0 + x1) / 2.0, (y0 + y1) / 2.0);
            let mut chart = ChartBuilder::on(&root)
                .caption(
                    format!(
                        "{name}({pname}) — closed curve, {} control points",
                        ctrl.len()
                    ),
                    ("sans-serif", 16),
                )
                .margin(8)
                .x_label_area_size(28)
                .y_label_area_size(44)
                .build_cartesian_2d(cx - half..cx + half, cy - half..cy + half)
                .map_err(err)?;
            chart
                .configure_mesh()
                .x_desc("x")
                .y_desc("y")
                .label_style(("sans-serif", 12))
                .draw()
                .map_err(err)?;
            let mut poly = ctrl.clone();
            poly.push(ctrl[0]);
            chart
                .draw_series(LineSeries::new(poly, ctrl_colour.mix(0.6).stroke_width(1)))
                .map_err(err)?;
            chart
                .draw_series(LineSeries::new(pts, curve_colour.stroke_width(2)))
                .map_err(err)?;
            chart
                .draw_series(
                    ctrl.iter()
                        .map(|&p| Circle::new(p, 4, ctrl_colour.filled())),
                )
                .map_err(err)?;
        } else {
            let pts: Vec<(f64, f64)> = (0..=n)
                .map(|i| {
                    let t = i as f64 / n as f64;
                    (t, curve.eval(t)[0])
                })
                .collect();
            let g = greville(curve);
            let ctrl: Vec<(f64, f64)> = g
                .iter()
                .zip(&curve.control)
                .map(|(&t, &c)| (t, c))
                .collect();
            let (y0, y1) = pts
                .iter()
                .chain(&ctrl)
                .fold((f64::INFINITY, f64::NEG_INFINITY), |a, p| {
                    (a.0.min(p.1), a.1.max(p.1))
                });
            let (y0, y1) = padded(y0, y1);
            let mut chart = ChartBuilder::on(&root)
                .caption(
                    format!("{name}({pname}) — {} control points", ctrl.len()),
                    ("sans-serif", 16),
                )
                .margin(8)
                .x_label_area_size(28)
                .y_label_area_size(52)
                .build_cartesian_2d(-0.02f64..1.02f64, y0..y1)
                .map_err(err)?;
            chart
                .configure_mesh()
                .x_desc(pname)
                .y_desc(name)
                .label_style(("sans-serif", 12))
                .draw()
                .map_err(err)?;
            chart
                .draw_series(LineSeries::new(
                    ctrl.clone(),
                    ctrl_colour.mix(0.6).stroke_width(1),
                ))
                .map_err(err)?;
            chart
                .draw_series(LineSeries::new(pts, curve_colour.stroke_width(2)))
                .map_err(err)?;
            chart
                .draw_series(
                    ctrl.iter()
                        .map(|&p| Circle::new(p, 4, ctrl_colour.filled())),
                )
                .map_err(err)?;
        }
        root.present().map_err(err)?;
    }
    RgbImage::from_raw(width, height, buf).ok_or_else(|| "plot buffer size".into())
}

/// Every curve slot of a model, plotted: (slot name, picture).
pub fn plot_model_curves(model: &GenerativeModel) -> Result<Vec<(String, RgbImage)>, String> {
    let mut out = Vec::new();
    for (spec, value) in model.hierarchy.slots.iter().zip(&model.slots) {
        if let SlotValue::Curve(c) = value {
            let (w, h) = if c.dim == 2 { (380, 380) } else { (460, 300) };
            out.push((
                spec.name.clone(),
                plot_curve(&spec.name, spec.param, c, w, h)?,
            ));
        }
    }
    Ok(out)
}

/// A picture with its colour scale under it: a bar of
/// [`super::render::colormap`] over `lo..hi`, ticks and `label` (what the
/// colour means, with its unit), as wide as the picture (at least 260 px).
pub fn with_colour_bar(img: &RgbImage, lo: f64, hi: f64, label: &str) -> PlotResult {
    let w = img.width().max(260);
    let bar = colour_bar(lo, hi, label, w, 58)?;
    let mut out = RgbImage::from_pixel(w, img.height() + bar.height(), image::Rgb([255, 255, 255]));
    image::imageops::replace(&mut out, img, ((w - img.width()) / 2) as i64, 0);
    image::imageops::replace(&mut out, &bar, 0, img.height() as i64);
    Ok(out)
}

/// A bar of the colour map over `lo..hi` with ticks and `label` under it.
pub fn colour_bar(lo: f64, hi: f64, label: &str, width: u32, height: u32) -> PlotResult {
    ensure_font();
    let mut buf = vec![255u8; (width * height * 3) as usize];
    {
        let root = BitMapBackend::with_buffer(&mut buf, (width, height)).into_drawing_area();
        root.fill(&WHITE).map_err(err)?;
        let mut chart = ChartBuilder::on(&root)
            .margin(6)
            .x_label_area_size(30)
            .build_cartesian_2d(lo..hi.max(lo + 1e-9), 0.0..1.0)
            .map_err(err)?;
        chart
            .configure_mesh()
            .disable_y_mesh()
            .disable_y_axis()
            .disable_x_mesh()
            .x_desc(label)
            .label_style(("sans-serif", 12))
            .draw()
            .map_err(err)?;
        let n = 120;
        let step = (hi - lo) / n as f64;
        chart
            .draw_series((0..n).map(|i| {
                let c = super::render::colormap(i as f64 / (n - 1) as f64);
                let col = RGBColor(
                    (c[0] * 255.0) as u8,
                    (c[1] * 255.0) as u8,
                    (c[2] * 255.0) as u8,
                );
                Rectangle::new(
                    [
                        (lo + i as f64 * step, 0.0),
                        (lo + (i + 1) as f64 * step, 1.0),
                    ],
                    col.filled(),
                )
            }))
            .map_err(err)?;
        root.present().map_err(err)?;
    }
    RgbImage::from_raw(width, height, buf).ok_or_else(|| "plot buffer size".into())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn curves_of_the_truth_banana_plot_with_text() {
        let plots = plot_model_curves(&genscan_fit::truth::banana()).unwrap();
        assert_eq!(plots.len(), 3);
        for (name, img) in &plots {
            // Something other than white was drawn: curve, points and labels.
            let dark = img.pixels().filter(|p| p.0.iter().all(|&c| c < 80)).count();
            assert!(
                dark > 200,
                "{name}: only {dark} dark pixels (no axes or text?)"
            );
        }
    }
}
