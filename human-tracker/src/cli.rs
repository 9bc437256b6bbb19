//! The `human-tracker` command line (also `twin human-tracker ...`): `import`, `info` and the
//! replay node, each a thin shell over the library.

mod import;
mod info;
mod live;
mod replay;
#[cfg(test)]
mod tests;

use std::path::PathBuf;
use std::sync::atomic::AtomicBool;

use anyhow::{Context, Result};
use clap::Subcommand;

use crate::{load_recording, suit_file};

pub use import::{ImportArgs, OriginArg, UnitArg, UpArg};
pub use live::{live, stream, LiveArgs, StreamArgs, StreamStats, PEOPLE_CAPACITY};
pub use replay::{replay, ReplayArgs};

use info::{print_info, print_registration};

/// The subcommands (parsed once per process: the replay's options stay inline).
#[allow(clippy::large_enum_variant)]
#[derive(Debug, PartialEq, Subcommand)]
pub enum Command {
    /// Import a capture (.bvh, .mvnx) as a suit recording (MCAP), raw IMU channels included.
    Import {
        /// The capture.
        file: PathBuf,
        /// The suit recording to write (.mcap; .mvnx writes an Xsens MVNX export instead,
        /// for tools that read those).
        #[arg(long)]
        out: PathBuf,
        #[command(flatten)]
        import: ImportArgs,
    },
    /// Frames, rate, duration, segments, height, derived segments and raw channels of a
    /// recording (.mcap, .bvh, .mvnx).
    Info {
        file: PathBuf,
        /// One JSON object instead of lines.
        #[arg(long)]
        json: bool,
        #[command(flatten)]
        import: ImportArgs,
    },
    /// Publish one person's recording as body capsules in the robot's base frame
    /// (`PREFIX/human/capsules/PERSON`), in real time or following the twin's clock.
    Replay {
        #[command(flatten)]
        args: ReplayArgs,
    },
    /// Track people live from a suit's network stream (Xsens MVN's Network Streamer, UDP or
    /// TCP): one person per character, as body capsules in the robot's base frame, with the
    /// stream's counters on `PREFIX/human/live/status`.
    Live {
        #[command(flatten)]
        args: LiveArgs,
    },
    /// Send a recording as MVN's Network Streamer sends a suit (for labs without one, and for
    /// tests), with faults injected on request.
    Stream {
        #[command(flatten)]
        args: StreamArgs,
    },
    /// How well each motion predictor foresees the captures' people: every frame taken as
    /// now, each body point predicted 0.1 to 1.0 s ahead and compared with the capture; mean
    /// and p95 error over all points and over the hands, against constant position, and how
    /// often the predicted capsule grown by the predictor's error model holds the true point.
    PredictEval {
        /// Captures (.mcap, .bvh, .mvnx), e.g. the shipped data/humans/*.bvh.
        #[arg(required = true)]
        files: Vec<PathBuf>,
        /// The horizon of the headline line (s); the table has 0.1 to 1.0.
        #[arg(long, default_value_t = 0.5)]
        horizon: f64,
        /// The velocity differencing window (s).
        #[arg(long, default_value_t = crate::predict::WINDOW_S)]
        window: f64,
        /// The predictors, comma-separated (constant-position is always measured: the
        /// baseline); damped-velocity:TAU_S sets its time constant.
        #[arg(
            long,
            value_delimiter = ',',
            default_value = "constant-position,constant-velocity,damped-velocity,constant-acceleration"
        )]
        predictors: Vec<crate::predict::Predictor>,
        /// Also write the table as JSON here.
        #[arg(long)]
        json: Option<PathBuf>,
        #[command(flatten)]
        import: ImportArgs,
    },
}

impl Command {
    /// The command line that parses back into this subcommand (`human-tracker ARGS`).
    pub fn to_args(&self) -> Vec<std::ffi::OsString> {
        let mut a: Vec<std::ffi::OsString> = Vec::new();
        match self {
            Command::Import { file, out, import } => {
                a.extend(["import".into(), file.into(), "--out".into(), out.into()]);
                a.extend(import.to_args());
            }
            Command::Info { file, json, import } => {
                a.extend(["info".into(), file.into()]);
                if *json {
                    a.push("--json".into());
                }
                a.extend(import.to_args());
            }
            Command::Replay { args } => {
                a.push("replay".into());
                a.extend(args.to_args());
            }
            Command::Live { args } => {
                a.push("live".into());
                a.extend(args.to_args());
            }
            Command::Stream { args } => {
                a.push("stream".into());
                a.extend(args.to_args());
            }
            Command::PredictEval {
                files,
                horizon,
                window,
                predictors,
                json,
                import,
            } => {
                a.push("predict-eval".into());
                a.extend(files.iter().map(|f| f.into()));
                a.extend([
                    "--horizon".into(),
                    horizon.to_string().into(),
                    "--window".into(),
                    window.to_string().into(),
                    "--predictors".into(),
                    predictors
                        .iter()
                        .map(|p| p.name())
                        .collect::<Vec<_>>()
                        .join(",")
                        .into(),
                ]);
                if let Some(j) = json {
                    a.extend(["--json".into(), j.into()]);
                }
                a.extend(import.to_args());
            }
        }
        a
    }
}

