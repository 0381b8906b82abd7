//! The twin: a Rapier world built from a resolved scenario, stepped once per robot control
//! period, implementing `Robot`. Ground truth (box poses, the true grasp offset, contacts) is
//! available only through `Twin`'s own methods, never through `Observation`.

use std::collections::HashSet;

use nalgebra::{Isometry3, Vector2, Vector3};
use rapier3d::prelude::{
    ActiveCollisionTypes, ColliderBuilder, ColliderHandle, Group, ImpulseJointHandle,
    InteractionGroups, InteractionTestMode, JointAxis, MassProperties, MotorModel, PhysicsWorld,
    QueryFilter, Ray, RigidBodyBuilder, RigidBodyHandle, RigidBodyType,
};
use serde::Serialize;

use robots::{
    ChainFrames, Command, DOF, EndEffector, Joints, Motion, Observation, Robot, RobotError,
    RobotMode, RobotModel, RobotSpec, SafetyMode, Wrench, actuator::actuate, io, robot_spec,
    top_grasp_tcp_from_box,
};
use world::{Role, Scenario, Scene, Shape};

use crate::SimError;
use crate::convert::{to_iso, to_pose, to_vector, to_vector3};
use crate::ft::{FtParams, FtSensor};
use crate::suction::{
    GraspStiffness, VacuumGenerator, VacuumParams, cup_holds, cup_loads, seal_reach,
};

/// Physics step (s): the e-Series control period, 500 Hz. CB3 models run several per period.
pub const PHYSICS_DT: f64 = 0.002;
/// Gravitational acceleration (m/s^2).
pub const GRAVITY: f64 = 9.81;

const ARM: Group = Group::GROUP_1;
const BOXES: Group = Group::GROUP_2;
const FIXED: Group = Group::GROUP_3;

/// Friction of each material; Rapier averages the two of a pair (physics-model.md §3):
/// cardboard-cardboard 0.45, cardboard-steel 0.30.
pub const CARDBOARD_FRICTION: f32 = 0.45;
/// Friction of wood (pallets, tables) and the floor.
pub const WOOD_FRICTION: f32 = 0.45;
const STEEL_FRICTION: f32 = 0.15;
/// Radius of a cardboard box's edges (m): corrugated board bends round its folds. With sharp
/// cuboid edges a box pulled out over the layer below caught the next box's back edge in the
/// 5 mm gap and pushed it out of the rack (docs/results/chapter1-physics.md).
pub const BOX_EDGE_RADIUS: f64 = 0.004;
/// Corrugated board barely bounces.
pub const BOX_RESTITUTION: f32 = 0.05;
/// An arm or gripper collider this deep in fixed geometry raises a protective stop (m).
const STOP_PENETRATION: f32 = 0.002;
/// An arm link (not the gripper) this deep in a box raises a protective stop (m): the box is
/// being shoved by the arm rather than touched.
const ARM_BOX_PENETRATION: f32 = 0.005;
/// Rapier wakes a whole island when one of its bodies moves, and a pallet stack is one island:
/// pulling one box would keep all 168 awake. Boxes at rest farther than `FREEZE_DISTANCE` from
/// the gripper and from every moving box become fixed bodies, and turn dynamic again once the
/// gripper or a moving box comes within `WAKE_DISTANCE` (m). Only with `[sim] sleeping`.
const FREEZE_DISTANCE: f64 = 0.6;
const WAKE_DISTANCE: f64 = 0.45;
/// Frozen boxes farther than this have their collider disabled: more than a box spacing
/// (0.33 m) beyond `WAKE_DISTANCE`, so no live box rests on a disabled one.
const DISABLE_DISTANCE: f64 = 0.85;
/// Speed below which a box counts as at rest (m/s, rad/s): above the solver's jitter in an
/// awake stack.
const REST_SPEED: f32 = 0.02;
/// A box this fast (a falling or pushed box) wakes the boxes around it (m/s).
const MOVING_SPEED: f32 = 0.1;
/// A joint speed or box speed beyond this means the simulation blew up.
const RUNAWAY_SPEED: f32 = 50.0;
/// Top speed of the mobile base (m/s): the E80 *Ant* AGV, the mobile robot the thesis names
/// for the prototype (§3.1: "a speed of 0.8 m/s").
pub const BASE_SPEED: f64 = 0.8;
/// Acceleration of the mobile base (m/s^2). The thesis gives none; 0.5 m/s^2 is a typical
/// AGV value with a load on board, kept low enough that a box on the deposit spot does not
/// slide (cardboard on steel, mu 0.3, would slide above ~2.9 m/s^2).
pub const BASE_ACCELERATION: f64 = 0.5;
/// A box resting on the mobile base's deposit spot this close (m, centre in the horizontal
/// plane) and this near the base top (m, its bottom face) counts as delivered.
const DELIVERY_XY: f64 = 0.05;
const DELIVERY_Z: f64 = 0.005;

/// Something that happened in the twin, for reports and recordings.
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum Event {
    /// Cups sealed on a box and the grasp joint was created.
    Grasp {
        /// Simulated time (s).
        time: f64,
        /// The box.
        object: String,
        /// Sealed cups.
        cups: usize,
        /// The box's pose at the seal (ground truth).
        world_from_box: Isometry3<f64>,
        /// The flange's pose at the seal.
        world_from_flange: Isometry3<f64>,
    },
    /// One cup lost its hold (peeled, slipped or twisted off).
    CupPeeled {
        /// Simulated time (s).
        time: f64,
        /// The box.
        object: String,
        /// Cup index on the gripper.
        cup: usize,
    },
    /// The box left the gripper.
    Detach {
        /// Simulated time (s).
        time: f64,
        /// The box.
        object: String,
        /// `released` (vacuum off or blow-off) or `overload` (the vacuum could not hold it).
        reason: String,
        /// The box's pose when it left (ground truth).
        world_from_box: Isometry3<f64>,
        /// The flange's pose when the box left.
        world_from_flange: Isometry3<f64>,
    },
    /// The arm hit fixed geometry and stopped.
    ProtectiveStop {
        /// Simulated time (s).
        time: f64,
        /// Which arm or gripper part hit what.
        what: String,
    },
    /// The zero of the force-torque sensor was set.
    FtZeroed {
        /// Simulated time (s).
        time: f64,
    },
}

/// A box's ground truth.
#[derive(Debug, Clone, PartialEq)]
pub struct BoxState {
    /// Name (`source/0`).
    pub name: String,
    /// Full size (m).
    pub size: Vector3<f64>,
    /// Mass (kg).
    pub mass: f64,
    /// Principal moments of inertia about the centre, along the box's axes (kg m^2), as the
    /// solver has them.
    pub inertia: Vector3<f64>,
    /// `world_from_box`.
    pub world_from_box: Isometry3<f64>,
    /// Resting and asleep in the solver.
    pub sleeping: bool,
    /// In the gripper.
    pub held: bool,
    /// Delivered and taken off the mobile base (out of the world, pose as when taken).
    pub taken: bool,
}

/// A contact point, for recordings.
#[derive(Debug, Clone, PartialEq)]
pub struct ContactPoint {
    /// World position (m).
    pub point: Vector3<f64>,
    /// Force on the first object (N), world axes (normal part).
    pub force: Vector3<f64>,
}

#[derive(Debug, Clone)]
struct BoxBody {
    name: String,
    size: Vector3<f64>,
    mass: f64,
    inertia: Vector3<f64>,
    body: RigidBodyHandle,
    collider: ColliderHandle,
    /// The displacement a grasp at the detected pose produces (x, y, theta in the TCP frame).
    grasp_offset: (f64, f64, f64),
    /// Delivered and taken off the mobile base: out of the world (its body is fixed and its
    /// collider disabled at the pose where it was taken).
    taken: bool,
}

#[derive(Debug, Clone)]
struct CupState {
    /// Seal quality from the last rim-ray test, 0..1.
    quality: f64,
    sealed: bool,
    peeled: bool,
    /// How long the cup's limits have been exceeded (s).
    overloaded_for: f64,
}

#[derive(Debug, Clone)]
struct Grasp {
    joint: ImpulseJointHandle,
    box_index: usize,
    /// The joint wrench on the gripper at the TCP, TCP axes, from the last step.
    load: Wrench,
}

