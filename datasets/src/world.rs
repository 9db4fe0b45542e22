//! The scene made ready to render: shapes built, poses as transforms, the
//! camera, projector and lamp as models, ray queries over all objects.

use std::sync::Arc;

use genscan_calibration::{Camera, Plane, Pose};
use nalgebra::{Matrix3, Point3, Vector3};

use crate::mesh::TriMesh;
use crate::scene::{Scene, ShapeSpec};
use crate::shape::{
    BoxShape, CylinderShape, LocalHit, PlaneShape, Ray, Shape, SphereShape, TorusShape,
};
use crate::texture::Texture;
use crate::DatasetError;

/// Builds a shape from its description, checking its parameters.
pub fn build_shape(spec: &ShapeSpec) -> Result<Arc<dyn Shape>, DatasetError> {
    let pos = |field: &str, v: f64| {
        if v.is_finite() && v > 0.0 {
            Ok(v)
        } else {
            Err(DatasetError::invalid(field, format!("{v} must be > 0")))
        }
    };
    Ok(match spec {
        ShapeSpec::Plane { size } => Arc::new(PlaneShape {
            half: [
                pos("size[0]", size[0])? / 2.0,
                pos("size[1]", size[1])? / 2.0,
            ],
        }),
        ShapeSpec::Sphere { radius } => Arc::new(SphereShape {
            radius: pos("radius", *radius)?,
        }),
        ShapeSpec::Cylinder { radius, height } => Arc::new(CylinderShape {
            radius: pos("radius", *radius)?,
            height: pos("height", *height)?,
        }),
        ShapeSpec::Box { size } => Arc::new(BoxShape {
            half: Vector3::new(
                pos("size[0]", size[0])?,
                pos("size[1]", size[1])?,
                pos("size[2]", size[2])?,
            ) / 2.0,
        }),
        ShapeSpec::Torus { major, minor } => {
            let (r, m) = (pos("major", *major)?, pos("minor", *minor)?);
            if m >= r {
                return Err(DatasetError::invalid(
                    "minor",
                    format!("{m} must be smaller than major = {r}"),
                ));
            }
            Arc::new(TorusShape { major: r, minor: m })
        }
        ShapeSpec::Mesh { file, scale } => Arc::new(TriMesh::load(file, pos("scale", *scale)?)?),
        ShapeSpec::Generative { name, resolution } => {
            let model = match name.as_str() {
                "spoon" => genscan_fit::truth::spoon(),
                "banana" => genscan_fit::truth::banana(),
                "bowl" => genscan_fit::truth::bowl(),
                "superquadric" => genscan_fit::truth::superquadric(),
                "blend" => genscan_fit::truth::blend(),
                other => {
                    return Err(DatasetError::invalid(
                        "name",
                        format!(
                            "unknown generative model `{other}` (spoon, banana, bowl, superquadric, blend)"
                        ),
                    ))
                }
            };
            Arc::new(
                tessellated(&model, *resolution).map_err(|m| DatasetError::invalid("name", m))?,
            )
        }
        ShapeSpec::Model { file, resolution } => {
            let mf = genscan_fit::file::ModelFile::read(file).map_err(|e| DatasetError::Mesh {
                path: file.clone(),
                message: e.to_string(),
            })?;
            Arc::new(
                tessellated(&mf.model, *resolution).map_err(|message| DatasetError::Mesh {
                    path: file.clone(),
                    message,
                })?,
            )
        }
    })
}

/// A generative model as a ray-castable mesh: its own tessellation.
fn tessellated(model: &genscan_fit::GenerativeModel, res: [u32; 2]) -> Result<TriMesh, String> {
    if res[0] < 3 || res[1] < 3 || res[0] > 4096 || res[1] > 4096 {
        return Err(format!(
            "resolution {res:?} must be in 3..=4096 per direction"
        ));
    }
    let m = model.tessellate(res[0] as usize, res[1] as usize);
    TriMesh::new(
        m.vertices
            .iter()
            .map(|v| Point3::new(v[0], v[1], v[2]))
            .collect(),
        m.triangles,
    )
}

