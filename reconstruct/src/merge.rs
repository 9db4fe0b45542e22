//! Multi-view merging: load views (range images or PLY scans) with normals,
//! place them with their poses, optionally refine the poses with multi-view
//! ICP, and fuse everything into one cloud by confidence-weighted voxel
//! averaging.

use std::path::{Path, PathBuf};

use genscan_calibration::Pose;
use nalgebra::Point3;

use crate::filters::VoxelGrid;
use crate::icp::{MultiViewIcp, MultiViewResult};
use crate::io::{read_ply_scan, read_range_exr};
use crate::normals::{GridNormals, KnnNormals, Orientation};
use crate::{PointCloud, RangeImage, ReconstructError};

/// One scan in its own (sensor) frame, with normals.
#[derive(Debug, Clone, PartialEq)]
pub struct View {
    pub name: String,
    pub path: PathBuf,
    pub cloud: PointCloud,
}

/// Whether a path names an EXR range image (by extension).
pub fn is_exr(path: &Path) -> bool {
    path.extension()
        .and_then(|e| e.to_str())
        .is_some_and(|e| e.eq_ignore_ascii_case("exr"))
}

/// Loads a range image: an EXR file, or a PLY scan with a `range_grid`.
pub fn load_range(path: &Path) -> Result<RangeImage, ReconstructError> {
    if is_exr(path) {
        return read_range_exr(path);
    }
    let scan = read_ply_scan(path)?;
    match &scan.grid {
        Some(g) => RangeImage::from_grid(&scan.cloud, g),
        None => Err(ReconstructError::Format {
            path: path.to_path_buf(),
            message: "PLY file has no range_grid: it is a cloud, not a range image".into(),
        }),
    }
}

/// Loads a view: an EXR range image (grid normals, facing its camera), a PLY
/// scan with a `range_grid` (grid normals, facing the sensor at the origin
/// of the scan's frame), or a plain PLY cloud (its own normals, else kNN
/// normals facing the origin).
pub fn load_view(path: &Path) -> Result<View, ReconstructError> {
    load_view_as(path, None)
}

/// As [`load_view`]; a PLY file that does not state its unit is taken to be
/// in `fallback_unit` when given (files that state one keep theirs).
pub fn load_view_as(path: &Path, fallback_unit: Option<&str>) -> Result<View, ReconstructError> {
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_else(|| path.display().to_string());
    let with_path = |e: ReconstructError| match e {
        ReconstructError::Empty(m) | ReconstructError::Invalid(m) => ReconstructError::Format {
            path: path.to_path_buf(),
            message: m,
        },
        e => e,
    };
    let cloud = if is_exr(path) {
        GridNormals::default()
            .cloud(&read_range_exr(path)?)
            .map_err(with_path)?
    } else {
        let mut scan = read_ply_scan(path)?;
        if let Some(u) = fallback_unit {
            scan.assume_unit(u);
        }
        if let Some(g) = &scan.grid {
            let range = RangeImage::from_grid(&scan.cloud, g).map_err(with_path)?;
            GridNormals::default().cloud(&range).map_err(with_path)?
        } else {
            let mut c = scan.cloud;
            if c.is_empty() {
                return Err(with_path(ReconstructError::Empty(
                    "the cloud has no points".into(),
                )));
            }
            if c.normals.len() != c.len() {
                KnnNormals::default()
                    .estimate(&mut c, Orientation::Towards(Point3::origin()))
                    .map_err(with_path)?;
            }
            c
        }
    };
    Ok(View {
        name,
        path: path.to_path_buf(),
        cloud,
    })
}

/// Merge settings.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Merger {
    /// Refine the poses by multi-view ICP (view `anchor` stays fixed).
    pub icp: Option<MultiViewIcp>,
    pub anchor: usize,
    /// Fuse by voxel averaging with this voxel size; `None`: concatenate.
    pub voxel: Option<f64>,
}

/// The merged cloud, the final poses and the ICP report.
#[derive(Debug, Clone, PartialEq)]
pub struct Merged {
    pub cloud: PointCloud,
    pub poses: Vec<Pose>,
    pub icp: Option<MultiViewResult>,
}