/// The digital twin.
pub struct Twin {
    scenario: Scenario,
    scene: Scene,
    model: RobotModel,
    gripper: EndEffector,
    spec: RobotSpec,
    world: PhysicsWorld,
    world_from_base: Isometry3<f64>,
    /// Rack cells: the mobile base, a kinematic body that drives (see [`Twin::drive_base_to`]).
    mobile_base: Option<MobileBaseBody>,
    /// One kinematic body per chain frame (0 = base .. 6 = last joint).
    frame_bodies: Vec<RigidBodyHandle>,
    flange_body: RigidBodyHandle,
    /// Arm and gripper colliders with a name, checked against fixed geometry.
    arm_colliders: Vec<(ColliderHandle, String, usize)>,
    fixed_colliders: Vec<(ColliderHandle, String, Role)>,
    /// The fixed colliders the robot stands on: its base and shoulder may touch these.
    mount_colliders: HashSet<ColliderHandle>,
    boxes: Vec<BoxBody>,
    cups: Vec<CupState>,
    grasp: Option<Grasp>,
    /// The grasp joint's stiffness for the next grasp: the gripper's own
    /// ([`GraspStiffness::for_gripper`]) unless set ([`Twin::set_grasp_stiffness`]).
    grasp_stiffness: GraspStiffness,
    vacuum: VacuumGenerator,
    blow_off_since: Option<f64>,
    ft: FtSensor,
    payload_mass: f64,
    true_wrench: Wrench,
    q: Joints,
    /// The chain frames of `q`, kept with it: one forward kinematics per tick, read by all that
    /// needs the arm's pose (the bodies, the flange, the observation, `link_frames`).
    frames: ChainFrames,
    qd: Joints,
    time_ns: u64,
    physics_steps: u64,
    digital_outputs: u8,
    safety: SafetyMode,
    events: Vec<Event>,
    /// The depth camera, once attached.
    camera: Option<crate::camera::TwinCamera>,
    last: Observation,
    /// Force mode's admittance state while the arm runs `Motion::Force`.
    admittance: Option<robots::Admittance>,
    max_penetration: f64,
    /// Dynamic, awake boxes summed over the physics steps run (the solver's load).
    live_box_steps: u64,
    deepest_contact: Option<(String, String)>,
    /// The joints the arm bodies were last posed at.
    posed_q: Option<Joints>,
}

/// The mobile base of a rack cell: a kinematic body carrying the robot and the deposit spot.
#[derive(Debug, Clone)]
struct MobileBaseBody {
    body: RigidBodyHandle,
    world_from_mobile_base: Isometry3<f64>,
    mobile_base_from_robot: Isometry3<f64>,
    /// Where a delivered box stands, `mobile_base_from_box`.
    mobile_base_from_deposit: Isometry3<f64>,
    goal: Option<Isometry3<f64>>,
    speed: f64,
}

/// Take box `b` out of the world where it stands (delivered, or removed by a script): its body
/// fixed and disabled (so it leaves Rapier's active set, see `Twin::update_activity`), its
/// collider off.
fn take_out(world: &mut PhysicsWorld, b: &mut BoxBody) {
    b.taken = true;
    let body = &mut world.bodies[b.body];
    body.set_body_type(RigidBodyType::Fixed, false);
    body.set_enabled(false);
    if let Some(c) = world.colliders.get_mut(b.collider) {
        c.set_enabled(false);
    }
}

fn groups(member: Group, filter: Group) -> InteractionGroups {
    InteractionGroups::new(member, filter, InteractionTestMode::And)
}

fn solid_box_inertia(mass: f64, size: &Vector3<f64>) -> Vector3<f64> {
    let (x2, y2, z2) = (size.x * size.x, size.y * size.y, size.z * size.z);
    Vector3::new(y2 + z2, x2 + z2, x2 + y2) * (mass / 12.0)
}

fn flange_z_extent(part_pose: &Isometry3<f64>, size: &Vector3<f64>) -> f64 {
    // Highest z (towards the part) of an axis-aligned part.
    part_pose.translation.z + size.z / 2.0
}

