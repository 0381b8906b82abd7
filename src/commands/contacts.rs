//! `palletwin contacts`: the reference points and configurations of the induced-collision
//! estimation, and the planned *Move*/*Rotate*/*Collide* sequence for one of them.

use control::contacts::{
    Action, ActionCosts, CONFIGURATIONS, configuration, plan_actions, reference_points,
};
use world::load::THESIS_CH4_BOX;

use crate::Failure;

/// List everything (no selection) or plan `config` / `points`.
pub fn run(config: Option<&str>, points: Option<&str>, json: bool) -> Result<String, Failure> {
    let [l, w, _] = THESIS_CH4_BOX;
    let selected: Option<(String, Vec<usize>)> = match (config, points) {
        (Some(_), Some(_)) => {
            return Err(Failure::Input(
                "--config and --points: give one of them".into(),
            ));
        }
        (Some(name), None) => Some((
            name.to_uppercase(),
            configuration(name)
                .ok_or_else(|| {
                    Failure::Input(format!(
                        "--config: unknown configuration `{name}`; use M1 .. M24"
                    ))
                })?
                .to_vec(),
        )),
        (None, Some(list)) => {
            let mut out = Vec::new();
            for part in list.split(',').map(str::trim) {
                let i: usize = part.parse().ok().filter(|i| (1..=12).contains(i)).ok_or_else(|| {
                    Failure::Input(format!(
                        "--points: `{part}` is not a reference point; use numbers 1 .. 12, comma separated"
                    ))
                })?;
                out.push(i);
            }
            Some((format!("points {list}"), out))
        }
        (None, None) => None,
    };
    let refs = reference_points(l, w);
    let Some((name, pts)) = selected else {
        if json {
            let v = serde_json::json!({
                "box": [l, w],
                "reference_points": refs,
                "configurations": CONFIGURATIONS.iter().map(|(n, p, why)| serde_json::json!({"name": n, "points": p, "note": why})).collect::<Vec<_>>(),
            });
            return Ok(format!(
                "{}\n",
                serde_json::to_string_pretty(&v).map_err(|e| Failure::Job(e.to_string()))?
            ));
        }
        let mut s = format!(
            "Reference points on the {:.3} x {:.3} m outline (gripper frame, mm):\n\n| point | side | x | y |\n|---|---|---|---|\n",
            l, w
        );
        for p in &refs {
            let side = ["+x", "+y", "-x", "-y"][p.side];
            s += &format!(
                "| p{} | {side} | {:.1} | {:.1} |\n",
                p.index,
                p.position[0] * 1e3,
                p.position[1] * 1e3
            );
        }
        s += "\n| configuration | points | note | planned time (s) |\n|---|---|---|---|\n";
        for (n, p, why) in CONFIGURATIONS {
            let plan = plan_actions(p, l, w, &ActionCosts::default());
            let list: Vec<String> = p.iter().map(|i| format!("p{i}")).collect();
            s += &format!(
                "| {n} | {} | {why} | {:.1} |\n",
                list.join(", "),
                plan.duration
            );
        }
        return Ok(s);
    };
    let plan = plan_actions(&pts, l, w, &ActionCosts::default());
    if json {
        return serde_json::to_string_pretty(&plan)
            .map(|s| format!("{s}\n"))
            .map_err(|e| Failure::Job(e.to_string()));
    }
    let mut s = format!(
        "{name}: {} actions, about {:.1} s\n",
        plan.actions.len(),
        plan.duration
    );
    for a in &plan.actions {
        s += &match a {
            Action::Rotate { angle } => format!("  rotate {:+.0} deg\n", angle.to_degrees()),
            Action::Move { distance } => format!("  move {:+.1} mm\n", distance * 1e3),
            Action::Collide { point } => format!("  collide at p{point}\n"),
        };
    }
    Ok(s)
}
