//! `genscan merge`, `genscan mesh` and `genscan convert` end to end, on
//! synthetic turntable views (analytic truth) and the Stanford bunny scans.

use std::path::Path;

use genscan_calibration::Pose;
use genscan_reconstruct::io::{read_ply, read_ply_mesh, read_range_exr, write_range_exr};
use genscan_reconstruct::poses::read_poses;
use genscan_reconstruct::synthetic::Scene;
use genscan_reconstruct::RangeImage;
use nalgebra::{Point3, Vector3};

use crate::util::{fails, ok, shared_data};

/// Writes turntable views at `angles` (camera orbiting the object) and
/// returns the true `T_c0_ck` per view.
fn write_views(dir: &Path, angles: &[f64]) -> Vec<Pose> {
    let scene = Scene::default();
    let c0_world = scene.view_pose(0.0);
    angles
        .iter()
        .enumerate()
        .map(|(k, a)| {
            let (range, cam_world) = scene.view(160, 120, *a, 0.05, k as u64);
            write_range_exr(dir.join(format!("view{k}.exr")), &range).unwrap();
            c0_world.compose(&cam_world.inverse())
        })
        .collect()
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

#[test]
fn convert_exr_to_ply_and_back_through_a_grid() {
    let dir = tempfile::tempdir().unwrap();
    write_views(dir.path(), &[0.0]);
    let exr = dir.path().join("view0.exr");
    let ply = dir.path().join("view0.ply");
    ok(&["convert", s(&exr), s(&ply)]);
    let range = read_range_exr(&exr).unwrap();
    let cloud = read_ply(&ply).unwrap();
    assert!(cloud.len() > range.valid_count() * 9 / 10 && cloud.len() <= range.valid_count());
    assert_eq!(cloud.normals.len(), cloud.len());
    // Back to EXR by projecting through the camera in a calibration file.
    let calib = dir.path().join("cam.calib.json");
    let cal = genscan_calibration::Calibration::new(range.camera.unwrap());
    genscan_calibration::file::write_calibration(&calib, &cal).unwrap();
    let back = dir.path().join("back.exr");
    ok(&["convert", s(&ply), s(&back), "--calib", s(&calib)]);
    let again = read_range_exr(&back).unwrap();
    assert_eq!(again.valid_count(), cloud.len());
    // A cloud without grid or calibration cannot become a range image.
    let e = fails(&["convert", s(&ply), s(&dir.path().join("x.exr"))]);
    assert!(e.contains("--calib"), "{e}");
}

#[test]
fn convert_reads_stanford_range_grid_and_rejects_bad_ply() {
    let dir = tempfile::tempdir().unwrap();
    if let Some(bunny) = shared_data("bunny-two-scans") {
        let out = dir.path().join("bun000.exr");
        ok(&["convert", s(&bunny.join("bun000.ply")), s(&out)]);
        let r = read_range_exr(&out).unwrap();
        assert_eq!((r.width, r.height, r.valid_count()), (512, 400, 40256));
    }
    let bad = dir.path().join("bad.ply");
    std::fs::write(
        &bad,
        "ply\nformat ascii 1.0\nelement vertex 5\nproperty float x\nproperty float y\nproperty float z\nend_header\n1 2 3\n",
    )
    .unwrap();
    let e = fails(&["convert", s(&bad), s(&dir.path().join("o.ply"))]);
    assert!(
        e.contains("bad.ply") && e.contains("vertex entry 1 of 5"),
        "{e}"
    );
    assert!(!dir.path().join("o.ply").exists());
}

#[test]
fn mesh_writes_ply_and_obj_and_rejects_an_empty_image() {
    let dir = tempfile::tempdir().unwrap();
    write_views(dir.path(), &[0.0]);
    let exr = dir.path().join("view0.exr");
    let ply = dir.path().join("m.ply");
    ok(&["mesh", s(&exr), "-o", s(&ply), "--discontinuity", "0.02"]);
    let m = read_ply_mesh(&ply).unwrap();
    assert!(
        m.triangles.len() > m.vertices.len(),
        "{} triangles",
        m.triangles.len()
    );
    let obj = dir.path().join("m.obj");
    ok(&["mesh", s(&exr), "-o", s(&obj), "--method", "delaunay"]);
    assert!(std::fs::read_to_string(&obj).unwrap().contains("\nf "));
    let empty = dir.path().join("empty.exr");
    write_range_exr(&empty, &RangeImage::empty(16, 12)).unwrap();
    let e = fails(&["mesh", s(&empty), "-o", s(&dir.path().join("e.ply"))]);
    assert!(
        e.contains("empty.exr") && e.contains("no pixel with data"),
        "{e}"
    );
}

#[test]
fn merge_turntable_with_icp_recovers_the_views() {
    let dir = tempfile::tempdir().unwrap();
    let angles = [0.0, 60.0, 120.0, 180.0, 240.0, 300.0];
    let truth = write_views(dir.path(), &angles);
    // The turntable axis (world z) and centre (world origin) in view 0's
    // frame; the object turns by −θ when the camera orbits by θ.
    let scene = Scene::default();
    let c0 = scene.view_pose(0.0);
    let axis = c0.apply_vector(&Vector3::z());
    let centre = c0.apply(&Point3::origin());
    // Start 1° off on every view (a turntable whose angles are off).
    let list: Vec<String> = angles.iter().map(|a| format!("{}", -a + 1.0)).collect();
    let inputs: Vec<String> = (0..6)
        .map(|k| s(&dir.path().join(format!("view{k}.exr"))).to_string())
        .collect();
    let out = dir.path().join("merged.ply");
    let poses_out = dir.path().join("refined.poses.json");
    let axis_s = format!("{},{},{}", axis.x, axis.y, axis.z);
    let centre_s = format!("{},{},{}", centre.x, centre.y, centre.z);
    let angles_s = list.join(",");
    let mut args: Vec<&str> = vec!["merge"];
    args.extend(inputs.iter().map(|x| x.as_str()));
    args.extend([
        "--turntable",
        &axis_s,
        "--angles",
        &angles_s,
        "--center",
        &centre_s,
        "--icp",
        "--voxel",
        "1.0",
        "--poses-out",
        s(&poses_out),
        "-o",
        s(&out),
    ]);
    ok(&args);
    let merged = read_ply(&out).unwrap();
    assert!(merged.len() > 10_000 && merged.normals.len() == merged.len());
    let refined = read_poses(&poses_out).unwrap();
    for (k, v) in refined.iter().enumerate() {
        let err = v.pose.compose(&truth[k].inverse()).angle().to_degrees();
        assert!(err < 0.1, "view {k}: {err}° from the truth after ICP");
    }
    // The same poses file drives a second merge (without ICP).
    let again = dir.path().join("again.ply");
    ok(&[
        "merge",
        "--poses",
        s(&poses_out),
        "--voxel",
        "1.0",
        "-o",
        s(&again),
    ]);
    assert_eq!(read_ply(&again).unwrap().len(), merged.len());
}

#[test]
fn merge_rejects_missing_scans_and_views_that_do_not_overlap() {
    let dir = tempfile::tempdir().unwrap();
    write_views(dir.path(), &[0.0, 30.0]);
    let poses = dir.path().join("p.poses.json");
    std::fs::write(
        &poses,
        r#"{"format":"genscan-poses","version":1,"views":[
            {"scan":"view0.exr","quaternion":[1,0,0,0],"translation":[0,0,0]},
            {"scan":"gone.exr","quaternion":[1,0,0,0],"translation":[0,0,0]}]}"#,
    )
    .unwrap();
    let out = dir.path().join("m.ply");
    let e = fails(&["merge", "--poses", s(&poses), "-o", s(&out)]);
    assert!(
        e.contains("gone.exr") && e.contains("does not exist"),
        "{e}"
    );
    // Two views placed a metre apart: ICP must refuse, not return a pose.
    std::fs::write(
        &poses,
        r#"{"format":"genscan-poses","version":1,"views":[
            {"scan":"view0.exr","quaternion":[1,0,0,0],"translation":[0,0,0]},
            {"scan":"view1.exr","quaternion":[1,0,0,0],"translation":[1000,0,0]}]}"#,
    )
    .unwrap();
    let e = fails(&["merge", "--poses", s(&poses), "--icp", "-o", s(&out)]);
    assert!(e.contains("does not overlap"), "{e}");
    // An input without a pose in the file.
    let e = fails(&[
        "merge",
        s(&dir.path().join("view0.exr")),
        s(&dir.path().join("m.ply")),
        "--poses",
        s(&poses),
        "-o",
        s(&dir.path().join("n.ply")),
    ]);
    assert!(e.contains("m.ply"), "{e}");
    assert!(!out.exists());
}

#[test]
fn merge_bunny_with_stanford_conf() {
    let Some(bunny) = shared_data("bunny-two-scans") else {
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    let conf = dir.path().join("bun.conf");
    std::fs::write(
        &conf,
        format!(
            "camera 0 0 0 0 0 0 1\nbmesh {0}/bun000.ply 0 0 0 0 0 0 1\n\
             bmesh {0}/bun045.ply -0.0520211 -0.000383981 -0.0109223 0.00548449 -0.294635 -0.0038555 0.955586\n",
            bunny.display()
        ),
    )
    .unwrap();
    let out = dir.path().join("bunny.ply");
    ok(&[
        "merge",
        "--conf",
        s(&conf),
        "--icp",
        "--voxel",
        "0.0005",
        "-o",
        s(&out),
        "--format",
        "ascii",
    ]);
    let m = read_ply(&out).unwrap();
    assert!(m.len() > 30_000 && m.len() < 80_512, "{} points", m.len());
}
