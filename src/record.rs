//! The Rerun recorder: the only place that sees Rerun. It logs the static cell once, then per
//! tick the link frames and the boxes (one batched entity) when they moved, the vacuum, DI1,
//! the flange wrench and the joints as time series (a row per tick, sent as columns once a
//! second to a viewer and every 10 s into a file), the contacts (at 50 Hz, when they changed)
//! and the twin's events, on the timelines `tick` and `sim_time`. The
//! resolved scenario and the seed go into the recording, and the wall clock stays out of it so
//! the same scenario and seed give the same recording.

use std::path::Path;

use nalgebra::{Isometry3, Vector3};
use rerun::{
    Boxes3D, Capsules3D, Color, LineStrips3D, Points3D, Quaternion, RecordingStream,
    RecordingStreamBuilder, Scalars, SeriesLines, TextDocument, TextLog, TextLogLevel, Transform3D,
    ViewCoordinates,
};

use robots::{CollisionShape, Observation};
use sim::{Event, Twin};
use world::{Role, Shape};

use crate::episode::{EpisodeReport, Observer};

/// Records an episode to a file or a live viewer.
pub struct Recorder {
    rec: RecordingStream,
    events_logged: usize,
    /// Box poses and held flags as last logged: unchanged boxes are not logged again (the
    /// viewer shows the latest value), which keeps a 168-box recording affordable.
    last_boxes: Vec<([f32; 3], [f32; 4], bool)>,
    /// The joints as the arm was last logged, and as the last tick saw them.
    last_q: Option<robots::Joints>,
    prev_q: Option<robots::Joints>,
    /// `world_from_mobile_base` as last logged (rack cells).
    last_base: Option<Isometry3<f64>>,
    /// The arm's capsules: chain frame, `frame_from_capsule` (base of the +z capsule), length,
    /// radius.
    capsules: Vec<(usize, Isometry3<f64>, f64, f64)>,
    /// The rows not yet sent.
    series: Series,
    /// Whether `world/held_box` shows a box (cleared when it is let go).
    held_logged: bool,
    /// Whether the last `world/boxes` log hid some box (taken or held): the next one sets
    /// every size again.
    hidden_logged: bool,
    /// The contact points as last logged: the same points are not logged again.
    last_contacts: Option<Vec<[f32; 3]>>,
    /// Ticks of signals kept before they are sent.
    flush_ticks: usize,
}

/// What is logged tick by tick (the signals every tick, the arm on the ticks it moved, the
/// held box while one is held), kept and sent as columns every [`SERIES_FLUSH_TICKS`] ticks
/// and at the end: the same rows as one `log` per tick and entity, at a fraction of the cost
/// (one chunk per entity and second instead of one per tick).
#[derive(Debug, Default)]
struct Series {
    ticks: Vec<i64>,
    sim_time: Vec<f64>,
    vacuum_kpa: Vec<f64>,
    part_present: Vec<f64>,
    force: Vec<f64>,
    torque: Vec<f64>,
    q: Vec<f64>,
    qd: Vec<f64>,
    /// The arm on the ticks it moved: their tick and time, every capsule's and the flange's
    /// world pose.
    arm_ticks: Vec<i64>,
    arm_times: Vec<f64>,
    link_translations: Vec<[f32; 3]>,
    link_quaternions: Vec<Quaternion>,
    flange_translations: Vec<[f32; 3]>,
    flange_quaternions: Vec<Quaternion>,
    /// The held box on the ticks one is held, and a row of size 0 on the tick it is let go.
    held_ticks: Vec<i64>,
    held_times: Vec<f64>,
    held_centres: Vec<[f32; 3]>,
    held_half_sizes: Vec<[f32; 3]>,
    held_quaternions: Vec<Quaternion>,
}

/// The arm's capsules are logged every this many ticks while it moves (100 Hz at 500 Hz
/// control): most of a tick's data by size, for a picture no viewer shows faster than 60 Hz.
const ARM_LOG_EVERY: u64 = 5;
/// Ticks of signals sent at once to a live viewer (1 s at 500 Hz: the plots lag by that).
const SERIES_FLUSH_TICKS: usize = 500;
/// Ticks of signals sent at once into a file (10 s at 500 Hz): nobody watches a file fill,
/// and every chunk costs the encoder a schema and the footer an entry, whatever its rows.
const FILE_SERIES_FLUSH_TICKS: usize = 5000;

