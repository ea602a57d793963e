//! The raw command line, as clap parses it: one struct per subcommand, in
//! pipeline order (scene → … → fly), each ending its help with an example.

use std::path::PathBuf;

use clap::{Args, Parser, Subcommand};

use scanplan::flight;
use scanplan::link::offboard::StreamEnd;
use scanplan::mavlink_out::Flavour;

#[derive(Parser)]
#[command(
    name = "scanplan",
    version,
    about = "Plan camera flights for 3D reconstruction and fly them over MAVLink"
)]
pub struct Cli {
    #[command(subcommand)]
    pub command: Command,
    /// More log output on stderr (-v info, -vv debug, -vvv trace).
    #[arg(short, long, action = clap::ArgAction::Count, global = true)]
    pub verbose: u8,
}

/// The subcommands, in the order the pipeline runs them (clap lists them so).
#[derive(Subcommand)]
pub enum Command {
    /// Scene stage: read the cloud, remove ground, cluster, pick the target, build keep-outs.
    #[command(after_help = "Example:\n  scanplan scene missions/builtin.toml --out out/builtin")]
    Scene(SceneArgs),
    /// Ground filter alone: writes ground.ply and non_ground.ply.
    #[command(after_help = "Example:\n  scanplan ground missions/builtin.toml --out out/builtin")]
    Ground(GroundArgs),
    /// Views stage: surface cells, candidate views, visibility (matrix A) and the set cover.
    #[command(after_help = "Example:\n  scanplan views missions/builtin.toml --method sip")]
    Views(ViewsArgs),
    /// Solve a set-cover instance (OR-Library format).
    #[command(
        after_help = "Example:\n  scanplan cover ../shared/data/setcover/scp41.txt --method lagrangian --time-limit 5"
    )]
    Cover(scanplan::cover::cli::CoverArgs),
    /// Plan: scene → views → cover → tour → SCvx trajectory → verification; writes
    /// trajectory.csv, plan.json and the MAVLink exports. When the SCvx plan
    /// cannot be used, the waypoint fallback through the same views is written
    /// instead if it passes the safety gate (exit 4); otherwise (or with
    /// --strict) exit 2 and only plan_refused.json, saying why and what to change.
    #[command(after_help = "Example:\n  scanplan plan missions/builtin.toml --out out/plan")]
    Plan(PlanArgs),
    /// Build the mission and setpoint stream and write .plan, .waypoints, CSV, GeoJSON, KML.
    #[command(
        after_help = "Example:\n  scanplan export --trajectory out/plan/trajectory.csv --flavour ardupilot --out out/flight"
    )]
    Export(ExportArgs),
    /// Plan MISSION, then fly it on the in-process emulator (or --connect) and
    /// compare the flight with the plan: tracking, captures, recomputed coverage
    /// (exit 3 when the flight misses the planned coverage by more than the margin).
    #[command(after_help = "Example:\n  scanplan dry-run missions/builtin.toml --mode offboard")]
    DryRun(DryRunCmdArgs),
    /// Upload the mission to a vehicle and verify it by download.
    #[command(
        after_help = "Example:\n  scanplan upload --trajectory out/plan/trajectory.csv --connect udpout:127.0.0.1:14540"
    )]
    Upload(UploadArgs),
    /// Upload, verify, arm and start the mission.
    #[command(
        after_help = "Example:\n  scanplan fly --plan missions/builtin.toml --connect udpout:127.0.0.1:14540 --watch"
    )]
    Fly(FlyArgs),
    /// Arm, take off and stream the trajectory as offboard setpoints.
    #[command(
        after_help = "Example:\n  scanplan stream --trajectory out/plan/trajectory.csv --connect udpout:127.0.0.1:14540 --at-end land"
    )]
    Stream(StreamArgs),
    /// Our plan against a survey, orbits and a structure scan on the same scene: table + plots + report.html.
    #[command(after_help = "Example:\n  scanplan compare missions/builtin.toml --fly")]
    Compare(CompareArgs),
    /// Photogrammetry check: render the images each plan takes (ours and the
    /// baselines of `compare`) and reconstruct them with COLMAP, free SfM and
    /// triangulation from the planned poses; completeness and accuracy
    /// against the target's points. Needs `colmap` (apt-get install colmap).
    #[command(
        after_help = "Example:\n  scanplan reconstruct-check missions/builtin.toml --plans ours,structure_scan"
    )]
    ReconstructCheck(ReconstructCheckArgs),
    /// Run the whole job on the built-in default scene and write its outputs.
    #[command(after_help = "Example:\n  scanplan demo --out out/demo --mode offboard")]
    Demo(DemoArgs),
    /// The vehicle's mission list: clear it, or choose the item it flies next.
    #[command(
        after_help = "Example:\n  scanplan mission clear --connect udpout:127.0.0.1:14540 --fence"
    )]
    Mission {
        #[command(subcommand)]
        action: MissionAction,
    },
    /// Print a shell completion script (bash, zsh, fish, elvish, powershell).
    #[command(
        after_help = "Example:\n  scanplan completions bash > ~/.local/share/bash-completion/completions/scanplan"
    )]
    Completions {
        /// The shell.
        shell: clap_complete::Shell,
    },
}

