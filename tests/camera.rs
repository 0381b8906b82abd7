//! The twin's depth camera and the box detection on its frames: a frame of a known scene gives
//! the known boxes within the sensor model's bounds.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use nalgebra::{Isometry3, Vector3};
use robots::DepthCamera;
use sim::Twin;
use sim::camera::{CameraMount, CameraProfile, TwinCamera};

/// The default cart cell with a camera fixed `height` m above the source pallet's top layer,
/// looking straight down, its image x along the world's -y; the source boxes' ground truth.
fn source_pallet_seen_from(
    height: f64,
    profile: CameraProfile,
    seed: u64,
) -> (Twin, Vec<sim::BoxState>) {
    let scenario = world::default_scenario().unwrap();
    let mut twin = Twin::build(&scenario).unwrap();
    let source: Vec<sim::BoxState> = twin
        .boxes()
        .into_iter()
        .filter(|b| b.name.starts_with("source"))
        .collect();
    let top = source
        .iter()
        .map(|b| b.world_from_box.translation.z + b.size.z / 2.0)
        .fold(f64::MIN, f64::max);
    let centre = source
        .iter()
        .map(|b| b.world_from_box.translation.vector)
        .sum::<Vector3<f64>>()
        / source.len() as f64;
    let world_from_camera = Isometry3::new(
        Vector3::new(centre.x, centre.y, top + height),
        Vector3::x() * std::f64::consts::PI,
    ) * nalgebra::UnitQuaternion::from_axis_angle(&Vector3::z_axis(), 0.3);
    twin.attach_camera(TwinCamera::new(
        profile,
        CameraMount::Fixed(world_from_camera),
        seed,
    ));
    (twin, source)
}

#[test]
fn a_frame_of_the_source_pallet_gives_its_top_boxes_within_the_noise() {
    for profile in [CameraProfile::D435, CameraProfile::OAK_D_PRO] {
        let (mut twin, source) = source_pallet_seen_from(0.8, profile, 3);
        let frame = twin.capture().unwrap();
        assert!(
            frame.fill() > 0.8,
            "{}: fill {}",
            profile.name,
            frame.fill()
        );
        let world_from_camera = twin.world_from_camera().unwrap();
        let size = source[0].size;
        let opts = control::DetectOptions {
            footprint: Some([size.x.max(size.y), size.x.min(size.y)]),
            ..Default::default()
        };
        let found = control::detect_boxes(&frame, &opts);
        // A frame read from a file has no pose: "up" from its normals finds the same faces.
        let mut unposed = frame.clone();
        unposed.base_from_camera = None;
        let blind = control::detect_boxes(&unposed, &opts);
        assert_eq!(blind.len(), found.len(), "{}", profile.name);
        for (a, b) in found.iter().zip(&blind) {
            let d = (a.camera_from_top.translation.vector - b.camera_from_top.translation.vector)
                .norm();
            assert!(
                d < 1e-3,
                "{}: {d} m between the posed and unposed detections",
                profile.name
            );
        }
        let top = source
            .iter()
            .map(|b| b.world_from_box.translation.z)
            .fold(f64::MIN, f64::max);
        let top_layer: Vec<_> = source
            .iter()
            .filter(|b| (b.world_from_box.translation.z - top).abs() < 0.01)
            .collect();
        assert_eq!(found.len(), top_layer.len(), "{}: {found:?}", profile.name);
        for b in &top_layer {
            let truth = b.world_from_box * nalgebra::Translation3::new(0.0, 0.0, b.size.z / 2.0);
            let d = found
                .iter()
                .map(|f| world_from_camera * f.camera_from_top)
                .min_by(|x, y| {
                    let dx = (x.translation.vector - truth.translation.vector).norm();
                    let dy = (y.translation.vector - truth.translation.vector).norm();
                    dx.total_cmp(&dy)
                })
                .unwrap();
            let err = (d.translation.vector - truth.translation.vector).norm();
            // Yaw modulo the face's half turn.
            let yaw = |p: &Isometry3<f64>| {
                let x = p.rotation * Vector3::x();
                x.y.atan2(x.x)
            };
            let long = if b.size.x >= b.size.y {
                0.0
            } else {
                std::f64::consts::FRAC_PI_2
            };
            let mut dyaw = (yaw(&d) - yaw(&truth) - long).rem_euclid(std::f64::consts::PI);
            if dyaw > std::f64::consts::FRAC_PI_2 {
                dyaw -= std::f64::consts::PI;
            }
            eprintln!(
                "{}: {}: {:.2} mm, yaw {:+.2} deg",
                profile.name,
                b.name,
                err * 1e3,
                dyaw.to_degrees()
            );
            // 0.8 m away the depth noise is 2-3 mm RMS; the face's outline is found to a
            // pixel or two (1.5 mm each) after the mixed-pixel band.
            assert!(
                err < 0.008,
                "{}: {} found {:.1} mm off",
                profile.name,
                b.name,
                err * 1e3
            );
            assert!(
                dyaw.abs() < 2f64.to_radians(),
                "{}: {} yaw {dyaw}",
                profile.name,
                b.name
            );
        }
    }
}