impl Series {
    fn push(&mut self, tick: u64, sim_time: f64, vacuum_kpa: f64, obs: &Observation) {
        self.ticks.push(tick as i64);
        self.sim_time.push(sim_time);
        self.vacuum_kpa.push(vacuum_kpa);
        self.part_present
            .push(if obs.input(robots::io::DI_PART_PRESENT) {
                1.0
            } else {
                0.0
            });
        let (f, t) = (obs.wrench.force, obs.wrench.torque);
        self.force.extend([f.x, f.y, f.z]);
        self.torque.extend([t.x, t.y, t.z]);
        self.q.extend(obs.q);
        self.qd.extend(obs.qd);
    }

    /// Send what is kept, one column per signal, and start over.
    fn send(&mut self, rec: &RecordingStream) -> Result<(), rerun::RecordingStreamError> {
        let n = self.ticks.len();
        if n == 0 {
            return Ok(());
        }
        let columns = |ticks: &[i64], times: &[f64]| {
            [
                rerun::TimeColumn::new_sequence("tick", ticks.iter().copied()),
                rerun::TimeColumn::new_duration_secs("sim_time", times.iter().copied()),
            ]
        };
        let rows = self.arm_ticks.len();
        if let Some(per_row) = self.link_translations.len().checked_div(rows) {
            rec.send_columns(
                "world/robot/links",
                columns(&self.arm_ticks, &self.arm_times),
                Capsules3D::update_fields()
                    .with_translations(self.link_translations.iter().copied())
                    .with_quaternions(self.link_quaternions.iter().copied())
                    .columns(std::iter::repeat_n(per_row, rows))?,
            )?;
            rec.send_columns(
                "world/robot/flange",
                columns(&self.arm_ticks, &self.arm_times),
                Transform3D::update_fields()
                    .with_many_translation(self.flange_translations.iter().copied())
                    .with_many_quaternion(self.flange_quaternions.iter().copied())
                    .columns_of_unit_batches()?,
            )?;
        }
        if !self.held_ticks.is_empty() {
            rec.send_columns(
                "world/held_box",
                columns(&self.held_ticks, &self.held_times),
                Boxes3D::update_fields()
                    .with_centers(self.held_centres.iter().copied())
                    .with_half_sizes(self.held_half_sizes.iter().copied())
                    .with_quaternions(self.held_quaternions.iter().copied())
                    .columns_of_unit_batches()?,
            )?;
        }
        let signals: [(&str, &Vec<f64>, usize); 6] = [
            ("plots/vacuum_kpa", &self.vacuum_kpa, 1),
            ("plots/part_present", &self.part_present, 1),
            ("plots/force", &self.force, 3),
            ("plots/torque", &self.torque, 3),
            ("plots/joints/q", &self.q, robots::DOF),
            ("plots/joints/qd", &self.qd, robots::DOF),
        ];
        for (path, values, width) in signals {
            rec.send_columns(
                path,
                columns(&self.ticks, &self.sim_time),
                Scalars::update_fields()
                    .with_scalars(values.iter().copied())
                    .columns(std::iter::repeat_n(width, n))?,
            )?;
        }
        *self = Series::default();
        Ok(())
    }
}

/// A box counts as moved once it is this far from its logged pose (m; quaternion components),
/// and a contact point once it is this far from its logged place (m).
const BOX_LOG_TOLERANCE: f32 = 5e-4;

/// Whether every component of `a` is within [`BOX_LOG_TOLERANCE`] of `b`'s: nothing to log again.
fn unmoved(a: &[f32], b: &[f32]) -> bool {
    a.iter()
        .zip(b)
        .all(|(x, y)| (x - y).abs() <= BOX_LOG_TOLERANCE)
}
/// Contact points are logged every this many ticks (50 Hz at 500 Hz control).
const CONTACT_LOG_EVERY: u64 = 10;

/// The application id of every palletwin recording.
pub const APP_ID: &str = "palletwin";

fn quat(iso: &Isometry3<f64>) -> Quaternion {
    let q = iso.rotation.quaternion();
    Quaternion::from_xyzw([q.i as f32, q.j as f32, q.k as f32, q.w as f32])
}

fn v3(v: &Vector3<f64>) -> [f32; 3] {
    [v.x as f32, v.y as f32, v.z as f32]
}

fn err(e: impl std::fmt::Display) -> String {
    format!("rerun: {e}")
}

fn role_color(role: Role) -> Color {
    match role {
        Role::Rack => Color::from_rgb(150, 150, 160),
        Role::Pallet => Color::from_rgb(190, 150, 90),
        Role::MobileBase => Color::from_rgb(60, 90, 140),
        Role::Cart => Color::from_rgb(90, 90, 100),
        Role::Peg => Color::from_rgb(200, 200, 210),
        Role::DepositFixture => Color::from_rgb(80, 160, 80),
        Role::Obstacle => Color::from_rgb(150, 150, 160),
    }
}

