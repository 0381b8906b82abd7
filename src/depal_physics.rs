//! Physics-checked depalletization study (`study depal --physics`): each grid cell planned
//! kinematically by `plan::depal`, as the study does, and then executed on the twin (the
//! mobile base driving, suction, boxes in physics) with the same planner; one row per cell with
//! both counts, and an agreement table that classifies every box the physics run fell short by.
//!
//! Both runs plan with the physics settings (`episode::physical_depal_options`: a box carrying
//! another is picked after it, a box held by its front face is pulled out 10 cm past the load
//! and then lifted, the transport keeps the held box's true size, padding and sag), so
//! they plan the same extraction sequence as long as every box arrives: what differs is physics
//! alone. The thesis protocol's own count (the study's settings) is kept beside them.

use std::path::Path;

use serde::{Deserialize, Serialize};

use plan::depal::{DepalOptions, DepalSpec};

use crate::episode::{self, Outcome};

/// One grid cell, kinematic and in physics.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PhysicsRow {
    /// `robot/mount/policy/pallet/hH/dD`.
    pub label: String,
    /// Mass of every box (kg).
    pub box_mass_kg: f64,
    /// Boxes on the pallet.
    pub boxes_total: usize,
    /// Boxes the thesis protocol extracts kinematically (the study's settings).
    pub extracted_thesis_protocol: usize,
    /// Boxes extracted kinematically with the physics settings: what physics is compared with.
    pub boxes_extracted: usize,
    /// Boxes that came to rest on the deposit spot in physics.
    pub boxes_delivered: usize,
    /// Boxes lost by the gripper or left off the pallet and the deposit spot.
    pub boxes_dropped: usize,
    /// Boxes never attempted that moved by more than 1 cm or 2 deg.
    pub boxes_knocked: usize,
    /// Attempts where DI1 never rose on the face.
    pub seal_not_formed: usize,
    /// Contacts of the arm or gripper with anything but the box being handled.
    pub unplanned_contacts: usize,
    /// How the physics episode ended (`completed`, `failed`, `timed_out`).
    pub outcome: String,
    /// Why it did not complete (empty when it did).
    pub failure: String,
    /// Simulated time of the physics episode (s).
    pub sim_time_s: f64,
    /// Wall time of the physics episode (s); not reproducible.
    pub wall_time_s: f64,
}

/// The physics-checked row of one cell with `box_mass` kg boxes; at most `max_boxes` boxes
/// per run when given (both runs stop there).
pub fn run_cell(
    spec: &DepalSpec,
    box_mass: f64,
    max_boxes: Option<usize>,
) -> Result<PhysicsRow, String> {
    let label = spec.label();
    let err = |e: String| format!("{label}: {e}");
    let thesis = plan::depal::run(
        spec,
        &DepalOptions {
            max_boxes,
            ..DepalOptions::default()
        },
    )
    .map_err(|e| err(e.to_string()))?;
    let opts = DepalOptions {
        max_boxes,
        ..episode::physical_depal_options()
    };
    let kinematic = plan::depal::run(spec, &opts).map_err(|e| err(e.to_string()))?;
    let mut scenario = spec.scenario().map_err(|e| err(e.to_string()))?;
    for p in &mut scenario.pallets {
        if let Some(l) = p.load.as_mut() {
            l.box_mass = box_mass;
        }
    }
    let boxes_total = kinematic.boxes_total;
    let mut row = PhysicsRow {
        label: label.clone(),
        box_mass_kg: box_mass,
        boxes_total,
        extracted_thesis_protocol: thesis.extracted.len(),
        boxes_extracted: kinematic.extracted.len(),
        boxes_delivered: 0,
        boxes_dropped: 0,
        boxes_knocked: 0,
        seal_not_formed: 0,
        unplanned_contacts: 0,
        outcome: "not_started".into(),
        failure: String::new(),
        sim_time_s: 0.0,
        wall_time_s: 0.0,
    };
    if kinematic.not_started.is_some() {
        row.failure = kinematic.not_started.clone().unwrap_or_default();
        return Ok(row);
    }
    let cell = episode::Cell::new(&scenario).map_err(err)?;
    let (mut controller, target) = episode::depal_controller(&cell, &opts).map_err(err)?;
    let mut twin = sim::Twin::build(&scenario).map_err(|e| err(e.to_string()))?;
    let max_time = 60.0 + 30.0 * max_boxes.unwrap_or(boxes_total).min(boxes_total) as f64;
    let report =
        episode::run(&mut twin, &cell, &mut controller, &target, max_time, None).map_err(err)?;
    row.boxes_delivered = report.boxes_delivered.unwrap_or(0);
    row.boxes_dropped = report.boxes_dropped.unwrap_or(0);
    row.boxes_knocked = report.boxes_knocked.unwrap_or(0);
    row.seal_not_formed = report
        .boxes
        .iter()
        .filter(|b| b.outcome == "seal_not_formed")
        .count();
    row.unplanned_contacts = report.unplanned_contacts.unwrap_or(0);
    row.outcome = match report.outcome {
        Outcome::Completed => "completed",
        Outcome::Failed => "failed",
        Outcome::TimedOut => "timed_out",
    }
    .into();
    row.failure = report.failure.unwrap_or_default();
    row.sim_time_s = report.sim_time_s;
    row.wall_time_s = report.wall_time_s;
    Ok(row)
}

