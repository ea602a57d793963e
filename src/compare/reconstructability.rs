//! Reconstructability: whether multi-view stereo can triangulate a surface cell from a plan's
//! images, not only whether one image sees it.
//!
//! A cell with centroid c and outward normal n is *reconstructable* when
//! - at least `min_images` images see it (the views stage's visibility model) from a camera
//!   centre p at an incidence ∠(n, p − c) ≤ `max_incidence_deg`, and
//! - two of those images see it from directions whose triangulation angle
//!   ∠(p_a − c, p_b − c) lies in [`angle_min_deg`, `angle_max_deg`]: below the band the depth of a
//!   triangulated point is ill-conditioned (its error grows as 1 / sin of the angle), above it
//!   the appearance changes too much for feature matching.
//!
//! The defaults (3 images, 5°–40°, ≤ 60°) follow the usual multi-view stereo practice that the
//! reconstructability heuristic of Smith et al. (SIGGRAPH Asia 2018, "Aerial path planning for
//! urban scene reconstruction") also encodes: a pair contributes when its parallax is neither
//! too small nor too large and both rays see the surface at a moderate angle.
//!
//! [`angle_min_deg`]: Criteria::angle_min_deg
//! [`angle_max_deg`]: Criteria::angle_max_deg

use nalgebra::{Point3, Vector3};
use serde::Serialize;

use crate::views::surface::SurfaceCell;

/// When a cell counts as reconstructable.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Criteria {
    /// Images that must see the cell within the incidence limit.
    pub min_images: usize,
    /// Smallest useful triangulation angle, degrees.
    pub angle_min_deg: f64,
    /// Largest useful triangulation angle, degrees.
    pub angle_max_deg: f64,
    /// Largest angle between the cell's normal and the ray to the camera, degrees.
    pub max_incidence_deg: f64,
}

impl Default for Criteria {
    fn default() -> Self {
        Self {
            min_images: 3,
            angle_min_deg: 5.0,
            angle_max_deg: 40.0,
            max_incidence_deg: 60.0,
        }
    }
}

/// The multi-view geometry of one cell under one plan's images.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct CellGeometry {
    /// Images that see the cell within the incidence limit.
    pub images: u32,
    /// The largest triangulation angle within the band's upper limit over pairs of those images,
    /// degrees; `None` with fewer than two images or when every pair is wider than the band.
    pub best_angle_deg: Option<f64>,
}

impl CellGeometry {
    /// Whether the cell meets `c`.
    pub fn reconstructable(&self, c: &Criteria) -> bool {
        self.images as usize >= c.min_images
            && self.best_angle_deg.is_some_and(|a| a >= c.angle_min_deg)
    }
}

/// Per cell, the images that see it (inverted from per-image cell lists).
fn images_per_cell(n_cells: usize, columns: &[Vec<u32>]) -> Vec<Vec<usize>> {
    let mut per_cell = vec![Vec::new(); n_cells];
    for (image, cells) in columns.iter().enumerate() {
        for &cell in cells {
            per_cell[cell as usize].push(image);
        }
    }
    per_cell
}

/// The geometry of one cell seen from `cameras_m` (unit rays from the cell to each camera that
/// sees it within the incidence limit, then the best pair).
fn cell_geometry(
    cell: &SurfaceCell,
    seen_by: &[usize],
    cameras_m: &[[f64; 3]],
    c: &Criteria,
) -> CellGeometry {
    let centre = Point3::from(cell.centroid_m);
    let normal = Vector3::from(cell.normal);
    let cos_incidence = c.max_incidence_deg.to_radians().cos();
    let rays: Vec<Vector3<f64>> = seen_by
        .iter()
        .filter_map(|&i| (Point3::from(cameras_m[i]) - centre).try_normalize(1e-9))
        .filter(|ray| normal.dot(ray) >= cos_incidence)
        .collect();
    let cos_max = c.angle_max_deg.to_radians().cos();
    // The largest angle within the band's top = the smallest cosine ≥ cos(angle_max).
    let mut best_cos = f64::INFINITY;
    for (a, ra) in rays.iter().enumerate() {
        for rb in &rays[a + 1..] {
            let cos = ra.dot(rb).clamp(-1.0, 1.0);
            if cos >= cos_max && cos < best_cos {
                best_cos = cos;
            }
        }
    }
    CellGeometry {
        images: rays.len() as u32,
        best_angle_deg: best_cos.is_finite().then(|| best_cos.acos().to_degrees()),
    }
}

