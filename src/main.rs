//! `palletwin`: the command line of the palletwin digital twin.
//!
//! Exit codes: 0 success, 1 the job ran and failed, 2 bad input (arguments, files).

use std::io::Write;
use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Parser, Subcommand};

mod commands;

/// Digital twin of collaborative robots that build and break down pallets.
///
/// With no command, runs the palletization cycle of the embedded default scenario
/// (scenarios/default.toml) and records it to recordings/default.rrd.
#[derive(Debug, Parser)]
#[command(
    name = "palletwin",
    version,
    about = "Digital twin of collaborative robots that build and break down pallets.\n\n\
             With no command: the palletization cycle of the embedded default scenario \
             (scenarios/default.toml, about 185 s simulated in about 7 s), recorded to \
             recordings/default.rrd (about 50 MB) under the working directory.",
    long_about = None
)]
struct Cli {
    #[command(subcommand)]
    command: Option<Command>,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// List the six cobot models: payload, reach, weight, degrees of freedom.
    Robots {
        /// Print JSON instead of a table.
        #[arg(long)]
        json: bool,
    },
    /// Forward and inverse kinematics of a model.
    Kin {
        #[command(subcommand)]
        command: KinCommand,
    },
    /// Run a headless episode on the physics twin and report it.
    Run {
        /// The scenario file (TOML); the embedded default when left out.
        scenario: Option<PathBuf>,
        /// Override the scenario's seed.
        #[arg(long)]
        seed: Option<u64>,
        /// Give up after this much simulated time (s) [default: 60, 400 with --contacts].
        #[arg(long, allow_hyphen_values = true)]
        max_time: Option<f64>,
        /// Write the JSON report here.
        #[arg(long)]
        report: Option<PathBuf>,
        /// Save a Rerun recording (.rrd) here.
        #[arg(long)]
        record: Option<PathBuf>,
        /// Stream live to a Rerun viewer: spawn `rerun` from PATH, or connect to URL
        /// (e.g. rerun+http://127.0.0.1:9876/proxy).
        #[arg(long, value_name = "URL", num_args = 0..=1, default_missing_value = "spawn")]
        viewer: Option<String>,
        /// Print the JSON report instead of a summary.
        #[arg(long)]
        json: bool,
        /// Touch the peg at a contact plan's points and estimate the grasp offset: a
        /// configuration M1 .. M24 or reference points `1,5,7` (see `palletwin contacts`).
        #[arg(long)]
        contacts: Option<String>,
        /// Run the palletization cycle (thesis §4.3.3): each source box picked, estimated at
        /// the peg with --contacts (default M8) and put on the destination pallet.
        #[arg(long)]
        palletize: bool,
        /// How the probe pushes the box onto the peg: `line` (the controller's straight line
        /// at 50 mm/s) or `force-mode` (UR force mode along the push, 60 N at up to 50 mm/s;
        /// the twin and a UR only, not the kinematic backend).
        #[arg(long, value_name = "HOW", default_value = "line")]
        push: String,
        /// Drive a UR (or `palletwin serve`) over RTDE instead of the twin in-process:
        /// rtde://HOST[:PORT] (default: the scenario's `backend`).
        #[arg(long, value_name = "URL")]
        robot: Option<String>,
        /// Rack cells: stop after the planner has extracted this many boxes (default: the
        /// whole pallet).
        #[arg(long, value_name = "N")]
        max_boxes: Option<usize>,
        /// TAMP problems (scenarios/tamp/): the planner whose plan is executed.
        #[arg(long, value_enum, default_value_t = commands::tamp::Planner::Protamp)]
        planner: commands::tamp::Planner,
        /// TAMP problems: the planner's wall-time limit (s).
        #[arg(long, default_value_t = 60.0, allow_hyphen_values = true)]
        plan_time: f64,
        /// TAMP problems: plan in the unlimited symbolic space (PROTAMP-RRT samples poses)
        /// instead of over the file's predefined poses.
        #[arg(long)]
        unlimited: bool,
        /// Write a frame of the scenario's camera (`[camera]`; the cart cell's D435 on the
        /// gripper by default) at the episode's start (from the home pose) to this folder:
        /// `frame_0000.png` (16-bit depth, mm), `intrinsics.json`, `frame_0000.json` (time,
        /// base_from_camera).
        #[arg(long, value_name = "DIR")]
        capture: Option<PathBuf>,
    },
    /// Detect boxes in a depth frame: a 16-bit PNG of depth in sensor units and its
    /// intrinsics (librealsense names); prints the boxes' top faces in the camera's optical
    /// frame (z forward, x right, y down).
    Detect {
        /// The depth image (16-bit single-channel PNG).
        #[arg(long)]
        depth: PathBuf,
        /// The intrinsics (JSON: width, height, fx, fy, ppx, ppy, depth_scale).
        #[arg(long)]
        intrinsics: PathBuf,
        /// The boxes' footprint L,W (m): only faces of that size (+-20 %) are boxes.
        #[arg(long, value_name = "L,W")]
        footprint: Option<String>,
        /// Print `{"boxes": [{"position", "quaternion_wxyz", "size", "residual_m"}]}`.
        #[arg(long)]
        json: bool,
    },
    /// Serve the twin as a virtual UR controller (RTDE 30004, dashboard 29999, script
    /// 30002/30003) paced to wall-clock time, until Ctrl-C or the dashboard's `shutdown`.
    Serve {
        /// The scenario file (TOML); the embedded default when left out.
        scenario: Option<PathBuf>,
        /// Override the scenario's seed.
        #[arg(long)]
        seed: Option<u64>,
        /// Address to listen on; anything but loopback exposes the twin to the network.
        #[arg(long, default_value = "127.0.0.1")]
        host: std::net::IpAddr,
        /// RTDE port (0: any free port). The dashboard and script ports default to the UR
        /// layout below it (P-5, P-2, P-1), so several servers can run side by side.
        #[arg(long, default_value_t = 30004)]
        rtde_port: u16,
        /// Dashboard port.
        #[arg(long)]
        dashboard_port: Option<u16>,
        /// Script ports, comma separated (secondary, real-time).
        #[arg(long, value_delimiter = ',')]
        script_ports: Option<Vec<u16>>,
        /// Write the ground truth (box poses, events, loop timing) here as JSON at shutdown.
        #[arg(long)]
        report: Option<PathBuf>,
        /// Run this many control cycles per period of wall-clock time (1: a real arm; more
        /// for tests against a client that keeps up).
        #[arg(long, default_value_t = 1.0)]
        speedup: f64,
        /// Record the served twin (ground truth) to this Rerun file (.rrd).
        #[arg(long)]
        record: Option<PathBuf>,
    },
    /// Estimate a held box's displacement from induced contacts (thesis §4.2.2).
    Estimate {
        /// JSON file: {"vertices":[[x,y]x4], "contacts":[[x,y],...], "regularization":[ex,ey,et]}
        /// in the gripper frame (m).
        #[arg(long)]
        input: PathBuf,
        /// Print `{"displacement":{"x","y","theta"},"determined":[..],"residual":..}`.
        #[arg(long)]
        json: bool,
    },
    /// Contact plans for the estimator: reference points p1-p12, configurations M1-M24, and
    /// the Move/Rotate/Collide sequence for one of them.
    Contacts {
        /// Plan this configuration (M1 .. M24).
        #[arg(long)]
        config: Option<String>,
        /// Plan these reference points (1 .. 12, comma separated).
        #[arg(long)]
        points: Option<String>,
        /// Print JSON.
        #[arg(long)]
        json: bool,
    },
    /// Measure the contact-detection offsets f_x, f_y in the twin (thesis §4.3.1).
    Calibrate {
        /// The scenario (a cart cell with a peg); the embedded default when left out.
        scenario: Option<PathBuf>,
        /// Print JSON.
        #[arg(long)]
        json: bool,
        /// Fit the grasp's bending stiffness instead: on the empty box's thesis f_x, f_y
        /// (6.5, 5.5 mm), then predict the heavy box's (thesis: 10.0, 8.5 mm) with nothing
        /// refitted.
        #[arg(long)]
        fit_compliance: bool,
    },
    /// Plan the extraction of one box in a depalletization cell (one motion query of the
    /// thesis' §1.3.2 pipeline: grasp, approach, retreat, transport to the base).
    Plan(commands::depal::PlanArgs),
    /// Task and motion planning (thesis ch. 2): `tamp solve PROBLEM`.
    Tamp {
        #[command(subcommand)]
        command: TampCommand,
    },
    /// Studies that reproduce the thesis' tables in the twin.
    Study {
        #[command(subcommand)]
        command: StudyCommand,
    },
    /// Benchmarks (release build): `bench twin` times the physics twin.
    Bench {
        #[command(subcommand)]
        command: BenchCommand,
    },
    /// Validate and print scenario files.
    Scenario {
        #[command(subcommand)]
        command: ScenarioCommand,
    },
}