#[test]
fn a_frame_with_no_box_in_view_gives_none() {
    let (mut twin, _) = source_pallet_seen_from(0.8, CameraProfile::D435, 1);
    // Look at the sky: nothing in range.
    twin.attach_camera(TwinCamera::new(
        CameraProfile::D435,
        CameraMount::Fixed(Isometry3::translation(0.0, 0.0, 3.0)),
        1,
    ));
    let frame = twin.capture().unwrap();
    assert!(control::detect_boxes(&frame, &control::DetectOptions::default()).is_empty());
}

fn palletwin(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_palletwin"))
        .args(args)
        .output()
        .unwrap()
}

fn scratch(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("palletwin-camera-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// `run --capture` writes the frame a twin built in-process captures; `detect` on the files
/// finds what the same code finds in-process (the frame without its pose, as a file has it).
#[test]
fn a_captured_frame_round_trips_through_png_to_the_same_detections() {
    let dir = scratch("capture");
    let d = dir.to_str().unwrap();
    let o = palletwin(&["run", "--capture", d, "--max-time", "0.01"]);
    assert!(
        dir.join("frame_0000.png").exists(),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    let o = palletwin(&[
        "detect",
        "--depth",
        &format!("{d}/frame_0000.png"),
        "--intrinsics",
        &format!("{d}/intrinsics.json"),
        "--footprint",
        "0.315,0.23",
        "--json",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let cli: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();

    let scenario = world::default_scenario().unwrap();
    let mut twin = Twin::build(&scenario).unwrap();
    twin.attach_camera(TwinCamera::new(
        CameraProfile::D435,
        CameraMount::gripper_default(),
        scenario.seed,
    ));
    let mut frame = twin.capture().unwrap();
    frame.base_from_camera = None;
    let found = control::detect_boxes(
        &frame,
        &control::DetectOptions {
            footprint: Some([0.315, 0.23]),
            ..Default::default()
        },
    );
    assert!(!found.is_empty(), "the home view sees a source box");
    let boxes = cli["boxes"].as_array().unwrap();
    assert_eq!(boxes.len(), found.len());
    for (c, f) in boxes.iter().zip(&found) {
        let p: Vec<f64> = serde_json::from_value(c["position"].clone()).unwrap();
        let t = f.camera_from_top.translation.vector;
        assert!(
            (Vector3::new(p[0], p[1], p[2]) - t).norm() < 1e-9,
            "{c} against {t:?}"
        );
    }
    let _ = std::fs::remove_dir_all(&dir);
}

fn write_png(
    path: &Path,
    w: u32,
    h: u32,
    color: png::ColorType,
    depth: png::BitDepth,
    data: &[u8],
) {
    let f = std::fs::File::create(path).unwrap();
    let mut e = png::Encoder::new(f, w, h);
    e.set_color(color);
    e.set_depth(depth);
    e.write_header().unwrap().write_image_data(data).unwrap();
}

#[test]
fn bad_frames_are_refused_with_the_file_and_the_fault() {
    let dir = scratch("bad");
    let intr = |name: &str, text: &str| {
        let p = dir.join(name);
        std::fs::write(&p, text).unwrap();
        p
    };
    let good = intr(
        "good.json",
        r#"{"width":4,"height":3,"fx":3.0,"fy":3.0,"ppx":1.5,"ppy":1.0,"depth_scale":0.001}"#,
    );
    let negative = intr(
        "negative.json",
        r#"{"width":4,"height":3,"fx":-3.0,"fy":3.0,"ppx":1.5,"ppy":1.0,"depth_scale":0.001}"#,
    );
    let rgb = dir.join("rgb.png");
    write_png(
        &rgb,
        4,
        3,
        png::ColorType::Rgb,
        png::BitDepth::Eight,
        &[7u8; 36],
    );
    let small = dir.join("small.png");
    write_png(
        &small,
        2,
        2,
        png::ColorType::Grayscale,
        png::BitDepth::Sixteen,
        &[1u8; 8],
    );
    let empty = dir.join("empty.png");
    write_png(
        &empty,
        4,
        3,
        png::ColorType::Grayscale,
        png::BitDepth::Sixteen,
        &[0u8; 24],
    );
    let flat = dir.join("flat.png");
    let mm: Vec<u8> = (0..12).flat_map(|_| 1000u16.to_be_bytes()).collect();
    write_png(
        &flat,
        4,
        3,
        png::ColorType::Grayscale,
        png::BitDepth::Sixteen,
        &mm,
    );
    let s = |p: &Path| p.to_str().unwrap().to_string();
    for (depth, intrinsics, says) in [
        (&rgb, &good, "16-bit single-channel"),
        (&small, &good, "2 x 2 px"),
        (&flat, &negative, "fx = -3"),
        (&empty, &good, "empty frame"),
        (&good, &good, "not a PNG"),
    ] {
        let o = palletwin(&[
            "detect",
            "--depth",
            &s(depth),
            "--intrinsics",
            &s(intrinsics),
        ]);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{err}");
        assert!(err.contains(says) && err.lines().count() == 1, "{err}");
    }
    // A frame with no box: exit 0, no boxes.
    let o = palletwin(&[
        "detect",
        "--depth",
        &s(&flat),
        "--intrinsics",
        &s(&good),
        "--json",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert_eq!(String::from_utf8_lossy(&o.stdout).trim(), r#"{"boxes":[]}"#);
    let _ = std::fs::remove_dir_all(&dir);
}

/// The detection study: seeded (the same rows twice), and the faces it finds are found
/// within a few millimetres.
#[test]
fn the_detection_study_is_seeded_and_finds_the_faces_in_view() {
    let a = palletwin::detection::run(3, 5, || {}).unwrap();
    let b = palletwin::detection::run(3, 5, || {}).unwrap();
    let key = |s: &palletwin::detection::DetectionStudy| {
        s.rows
            .iter()
            .map(|r| (r.name.clone(), r.error_xy_mm.map(|e| (e * 1e6).round())))
            .collect::<Vec<_>>()
    };
    assert_eq!(key(&a), key(&b));
    assert!(a.rows.iter().any(|r| r.detected));
    assert!(
        a.rows
            .iter()
            .filter_map(|r| r.error_xy_mm)
            .all(|e| e < 10.0),
        "{:?}",
        a.rows
    );
}

/// The default cart cell in `mode`, its source load shifted by `shift` (m) from where the
/// layout puts it.
fn cart_in_mode(mode: Option<world::GraspOffsetMode>, shift: [f64; 2]) -> world::Scenario {
    let mut s = world::default_scenario().unwrap();
    s.grasp_offset = mode.map(|mode| world::GraspOffsetConfig::Mode { mode });
    for p in &mut s.pallets {
        if let Some(l) = p.load.as_mut() {
            l.offset = [l.offset[0] + shift[0], l.offset[1] + shift[1]];
        }
    }
    s
}

/// In the DET modes the controller picks where its camera sees the box, not where the layout
/// puts it: with the source load 2.5 cm from where the controller's layout has it, the pick is
/// still centred on the box; a controller that does not look grasps it off by the shift.
#[test]
fn the_det_modes_pick_where_the_camera_sees_the_box() {
    use palletwin::episode;
    let shift = [0.02, -0.015];
    for mode in [Some(world::GraspOffsetMode::EDet), None] {
        let layout = cart_in_mode(mode, [0.0, 0.0]);
        let cell = episode::Cell::new(&layout).unwrap();
        let mut twin = Twin::build(&cart_in_mode(mode, shift)).unwrap();
        let (mut controller, target) = episode::controller_for(&cell).unwrap();
        // Long enough for the Detection step and the seal, not the probe.
        let report = episode::run(&mut twin, &cell, &mut controller, &target, 20.0, None).unwrap();
        let [x, y, _] = report
            .grasp_offset_true
            .unwrap_or_else(|| panic!("{mode:?}: no seal in 20 s: {:?}", report.failure));
        let off = x.hypot(y);
        let looked = report.phases.iter().any(|(_, p)| p == "detection: Capture");
        if mode.is_some() {
            assert!(looked, "{:?}", report.phases);
            assert!(off < 0.002, "the pick is {:.1} mm off the box", off * 1e3);
            assert_eq!(
                report.grasp_offset_planned, None,
                "a DET offset is not drawn"
            );
        } else {
            assert!(!looked, "{:?}", report.phases);
            assert!(
                off > 0.02,
                "without the camera the pick is off by the shift: {off}"
            );
        }
    }
}

/// The cycle's Detection step is measured (Fig. 4.11): each box carries its share of the move
/// to the observation pose and the detection, and every box is placed; in a MAN mode no frame
/// is taken and Detection is not modelled (None).
#[test]
fn the_det_cycle_measures_its_detection_step_and_places_every_box() {
    use palletwin::episode;
    let points = control::contacts::configuration("M2").unwrap();
    for mode in [world::GraspOffsetMode::EDet, world::GraspOffsetMode::EMan] {
        let scenario = cart_in_mode(Some(mode), [0.0, 0.0]);
        let cell = episode::Cell::new(&scenario).unwrap();
        let mut twin = Twin::build(&scenario).unwrap();
        let (mut controller, targets) =
            episode::palletize_controller(&cell, points, [0.0066, 0.0061]).unwrap();
        let report = episode::run(
            &mut twin,
            &cell,
            &mut controller,
            &targets[0].0,
            400.0,
            None,
        )
        .unwrap();
        // A MAN-mode box with a large offset may be given up; its Detection is still None.
        let finished = match mode {
            world::GraspOffsetMode::EDet => 3,
            _ => 1,
        };
        assert!(
            report.cycle_timing.len() >= finished,
            "{mode}: {:?}",
            report.failure
        );
        for t in &report.cycle_timing {
            match mode {
                world::GraspOffsetMode::EDet => {
                    let d = t.detection_s.expect("the DET cycle takes a frame");
                    assert!(d > 0.2 && d < 10.0, "detection share {d} s");
                }
                _ => assert_eq!(t.detection_s, None),
            }
        }
        if mode == world::GraspOffsetMode::EDet {
            for p in episode::placements(&twin, &controller, &targets) {
                assert!(p.failure.is_none() && p.error_xy_m < 0.005, "{p:?}");
            }
        }
    }
}
