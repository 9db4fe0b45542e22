use genscan_acquire::shadow::ShadowTimes;
use genscan_calibration::{Camera, Plane, ReferencePlane};
use nalgebra::Vector3;

use super::*;

/// A camera looking at a wall (z = 500) whose lower part is hidden by a
/// desk (y = 50): rows below v ≈ 75 see the desk.
fn rig() -> (Camera, Vec<ReferencePlane>) {
    let cam = Camera::new(160, 120, 150.0, 150.0, 79.5, 59.5);
    let planes = vec![
        ReferencePlane {
            name: "wall".into(),
            plane: Plane::new(Vector3::new(0.0, 0.0, 1.0), 500.0).unwrap(),
        },
        ReferencePlane {
            name: "desk".into(),
            plane: Plane::new(Vector3::new(0.0, 1.0, 0.0), 50.0).unwrap(),
        },
    ];
    (cam, planes)
}

/// Shadow times of a sweep moving right, with an object (a disc around
/// `(80, 70)`, radius 20) whose times lag by four frames.
fn times() -> ShadowTimes {
    let (w, h) = (160u32, 120u32);
    let n = (w * h) as usize;
    let mut te = vec![f32::NAN; n];
    for y in 0..h {
        for x in 0..w {
            let (u, v) = (x as f32, y as f32);
            let mut t = 0.3 * u + 2.0;
            if v > 76.0 {
                t += 0.05 * (v - 76.0); // the edge bends at the seam
            }
            if (u - 80.0).powi(2) + (v - 70.0).powi(2) < 400.0 {
                t += 4.0;
            }
            te[(y * w + x) as usize] = t;
        }
    }
    ShadowTimes {
        width: w,
        height: h,
        frames: 56,
        first_frame: 0,
        imin: vec![0.1; n],
        imax: vec![0.9; n],
        t_leave: te.iter().map(|t| t + 3.0).collect(),
        t_enter: te,
        sigma_enter: vec![f32::NAN; n],
        sigma_leave: vec![f32::NAN; n],
    }
}

fn overlaps_disc(b: &PixelBox, margin: f64) -> bool {
    let cx = 80.0f64.clamp(b.x0 as f64, b.x1 as f64);
    let cy = 70.0f64.clamp(b.y0 as f64, b.y1 as f64);
    (cx - 80.0).powi(2) + (cy - 70.0).powi(2) < (20.0 + margin).powi(2)
}

#[test]
fn regions_avoid_the_object_and_keep_to_their_plane() {
    let (cam, planes) = rig();
    let found = RegionFinder::default()
        .find(&cam, &planes, &times(), 0.1, false)
        .unwrap();
    assert!(found.failures.is_empty(), "{:?}", found.failures);
    assert_eq!(found.regions.len(), 2);
    for r in &found.regions {
        let b = r.area;
        assert!(!overlaps_disc(&b, 1.0), "{r:?} touches the object");
        match r.plane.as_str() {
            "wall" => assert!(b.y1 < 75, "{r:?}"),
            "desk" => assert!(b.y0 > 76, "{r:?}"),
            p => panic!("unexpected plane {p}"),
        }
        assert!(r.coverage > 0.5, "{r:?}");
        // A wide band: the sweep crosses it in most frames.
        assert!(b.x1 - b.x0 > 100, "{r:?}");
    }
}

#[test]
fn one_plane_with_a_lamp_gets_two_disjoint_regions() {
    let (cam, planes) = rig();
    let desk = &planes[1..];
    let found = RegionFinder::default()
        .find(&cam, desk, &times(), 0.1, true)
        .unwrap();
    assert_eq!(found.regions.len(), 2, "{found:?}");
    let (a, b) = (found.regions[0].area, found.regions[1].area);
    let apart = a.x1 < b.x0 || b.x1 < a.x0 || a.y1 < b.y0 || b.y1 < a.y0;
    assert!(apart, "{a:?} {b:?}");
    for r in &found.regions {
        assert!(!overlaps_disc(&r.area, 1.0), "{r:?}");
    }
}

#[test]
fn a_plane_out_of_sight_is_named() {
    let (cam, mut planes) = rig();
    planes.push(ReferencePlane {
        name: "ceiling-behind".into(),
        plane: Plane::new(Vector3::new(0.0, 0.0, 1.0), -100.0).unwrap(),
    });
    let found = RegionFinder::default()
        .find(&cam, &planes, &times(), 0.1, false)
        .unwrap();
    assert_eq!(found.regions.len(), 2);
    assert_eq!(found.failures.len(), 1);
    assert_eq!(found.failures[0].0, "ceiling-behind");
}

#[test]
fn boxes_and_counts_agree() {
    let mut allowed = vec![true; 20 * 10];
    allowed[5 * 20 + 10] = false;
    let boxes = maximal_boxes(&allowed, 20, 2);
    let largest = boxes
        .iter()
        .map(|(b, _)| (b.x1 - b.x0 + 1) * (b.y1 - b.y0 + 1))
        .max()
        .unwrap();
    assert_eq!(largest, 20 * 5);
    let sums = PrefixSums::new(&allowed, 20);
    let b = PixelBox {
        x0: 9,
        y0: 4,
        x1: 11,
        y1: 6,
    };
    assert_eq!(sums.count(&b), 8);
}