/// One object of the world.
#[derive(Debug, Clone)]
pub struct Object {
    /// 1-based id written to the truth's object_id channel (0 = nothing).
    pub id: u32,
    pub name: String,
    pub kind: String,
    pub shape: Arc<dyn Shape>,
    /// `T_world_object`.
    pub pose: Pose,
    inv: Pose,
    pub albedo: f64,
    pub texture: Option<Texture>,
    /// The object's parameters as written to truth.json (its shape spec).
    pub params: serde_json::Value,
    /// World bounding sphere for a quick reject (radius ∞ for planes).
    centre: Point3<f64>,
    radius: f64,
}

impl Object {
    pub fn new(
        name: impl Into<String>,
        shape: Arc<dyn Shape>,
        pose: Pose,
        albedo: f64,
        texture: Option<Texture>,
    ) -> Self {
        let b = shape.bounds();
        let unbounded = shape.kind() == "plane" && b.radius() > 1e6;
        Self {
            id: 0,
            name: name.into(),
            kind: shape.kind().into(),
            centre: pose.apply(&b.center()),
            radius: if unbounded {
                f64::INFINITY
            } else {
                b.radius() * 1.000001 + 1e-9
            },
            inv: pose.inverse(),
            shape,
            pose,
            albedo,
            texture,
            params: serde_json::Value::Null,
        }
    }

    /// The same object with its parameters recorded for truth.json.
    pub fn with_params(mut self, params: serde_json::Value) -> Self {
        self.params = params;
        self
    }

    /// The nearest hit in world coordinates.
    pub fn intersect(&self, ray: &Ray, t_min: f64, t_max: f64) -> Option<LocalHit> {
        if self.radius.is_finite() {
            let oc = ray.origin - self.centre;
            let b = oc.dot(&ray.dir);
            let c = oc.norm_squared() - self.radius * self.radius;
            if c > 0.0 && (b > 0.0 || b * b < c) {
                return None;
            }
        }
        let local = Ray {
            origin: self.inv.apply(&ray.origin),
            dir: self.inv.apply_vector(&ray.dir),
        };
        let mut h = self.shape.intersect(&local, t_min, t_max)?;
        h.normal = self.pose.apply_vector(&h.normal);
        Some(h)
    }

    pub fn albedo_at(&self, uv: [f64; 2]) -> f64 {
        match &self.texture {
            Some(t) => t.albedo(uv, self.albedo),
            None => self.albedo,
        }
    }

    pub fn contains_world(&self, p: &Point3<f64>) -> bool {
        self.shape.contains(&self.inv.apply(p))
    }
}

/// A surface point seen by a ray.
#[derive(Debug, Clone, Copy)]
pub struct SurfaceHit {
    pub t: f64,
    pub point: Point3<f64>,
    /// Unit normal facing the ray's origin.
    pub normal: Vector3<f64>,
    pub albedo: f64,
    /// Index into [`World::objects`].
    pub object: usize,
}

/// The projector as a light: model, pose and optics.
#[derive(Debug, Clone)]
pub struct ProjectorLight {
    pub model: Camera,
    /// `T_proj_world`.
    pub pose: Pose,
    pub center: Point3<f64>,
    pub blur: f64,
    pub gamma: f64,
    pub black_level: f64,
    pub brightness: f64,
    pub reference_distance: f64,
}

/// The lamp as a light.
#[derive(Debug, Clone)]
pub struct LampLight {
    pub position: Point3<f64>,
    /// Unit-disc sample offsets (see [`LampLight::disc_pattern`]).
    pub pattern: Vec<[f64; 2]>,
    pub radius: f64,
    pub brightness: f64,
    pub reference_distance: f64,
    pub samples: u32,
}