impl Recorder {
    /// Record into `path` (an `.rrd` file).
    pub fn to_file(path: &Path, recording_id: &str) -> Result<Recorder, String> {
        let rec = RecordingStreamBuilder::new(APP_ID)
            .recording_id(recording_id)
            .save(path)
            .map_err(|e| format!("--record {}: {e}", path.display()))?;
        let mut recorder = Recorder::new(rec);
        recorder.flush_ticks = FILE_SERIES_FLUSH_TICKS;
        Ok(recorder)
    }

    /// Stream to a viewer: connect to one listening at `url`, or spawn `rerun` from PATH.
    pub fn live(url: Option<&str>, recording_id: &str) -> Result<Recorder, String> {
        let builder = RecordingStreamBuilder::new(APP_ID).recording_id(recording_id);
        if let Some(u) = url {
            // A gRPC sink with nobody listening never lets the process exit (rerun issue #9909):
            // check that something accepts connections first.
            let addr = u
                .split("://")
                .nth(1)
                .and_then(|rest| rest.split('/').next())
                .unwrap_or("");
            let listening = std::net::ToSocketAddrs::to_socket_addrs(addr)
                .ok()
                .and_then(|mut a| a.next())
                .is_some_and(|a| {
                    std::net::TcpStream::connect_timeout(&a, std::time::Duration::from_secs(1))
                        .is_ok()
                });
            if !listening {
                return Err(format!(
                    "--viewer {u}: nothing listens at `{addr}`; start a viewer there first \
                     (`rerun --port PORT`), or give --viewer without a URL to spawn one"
                ));
            }
        }
        let rec = match url {
            Some(u) => builder.connect_grpc_opts(u.to_string()),
            None => builder.spawn(),
        }
        .map_err(|e| {
            format!("--viewer: {e} (install the viewer with `pip install rerun-sdk==0.36.3`)")
        })?;
        Ok(Recorder::new(rec))
    }

    fn new(rec: RecordingStream) -> Recorder {
        // Reproducible recordings: no wall-clock timeline.
        rec.set_log_time_enabled(false);
        Recorder {
            rec,
            events_logged: 0,
            last_boxes: Vec::new(),
            last_q: None,
            prev_q: None,
            last_base: None,
            capsules: Vec::new(),
            series: Series::default(),
            held_logged: false,
            hidden_logged: false,
            last_contacts: None,
            flush_ticks: SERIES_FLUSH_TICKS,
        }
    }

