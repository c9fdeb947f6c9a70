//! The library behind the `fluxtrack` command: each subcommand's arguments and its `run`,
//! so that other front ends (the Python bindings' `fluxpy.track_folder`, Ray tasks) run
//! exactly what the command runs and write byte-identical outputs.
//!
//! Nothing here installs a signal handler: only the `fluxtrack` binary does (SIGINT,
//! SIGTERM, SIGHUP set [`io::INTERRUPTED`]). A library call is therefore not stopped by a
//! signal; a process killed during a call leaves at most hidden staging entries
//! (`.NAME.partial-<pid>`), which the next run into the same folder removes.

pub mod config;
pub mod demo;
pub mod error;
pub mod io;
pub mod motion;
pub mod overlap;
pub mod register;
pub mod synth;
pub mod track;
pub mod video;

use clap::Parser;

use crate::error::{CliError, Result};

/// Runs `f` inside a pool of `threads` workers (0 = rayon's default: one per core, or
/// RAYON_NUM_THREADS). Inside, not beside: the serial steps between the parallel ones
/// (post-processing, tracking, writing) then run on a worker, instead of on a main thread
/// that competes for the cores with workers still spinning after the last parallel step.
pub fn in_pool<R: Send>(threads: usize, f: impl FnOnce() -> Result<R> + Send) -> Result<R> {
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .map_err(|e| CliError::Threads {
            threads,
            message: e.to_string(),
        })?
        .install(f)
}

/// The arguments of `fluxtrack track` alone, for parsing an argument vector without the
/// subcommand (`["--ir", "ir/", "--out", "out/"]`).
#[derive(Parser, Debug)]
#[command(name = "fluxtrack track", no_binary_name = true)]
pub struct TrackCommand {
    /// The options of `fluxtrack track`.
    #[command(flatten)]
    pub args: track::TrackArgs,
}

/// Parses `argv` (the arguments after `fluxtrack track`) as the command does and runs the
/// command in a pool of `--threads` workers: same checks, same outputs, same summary.
///
/// A bad argument is a [`CliError::Usage`] holding clap's message.
pub fn track_argv<I, S>(argv: I) -> Result<track::TrackSummary>
where
    I: IntoIterator<Item = S>,
    S: Into<std::ffi::OsString> + Clone,
{
    let cmd =
        TrackCommand::try_parse_from(argv).map_err(|e| CliError::Usage(e.render().to_string()))?;
    in_pool(cmd.args.threads, || track::run(&cmd.args))
}