impl Twin {
    /// Build the twin of a resolved scenario. The arm starts at the scenario's home.
    pub fn build(scenario: &Scenario) -> Result<Twin, SimError> {
        let model = RobotModel::load(scenario.robot.model)?;
        let gripper = EndEffector::new(scenario.gripper.model, scenario.gripper.cup());
        let scene = Scene::build(scenario);
        let spec = robot_spec(&model);
        let mut world = PhysicsWorld::new();
        world.gravity = rapier3d::math::Vector::new(0.0, 0.0, -GRAVITY as f32);
        let params = &mut world.integration_parameters;
        params.dt = PHYSICS_DT as f32;
        params.num_solver_iterations = scenario.sim.substeps as usize;
        // Contacts are recomputed every step, never recycled. Recycled contacts kept stale
        // normals while a box tilted on the peg (physics-model.md §1.5), and in a rack the
        // boxes thawed together after being frozen (`update_activity`) met on stale manifolds:
        // in the planning benchmark cell a wave of 20-170 N contacts ran through 40 boxes at
        // the 12th pick, with no arm near them, and pushed the stack 2-7 cm apart. Recycling
        // saved a third of the step once; with freezing it saves 2 % (`bench twin`, 168 boxes:
        // 10.2x against 10.0x, side by side).
        params.contact_recycling = false;
        // The default 5 mm of allowed penetration per contact lets a 6-layer stack sink ~11 mm.
        params.normalized_allowed_linear_error = 0.0001;
        // Rapier's soft contacts (30 Hz, 60 Hz against fixed bodies, damping ratio 10) settle so
        // slowly that stacked boxes fall asleep still ~1 mm deep per contact. Four times stiffer
        // and less damped, a 6-layer stack sinks 0.4 mm (measured: examples/stack_debug).
        params.contact_softness.natural_frequency = 120.0;
        params.contact_softness.damping_ratio = 5.0;
        params.static_contact_softness.natural_frequency = 240.0;
        params.static_contact_softness.damping_ratio = 5.0;
        // Speculative contacts reach this far (Rapier's default 0.02 m is sized for 60 Hz
        // steps; at 2 ms a solid moves a few millimetres per step at most).
        params.normalized_prediction_distance = scenario.sim.prediction_distance as f32;

        // Floor: a thick slab whose top is z = 0.
        let floor = world.insert_body(RigidBodyBuilder::fixed());
        let floor_collider = world.insert_collider(
            ColliderBuilder::cuboid(20.0, 20.0, 0.5)
                .translation(rapier3d::math::Vector::new(0.0, 0.0, -0.5))
                .friction(WOOD_FRICTION)
                .collision_groups(groups(FIXED, ARM | BOXES)),
            Some(floor),
        );
        let mut fixed_colliders = vec![(floor_collider, "floor".to_string(), Role::Cart)];
        let fixed_body = world.insert_body(RigidBodyBuilder::fixed());
        // The mobile base starts parked behind its placement (`world::cell`), and drives.
        let rack = scenario.rack();
        let mobile_base = rack.map(|r| {
            let parked = r.world_from_parking();
            let body = world
                .insert_body(RigidBodyBuilder::kinematic_position_based().pose(to_pose(&parked)));
            let box_height = world::load::first_box_height(&scenario.pallets);
            MobileBaseBody {
                body,
                world_from_mobile_base: parked,
                mobile_base_from_robot: r.mobile_base_from_robot(scenario.robot.model),
                mobile_base_from_deposit: r.deposit(box_height).isometry(),
                goal: None,
                speed: 0.0,
            }
        });
        let placement_from_world = rack.map(|r| r.world_from_mobile_base().inverse());
        for object in &scene.objects {
            let friction = match object.role {
                Role::Peg => STEEL_FRICTION,
                // Tables and pallets are wood.
                Role::Pallet | Role::Obstacle => WOOD_FRICTION,
                _ => STEEL_FRICTION,
            };
            let builder = match object.shape {
                Shape::Cuboid { half_extents: h } => {
                    ColliderBuilder::cuboid(h.x as f32, h.y as f32, h.z as f32)
                        .position(to_pose(&object.world_from_object))
                }
                Shape::Cylinder {
                    radius,
                    half_height,
                } => ColliderBuilder::cylinder(half_height as f32, radius as f32)
                    .position(to_pose(&(object.world_from_object * y_to_z()))),
            };
            let handle = match (&mobile_base, placement_from_world, object.role) {
                (Some(base), Some(placement_from_world), Role::MobileBase) => {
                    // Carried by the base body: posed relative to it (the scene lays the base
                    // out at its placement), and tested against the arm's kinematic bodies too.
                    let local = placement_from_world * to_iso(&builder.position);
                    world.insert_collider(
                        builder
                            .position(to_pose(&local))
                            .friction(friction)
                            .collision_groups(groups(FIXED, ARM | BOXES))
                            .active_collision_types(
                                ActiveCollisionTypes::default()
                                    | ActiveCollisionTypes::KINEMATIC_KINEMATIC,
                            ),
                        Some(base.body),
                    )
                }
                _ => world.insert_collider(
                    builder
                        .friction(friction)
                        .collision_groups(groups(FIXED, ARM | BOXES)),
                    Some(fixed_body),
                ),
            };
            fixed_colliders.push((handle, object.name.clone(), object.role));
        }

        let offsets = robots::grasp_offsets(scenario, &scene, &gripper);
        let mut boxes = Vec::with_capacity(scene.boxes.len());
        for (b, grasp_offset) in scene.boxes.iter().zip(offsets) {
            let volume = b.size.x * b.size.y * b.size.z;
            // An empty box is a shell: ~1.6x the inertia of a solid of the same mass.
            let shell = b.mass / volume < 50.0;
            let inertia = solid_box_inertia(b.mass, &b.size) * if shell { 1.6 } else { 1.0 };
            let body = world.insert_body(
                RigidBodyBuilder::dynamic()
                    .pose(to_pose(&b.world_from_box))
                    .can_sleep(scenario.sim.sleeping),
            );
            let r = BOX_EDGE_RADIUS;
            let collider = world.insert_collider(
                ColliderBuilder::round_cuboid(
                    (b.size.x / 2.0 - r) as f32,
                    (b.size.y / 2.0 - r) as f32,
                    (b.size.z / 2.0 - r) as f32,
                    r as f32,
                )
                .mass_properties(MassProperties::new(
                    rapier3d::math::Vector::ZERO,
                    b.mass as f32,
                    to_vector(&inertia),
                ))
                .friction(CARDBOARD_FRICTION)
                .restitution(BOX_RESTITUTION)
                .restitution_combine_rule(rapier3d::prelude::CoefficientCombineRule::Min)
                .collision_groups(groups(BOXES, ARM | BOXES | FIXED)),
                Some(body),
            );
            boxes.push(BoxBody {
                name: b.name.clone(),
                size: b.size,
                mass: b.mass,
                inertia,
                body,
                collider,
                grasp_offset,
                taken: false,
            });
        }

        // The arm: one kinematic body per chain frame, colliders from the URDF capsules.
        let world_from_base = match &mobile_base {
            Some(base) => base.world_from_mobile_base * base.mobile_base_from_robot,
            None => scene.world_from_robot_base,
        };
        let q = scenario.robot.home();
        let frames = model.chain.frames(&q);
        let mut frame_bodies = Vec::new();
        for k in 0..=DOF {
            frame_bodies.push(
                world.insert_body(
                    RigidBodyBuilder::kinematic_position_based()
                        .pose(to_pose(&(world_from_base * frames.base_from_frame[k]))),
                ),
            );
        }
        let arm_groups = groups(ARM, BOXES | FIXED);
        let arm_types = ActiveCollisionTypes::default()
            | ActiveCollisionTypes::KINEMATIC_FIXED
            | ActiveCollisionTypes::KINEMATIC_KINEMATIC;
        let mut arm_colliders = Vec::new();
        for link in &model.chain.links {
            for (i, c) in link.collisions.iter().enumerate() {
                let pose = link.frame_from_link * c.link_from_shape;
                let builder = match c.shape {
                    robots::CollisionShape::Capsule { radius, length } => {
                        ColliderBuilder::capsule_z((length / 2.0) as f32, radius as f32)
                            .position(to_pose(&pose))
                    }
                    robots::CollisionShape::Sphere { radius } => {
                        ColliderBuilder::ball(radius as f32).position(to_pose(&pose))
                    }
                    robots::CollisionShape::Cuboid { size } => ColliderBuilder::cuboid(
                        (size.x / 2.0) as f32,
                        (size.y / 2.0) as f32,
                        (size.z / 2.0) as f32,
                    )
                    .position(to_pose(&pose)),
                    robots::CollisionShape::Cylinder { radius, length } => {
                        ColliderBuilder::cylinder((length / 2.0) as f32, radius as f32)
                            .position(to_pose(&(pose * y_to_z())))
                    }
                    robots::CollisionShape::ConvexHull { ref points, radius } => {
                        let points: Vec<rapier3d::math::Vector> = points
                            .iter()
                            .map(|p| {
                                rapier3d::math::Vector::new(p.x as f32, p.y as f32, p.z as f32)
                            })
                            .collect();
                        // A degenerate (flat) set: the ball about the shape origin holding it.
                        let ball = points.iter().map(|p| p.length()).fold(1e-4, f32::max);
                        ColliderBuilder::round_convex_hull(&points, radius as f32)
                            .unwrap_or_else(|| ColliderBuilder::ball(ball + radius as f32))
                            .position(to_pose(&pose))
                    }
                };
                let handle = world.insert_collider(
                    builder
                        .collision_groups(arm_groups)
                        .active_collision_types(arm_types)
                        .mass(0.0),
                    Some(frame_bodies[link.frame]),
                );
                arm_colliders.push((handle, format!("{}#{i}", link.name), link.frame));
            }
        }
        let flange_body = world.insert_body(
            RigidBodyBuilder::kinematic_position_based()
                .pose(to_pose(&(world_from_base * frames.base_from_flange))),
        );
        // Gripper parts stop 3 mm short of the cup lips: the soft lip is what touches the part.
        let lip_z = gripper
            .cups
            .iter()
            .map(|c| c.flange_from_cup.translation.z)
            .fold(f64::INFINITY, f64::min);
        for (i, part) in gripper.parts.iter().enumerate() {
            let mut size = part.size;
            let mut pose = part.flange_from_part;
            let top = flange_z_extent(&pose, &size);
            if top > lip_z - 0.003 {
                let cut = top - (lip_z - 0.003);
                size.z -= cut;
                pose.translation.z -= cut / 2.0;
            }
            let handle = world.insert_collider(
                ColliderBuilder::cuboid(
                    (size.x / 2.0) as f32,
                    (size.y / 2.0) as f32,
                    (size.z / 2.0) as f32,
                )
                .position(to_pose(&pose))
                .collision_groups(arm_groups)
                .active_collision_types(arm_types)
                .mass(0.0),
                Some(flange_body),
            );
            arm_colliders.push((handle, format!("gripper/part{i}"), DOF + 1));
        }
        let base_of_cups = gripper
            .parts
            .iter()
            .map(|p| flange_z_extent(&p.flange_from_part, &p.size))
            .filter(|z| *z < lip_z)
            .fold(0.0, f64::max);
        for (i, cup) in gripper.cups.iter().enumerate() {
            let length = lip_z - 0.003 - base_of_cups;
            if length <= 0.0 {
                continue;
            }
            let centre =
                cup.flange_from_cup * Isometry3::translation(0.0, 0.0, -(0.003 + length / 2.0));
            let handle = world.insert_collider(
                ColliderBuilder::cylinder((length / 2.0) as f32, (cup.spec.diameter / 2.0) as f32)
                    .position(to_pose(&(centre * y_to_z())))
                    .collision_groups(arm_groups)
                    .active_collision_types(arm_types)
                    .mass(0.0),
                Some(flange_body),
            );
            arm_colliders.push((handle, format!("gripper/cup{i}"), DOF + 1));
        }

        let payload_mass = scenario.sim.payload_mass.unwrap_or(gripper.mass);
        let cups = vec![
            CupState {
                quality: 0.0,
                sealed: false,
                peeled: false,
                overloaded_for: 0.0,
            };
            gripper.cups.len()
        ];
        // A table cell's robot stands on one of its solids (a pedestal): the one whose top is
        // just under the base, around it.
        let base_origin = scene.world_from_robot_base.translation.vector;
        let stands_on = |name: &str| {
            scene.object(name).is_some_and(|o| match o.shape {
                Shape::Cuboid { half_extents: h } => {
                    let p = o
                        .world_from_object
                        .inverse_transform_point(&base_origin.into());
                    p.x.abs() <= h.x && p.y.abs() <= h.y && (0.0..=0.05).contains(&(p.z - h.z))
                }
                Shape::Cylinder { .. } => false,
            })
        };
        let mount_colliders = fixed_colliders
            .iter()
            .filter(|(_, name, role)| match role {
                Role::Cart | Role::MobileBase => true,
                Role::Obstacle => stands_on(name),
                _ => false,
            })
            .map(|(h, _, _)| *h)
            .collect();
        let grasp_stiffness = GraspStiffness::for_gripper(&gripper);
        let mut twin = Twin {
            scenario: scenario.clone(),
            scene,
            model,
            grasp_stiffness,
            gripper,
            spec,
            world,
            world_from_base,
            mobile_base,
            frame_bodies,
            flange_body,
            arm_colliders,
            fixed_colliders,
            mount_colliders,
            boxes,
            cups,
            grasp: None,
            vacuum: VacuumGenerator::new(VacuumParams::default()),
            blow_off_since: None,
            ft: FtSensor::new(FtParams::default(), scenario.seed ^ 0x6674),
            payload_mass,
            true_wrench: Wrench::default(),
            q,
            frames,
            qd: [0.0; DOF],
            time_ns: 0,
            physics_steps: 0,
            digital_outputs: 0,
            safety: SafetyMode::Normal,
            events: Vec::new(),
            // The scenario's camera, its noise seeded by the scenario's seed.
            camera: scenario.camera.as_ref().map(|c| {
                crate::camera::TwinCamera::new(
                    crate::camera::CameraProfile::of(c.model),
                    crate::camera::CameraMount::of(c),
                    scenario.seed,
                )
            }),
            last: placeholder_observation(),
            admittance: None,
            max_penetration: 0.0,
            live_box_steps: 0,
            deepest_contact: None,
            posed_q: Some(q),
        };
        twin.true_wrench = twin.gripper_gravity_error();
        twin.last = twin.make_observation(twin.true_wrench);
        Ok(twin)
    }

