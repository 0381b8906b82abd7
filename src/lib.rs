//! The palletwin application layer: the episode runner (backend, controller, loop, report) and
//! the Rerun recorder, shared by the `palletwin` binary and the end-to-end tests.

pub mod calibrate;
pub mod csv_rows;
pub mod depal_boxes;
pub mod depal_physics;
pub mod depal_study;
pub mod detection;
pub mod episode;
pub mod estimation;
pub mod provenance;
pub mod record;
pub mod shard;
pub mod study;
pub mod tamp_study;
