//! `serocs`: the command-line entry point. Each subcommand lives in `cmd/<name>.rs`.

use clap::{Parser, Subcommand};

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

fn main() -> anyhow::Result<()> {
    tracing_subscriber::fmt()
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_default_env()
                .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("info")),
        )
        .with_writer(std::io::stderr)
        .init();
    let cli = Cli::parse();
    match cli.command {
        Command::Train(args) => cmd::train::run(args),
        Command::PredictEval(args) => cmd::predict_eval::run(args),
        Command::Experiment(args) => cmd::experiment::run(args),
        Command::Run(args) => cmd::run::run(args),
        Command::Replay(args) => cmd::replay::run(args),
        Command::SimController(args) => cmd::sim_controller::run(args),
    }
}