    /// The scenario it was built from.
    pub fn scenario(&self) -> &Scenario {
        &self.scenario
    }

    /// The static scene (world frame).
    pub fn scene(&self) -> &Scene {
        &self.scene
    }

    /// The robot model.
    pub fn model(&self) -> &RobotModel {
        &self.model
    }

    /// The end effector.
    pub fn gripper(&self) -> &EndEffector {
        &self.gripper
    }

    /// `world_from_robot_base`.
    pub fn world_from_base(&self) -> Isometry3<f64> {
        self.world_from_base
    }

    /// Simulated time (s).
    pub fn sim_time(&self) -> f64 {
        self.time_ns as f64 * 1e-9
    }

    /// Physics steps taken.
    pub fn physics_steps(&self) -> u64 {
        self.physics_steps
    }

    /// Everything that happened so far.
    pub fn events(&self) -> &[Event] {
        &self.events
    }

    /// Bodies in Rapier's active set now: what its solver and integrator iterate over each
    /// step (awake dynamic bodies, moving kinematic ones).
    pub fn active_bodies(&self) -> usize {
        self.world.islands.active_bodies().count()
    }

    /// Boxes the solver simulated per control period, on average so far: dynamic and awake,
    /// neither frozen nor asleep (None before the first step).
    pub fn live_boxes_mean(&self) -> Option<f64> {
        let steps = self.time_ns / self.spec.period_ns();
        (steps > 0).then(|| self.live_box_steps as f64 / steps as f64)
    }

    /// Deepest contact penetration seen between boxes, pallets and fixtures so far (m).
    pub fn max_penetration(&self) -> f64 {
        self.max_penetration
    }

    /// Vacuum below ambient (Pa).
    pub fn vacuum_pressure(&self) -> f64 {
        self.vacuum.pressure()
    }

    /// Seal quality of each cup (0 open .. 1 sealed).
    pub fn cup_seal(&self) -> Vec<f64> {
        self.cups
            .iter()
            .map(|c| if c.sealed { 1.0 } else { c.quality })
            .collect()
    }

    /// The true flange wrench (flange frame, payload compensated, no noise).
    pub fn true_wrench(&self) -> Wrench {
        self.true_wrench
    }

    /// The load on the grasp joint (TCP axes, at the TCP), if a box is held.
    pub fn grasp_load(&self) -> Option<Wrench> {
        self.grasp.as_ref().map(|g| g.load)
    }

    /// `world_from_frame` of every link body (chain frames 0..6, then the flange).
    pub fn link_frames(&self) -> Vec<Isometry3<f64>> {
        let frames = &self.frames;
        frames
            .base_from_frame
            .iter()
            .chain(std::iter::once(&frames.base_from_flange))
            .map(|f| self.world_from_base * f)
            .collect()
    }

    /// Ground truth of every box.
    pub fn boxes(&self) -> Vec<BoxState> {
        let held = self.grasp.as_ref().map(|g| g.box_index);
        self.boxes
            .iter()
            .enumerate()
            .map(|(i, b)| {
                let body = &self.world.bodies[b.body];
                BoxState {
                    name: b.name.clone(),
                    size: b.size,
                    mass: b.mass,
                    inertia: b.inertia,
                    world_from_box: to_iso(body.position()),
                    sleeping: body.is_sleeping() || body.is_fixed(),
                    held: held == Some(i),
                    taken: b.taken,
                }
            })
            .collect()
    }

    /// Ground truth of one box.
    pub fn box_pose(&self, name: &str) -> Option<Isometry3<f64>> {
        let b = self.boxes.iter().find(|b| b.name == name)?;
        Some(to_iso(self.world.bodies[b.body].position()))
    }

    /// The held box's name.
    pub fn held_box(&self) -> Option<&str> {
        self.grasp
            .as_ref()
            .map(|g| self.boxes[g.box_index].name.as_str())
    }

    /// The grasp offset the scenario gives box `name` (x, y in m, theta in rad; fixed, or drawn
    /// for a MAN mode), for a grasp aligned with the box's x; a grasp turned by a half turn sees
    /// x and y change sign. None in the DET modes, where the offset follows from the camera's
    /// detection error, and for a box not in the scene.
    pub fn planned_grasp_offset(&self, name: &str) -> Option<(f64, f64, f64)> {
        if let Some(world::GraspOffsetConfig::Mode { mode }) = self.scenario.grasp_offset
            && mode.grasps_after_detection()
        {
            return None;
        }
        self.boxes
            .iter()
            .find(|b| b.name == name)
            .map(|b| b.grasp_offset)
    }

    /// The stiffness of the grasp joint the next grasp gets.
    pub fn grasp_stiffness(&self) -> GraspStiffness {
        self.grasp_stiffness
    }

    /// Grasp with `stiffness` from the next grasp on, instead of the gripper's own: for fitting
    /// the grasp's compliance (`palletwin calibrate --fit-compliance`).
    pub fn set_grasp_stiffness(&mut self, stiffness: GraspStiffness) {
        self.grasp_stiffness = stiffness;
    }

    /// The true displacement of the held box in the gripper, against a centred aligned top
    /// grasp: (x, y, theta) in the TCP frame.
    pub fn true_grasp_offset(&self) -> Option<(f64, f64, f64)> {
        let g = self.grasp.as_ref()?;
        let b = &self.boxes[g.box_index];
        let world_from_tcp = self.world_from_flange() * self.gripper.flange_from_tcp;
        let tcp_from_box = world_from_tcp.inverse() * to_iso(self.world.bodies[b.body].position());
        // The box looks the same after a half turn about its vertical axis: measure against the
        // nearer of the two aligned grasps (against the other, x and y change sign).
        let aligned = top_grasp_tcp_from_box(&b.size);
        let half_turn = Isometry3::rotation(Vector3::new(0.0, 0.0, std::f64::consts::PI));
        let d = [aligned, half_turn * aligned]
            .iter()
            .map(|a| tcp_from_box * a.inverse())
            .min_by(|a, b| a.rotation.angle().total_cmp(&b.rotation.angle()))?;
        let t = d.translation.vector;
        let (_, _, yaw) = d.rotation.euler_angles();
        Some((t.x, t.y, yaw))
    }

    /// `world_from_flange` now.
    pub fn world_from_flange(&self) -> Isometry3<f64> {
        self.world_from_base * self.frames.base_from_flange
    }

    /// Active contacts of awake boxes (normal force), for recordings.
    pub fn contacts(&self) -> Vec<ContactPoint> {
        let dt = self.world.integration_parameters.dt as f64;
        let mut out = Vec::new();
        for b in &self.boxes {
            if self.world.bodies[b.body].is_sleeping() {
                continue;
            }
            for pair in self.world.narrow_phase.contact_pairs_with(b.collider) {
                let Some(co1) = self.world.colliders.get(pair.collider1) else {
                    continue;
                };
                let on_box = if pair.collider1 == b.collider {
                    1.0
                } else {
                    -1.0
                };
                for m in pair.manifolds() {
                    let n = to_vector3(m.data.normal);
                    for p in &m.points {
                        if p.dist > 0.0 {
                            continue;
                        }
                        // The solver pushes collider 1 along -normal.
                        out.push(ContactPoint {
                            point: to_vector3(co1.position().transform_point(p.local_p1)),
                            force: -n * (p.data.impulse as f64 / dt) * on_box,
                        });
                    }
                }
            }
        }
        out
    }

    /// `world_from_mobile_base` now (rack cells; `None` on the cart).
    pub fn world_from_mobile_base(&self) -> Option<Isometry3<f64>> {
        self.mobile_base.as_ref().map(|b| b.world_from_mobile_base)
    }

