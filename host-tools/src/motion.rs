//! `toptrack motion send|status`: the client of a runner's motion service (`toptrack-rt
//! --serve`, issue 19; protocol in `toptrack_rt::service`).
//!
//! `send --table T.topt` queues the table's motion and prints the runner's answer (accepted, or
//! refused and why); with `--wait` it waits for the motion's end and exits with the motion's
//! exit code (0 its path end, held; 1 cancelled; 3 a safety stop; 4 a fault), 2 when refused.
//! `cancel` stops the running motion along its path (exit 2 when none runs). `status` prints
//! the runner's state, the running or last motion and the queue.

use std::path::PathBuf;
use std::time::{Duration, Instant};

use anyhow::{Context, Result, bail};
use toptrack_rt::service::{self, MotionClient, MotionReply, op, reply};

use crate::input::{EndedRun, bad};

/// Arguments of `toptrack motion`.
#[derive(clap::Args, Debug, Clone)]
pub struct MotionArgs {
    /// What to ask.
    #[command(subcommand)]
    pub command: MotionCommand,
}

/// The requests.
#[derive(clap::Subcommand, Debug, Clone)]
pub enum MotionCommand {
    /// Queue a motion (a table planned for the runner's robot).
    Send {
        /// The table file.
        #[arg(long)]
        table: PathBuf,
        /// The runner's robot name (config `robot.name`: the service is `toptrack/<robot>/motion`).
        #[arg(long)]
        robot: String,
        /// The motion's id in the replies (default: the time in µs).
        #[arg(long)]
        id: Option<u64>,
        /// Wait for the motion's end; exit with its exit code.
        #[arg(long)]
        wait: bool,
        /// How long to wait for the runner's answers, in s (0.1..=3600).
        #[arg(long, default_value_t = 60.0)]
        timeout_s: f64,
    },
    /// Stop the running motion along its path (it ends held, exit code 1).
    Cancel {
        /// The runner's robot name.
        #[arg(long)]
        robot: String,
        /// How long to wait for the answer, in s (0.1..=3600).
        #[arg(long, default_value_t = 2.0)]
        timeout_s: f64,
    },
    /// The runner's state.
    Status {
        /// The runner's robot name.
        #[arg(long)]
        robot: String,
        /// How long to wait for the answer, in s (0.1..=3600).
        #[arg(long, default_value_t = 2.0)]
        timeout_s: f64,
    },
}

const TIMEOUT_S: core::ops::RangeInclusive<f64> = 0.1..=3600.0;

fn check_timeout(t: f64) -> Result<Duration> {
    if !TIMEOUT_S.contains(&t) {
        return Err(bad(format!(
            "--timeout-s: {t} is outside [{}, {}] s",
            TIMEOUT_S.start(),
            TIMEOUT_S.end()
        )));
    }
    Ok(Duration::from_secs_f64(t))
}

/// The next reply on `pending` within `deadline` (about motion `id`, when given: a reply meant
/// for a client that died before this one took over its port is skipped).
fn wait_reply(
    pending: &service::Pending,
    deadline: Instant,
    robot: &str,
    what: &str,
    id: Option<u64>,
) -> Result<MotionReply> {
    loop {
        if let Some(r) = service::next_reply(pending)? {
            if id.is_none_or(|id| id == r.id) {
                return Ok(r);
            }
            continue;
        }
        if Instant::now() >= deadline {
            bail!(
                "no answer from the runner on {} within the timeout ({what}): is `toptrack-rt \
                 --serve` running for robot `{robot}`?",
                service::motion_service(robot)
            );
        }
        std::thread::sleep(Duration::from_millis(1));
    }
}

fn describe(r: &MotionReply) -> String {
    let text = r.text();
    let state = service::state::name(r.state);
    match r.kind {
        reply::ACCEPTED if text.is_empty() => format!(
            "motion {}: accepted ({} queued; runner {state})",
            r.id, r.queued
        ),
        reply::ACCEPTED => format!("motion {}: accepted, {text} (runner {state})", r.id),
        reply::REFUSED => format!("motion {}: refused: {text}", r.id),
        reply::STARTED => format!("motion {}: started", r.id),
        reply::ENDED => format!(
            "motion {}: ended, exit code {} ({text}); s = {:.6}; runner {state}",
            r.id, r.code, r.s
        ),
        reply::STATUS => format!(
            "runner {state}; motion {} (s = {:.6}); {} queued",
            r.id, r.s, r.queued
        ),
        k => format!("motion {}: unknown reply kind {k}", r.id),
    }
}

/// Run `toptrack motion`.
pub fn run(args: &MotionArgs) -> Result<()> {
    match &args.command {
        MotionCommand::Send {
            table,
            robot,
            id,
            wait,
            timeout_s,
        } => {
            let timeout = check_timeout(*timeout_s)?;
            let bytes = crate::table_io::read_table(table)?;
            let id = id.unwrap_or_else(|| {
                std::time::SystemTime::now()
                    .duration_since(std::time::UNIX_EPOCH)
                    .map_or(1, |d| d.as_micros() as u64)
            });
            let client = MotionClient::open(robot)?;
            let pending = client.send(op::SUBMIT, id, &bytes)?;
            let deadline = Instant::now() + timeout;
            let first = wait_reply(&pending, deadline, robot, "accepted or refused", Some(id))?;
            println!("{}", describe(&first));
            if first.kind == reply::REFUSED {
                return Err(bad(format!("motion {id} refused: {}", first.text())));
            }
            if !wait {
                return Ok(());
            }
            loop {
                let r = wait_reply(&pending, deadline, robot, "the motion's end", Some(id))?;
                println!("{}", describe(&r));
                match r.kind {
                    reply::ENDED if r.code == 0 => return Ok(()),
                    reply::ENDED => {
                        return Err(anyhow::Error::new(EndedRun {
                            code: u8::try_from(r.code).unwrap_or(4),
                            message: format!("motion {id} ended: {}", r.text()),
                        }));
                    }
                    reply::REFUSED => {
                        return Err(bad(format!("motion {id} refused: {}", r.text())));
                    }
                    _ => {}
                }
            }
        }
        MotionCommand::Cancel { robot, timeout_s } => {
            let timeout = check_timeout(*timeout_s)?;
            let client = MotionClient::open(robot)?;
            let pending = client.send(op::CANCEL, 0, &[])?;
            let r = wait_reply(&pending, Instant::now() + timeout, robot, "cancel", None)?;
            println!("{}", describe(&r));
            if r.kind == reply::REFUSED {
                return Err(bad(format!("nothing to cancel: {}", r.text())));
            }
            Ok(())
        }
        MotionCommand::Status { robot, timeout_s } => {
            let timeout = check_timeout(*timeout_s)?;
            let client = MotionClient::open(robot)?;
            let pending = client.send(op::STATUS, 0, &[])?;
            let r = wait_reply(&pending, Instant::now() + timeout, robot, "status", None)
                .context("toptrack motion status")?;
            println!("{}", describe(&r));
            Ok(())
        }
    }
}
