//! Collision-free transfers of the cart cell (thesis ch. 4): joint paths planned by
//! `plan`'s RRT-Connect between the pallets and the peg, with the cart, the pallets, the peg,
//! the deposit fixture and every box as obstacles and the held box attached to the flange.
//!
//! The planner keeps the controller's belief of the cell: a box picked leaves the obstacles,
//! rides on the flange while held, and is put back where it was placed. A transfer ends where
//! the routine goes on in straight lines (the descent onto a box or a pallet, the pushes at the
//! peg); of the arm's IK solutions there, only those from which those lines are free too are
//! goals.

use std::time::Instant;

use nalgebra::{Isometry3, Vector3};

use plan::collision::{SELF_PAIR_SAMPLES, SELF_PAIR_SEED};
use plan::{
    CollisionModel, HeldBox, JointPath, LineConfig, RrtConfig, RrtConnect, SelfCollisionPairs,
};
use robots::{EndEffector, IkOptions, Joints, RobotModel};
use world::Scene;

/// Safety margin of every transfer (m): the arm, the gripper and the held box keep this far
/// from every obstacle.
pub const TRANSFER_MARGIN: f64 = 0.01;

/// Margin of the straight moves checked for the arm and gripper alone (m): the pushes that
/// bring the held box onto the peg on purpose, and the cups' descent onto a box. They are
/// slow Cartesian lines executed to a fraction of a millimetre; at the peg the upper arm passes
/// 7-9 mm from the cart's top edge, and over the pallet a gripper displaced by a manual grasp
/// offset passes within 1 cm of the neighbouring box (7 of 960 estimation trials failed at
/// the transfer margin).
pub const CONTACT_LINE_MARGIN: f64 = 0.005;

/// Longest Cartesian step (m) and largest turn (rad) between checked states of the straight
/// moves after a transfer.
const LINE_STEP: f64 = 0.005;
const LINE_ANGLE_STEP: f64 = 0.02;
/// Largest joint change between two such states (rad): more is a branch jump or a singularity.
const MAX_JOINT_JUMP: f64 = 0.15;

/// Most RRT-Connect rounds per transfer.
const MAX_ITERATIONS: usize = 20_000;

/// The cart cell's obstacles and what the controller believes of its boxes.
#[derive(Debug, Clone)]
pub struct TransferPlanner {
    model: CollisionModel,
    /// The same obstacles at [`CONTACT_LINE_MARGIN`], never holding a box: for the straight
    /// moves checked for the arm and gripper alone.
    arm_model: CollisionModel,
    robot: RobotModel,
    /// The ready pose the arm starts from: goals shaped like it come first.
    home: Joints,
    seed: u64,
    queries: u64,
}

/// A planned transfer: the path, and the wall time its planning took.
#[derive(Debug, Clone, PartialEq)]
pub struct Transfer {
    /// From the start state to the top of the line.
    pub path: JointPath,
    /// Wall time of the planning (s).
    pub planning_s: f64,
}

impl TransferPlanner {
    /// The obstacles of `scene` for `robot` carrying `gripper`, the arm starting at `home`;
    /// queries seeded from `seed`.
    pub fn new(
        robot: &RobotModel,
        gripper: &EndEffector,
        scene: &Scene,
        home: Joints,
        seed: u64,
    ) -> TransferPlanner {
        let pairs = SelfCollisionPairs::compute(
            robot,
            Some(gripper),
            TRANSFER_MARGIN,
            SELF_PAIR_SAMPLES,
            SELF_PAIR_SEED,
        );
        TransferPlanner {
            model: CollisionModel::with_self_pairs(
                robot,
                Some(gripper),
                scene,
                TRANSFER_MARGIN,
                &pairs,
            ),
            arm_model: CollisionModel::with_self_pairs(
                robot,
                Some(gripper),
                scene,
                CONTACT_LINE_MARGIN,
                &pairs,
            ),
            robot: robot.clone(),
            home,
            seed,
            queries: 0,
        }
    }