impl LampLight {
    /// Unit-disc offsets of the samples: a Vogel sunflower spiral, evenly
    /// spread over the area and the same for every point, so renders are
    /// deterministic and penumbrae smooth.
    pub fn disc_pattern(&self) -> Vec<[f64; 2]> {
        let n = if self.radius > 0.0 {
            self.samples.max(1)
        } else {
            1
        };
        if n == 1 {
            return vec![[0.0, 0.0]];
        }
        let golden = std::f64::consts::PI * (3.0 - 5f64.sqrt());
        (0..n)
            .map(|k| {
                let r = ((k as f64 + 0.5) / n as f64).sqrt();
                let th = golden * k as f64;
                [r * th.cos(), r * th.sin()]
            })
            .collect()
    }

    /// Sample points on the lamp's disc as seen from `x` (a sphere of light
    /// looks like a disc facing the viewer), from [`LampLight::disc_pattern`].
    pub fn disc_samples(&self, x: &Point3<f64>, pattern: &[[f64; 2]], out: &mut Vec<Point3<f64>>) {
        out.clear();
        if pattern.len() <= 1 {
            out.push(self.position);
            return;
        }
        let w = (self.position - x).normalize();
        let a = if w.x.abs() < 0.9 {
            Vector3::x()
        } else {
            Vector3::y()
        };
        let u = w.cross(&a).normalize() * self.radius;
        let v = w.cross(&u);
        out.extend(pattern.iter().map(|o| self.position + u * o[0] + v * o[1]));
    }
}

/// The renderable world.
#[derive(Debug, Clone)]
pub struct World {
    pub camera: Camera,
    /// `T_cam_world`.
    pub cam_pose: Pose,
    pub cam_center: Point3<f64>,
    pub projector: Option<ProjectorLight>,
    pub lamp: Option<LampLight>,
    pub objects: Vec<Object>,
    pub ambient: f64,
    pub background: f64,
    /// Index of the desk and wall in `objects`, when present.
    pub desk: Option<usize>,
    pub wall: Option<usize>,
}

/// `T_world_wall`: local x → world x, local y → world z, normal (local z) → −y.
pub fn wall_pose(distance: f64) -> Pose {
    let r = Matrix3::from_columns(&[Vector3::x(), Vector3::z(), -Vector3::y()]);
    Pose::new(r, Vector3::new(0.0, distance, 0.0))
}

impl World {
    /// Builds the world of a validated scene.
    pub fn new(scene: &Scene) -> Result<Self, DatasetError> {
        scene.validate()?;
        let camera = scene.camera.camera()?;
        let cam_pose = scene.camera.pose()?;
        let projector = match &scene.projector {
            Some(p) => {
                let pose = p.pose()?;
                Some(ProjectorLight {
                    model: p.camera()?,
                    center: pose.inverse().apply(&Point3::origin()),
                    pose,
                    blur: p.blur,
                    gamma: p.gamma,
                    black_level: p.black_level,
                    brightness: p.brightness,
                    reference_distance: p.reference_distance,
                })
            }
            None => None,
        };
        let lamp = scene.lamp.as_ref().map(|l| {
            let mut lamp = LampLight {
                position: Point3::from(l.position),
                pattern: Vec::new(),
                radius: l.radius,
                brightness: l.brightness,
                reference_distance: l.reference_distance,
                samples: l.samples,
            };
            lamp.pattern = lamp.disc_pattern();
            lamp
        });
        let mut w = World {
            camera,
            cam_center: cam_pose.inverse().apply(&Point3::origin()),
            cam_pose,
            projector,
            lamp,
            objects: Vec::new(),
            ambient: scene.ambient,
            background: scene.background,
            desk: None,
            wall: None,
        };
        let infinite = Arc::new(PlaneShape {
            half: [f64::INFINITY; 2],
        });
        if let Some(d) = &scene.desk {
            let shape: Arc<dyn Shape> = match d.size {
                Some(s) => Arc::new(PlaneShape {
                    half: [s[0] / 2.0, s[1] / 2.0],
                }),
                None => infinite.clone(),
            };
            w.desk = Some(
                w.add(
                    Object::new("desk", shape, Pose::identity(), d.albedo, d.texture.clone())
                        .with_params(
                            serde_json::json!({"kind": "plane", "world": "z = 0", "size": d.size}),
                        ),
                ),
            );
        }
        if let Some(wall) = &scene.wall {
            w.wall = Some(w.add(Object::new(
                "wall",
                infinite.clone(),
                wall_pose(wall.distance),
                wall.albedo,
                wall.texture.clone(),
            )
            .with_params(serde_json::json!({"kind": "plane", "world": format!("y = {}", wall.distance)}))));
        }
        for (i, o) in scene.objects.iter().enumerate() {
            let name = o.name.clone().unwrap_or_else(|| format!("object{i}"));
            let params = serde_json::to_value(&o.shape).unwrap_or_default();
            w.add(
                Object::new(
                    name,
                    build_shape(&o.shape)?,
                    o.pose(),
                    o.albedo,
                    o.texture.clone(),
                )
                .with_params(params),
            );
        }
        Ok(w)
    }

