//! The `Robot` conformance suite on the kinematic backend, for every model.

use robots::{KinematicRobot, RobotModel, conformance};
use world::RobotModelId;

#[test]
fn kinematic_backend_passes_the_conformance_suite_for_every_model() {
    for id in RobotModelId::ALL {
        let model = RobotModel::load(id).unwrap();
        conformance::run_all(&model, || {
            KinematicRobot::new(model.clone(), id.default_home())
        })
        .unwrap_or_else(|e| panic!("{id}: {e}"));
    }
}
