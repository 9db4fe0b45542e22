//! Same seed, same bytes (whatever the thread count); bad scenes give clear
//! errors.

use std::path::Path;

use genscan_datasets::{presets, render_kind, Kind, Scene};

fn folder_bytes(dir: &Path) -> Vec<(String, Vec<u8>)> {
    let mut out: Vec<(String, Vec<u8>)> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.is_file())
        .map(|p| {
            (
                p.file_name().unwrap().to_string_lossy().into_owned(),
                std::fs::read(&p).unwrap(),
            )
        })
        .collect();
    out.sort();
    out
}

fn render_in_pool(threads: usize, kind: Kind, scene: &Scene) -> Vec<(String, Vec<u8>)> {
    let dir = tempfile::tempdir().unwrap();
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .unwrap();
    pool.install(|| render_kind(kind, scene, dir.path()))
        .unwrap();
    folder_bytes(dir.path())
}

#[test]
fn same_seed_same_bytes_for_any_thread_count() {
    let mut gc = presets::scene("sphere-on-desk").unwrap().with_size(96, 72);
    gc.graycode.rows = false;
    let mut sh = presets::scene("two-plane-shadow")
        .unwrap()
        .with_size(96, 72);
    sh.stick.as_mut().unwrap().frames = 30;
    for (kind, scene) in [(Kind::Graycode, gc), (Kind::Shadow, sh)] {
        let a = render_in_pool(1, kind, &scene);
        let b = render_in_pool(3, kind, &scene);
        let c = render_in_pool(2, kind, &scene);
        assert!(a.len() > 10);
        for (other, label) in [(&b, "1 vs 3 threads"), (&c, "1 vs 2 threads")] {
            assert_eq!(a.len(), other.len());
            for ((na, ba), (nb, bb)) in a.iter().zip(other.iter()) {
                assert_eq!(na, nb);
                assert!(ba == bb, "{kind:?}: {na} differs, {label}");
            }
        }
        // A different seed changes the noise.
        let mut other = scene.clone();
        other.seed += 1;
        let d = render_in_pool(2, kind, &other);
        let img = |v: &[(String, Vec<u8>)]| v.iter().find(|(n, _)| n.ends_with(".png")).cloned();
        assert_ne!(img(&a), img(&d), "{kind:?}: seed must matter");
    }
}

fn write_scene(dir: &Path, scene_text: &str) -> std::path::PathBuf {
    let p = dir.join("scene.toml");
    std::fs::write(&p, scene_text).unwrap();
    p
}

#[test]
fn bad_scenes_are_rejected_with_the_field_and_reason() {
    let dir = tempfile::tempdir().unwrap();
    let base = presets::scene("desk-lamp-shadow").unwrap();

    // Unknown field, in a nested table.
    let text = base
        .to_toml()
        .unwrap()
        .replace("[lamp]", "[lamp]\ncolour = 3");
    let e = Scene::read(&write_scene(dir.path(), &text))
        .unwrap_err()
        .to_string();
    assert!(e.contains("scene.toml") && e.contains("colour"), "{e}");

    // Object behind the camera.
    let mut s = base.clone();
    s.objects[0].position = [0.0, -900.0, 60.0];
    let e = Scene::read(&write_scene(dir.path(), &s.to_toml().unwrap()))
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("object[0] `sphere`") && e.contains("behind the camera"),
        "{e}"
    );

    // Lamp inside an object.
    let mut s = base.clone();
    s.lamp.as_mut().unwrap().position = [-60.0, 40.0, 60.0];
    let e = s.validate().unwrap_err().to_string();
    assert!(
        e.contains("lamp.position") && e.contains("inside object[0] `sphere`"),
        "{e}"
    );

    // Zero frames.
    let mut s = base.clone();
    s.stick.as_mut().unwrap().frames = 0;
    let e = Scene::read(&write_scene(dir.path(), &s.to_toml().unwrap()))
        .unwrap_err()
        .to_string();
    assert!(e.contains("stick.frames") && e.contains("0 frames"), "{e}");

    // Wrong version, bad bit depth, unknown shape kind.
    let text = base
        .to_toml()
        .unwrap()
        .replace("version = 1", "version = 7");
    let e = Scene::read(&write_scene(dir.path(), &text))
        .unwrap_err()
        .to_string();
    assert!(e.contains("version 7"), "{e}");
    let mut s = base.clone();
    s.camera.bit_depth = 12;
    assert!(s.validate().unwrap_err().to_string().contains("bit_depth"));
    let text = base
        .to_toml()
        .unwrap()
        .replace("kind = \"sphere\"", "kind = \"cone\"");
    let e = Scene::read(&write_scene(dir.path(), &text))
        .unwrap_err()
        .to_string();
    assert!(e.contains("cone"), "{e}");

    // A Gray-code render without a projector says what is missing.
    let e = render_kind(Kind::Graycode, &base, dir.path())
        .unwrap_err()
        .to_string();
    assert!(e.contains("projector"), "{e}");
}