    fn log_static_scene(&self, twin: &Twin) -> Result<(), rerun::RecordingStreamError> {
        let rec = &self.rec;
        rec.log_static("world", &ViewCoordinates::RIGHT_HAND_Z_UP())?;
        let scenario = twin.scenario();
        let toml = scenario.to_toml().unwrap_or_default();
        rec.log_static("scenario", &TextDocument::new(toml))?;
        rec.send_property(
            "episode",
            &TextDocument::new(format!(
                "scenario = \"{}\"\nseed = {}\nrobot = \"{}\"",
                scenario.name, scenario.seed, scenario.robot.model
            )),
        )?;
        // Static solids, one batched entity per role.
        for role in [
            Role::Rack,
            Role::Pallet,
            Role::MobileBase,
            Role::Cart,
            Role::DepositFixture,
            Role::Obstacle,
        ] {
            // A mobile base that drives is logged in its own frame (below).
            if role == Role::MobileBase && twin.world_from_mobile_base().is_some() {
                continue;
            }
            let parts: Vec<_> = twin
                .scene()
                .objects
                .iter()
                .filter(|o| o.role == role)
                .filter_map(|o| match o.shape {
                    Shape::Cuboid { half_extents } => Some((o.world_from_object, half_extents)),
                    Shape::Cylinder { .. } => None,
                })
                .collect();
            if parts.is_empty() {
                continue;
            }
            let name = format!("{role:?}").to_lowercase();
            rec.log_static(
                format!("world/cell/{name}"),
                &Boxes3D::from_centers_and_half_sizes(
                    parts.iter().map(|(p, _)| v3(&p.translation.vector)),
                    parts.iter().map(|(_, h)| v3(h)),
                )
                .with_quaternions(parts.iter().map(|(p, _)| quat(p)))
                .with_colors([role_color(role)])
                .with_fill_mode(rerun::FillMode::Solid),
            )?;
        }
        for o in twin.scene().objects.iter().filter(|o| o.role == Role::Peg) {
            if let Shape::Cylinder {
                radius,
                half_height,
            } = o.shape
            {
                let bottom = o.world_from_object * Isometry3::translation(0.0, 0.0, -half_height);
                rec.log_static(
                    format!("world/cell/{}", o.name),
                    &Capsules3D::from_lengths_and_radii(
                        [(2.0 * half_height) as f32],
                        [radius as f32],
                    )
                    .with_translations([v3(&bottom.translation.vector)])
                    .with_colors([role_color(Role::Peg)]),
                )?;
            }
        }
        let base_parts = twin.mobile_base_parts();
        if !base_parts.is_empty() {
            rec.log_static(
                "world/mobile_base/parts",
                &Boxes3D::from_centers_and_half_sizes(
                    base_parts.iter().map(|(p, _)| v3(&p.translation.vector)),
                    base_parts.iter().map(|(_, h)| v3(h)),
                )
                .with_quaternions(base_parts.iter().map(|(p, _)| quat(p)))
                .with_colors([role_color(Role::MobileBase)])
                .with_fill_mode(rerun::FillMode::Solid),
            )?;
        }
        // Robot links: every capsule in one entity, sizes static, poses per tick (world frame).
        rec.log_static(
            "world/robot/links",
            &Capsules3D::update_fields()
                .with_lengths(self.capsules.iter().map(|c| c.2 as f32))
                .with_radii(self.capsules.iter().map(|c| c.3 as f32))
                .with_colors([Color::from_rgb(120, 170, 220)]),
        )?;
        // Only the fill mode is static: static half sizes would hide the per-tick ones that
        // take delivered and held boxes out of the batch (static data shadows temporal data
        // of the same component).
        rec.log_static(
            "world/boxes",
            &Boxes3D::update_fields().with_fill_mode(rerun::FillMode::Solid),
        )?;
        rec.log_static(
            "world/held_box",
            &Boxes3D::update_fields()
                .with_fill_mode(rerun::FillMode::Solid)
                .with_colors([Color::from_rgb(240, 200, 60)]),
        )?;
        let g = twin.gripper();
        rec.log_static(
            "world/robot/flange/gripper",
            &Boxes3D::from_centers_and_half_sizes(
                g.parts
                    .iter()
                    .map(|p| v3(&p.flange_from_part.translation.vector)),
                g.parts.iter().map(|p| v3(&(p.size / 2.0))),
            )
            .with_colors([Color::from_rgb(220, 120, 40)]),
        )?;
        rec.log_static(
            "world/robot/flange/cups",
            &Points3D::new(
                g.cups
                    .iter()
                    .map(|c| v3(&c.flange_from_cup.translation.vector)),
            )
            .with_radii(g.cups.iter().map(|c| (c.spec.diameter / 2.0) as f32)),
        )?;
        for (path, name, color) in [
            (
                "plots/vacuum_kpa",
                "vacuum (kPa)",
                Color::from_rgb(40, 120, 220),
            ),
            (
                "plots/part_present",
                "DI1 part present",
                Color::from_rgb(40, 180, 80),
            ),
        ] {
            rec.log_static(
                path,
                &SeriesLines::new().with_names([name]).with_colors([color]),
            )?;
        }
        let xyz = [
            Color::from_rgb(220, 60, 60),
            Color::from_rgb(60, 180, 60),
            Color::from_rgb(60, 60, 220),
        ];
        rec.log_static(
            "plots/force",
            &SeriesLines::new()
                .with_names(["Fx (N)", "Fy (N)", "Fz (N)"])
                .with_colors(xyz),
        )?;
        rec.log_static(
            "plots/torque",
            &SeriesLines::new()
                .with_names(["Tx (N m)", "Ty (N m)", "Tz (N m)"])
                .with_colors(xyz),
        )?;
        for (path, unit) in [("plots/joints/q", "rad"), ("plots/joints/qd", "rad/s")] {
            let kind = if unit == "rad" { "q" } else { "qd" };
            rec.log_static(
                path,
                &SeriesLines::new().with_names((1..=6).map(|i| format!("{kind}{i} ({unit})"))),
            )?;
        }
        Ok(())
    }