#[derive(Debug, Subcommand)]
enum KinCommand {
    /// Flange pose (`tool0`, z out of the flange) in the robot's mounting frame (`base_link`).
    Fk {
        /// Robot id: ur10, ur10e, crx10ia, crx10ia_l, h2515, hc20dt.
        #[arg(long)]
        robot: String,
        /// Six joint positions, comma separated (rad; degrees with --deg).
        #[arg(long, allow_hyphen_values = true)]
        joints: String,
        /// Read --joints in degrees.
        #[arg(long)]
        deg: bool,
        /// Print `{"position":[x,y,z],"quaternion_wxyz":[w,x,y,z]}`.
        #[arg(long)]
        json: bool,
    },
    /// Every joint solution found for a flange pose in the mounting frame.
    Ik {
        /// Robot id: ur10, ur10e, crx10ia, crx10ia_l, h2515, hc20dt.
        #[arg(long)]
        robot: String,
        /// Flange pose x,y,z (m), qw,qx,qy,qz (unit quaternion).
        #[arg(long, allow_hyphen_values = true)]
        pose: String,
        /// Seed of the numeric solver's random restarts.
        #[arg(long, default_value_t = 0)]
        seed: u64,
        /// Print `{"solutions":[[q1..q6],...]}` (rad).
        #[arg(long)]
        json: bool,
    },
}