    /// Adds an object and returns its index (its id is index + 1).
    pub fn add(&mut self, mut o: Object) -> usize {
        o.id = self.objects.len() as u32 + 1;
        self.objects.push(o);
        self.objects.len() - 1
    }

    /// The nearest surface along a world ray.
    pub fn intersect(&self, ray: &Ray, t_max: f64) -> Option<SurfaceHit> {
        let mut best: Option<(usize, LocalHit)> = None;
        let mut limit = t_max;
        for (i, o) in self.objects.iter().enumerate() {
            if let Some(h) = o.intersect(ray, 1e-9, limit) {
                limit = h.t;
                best = Some((i, h));
            }
        }
        best.map(|(i, h)| {
            let mut n = h.normal;
            if n.dot(&ray.dir) > 0.0 {
                n = -n;
            }
            SurfaceHit {
                t: h.t,
                point: ray.at(h.t),
                normal: n,
                albedo: self.objects[i].albedo_at(h.uv),
                object: i,
            }
        })
    }

    /// Whether anything blocks the segment from surface point `x` (normal
    /// `n`, on the side facing `to`) to `to`.
    pub fn occluded(&self, x: &Point3<f64>, n: &Vector3<f64>, to: &Point3<f64>) -> bool {
        // Offset along the normal so the surface does not shadow itself.
        let side = if n.dot(&(to - x)) >= 0.0 { 1.0 } else { -1.0 };
        let origin = x + n * (side * 1e-6 * (1.0 + x.coords.norm()));
        let d = to - origin;
        let dist = d.norm();
        let ray = Ray {
            origin,
            dir: d / dist,
        };
        let t_max = dist * (1.0 - 1e-9);
        self.objects
            .iter()
            .any(|o| o.intersect(&ray, 0.0, t_max).is_some())
    }

    /// The camera ray (world frame) through a pixel position, or `None`
    /// where the distortion model does not invert.
    pub fn camera_ray(&self, u: f64, v: f64) -> Option<Ray> {
        let d = self.camera.unproject(nalgebra::Point2::new(u, v)).ok()?;
        Some(Ray {
            origin: self.cam_center,
            dir: self.cam_pose.rotation.transpose() * d,
        })
    }

    /// Projector coordinates of a world point lit by the projector, with the
    /// light's irradiance factor cos θ · (d_ref / r)² · brightness, or
    /// `None` when the point faces away, is occluded or projects outside.
    pub fn projector_light(
        &self,
        x: &Point3<f64>,
        n: &Vector3<f64>,
        check_inside: bool,
    ) -> Option<([f64; 2], f64)> {
        let p = self.projector.as_ref()?;
        let to = p.center - x;
        let r = to.norm();
        let cos = n.dot(&to) / r;
        if cos <= 0.0 {
            return None;
        }
        let xp = p.pose.apply(x);
        let px = p.model.project(&xp).ok()?;
        if check_inside && !p.model.contains(px) {
            return None;
        }
        if self.occluded(x, n, &p.center) {
            return None;
        }
        let k = p.brightness * cos * (p.reference_distance / r).powi(2);
        Some(([px.x, px.y], k))
    }

