//! The cells laid out as solids: the thesis' dimensions end up where chapter 1 and 4 put them.

use std::path::Path;

use nalgebra::Vector3;
use world::{Role, Scenario, Scene, Shape};

fn rack_scenario(pallet: &str, mount: &str, policy: &str, robot: &str, h: f64, d: f64) -> String {
    format!(
        "name = \"t\"\n[robot]\nmodel = \"{robot}\"\n[cell.rack]\npallet = \"{pallet}\"\nmount = \"{mount}\"\npolicy = \"{policy}\"\nh = {h}\nd = {d}\n"
    )
}

fn load(src: &str) -> Scenario {
    Scenario::from_toml_str(src, Path::new("inline.toml")).unwrap_or_else(|e| panic!("{e}"))
}

fn half(o: &world::SceneObject) -> Vector3<f64> {
    o.shape.half_extents()
}

#[test]
fn rack_cells_carry_2_4_6_layers_of_28_boxes_under_a_shelf_gamma_above() {
    for (size, layers) in [("low", 2), ("medium", 4), ("high", 6)] {
        let s = load(&rack_scenario(size, "HC", "cp-fixed", "ur10", 0.4, 0.3));
        let scene = Scene::build(&s);
        assert_eq!(scene.boxes.len(), 28 * layers, "{size}");
        let top = scene
            .boxes
            .iter()
            .map(|b| b.world_from_box.translation.z + b.size.z / 2.0)
            .fold(0.0, f64::max);
        assert!(
            (top - (0.144 + 0.32 * layers as f64)).abs() < 1e-9,
            "{size}: {top}"
        );
        let shelf = scene.object("rack/shelf").unwrap();
        let shelf_bottom = shelf.world_from_object.translation.z - half(shelf).z;
        assert!((shelf_bottom - top - 0.1).abs() < 1e-9, "{size}: gamma");
        // Side clearance delta = 0.12 m between the pallet's long side and each panel.
        let left = scene.object("rack/left").unwrap();
        let inner = left.world_from_object.translation.y - half(left).y;
        assert!((inner - (0.6 + 0.12)).abs() < 1e-9, "{size}: delta");
        // Every box inside the bay: x in [0, 1.0], |y| <= 0.6.
        for b in &scene.boxes {
            let p = b.world_from_box.translation.vector;
            assert!(
                p.x > 0.0 && p.x < 1.0 && p.y.abs() < 0.6,
                "{}: {p:?}",
                b.name
            );
        }
    }
}

#[test]
fn mobile_base_sits_d_in_front_of_the_pallet_with_its_top_at_h() {
    let s = load(&rack_scenario("medium", "HC", "cp-fixed", "ur10", 0.5, 0.3));
    let scene = Scene::build(&s);
    let base = scene.object("mobile_base").unwrap();
    assert_eq!(base.role, Role::MobileBase);
    let c = base.world_from_object.translation.vector;
    let h = half(base);
    assert!((c.x + h.x + 0.3).abs() < 1e-12, "front edge at -d");
    assert!((c.z + h.z - 0.5).abs() < 1e-12, "top at h");
    assert!((h - Vector3::new(0.6, 0.4, 0.15)).norm() < 1e-12);
    let robot = scene.world_from_robot_base.translation.vector;
    assert!(
        (robot.z - 0.5).abs() < 1e-12,
        "HC: the robot stands on the top surface"
    );
    assert!(
        (robot.x - (-0.3 - 0.05 - 0.095)).abs() < 1e-12,
        "5 cm behind the front edge"
    );
    let deposit = scene.world_from_deposit.unwrap().translation.vector;
    assert!(deposit.y < 0.0, "deposit on the right side of the base");
}