#[derive(Debug, Subcommand)]
enum TampCommand {
    /// Solve one problem file (scenarios/tamp/*.toml) and validate the solution.
    Solve(commands::tamp::SolveArgs),
}

#[derive(Debug, Subcommand)]
enum StudyCommand {
    /// Chapter 1: depalletization over the thesis grid (cobot, mount, policy, pallet, h, d) on
    /// every core; writes runs.csv, boxes.csv (every box of every run: where it stood, whether
    /// and how it came off, its failures), tables.md (Tables 1.2-1.5) and Figs. 1.10-1.14 to
    /// --out.
    Depal(commands::depal::DepalArgs),
    /// Chapter 2: the TAMP experiments (planner comparison, unlimited space, hyperparameter
    /// grids, scalability); writes runs.csv, tables.md and Figs. 2.10-2.15 to --out.
    Tamp(commands::tamp::StudyArgs),
    /// Merge the runs.csv of `study depal --shard` runs into one, with its tables and figures.
    Merge(commands::depal::MergeArgs),
    /// Tables 4.1 and 4.2: in-hand estimation per contact configuration and execution mode.
    Estimation {
        /// Trials per configuration and mode.
        #[arg(long, default_value_t = 10)]
        trials: usize,
        /// Configurations, comma separated (default: M1 .. M24).
        #[arg(long)]
        configs: Option<String>,
        /// Write the Markdown tables here.
        #[arg(long)]
        out: Option<PathBuf>,
        /// Plot residual error against the number of contacts per mode to this PNG
        /// [default with --out: beside it, extension .png].
        #[arg(long, value_name = "FILE.png")]
        plot: Option<PathBuf>,
        /// Write the contact data set to DIR/trials.jsonl, one JSON line per trial: contacts,
        /// the wrench around each, truth, estimate, errors (docs/contact-datasets.md).
        #[arg(long, value_name = "DIR")]
        export: Option<PathBuf>,
        /// With --export: leave the wrench windows out of trials.jsonl (about 1 kB a trial
        /// instead of 80 kB), keeping everything the tables and the plot are made of.
        #[arg(long, requires = "export")]
        no_wrench: bool,
        /// Only shard I of N (1 <= I <= N) of the trials, in the order configuration, mode,
        /// trial; needs --export, whose trials.jsonl --from merges. Left out inside a Slurm
        /// array task, the task's shard.
        #[arg(long, value_name = "I/N")]
        shard: Option<String>,
        /// Run nothing: the tables and plot of the trials in these trials.jsonl files (comma
        /// separated; the shards of one study).
        #[arg(long, value_delimiter = ',', value_name = "JSONL")]
        from: Vec<PathBuf>,
    },
    /// The eye-in-hand camera's box detection against ground truth: random source-pallet
    /// layouts from random reachable observation poses, D435 and OAK-D Pro; writes
    /// detections.csv and summary.md to --out.
    Detection {
        /// Frames per camera.
        #[arg(long, default_value_t = 1000)]
        frames: usize,
        /// Seed of the layouts, poses and sensor noise.
        #[arg(long, default_value_t = 1)]
        seed: u64,
        /// Output folder.
        #[arg(long, default_value = "docs/results/detection")]
        out: PathBuf,
    },
    /// Table 4.3: the palletization cycle for the bold configurations of Table 4.2, cycle and
    /// estimation time per box.
    Cycle {
        /// Configurations, comma separated (default: the eight of Table 4.3).
        #[arg(long)]
        configs: Option<String>,
        /// Write the Markdown table here.
        #[arg(long)]
        out: Option<PathBuf>,
        /// Plot the cycle split per configuration (Fig. 4.11, twin beside thesis) to this PNG
        /// [default with --out: beside it, extension .png].
        #[arg(long, value_name = "FILE.png")]
        plot: Option<PathBuf>,
        /// Only shard I of N (1 <= I <= N) of the configurations; needs --export, whose
        /// cycles.jsonl --from merges. Left out inside a Slurm array task, the task's shard.
        #[arg(long, value_name = "I/N")]
        shard: Option<String>,
        /// Write the cycles' rows to DIR/cycles.jsonl (and study.json).
        #[arg(long, value_name = "DIR")]
        export: Option<PathBuf>,
        /// Run nothing: the table of the rows in these cycles.jsonl files (comma separated).
        #[arg(long, value_delimiter = ',', value_name = "JSONL")]
        from: Vec<PathBuf>,
    },
}

