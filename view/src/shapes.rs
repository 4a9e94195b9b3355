//! The scene's obstacles as drawable shapes, in the geometry detection
//! measures against (docs/method.md §6): boxes as boxes, polyhedra, faces
//! and meshes as triangles, bars as capsules, plain edges as lines, balls
//! as spheres, the bounding box as its outline. Arm links are not here:
//! they move, and are drawn from each frame's joints.

use controller::detection::{Database, FeatureShape};
use controller::geometry::polygon::ConvexPolygon;
use nalgebra::UnitQuaternion;

/// One drawable primitive (world frame, m).
#[derive(Debug, Clone, PartialEq)]
pub enum Shape {
    /// An oriented box.
    Box {
        /// Its centre.
        center: [f64; 3],
        /// Half its extent along each of its axes.
        half: [f64; 3],
        /// Its orientation (x, y, z, w).
        rotation: [f64; 4],
    },
    /// Triangles over shared vertices (counter-clockwise seen from outside).
    Triangles {
        /// The vertices.
        vertices: Vec<[f64; 3]>,
        /// Vertex indices, three per triangle.
        triangles: Vec<[u32; 3]>,
    },
    /// A capsule: a bar of radius `radius` about the axis a–b.
    Capsule {
        /// One end of the axis.
        a: [f64; 3],
        /// The other end.
        b: [f64; 3],
        /// Its radius.
        radius: f64,
    },
    /// A plain edge.
    Line {
        /// One end.
        a: [f64; 3],
        /// The other end.
        b: [f64; 3],
    },
    /// A ball.
    Sphere {
        /// Its centre.
        center: [f64; 3],
        /// Its radius.
        radius: f64,
    },
    /// The box the arm must stay inside, drawn as its outline.
    Bounds {
        /// Its least corner.
        min: [f64; 3],
        /// Its greatest corner.
        max: [f64; 3],
    },
}

/// A scene object's shapes under its name.
#[derive(Debug, Clone, PartialEq)]
pub struct ObjectShapes {
    /// The object's index in the database.
    pub object: usize,
    /// Its name (unique in the scene).
    pub name: String,
    /// Its category's name.
    pub category: &'static str,
    /// Its shapes.
    pub shapes: Vec<Shape>,
}

/// Fan a convex polygon's triangles onto `vertices`/`triangles`.
fn fan(poly: &ConvexPolygon, vertices: &mut Vec<[f64; 3]>, triangles: &mut Vec<[u32; 3]>) {
    // Meshes are bounded well below u32::MAX vertices (MAX_TRIANGLES).
    #[allow(clippy::cast_possible_truncation)]
    let base = vertices.len() as u32;
    vertices.extend(poly.vertices().iter().map(|v| [v.x, v.y, v.z]));
    #[allow(clippy::cast_possible_truncation)]
    let n = poly.vertices().len() as u32;
    for i in 1..n.saturating_sub(1) {
        triangles.push([base, base + i, base + i + 1]);
    }
}

/// The static obstacles of `db`, one entry per object that has any.
pub fn obstacles(db: &Database) -> Vec<ObjectShapes> {
    let mut out = Vec::new();
    for (i, o) in db.objects.iter().enumerate() {
        let mut shapes = Vec::new();
        let mut bounds_done = false;
        for f in db.features.get(o.features.clone()).unwrap_or(&[]) {
            match &f.shape {
                FeatureShape::Edge { segment, radius } if *radius > 0.0 => {
                    shapes.push(Shape::Capsule { a: segment.a.into(), b: segment.b.into(), radius: *radius })
                }
                FeatureShape::Edge { segment, .. } => {
                    shapes.push(Shape::Line { a: segment.a.into(), b: segment.b.into() });
                }
                FeatureShape::Face(p) => {
                    let (mut v, mut t) = (Vec::new(), Vec::new());
                    fan(p, &mut v, &mut t);
                    shapes.push(Shape::Triangles { vertices: v, triangles: t });
                }
                FeatureShape::Polyhedron(p) => {
                    let (mut v, mut t) = (Vec::new(), Vec::new());
                    for face in p.faces() {
                        fan(face, &mut v, &mut t);
                    }
                    shapes.push(Shape::Triangles { vertices: v, triangles: t });
                }
                FeatureShape::Mesh(m) => {
                    let (mut v, mut t) = (Vec::new(), Vec::new());
                    for tri in m.triangles() {
                        fan(tri, &mut v, &mut t);
                    }
                    shapes.push(Shape::Triangles { vertices: v, triangles: t });
                }
                FeatureShape::Sphere(s) => {
                    shapes.push(Shape::Sphere { center: s.center.into(), radius: s.radius })
                }
                FeatureShape::Box(b) => {
                    let r = UnitQuaternion::from_matrix(&b.rotation);
                    let c = r.coords;
                    shapes.push(Shape::Box {
                        center: b.center.into(),
                        half: b.half.into(),
                        rotation: [c.x, c.y, c.z, c.w],
                    });
                }
                FeatureShape::Wall { bounds, .. } => {
                    if !bounds_done {
                        bounds_done = true;
                        shapes.push(Shape::Bounds { min: bounds.min.into(), max: bounds.max.into() });
                    }
                }
                // Moving: drawn per frame (arms), or from readings (sensed).
                FeatureShape::ArmLink { .. } | FeatureShape::Sensed { .. } | FeatureShape::Cloud { .. } => {}
            }
        }
        if !shapes.is_empty() {
            out.push(ObjectShapes { object: i, name: o.name.clone(), category: o.category.name(), shapes });
        }
    }
    out
}