    /// Drive the mobile base to `world_from_mobile_base` (rack cells): from the next step on it
    /// moves there in a straight line at up to [`BASE_SPEED`], accelerating and braking at
    /// [`BASE_ACCELERATION`], carrying the arm; the goal keeps the base's orientation (every
    /// placement is parallel to the rack). Errors on a cell without a mobile base.
    pub fn drive_base_to(
        &mut self,
        world_from_mobile_base: Isometry3<f64>,
    ) -> Result<(), SimError> {
        let base = self.mobile_base.as_mut().ok_or_else(|| {
            SimError::Cell("this cell has no mobile base to drive (a cart cell)".into())
        })?;
        let p = world_from_mobile_base.translation.vector;
        if !p.iter().all(|v| v.is_finite()) {
            return Err(SimError::Cell(format!(
                "mobile base goal {p:?} is not finite"
            )));
        }
        base.goal = Some(Isometry3::from_parts(
            world_from_mobile_base.translation,
            base.world_from_mobile_base.rotation,
        ));
        Ok(())
    }

    /// The mobile base's solids in its own frame: `mobile_base_from_part` and half extents
    /// (rack cells; empty on the cart).
    pub fn mobile_base_parts(&self) -> Vec<(Isometry3<f64>, Vector3<f64>)> {
        let world::CellConfig::Rack(rack) = &self.scenario.cell else {
            return Vec::new();
        };
        let placement_from_world = rack.world_from_mobile_base().inverse();
        self.scene
            .objects
            .iter()
            .filter(|o| o.role == Role::MobileBase)
            .filter_map(|o| match o.shape {
                Shape::Cuboid { half_extents } => {
                    Some((placement_from_world * o.world_from_object, half_extents))
                }
                Shape::Cylinder { .. } => None,
            })
            .collect()
    }

    /// Whether the mobile base is on its way to a goal.
    pub fn base_moving(&self) -> bool {
        self.mobile_base.as_ref().is_some_and(|b| b.goal.is_some())
    }

    /// One period of the mobile base's drive: a trapezoidal speed profile along the straight
    /// line to the goal; the arm's bodies follow.
    fn drive_base(&mut self, dt: f64) {
        let Some(base) = self.mobile_base.as_mut() else {
            return;
        };
        let Some(goal) = base.goal else {
            return;
        };
        let from = base.world_from_mobile_base.translation.vector;
        let to_go = goal.translation.vector - from;
        let left = to_go.norm();
        // Largest speed from which the base still stops at the goal, within the limits.
        let speed = BASE_SPEED
            .min((2.0 * BASE_ACCELERATION * left).sqrt())
            .min(base.speed + BASE_ACCELERATION * dt);
        let step = speed * dt;
        if left <= step.max(1e-6) {
            base.world_from_mobile_base = goal;
            base.goal = None;
            base.speed = 0.0;
        } else {
            base.world_from_mobile_base.translation.vector = from + to_go * (step / left);
            base.speed = speed;
        }
        let pose = base.world_from_mobile_base;
        let body = base.body;
        self.world_from_base = pose * base.mobile_base_from_robot;
        self.world.bodies[body].set_next_kinematic_position(to_pose(&pose));
        // The arm's bodies move with the base even when its joints do not.
        self.posed_q = None;
    }

    /// Take off the mobile base every box that rests on its deposit spot, not held: such a
    /// box is delivered and leaves the world (the thesis removes an unloaded box from the
    /// simulation, §1.3.2 step 5; on the real platform an operator or a conveyor clears the
    /// spot). Returns the names of the boxes taken this call.
    pub fn take_delivered(&mut self) -> Vec<String> {
        let Some(base) = &self.mobile_base else {
            return Vec::new();
        };
        if base.goal.is_some() {
            return Vec::new();
        }
        let world_from_deposit = base.world_from_mobile_base * base.mobile_base_from_deposit;
        let base_top = base.world_from_mobile_base.translation.z;
        let held = self.grasp.as_ref().map(|g| g.box_index);
        let mut taken = Vec::new();
        for (i, b) in self.boxes.iter_mut().enumerate() {
            if b.taken || held == Some(i) {
                continue;
            }
            // Read through `&`: a `&mut` access marks the body modified for Rapier, which then
            // re-processes it (168 boxes every tick cost the rack episode a tenth of its time).
            let body = &self.world.bodies[b.body];
            let p = to_iso(body.position());
            let offset = p.translation.vector - world_from_deposit.translation.vector;
            // Most boxes are nowhere near the spot: the position first, the rest only there.
            if offset.xy().norm() >= DELIVERY_XY {
                continue;
            }
            let at_rest =
                body.linvel().length() < REST_SPEED && body.angvel().length() < REST_SPEED;
            // The lowest point of the box above the base top (any orientation).
            let r = p.rotation.to_rotation_matrix();
            let half_height: f64 = (0..3)
                .map(|k| r.matrix()[(2, k)].abs() * b.size[k] / 2.0)
                .sum();
            let bottom = p.translation.z - half_height - base_top;
            if at_rest && bottom.abs() < DELIVERY_Z {
                take_out(&mut self.world, b);
                taken.push(b.name.clone());
            }
        }
        taken
    }

    /// Take a box out of the world at once, as a hand lifting it away would: like a delivered
    /// box, its body is fixed where it stands and its collider disabled, so nothing touches it
    /// from the next step on. Used by scripted scenes (`palletwin bench settle`). Err when no
    /// box has that name, or it is held or already gone.
    pub fn remove_box(&mut self, name: &str) -> Result<(), SimError> {
        let held = self.grasp.as_ref().map(|g| g.box_index);
        let Some(i) = self.boxes.iter().position(|b| b.name == name) else {
            return Err(SimError::Cell(format!(
                "no box named {name:?} in this cell"
            )));
        };
        if held == Some(i) {
            return Err(SimError::Cell(format!("box {name:?} is in the gripper")));
        }
        let b = &mut self.boxes[i];
        if b.taken {
            return Err(SimError::Cell(format!(
                "box {name:?} was already taken away"
            )));
        }
        take_out(&mut self.world, b);
        Ok(())
    }

    /// Arm and gripper parts touching (penetrating) something now: (part, object) pairs, the
    /// object a box name or a fixed solid's name. The base and shoulder on their mount are
    /// left out; the held box is not a contact (the grasp joint disables it).
    pub fn arm_contacts(&self) -> Vec<(String, String)> {
        self.arm_pairs()
            .filter(|(.., deepest)| *deepest < 0.0)
            .map(|(part, _, other, _)| (part.to_string(), self.collider_name(other)))
            .collect()
    }