#[derive(Debug, Subcommand)]
enum BenchCommand {
    /// Real-time factor of the twin, recording off and on.
    Twin {
        /// Runs of the default episode each way (it simulates 15 s in about a third of a
        /// second, too short for one run to say much): their median, min and max.
        #[arg(long, default_value_t = 5)]
        rounds: usize,
    },
    /// Planning time of the benchmark cell (UR10, HC, CP-centered, medium pallet, h 0.5 m,
    /// d 0.3 m, 112 boxes), edges checked by the rake and by certified bisection, alternately.
    Plan {
        /// Rounds of each.
        #[arg(long, default_value_t = 2)]
        rounds: usize,
    },
    /// The eye-in-hand depth camera: render, sensor model and box detection of one frame of
    /// the cart cell from the home pose, D435 and OAK-D Pro.
    Camera {
        /// Frames of each.
        #[arg(long, default_value_t = 50)]
        frames: usize,
    },
    /// The 168-box high rack (bench-high-pallet) with the arm parked: it stands, the front row
    /// of the top layer is taken away box by box, it stands again. Prints JSON (time per
    /// phase, settling depth); scripts/mujoco_side_by_side.py runs the same scene in MuJoCo.
    Settle {
        /// Seconds it stands before the first box goes.
        #[arg(long, default_value_t = 2.0)]
        settle: f64,
        /// Seconds between two boxes taken away.
        #[arg(long, default_value_t = 0.5)]
        interval: f64,
        /// Seconds it stands after the last box.
        #[arg(long, default_value_t = 2.0)]
        rest: f64,
        /// Every box a dynamic body: no freezing, no sleeping.
        #[arg(long)]
        no_sleep: bool,
        /// Write the scene and the schedule as JSON here (for another engine).
        #[arg(long)]
        scene_out: Option<std::path::PathBuf>,
    },
    /// Period jitter of the RTDE loop on loopback at 500 Hz and CPU use of `palletwin serve`.
    Rtde {
        /// Seconds of servoing to time.
        #[arg(long, default_value_t = 20.0)]
        seconds: f64,
    },
}