    /// The collision model, as the planner sees the cell now.
    pub fn model(&self) -> &CollisionModel {
        &self.model
    }

    /// Leave box `name` out of the obstacles: the gripper is about to touch it.
    pub fn ignore(&mut self, name: &str) {
        self.model.set_enabled(name, false);
        self.arm_model.set_enabled(name, false);
    }

    /// Box `name` rides on the flange (`flange_from_box`, full `size` in m; grow it by the
    /// uncertainty of the grasp).
    pub fn hold(&mut self, name: &str, flange_from_box: Isometry3<f64>, size: Vector3<f64>) {
        self.model.set_enabled(name, false);
        self.arm_model.set_enabled(name, false);
        self.model.hold_box(HeldBox {
            flange_from_box,
            size,
        });
    }

    /// Box `name` was put down at `base_from_box` (robot base frame): an obstacle again.
    pub fn put_down(&mut self, name: &str, base_from_box: Isometry3<f64>) {
        self.model.release_box();
        let world_from_box = self.model.world_from_base() * base_from_box;
        self.model.move_solid(name, world_from_box);
        self.arm_model.move_solid(name, world_from_box);
    }

    /// The held box was lost: no longer on the flange, and where it went is not known (it
    /// stays out of the obstacles).
    pub fn lose_held(&mut self) {
        self.model.release_box();
    }

    /// A collision-free joint path from `start` to a configuration with the flange at
    /// `base_from_flange` from where the straight moves through the flange poses `then` (base
    /// frame; the Cartesian lines the routine runs next, each period's IK nearest the last) are
    /// free too: with the held box at the transfer margin when `then_with_held_box`, else for
    /// the arm and gripper alone at [`CONTACT_LINE_MARGIN`]. Err names why not.
    pub fn plan(
        &mut self,
        start: &Joints,
        base_from_flange: &Isometry3<f64>,
        then: &[Isometry3<f64>],
        then_with_held_box: bool,
    ) -> Result<Transfer, String> {
        self.plan_with_arm_tail(start, base_from_flange, then, then_with_held_box, &[])
    }

    /// [`TransferPlanner::plan`], and from the end of `then` the straight moves through
    /// `arm_tail` free for the arm and gripper alone: the last of a place's descent, where the
    /// held box comes down inside the margin onto the pallet by design but the arm must still
    /// clear the cart.
    pub fn plan_with_arm_tail(
        &mut self,
        start: &Joints,
        base_from_flange: &Isometry3<f64>,
        then: &[Isometry3<f64>],
        then_with_held_box: bool,
        arm_tail: &[Isometry3<f64>],
    ) -> Result<Transfer, String> {
        let started = Instant::now();
        let limits = self.robot.chain.limits();
        let checker = RrtConnect::new(&self.model, limits);
        let then_checker = if then_with_held_box {
            RrtConnect::new(&self.model, limits)
        } else {
            RrtConnect::new(&self.arm_model, limits)
        };
        let arm_checker = RrtConnect::new(&self.arm_model, limits);
        let mut goals: Vec<Joints> = self
            .robot
            .ik_all(base_from_flange, &IkOptions::default())
            .iter()
            .filter_map(|q| robots::ik::nearest_equivalent(q, start, &limits))
            .flat_map(|q| wrist_turns(q, &limits))
            .filter(|q| {
                checker.valid(q)
                    && self
                        .lines_free(&then_checker, q, then)
                        .and_then(|end| self.lines_free(&arm_checker, &end, arm_tail))
                        .is_some()
            })
            .collect();
        if goals.is_empty() {
            return Err(
                "no arm configuration at the end of the transfer is free with the straight moves \
                 that follow it"
                    .into(),
            );
        }
        self.queries += 1;
        let cfg = RrtConfig {
            seed: self.seed ^ self.queries.wrapping_mul(0x9e37_79b9_7f4a_7c15),
            max_iterations: MAX_ITERATIONS,
            ..RrtConfig::default()
        };
        // The arm keeps the shape it started in where it can: first the goal whose shape is
        // nearest the ready pose's (joint differences taken modulo a full turn), of its turns
        // the one nearest the start; any free goal if that fails. Nearest the start alone
        // drifts from branch to branch over a cycle, into one from which the next transfer is
        // long and narrow among the cart, the pallets and the peg (measured, h-man seed 2);
        // the ready pose's own turns would make the arm unwind a wrist by a full turn.
        let home = self.home;
        let key = |q: &Joints| (shape_distance(q, &home), robots::joint_distance(q, start));
        goals.sort_by(|a, b| {
            let (ka, kb) = (key(a), key(b));
            ka.0.total_cmp(&kb.0).then(ka.1.total_cmp(&kb.1))
        });
        let direct = checker
            .plan_to_any(start, &goals[..1], &cfg)
            .or_else(|_| checker.plan_to_any(start, &goals, &cfg));
        let path = match direct {
            Ok((path, _)) => path,
            // By way of the ready pose: the open middle of the cell, between the corners
            // where a direct search starved (a start with the arm folded down beside the cart
            // onto the far corner of a pallet, measured).
            Err(first) => {
                let (to_home, _) = checker
                    .plan(start, &self.home, &cfg)
                    .map_err(|_| first.to_string())?;
                let (from_home, _) = checker
                    .plan_to_any(&self.home, &goals, &cfg)
                    .map_err(|_| first.to_string())?;
                let mut waypoints = to_home.waypoints;
                waypoints.extend(from_home.waypoints.into_iter().skip(1));
                JointPath { waypoints }
            }
        };
        Ok(Transfer {
            path,
            planning_s: started.elapsed().as_secs_f64(),
        })
    }

