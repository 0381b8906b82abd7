//! One query of the planning benchmark cell, written out for another planner and planned
//! here: the transport of the first box (in the pipeline's order) whose transport is not one
//! straight edge, from the end of its retreat to its deposit configuration, the box held as
//! the pipeline checks it, in the collision model that box's extraction plans in (the boxes
//! extracted before it gone), without the level constraint (OMPL's RRTConnect has none).
//! `scripts/ompl_side_by_side.py` plans the same query with OMPL's RRTConnect and compares.
//!
//! `cargo run --release -p palletwin-plan --example ompl_query -- QUERY.json [RUNS]`
//!
//! Writes QUERY.json (robot frames, spheres, boxes, start, goal, limits, resolution), then
//! plans the query RUNS times (default 20, seeds 1..=RUNS) with `RrtConnect` on one thread and
//! prints one JSON line per run: the search alone (no shortcutting) and the search with the
//! pipeline's shortcut attempts (`DepalOptions::shortcut_attempts`, 25), each with its wall
//! time and collision checks.

use std::process::ExitCode;

use nalgebra::{Isometry3, Vector3};
use plan::depal::{DepalCell, DepalOptions, DepalSpec};
use plan::{HeldBox, RrtConfig, RrtConnect, SphereModel};
use serde_json::{Value, json};

const USAGE: &str = "usage: ompl_query QUERY.json [RUNS]";

fn main() -> ExitCode {
    match ompl_query() {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("ompl_query: {e}\n{USAGE}");
            ExitCode::from(2)
        }
    }
}

fn iso(i: &Isometry3<f64>) -> Value {
    let r = i.rotation.to_rotation_matrix();
    let m = r.matrix();
    json!({
        "r": [[m[(0, 0)], m[(0, 1)], m[(0, 2)]], [m[(1, 0)], m[(1, 1)], m[(1, 2)]], [m[(2, 0)], m[(2, 1)], m[(2, 2)]]],
        "t": [i.translation.x, i.translation.y, i.translation.z],
    })
}

fn vec3(v: &Vector3<f64>) -> Value {
    json!([v.x, v.y, v.z])
}

fn model_json(m: &SphereModel) -> Value {
    json!({
        "world_from_base": iso(&m.world_from_base),
        "joint_origins": m.joint_origins.iter().map(iso).collect::<Vec<_>>(),
        "joint_axes": m.joint_axes.iter().map(vec3).collect::<Vec<_>>(),
        "flange_offset": iso(&m.flange_offset),
        "prims": m.prims.iter().map(|(frame, spheres)| json!({
            "frame": frame,
            "spheres": spheres.iter().map(|(c, r)| json!([c.x, c.y, c.z, r])).collect::<Vec<_>>(),
        })).collect::<Vec<_>>(),
        "cuboids": m.cuboids.iter().map(|c| c.map(|(p, h)| json!({"pose": iso(&p), "half": vec3(&h)}))).collect::<Vec<_>>(),
        "environment_prims": m.environment_prims,
        "self_pairs": m.self_pairs,
        "boxes": m.boxes.iter().map(|(p, h)| json!({"pose": iso(p), "half": vec3(h)})).collect::<Vec<_>>(),
        "margin": m.margin,
    })
}

fn ompl_query() -> Result<(), String> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let path = args.first().ok_or("no QUERY.json given")?;
    let runs: u64 = match args.get(1) {
        Some(r) => r
            .parse()
            .map_err(|e| format!("RUNS = {r:?}: {e} (a whole number)"))?,
        None => 20,
    };
    let opts = DepalOptions::default();
    let cell = DepalCell::new(&DepalSpec::BENCHMARK_CELL, &opts).map_err(|e| e.to_string())?;
    let limits = cell.robot.chain.limits();
    let resolution = RrtConfig::default().edge_resolution;
    // The boxes in the pipeline's order until one whose transport needs a search.
    let mut state = cell.start();
    let mut gone: Vec<String> = Vec::new();
    let (record, model, start, goal) = loop {
        let record = cell
            .next_extraction(&mut state)
            .ok_or("no transport of the cell needs a search")?
            .clone();
        let target = cell
            .scene
            .boxes
            .iter()
            .position(|b| b.name == record.name)
            .ok_or("an extracted box is not in the scene")?;
        let mut model = cell
            .planning_model(target)
            .ok_or("no planning model for an extracted box")?;
        for name in &gone {
            model.set_enabled(name, false);
        }
        gone.push(record.name.clone());
        // The transport's ends, the box held as the pipeline checks it (shrunk by the
        // margin plus 1 mm), without the level constraint.
        let size = cell.scene.boxes[target].size;
        model.hold_box(HeldBox {
            flange_from_box: record.extraction.flange_from_box,
            size: size.map(|s| (s - 2.0 * (opts.margin + 0.001)).max(0.001)),
        });
        let ends = (
            record.extraction.transport.waypoints.first().copied(),
            record.extraction.transport.waypoints.last().copied(),
        );
        if let (Some(a), Some(b)) = ends
            && !RrtConnect::new(&model, limits).segment_valid(&a, &b, resolution)
        {
            break (record, model, a, b);
        }
    };
    let extraction = &record.extraction;
    let base = RrtConfig {
        max_iterations: opts.transport_iterations,
        shortcut_attempts: opts.shortcut_attempts,
        ..RrtConfig::default()
    };
    let planner = RrtConnect::new(&model, limits);
    let direct = planner.segment_valid(&start, &goal, base.edge_resolution);
    let query = json!({
        "cell": "ur10 HC cp-centered medium h 0.5 d 0.3",
        "box": extraction.box_name,
        "boxes_extracted_before": gone.len() - 1,
        "side": extraction.side.as_str(),
        "start": start,
        "goal": goal,
        "direct_edge_free": direct,
        "limits": limits.iter().map(|l| [l.lower, l.upper]).collect::<Vec<_>>(),
        "edge_resolution": base.edge_resolution,
        "max_step": base.max_step,
        "model": model_json(&model.sphere_model()),
    });
    std::fs::write(
        path,
        serde_json::to_string(&query).map_err(|e| e.to_string())?,
    )
    .map_err(|e| format!("{path}: {e}"))?;
    for seed in 1..=runs {
        let mut row = json!({"seed": seed});
        for (key, shortcuts) in [("search", 0), ("with_shortcuts", base.shortcut_attempts)] {
            let cfg = RrtConfig {
                seed,
                shortcut_attempts: shortcuts,
                ..base.clone()
            };
            let planner = RrtConnect::new(&model, limits);
            let t = std::time::Instant::now();
            let result = planner.plan(&start, &goal, &cfg);
            let seconds = t.elapsed().as_secs_f64();
            row[key] = match result {
                Ok((path, stats)) => json!({
                    "solved": true,
                    "seconds": seconds,
                    "checks": stats.collision_checks,
                    "waypoints": path.waypoints.len(),
                    "length_rad": path.length(),
                    "raw_length_rad": stats.raw_length,
                }),
                Err(e) => json!({"solved": false, "seconds": seconds, "error": e.to_string()}),
            };
        }
        println!("{row}");
    }
    Ok(())
}
