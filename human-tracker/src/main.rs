//! `human-tracker`: import motion capture into suit recordings and describe them. (The replay
//! node, `human-tracker replay`, arrives with the rest of the human-tracker issue.)

use std::path::PathBuf;

use anyhow::{bail, Context, Result};
use clap::{Parser, Subcommand, ValueEnum};
use human_tracker::imu::SensorNoise;
use human_tracker::{import_bvh, suit_file, Bvh, ImportOptions, Preset, SuitRecording, Units, Up};

#[derive(Parser)]
#[command(
    name = "human-tracker",
    version,
    about = "A 17-IMU suit as a body of capsules"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Clone, Copy, ValueEnum)]
enum UnitArg {
    M,
    Cm,
    Mm,
    In,
}

#[derive(Clone, Copy, ValueEnum)]
enum UpArg {
    Y,
    Z,
}

#[derive(Subcommand)]
enum Command {
    /// Import a BVH capture as a suit recording (MCAP), raw IMU channels included.
    Import {
        /// The capture (.bvh).
        file: PathBuf,
        /// The suit recording to write (.mcap).
        #[arg(long)]
        out: PathBuf,
        /// Joint names: mocapbank, cmu, mixamo or rigify (default: detected).
        #[arg(long, conflicts_with = "map")]
        preset: Option<String>,
        /// A joint map (TOML: `left_upper_arm = "LeftArm"`, ...).
        #[arg(long)]
        map: Option<PathBuf>,
        /// The file's length unit (default: from the skeleton's height).
        #[arg(long, value_enum)]
        units: Option<UnitArg>,
        /// The file's up axis.
        #[arg(long, value_enum, default_value = "y")]
        up: UpArg,
        /// Add MEMS-like noise and bias to the raw channels, drawn from this seed.
        #[arg(long)]
        noise_seed: Option<u64>,
    },
    /// Frames, rate, duration, segments, height, derived segments and raw channels of a
    /// suit recording.
    Info {
        file: PathBuf,
        /// One JSON object instead of lines.
        #[arg(long)]
        json: bool,
    },
}

fn main() {
    if let Err(e) = run(Cli::parse()) {
        eprintln!("error: {e:#}");
        std::process::exit(2);
    }
}

fn run(cli: Cli) -> Result<()> {
    match cli.command {
        Command::Import {
            file,
            out,
            preset,
            map,
            units,
            up,
            noise_seed,
        } => {
            let preset = match (preset, map) {
                (Some(p), _) => match Preset::from_name(&p) {
                    Some(p) => Some(p),
                    None => bail!("unknown preset `{p}` (mocapbank, cmu, mixamo, rigify)"),
                },
                (None, Some(m)) => Some(Preset::from_map_file(&m)?),
                (None, None) => None,
            };
            let options = ImportOptions {
                preset,
                units: match units {
                    None => Units::Auto,
                    Some(UnitArg::M) => Units::Metres,
                    Some(UnitArg::Cm) => Units::Centimetres,
                    Some(UnitArg::Mm) => Units::Millimetres,
                    Some(UnitArg::In) => Units::Inches,
                },
                up: match up {
                    UpArg::Y => Up::Y,
                    UpArg::Z => Up::Z,
                },
                noise: noise_seed.map_or(SensorNoise::none(), SensorNoise::mems),
                ..ImportOptions::default()
            };
            let name = file.display().to_string();
            let bvh = Bvh::from_file(&file)?;
            let (rec, summary) = import_bvh(&bvh, &name, &options)?;
            suit_file::write_file(&rec, &out)
                .with_context(|| format!("writing {}", out.display()))?;
            println!(
                "{name}: {} frames at {:.1} Hz, {:.2} m tall ({} names, {} m per unit) -> {}",
                rec.frames.len(),
                rec.rate_hz,
                summary.height_m,
                summary.preset,
                summary.scale,
                out.display()
            );
            for (s, joint) in &summary.mapped {
                println!("  {:<14} <- {joint}", s.mvn_name());
            }
            if !summary.derived.is_empty() {
                let d: Vec<_> = summary.derived.iter().map(|s| s.mvn_name()).collect();
                println!("  derived (follow their parent): {}", d.join(", "));
            }
        }
        Command::Info { file, json } => {
            let rec = suit_file::read_file(&file)?;
            print_info(&rec, json)?;
        }
    }
    Ok(())
}

fn print_info(rec: &SuitRecording, json: bool) -> Result<()> {
    let segments: Vec<_> = human_tracker::SEGMENTS
        .iter()
        .map(|s| s.mvn_name())
        .collect();
    let derived: Vec<_> = rec.derived.iter().map(|s| s.mvn_name()).collect();
    let raw: Vec<&str> = if rec.raw.is_some() {
        vec!["acc", "gyro", "mag"]
    } else {
        vec![]
    };
    if json {
        let v = serde_json::json!({
            "frames": rec.frames.len(),
            "rate_hz": rec.rate_hz,
            "duration_s": rec.duration_s(),
            "segments": segments,
            "height_m": rec.body.height,
            "derived": derived,
            "raw_channels": raw,
            "source": rec.source,
        });
        println!("{v}");
    } else {
        println!(
            "{} frames at {:.2} Hz, {:.2} s; height {:.3} m; source {}",
            rec.frames.len(),
            rec.rate_hz,
            rec.duration_s(),
            rec.body.height,
            rec.source
        );
        println!("segments: {}", segments.join(", "));
        println!(
            "derived: {}",
            if derived.is_empty() {
                "none".into()
            } else {
                derived.join(", ")
            }
        );
        println!(
            "raw channels: {}",
            if raw.is_empty() {
                "none".into()
            } else {
                raw.join(", ")
            }
        );
    }
    Ok(())
}