/// The twelve edges of an axis-aligned box, as point pairs.
pub fn box_edges(min: [f64; 3], max: [f64; 3]) -> [[[f64; 3]; 2]; 12] {
    let corner = |i: usize| {
        [
            if i & 1 == 0 { min[0] } else { max[0] },
            if i & 2 == 0 { min[1] } else { max[1] },
            if i & 4 == 0 { min[2] } else { max[2] },
        ]
    };
    let mut out = [[[0.0; 3]; 2]; 12];
    let mut k = 0;
    for i in 0..8 {
        for bit in [1, 2, 4] {
            if i & bit == 0 {
                out[k] = [corner(i), corner(i | bit)];
                k += 1;
            }
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use controller::scene::Scene;

    #[test]
    fn every_static_feature_of_the_shipped_scenes_is_drawn() {
        for name in ["rrc-lab", "rrc-cell", "ranger", "iiwa-table", "panda-shelf"] {
            let Ok(scene) = Scene::load(name) else { panic!("shipped scene {name}") };
            let db = &scene.database;
            let drawn = obstacles(db);
            for (i, o) in db.objects.iter().enumerate() {
                let static_features = db.features[o.features.clone()]
                    .iter()
                    .filter(|f| {
                        !matches!(f.shape, FeatureShape::ArmLink { .. } | FeatureShape::Sensed { .. })
                    })
                    .count();
                let entry = drawn.iter().find(|d| d.object == i);
                assert_eq!(static_features > 0, entry.is_some(), "{name}: {}", o.name);
                if let Some(e) = entry {
                    let walls = db.features[o.features.clone()]
                        .iter()
                        .filter(|f| matches!(f.shape, FeatureShape::Wall { .. }))
                        .count();
                    // Six walls are one outline; every other feature one shape.
                    let expect = static_features - walls + usize::from(walls > 0);
                    assert_eq!(e.shapes.len(), expect, "{name}: {}", o.name);
                }
            }
        }
    }

    #[test]
    fn a_box_keeps_its_corners_and_a_face_its_area() {
        use controller::Vec3;
        use controller::geometry::obb::Obb;
        let rot = nalgebra::Rotation3::from_euler_angles(0.3, -0.2, 1.1);
        let obb =
            Obb { center: Vec3::new(1.0, 2.0, 3.0), rotation: *rot.matrix(), half: Vec3::new(0.1, 0.2, 0.3) };
        let mut db = Database::new(0.1, 0.3, 0.05).unwrap_or_else(|e| panic!("{e}"));
        let face = ConvexPolygon::new(vec![
            Vec3::new(0.0, 0.0, 0.0),
            Vec3::new(1.0, 0.0, 0.0),
            Vec3::new(1.0, 2.0, 0.0),
            Vec3::new(0.0, 2.0, 0.0),
        ])
        .unwrap_or_else(|e| panic!("{e}"));
        db.add_object("b", controller::detection::Category::ArmVehicle, None, vec![FeatureShape::Box(obb)])
            .unwrap_or_else(|e| panic!("{e}"));
        db.add_object("f", controller::detection::Category::ArmVehicle, None, vec![FeatureShape::Face(face)])
            .unwrap_or_else(|e| panic!("{e}"));
        let drawn = obstacles(&db);
        let Shape::Box { center, half, rotation } = &drawn[0].shapes[0] else { panic!("{:?}", drawn[0]) };
        let q = UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(
            rotation[3],
            rotation[0],
            rotation[1],
            rotation[2],
        ));
        for corner in [Vec3::new(1.0, 1.0, 1.0), Vec3::new(-1.0, 1.0, -1.0)] {
            let ours = Vec3::from(*center) + q * corner.component_mul(&Vec3::from(*half));
            let theirs = obb.center + obb.rotation * corner.component_mul(&obb.half);
            assert!((ours - theirs).norm() < 1e-12, "{ours} vs {theirs}");
        }
        let Shape::Triangles { vertices, triangles } = &drawn[1].shapes[0] else { panic!("{:?}", drawn[1]) };
        let area: f64 = triangles
            .iter()
            .map(|t| {
                let [a, b, c] = t.map(|i| Vec3::from(vertices[i as usize]));
                (b - a).cross(&(c - a)).norm() / 2.0
            })
            .sum();
        assert!((area - 2.0).abs() < 1e-12, "{area}");
    }

    #[test]
    fn a_box_outline_has_twelve_edges_of_the_box() {
        let e = box_edges([0.0; 3], [1.0, 2.0, 3.0]);
        let total: f64 = e
            .iter()
            .map(|[a, b]| ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt())
            .sum();
        assert!((total - 4.0 * (1.0 + 2.0 + 3.0)).abs() < 1e-12, "{total}");
    }
}