// `scanplan scene`.
#[derive(Args)]
pub struct SceneArgs {
    /// Mission file (TOML).
    pub mission: PathBuf,
    /// Output folder (default: the mission's output.dir).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Print the summary as JSON instead of text.
    #[arg(long)]
    pub json: bool,
}

// `scanplan ground`.
#[derive(Args)]
pub struct GroundArgs {
    /// Mission file (.toml) or point cloud file (default settings).
    pub input: PathBuf,
    /// Output folder (default: the mission's output.dir).
    #[arg(long)]
    pub out: Option<PathBuf>,
}

// `scanplan views`.
#[derive(Args)]
pub struct ViewsArgs {
    /// Mission file (TOML).
    pub mission: PathBuf,
    /// Output folder (default: the mission's output.dir); files go to DIR/views.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Set-cover method: greedy, sip, lagrangian or exact (default: views.method).
    #[arg(long)]
    pub method: Option<String>,
    /// Print the report as JSON instead of text.
    #[arg(long)]
    pub json: bool,
}

// `scanplan plan`.
#[derive(Args)]
pub struct PlanArgs {
    /// Mission file (TOML).
    pub mission: PathBuf,
    /// Output folder (default: the mission's output.dir + /plan).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Print plan.json to stdout instead of text.
    #[arg(long)]
    pub json: bool,
    /// Autopilot flavour of the exported mission.
    #[arg(long, default_value = "px4")]
    pub flavour: Flavour,
    /// SCvx nodes per view (N = max(trajectory.nodes, this · waypoints + 2); default 10).
    #[arg(long)]
    pub nodes_per_view: Option<usize>,
    /// Refuse (exit 2) when the SCvx trajectory cannot be used, instead of
    /// writing the waypoint fallback (exit 4).
    #[arg(long)]
    pub strict: bool,
}

// `scanplan export`.
#[derive(Args)]
pub struct ExportArgs {
    #[command(flatten)]
    pub source: FlightSource,
    /// Output folder.
    #[arg(long, default_value = "out/flight")]
    pub out: PathBuf,
}

// `scanplan dry-run`.
#[derive(Args)]
pub struct DryRunCmdArgs {
    /// Mission file (TOML).
    pub mission: PathBuf,
    /// Output folder (default: the mission's output.dir + /plan); the flight goes to DIR/dryrun.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Print one JSON object {plan, dry_run} instead of text.
    #[arg(long)]
    pub json: bool,
    /// How the plan is flown.
    #[command(flatten)]
    pub dry: DryRunArgs,
    /// Refuse (exit 2) when the SCvx trajectory cannot be used, instead of
    /// flying the waypoint fallback (exit 4).
    #[arg(long)]
    pub strict: bool,
}

// `scanplan upload`.
#[derive(Args)]
pub struct UploadArgs {
    #[command(flatten)]
    pub source: FlightSource,
    #[command(flatten)]
    pub link: LinkArgs,
}

