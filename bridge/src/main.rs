//! `serocs`: the command-line entry point. Each subcommand lives in `cmd/<name>.rs`.

use std::process::ExitCode;

use clap::{Parser, Subcommand};
use serocs_bridge::config::ConfigError;

mod cmd;

/// serocs: safe and efficient human–robot collaboration (SERoCS) with human motion prediction.
#[derive(Debug, Parser)]
#[command(name = "serocs", version, about, long_about = None)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Train the offline models (linear regression and neural network) on a data set.
    Train(cmd::train::Args),
    /// Evaluate every predictor on held-out trials and write the Table I counterpart.
    PredictEval(cmd::predict_eval::Args),
    /// Run the whole system: controller link, human, predictor, cell, LCM, ROS 1, MCAP.
    Run(cmd::run::Args),
    /// Republish a recording (MCAP from `serocs run --record`) to ROS 1.
    Replay(cmd::replay::Args),
    /// Run the closed-loop study (Table II, Fig. 5) or its parameter sweep in simulation.
    Experiment(cmd::experiment::Args),
    /// Run the simulated FANUC controller (KAREL ros_relay + ros_state) on loopback.
    SimController(cmd::sim_controller::Args),
}

/// Exit code of a usage error: clap's own for a bad flag, and ours for a configuration that
/// does not validate (`--set`, `--config`), so scripts tell "you asked for something invalid"
/// (2) from "it failed while running" (1).
const USAGE_ERROR: u8 = 2;

fn main() -> ExitCode {
    // The terminal follows RUST_LOG; `/rosout` gets INFO and above whatever RUST_LOG says
    // (a lab's rqt_console is not the terminal), once `serocs run`'s node forwards it.
    {
        use tracing_subscriber::Layer as _;
        use tracing_subscriber::layer::SubscriberExt as _;
        use tracing_subscriber::util::SubscriberInitExt as _;
        let terminal = tracing_subscriber::fmt::layer()
            .with_writer(std::io::stderr)
            .with_filter(
                tracing_subscriber::EnvFilter::try_from_default_env()
                    .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("info")),
            );
        let rosout = serocs_bridge::ros1::rosout::RosoutLayer
            .with_filter(tracing_subscriber::filter::LevelFilter::INFO);
        tracing_subscriber::registry()
            .with(terminal)
            .with(rosout)
            .init();
    }
    // Bad numbers are refused here, while parsing (cmd::arg), with exit code 2.
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Train(args) => cmd::train::run(args),
        Command::PredictEval(args) => cmd::predict_eval::run(args),
        Command::Experiment(args) => cmd::experiment::run(args),
        Command::Run(args) => cmd::run::run(args),
        Command::Replay(args) => cmd::replay::run(args),
        Command::SimController(args) => cmd::sim_controller::run(args),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        // A configuration problem is the user's to fix: its message (every key, where it
        // was set), no backtrace.
        Err(e) if e.downcast_ref::<ConfigError>().is_some() => {
            eprintln!("Error: {e:#}");
            ExitCode::from(USAGE_ERROR)
        }
        Err(e) => {
            // What `fn main() -> anyhow::Result<()>` printed.
            eprintln!("Error: {e:?}");
            ExitCode::FAILURE
        }
    }
}
