//! `scene/top_view.png`: the scene seen from above, to choose a target from.
//!
//! Ground points grey, every cluster in its own colour (the target red, drawn
//! last), each cluster's 2-D bounding box with its id (the 40 largest, and
//! the target's always), a scale bar in metres and the axes' directions
//! (x east, y north, local frame). Points are single pixels, drawn in the
//! order ground, obstacles, target, so the target is never hidden.

use std::path::Path;

use plotters::prelude::*;

use super::pipeline::Scene;
use crate::output::{write_atomic, OutputError};

/// Clusters that get a box and an id (largest first); the target always does.
pub const LABELLED_CLUSTERS: usize = 40;

const WIDTH_PX: u32 = 1400;
const MARGIN_PX: f64 = 40.0;
const TITLE_PX: f64 = 40.0;

/// A "nice" scale bar length (1, 2 or 5 × 10^k metres) of about a fifth of
/// `extent_m`.
pub fn scale_bar_m(extent_m: f64) -> f64 {
    let target = (extent_m / 5.0).max(1e-3);
    let p = 10f64.powf(target.log10().floor());
    [5.0, 2.0, 1.0]
        .into_iter()
        .map(|k| k * p)
        .find(|&v| v <= target)
        .unwrap_or(p)
}

/// A distinct colour per index (golden-angle hue walk).
pub fn palette(i: usize) -> [u8; 3] {
    let h = (i as f64 * 137.507_764) % 360.0;
    let (s, v) = (0.75, 0.95);
    let c = v * s;
    let x = c * (1.0 - ((h / 60.0) % 2.0 - 1.0).abs());
    let (r, g, b) = match (h / 60.0) as u32 {
        0 => (c, x, 0.0),
        1 => (x, c, 0.0),
        2 => (0.0, c, x),
        3 => (0.0, x, c),
        4 => (x, 0.0, c),
        _ => (c, 0.0, x),
    };
    let m = v - c;
    [
        ((r + m) * 255.0) as u8,
        ((g + m) * 255.0) as u8,
        ((b + m) * 255.0) as u8,
    ]
}

/// Draws the top view of `scene` (with its target when it has one) and writes
/// it to `path` as PNG, atomically.
pub fn write_top_view(scene: &Scene, path: &Path) -> Result<(), OutputError> {
    let fail = |message: String| OutputError::Serialise {
        path: path.to_path_buf(),
        message,
    };
    crate::font::register().map_err(|e| fail(e.to_string()))?;
    let Some((lo, hi)) = scene.cloud.bounds_m() else {
        return Err(fail("the scene has no points to draw".into()));
    };
    let (dx, dy) = ((hi.x - lo.x).max(1e-3), (hi.y - lo.y).max(1e-3));
    let plot_w = WIDTH_PX as f64 - 2.0 * MARGIN_PX;
    let scale = plot_w / dx;
    let plot_h = (dy * scale).clamp(200.0, 2400.0);
    let scale = scale.min(plot_h / dy);
    let height_px = (plot_h + 2.0 * MARGIN_PX + TITLE_PX).ceil() as u32;
    let to_px = |x: f64, y: f64| -> (i32, i32) {
        (
            (MARGIN_PX + (x - lo.x) * scale).round() as i32,
            (TITLE_PX + MARGIN_PX + (hi.y - y) * scale).round() as i32,
        )
    };
    let mut buf = vec![255u8; (WIDTH_PX * height_px * 3) as usize];
    {
        let root = BitMapBackend::with_buffer(&mut buf, (WIDTH_PX, height_px)).into_drawing_area();
        let draw = |e: DrawingAreaErrorKind<_>| fail(e.to_string());
        let target: std::collections::BTreeSet<usize> =
            scene.target.cluster_ids.iter().copied().collect();
        let colour = |id: usize| {
            if target.contains(&id) {
                RGBColor(220, 20, 20)
            } else {
                let c = palette(id + 1);
                RGBColor(c[0], c[1], c[2])
            }
        };
        for &i in &scene.ground {
            let p = scene.cloud.positions_m[i];
            root.draw_pixel(to_px(p.x, p.y), &RGBColor(175, 175, 175))
                .map_err(draw)?;
        }
        let order = scene
            .clusters
            .iter()
            .filter(|c| !target.contains(&c.id))
            .chain(scene.clusters.iter().filter(|c| target.contains(&c.id)));
        for c in order.clone() {
            let col = colour(c.id);
            for &i in &c.indices {
                let p = scene.cloud.positions_m[i];
                root.draw_pixel(to_px(p.x, p.y), &col).map_err(draw)?;
            }
        }
        for c in order {
            let is_target = target.contains(&c.id);
            if c.id >= LABELLED_CLUSTERS && !is_target {
                continue;
            }
            let col = colour(c.id);
            let a = to_px(c.min_m[0], c.max_m[1]);
            let b = to_px(c.max_m[0], c.min_m[1]);
            let stroke = if is_target { 3 } else { 1 };
            root.draw(&Rectangle::new([a, b], col.stroke_width(stroke)))
                .map_err(draw)?;
            let label = if is_target {
                format!("#{} target", c.id)
            } else {
                format!("#{}", c.id)
            };
            let size = if is_target { 20 } else { 14 };
            root.draw(&Text::new(
                label,
                (a.0 + 2, a.1 + 2),
                ("sans-serif", size).into_font().color(&BLACK),
            ))
            .map_err(draw)?;
        }
        let shown = scene.clusters.len().min(LABELLED_CLUSTERS);
        let title = format!(
            "top view (local frame, x east, y north): ground grey, {} clusters ({} labelled), target {:?} red",
            scene.clusters.len(),
            shown,
            scene.target.cluster_ids
        );
        root.draw(&Text::new(
            title,
            (MARGIN_PX as i32, 10),
            ("sans-serif", 18).into_font().color(&BLACK),
        ))
        .map_err(draw)?;
        let bar_m = scale_bar_m(dx);
        let bar_px = (bar_m * scale).round() as i32;
        let y = height_px as i32 - (MARGIN_PX as i32) / 2;
        let x0 = MARGIN_PX as i32;
        root.draw(&PathElement::new(
            vec![(x0, y), (x0 + bar_px, y)],
            BLACK.stroke_width(4),
        ))
        .map_err(draw)?;
        for x in [x0, x0 + bar_px] {
            root.draw(&PathElement::new(
                vec![(x, y - 6), (x, y + 6)],
                BLACK.stroke_width(2),
            ))
            .map_err(draw)?;
        }
        root.draw(&Text::new(
            format!("{bar_m} m"),
            (x0 + bar_px + 10, y - 9),
            ("sans-serif", 18).into_font().color(&BLACK),
        ))
        .map_err(draw)?;
        root.present().map_err(draw)?;
    }
    let mut png = Vec::new();
    {
        use image::ImageEncoder;
        image::codecs::png::PngEncoder::new(&mut png)
            .write_image(&buf, WIDTH_PX, height_px, image::ColorType::Rgb8)
            .map_err(|e| fail(e.to_string()))?;
    }
    write_atomic(path, |w| w.write_all(&png))
}

#[cfg(test)]
mod tests {
    use super::scale_bar_m;

    #[test]
    fn scale_bar_is_a_round_fifth_of_the_extent() {
        assert_eq!(scale_bar_m(80.0), 10.0);
        assert_eq!(scale_bar_m(210.0), 20.0);
        assert_eq!(scale_bar_m(4.0), 0.5);
        assert_eq!(scale_bar_m(600.0), 100.0);
        assert!((scale_bar_m(0.9) - 0.1).abs() < 1e-12);
    }
}