    /// The lamp's irradiance factor at `x` (cos θ · (d_ref / r)² ·
    /// brightness from the lamp centre) and which disc samples are visible
    /// (bit k set = sample k unoccluded). `None` without a lamp or facing away.
    pub fn lamp_light(
        &self,
        x: &Point3<f64>,
        n: &Vector3<f64>,
        scratch: &mut Vec<Point3<f64>>,
    ) -> Option<(f64, u32)> {
        let l = self.lamp.as_ref()?;
        let to = l.position - x;
        let r = to.norm();
        let cos = n.dot(&to) / r;
        if cos <= 0.0 {
            return None;
        }
        l.disc_samples(x, &l.pattern, scratch);
        let all = if scratch.len() >= 32 {
            u32::MAX
        } else {
            (1u32 << scratch.len()) - 1
        };
        // Far from any shadow edge the centre and four rim points agree and
        // the whole disc is taken as seen or hidden; only in penumbrae are
        // all samples cast. (Misses only occluders smaller than the lamp's
        // disc that hide neither its centre nor its rim.)
        if scratch.len() > 5 {
            let w = (l.position - x).normalize();
            let a = if w.x.abs() < 0.9 {
                Vector3::x()
            } else {
                Vector3::y()
            };
            let u = w.cross(&a).normalize() * l.radius;
            let v = w.cross(&u);
            let probes = [
                l.position,
                l.position + u,
                l.position - u,
                l.position + v,
                l.position - v,
            ];
            let seen: Vec<bool> = probes.iter().map(|p| !self.occluded(x, n, p)).collect();
            if seen.iter().all(|&s| s == seen[0]) {
                let k = l.brightness * cos * (l.reference_distance / r).powi(2);
                return Some((k, if seen[0] { all } else { 0 }));
            }
        }
        let mut mask = 0u32;
        for (k, s) in scratch.iter().enumerate() {
            if !self.occluded(x, n, s) {
                mask |= 1 << k;
            }
        }
        Some((
            l.brightness * cos * (l.reference_distance / r).powi(2),
            mask,
        ))
    }

    /// A world plane in the camera frame.
    pub fn plane_in_camera(&self, plane_world: &Plane) -> Plane {
        plane_world.transformed(&self.cam_pose)
    }

    /// The desk plane (z = 0) and the wall plane in the camera frame.
    pub fn reference_planes(&self) -> Vec<genscan_calibration::ReferencePlane> {
        let mut out = Vec::new();
        if self.desk.is_some() {
            out.push(genscan_calibration::ReferencePlane {
                name: "desk".into(),
                plane: self.plane_in_camera(&Plane {
                    normal: Vector3::z(),
                    offset: 0.0,
                }),
            });
        }
        if let Some(i) = self.wall {
            let o = &self.objects[i];
            out.push(genscan_calibration::ReferencePlane {
                name: "wall".into(),
                plane: self.plane_in_camera(&Plane {
                    normal: o.pose.rotation * Vector3::z(),
                    offset: (o.pose.rotation * Vector3::z()).dot(&o.pose.translation),
                }),
            });
        }
        out
    }

    /// The true calibration of this rig (camera, projector if any, the
    /// reference planes; the lamp when `with_lamp`).
    pub fn calibration(&self, with_lamp: bool) -> genscan_calibration::Calibration {
        let mut c = genscan_calibration::Calibration::new(self.camera);
        if let Some(p) = &self.projector {
            c.projector = Some(genscan_calibration::Projector {
                intrinsics: p.model,
                pose: p.pose.compose(&self.cam_pose.inverse()),
            });
        }
        if with_lamp {
            if let Some(l) = &self.lamp {
                c.lamp = Some(genscan_calibration::Lamp {
                    position: self.cam_pose.apply(&l.position),
                    std: None,
                });
            }
        }
        c.planes = self.reference_planes();
        c
    }
}