#[derive(Debug, Subcommand)]
enum ScenarioCommand {
    /// Validate a scenario and print a summary.
    Check {
        /// The scenario file (TOML).
        file: PathBuf,
    },
    /// Print a scenario as TOML.
    Show {
        /// The scenario file (TOML).
        file: PathBuf,
        /// Print the resolved form, every default filled in (it parses back to the same scenario).
        #[arg(long)]
        resolved: bool,
    },
}

/// A failure with the exit code it maps to.
#[derive(Debug)]
pub enum Failure {
    /// Bad input: arguments or files (exit 2).
    Input(String),
    /// The job itself failed (exit 1).
    Job(String),
    /// Bad input in a file (exit 2): the message, the file and the field when known.
    InputIn {
        /// What is wrong, with where and the fix.
        message: String,
        /// The file.
        file: String,
        /// The dotted field, when known.
        field: Option<String>,
    },
    /// The job ran and failed, with its result as a JSON document (exit 1): on stdout with
    /// `--json`, the message on stderr.
    Report {
        /// The command's JSON result.
        document: String,
        /// What failed, for stderr.
        message: String,
    },
}

impl From<world::ScenarioError> for Failure {
    fn from(e: world::ScenarioError) -> Failure {
        Failure::InputIn {
            message: e.to_string(),
            file: e.file().display().to_string(),
            field: e.field().map(str::to_string),
        }
    }
}

/// Whether the command line asks for JSON: then stdout carries exactly one JSON document,
/// failures included, and human text goes to stderr.
fn wants_json() -> bool {
    std::env::args_os().skip(1).any(|a| a == "--json")
}

/// The JSON document of a failure that has no result of its own: `outcome` (`error` for bad
/// input, `failed` for a failed job) and `error` with its `kind` and `message`.
fn error_document(kind: &str, message: &str) -> String {
    let outcome = if kind == "input" { "error" } else { "failed" };
    let v = serde_json::json!({
        "outcome": outcome,
        "error": { "kind": kind, "message": message },
    });
    format!("{v:#}\n")
}

/// Write `text` to stdout; a closed pipe (`palletwin robots | head`) is the reader's choice.
fn print_stdout(text: &str) -> Result<(), std::io::Error> {
    let mut stdout = std::io::stdout().lock();
    match stdout
        .write_all(text.as_bytes())
        .and_then(|()| stdout.flush())
    {
        Err(e) if e.kind() == std::io::ErrorKind::BrokenPipe => Ok(()),
        other => other,
    }
}

