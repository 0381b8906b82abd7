//! Shared test fixtures: an independent brute-force reference of the robot's primitives (built
//! straight from the URDF chain and the gripper parts, no broad phase), and small scenes.

#![allow(dead_code)]

use nalgebra::{Isometry3, Vector3};
use parry3d_f64::math::{Pose, Rot3, Vector};
use parry3d_f64::shape::SharedShape;
use robots::{CollisionShape, EndEffector, Joints, RobotModel};
use world::{Role, Scene, SceneBox, SceneObject, Shape};

pub fn pose(iso: &Isometry3<f64>) -> Pose {
    let t = iso.translation.vector;
    let r = iso.rotation.into_inner().coords; // (i, j, k, w)
    Pose::from_parts(
        Vector::new(t.x, t.y, t.z),
        Rot3::from_xyzw(r.x, r.y, r.z, r.w),
    )
}

/// A robot primitive in the world: body name, chain frame it rides on, pose, shape, and
/// whether it is checked against the environment and against other links.
pub struct RefShape {
    pub body: String,
    pub frame: usize,
    pub pose: Pose,
    pub shape: SharedShape,
    pub environment: bool,
    pub self_pairs: bool,
}

/// Parry cylinders are along y; turn y into z.
fn y_to_z() -> Isometry3<f64> {
    Isometry3::rotation(Vector3::new(std::f64::consts::FRAC_PI_2, 0.0, 0.0))
}

pub fn reference_robot(
    robot: &RobotModel,
    gripper: &EndEffector,
    world_from_base: &Isometry3<f64>,
    q: &Joints,
) -> Vec<RefShape> {
    let mut out = Vec::new();
    let link_poses = robot.chain.link_poses(q);
    for (link, base_from_link) in robot.chain.links.iter().zip(&link_poses) {
        // A link with a self-collision model meets other links with it, the rest with its
        // ordinary primitives.
        let separate = !link.self_collisions.is_empty();
        let placed = link
            .collisions
            .iter()
            .map(|c| (c, true, !separate))
            .chain(link.self_collisions.iter().map(|c| (c, false, true)));
        for (c, environment, self_pairs) in placed {
            let world_from_shape = world_from_base * base_from_link * c.link_from_shape;
            let (p, s) = match c.shape {
                CollisionShape::Capsule { radius, length } => (
                    world_from_shape,
                    SharedShape::capsule_z(length / 2.0, radius),
                ),
                CollisionShape::Sphere { radius } => (world_from_shape, SharedShape::ball(radius)),
                CollisionShape::Cuboid { size } => (
                    world_from_shape,
                    SharedShape::cuboid(size.x / 2.0, size.y / 2.0, size.z / 2.0),
                ),
                CollisionShape::Cylinder { radius, length } => (
                    world_from_shape * y_to_z(),
                    SharedShape::cylinder(length / 2.0, radius),
                ),
                CollisionShape::ConvexHull { ref points, radius } => {
                    let points: Vec<_> =
                        points.iter().map(|p| Vector::new(p.x, p.y, p.z)).collect();
                    (
                        world_from_shape,
                        SharedShape::round_convex_hull(&points, radius)
                            .expect("a hull of the shipped points"),
                    )
                }
            };
            out.push(RefShape {
                body: link.name.clone(),
                frame: link.frame,
                pose: pose(&p),
                shape: s,
                environment,
                self_pairs,
            });
        }
    }
    let world_from_flange = world_from_base * robot.flange_pose(q);
    for part in &gripper.parts {
        out.push(RefShape {
            body: "gripper".into(),
            frame: 6,
            pose: pose(&(world_from_flange * part.flange_from_part)),
            shape: SharedShape::cuboid(part.size.x / 2.0, part.size.y / 2.0, part.size.z / 2.0),
            environment: true,
            self_pairs: true,
        });
    }
    out
}

/// Environment solids: name, pose, shape (floor first).
pub fn reference_env(scene: &Scene) -> Vec<(String, Pose, SharedShape)> {
    let mut out = vec![(
        "floor".to_string(),
        pose(&Isometry3::translation(0.0, 0.0, -0.5)),
        SharedShape::cuboid(50.0, 50.0, 0.5),
    )];
    for o in &scene.objects {
        let (p, s) = match o.shape {
            Shape::Cuboid { half_extents: h } => {
                (o.world_from_object, SharedShape::cuboid(h.x, h.y, h.z))
            }
            Shape::Cylinder {
                radius,
                half_height,
            } => (
                o.world_from_object * y_to_z(),
                SharedShape::cylinder(half_height, radius),
            ),
        };
        out.push((o.name.clone(), pose(&p), s));
    }
    for b in &scene.boxes {
        out.push((
            b.name.clone(),
            pose(&b.world_from_box),
            SharedShape::cuboid(b.size.x / 2.0, b.size.y / 2.0, b.size.z / 2.0),
        ));
    }
    out
}

/// A scene with only the robot base at `world_from_base`.
pub fn empty_scene(world_from_base: Isometry3<f64>) -> Scene {
    Scene {
        world_from_robot_base: world_from_base,
        objects: Vec::new(),
        boxes: Vec::new(),
        world_from_deposit: None,
    }
}

pub fn scene_box(name: &str, centre: [f64; 3], yaw: f64, size: [f64; 3]) -> SceneBox {
    SceneBox {
        name: name.into(),
        pallet: "test".into(),
        size: Vector3::from(size),
        mass: 1.0,
        world_from_box: Isometry3::new(Vector3::from(centre), Vector3::new(0.0, 0.0, yaw)),
        source: "test".into(),
    }
}

pub fn scene_object(name: &str, world_from_object: Isometry3<f64>, shape: Shape) -> SceneObject {
    SceneObject {
        name: name.into(),
        role: Role::Rack,
        assembly: name.into(),
        shape,
        world_from_object,
        source: "test".into(),
    }
}