    fn log_tick(
        &mut self,
        twin: &Twin,
        obs: &Observation,
        tick: u64,
    ) -> Result<(), rerun::RecordingStreamError> {
        let rec = &self.rec;
        rec.set_time_sequence("tick", tick as i64);
        rec.set_duration_secs("sim_time", twin.sim_time());
        let base = twin.world_from_mobile_base();
        let base_moved = base.is_some() && self.last_base != base;
        if let Some(b) = base
            && base_moved
        {
            self.last_base = base;
            rec.log(
                "world/mobile_base",
                &Transform3D::from_translation_rotation(v3(&b.translation.vector), quat(&b)),
            )?;
            // The arm rides on the base: its links move even with still joints.
            self.last_q = None;
        }
        // The arm's geometry at 100 Hz while it moves (the signals stay at every tick), and the
        // tick it comes to rest, so the viewer always ends on the pose it stopped in.
        let came_to_rest = self.prev_q == Some(obs.q) && !base_moved;
        let due = tick.is_multiple_of(ARM_LOG_EVERY) || came_to_rest;
        self.prev_q = Some(obs.q);
        if self.last_q != Some(obs.q) && due {
            self.last_q = Some(obs.q);
            let frames = twin.link_frames();
            if let Some(f) = frames.last() {
                let series = &mut self.series;
                series.arm_ticks.push(tick as i64);
                series.arm_times.push(twin.sim_time());
                for (k, frame_from_capsule, _, _) in &self.capsules {
                    let p = frames[*k] * frame_from_capsule;
                    series.link_translations.push(v3(&p.translation.vector));
                    series.link_quaternions.push(quat(&p));
                }
                series.flange_translations.push(v3(&f.translation.vector));
                series.flange_quaternions.push(quat(f));
            }
        }
        let boxes = twin.boxes();
        let now: Vec<([f32; 3], [f32; 4], bool)> = boxes
            .iter()
            .map(|b| {
                let q = b.world_from_box.rotation.quaternion();
                (
                    v3(&b.world_from_box.translation.vector),
                    [q.i as f32, q.j as f32, q.k as f32, q.w as f32],
                    b.held,
                )
            })
            .collect();
        // The held box is its own entity, logged every tick it is held: the batch of all
        // boxes only when one of the others moved (or was taken, picked or let go).
        let held = boxes.iter().position(|b| b.held);
        if held.is_some() || self.held_logged {
            let series = &mut self.series;
            series.held_ticks.push(tick as i64);
            series.held_times.push(twin.sim_time());
            let (c, q, half) = match held {
                Some(k) => (now[k].0, now[k].1, v3(&(boxes[k].size / 2.0))),
                // Let go: no box to draw.
                None => ([0.0; 3], [0.0, 0.0, 0.0, 1.0], [0.0; 3]),
            };
            series.held_centres.push(c);
            series.held_quaternions.push(Quaternion::from_xyzw(q));
            series.held_half_sizes.push(half);
        }
        self.held_logged = held.is_some();
        let taken = boxes.iter().filter(|b| b.taken).count();
        let moved = now.len() != self.last_boxes.len()
            || now
                .iter()
                .zip(&self.last_boxes)
                .any(|(a, b)| a.2 != b.2 || !(a.2 || unmoved(&a.0, &b.0) && unmoved(&a.1, &b.1)));
        if moved {
            // Sizes with the first batch and whenever a box is hidden or shown again: a
            // delivered box has left the world and a held one is drawn on its own, both drawn
            // here with no size.
            let hidden = taken > 0 || held.is_some();
            let with_sizes = hidden || self.hidden_logged || self.last_boxes.is_empty();
            self.hidden_logged = hidden;
            let sizes = boxes.iter().map(|b| {
                if b.taken || b.held {
                    [0.0; 3]
                } else {
                    v3(&(b.size / 2.0))
                }
            });
            let boxes3d = Boxes3D::update_fields().with_centers(now.iter().map(|b| b.0));
            let boxes3d = if with_sizes {
                boxes3d.with_half_sizes(sizes)
            } else {
                boxes3d
            };
            rec.log(
                "world/boxes",
                &boxes3d
                    .with_quaternions(now.iter().map(|b| Quaternion::from_xyzw(b.1)))
                    .with_colors(now.iter().map(|_| Color::from_rgb(170, 120, 70))),
            )?;
            self.last_boxes = now;
        }
        // The signals (the arm's measured joint positions and speeds as a UR reports them, the
        // vacuum, DI1, the wrench), sent as columns.
        self.series
            .push(tick, twin.sim_time(), twin.vacuum_pressure() / 1e3, obs);
        if self.series.ticks.len() >= self.flush_ticks {
            self.series.send(&self.rec)?;
        }
        let rec = &self.rec;
        if tick.is_multiple_of(CONTACT_LOG_EVERY) {
            let points: Vec<[f32; 3]> = twin.contacts().iter().map(|c| v3(&c.point)).collect();
            // Unchanged contacts (none, or boxes at rest) are not logged again: the viewer
            // shows the latest.
            let same = self.last_contacts.as_ref().is_some_and(|last| {
                last.len() == points.len() && last.iter().zip(&points).all(|(a, b)| unmoved(a, b))
            });
            if !same {
                rec.log(
                    "world/contacts",
                    &Points3D::new(points.iter().copied())
                        .with_radii([0.006f32])
                        .with_colors([Color::from_rgb(230, 30, 30)]),
                )?;
                self.last_contacts = Some(points);
            }
        }
        for e in &twin.events()[self.events_logged..] {
            let (level, text) = describe(e);
            rec.log("log/events", &TextLog::new(text).with_level(level))?;
        }
        self.events_logged = twin.events().len();
        Ok(())
    }

