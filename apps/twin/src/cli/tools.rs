//! The tools' options: `twin echo`, `twin record`, `twin replay` and `twin plot`.

use std::ffi::OsString;
use std::path::PathBuf;

use twin_bus::ZenohArgs;
/// `twin echo`: live messages on a key expression as JSON lines.
#[derive(Debug, Clone, PartialEq, clap::Args)]
pub struct EchoArgs {
    /// Key expression, e.g. twin/robot/state or twin/**.
    pub key_expr: String,
    #[command(flatten)]
    pub zenoh: ZenohArgs,
    /// Exit after this many messages.
    #[arg(long)]
    pub count: Option<usize>,
    /// Exit after this many seconds.
    #[arg(long)]
    pub timeout_s: Option<f64>,
}

impl EchoArgs {
    /// Its subcommand: `twin echo`.
    pub const NAME: &'static str = "echo";

    /// The command line that parses back into these options (`twin echo ARGS`).
    pub fn to_args(&self) -> Vec<OsString> {
        let mut a: Vec<OsString> = vec![(&self.key_expr).into()];
        a.extend(self.zenoh.to_args());
        if let Some(c) = self.count {
            a.extend(["--count".into(), c.to_string().into()]);
        }
        if let Some(t) = self.timeout_s {
            a.push(number("--timeout-s", t));
        }
        a
    }
}

/// `FLAG=VALUE` in one word: a negative number is then the flag's value, not an option.
fn number(flag: &str, value: impl std::fmt::Display) -> OsString {
    format!("{flag}={value}").into()
}

/// `twin record`: every message of the chosen keys into MCAP, or the repair of a cut file.
#[derive(Debug, Clone, PartialEq, clap::Args)]
pub struct RecordArgs {
    /// Key expressions to record (default: everything under the prefix).
    pub key_exprs: Vec<String>,
    /// The MCAP file to write.
    #[arg(long, value_name = "FILE.mcap")]
    pub out: PathBuf,
    #[command(flatten)]
    pub zenoh: ZenohArgs,
    /// Stop after this many seconds (default: at Ctrl-C).
    #[arg(long)]
    pub duration_s: Option<f64>,
    /// Samples the recorder's queue holds before it drops (and counts) what arrives.
    #[arg(long, default_value_t = 1 << 16)]
    pub queue: usize,
    /// Wait for room in a full queue instead of dropping: nothing is lost, but the
    /// publishers wait too (for lockstep runs, never for a real robot).
    #[arg(long)]
    pub block_when_full: bool,
    /// Rewrite this cut recording (killed mid-run) complete into --out, instead of recording.
    #[arg(long, value_name = "CUT.mcap")]
    pub repair: Option<PathBuf>,
    /// A repeatable lockstep run's recording (as `twin run --repeatable --record` writes):
    /// each message logged at its own stamp, in one canonical order, a node's exact repeat
    /// kept once, no wall-clock figure in the metadata.
    #[arg(long, conflicts_with = "repair")]
    pub repeatable: bool,
}

impl RecordArgs {
    /// Its subcommand: `twin record`.
    pub const NAME: &'static str = "record";

    /// The command line that parses back into these options (`twin record ARGS`).
    pub fn to_args(&self) -> Vec<OsString> {
        let mut a: Vec<OsString> = self.key_exprs.iter().map(Into::into).collect();
        a.extend(["--out".into(), (&self.out).into()]);
        a.extend(self.zenoh.to_args());
        if let Some(s) = self.duration_s {
            a.push(number("--duration-s", s));
        }
        a.extend(["--queue".into(), self.queue.to_string().into()]);
        if self.block_when_full {
            a.push("--block-when-full".into());
        }
        if self.repeatable {
            a.push("--repeatable".into());
        }
        if let Some(p) = &self.repair {
            a.extend(["--repair".into(), p.into()]);
        }
        a
    }
}

/// `twin replay`: a recording published back over zenoh.
#[derive(Debug, Clone, PartialEq, clap::Args)]
pub struct ReplayArgs {
    /// The MCAP recording.
    pub file: PathBuf,
    /// Key expressions of the recording to publish (default: all).
    pub key_exprs: Vec<String>,
    #[command(flatten)]
    pub zenoh: ZenohArgs,
    /// The recorded pace times this (2: twice as fast).
    #[arg(long, default_value_t = ReplayArgs::DEFAULT_RATE,
          conflicts_with_all = ["as_fast_as_possible", "step"])]
    pub rate: f64,
    /// No waiting between messages.
    #[arg(long, conflicts_with = "step")]
    pub as_fast_as_possible: bool,
    /// Lockstep against a live controller: each recorded state held until the controller
    /// answers it; the recorded commands are not published.
    #[arg(long)]
    pub step: bool,
    /// Step: seconds to wait for the controller's answer.
    #[arg(long, default_value_t = 10.0)]
    pub step_timeout_s: f64,
}

impl ReplayArgs {
    /// Its subcommand: `twin replay`.
    pub const NAME: &'static str = "replay";
    /// `--rate`'s default: the recorded pace.
    pub const DEFAULT_RATE: f64 = 1.0;

    /// The command line that parses back into these options (`twin replay ARGS`).
    pub fn to_args(&self) -> Vec<OsString> {
        let mut a: Vec<OsString> = vec![(&self.file).into()];
        a.extend(self.key_exprs.iter().map(Into::into));
        a.extend(self.zenoh.to_args());
        // only when asked for: `--rate` given at all conflicts with --step and
        // --as-fast-as-possible
        if self.rate != Self::DEFAULT_RATE {
            a.push(number("--rate", self.rate));
        }
        if self.as_fast_as_possible {
            a.push("--as-fast-as-possible".into());
        }
        if self.step {
            a.push("--step".into());
        }
        a.push(number("--step-timeout-s", self.step_timeout_s));
        a
    }
}

/// `twin plot`: thesis-style figures of a run report, a recording or a `twin compare` output.
#[derive(Debug, Clone, PartialEq, clap::Args)]
pub struct PlotArgs {
    /// A run report (`twin run --report`), a recording (.mcap) or a `compare.json`.
    pub input: PathBuf,
    /// Folder for the PNG and SVG files.
    #[arg(long, default_value = "plots")]
    pub out: PathBuf,
}

impl PlotArgs {
    /// Its subcommand: `twin plot`.
    pub const NAME: &'static str = "plot";

    /// The command line that parses back into these options (`twin plot ARGS`).
    pub fn to_args(&self) -> Vec<OsString> {
        vec![(&self.input).into(), "--out".into(), (&self.out).into()]
    }
}