// `scanplan fly`.
#[derive(Args)]
pub struct FlyArgs {
    #[command(flatten)]
    pub source: FlightSource,
    #[command(flatten)]
    pub link: LinkArgs,
    /// Then watch the flight until the last item is reached; leaving the mission mode or
    /// losing telemetry (3 s) is an error.
    #[arg(long)]
    pub watch: bool,
}

// `scanplan stream`.
#[derive(Args)]
pub struct StreamArgs {
    #[command(flatten)]
    pub source: FlightSource,
    #[command(flatten)]
    pub link: LinkArgs,
    /// Send SET_POSITION_TARGET_GLOBAL_INT (relative altitude) instead of _LOCAL_NED.
    #[arg(long)]
    pub global: bool,
    /// What the vehicle does when the stream ends (or Ctrl-C stops it).
    #[arg(long, value_enum, default_value = "hold")]
    pub at_end: StreamEnd,
}

// `scanplan compare`.
#[derive(Args)]
pub struct CompareArgs {
    /// Mission file (TOML).
    pub mission: PathBuf,
    /// Output folder (default: the mission's output.dir); files go to DIR/compare.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Print compare.json to stdout instead of the table.
    #[arg(long)]
    pub json: bool,
    /// Also fly every plan (ours and each baseline) on the in-process
    /// emulator and report the flown figures beside the modelled ones.
    #[arg(long)]
    pub fly: bool,
    /// With --fly: emulator speed-up (simulated seconds per wall second, 0.1..=100).
    #[arg(long, default_value_t = 10.0)]
    pub speedup: f64,
    /// With --fly: emulator personality (and mission flavour).
    #[arg(long, default_value = "px4")]
    pub personality: Flavour,
    /// With --fly: hold at each baseline image waypoint, s (QGC practice: 0).
    #[arg(long, default_value_t = 0.0)]
    pub baseline_hold_s: f64,
    /// With --fly: hold at each of our view waypoints, s (as the baselines: 0; the dry run holds 1 s).
    #[arg(long, default_value_t = 0.0)]
    pub ours_hold_s: f64,
}

// `scanplan reconstruct-check`.
#[derive(Args)]
pub struct ReconstructCheckArgs {
    /// Mission file (TOML).
    pub mission: PathBuf,
    /// Output folder (default: the mission's output.dir); files go to DIR/reconstruct/PLAN.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Plans to check, comma-separated: ours, survey, orbits, structure_scan (default: all).
    #[arg(long, value_delimiter = ',')]
    pub plans: Vec<String>,
    /// Rendered image width, pixels.
    #[arg(long, default_value_t = 1280)]
    pub width_px: u32,
    /// SIFT features per image at most.
    #[arg(long, default_value_t = 4096)]
    pub max_features: usize,
    /// Images each image is matched with (all pairs up to 40 images).
    #[arg(long, default_value_t = 20)]
    pub neighbours: usize,
    /// Print reconstruct.json to stdout instead of the table.
    #[arg(long)]
    pub json: bool,
}

// `scanplan demo`.
#[derive(Args)]
pub struct DemoArgs {
    /// Output folder.
    #[arg(long, default_value = "out/demo")]
    pub out: PathBuf,
    /// Print one JSON object {scene, views, plan, dry_run} instead of text.
    #[arg(long)]
    pub json: bool,
    /// How the plan is flown on the emulator.
    #[command(flatten)]
    pub dry: DryRunArgs,
}