    /// Write everything out (the file sink flushes on drop too; this reports errors).
    /// Log a report (JSON) as the recording's `report` document.
    pub fn log_report(&mut self, json: &str) -> Result<(), String> {
        self.rec
            .log_static("report", &TextDocument::new(json.to_string()))
            .map_err(err)
    }

    /// Wait until everything logged is written.
    pub fn flush(&self) -> Result<(), String> {
        self.rec.flush_blocking().map_err(err)
    }
}

fn describe(e: &Event) -> (TextLogLevel, String) {
    match e {
        Event::Grasp {
            time, object, cups, ..
        } => (
            TextLogLevel::INFO.into(),
            format!("{time:.3} s: grasped {object} with {cups} cups"),
        ),
        Event::CupPeeled { time, object, cup } => (
            TextLogLevel::WARN.into(),
            format!("{time:.3} s: cup {cup} lost its hold on {object}"),
        ),
        Event::Detach {
            time,
            object,
            reason,
            ..
        } => (
            if reason == "released" {
                TextLogLevel::INFO.into()
            } else {
                TextLogLevel::ERROR.into()
            },
            format!("{time:.3} s: {object} left the gripper ({reason})"),
        ),
        Event::ProtectiveStop { time, what } => (
            TextLogLevel::ERROR.into(),
            format!("{time:.3} s: protective stop: {what}"),
        ),
        Event::FtZeroed { time } => (
            TextLogLevel::INFO.into(),
            format!("{time:.3} s: force-torque sensor zeroed"),
        ),
    }
}

impl Observer for Recorder {
    /// The camera (its pose and pinhole) under `world/camera`, the depth image under it, the
    /// frame's points in the world (every 4th pixel), the detected top faces as outlines.
    fn depth_frame(
        &mut self,
        frame: &robots::DepthFrame,
        world_from_camera: &Isometry3<f64>,
        detections: &[control::DetectedBox],
    ) -> Result<(), String> {
        let k = frame.intrinsics;
        let rec = &self.rec;
        rec.set_time_sequence("tick", 0);
        rec.set_duration_secs("sim_time", frame.time_ns as f64 * 1e-9);
        rec.log(
            "world/camera",
            &Transform3D::from_translation_rotation(
                v3(&world_from_camera.translation.vector),
                quat(world_from_camera),
            ),
        )
        .map_err(err)?;
        rec.log(
            "world/camera",
            &rerun::Pinhole::from_focal_length_and_resolution(
                [k.fx as f32, k.fy as f32],
                [k.width as f32, k.height as f32],
            )
            .with_principal_point([k.ppx as f32, k.ppy as f32]),
        )
        .map_err(err)?;
        let bytes: Vec<u8> = frame.depth.iter().flat_map(|d| d.to_le_bytes()).collect();
        rec.log(
            "world/camera/depth",
            &rerun::DepthImage::from_gray16(bytes, [k.width, k.height])
                .with_meter((1.0 / k.depth_scale) as f32),
        )
        .map_err(err)?;
        let mut points = Vec::new();
        for v in (0..k.height).step_by(4) {
            for u in (0..k.width).step_by(4) {
                if let Some(z) = frame.depth_m(u, v) {
                    let p = world_from_camera * k.deproject(f64::from(u), f64::from(v), z);
                    points.push(v3(&p.coords));
                }
            }
        }
        rec.log(
            "world/camera_points",
            &Points3D::new(points)
                .with_radii([0.002f32])
                .with_colors([Color::from_rgb(120, 200, 120)]),
        )
        .map_err(err)?;
        let outlines: Vec<Vec<[f32; 3]>> = detections
            .iter()
            .map(|d| {
                let pose = world_from_camera * d.camera_from_top;
                let (l, w) = (d.size[0] / 2.0, d.size[1] / 2.0);
                [(-l, -w), (l, -w), (l, w), (-l, w), (-l, -w)]
                    .iter()
                    .map(|(x, y)| v3(&(pose * nalgebra::Point3::new(*x, *y, 0.0)).coords))
                    .collect()
            })
            .collect();
        rec.log(
            "world/detections",
            &LineStrips3D::new(outlines).with_colors([Color::from_rgb(255, 80, 200)]),
        )
        .map_err(err)
    }

