//! The standard scenes shared by tests, benchmarks and the demo. Every
//! preset is an ordinary [`Scene`] (print one with `to_toml` to start a
//! scene file of your own) at 640×480 unless resized with
//! [`Scene::with_size`].

use genscan_calibration::Distortion;

use crate::scene::*;
use crate::DatasetError;

/// The render a preset is made for.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Kind {
    Graycode,
    Shadow,
    Checkerboard,
    ProcamBoard,
    Pencil,
    Turntable,
}

impl Kind {
    pub fn name(self) -> &'static str {
        match self {
            Kind::Graycode => "graycode",
            Kind::Shadow => "shadow",
            Kind::Checkerboard => "checkerboard",
            Kind::ProcamBoard => "procam-board",
            Kind::Pencil => "pencil",
            Kind::Turntable => "turntable",
        }
    }
}

/// Every preset with the render it is made for.
pub const PRESETS: &[(&str, Kind)] = &[
    ("plane", Kind::Graycode),
    ("sphere-on-desk", Kind::Graycode),
    ("desk-lamp-shadow", Kind::Shadow),
    ("two-plane-shadow", Kind::Shadow),
    ("phone-desk-lamp-shadow", Kind::Shadow),
    ("checkerboard-12-views", Kind::Checkerboard),
    ("checkerboard-coverage-24-views", Kind::Checkerboard),
    ("procam-board-5-views", Kind::ProcamBoard),
    ("pencil-8-shots", Kind::Pencil),
    ("turntable-6", Kind::Turntable),
];

/// The presets made for a render kind, comma-separated (for messages).
pub fn names_for(kind: Kind) -> String {
    PRESETS
        .iter()
        .filter(|(_, k)| *k == kind)
        .map(|(n, _)| *n)
        .collect::<Vec<_>>()
        .join(", ")
}

fn webcam(eye: [f64; 3], target: [f64; 3]) -> CameraSpec {
    CameraSpec {
        size: [640, 480],
        fov_deg: Some(50.0),
        fx: None,
        fy: None,
        cx: None,
        cy: None,
        distortion: Distortion {
            k1: -0.08,
            k2: 0.02,
            p1: 0.0005,
            p2: -0.0003,
            k3: 0.0,
            ..Default::default()
        },
        eye,
        target,
        up: [0.0, 0.0, 1.0],
        exposure: 1.0,
        bit_depth: 8,
        gamma: 1.0,
        read_noise: 0.003,
        shot_noise: 0.008,
        blur: 0.4,
        supersampling: 2,
        jpeg_quality: None,
        flicker: 0.0,
    }
}

fn projector_1280() -> ProjectorSpec {
    ProjectorSpec {
        size: [1280, 800],
        fov_deg: Some(50.0),
        fx: None,
        fy: None,
        cx: None,
        cy: None,
        distortion: Distortion::default(),
        eye: [200.0, -430.0, 430.0],
        target: [0.0, 20.0, 0.0],
        up: [0.0, 0.0, 1.0],
        blur: 0.6,
        gamma: 2.2,
        black_level: 0.03,
        brightness: 1.1,
        reference_distance: 650.0,
    }
}

fn base(camera: CameraSpec) -> Scene {
    let mut s = Scene::new(camera);
    s.seed = 1;
    s.ambient = 0.04;
    s.desk = Some(DeskSpec {
        albedo: 0.6,
        size: None,
        texture: None,
    });
    s
}

fn object(name: &str, shape: ShapeSpec, position: [f64; 3], albedo: f64) -> ObjectSpec {
    ObjectSpec {
        name: Some(name.into()),
        shape,
        position,
        rotation_deg: [0.0; 3],
        albedo,
        texture: None,
    }
}

fn board_camera() -> CameraSpec {
    let mut c = webcam([0.0, 0.0, 0.0], [0.0, 0.0, 1.0]);
    // Camera frame = world frame: eye at the origin looking along +z, y down.
    c.up = [0.0, -1.0, 0.0];
    c.distortion = Distortion {
        k1: -0.12,
        k2: 0.05,
        p1: 0.0005,
        p2: -0.0005,
        k3: 0.0,
        ..Default::default()
    };
    c.blur = 0.6;
    c
}