#[test]
fn mesh_objects_render_from_ply_files() {
    let dir = tempfile::tempdir().unwrap();
    let (v, t) = genscan_datasets::mesh::uv_sphere(60.0, 24, 48);
    let mut text = format!(
        "ply\nformat ascii 1.0\nelement vertex {}\nproperty double x\nproperty double y\nproperty double z\n\
         element face {}\nproperty list uchar int vertex_indices\nend_header\n",
        v.len(),
        t.len()
    );
    for p in &v {
        text.push_str(&format!("{} {} {}\n", p.x, p.y, p.z));
    }
    for f in &t {
        text.push_str(&format!("3 {} {} {}\n", f[0], f[1], f[2]));
    }
    std::fs::write(dir.path().join("ball.ply"), text).unwrap();
    let mut scene = presets::scene("sphere-on-desk").unwrap().with_size(96, 72);
    scene.objects[0].shape = genscan_datasets::scene::ShapeSpec::Mesh {
        file: "ball.ply".into(),
        scale: 1.0,
    };
    let p = dir.path().join("scene.toml");
    std::fs::write(&p, scene.to_toml().unwrap()).unwrap();
    let scene = Scene::read(&p).unwrap();
    let world = genscan_datasets::World::new(&scene).unwrap();
    let truth = genscan_datasets::render::compute_truth(&world, None);
    // Mesh sphere points lie within the tessellation sag of the true sphere.
    let centre = world.cam_pose.apply(&nalgebra::Point3::new(0.0, 0.0, 60.0));
    let mut n = 0;
    for v in 0..truth.height {
        for u in 0..truth.width {
            if truth.object(u, v) == 2 {
                let d = (truth.point(u, v).unwrap() - centre).norm();
                assert!(d <= 60.0 + 1e-3 && d > 60.0 * (1.0 - 0.01), "{d}");
                n += 1;
            }
        }
    }
    assert!(n > 100, "{n}");
}

#[test]
fn fit_truth_models_render_as_objects() {
    let mut scene = presets::scene("sphere-on-desk").unwrap().with_size(120, 90);
    scene.objects[0].shape = genscan_datasets::scene::ShapeSpec::Generative {
        name: "banana".into(),
        resolution: [48, 32],
    };
    scene.objects[0].position = [0.0, 0.0, 45.0];
    scene.objects[0].rotation_deg = [0.0, 90.0, 0.0];
    let world = genscan_datasets::World::new(&scene).unwrap();
    let truth = genscan_datasets::render::compute_truth(&world, None);
    // Every banana pixel's truth point lies on the model's surface: near a
    // densely evaluated surface sample (model frame = object frame).
    let model = genscan_fit::truth::banana();
    let dense = model.sample_grid(200, 200);
    let to_obj = world.objects[1]
        .pose
        .inverse()
        .compose(&world.cam_pose.inverse());
    let mut n = 0;
    let mut worst: f64 = 0.0;
    for v in (0..truth.height).step_by(3) {
        for u in (0..truth.width).step_by(3) {
            if truth.object(u, v) != 2 {
                continue;
            }
            let p = to_obj.apply(&truth.point(u, v).unwrap());
            let d = dense
                .iter()
                .map(|q| (nalgebra::Point3::new(q[0], q[1], q[2]) - p).norm())
                .fold(f64::INFINITY, f64::min);
            worst = worst.max(d);
            n += 1;
        }
    }
    assert!(n > 20, "{n}");
    // Chord error of a 48×32 tessellation plus the dense grid's spacing.
    assert!(worst < 2.5, "{worst} mm");
    let mut bad = scene.clone();
    bad.objects[0].shape = genscan_datasets::scene::ShapeSpec::Generative {
        name: "teapot".into(),
        resolution: [8, 8],
    };
    assert!(bad.validate().unwrap_err().to_string().contains("teapot"));
}