    fn plan(&mut self, path: &crate::episode::PlannedTcp) -> Result<(), String> {
        // One entity per kind of segment (`rack/27 transport` -> world/plan/transport): the
        // viewer shows the latest plan of each beside the executed arm.
        let kind = path.label.rsplit(' ').next().unwrap_or("path");
        self.rec
            .log(
                format!("world/plan/{kind}"),
                &LineStrips3D::new([path.points.iter().map(v3).collect::<Vec<_>>()])
                    .with_colors([Color::from_rgb(40, 200, 220)])
                    .with_labels([path.label.clone()]),
            )
            .map_err(err)
    }

    fn start(&mut self, twin: &Twin) -> Result<(), String> {
        self.capsules = arm_capsules(&twin.model().chain);
        self.log_static_scene(twin).map_err(err)?;
        let obs = robots::Robot::observe(twin);
        self.log_tick(twin, &obs, 0).map_err(err)
    }

    fn tick(&mut self, twin: &Twin, obs: &Observation, tick: u64) -> Result<(), String> {
        self.log_tick(twin, obs, tick).map_err(err)
    }

    fn finish(&mut self, _twin: &Twin, report: &EpisodeReport) -> Result<(), String> {
        self.series.send(&self.rec).map_err(err)?;
        let json = serde_json::to_string_pretty(&reproducible(report)).map_err(err)?;
        self.rec
            .log_static("report", &TextDocument::new(json))
            .map_err(err)?;
        self.flush()
    }
}

/// The arm's capsules: chain frame, `frame_from_capsule` (base of the +z capsule), length,
/// radius.
fn arm_capsules(chain: &robots::KinematicChain) -> Vec<(usize, Isometry3<f64>, f64, f64)> {
    chain
        .links
        .iter()
        .flat_map(|l| {
            l.collisions.iter().filter_map(move |c| match c.shape {
                CollisionShape::Capsule { radius, length } => Some((
                    l.frame,
                    l.frame_from_link
                        * c.link_from_shape
                        * Isometry3::translation(0.0, 0.0, -length / 2.0),
                    length,
                    radius,
                )),
                _ => None,
            })
        })
        .collect()
}

/// Log the arm's capsule poses (`world/robot/links`) given each chain frame's world pose.
fn log_links(
    rec: &RecordingStream,
    capsules: &[(usize, Isometry3<f64>, f64, f64)],
    world_from_frame: impl Fn(usize) -> Isometry3<f64>,
) -> Result<(), rerun::RecordingStreamError> {
    let poses: Vec<Isometry3<f64>> = capsules
        .iter()
        .map(|(k, frame_from_capsule, _, _)| world_from_frame(*k) * frame_from_capsule)
        .collect();
    rec.log(
        "world/robot/links",
        &Capsules3D::update_fields()
            .with_translations(poses.iter().map(|p| v3(&p.translation.vector)))
            .with_quaternions(poses.iter().map(quat)),
    )
}

