//! The resolved scenario laid out as solids in the world frame: what the planner's collision model
//! and the physics twin are both built from.

use nalgebra::{Isometry3, Vector3};

use crate::cell::{CART_SIZE, CellConfig, MOBILE_BASE_SIZE, RackCellConfig};
use crate::geometry::{OrientedBox, Shape};
use crate::load::{PalletConfig, size_vector};
use crate::scenario::Scenario;

/// What a static solid is part of.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Role {
    /// Rack side panels, back wall, shelf.
    Rack,
    /// A pallet's body.
    Pallet,
    /// The mobile base and its vertical extension.
    MobileBase,
    /// The wheeled cart.
    Cart,
    /// A peg fixture.
    Peg,
    /// A deposit fixture's wall.
    DepositFixture,
    /// A static solid of a table cell: a table, a pedestal, a wall.
    Obstacle,
}

/// A static solid of the cell.
#[derive(Debug, Clone, PartialEq)]
pub struct SceneObject {
    /// Unique name (`rack/shelf`, `pallet/source`).
    pub name: String,
    /// What it is part of.
    pub role: Role,
    /// Parts of one assembly touch by design and are not checked against each other.
    pub assembly: String,
    /// Shape in its own frame.
    pub shape: Shape,
    /// `world_from_object`: the shape's centre.
    pub world_from_object: Isometry3<f64>,
    /// The scenario field it comes from.
    pub source: String,
}

/// A movable cardboard box.
#[derive(Debug, Clone, PartialEq)]
pub struct SceneBox {
    /// Unique name (`source/0`, `rack/27`).
    pub name: String,
    /// The pallet it stands on (empty for a loose box of a table cell).
    pub pallet: String,
    /// Length, width, height (m).
    pub size: Vector3<f64>,
    /// Mass (kg).
    pub mass: f64,
    /// `world_from_box`: the box centre.
    pub world_from_box: Isometry3<f64>,
    /// The scenario field it comes from.
    pub source: String,
}

impl SceneBox {
    /// The box as an oriented box.
    pub fn oriented_box(&self) -> OrientedBox {
        OrientedBox {
            world_from_box: self.world_from_box,
            half_extents: self.size / 2.0,
        }
    }
}

/// The whole cell in the world frame (see `cell` for the frame of each cell kind). The floor is
/// the plane z = 0 and is not listed.
#[derive(Debug, Clone, PartialEq)]
pub struct Scene {
    /// `world_from_robot_base`: the robot's `base_link` (mounting face).
    pub world_from_robot_base: Isometry3<f64>,
    /// Static solids.
    pub objects: Vec<SceneObject>,
    /// Boxes, pallet by pallet in scenario order.
    pub boxes: Vec<SceneBox>,
    /// Rack cell: where an unloaded box is put down, `world_from_box` (the box centre).
    pub world_from_deposit: Option<Isometry3<f64>>,
}

impl Scene {
    /// Lay out a resolved scenario. Infallible: validation has checked the numbers.
    pub fn build(scenario: &Scenario) -> Scene {
        let mut objects = Vec::new();
        let (world_from_robot_base, world_from_deposit) = match &scenario.cell {
            CellConfig::Rack(rack) => {
                add_rack(&mut objects, rack, &scenario.pallets);
                add_mobile_base(&mut objects, rack);
                let world_from_base = rack.world_from_mobile_base();
                let box_height = crate::load::first_box_height(&scenario.pallets);
                (
                    world_from_base * rack.mobile_base_from_robot(scenario.robot.model),
                    Some(world_from_base * rack.deposit(box_height).isometry()),
                )
            }
            CellConfig::Cart(cart) => {
                let world_from_cart = cart.pose.isometry();
                objects.push(SceneObject {
                    name: "cart".into(),
                    role: Role::Cart,
                    assembly: "cart".into(),
                    shape: Shape::cuboid(size_vector(CART_SIZE)),
                    world_from_object: world_from_cart
                        * Isometry3::translation(0.0, 0.0, CART_SIZE[2] / 2.0),
                    source: "cell.cart".into(),
                });
                (world_from_cart * cart.cart_from_robot(), None)
            }
            CellConfig::Table(table) => {
                for (i, solid) in table.obstacles.iter().enumerate() {
                    objects.push(SceneObject {
                        name: solid.name.clone(),
                        role: Role::Obstacle,
                        assembly: solid.name.clone(),
                        shape: Shape::cuboid(size_vector(solid.size)),
                        world_from_object: solid.pose.isometry(),
                        source: format!("cell.table.obstacles[{i}]"),
                    });
                }
                (table.robot_base.isometry(), None)
            }
        };

        let mut boxes = Vec::new();
        if let CellConfig::Table(table) = &scenario.cell {
            for (i, b) in table.boxes.iter().enumerate() {
                boxes.push(SceneBox {
                    name: b.name.clone(),
                    pallet: String::new(),
                    size: size_vector(b.size),
                    mass: b.mass,
                    world_from_box: b.pose.isometry(),
                    source: format!("cell.table.boxes[{i}]"),
                });
            }
        }
        for (i, pallet) in scenario.pallets.iter().enumerate() {
            let world_from_pallet = pallet.pose.isometry();
            objects.push(SceneObject {
                name: format!("pallet/{}", pallet.name),
                role: Role::Pallet,
                assembly: format!("pallet/{}", pallet.name),
                shape: Shape::cuboid(size_vector(pallet.size)),
                world_from_object: world_from_pallet
                    * Isometry3::translation(0.0, 0.0, pallet.size[2] / 2.0),
                source: format!("pallets[{i}]"),
            });
            let from_load = pallet.load.as_ref().map_or(0, |l| l.count());
            for (k, placement) in pallet.box_placements().into_iter().enumerate() {
                let source = if k < from_load {
                    format!("pallets[{i}].load")
                } else {
                    format!("pallets[{i}].boxes[{}]", k - from_load)
                };
                boxes.push(SceneBox {
                    name: format!("{}/{}", pallet.name, k),
                    pallet: pallet.name.clone(),
                    size: size_vector(placement.size),
                    mass: placement.mass,
                    world_from_box: world_from_pallet * placement.pose.isometry(),
                    source,
                });
            }
        }

        for (i, peg) in scenario.pegs.iter().enumerate() {
            objects.push(SceneObject {
                name: format!("peg/{}", peg.name),
                role: Role::Peg,
                assembly: format!("peg/{}", peg.name),
                shape: Shape::Cylinder {
                    radius: peg.radius,
                    half_height: peg.height / 2.0,
                },
                world_from_object: peg.pose.isometry()
                    * Isometry3::translation(0.0, 0.0, peg.height / 2.0),
                source: format!("pegs[{i}]"),
            });
        }
        for (i, deposit) in scenario.deposits.iter().enumerate() {
            for (k, (centre, size)) in deposit.walls().into_iter().enumerate() {
                objects.push(SceneObject {
                    name: format!("deposit/{}/wall{k}", deposit.name),
                    role: Role::DepositFixture,
                    assembly: format!("deposit/{}", deposit.name),
                    shape: Shape::cuboid(size),
                    world_from_object: deposit.pose.isometry()
                        * Isometry3::translation(centre.x, centre.y, centre.z),
                    source: format!("deposits[{i}]"),
                });
            }
        }

        Scene {
            world_from_robot_base,
            objects,
            boxes,
            world_from_deposit,
        }
    }