#[test]
fn cp_shifted_moves_the_vrc_base_06_m_left() {
    let s = load(&rack_scenario("low", "VRC", "cp-shifted", "ur10", 0.2, 0.3));
    let rack = s.rack().unwrap();
    assert_eq!(rack.y, Some(0.6));
    let scene = Scene::build(&s);
    assert!(scene.object("mobile_base/extension").is_some());
    let robot = scene.world_from_robot_base.translation.vector;
    assert!((robot.y - (0.6 - 0.4)).abs() < 1e-12);
    assert!((robot.z - (0.2 + 0.55 - 0.095)).abs() < 1e-12);
}

#[test]
fn cart_cell_defaults_place_three_boxes_a_peg_and_a_deposit_fixture() {
    let s = world::default_scenario().unwrap();
    let scene = Scene::build(&s);
    assert_eq!(scene.boxes.len(), 3);
    for b in &scene.boxes {
        assert!((b.size - Vector3::new(0.315, 0.23, 0.2)).norm() < 1e-12);
        assert!((b.mass - 0.25).abs() < 1e-12);
    }
    let peg = scene.object("peg/peg").unwrap();
    assert!(matches!(peg.shape, Shape::Cylinder { .. }));
    assert_eq!(
        scene
            .objects
            .iter()
            .filter(|o| o.role == Role::DepositFixture)
            .count(),
        4
    );
    let robot = scene.world_from_robot_base.translation.vector;
    assert!(
        (robot - Vector3::new(0.41, 0.0, 1.05)).norm() < 1e-12,
        "mount B"
    );
}

#[test]
fn moving_the_cart_moves_everything_it_carries() {
    let src = "name = \"moved\"\n[robot]\nmodel = \"ur10e\"\n[cell.cart]\nmount = \"A\"\npose = { xyz = [2.0, 1.0, 0.0], rpy = [0.0, 0.0, 1.5707963267948966] }\n";
    let s = load(src);
    let scene = Scene::build(&s);
    let robot = scene.world_from_robot_base.translation.vector;
    assert!((robot - Vector3::new(2.0, 1.0, 1.05)).norm() < 1e-12);
    let peg = scene
        .object("peg/peg")
        .unwrap()
        .world_from_object
        .translation
        .vector;
    // Cart-frame (-0.05, 0.18) turned 90 degrees: (-0.18, -0.05).
    assert!((peg.x - (2.0 - 0.18)).abs() < 1e-9 && (peg.y - (1.0 - 0.05)).abs() < 1e-9);
}

#[test]
fn the_default_deposit_is_on_the_right_of_the_top_face_clear_of_robot_and_extension() {
    for (mount, policy) in [
        ("HC", "cp-fixed"),
        ("VC", "cp-fixed"),
        ("VRC", "cp-shifted"),
    ] {
        let s = load(&rack_scenario("medium", mount, policy, "ur10", 0.3, 0.4));
        let scene = Scene::build(&s);
        let deposit = scene.world_from_deposit.expect("rack cells have a deposit");
        let base = scene.object("mobile_base").expect("mobile base");
        let (c, h) = (base.world_from_object.translation.vector, half(base));
        let box_size = scene.boxes[0].size;
        // Any of the four yaws the planner tries: the larger footprint side in both axes.
        let reach = box_size.x.max(box_size.y) / 2.0;
        let p = deposit.translation.vector;
        assert!(p.y + reach < c.y, "{mount}: on the right half of the base");
        assert!((p.x - c.x).abs() + reach < h.x && (p.y - c.y).abs() + reach < h.y);
        assert!(
            (p.z - box_size.z / 2.0 - (c.z + h.z)).abs() < 1e-9,
            "{mount}: on the top"
        );
        let robot = scene.world_from_robot_base.translation.vector;
        assert!(
            robot.x - p.x > reach + 0.1,
            "{mount}: behind the robot's footprint"
        );
        if let Some(ext) = scene.object("mobile_base/extension") {
            let (e, eh) = (ext.world_from_object.translation.vector, half(ext));
            let apart = (p.x - e.x).abs() > reach + eh.x || (p.y - e.y).abs() > reach + eh.y;
            assert!(apart, "{mount}: clear of the extension");
        }
    }
}