/// Write a TAMP solution (thesis ch. 2) to `path`: the obstacles and regions, the objects where
/// each action leaves them, the arm along every path (timeline `step`, one state per 0.05 rad),
/// the TCP of every configuration of the tree, and the action names as a text log.
pub fn record_tamp(
    path: &Path,
    domain: &plan::tamp::Domain,
    result: &plan::tamp::TampResult,
) -> Result<(), String> {
    let p = &domain.problem;
    let rec = RecordingStreamBuilder::new(APP_ID)
        .recording_id(format!("tamp-{}", p.name))
        .save(path)
        .map_err(|e| format!("--record {}: {e}", path.display()))?;
    rec.set_log_time_enabled(false);
    let log = || -> Result<(), rerun::RecordingStreamError> {
        rec.log_static("world", &ViewCoordinates::RIGHT_HAND_Z_UP())?;
        rec.log_static(
            "world/obstacles",
            &Boxes3D::from_centers_and_half_sizes(
                p.obstacles
                    .iter()
                    .map(|o| v3(&o.world_from_box.translation.vector)),
                p.obstacles.iter().map(|o| v3(&(o.size / 2.0))),
            )
            .with_colors([Color::from_rgb(150, 150, 160)])
            .with_fill_mode(rerun::FillMode::Solid),
        )?;
        rec.log_static(
            "world/regions",
            &Boxes3D::from_centers_and_half_sizes(
                p.regions
                    .iter()
                    .map(|r| v3(&(r.center + Vector3::new(0.0, 0.0, 0.002)))),
                p.regions
                    .iter()
                    .map(|r| [r.size[0] as f32 / 2.0, r.size[1] as f32 / 2.0, 0.002]),
            )
            .with_labels(p.regions.iter().map(|r| r.name.clone()))
            .with_colors([Color::from_rgb(80, 160, 80)]),
        )?;
        let chain = &domain.robot.chain;
        let capsules = arm_capsules(chain);
        rec.log_static(
            "world/robot/links",
            &Capsules3D::update_fields()
                .with_lengths(capsules.iter().map(|c| c.2 as f32))
                .with_radii(capsules.iter().map(|c| c.3 as f32))
                .with_colors([Color::from_rgb(120, 170, 220)]),
        )?;
        let tcp = |q: &robots::Joints| {
            (p.world_from_base * chain.flange_pose(q) * domain.gripper.flange_from_tcp)
                .translation
                .vector
        };
        rec.log_static(
            "world/tree",
            &Points3D::new(result.tree.iter().map(|q| v3(&tcp(q))))
                .with_radii([0.003f32])
                .with_colors([Color::from_rgb(200, 200, 60)]),
        )?;
        let colors: Vec<Color> = p
            .objects
            .iter()
            .map(|o| match o.color.as_deref() {
                Some("red") => Color::from_rgb(210, 50, 50),
                Some("blue") => Color::from_rgb(50, 80, 210),
                _ => Color::from_rgb(200, 160, 90),
            })
            .collect();
        rec.log_static(
            "world/objects",
            &Boxes3D::update_fields()
                .with_half_sizes(p.objects.iter().map(|o| v3(&(o.size / 2.0))))
                .with_labels(p.objects.iter().map(|o| o.name.clone()))
                .with_colors(colors)
                .with_fill_mode(rerun::FillMode::Solid),
        )?;
        let mut step = 0i64;
        for solved in result.solution.iter().flatten() {
            rec.set_time_sequence("step", step);
            rec.log("log", &TextLog::new(solved.name.clone()))?;
            let held = solved.state.held.map(|(o, pick)| {
                let g = domain.actions[pick as usize].grasp;
                (o as usize, domain.flange_from_object(o as usize, g))
            });
            let path = plan::JointPath {
                waypoints: solved.path.clone(),
            };
            for q in path.interpolated(0.05) {
                rec.set_time_sequence("step", step);
                let frames = chain.frames(&q);
                log_links(&rec, &capsules, |k| {
                    p.world_from_base * frames.base_from_frame[k]
                })?;
                let world_from_flange = p.world_from_base * frames.base_from_flange;
                let objects: Vec<Isometry3<f64>> = (0..p.objects.len())
                    .map(|o| match held {
                        Some((h, flange_from_object)) if h == o => {
                            world_from_flange * flange_from_object
                        }
                        _ => domain.world_from_object(o, solved.state.at[o] as usize),
                    })
                    .collect();
                rec.log(
                    "world/objects",
                    &Boxes3D::update_fields()
                        .with_centers(objects.iter().map(|x| v3(&x.translation.vector)))
                        .with_quaternions(objects.iter().map(quat)),
                )?;
                step += 1;
            }
        }
        Ok(())
    };
    log().map_err(err)?;
    rec.flush_blocking().map_err(err)
}

/// The report without its wall-clock fields, for recordings that repeat bit for bit.
fn reproducible(report: &EpisodeReport) -> serde_json::Value {
    let mut v = serde_json::to_value(report).unwrap_or_default();
    if let Some(o) = v.as_object_mut() {
        o.remove("wall_time_s");
        o.remove("real_time_factor");
        // Planning times are wall-clock too.
        if let Some(boxes) = o.get_mut("boxes").and_then(|b| b.as_array_mut()) {
            for b in boxes.iter_mut().filter_map(|b| b.as_object_mut()) {
                b.remove("planning_time_s");
            }
        }
    }
    v
}
