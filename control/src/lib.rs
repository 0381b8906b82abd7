//! palletwin's controllers: what decides, blind to the backend. Every routine here is written
//! against `robots::Robot` observations and commands only, so the same code drives the twin and
//! the real UR10e.
//!
//! A routine is `update(&Observation) -> Step`: no clock (time comes from observations), no I/O.

pub mod actions;
pub mod contacts;
pub mod depal;
pub mod detect;
pub mod estimate;
pub mod follow;
pub mod motion;
pub mod observe;
pub mod probe;
pub mod skill;
pub mod tamp;
pub mod transfer;

pub use depal::{AttemptOutcome, BoxAttempt, DepalSpeeds, Depalletize, PlannedTcp};
pub use detect::{DetectOptions, DetectedBox, detect_boxes};
pub use follow::FollowTrajectory;
pub use motion::{CartesianMove, JointMove, Routine, Step, lowpass_torque};
pub use observe::{ObserveBoxes, Viewpoint, observation_pose};
pub use probe::{ContactTarget, PickAndProbe, ProbeConfig, ProbeFace, ProbePush, ProbeResult};
pub use skill::GuardedLower;
pub use tamp::{ExecuteTampPlan, ExecutedAction};
pub use transfer::{Transfer, TransferPlanner};
