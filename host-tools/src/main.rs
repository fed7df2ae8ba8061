//! `toptrack`: offline tools for time-optimal path tracking.

use std::process::ExitCode;

use clap::{Parser, Subcommand};

/// Offline tools of toptrack: solve and benchmark TOPP-RA instances, robot dynamics.
#[derive(Parser)]
#[command(name = "toptrack", version, about, after_help = toptrack_tools::input::EXIT_CODES)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Time-parameterize an anchor instance (toppra-anchor-instance/1 JSON).
    #[command(after_help = toptrack_tools::input::EXIT_CODES)]
    Solve(toptrack_tools::solve::SolveArgs),
    /// Plan a table (.topt): TOPP-RA, nominal profile, robust controllable sets.
    #[command(after_help = toptrack_tools::input::EXIT_CODES)]
    Plan(toptrack_tools::plan::PlanArgs),
    /// Show a table's header, hashes and summary figures; plot its sets and torques.
    #[command(after_help = toptrack_tools::input::EXIT_CODES)]
    Inspect(toptrack_tools::inspect::InspectArgs),
    /// The wrench polytope of a suction-cup grasp (thesis Ch. 4): exact and approximated.
    #[command(after_help = toptrack_tools::input::EXIT_CODES)]
    Grasp(toptrack_tools::grasp::GraspArgs),
    /// The thesis's experiments reproduced in simulation (Ch. 4: pick-and-place with a cup).
    #[command(after_help = toptrack_tools::input::EXIT_CODES)]
    Experiment(toptrack_tools::experiment::ExperimentArgs),
    /// Benchmark the core on a directory of instances.
    #[command(after_help = toptrack_tools::input::EXIT_CODES)]
    Bench(toptrack_tools::bench::BenchArgs),
    /// Inverse/forward dynamics of a URDF robot at given samples.
    #[command(after_help = toptrack_tools::input::EXIT_CODES)]
    Rnea(toptrack_tools::rnea::RneaArgs),
    /// Closed-loop simulation of the tracking controllers (thesis §6.4).
    #[command(after_help = toptrack_tools::input::EXIT_CODES)]
    Simulate(toptrack_tools::simulate::SimulateArgs),
    /// The simulated robot as the runner's peer (iceoryx2), with fault injection.
    #[command(after_help = toptrack_tools::input::EXIT_CODES)]
    SimRobot(toptrack_tools::sim_robot::SimRobotArgs),
    /// The whole system on the built-in default: plan, sim-robot and runner processes.
    #[command(after_help = toptrack_tools::input::EXIT_CODES)]
    Demo(toptrack_tools::demo::DemoArgs),
    /// A client of a runner's motion service (`toptrack runner --serve`): send a motion,
    /// ask the state.
    #[command(after_help = toptrack_tools::input::EXIT_CODES)]
    Motion(toptrack_tools::motion::MotionArgs),
    /// The 1 kHz runner (the `toptrack-rt` command line), started by `toptrack demo`.
    #[command(hide = true)]
    Runner {
        /// `toptrack-rt`'s arguments.
        #[arg(trailing_var_arg = true, allow_hyphen_values = true)]
        args: Vec<String>,
    },
}

fn main() -> ExitCode {
    toptrack_rt::cpu::require();
    let result = match Cli::parse().command {
        Command::Solve(args) => toptrack_tools::solve::run(&args),
        Command::Plan(args) => toptrack_tools::plan::run(&args),
        Command::Inspect(args) => toptrack_tools::inspect::run(&args),
        Command::Grasp(args) => toptrack_tools::grasp::run(&args),
        Command::Experiment(args) => toptrack_tools::experiment::run(&args),
        Command::Bench(args) => toptrack_tools::bench::run(&args),
        Command::Rnea(args) => toptrack_tools::rnea::run(&args),
        Command::Simulate(args) => toptrack_tools::simulate::run(&args),
        Command::SimRobot(args) => toptrack_tools::sim_robot::run(&args),
        Command::Demo(args) => toptrack_tools::demo::run(&args),
        Command::Motion(args) => toptrack_tools::motion::run(&args),
        Command::Runner { args } => {
            return ExitCode::from(toptrack_rt::cli::main(args.into_iter()));
        }
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            // The whole chain of context: what failed, where, why.
            eprintln!("error: {e:#}");
            // 2 for bad input, 1 for a run that failed on its own terms (README, exit codes).
            ExitCode::from(toptrack_tools::input::exit_code(&e))
        }
    }
}
