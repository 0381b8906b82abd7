//! Debug: trace the peg push of the default episode.
use control::{PickAndProbe, Step};
use robots::Robot;
fn main() {
    let scenario = world::default_scenario().unwrap();
    let mut twin = sim::Twin::build(&scenario).unwrap();
    let peg = &scenario.pegs[0];
    let base_from_world = twin.world_from_base().inverse();
    let target = twin.scene().boxes[0].clone();
    let detected = twin.detect_box(&target.name).unwrap();
    let pb = base_from_world * nalgebra::Point3::from(peg.pose.isometry().translation.vector);
    let peg_xy = nalgebra::Vector2::new(pb.x, pb.y);
    let config = control::ProbeConfig::new(
        base_from_world * detected,
        target.size,
        twin.gripper().flange_from_tcp,
        peg_xy,
        peg.radius,
        pb.z + 0.8 * peg.height,
        peg_xy,
        1.0,
    );
    let mut r = PickAndProbe::new(twin.model().clone(), config);
    let mut obs = twin.observe();
    let mut k = 0;
    loop {
        let c = match r.update(&obs) {
            Step::Command(c) => c,
            Step::ZeroFtSensor => {
                twin.zero_ft_sensor().unwrap();
                continue;
            }
            other => {
                println!("{other:?}");
                break;
            }
        };
        obs = twin.step(&c).unwrap();
        k += 1;
        let phase = r.log().last().unwrap().1.clone();
        if (phase == "Collide" || phase == "BackOff") && k % 25 == 0 {
            let w = twin.true_wrench();
            let l = twin.grasp_load().unwrap_or_default();
            let bp = twin.box_pose(&target.name).unwrap();
            let (rr, pp, _) = bp.rotation.euler_angles();
            println!(
                "t {:.3} {phase} flange {:?} meas_tau {:.3?} true_tau {:.3?} load_f {:.2?} load_t {:.3?} tilt {:.4} {:.4}",
                obs.time(),
                obs.base_from_flange.translation.vector.as_slice(),
                obs.wrench.torque.as_slice(),
                w.torque.as_slice(),
                l.force.as_slice(),
                l.torque.as_slice(),
                rr,
                pp
            );
        }
    }
}