/// Runs a subcommand; `stop` ends the replay (the binaries set it on Ctrl-C).
pub fn run(command: Command, stop: &AtomicBool) -> Result<()> {
    match command {
        Command::Import { file, out, import } => {
            let options = import.options()?;
            let name = file.display().to_string();
            let is_bvh = file
                .extension()
                .is_some_and(|e| e.eq_ignore_ascii_case("bvh"));
            let (rec, summary) = if is_bvh {
                let bvh = crate::Bvh::from_file(&file)?;
                let (rec, s) = crate::import_bvh(&bvh, &name, &options)?;
                (rec, Some(s))
            } else {
                (load_recording(&file, &options)?, None)
            };
            let as_mvnx = out
                .extension()
                .is_some_and(|e| e.eq_ignore_ascii_case("mvnx"));
            if as_mvnx {
                crate::mvnx::write_file(&rec, &out).map_err(anyhow::Error::from)
            } else {
                suit_file::write_file(&rec, &out).map_err(anyhow::Error::from)
            }
            .with_context(|| format!("writing {}", out.display()))?;
            println!(
                "{name}: {} frames at {:.1} Hz, {:.2} m tall -> {}",
                rec.frames.len(),
                rec.rate_hz,
                rec.body.height,
                out.display()
            );
            if let Some(summary) = summary {
                println!(
                    "  {} names, {} m per unit; stature {:.3} m ({:.3} m from the bone lengths)",
                    summary.preset, summary.scale, summary.height_m, summary.chain_height_m
                );
                for (s, joint) in &summary.mapped {
                    println!("  {:<14} <- {joint}", s.mvn_name());
                }
                for (joint, c, why) in &summary.positions {
                    let how = match c {
                        crate::bvh::PositionChannels::ReplaceOffset => "replace its offset",
                        crate::bvh::PositionChannels::AddToOffset => "add to its offset",
                    };
                    println!("  {joint}: position channels {how} ({why})");
                }
            }
            print_registration(&rec.registration);
            if !rec.derived.is_empty() {
                let d: Vec<_> = rec.derived.iter().map(|s| s.mvn_name()).collect();
                println!("  derived (follow their parent): {}", d.join(", "));
            }
        }
        Command::Info { file, json, import } => {
            let rec = load_recording(&file, &import.options()?)?;
            print_info(&rec, json)?;
        }
        Command::Replay { args } => {
            let stats = replay(&args, stop)?;
            eprintln!("{stats}");
        }
        Command::Live { args } => {
            let stats = live(&args, stop)?;
            eprintln!("{stats}");
        }
        Command::Stream { args } => {
            let stats = stream(&args, stop)?;
            eprintln!("{stats}");
        }
        Command::PredictEval {
            files,
            horizon,
            window,
            predictors,
            json,
            import,
        } => predict_eval(
            &files,
            horizon,
            window,
            &predictors,
            json.as_deref(),
            &import,
        )?,
    }
    Ok(())
}

/// `predict-eval`: the table, its headline at `horizon` and the default predictor's targets.
fn predict_eval(
    files: &[PathBuf],
    horizon: f64,
    window: f64,
    predictors: &[crate::predict::Predictor],
    json: Option<&std::path::Path>,
    import: &ImportArgs,
) -> Result<()> {
    use crate::predict::{eval, Predictor};
    if !(horizon > 0.0 && horizon <= 1.0) {
        anyhow::bail!("--horizon {horizon}: a horizon from 0.1 to 1.0 s");
    }
    if !(window > 0.0 && window.is_finite()) {
        anyhow::bail!("--window {window}: a positive number of seconds");
    }
    let options = import.options()?;
    let mut captures = Vec::new();
    for f in files {
        let rec =
            load_recording(f, &options).with_context(|| format!("reading {}", f.display()))?;
        captures.push((f.display().to_string(), rec));
    }
    let mut all = vec![Predictor::ConstantPosition];
    all.extend(
        predictors
            .iter()
            .filter(|p| **p != Predictor::ConstantPosition),
    );
    let e = eval::evaluate(&captures, &all, window, &crate::predict::SHIPPED);
    print!("{}", e.markdown());
    println!(
        "{} captures, {} frames; at {horizon:.1} s:",
        e.captures.len(),
        e.frames
    );
    for p in &all {
        if let Some(r) = e.row(p, horizon) {
            println!(
                "  {:<22} mean {:>6.1} mm ({:.3}x constant position), p95 {:>6.1} mm, hands mean {:>6.1} mm, coverage {}",
                r.predictor,
                r.mean_m * 1e3,
                r.mean_vs_constant_position,
                r.p95_m * 1e3,
                r.hands_mean_m * 1e3,
                r.coverage.map_or("-".into(), |c| format!("{:.1} %", c * 100.0))
            );
        }
    }
    if let Some(path) = json {
        let text = serde_json::to_string_pretty(&e)?;
        std::fs::write(path, text).with_context(|| format!("writing {}", path.display()))?;
    }
    Ok(())
}