    /// Every contact pair of an arm or gripper collider: its name, its chain frame, the other
    /// collider, and the signed distance of the pair's deepest point (m, negative inside;
    /// infinite without points). The base and shoulder on their mount are left out: they sit
    /// there by design.
    fn arm_pairs(&self) -> impl Iterator<Item = (&str, usize, ColliderHandle, f32)> + '_ {
        self.arm_colliders
            .iter()
            .flat_map(move |(arm, name, frame)| {
                self.world
                    .narrow_phase
                    .contact_pairs_with(*arm)
                    .filter_map(move |pair| {
                        let other = if pair.collider1 == *arm {
                            pair.collider2
                        } else {
                            pair.collider1
                        };
                        if *frame <= 1 && self.mount_colliders.contains(&other) {
                            return None;
                        }
                        let deepest = pair
                            .manifolds()
                            .iter()
                            .flat_map(|m| m.points.iter())
                            .map(|p| p.dist)
                            .fold(f32::INFINITY, f32::min);
                        Some((name.as_str(), *frame, other, deepest))
                    })
            })
    }

    /// Put the arm into protective stop at once, for `why` (a program's request): it brakes
    /// and holds until unlocked.
    pub fn trigger_protective_stop(&mut self, why: &str) {
        if self.safety != SafetyMode::ProtectiveStop {
            self.safety = SafetyMode::ProtectiveStop;
            self.events.push(Event::ProtectiveStop {
                time: self.time(),
                what: why.into(),
            });
        }
    }

    /// Clear a protective stop (the dashboard's `unlock protective stop`).
    pub fn unlock_protective_stop(&mut self) {
        self.safety = SafetyMode::Normal;
        self.last.safety_mode = SafetyMode::Normal;
    }

    fn time(&self) -> f64 {
        self.time_ns as f64 * 1e-9
    }

    /// The chain frames of `q`: those kept for the current joints when `q` is them.
    fn frames_at(&self, q: &Joints) -> ChainFrames {
        if *q == self.q {
            self.frames
        } else {
            self.model.chain.frames(q)
        }
    }

    /// Pose the arm's bodies at `q`, whose chain frames are `frames`.
    fn set_arm_pose(&mut self, q: &Joints, frames: &ChainFrames) {
        // An arm at rest is left alone, so Rapier can let its bodies and their contacts rest.
        if self.posed_q == Some(*q) {
            return;
        }
        self.posed_q = Some(*q);
        for (k, body) in self.frame_bodies.iter().enumerate() {
            let pose = to_pose(&(self.world_from_base * frames.base_from_frame[k]));
            self.world.bodies[*body].set_next_kinematic_position(pose);
        }
        let pose = to_pose(&(self.world_from_base * frames.base_from_flange));
        self.world.bodies[self.flange_body].set_next_kinematic_position(pose);
    }

    /// Rim-ray seal test of each free cup at the flange pose `world_from_flange`: the fraction
    /// of rays that hit one box's face within the lip's reach and angle, and which box.
    fn seal_test(&mut self, world_from_flange: &Isometry3<f64>) -> Option<usize> {
        let n = self.vacuum.params().seal_rays;
        let filter = QueryFilter::only_dynamic();
        let mut target: Option<usize> = None;
        for (ci, cup) in self.gripper.cups.iter().enumerate() {
            if self.cups[ci].sealed || self.cups[ci].peeled {
                continue;
            }
            let (reach, angle) = seal_reach(&cup.spec);
            let world_from_cup = world_from_flange * cup.flange_from_cup;
            let axis = world_from_cup.rotation * Vector3::z();
            let r = 0.45 * cup.spec.diameter;
            let back = 0.005;
            let mut hits = 0usize;
            let mut hit_box: Option<ColliderHandle> = None;
            let mut consistent = true;
            for k in 0..n {
                let a = k as f64 * std::f64::consts::TAU / n as f64;
                let origin =
                    world_from_cup * nalgebra::Point3::new(r * a.cos(), r * a.sin(), -back);
                let ray = Ray::new(to_vector(&origin.coords), to_vector(&axis));
                let hit =
                    self.world
                        .cast_ray_and_get_normal(&ray, (reach + back) as f32, true, filter);
                if let Some((handle, hit)) = hit {
                    let normal = to_vector3(hit.normal);
                    if hit.time_of_impact > 0.0 && normal.dot(&-axis) >= angle.cos() {
                        if hit_box.is_some_and(|h| h != handle) {
                            consistent = false;
                        }
                        hit_box = Some(handle);
                        hits += 1;
                    }
                }
            }
            let quality = if consistent {
                hits as f64 / n as f64
            } else {
                0.0
            };
            self.cups[ci].quality = quality;
            if quality >= 1.0 {
                let index = hit_box.and_then(|h| self.boxes.iter().position(|b| b.collider == h));
                if target.is_none() {
                    target = index;
                }
            }
        }
        target
    }

    fn seal_mean(&self) -> f64 {
        let n = self.cups.len().max(1) as f64;
        self.cups
            .iter()
            .map(|c| {
                if c.sealed {
                    1.0
                } else if c.peeled {
                    0.0
                } else {
                    c.quality
                }
            })
            .sum::<f64>()
            / n
    }

    fn create_grasp(&mut self, box_index: usize, world_from_flange: &Isometry3<f64>) {
        let b = self.boxes[box_index].clone();
        let stiffness = self.grasp_stiffness;
        let world_from_box = to_iso(self.world.bodies[b.body].position());
        let world_from_tcp = world_from_flange * self.gripper.flange_from_tcp;
        let box_from_tcp = world_from_box.inverse() * world_from_tcp;
        // Damping c = 2 zeta sqrt(k m_eff): the box mass for the linear axes, its inertia about
        // the TCP for the angular ones (centre of mass half a box height away).
        let tcp_from_box = box_from_tcp.inverse();
        let d = tcp_from_box.translation.vector;
        let r_box = tcp_from_box.rotation;
        let inertia_tcp = {
            let i = r_box.to_rotation_matrix().matrix()
                * nalgebra::Matrix3::from_diagonal(&b.inertia)
                * r_box.to_rotation_matrix().matrix().transpose();
            let parallel =
                (nalgebra::Matrix3::identity() * d.norm_squared() - d * d.transpose()) * b.mass;
            (i + parallel).diagonal()
        };
        let z = stiffness.damping_ratio;
        let mut joint =
            rapier3d::prelude::GenericJointBuilder::new(rapier3d::prelude::JointAxesMask::empty())
                .local_frame1(to_pose(&self.gripper.flange_from_tcp))
                .local_frame2(to_pose(&box_from_tcp))
                .contacts_enabled(false);
        let axes = [
            (JointAxis::LinX, stiffness.linear.x, b.mass),
            (JointAxis::LinY, stiffness.linear.y, b.mass),
            (JointAxis::LinZ, stiffness.linear.z, b.mass),
            (JointAxis::AngX, stiffness.angular.x, inertia_tcp.x),
            (JointAxis::AngY, stiffness.angular.y, inertia_tcp.y),
            (JointAxis::AngZ, stiffness.angular.z, inertia_tcp.z),
        ];
        for (axis, k, m) in axes {
            let c = 2.0 * z * (k * m).sqrt();
            joint = joint
                .motor_model(axis, MotorModel::ForceBased)
                .motor_position(axis, 0.0, k as f32, c as f32);
        }
        let stop = stiffness.bend_stop as f32;
        joint = joint
            .limits(JointAxis::AngX, [-stop, stop])
            .limits(JointAxis::AngY, [-stop, stop]);
        let handle = self
            .world
            .insert_impulse_joint(self.flange_body, b.body, joint.build());
        let mut sealed = 0;
        for c in &mut self.cups {
            if !c.peeled && c.quality >= 1.0 {
                c.sealed = true;
                c.overloaded_for = 0.0;
                sealed += 1;
            }
        }
        self.grasp = Some(Grasp {
            joint: handle,
            box_index,
            load: Wrench::default(),
        });
        self.events.push(Event::Grasp {
            time: self.time(),
            object: b.name,
            cups: sealed,
            world_from_box,
            world_from_flange: *world_from_flange,
        });
    }

    fn release(&mut self, reason: &str) {
        if let Some(g) = self.grasp.take() {
            self.world.remove_impulse_joint(g.joint);
            let body = self.boxes[g.box_index].body;
            self.world.wake_up(body, true);
            let world_from_box = to_iso(self.world.bodies[body].position());
            let world_from_flange = self.world_from_flange();
            self.events.push(Event::Detach {
                time: self.time(),
                object: self.boxes[g.box_index].name.clone(),
                reason: reason.into(),
                world_from_box,
                world_from_flange,
            });
        }
        for c in &mut self.cups {
            c.sealed = false;
            c.overloaded_for = 0.0;
        }
    }

    /// Read the grasp joint's load on the gripper from the solver's impulses of the last
    /// substep (physics-model.md A.3): force = impulse * substeps / dt, frame-1 (TCP) axes.
    fn read_grasp_load(&mut self) {
        let Some(g) = self.grasp.as_mut() else {
            return;
        };
        let Some(joint) = self.world.impulse_joints.get(g.joint) else {
            return;
        };
        let p = &self.world.integration_parameters;
        let scale = p.num_solver_iterations as f64 / p.dt as f64;
        let mut w = [0.0f64; 6];
        for (i, wi) in w.iter_mut().enumerate() {
            *wi = (joint.impulses[i] + joint.data.motors[i].impulse + joint.data.limits[i].impulse)
                as f64
                * scale;
        }
        g.load = Wrench {
            force: Vector3::new(w[0], w[1], w[2]),
            torque: Vector3::new(w[3], w[4], w[5]),
        };
    }

    /// Per-cup detachment check (physics-model.md §1.2) and the release rules of the GCPi.
    fn check_grasp(&mut self, dt: f64) {
        let Some(g) = self.grasp.as_ref() else {
            return;
        };
        let load = g.load;
        let box_name = self.boxes[g.box_index].name.clone();
        let pressure = self.vacuum.pressure();
        if let Some(since) = self.blow_off_since
            && self.time() - since >= self.vacuum.params().blow_off_release
        {
            self.release("released");
            return;
        }
        if pressure < self.vacuum.params().seal_level / 4.0 {
            self.release("released");
            return;
        }
        let tcp_from_flange = self.gripper.flange_from_tcp.inverse();
        let sealed: Vec<usize> = (0..self.cups.len())
            .filter(|&i| self.cups[i].sealed)
            .collect();
        let positions: Vec<Vector2<f64>> = sealed
            .iter()
            .map(|&i| {
                let p = (tcp_from_flange * self.gripper.cups[i].flange_from_cup)
                    .translation
                    .vector;
                Vector2::new(p.x, p.y)
            })
            .collect();
        let loads = cup_loads(&load.force, &load.torque, &positions);
        let params = *self.vacuum.params();
        for (k, &ci) in sealed.iter().enumerate() {
            let spec = self.gripper.cups[ci].spec;
            let holds = cup_holds(
                &loads[k],
                spec.holding_force(pressure),
                spec.diameter / 2.0,
                &params,
            );
            let cup = &mut self.cups[ci];
            cup.overloaded_for = if holds { 0.0 } else { cup.overloaded_for + dt };
            if cup.overloaded_for >= params.detach_after {
                cup.sealed = false;
                cup.peeled = true;
                self.events.push(Event::CupPeeled {
                    time: self.time(),
                    object: box_name.clone(),
                    cup: ci,
                });
            }
        }
        if self.cups.iter().all(|c| !c.sealed) {
            let reason = if self.blow_off_since.is_some() || !self.output(io::DO_VACUUM_ON) {
                "released"
            } else {
                "overload"
            };
            self.release(reason);
        }
    }

    fn output(&self, k: u8) -> bool {
        self.digital_outputs & (1 << k) != 0
    }

    fn check_protective_stop(&mut self) -> Option<String> {
        for (arm_name, frame, other, deepest) in self.arm_pairs() {
            // Fixed geometry, or a box pressed by an arm link (the gripper presses boxes to
            // grasp them): a real UR stops on the force either would take.
            let other_name = match self.fixed_colliders.iter().find(|(h, _, _)| *h == other) {
                Some((_, name, _)) => name.clone(),
                None if frame <= DOF => match self.boxes.iter().find(|b| b.collider == other) {
                    Some(b) => format!("box {}", b.name),
                    None => continue,
                },
                None => continue,
            };
            let limit = if other_name.starts_with("box ") {
                ARM_BOX_PENETRATION
            } else {
                STOP_PENETRATION
            };
            if deepest < -limit {
                return Some(format!("{arm_name} hit {other_name}"));
            }
        }
        None
    }

    fn collider_name(&self, h: ColliderHandle) -> String {
        if let Some(b) = self.boxes.iter().find(|b| b.collider == h) {
            return b.name.clone();
        }
        if let Some((_, name, _)) = self.fixed_colliders.iter().find(|(c, _, _)| *c == h) {
            return name.clone();
        }
        if let Some((_, name, _)) = self.arm_colliders.iter().find(|(c, _, _)| *c == h) {
            return name.clone();
        }
        "?".into()
    }

    /// Freeze resting boxes far from the action, thaw them when it comes near (see
    /// `FREEZE_DISTANCE`).
    fn update_activity(&mut self) {
        if !self.scenario.sim.sleeping {
            return;
        }
        let tcp = (self.world_from_flange() * self.gripper.flange_from_tcp)
            .translation
            .vector;
        let held = self.grasp.as_ref().map(|g| g.box_index);
        // The arm itself: frame origins and the midpoints between them, and the TCP.
        let frames: Vec<Vector3<f64>> = self
            .link_frames()
            .iter()
            .map(|f| f.translation.vector)
            .collect();
        let mut active = vec![tcp];
        for w in frames.windows(2) {
            active.push(w[0]);
            active.push((w[0] + w[1]) / 2.0);
        }
        for b in &self.boxes {
            let body = &self.world.bodies[b.body];
            if body.is_dynamic() && !body.is_sleeping() && body.linvel().length() > MOVING_SPEED {
                active.push(to_vector3(body.position().translation));
            }
        }
        // Each box's squared distance to the nearest active point: 168 boxes times ~15 points
        // every step. Squared (a square root per pair was a tenth of an idle rack's step,
        // perf), and boxes in the inner loop over plain arrays, which the compiler turns into
        // vector instructions (the same minimum of the same numbers as point by point).
        let (mut xs, mut ys, mut zs) = (
            Vec::with_capacity(self.boxes.len()),
            Vec::with_capacity(self.boxes.len()),
            Vec::with_capacity(self.boxes.len()),
        );
        for b in &self.boxes {
            let t = self.world.bodies[b.body].position().translation;
            xs.push(f64::from(t.x));
            ys.push(f64::from(t.y));
            zs.push(f64::from(t.z));
        }
        let mut nearest = vec![f64::INFINITY; self.boxes.len()];
        for a in &active {
            for (((m, x), y), z) in nearest.iter_mut().zip(&xs).zip(&ys).zip(&zs) {
                let (dx, dy, dz) = (x - a.x, y - a.y, z - a.z);
                let d = dx * dx + dy * dy + dz * dz;
                *m = if d < *m { d } else { *m };
            }
        }
        for (i, b) in self.boxes.iter().enumerate() {
            if b.taken {
                continue;
            }
            // Read through `&`, changed through `&mut` only when something changes: a `&mut`
            // access marks a body or collider modified, and Rapier re-processes it that step.
            let body = &self.world.bodies[b.body];
            let d2 = nearest[i];
            // A frozen box leaves the arm's collision filter too: the arm is never near one
            // (that is what thaws it), and kinematic-fixed pairs would cost a narrow-phase
            // test per arm part and box every step.
            if body.is_fixed() {
                if d2 < WAKE_DISTANCE * WAKE_DISTANCE {
                    let body = &mut self.world.bodies[b.body];
                    body.set_enabled(true);
                    body.set_body_type(RigidBodyType::Dynamic, true);
                    if let Some(c) = self.world.colliders.get_mut(b.collider) {
                        c.set_enabled(true);
                        c.set_collision_groups(groups(BOXES, ARM | BOXES | FIXED));
                    }
                } else {
                    // Deep inside the frozen zone no live box can touch it: take its collider
                    // out of the broad phase, whose pairs cost time even between fixed bodies,
                    // and its body out of Rapier's active set. A body turned fixed stays in
                    // that set (rapier 0.36 removes it only when disabled): 168 frozen boxes
                    // were iterated by the solver and the integrator every step.
                    let enabled = d2 < DISABLE_DISTANCE * DISABLE_DISTANCE;
                    if self
                        .world
                        .colliders
                        .get(b.collider)
                        .is_some_and(|c| c.is_enabled() != enabled)
                        && let Some(c) = self.world.colliders.get_mut(b.collider)
                    {
                        c.set_enabled(enabled);
                        self.world.bodies[b.body].set_enabled(enabled);
                    }
                }
            } else if held != Some(i)
                && d2 > FREEZE_DISTANCE * FREEZE_DISTANCE
                && body.linvel().length() < REST_SPEED
                && body.angvel().length() < REST_SPEED
            {
                self.world.bodies[b.body].set_body_type(RigidBodyType::Fixed, false);
                if let Some(c) = self.world.colliders.get_mut(b.collider) {
                    c.set_collision_groups(groups(BOXES, BOXES | FIXED));
                }
            }
        }
    }

    fn update_penetration(&mut self) {
        let mut deepest = 0.0f64;
        let mut pair_of_deepest = None;
        for b in &self.boxes {
            let body = &self.world.bodies[b.body];
            if body.is_sleeping() || body.is_fixed() {
                continue;
            }
            for pair in self.world.narrow_phase.contact_pairs_with(b.collider) {
                for m in pair.manifolds() {
                    if m.data
                        .rigid_body1
                        .is_some_and(|h| self.world.bodies[h].is_kinematic())
                        || m.data
                            .rigid_body2
                            .is_some_and(|h| self.world.bodies[h].is_kinematic())
                    {
                        // Being pressed by the infinite-mass arm is not a resting contact.
                        continue;
                    }
                    for p in &m.points {
                        if -p.dist as f64 > deepest {
                            deepest = -p.dist as f64;
                            pair_of_deepest = Some((pair.collider1, pair.collider2));
                        }
                    }
                }
            }
        }
        if deepest > self.max_penetration {
            self.max_penetration = deepest;
            if let Some((a, b)) = pair_of_deepest {
                self.deepest_contact = Some((self.collider_name(a), self.collider_name(b)));
            }
        }
    }

    /// The two objects of the deepest contact so far.
    pub fn deepest_contact(&self) -> Option<&(String, String)> {
        self.deepest_contact.as_ref()
    }

    /// The gravity the F/T compensation gets wrong: the gripper's true weight minus the
    /// configured payload, both at the gripper's centre of mass (flange frame).
    fn gripper_gravity_error(&self) -> Wrench {
        let world_from_flange = self.world_from_flange();
        let g_flange = world_from_flange.rotation.inverse() * Vector3::new(0.0, 0.0, -GRAVITY);
        let com = self.gripper.flange_from_tcp.translation.vector / 2.0;
        let force = g_flange * (self.gripper.mass - self.payload_mass);
        Wrench {
            force,
            torque: com.cross(&force),
        }
    }

    fn compute_true_wrench(&self) -> Wrench {
        let mut w = self.gripper_gravity_error();
        if let Some(g) = &self.grasp {
            // The load is at the TCP in TCP axes: move it to the flange, flange axes.
            let flange_from_tcp = self.gripper.flange_from_tcp;
            let f = flange_from_tcp.rotation * g.load.force;
            let t = flange_from_tcp.rotation * g.load.torque
                + flange_from_tcp.translation.vector.cross(&f);
            w.force += f;
            w.torque += t;
        }
        w
    }

    fn make_observation(&self, measured_flange: Wrench) -> Observation {
        let base_from_flange = self.frames.base_from_flange;
        let r = base_from_flange.rotation;
        let mut inputs = 0u8;
        if self.vacuum.error() {
            inputs |= 1 << io::DI_VACUUM_ERROR;
        }
        if self.vacuum.part_present() {
            inputs |= 1 << io::DI_PART_PRESENT;
        }
        Observation {
            time_ns: self.time_ns,
            q: self.q,
            qd: self.qd,
            base_from_flange,
            wrench: Wrench {
                force: r * measured_flange.force,
                torque: r * measured_flange.torque,
            },
            digital_inputs: inputs,
            digital_outputs: self.digital_outputs,
            robot_mode: RobotMode::Running,
            safety_mode: self.safety,
        }
    }

    fn check_divergence(&self) -> Result<(), RobotError> {
        for b in &self.boxes {
            let body = &self.world.bodies[b.body];
            // A fixed box (frozen at rest, or taken) does not move: it was checked while it
            // could.
            if body.is_fixed() {
                continue;
            }
            let p = body.position();
            if !p.is_finite()
                || !body.linvel().is_finite()
                || body.linvel().length() > RUNAWAY_SPEED
            {
                return Err(RobotError::Diverged(format!(
                    "box {} at {:?} moving at {:?} m/s",
                    b.name,
                    p.translation,
                    body.linvel()
                )));
            }
        }
        Ok(())
    }
}

