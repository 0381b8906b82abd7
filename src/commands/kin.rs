//! `palletwin kin fk|ik`.

use nalgebra::{Isometry3, Quaternion, Translation3, UnitQuaternion};
use serde::Serialize;

use ::robots::IkOptions;

use super::{load_model, numbers, robot_id};
use crate::Failure;
use std::fmt::Write as _;

#[derive(Serialize)]
struct PoseJson {
    position: [f64; 3],
    quaternion_wxyz: [f64; 4],
}

fn pose_json(pose: &Isometry3<f64>) -> PoseJson {
    let q = pose.rotation.quaternion();
    // One hemisphere (w >= 0) so equal rotations print equal.
    let s = if q.w < 0.0 { -1.0 } else { 1.0 };
    PoseJson {
        position: pose.translation.vector.into(),
        quaternion_wxyz: [s * q.w, s * q.i, s * q.j, s * q.k],
    }
}

/// `kin fk`.
pub fn fk(robot: &str, joints: &str, deg: bool, json: bool) -> Result<String, Failure> {
    let mut out_text = String::new();
    let id = robot_id(robot)?;
    let unit = if deg { "deg" } else { "rad" };
    let mut q = numbers::<6>("--joints", joints, unit)?;
    if deg {
        q = q.map(f64::to_radians);
    }
    let model = load_model(id)?;
    let limits = model.chain.limits();
    if let Some(i) = (0..6).find(|&i| !limits[i].contains(q[i], 1e-9)) {
        let (lo, hi) = (limits[i].lower, limits[i].upper);
        let shown = |v: f64| if deg { v.to_degrees() } else { v };
        // Values in degrees given as radians are the usual slip: say so.
        let hint = if !deg && q.iter().any(|v| v.abs() > 2.0 * std::f64::consts::TAU) {
            "; these look like degrees: add --deg"
        } else {
            ""
        };
        return Err(Failure::Input(format!(
            "--joints: joint {} is {:.4} {unit}, outside {id}'s limits [{:.4}, {:.4}] {unit}{hint}",
            i + 1,
            shown(q[i]),
            shown(lo),
            shown(hi)
        )));
    }
    let pose = model.flange_pose(&q);
    let out = pose_json(&pose);
    if json {
        let _ = writeln!(
            out_text,
            "{}",
            serde_json::to_string(&out).map_err(|e| Failure::Job(e.to_string()))?
        );
    } else {
        let (r, p, y) = pose.rotation.euler_angles();
        let [x, yy, z] = out.position;
        let [qw, qx, qy, qz] = out.quaternion_wxyz;
        let _ = writeln!(out_text, "{id} base_link_from_tool0");
        let _ = writeln!(out_text, "  position (m)        {x:.6} {yy:.6} {z:.6}");
        let _ = writeln!(
            out_text,
            "  quaternion wxyz     {qw:.6} {qx:.6} {qy:.6} {qz:.6}"
        );
        let _ = writeln!(
            out_text,
            "  rpy (deg)           {:.4} {:.4} {:.4}",
            r.to_degrees(),
            p.to_degrees(),
            y.to_degrees()
        );
    }
    Ok(out_text)
}

/// `kin ik`.
pub fn ik(robot: &str, pose: &str, seed: u64, json: bool) -> Result<String, Failure> {
    let mut out_text = String::new();
    let id = robot_id(robot)?;
    let [x, y, z, qw, qx, qy, qz] = numbers::<7>("--pose", pose, "x,y,z in m, qw,qx,qy,qz")?;
    let quat = Quaternion::new(qw, qx, qy, qz);
    let norm = quat.norm();
    if (norm - 1.0).abs() > 1e-3 {
        return Err(Failure::Input(format!(
            "--pose: the quaternion has norm {norm:.6}; give a unit quaternion (w,x,y,z)"
        )));
    }
    let target = Isometry3::from_parts(
        Translation3::new(x, y, z),
        UnitQuaternion::from_quaternion(quat),
    );
    let model = load_model(id)?;
    let opts = IkOptions {
        seed,
        ..IkOptions::default()
    };
    let solutions = model.ik_all(&target, &opts);
    if json {
        #[derive(Serialize)]
        struct Out {
            solutions: Vec<[f64; 6]>,
        }
        let empty = solutions.is_empty();
        let text =
            serde_json::to_string(&Out { solutions }).map_err(|e| Failure::Job(e.to_string()))?;
        if empty {
            return Err(Failure::Report {
                document: format!("{text}\n"),
                message: format!("{id}: no solution within the joint limits (pose out of reach?)"),
            });
        }
        let _ = writeln!(out_text, "{text}");
    } else if solutions.is_empty() {
        return Err(Failure::Job(format!(
            "{id}: no solution within the joint limits (pose out of reach?)"
        )));
    } else {
        let _ = writeln!(
            out_text,
            "{id}: {} solution(s), joints in deg:",
            solutions.len()
        );
        for (k, s) in solutions.iter().enumerate() {
            let deg: Vec<String> = s
                .iter()
                .map(|v| format!("{:9.3}", v.to_degrees()))
                .collect();
            let _ = writeln!(out_text, "  {:>2}: {}", k + 1, deg.join(" "));
        }
    }
    Ok(out_text)
}