/// A preset scene by name.
pub fn scene(name: &str) -> Result<Scene, DatasetError> {
    let desk_cam = || webcam([0.0, -450.0, 420.0], [0.0, 0.0, 0.0]);
    Ok(match name {
        "plane" => {
            let mut s = base(desk_cam());
            s.projector = Some(projector_1280());
            s
        }
        "sphere-on-desk" => {
            let mut s = base(desk_cam());
            s.projector = Some(projector_1280());
            s.objects.push(object(
                "sphere",
                ShapeSpec::Sphere { radius: 60.0 },
                [0.0, 0.0, 60.0],
                0.8,
            ));
            s
        }
        "desk-lamp-shadow" => {
            // Bouguet–Perona on a desk: the lamp high to the left, a
            // horizontal stick (along y) moved sideways out of the camera's
            // view; the shadow planes pass far from the camera centre.
            let mut s = base(desk_cam());
            s.ambient = 0.08;
            // A point lamp, as Bouguet & Perona model it (the truth's shadow
            // times are the lamp centre's; a disc sampled at a dozen points
            // would shift the penumbra's half-way level by ~0.02 frames).
            s.lamp = Some(LampSpec {
                position: [-600.0, 0.0, 500.0],
                radius: 0.0,
                brightness: 0.85,
                reference_distance: 780.0,
                samples: 12,
            });
            s.stick = Some(StickSpec {
                radius: 4.0,
                length: 400.0,
                direction: [0.0, 1.0, 0.0],
                start: [-525.0, 0.0, 350.0],
                end: [-315.0, 0.0, 350.0],
                frames: 120,
                exposure: 0.9,
                end_direction: None,
                speed_variation: 0.0,
            });
            s.objects.push(object(
                "sphere",
                ShapeSpec::Sphere { radius: 50.0 },
                [-60.0, 40.0, 50.0],
                0.8,
            ));
            s.objects.push(object(
                "cylinder",
                ShapeSpec::Cylinder {
                    radius: 30.0,
                    height: 100.0,
                },
                [80.0, -20.0, 50.0],
                0.75,
            ));
            s
        }
        "phone-desk-lamp-shadow" => {
            // What a phone makes of a desk-lamp sweep: 1920×1080 JPEG
            // frames, a real desk lamp (a disc 30 mm across, so a penumbra),
            // a thin 3 mm stick swept by hand (uneven speed) and a slightly
            // flickering exposure; noise and blur of a small sensor.
            let mut cam = webcam([0.0, -430.0, 400.0], [0.0, 10.0, 0.0]);
            cam.size = [1920, 1080];
            cam.fov_deg = Some(62.0);
            cam.distortion = Distortion {
                k1: 0.05,
                k2: -0.02,
                p1: 0.0,
                p2: 0.0,
                k3: 0.0,
                ..Distortion::default()
            };
            cam.read_noise = 0.004;
            cam.shot_noise = 0.012;
            cam.blur = 0.7;
            cam.jpeg_quality = Some(90);
            cam.flicker = 0.01;
            cam.supersampling = 1;
            // The desk-lamp scene (its lamp, objects and stick path).
            let mut s = scene("desk-lamp-shadow")?;
            s.camera = cam;
            if let Some(l) = s.lamp.as_mut() {
                l.radius = 15.0;
                l.samples = 16;
            }
            if let Some(st) = s.stick.as_mut() {
                st.radius = 1.5;
                st.start = [-520.0, 0.0, 330.0];
                st.end = [-320.0, 0.0, 330.0];
                st.exposure = 0.5;
                st.speed_variation = 0.3;
            }
            s
        }
        "two-plane-shadow" => {
            // Desk and back wall; the decoder is not told where the lamp is.
            // A point lamp high to the left, level with the camera, an
            // upright stick carried across in front of it: the shadow runs
            // up the desk and on up the wall, so both reference regions see
            // it in most frames, and the shadow planes pass well clear of
            // the camera centre.
            let mut s = base(webcam([0.0, -520.0, 300.0], [0.0, 100.0, 90.0]));
            s.ambient = 0.08;
            s.wall = Some(WallSpec {
                distance: 150.0,
                albedo: 0.6,
                texture: None,
            });
            s.lamp = Some(LampSpec {
                position: [-600.0, -620.0, 480.0],
                radius: 0.0,
                brightness: 1.0,
                reference_distance: 750.0,
                samples: 12,
            });
            s.stick = Some(StickSpec {
                radius: 3.0,
                length: 240.0,
                direction: [0.256, -0.227, 0.940],
                start: [-482.0, -388.0, 370.0],
                end: [-384.0, -475.0, 370.0],
                frames: 120,
                exposure: 0.9,
                // Tilting along the motion, more and more (+20° → −20°), so
                // the shadow planes do not all share one line and the lamp
                // can be recovered from them.
                end_direction: Some([-0.256, 0.227, 0.940]),
                speed_variation: 0.0,
            });
            s.objects.push(object(
                "sphere",
                ShapeSpec::Sphere { radius: 45.0 },
                [-70.0, 20.0, 45.0],
                0.8,
            ));
            s.objects.push(object(
                "cylinder",
                ShapeSpec::Cylinder {
                    radius: 28.0,
                    height: 110.0,
                },
                [75.0, 30.0, 55.0],
                0.75,
            ));
            s
        }
        "checkerboard-12-views" => {
            let mut s = Scene::new(board_camera());
            s.seed = 1;
            s.ambient = 0.55;
            s.background = 0.12;
            s.lamp = Some(LampSpec {
                position: [-300.0, -400.0, -100.0],
                radius: 20.0,
                brightness: 0.45,
                reference_distance: 700.0,
                samples: 4,
            });
            s.board = Some(BoardSpec {
                corners: [9, 6],
                square: 25.0,
                views: 12,
                distance: [380.0, 600.0],
                max_tilt_deg: 35.0,
                margin_px: 8.0,
                centre_spread: 0.4,
                coverage_candidates: 0,
            });
            s
        }
        "checkerboard-coverage-24-views" => {
            // What a user is told to do for a distortion calibration: a
            // board with many corners, held in every part of the image (into
            // its corners) and tilted, each view filling what earlier ones
            // left empty.
            let mut s = scene("checkerboard-12-views")?;
            s.camera.supersampling = 4;
            if let Some(l) = s.lamp.as_mut() {
                // Nothing can shadow the board: one lamp sample is exact.
                l.samples = 1;
            }
            // A dense board of small squares: its two-square white margin
            // is thin in the image, so corners reach close to the borders,
            // and 315 corners a view average the detection noise down
            // where the model is extrapolated (a 15x11 board of 15 mm
            // squares left 0.12 px at the image corners). Not nearer than
            // 300 mm (the board must fit) nor farther than 600 mm or tilted
            // beyond 40° (squares under ~6 px defeat the detector).
            s.board = Some(BoardSpec {
                corners: [21, 15],
                square: 10.0,
                views: 24,
                distance: [300.0, 600.0],
                max_tilt_deg: 40.0,
                margin_px: 8.0,
                centre_spread: 1.0,
                coverage_candidates: 100,
            });
            s
        }
        "procam-board-5-views" => {
            let mut s = Scene::new(board_camera());
            s.seed = 1;
            s.ambient = 0.04;
            s.background = 0.02;
            s.projector = Some(ProjectorSpec {
                size: [1024, 768],
                fov_deg: Some(40.0),
                fx: None,
                fy: None,
                cx: None,
                cy: None,
                distortion: Distortion::default(),
                eye: [120.0, 0.0, 0.0],
                target: [20.0, 0.0, 1000.0],
                up: [0.0, -1.0, 0.0],
                blur: 0.6,
                gamma: 2.2,
                black_level: 0.03,
                brightness: 0.85,
                reference_distance: 600.0,
            });
            s.board = Some(BoardSpec {
                corners: [9, 7],
                square: 30.0,
                views: 5,
                distance: [550.0, 750.0],
                max_tilt_deg: 30.0,
                margin_px: 10.0,
                centre_spread: 0.4,
                coverage_candidates: 0,
            });
            s
        }
        "pencil-8-shots" => {
            let mut s = base(desk_cam());
            s.ambient = 0.1;
            s.lamp = Some(LampSpec {
                position: [-350.0, 100.0, 450.0],
                radius: 3.0,
                brightness: 0.7,
                reference_distance: 580.0,
                samples: 12,
            });
            s.pencil = Some(PencilSpec {
                height: 80.0,
                radius: 3.5,
                shots: 8,
                area: [-150.0, -120.0, 120.0, 150.0],
            });
            s
        }
        "turntable-6" => {
            let mut s = base(desk_cam());
            s.projector = Some(projector_1280());
            let mut b = object(
                "box",
                ShapeSpec::Box {
                    size: [90.0, 50.0, 60.0],
                },
                [-15.0, 0.0, 30.0],
                0.8,
            );
            b.rotation_deg = [0.0, 0.0, 20.0];
            s.objects.push(b);
            s.objects.push(object(
                "sphere",
                ShapeSpec::Sphere { radius: 25.0 },
                [50.0, 10.0, 25.0],
                0.8,
            ));
            s.turntable = Some(TurntableSpec {
                views: 6,
                center: [0.0, 0.0],
                step_deg: 60.0,
            });
            s
        }
        other => {
            return Err(DatasetError::UnknownPreset {
                name: other.into(),
                kind: "any render".into(),
                available: PRESETS
                    .iter()
                    .map(|(n, _)| *n)
                    .collect::<Vec<_>>()
                    .join(", "),
            })
        }
    })
}

/// A preset for a render kind: fails with the list of fitting presets when
/// the name is unknown or made for another kind.
pub fn scene_for(kind: Kind, name: &str) -> Result<Scene, DatasetError> {
    match PRESETS.iter().find(|(n, _)| *n == name) {
        Some((_, k)) if *k == kind => scene(name),
        _ => Err(DatasetError::UnknownPreset {
            name: name.into(),
            kind: kind.name().into(),
            available: names_for(kind),
        }),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_preset_validates() {
        for (name, kind) in PRESETS {
            let s = scene_for(*kind, name).unwrap();
            s.validate().unwrap_or_else(|e| panic!("{name}: {e}"));
            s.clone().with_size(160, 120).validate().unwrap();
        }
        assert!(scene_for(Kind::Shadow, "plane").is_err());
    }
}