fn placeholder_observation() -> Observation {
    Observation {
        time_ns: 0,
        q: [0.0; DOF],
        qd: [0.0; DOF],
        base_from_flange: Isometry3::identity(),
        wrench: Wrench::default(),
        digital_inputs: 0,
        digital_outputs: 0,
        robot_mode: RobotMode::Running,
        safety_mode: SafetyMode::Normal,
    }
}

/// Rapier cylinders stand along local y; palletwin's along z.
fn y_to_z() -> Isometry3<f64> {
    Isometry3::rotation(Vector3::new(std::f64::consts::FRAC_PI_2, 0.0, 0.0))
}

impl Twin {
    /// Mount a depth camera in place of the scenario's (`[camera]`, which `Twin::build`
    /// attaches).
    pub fn attach_camera(&mut self, camera: crate::camera::TwinCamera) {
        self.camera = Some(camera);
    }

    /// The attached camera.
    pub fn camera(&self) -> Option<&crate::camera::TwinCamera> {
        self.camera.as_ref()
    }

    /// `world_from_camera` now; None without a camera.
    pub fn world_from_camera(&self) -> Option<Isometry3<f64>> {
        let flange = self.world_from_flange();
        self.camera.as_ref().map(|c| c.world_from_camera(&flange))
    }

    /// The exact depth the attached camera would see now, before its sensor model (ground
    /// truth, for tests and studies); None without a camera.
    pub fn render_depth(&self) -> Option<crate::camera::RenderedDepth> {
        let pose = self.world_from_camera()?;
        Some(self.camera.as_ref()?.render(&self.world.colliders, &pose))
    }
}