    /// Whether the straight moves from `q` through the flange poses `poses` stay on one IK
    /// branch and free for `checker`: the configuration they end in, None if not.
    fn lines_free(
        &self,
        checker: &RrtConnect<'_>,
        q: &Joints,
        poses: &[Isometry3<f64>],
    ) -> Option<Joints> {
        let mut prev = *q;
        let mut from = self.robot.flange_pose(q);
        for to in poses {
            let length = (to.translation.vector - from.translation.vector).norm();
            let angle = from.rotation.angle_to(&to.rotation);
            let steps = ((length / LINE_STEP).max(angle / LINE_ANGLE_STEP).ceil() as usize).max(1);
            for k in 1..=steps {
                let pose = from.lerp_slerp(to, k as f64 / steps as f64);
                let next = self.robot.ik_near(&pose, &prev, &IkOptions::default())?;
                let jump = next
                    .iter()
                    .zip(&prev)
                    .map(|(a, b)| (a - b).abs())
                    .fold(0.0, f64::max);
                if jump > MAX_JOINT_JUMP
                    || !checker.segment_valid(&prev, &next, LineConfig::default().edge_resolution)
                {
                    return None;
                }
                prev = next;
            }
            from = *to;
        }
        Some(prev)
    }
}

/// `q` and its other last-joint equivalents (`q[5]` +- 2 pi) within `limits`: the tool-flange
/// joint turns the held box, and which turn it starts from decides whether the turns of the
/// moves that follow stay within its range.
fn wrist_turns(q: Joints, limits: &[robots::JointLimit; robots::DOF]) -> Vec<Joints> {
    let tau = std::f64::consts::TAU;
    let last = robots::DOF - 1;
    let mut out = vec![q];
    for turn in [-tau, tau] {
        let mut other = q;
        other[last] += turn;
        if limits[last].contains(other[last], 0.0) {
            out.push(other);
        }
    }
    out
}

/// Joint-space distance between two arm shapes: each joint's difference taken modulo a full
/// turn (rad, Euclidean).
fn shape_distance(a: &Joints, b: &Joints) -> f64 {
    a.iter()
        .zip(b)
        .map(|(x, y)| robots::wrap_pi(x - y).powi(2))
        .sum::<f64>()
        .sqrt()
}
