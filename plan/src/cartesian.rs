//! Straight Cartesian moves of the flange at fixed orientation (approach and retreat of a
//! grasp): the line is cut into short steps, each solved by IK seeded with the previous state
//! so the arm stays on one branch, and each joint-space step is checked like an RRT edge.

use nalgebra::{Isometry3, Translation3, Vector3};

use robots::{IkOptions, Joints, RobotModel};

use crate::error::PlanError;
use crate::rrt::{JointPath, RrtConnect};

/// How a straight move is cut and what counts as a branch jump.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LineConfig {
    /// Longest Cartesian step between solved states (m).
    pub step: f64,
    /// Largest joint change allowed between consecutive solved states (rad): more means the IK
    /// jumped to another branch or the line crosses a singularity.
    pub max_joint_jump: f64,
    /// Joint-space resolution of the checks between solved states (rad).
    pub edge_resolution: f64,
}

impl Default for LineConfig {
    fn default() -> Self {
        LineConfig {
            step: 0.005,
            max_joint_jump: 0.15,
            edge_resolution: 0.01,
        }
    }
}

/// Move the flange from its pose at `start` by `displacement` (m, in the robot base frame) at
/// constant orientation. Every state is valid for `checker` (collisions and its constraint).
/// Errors name how far along the line (0-1) the move failed and why.
pub fn straight_line(
    robot: &RobotModel,
    checker: &RrtConnect<'_>,
    start: &Joints,
    displacement: &Vector3<f64>,
    cfg: &LineConfig,
) -> Result<JointPath, PlanError> {
    let states = line_states(robot, start, displacement, cfg)?;
    check_line(checker, &states, cfg.edge_resolution)?;
    Ok(JointPath { waypoints: states })
}

/// The kinematic half of [`straight_line`]: the joint states along the line, solved by IK seeded
/// with the previous state, without collision checks. Depends on the robot alone, so callers
/// may cache it while the environment changes.
pub fn line_states(
    robot: &RobotModel,
    start: &Joints,
    displacement: &Vector3<f64>,
    cfg: &LineConfig,
) -> Result<Vec<Joints>, PlanError> {
    if !displacement.iter().all(|v| v.is_finite()) || !cfg.step.is_finite() || cfg.step <= 0.0 {
        return Err(PlanError::BadInput(format!(
            "displacement {displacement:?} must be finite and step {} > 0",
            cfg.step
        )));
    }
    let base_from_start: Isometry3<f64> = robot.flange_pose(start);
    let steps = ((displacement.norm() / cfg.step).ceil() as usize).max(1);
    let ik = IkOptions {
        tolerance_m: 1e-7,
        tolerance_rad: 1e-7,
        max_iterations: 50,
        attempts: 1,
        seed: 0,
    };
    let mut states = vec![*start];
    for k in 1..=steps {
        let fraction = k as f64 / steps as f64;
        let target = Translation3::from(displacement * fraction) * base_from_start;
        let prev = *states.last().expect("starts with one state");
        let Some(q) = robot.ik_near(&target, &prev, &ik) else {
            return Err(PlanError::LineUnreachable { fraction });
        };
        let jump = q
            .iter()
            .zip(&prev)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max);
        if jump > cfg.max_joint_jump {
            return Err(PlanError::LineBranchJump { fraction, jump });
        }
        states.push(q);
    }
    Ok(states)
}

/// The collision half of [`straight_line`]: every step between `states` (the first known
/// valid) checked at `resolution`, the far end of the line first (where a retreat usually
/// hits something).
pub fn check_line(
    checker: &RrtConnect<'_>,
    states: &[Joints],
    resolution: f64,
) -> Result<(), PlanError> {
    let n = states.len();
    let blocked = |k: usize| PlanError::LineBlocked {
        fraction: k as f64 / (n - 1).max(1) as f64,
        pairs: checker.model().collisions(&states[k]),
    };
    if n > 1 && !checker.valid(&states[n - 1]) {
        return Err(blocked(n - 1));
    }
    for k in 1..n {
        if !checker.segment_valid(&states[k - 1], &states[k], resolution) {
            return Err(blocked(k));
        }
    }
    Ok(())
}