fn main() -> ExitCode {
    let json = wants_json();
    let cli = match Cli::try_parse() {
        Ok(cli) => cli,
        Err(e) => {
            use clap::error::ErrorKind;
            if json && !matches!(e.kind(), ErrorKind::DisplayHelp | ErrorKind::DisplayVersion) {
                let message = e.to_string();
                let first = message
                    .lines()
                    .next()
                    .unwrap_or("")
                    .trim_start_matches("error: ");
                let _ = print_stdout(&error_document("input", first));
                eprint!("{message}");
                return ExitCode::from(2);
            }
            e.exit();
        }
    };
    let result = match cli.command {
        None => commands::run::default_episode(),
        Some(Command::Robots { json }) => commands::robots::list(json),
        Some(Command::Kin { command }) => match command {
            KinCommand::Fk {
                robot,
                joints,
                deg,
                json,
            } => commands::kin::fk(&robot, &joints, deg, json),
            KinCommand::Ik {
                robot,
                pose,
                seed,
                json,
            } => commands::kin::ik(&robot, &pose, seed, json),
        },
        Some(Command::Run {
            scenario,
            seed,
            max_time,
            report,
            record,
            viewer,
            json,
            contacts,
            palletize,
            push,
            robot,
            max_boxes,
            planner,
            plan_time,
            unlimited,
            capture,
        }) => commands::run::run(&commands::run::RunArgs {
            scenario,
            seed,
            max_time,
            report,
            record,
            viewer: viewer.map(|v| if v == "spawn" { None } else { Some(v) }),
            json,
            contacts,
            palletize,
            push: Some(push),
            robot,
            max_boxes,
            planner,
            plan_time,
            unlimited,
            capture,
        }),
        Some(Command::Detect {
            depth,
            intrinsics,
            footprint,
            json,
        }) => commands::detect::run(&depth, &intrinsics, footprint.as_deref(), json),
        Some(Command::Serve {
            scenario,
            seed,
            host,
            rtde_port,
            dashboard_port,
            script_ports,
            report,
            speedup,
            record,
        }) => commands::serve::serve(&commands::serve::ServeArgs {
            scenario,
            seed,
            host,
            rtde_port,
            dashboard_port,
            script_ports,
            report,
            speedup,
            record,
        }),
        Some(Command::Estimate { input, json }) => commands::estimate::run(&input, json),
        Some(Command::Calibrate {
            scenario,
            json,
            fit_compliance,
        }) => commands::calibrate::run(scenario.as_deref(), json, fit_compliance),
        Some(Command::Contacts {
            config,
            points,
            json,
        }) => commands::contacts::run(config.as_deref(), points.as_deref(), json),
        Some(Command::Plan(args)) => commands::depal::plan(&args),
        Some(Command::Tamp { command }) => match command {
            TampCommand::Solve(args) => commands::tamp::solve_cmd(&args),
        },
        Some(Command::Study { command }) => match command {
            StudyCommand::Depal(args) => commands::depal::depal(&args),
            StudyCommand::Merge(args) => commands::depal::merge(&args),
            StudyCommand::Tamp(args) => commands::tamp::study_cmd(&args),
            StudyCommand::Estimation {
                trials,
                configs,
                out,
                plot,
                export,
                no_wrench,
                shard,
                from,
            } => commands::study::estimation(&commands::study::EstimationArgs {
                trials,
                configs,
                out,
                plot,
                export,
                no_wrench,
                shard,
                from,
            }),
            StudyCommand::Detection { frames, seed, out } => {
                commands::study::detection(frames, seed, &out)
            }
            StudyCommand::Cycle {
                configs,
                out,
                plot,
                shard,
                export,
                from,
            } => commands::study::cycle(&commands::study::CycleArgs {
                configs,
                out,
                plot,
                shard,
                export,
                from,
            }),
        },
        Some(Command::Bench { command }) => match command {
            BenchCommand::Twin { rounds } => commands::bench::twin(rounds),
            BenchCommand::Plan { rounds } => commands::bench::plan(rounds),
            BenchCommand::Rtde { seconds } => commands::bench::rtde(seconds),
            BenchCommand::Camera { frames } => commands::bench::camera(frames),
            BenchCommand::Settle {
                settle,
                interval,
                rest,
                no_sleep,
                scene_out,
            } => commands::bench::settle(&commands::bench::SettleOptions {
                settle_s: settle,
                removal_interval_s: interval,
                rest_s: rest,
                sleeping: !no_sleep,
                scene_out,
            }),
        },
        Some(Command::Scenario { command }) => match command {
            ScenarioCommand::Check { file } => commands::scenario::check(&file),
            ScenarioCommand::Show { file, resolved } => commands::scenario::show(&file, resolved),
        },
    };
    match result {
        Ok(text) => match print_stdout(&text) {
            Ok(()) => ExitCode::SUCCESS,
            Err(e) => {
                eprintln!("error: cannot write to stdout: {e}");
                ExitCode::from(1)
            }
        },
        Err(Failure::Input(msg)) => {
            if json {
                let _ = print_stdout(&error_document("input", &msg));
            }
            eprintln!("error: {msg}");
            ExitCode::from(2)
        }
        Err(Failure::InputIn {
            message,
            file,
            field,
        }) => {
            if json {
                let v = serde_json::json!({
                    "outcome": "error",
                    "error": { "kind": "input", "message": message, "file": file, "field": field },
                });
                let _ = print_stdout(&format!("{v:#}\n"));
            }
            eprintln!("error: {message}");
            ExitCode::from(2)
        }
        Err(Failure::Job(msg)) => {
            if json {
                let _ = print_stdout(&error_document("job", &msg));
            }
            eprintln!("error: {msg}");
            ExitCode::from(1)
        }
        Err(Failure::Report { document, message }) => {
            if json {
                let _ = print_stdout(&document);
            }
            eprintln!("error: {message}");
            ExitCode::from(1)
        }
    }
}
