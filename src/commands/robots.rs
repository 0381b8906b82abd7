//! `palletwin robots`.

use serde::Serialize;
use world::RobotModelId;

use super::load_model;
use crate::Failure;
use std::fmt::Write as _;

#[derive(Serialize)]
struct Row {
    id: &'static str,
    name: &'static str,
    payload_kg: f64,
    reach_m: f64,
    reach_from_chain_m: f64,
    weight_kg: f64,
    dof: usize,
    max_speed_deg_s: [f64; 6],
}

/// List the models.
pub fn list(json: bool) -> Result<String, Failure> {
    let mut out_text = String::new();
    let mut rows = Vec::new();
    for id in RobotModelId::ALL {
        let model = load_model(id)?;
        let d = model.datasheet;
        rows.push(Row {
            id: id.as_str(),
            name: d.name,
            payload_kg: d.payload_kg,
            reach_m: d.reach_m,
            reach_from_chain_m: (model.reach() * 1e4).round() / 1e4,
            weight_kg: d.weight_kg,
            dof: model.chain.joints.len(),
            max_speed_deg_s: model
                .chain
                .limits()
                .map(|l| (l.velocity.to_degrees() * 10.0).round() / 10.0),
        });
    }
    if json {
        let text = serde_json::to_string_pretty(&rows).map_err(|e| Failure::Job(e.to_string()))?;
        let _ = writeln!(out_text, "{text}");
        return Ok(out_text);
    }
    let _ = writeln!(
        out_text,
        "{:<10} {:<24} {:>12} {:>10} {:>16} {:>11} {:>4}  max speed J1..J6 (deg/s)",
        "id", "model", "payload (kg)", "reach (m)", "chain reach (m)", "weight (kg)", "DOF"
    );
    for r in rows {
        let speeds: Vec<String> = r.max_speed_deg_s.iter().map(|v| format!("{v}")).collect();
        let _ = writeln!(
            out_text,
            "{:<10} {:<24} {:>12} {:>10.3} {:>16.4} {:>11} {:>4}  {}",
            r.id,
            r.name,
            r.payload_kg,
            r.reach_m,
            r.reach_from_chain_m,
            r.weight_kg,
            r.dof,
            speeds.join("/")
        );
    }
    Ok(out_text)
}
