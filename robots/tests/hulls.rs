//! The convex-hull link geometry (robots/hulls, scripts/fit_hulls.py).

use nalgebra::Point3;
use robots::{CollisionShape, LinkGeometry, RobotModel};
use world::RobotModelId;

/// Distance (m) by which `p` lies outside the union of a link's capsules (negative: inside).
fn outside_capsules(model: &RobotModel, link: &str, p: &Point3<f64>) -> f64 {
    let l = model.chain.links.iter().find(|l| l.name == link).unwrap();
    l.collisions
        .iter()
        .filter_map(|c| match c.shape {
            CollisionShape::Capsule { radius, length } => {
                let q = c.link_from_shape.inverse() * p;
                let z = q.z.clamp(-length / 2.0, length / 2.0);
                Some((q.coords - nalgebra::Vector3::new(0.0, 0.0, z)).norm() - radius)
            }
            CollisionShape::Sphere { radius } => {
                Some((c.link_from_shape.inverse() * p).coords.norm() - radius)
            }
            _ => None,
        })
        .fold(f64::INFINITY, f64::min)
}

#[test]
fn every_model_loads_with_one_hull_per_link_inside_its_capsules() {
    for id in RobotModelId::ALL {
        let capsules = RobotModel::load(id).unwrap();
        let hulls = RobotModel::load_with(id, LinkGeometry::Hulls).unwrap();
        assert_eq!(
            hulls.chain.joints, capsules.chain.joints,
            "{id:?}: same kinematics"
        );
        let mut links = 0;
        for (h, c) in hulls.chain.links.iter().zip(&capsules.chain.links) {
            assert_eq!(h.self_collisions, c.self_collisions, "{id:?} {}", h.name);
            if c.collisions.is_empty() {
                assert!(h.collisions.is_empty());
                continue;
            }
            links += 1;
            let [shape] = h.collisions.as_slice() else {
                panic!("{id:?} {}: one hull, got {}", h.name, h.collisions.len());
            };
            let CollisionShape::ConvexHull { points, radius } = &shape.shape else {
                panic!("{id:?} {}: a hull", h.name);
            };
            assert!((4..=96).contains(&points.len()), "{}", points.len());
            assert!(
                (0.0..0.006).contains(radius),
                "{id:?} {}: rounded by {radius} m",
                h.name
            );
            // The capsules were fitted to hold the same meshes (within the planner's 2 mm
            // margin): every hull vertex lies inside them, within that margin. A hull in the
            // wrong frame would stand out by decimetres.
            let worst = points
                .iter()
                .map(|p| outside_capsules(&capsules, &h.name, &(shape.link_from_shape * p)))
                .fold(f64::NEG_INFINITY, f64::max);
            assert!(
                worst < 0.002,
                "{id:?} {}: a hull vertex {worst} m outside the capsules",
                h.name
            );
        }
        assert!(links >= 6, "{id:?}: {links} links with hulls");
    }
}

#[test]
fn a_malformed_hull_file_names_the_file_and_the_link() {
    let model = || RobotModel::load(RobotModelId::Ur10).unwrap();
    let e = model().with_hulls("{", "h.json").unwrap_err().to_string();
    assert!(e.starts_with("h.json: not a hull file"), "{e}");
    let e = model()
        .with_hulls(r#"{"links": {}}"#, "h.json")
        .unwrap_err()
        .to_string();
    assert!(e.contains("no hull for link `base_link_inertia`"), "{e}");
    let e = model()
        .with_hulls(
            r#"{"links": {"base_link_inertia": {"radius": 0.001, "points": [[0,0,0],[1,0,0]]}}}"#,
            "h.json",
        )
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("links.base_link_inertia.points: 2 points; a hull needs at least 4"),
        "{e}"
    );
    assert_eq!(
        "hulls".parse::<LinkGeometry>(),
        Ok(LinkGeometry::Hulls),
        "the CLI name"
    );
    assert!(
        "meshes"
            .parse::<LinkGeometry>()
            .unwrap_err()
            .contains("capsules or hulls")
    );
}