/// The geometry of every cell: `columns[i]` lists the cells image `i` (at `cameras_m[i]`) sees.
pub fn per_cell(
    cells: &[SurfaceCell],
    cameras_m: &[[f64; 3]],
    columns: &[Vec<u32>],
    c: &Criteria,
) -> Vec<CellGeometry> {
    images_per_cell(cells.len(), columns)
        .iter()
        .zip(cells)
        .map(|(seen_by, cell)| cell_geometry(cell, seen_by, cameras_m, c))
        .collect()
}

/// Share of the cells that are reconstructable, %.
pub fn share_pct(cells: &[CellGeometry], c: &Criteria) -> f64 {
    if cells.is_empty() {
        return 0.0;
    }
    let n = cells.iter().filter(|g| g.reconstructable(c)).count();
    100.0 * n as f64 / cells.len() as f64
}

#[cfg(test)]
mod tests {
    use super::*;

    fn floor_cell() -> SurfaceCell {
        SurfaceCell {
            centroid_m: [0.0, 0.0, 0.0],
            normal: [0.0, 0.0, 1.0],
            points: 10,
            radius_m: 0.5,
        }
    }

    /// A camera 10 m from the origin at `elevation` above the floor, `azimuth` round it.
    fn camera(azimuth_deg: f64, elevation_deg: f64) -> [f64; 3] {
        let (az, el) = (azimuth_deg.to_radians(), elevation_deg.to_radians());
        [
            10.0 * el.cos() * az.cos(),
            10.0 * el.cos() * az.sin(),
            10.0 * el.sin(),
        ]
    }

    /// The floor cell as seen by every one of `cams`.
    fn floor_seen_by(cams: &[[f64; 3]], c: &Criteria) -> Vec<CellGeometry> {
        per_cell(&[floor_cell()], cams, &vec![vec![0]; cams.len()], c)
    }

    #[test]
    fn three_cameras_twenty_degrees_apart_reconstruct_a_cell() {
        let cams = [camera(0.0, 60.0), camera(20.0, 60.0), camera(40.0, 60.0)];
        let cols = vec![vec![0], vec![0], vec![0]];
        let g = per_cell(&[floor_cell()], &cams, &cols, &Criteria::default());
        assert_eq!(g[0].images, 3);
        // The widest pair within 40°: the outer two, 40° of azimuth at 60° elevation:
        // cos θ = cos² 60° cos 40° + sin² 60°, θ = 19.69°.
        let best = g[0].best_angle_deg.unwrap();
        assert!((best - 19.693).abs() < 1e-3, "{best}");
        assert!(g[0].reconstructable(&Criteria::default()));
        assert_eq!(share_pct(&g, &Criteria::default()), 100.0);
    }

    #[test]
    fn grazing_coincident_or_too_few_images_do_not() {
        let c = Criteria::default();
        // Two good images are not three.
        let two = floor_seen_by(&[camera(0.0, 60.0), camera(30.0, 60.0)], &c);
        assert!(!two[0].reconstructable(&c));
        // Three from (almost) the same place: no parallax.
        let same = floor_seen_by(
            &[camera(0.0, 60.0), camera(1.0, 60.0), camera(2.0, 60.0)],
            &c,
        );
        assert_eq!(same[0].images, 3);
        assert!(same[0].best_angle_deg.unwrap() < 5.0);
        assert!(!same[0].reconstructable(&c));
        // Grazing rays (10° above the floor: 80° incidence) do not count.
        let grazing = floor_seen_by(
            &[camera(0.0, 10.0), camera(20.0, 10.0), camera(40.0, 10.0)],
            &c,
        );
        assert_eq!(grazing[0].images, 0);
        // Images that do not see the cell do not count either.
        let unseen = per_cell(&[floor_cell()], &[camera(0.0, 60.0)], &[vec![]], &c);
        assert_eq!(unseen[0].images, 0);
        assert_eq!(share_pct(&unseen, &c), 0.0);
    }

    #[test]
    fn pairs_wider_than_the_band_are_not_the_best_angle() {
        // Opposite sides, 90° apart through the zenith region: only the pair within 40° counts.
        let cams = [camera(0.0, 45.0), camera(180.0, 45.0), camera(10.0, 45.0)];
        let g = per_cell(
            &[floor_cell()],
            &cams,
            &[vec![0], vec![0], vec![0]],
            &Criteria::default(),
        );
        // The pair 10° of azimuth apart at 45° elevation: cos θ = ½ cos 10° + ½, θ = 7.07°.
        let best = g[0].best_angle_deg.unwrap();
        assert!((best - 7.067).abs() < 1e-3, "{best}");
    }
}