/// Every row, in parallel on `threads` threads (rows in the order of `specs`).
pub fn run_cells(
    specs: &[DepalSpec],
    box_mass: f64,
    max_boxes: Option<usize>,
    threads: usize,
    done: &(dyn Fn(&PhysicsRow) + Sync),
) -> Result<Vec<PhysicsRow>, String> {
    crate::depal_study::run_parallel(
        specs,
        threads,
        |spec| run_cell(spec, box_mass, max_boxes),
        done,
    )
}

/// Write the rows as CSV.
pub fn write_rows(path: &Path, rows: &[PhysicsRow]) -> Result<(), String> {
    let mut w = csv::Writer::from_path(path).map_err(|e| format!("{}: {e}", path.display()))?;
    for r in rows {
        w.serialize(r)
            .map_err(|e| format!("{}: {e}", path.display()))?;
    }
    w.flush().map_err(|e| format!("{}: {e}", path.display()))
}

/// Read rows written by [`write_rows`].
pub fn read_rows(path: &Path) -> Result<Vec<PhysicsRow>, String> {
    let mut r = csv::Reader::from_path(path).map_err(|e| format!("{}: {e}", path.display()))?;
    r.deserialize()
        .map(|row| row.map_err(|e| format!("{}: {e}", path.display())))
        .collect()
}

/// The agreement table (Markdown) of `rows`: per cell the three counts, the shortfall of
/// physics against the kinematic extraction, and what it is made of; a total line.
pub fn agreement_table(rows: &[PhysicsRow]) -> String {
    let mut s = String::from(
        "| cell | box kg | total | extracted (thesis protocol) | extracted (physics settings) | delivered | delivered / extracted | dropped | seal not formed | knocked | unplanned arm contacts | episode |\n\
         |---|---|---|---|---|---|---|---|---|---|---|---|\n",
    );
    let pct = |a: usize, b: usize| {
        if b == 0 {
            "n/a".to_string()
        } else {
            format!("{:.1} %", 100.0 * a as f64 / b as f64)
        }
    };
    let mut sum = [0usize; 8];
    for r in rows {
        let episode = if r.outcome == "completed" {
            "completed".to_string()
        } else {
            format!("{}: {}", r.outcome, r.failure.replace('|', "/"))
        };
        s += &format!(
            "| {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} |\n",
            r.label,
            r.box_mass_kg,
            r.boxes_total,
            r.extracted_thesis_protocol,
            r.boxes_extracted,
            r.boxes_delivered,
            pct(r.boxes_delivered, r.boxes_extracted),
            r.boxes_dropped,
            r.seal_not_formed,
            r.boxes_knocked,
            r.unplanned_contacts,
            episode
        );
        for (k, v) in [
            r.boxes_total,
            r.extracted_thesis_protocol,
            r.boxes_extracted,
            r.boxes_delivered,
            r.boxes_dropped,
            r.seal_not_formed,
            r.boxes_knocked,
            r.unplanned_contacts,
        ]
        .into_iter()
        .enumerate()
        {
            sum[k] += v;
        }
    }
    let failed = rows.iter().filter(|r| r.outcome != "completed").count();
    s += &format!(
        "| **all {} cells** | | {} | {} | {} | {} | {} | {} | {} | {} | {} | {failed} not completed |\n",
        rows.len(),
        sum[0],
        sum[1],
        sum[2],
        sum[3],
        pct(sum[3], sum[2]),
        sum[4],
        sum[5],
        sum[6],
        sum[7],
    );
    s
}
