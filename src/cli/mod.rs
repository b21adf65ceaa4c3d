//! The command line: one module per subcommand.

mod dataset;
mod depth;
mod drive;
mod eval;
mod eval_ahead;
mod eval_depth;
mod eval_drive;
mod eval_drive_frames;
mod eval_labelme;
mod eval_sequence;
mod healthcheck;
mod http;
mod loadtest;
mod map;
mod plan;
mod replay;
pub(crate) mod segment;
mod serve;
mod session_args;
mod sheets;
mod sim;
mod train;

use clap::{Parser, Subcommand};
use std::process::ExitCode;

/// groundnav: floor segmentation, depth, maps and LTL missions for small indoor robot cars.
#[derive(Debug, Parser)]
#[command(name = "groundnav", version, about, long_about = None)]
pub struct Cli {
    /// What to do.
    #[command(subcommand)]
    pub command: Command,
}

/// The subcommands.
#[derive(Debug, Subcommand)]
pub enum Command {
    /// Render simulated rooms: datasets with exact ground truth, or single views.
    #[command(subcommand)]
    Sim(sim::SimCommand),
    /// Run the perception and planning server (HTTP and WebSocket).
    Serve(serve::ServeArgs),
    /// Inspect datasets in the DATASET.md format.
    #[command(subcommand)]
    Dataset(dataset::DatasetCommand),
    /// Depth of a frame from a frame pair with a known camera move (Farneback flow).
    Depth(depth::DepthArgs),
    /// Build an occupancy map from a dataset folder of frames with poses.
    Map(map::MapArgs),
    /// Evaluate depth from frame pairs against a dataset's truth.
    EvalDepth(eval_depth::EvalDepthArgs),
    /// Closed-loop drives through many simulated rooms: each as `sim drive`, and the tally
    /// (rooms with every goal reached and no collision, collision events, map IoU).
    EvalDrive(eval_drive::EvalDriveArgs),
    /// Plan and track an LTL mission over named regions of a map.
    Plan(plan::PlanArgs),
    /// Floor masks of images (superpixels, SVM, KDE, geometry, GMM + graph cut).
    Segment(segment::SegmentArgs),
    /// Train the floor-segmentation models from DATASET.md scenes.
    Train(train::TrainArgs),
    /// Evaluate floor segmentation on a dataset (IoU, ablations, timings), or on real frames
    /// with LabelMe polygons (`--labelme DIR`: IoU, boundary F, free-row miss).
    Eval(eval::EvalArgs),
    /// The free space ahead on real frames in `free/` and `blocked/`: the free-space score per
    /// image, AUC and accuracy, a CSV, a summary and a contact sheet of the worst.
    EvalAhead(eval_ahead::EvalAheadArgs),
    /// One HTTP GET for container health checks: exit 0 on 200, else 1 with the reason.
    Healthcheck(healthcheck::HealthcheckArgs),
    /// Load on a local server: HTTP in a closed or open loop, or simulated cars over the
    /// stream; throughput, latency percentiles, share shed, commands.
    Loadtest(loadtest::LoadtestArgs),
    /// Replay an MCAP recording through today's pipeline; report how masks and commands
    /// differ from the recorded ones (exit 1 beyond the tolerance).
    Replay(replay::ReplayArgs),
}

/// Runs a parsed command line; the exit code says whether it succeeded.
pub fn run(cli: Cli) -> anyhow::Result<ExitCode> {
    match cli.command {
        Command::Sim(cmd) => sim::run(cmd),
        Command::Dataset(cmd) => dataset::run(cmd),
        Command::Serve(args) => serve::run(args),
        Command::Depth(args) => depth::run(args),
        Command::Map(args) => map::run(args),
        Command::EvalDepth(args) => eval_depth::run(args),
        Command::EvalDrive(args) => eval_drive::run(args),
        Command::Plan(args) => plan::run(args),
        Command::Segment(args) => segment::run(args),
        Command::Train(args) => train::run(args),
        Command::Eval(args) => eval::run(args),
        Command::EvalAhead(args) => eval_ahead::run(args),
        Command::Healthcheck(args) => healthcheck::run(args),
        Command::Loadtest(args) => loadtest::run(args),
        Command::Replay(args) => replay::run(args),
    }
}
