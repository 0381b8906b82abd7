//! One module per command group.

pub mod bench;
pub mod calibrate;
pub mod contacts;
pub mod depal;
pub mod estimate;
pub mod kin;
pub mod robots;
pub mod run;
pub mod scenario;
pub mod serve;
pub mod study;
pub mod tamp;

use crate::Failure;
use world::RobotModelId;

/// Parse a robot id from the command line.
pub fn robot_id(s: &str) -> Result<RobotModelId, Failure> {
    s.parse()
        .map_err(|e: String| Failure::Input(format!("--robot: {e}")))
}

/// Load a model from the project's URDFs.
pub fn load_model(id: RobotModelId) -> Result<::robots::RobotModel, Failure> {
    ::robots::RobotModel::load(id).map_err(|e| Failure::Job(e.to_string()))
}

/// Parse `n` comma-separated finite numbers given to `flag`.
pub fn numbers<const N: usize>(flag: &str, s: &str, what: &str) -> Result<[f64; N], Failure> {
    let parts: Vec<&str> = s.split(',').map(str::trim).collect();
    if parts.len() != N {
        return Err(Failure::Input(format!(
            "{flag}: expected {N} comma-separated numbers ({what}), got {}",
            parts.len()
        )));
    }
    let mut out = [0.0; N];
    for (i, p) in parts.iter().enumerate() {
        out[i] = p
            .parse::<f64>()
            .ok()
            .filter(|v| v.is_finite())
            .ok_or_else(|| {
                Failure::Input(format!(
                    "{flag}: value {} `{p}` is not a finite number ({what})",
                    i + 1
                ))
            })?;
    }
    Ok(out)
}