impl robots::DepthCamera for Twin {
    fn intrinsics(&self) -> robots::DepthIntrinsics {
        self.camera
            .as_ref()
            .map_or(crate::camera::CameraProfile::D435, |c| c.profile)
            .intrinsics()
    }

    /// Render the colliders from the camera's pose now and apply the sensor model; the frame
    /// carries `base_from_camera` from the arm's pose and the mount.
    fn capture(&mut self) -> Result<robots::DepthFrame, String> {
        let rendered = self
            .render_depth()
            .ok_or("the twin has no camera: attach one first")?;
        let world_from_camera = self.world_from_camera().ok_or("no camera")?;
        let time_ns = self.time_ns;
        let camera = self.camera.as_mut().ok_or("no camera")?;
        let mut frame = camera.sense(&rendered, time_ns);
        frame.base_from_camera = Some(self.world_from_base.inverse() * world_from_camera);
        Ok(frame)
    }
}

impl Robot for Twin {
    fn spec(&self) -> &RobotSpec {
        &self.spec
    }

    fn observe(&self) -> Observation {
        self.last.clone()
    }

    fn step(&mut self, command: &Command) -> Result<Observation, RobotError> {
        if !command.is_finite() {
            return Err(RobotError::InvalidCommand(format!(
                "non-finite number in {command:?}"
            )));
        }
        let motion = if self.safety == SafetyMode::ProtectiveStop {
            Motion::Stop
        } else {
            command.motion
        };
        let motion = match motion {
            Motion::Force(mode) => {
                // Force mode at the flange, from the F/T load the controller saw last.
                let o = &self.last;
                let applied = robots::force::applied_wrench(
                    &o.wrench,
                    &o.base_from_flange,
                    &o.base_from_flange,
                );
                let twist = self
                    .admittance
                    .get_or_insert_with(robots::Admittance::default)
                    .twist(&mode, [0.0; 6], applied, self.spec.period);
                Motion::Speed {
                    qd: robots::force::joint_speeds_for_twist(
                        &self.model.chain,
                        &self.q,
                        &Isometry3::identity(),
                        &twist,
                    ),
                }
            }
            other => {
                self.admittance = None;
                other
            }
        };
        let (q_next, qd_next) = if self.safety == SafetyMode::ProtectiveStop {
            (self.q, [0.0; DOF])
        } else {
            actuate(&self.spec, &self.q, &self.qd, &motion)
        };
        let rising_blow =
            command.digital_outputs & (1 << io::DO_BLOW_OFF) != 0 && !self.output(io::DO_BLOW_OFF);
        self.digital_outputs = command.digital_outputs;
        if rising_blow {
            self.blow_off_since = Some(self.time());
        }
        if !self.output(io::DO_BLOW_OFF) {
            self.blow_off_since = None;
        }
        if !self.output(io::DO_VACUUM_ON) {
            for c in &mut self.cups {
                c.peeled = false;
            }
        }

        self.drive_base(self.spec.period);
        let steps = (self.spec.period / PHYSICS_DT).round().max(1.0) as usize;
        let q_prev = self.q;
        // The last substep's joints and frames: the tick's end pose, when they are `q_next`.
        let mut last: Option<(Joints, ChainFrames)> = None;
        for k in 1..=steps {
            let s = k as f64 / steps as f64;
            let q: Joints = std::array::from_fn(|i| q_prev[i] + (q_next[i] - q_prev[i]) * s);
            let frames = self.frames_at(&q);
            self.set_arm_pose(&q, &frames);
            let world_from_flange = self.world_from_base * frames.base_from_flange;
            last = Some((q, frames));
            let vacuum_on = self.output(io::DO_VACUUM_ON);
            if vacuum_on && self.grasp.is_none() && !self.output(io::DO_BLOW_OFF) {
                let target = self.seal_test(&world_from_flange);
                if let Some(index) = target
                    && self.vacuum.pressure() >= self.vacuum.params().seal_level
                {
                    self.create_grasp(index, &world_from_flange);
                }
            } else if !vacuum_on && self.grasp.is_none() {
                for c in &mut self.cups {
                    c.quality = 0.0;
                }
            }
            let seal = self.seal_mean();
            self.vacuum
                .update(PHYSICS_DT, vacuum_on, self.output(io::DO_BLOW_OFF), seal);
            self.world.step();
            self.physics_steps += 1;
            self.read_grasp_load();
            self.check_grasp(PHYSICS_DT);
            if self.safety != SafetyMode::ProtectiveStop
                && let Some(what) = self.check_protective_stop()
            {
                self.safety = SafetyMode::ProtectiveStop;
                self.events.push(Event::ProtectiveStop {
                    time: self.time(),
                    what,
                });
            }
        }
        self.frames = match last {
            Some((q, frames)) if q == q_next => frames,
            _ => self.frames_at(&q_next),
        };
        self.q = q_next;
        self.qd = qd_next;
        if self.safety == SafetyMode::ProtectiveStop {
            self.qd = [0.0; DOF];
        }
        self.time_ns += self.spec.period_ns();
        self.update_penetration();
        self.update_activity();
        self.live_box_steps += self
            .boxes
            .iter()
            .filter(|b| {
                let body = &self.world.bodies[b.body];
                body.is_dynamic() && !body.is_sleeping()
            })
            .count() as u64;
        self.check_divergence()?;
        self.true_wrench = self.compute_true_wrench();
        let measured = self.ft.measure(&self.true_wrench, self.spec.period);
        self.last = self.make_observation(measured);
        Ok(self.last.clone())
    }

    fn zero_ft_sensor(&mut self) -> Result<(), RobotError> {
        self.ft.zero(&self.true_wrench);
        self.events.push(Event::FtZeroed { time: self.time() });
        Ok(())
    }
}