/// What to fly: a trajectory CSV (`scanplan plan` writes one), a mission to
/// plan first, or (explicitly) a synthetic orbit about the origin.
#[derive(Args)]
pub struct FlightSource {
    /// Trajectory CSV written by `scanplan plan` (trajectory.csv).
    #[arg(long, conflicts_with_all = ["plan", "orbit"])]
    pub trajectory: Option<PathBuf>,
    /// Plan this mission first (scene → views → trajectory) and fly the result
    /// (the waypoint fallback when the SCvx plan cannot be used: exit 4).
    #[arg(long, conflicts_with_all = ["trajectory", "orbit"])]
    pub plan: Option<PathBuf>,
    /// With --plan: refuse (exit 2) instead of using the waypoint fallback.
    #[arg(long, requires = "plan")]
    pub strict: bool,
    /// Mission file whose [origin] is the frame origin when the trajectory CSV
    /// names none (default: the built-in mission's origin).
    #[arg(long)]
    pub mission: Option<PathBuf>,
    /// Synthetic orbit instead of a planned trajectory: radius_m,alt_m,duration_s,views.
    #[arg(long)]
    pub orbit: Option<String>,
    /// Autopilot flavour for export (upload uses the vehicle's own).
    #[arg(long, default_value = "px4")]
    pub flavour: Flavour,
    /// Largest distance between mission path and trajectory, m.
    #[arg(long, default_value_t = 0.5)]
    pub max_deviation_m: f64,
    /// End with LAND at the last waypoint instead of RTL.
    #[arg(long)]
    pub land: bool,
    /// Setpoint rate, Hz.
    #[arg(long, default_value_t = 50.0)]
    pub rate_hz: f64,
}

#[derive(Subcommand)]
pub enum MissionAction {
    /// Remove the mission (and with --fence, the fence) from the vehicle.
    #[command(
        after_help = "Example:\n  scanplan mission clear --connect udpout:127.0.0.1:14540 --fence"
    )]
    Clear {
        #[command(flatten)]
        link: LinkArgs,
        /// Clear the fence list too.
        #[arg(long)]
        fence: bool,
    },
    /// Make item SEQ the current one (the next the vehicle flies to).
    #[command(
        after_help = "Example:\n  scanplan mission set-current 3 --connect udpout:127.0.0.1:14540"
    )]
    SetCurrent {
        /// Mission item sequence number.
        seq: u16,
        #[command(flatten)]
        link: LinkArgs,
    },
}

#[derive(Args)]
pub struct LinkArgs {
    /// udpin:HOST:PORT, udpout:HOST:PORT, tcpout:HOST:PORT or serial:PORT:BAUD.
    #[arg(long)]
    pub connect: String,
    /// Only talk to this system id.
    #[arg(long)]
    pub sysid: Option<u8>,
    /// Seconds to wait for the vehicle's HEARTBEAT.
    #[arg(long, default_value_t = 10.0)]
    pub wait_s: f64,
    /// Sign every frame with this MAVLink 2 key (file: 32 raw bytes or 64 hex digits);
    /// unsigned vehicle frames are then dropped.
    #[arg(long)]
    pub signing_key: Option<PathBuf>,
    /// Signing link id of this connection.
    #[arg(long, default_value_t = 0)]
    pub signing_link_id: u8,
    /// Refuse an upload when the vehicle's home is farther than this from the
    /// plan's take-off point, m (horizontal).
    #[arg(long, default_value_t = flight::HOME_TOLERANCE_M)]
    pub home_tolerance_m: f64,
    /// Do not compare the vehicle's home with the plan's take-off point.
    #[arg(long)]
    pub no_home_check: bool,
}

/// How `demo` and `dry-run` fly the plan.
#[derive(Args, Debug, Clone)]
pub struct DryRunArgs {
    /// mission (upload, verify, fly in AUTO) or offboard (stream setpoints).
    #[arg(long, value_enum, default_value = "mission")]
    pub mode: DryMode,
    /// Emulator personality (ignored with --connect).
    #[arg(long, default_value = "px4")]
    pub personality: Flavour,
    /// Simulated seconds per wall second of the vehicle (default: 10 for the
    /// in-process emulator, 1 for a vehicle given with --connect).
    #[arg(long)]
    pub speedup: Option<f64>,
    /// Largest allowed coverage loss, fraction of the coverable cells.
    #[arg(long, default_value_t = 0.01)]
    pub coverage_margin: f64,
    /// Emulator seed.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Fly a vehicle already running at this address (e.g. udpout:127.0.0.1:14540)
    /// instead of the in-process emulator (give its speed-up with --speedup).
    #[arg(long)]
    pub connect: Option<String>,
}

#[derive(clap::ValueEnum, Clone, Copy, Debug)]
pub enum DryMode {
    Mission,
    Offboard,
}