    /// Look a box up by name.
    pub fn scene_box(&self, name: &str) -> Option<&SceneBox> {
        self.boxes.iter().find(|b| b.name == name)
    }

    /// Look a static object up by name.
    pub fn object(&self, name: &str) -> Option<&SceneObject> {
        self.objects.iter().find(|o| o.name == name)
    }
}

/// Height of the highest box top above the floor among `pallets` (m); the pallet top if empty.
fn load_top(pallets: &[PalletConfig]) -> f64 {
    pallets
        .iter()
        .flat_map(|p| {
            let world_from_pallet = p.pose.isometry();
            let top = p.top() + p.pose.xyz[2];
            p.box_placements()
                .into_iter()
                .map(move |b| {
                    (world_from_pallet * b.pose.isometry()).translation.z + b.size[2] / 2.0
                })
                .chain(std::iter::once(top))
        })
        .fold(0.0, f64::max)
}

fn add_rack(objects: &mut Vec<SceneObject>, rack: &RackCellConfig, pallets: &[PalletConfig]) {
    let t = rack.structure_thickness;
    // The rack bay fits the EPAL pallet (1.2 m across the opening, 1.0 m deep) plus delta on
    // each side; the shelf sits gamma above the top of the load.
    let inner_width = crate::load::EPAL_LENGTH + 2.0 * rack.side_clearance;
    let depth = crate::load::EPAL_WIDTH;
    let shelf_bottom = load_top(pallets) + rack.top_clearance;
    let height = shelf_bottom + t;
    let mut part = |name: &str, centre: Vector3<f64>, size: Vector3<f64>| {
        objects.push(SceneObject {
            name: format!("rack/{name}"),
            role: Role::Rack,
            assembly: "rack".into(),
            shape: Shape::cuboid(size),
            world_from_object: Isometry3::translation(centre.x, centre.y, centre.z),
            source: "cell.rack".into(),
        });
    };
    let side_y = inner_width / 2.0 + t / 2.0;
    for (name, y) in [("left", side_y), ("right", -side_y)] {
        part(
            name,
            Vector3::new(depth / 2.0, y, height / 2.0),
            Vector3::new(depth, t, height),
        );
    }
    part(
        "back",
        Vector3::new(depth + t / 2.0, 0.0, height / 2.0),
        Vector3::new(t, inner_width + 2.0 * t, height),
    );
    part(
        "shelf",
        Vector3::new(depth / 2.0, 0.0, shelf_bottom + t / 2.0),
        Vector3::new(depth, inner_width, t),
    );
}

fn add_mobile_base(objects: &mut Vec<SceneObject>, rack: &RackCellConfig) {
    let world_from_base = rack.world_from_mobile_base();
    objects.push(SceneObject {
        name: "mobile_base".into(),
        role: Role::MobileBase,
        assembly: "mobile_base".into(),
        shape: Shape::cuboid(size_vector(MOBILE_BASE_SIZE)),
        world_from_object: world_from_base
            * Isometry3::translation(0.0, 0.0, -MOBILE_BASE_SIZE[2] / 2.0),
        source: "cell.rack".into(),
    });
    if let Some((centre, size)) = rack.extension() {
        objects.push(SceneObject {
            name: "mobile_base/extension".into(),
            role: Role::MobileBase,
            assembly: "mobile_base".into(),
            shape: Shape::cuboid(size),
            world_from_object: world_from_base
                * Isometry3::translation(centre.x, centre.y, centre.z),
            source: "cell.rack.mount".into(),
        });
    }
}