/// For each of `points` (in the common frame), the index of the view
/// whose placed points hold its nearest neighbour: which view measured it.
/// A voxel-fused point mixes views; it goes to the one nearest to it.
pub fn nearest_view(
    views: &[View],
    poses: &[Pose],
    points: &[Point3<f64>],
) -> Result<Vec<usize>, ReconstructError> {
    if views.len() != poses.len() {
        return Err(ReconstructError::Invalid(format!(
            "{} views but {} poses",
            views.len(),
            poses.len()
        )));
    }
    let mut all = Vec::new();
    let mut owner = Vec::new();
    for (i, (v, p)) in views.iter().zip(poses).enumerate() {
        let placed = v.cloud.transformed(p);
        owner.extend(std::iter::repeat_n(i, placed.len()));
        all.extend(placed.points);
    }
    let index = crate::spatial::PointIndex::new(&all, "the placed views")?;
    Ok(points.iter().map(|q| owner[index.nearest(q).0]).collect())
}

impl Merger {
    /// Merges views placed by `poses` (`T_common_view`).
    pub fn merge(&self, views: &[View], poses: &[Pose]) -> Result<Merged, ReconstructError> {
        if views.is_empty() {
            return Err(ReconstructError::Empty("no views to merge".into()));
        }
        if views.len() != poses.len() {
            return Err(ReconstructError::Invalid(format!(
                "{} views but {} poses",
                views.len(),
                poses.len()
            )));
        }
        if let Some(v) = views.iter().find(|v| v.cloud.unit != views[0].cloud.unit) {
            return Err(ReconstructError::Invalid(format!(
                "{} is in {} but {} is in {}: convert first",
                v.name, v.cloud.unit, views[0].name, views[0].cloud.unit
            )));
        }
        let (poses, icp) = match &self.icp {
            Some(m) if views.len() > 1 => {
                let clouds: Vec<PointCloud> = views.iter().map(|v| v.cloud.clone()).collect();
                let names: Vec<String> = views.iter().map(|v| v.name.clone()).collect();
                let r = m.register(&clouds, poses, self.anchor, &names)?;
                (r.poses.clone(), Some(r))
            }
            _ => (poses.to_vec(), None),
        };
        let placed: Vec<PointCloud> = views
            .iter()
            .zip(&poses)
            .map(|(v, p)| v.cloud.transformed(p))
            .collect();
        let refs: Vec<&PointCloud> = placed.iter().collect();
        let cloud = match self.voxel {
            Some(size) => VoxelGrid::new(size).fuse(&refs)?,
            None => {
                let mut all = PointCloud {
                    unit: views[0].cloud.unit.clone(),
                    ..Default::default()
                };
                for c in refs {
                    all.append(c);
                }
                all
            }
        };
        Ok(Merged { cloud, poses, icp })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Matrix3, Vector3};

    fn view(name: &str, pts: &[[f64; 3]]) -> View {
        View {
            name: name.into(),
            path: PathBuf::from(name),
            cloud: PointCloud::from_points(pts.iter().map(|&p| Point3::from(p)).collect()),
        }
    }

    #[test]
    fn nearest_view_names_the_view_that_measured_a_point_after_placing() {
        let a = view("a", &[[0.0, 0.0, 0.0], [1.0, 0.0, 0.0]]);
        // The same local points, placed 10 units along x.
        let b = view("b", &[[0.0, 0.0, 0.0], [1.0, 0.0, 0.0]]);
        let poses = [
            Pose::identity(),
            Pose::new(Matrix3::identity(), Vector3::new(10.0, 0.0, 0.0)),
        ];
        let q = [
            Point3::new(0.2, 0.1, 0.0),
            Point3::new(10.9, 0.0, 0.0),
            Point3::new(4.0, 0.0, 0.0),
        ];
        let got = nearest_view(&[a.clone(), b], &poses, &q).unwrap();
        assert_eq!(got, vec![0, 1, 0]);
        assert!(nearest_view(&[a], &poses, &q).is_err());
    }
}
