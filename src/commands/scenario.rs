//! `palletwin scenario check|show`, and the no-argument default run.

use std::path::Path;

use world::{CellConfig, Scenario, ScenarioFile, Scene};

use super::load_model;
use crate::Failure;
use std::fmt::Write as _;

/// Load, resolve and validate a scenario, including the robot model's joint limits.
pub fn load(path: &Path) -> Result<Scenario, Failure> {
    // The model is loaded inside the check so a bad file is reported before any other work.
    let mut model_error = None;
    let scenario = Scenario::load_with(path, |s| match load_model(s.robot.model) {
        Ok(model) => model.check_home(&s.robot.home()),
        Err(e) => {
            model_error = Some(e);
            Ok(())
        }
    })?;
    match model_error {
        Some(e) => Err(e),
        None => Ok(scenario),
    }
}

/// Whether the episode can start: on a cart cell the arm at its home clear of the cell, on a
/// rack cell a collision-free ready pose at the base's placement. Err names what touches what.
fn check_start(path: &Path, scenario: &Scenario) -> Result<String, Failure> {
    let model = load_model(scenario.robot.model)?;
    let gripper = robots::EndEffector::new(scenario.gripper.model, scenario.gripper.cup());
    let scene = Scene::build(scenario);
    let home = scenario.robot.home();
    let touching = |scene: &Scene| {
        plan::CollisionModel::new(&model, Some(&gripper), scene, 0.0)
            .collisions(&home)
            .iter()
            .map(|(a, b)| format!("{a} touches {b}"))
            .collect::<Vec<_>>()
    };
    match &scenario.cell {
        CellConfig::Cart(_) | CellConfig::Table(_) => {
            let pairs = touching(&scene);
            if !pairs.is_empty() {
                return Err(Failure::Input(format!(
                    "{}: field `robot.home`: the arm at its home is in collision ({}); fix: \
                     give a `home` clear of the cart, the pallets and the fixtures",
                    path.display(),
                    pairs.join(", ")
                )));
            }
            Ok("  start     the arm at its home is clear of the cell\n".into())
        }
        CellConfig::Rack(rack) => {
            let cell = plan::depal::DepalCell::for_scenario(
                scenario,
                &palletwin::episode::physical_depal_options(),
            )
            .map_err(|e| Failure::Input(format!("{}: {e}", path.display())))?;
            match cell.home() {
                Some(_) => Ok(format!(
                    "  start     the base drives from {:.1} m behind its placement; a \
                     collision-free ready pose exists there\n",
                    world::cell::PARKING_BACKOFF
                )),
                None => {
                    let pairs = touching(&scene);
                    Err(Failure::Input(format!(
                        "{}: field `cell.rack`: at the placement (h {} m, d {} m) no ready pose \
                         of the arm is collision-free{}; fix: change h, d or the mount",
                        path.display(),
                        rack.h,
                        rack.d,
                        if pairs.is_empty() {
                            String::new()
                        } else {
                            format!(" (at its home: {})", pairs.join(", "))
                        }
                    )))
                }
            }
        }
    }
}

/// `scenario check FILE`.
pub fn check(path: &Path) -> Result<String, Failure> {
    let mut out_text = String::new();
    let scenario = load(path)?;
    let start = check_start(path, &scenario)?;
    let _ = writeln!(out_text, "{}: ok", path.display());
    out_text.push_str(&start);
    out_text.push_str(&summary(&scenario));
    Ok(out_text)
}

/// `scenario show FILE [--resolved]`.
pub fn show(path: &Path, resolved: bool) -> Result<String, Failure> {
    let mut out_text = String::new();
    if resolved {
        out_text.push_str(&toml_text(load(path)?.to_toml())?);
    } else {
        let file = ScenarioFile::read(path)?;
        out_text.push_str(&toml_text(file.to_toml())?);
    }
    Ok(out_text)
}

fn toml_text(result: Result<String, toml::ser::Error>) -> Result<String, Failure> {
    result.map_err(|e| Failure::Job(format!("cannot write the scenario as TOML: {e}")))
}

/// A human summary of a resolved scenario.
pub fn summary(s: &Scenario) -> String {
    use std::fmt::Write;
    let scene = Scene::build(s);
    let mut out = String::new();
    let _ = writeln!(out, "  name      {}", s.name);
    let _ = writeln!(out, "  seed      {}", s.seed);
    let _ = writeln!(out, "  backend   {}", s.backend);
    let _ = writeln!(out, "  robot     {}", s.robot.model);
    let cup = s
        .gripper
        .cup()
        .map(|c| format!(" ({c})"))
        .unwrap_or_default();
    let _ = writeln!(out, "  gripper   {}{cup}", s.gripper.model);
    match &s.cell {
        CellConfig::Rack(r) => {
            let _ = writeln!(
                out,
                "  cell      rack, {} pallet ({} layers), mount {}, policy {}, h = {} m, d = {} m, y = {} m",
                r.pallet.as_str(),
                r.pallet.layers(),
                r.mount.as_str(),
                r.policy.as_str(),
                r.h,
                r.d,
                r.y()
            );
        }
        CellConfig::Cart(c) => {
            let _ = writeln!(out, "  cell      cart, mount {:?}", c.mount);
        }
        CellConfig::Table(t) => {
            let _ = writeln!(
                out,
                "  cell      table, {} static solids, {} loose boxes",
                t.obstacles.len(),
                t.boxes.len()
            );
        }
    }
    for p in &s.pallets {
        let n = scene.boxes.iter().filter(|b| b.pallet == p.name).count();
        let _ = writeln!(out, "  pallet    {}: {n} boxes", p.name);
    }
    for p in &s.pegs {
        let _ = writeln!(
            out,
            "  peg       {}: r = {} m, height {} m at {}",
            p.name,
            p.radius,
            p.height,
            xyz(p.pose.xyz)
        );
    }
    for d in &s.deposits {
        let _ = writeln!(
            out,
            "  deposit   {}: inner {:.4} x {:.4} m at {}",
            d.name,
            d.inner_size[0],
            d.inner_size[1],
            xyz(d.pose.xyz)
        );
    }
    let t = scene.world_from_robot_base.translation.vector;
    let (r, p, y) = scene.world_from_robot_base.rotation.euler_angles();
    let _ = writeln!(
        out,
        "  world_from_robot_base  xyz {:.4} {:.4} {:.4} m, rpy {:.1} {:.1} {:.1} deg",
        t.x,
        t.y,
        t.z,
        r.to_degrees(),
        p.to_degrees(),
        y.to_degrees()
    );
    let _ = writeln!(
        out,
        "  scene     {} static solids, {} boxes",
        scene.objects.len(),
        scene.boxes.len()
    );
    out
}

fn xyz(v: [f64; 3]) -> String {
    format!("({:.4}, {:.4}, {:.4}) m", v[0], v[1], v[2])
}
