//! `twin compare` and `twin identify-payload`: the lab's experiments, their results printed
//! and written.

use anyhow::{Context, Result};

/// `twin compare`: the methods side by side, the table printed and written.
pub fn compare(args: &twin::cli::CompareArgs) -> Result<()> {
    let (selection, methods) = args.selection()?;
    let b = twin::progress_bar(args.quiet, "twin compare");
    let n = methods.len();
    let c = twin_lab::compare::compare(&selection, args.cycles, &methods, |k, c, total| {
        b.set_length((n * total) as u64);
        b.set_position((k * total + c) as u64);
    })?;
    b.finish_and_clear();
    twin_lab::compare::write(&c, &args.out)?;
    print!("{}", twin_lab::compare::markdown(&c));
    println!(
        "\nwrote {} and {}",
        args.out.join("compare.md").display(),
        args.out.join("compare.json").display()
    );
    Ok(())
}

pub fn identify_payload(
    scenario: Option<&std::path::Path>,
    out: &std::path::Path,
    n: usize,
    pose_file: Option<&std::path::Path>,
) -> anyhow::Result<()> {
    use twin_lab::identify;
    let scenario = match scenario {
        Some(p) => twin_world::Scenario::from_file(p)?,
        None => twin_world::Scenario::from_toml_str(
            identify::DEFAULT_SCENARIO,
            "embedded drill-flange.toml",
        )?,
    };
    let poses = match pose_file {
        Some(f) => identify::read_poses(f)?,
        None => identify::spread_poses(&scenario.start, n),
    };
    let id = identify::run(&scenario, &poses)
        .map_err(|e| anyhow::anyhow!("{}: {:#}", scenario.name, anyhow::Error::new(e)))?;
    let file = identify::PayloadFile::of(&id.identified, poses.len());
    let text = toml::to_string(&file)?;
    std::fs::write(
        out,
        format!(
            "# twin identify-payload {}: {} static poses, {:.1} s of moves and readings\n{text}",
            scenario.name,
            poses.len(),
            id.duration_s
        ),
    )
    .with_context(|| format!("writing {}", out.display()))?;
    let (l, t) = (&id.identified.load, &id.truth);
    println!(
        "{}: {} poses, condition number {:.1}, residual {:.4} N / {:.5} N m -> {}",
        scenario.name,
        poses.len(),
        id.identified.condition_number,
        id.identified.rms_force_n,
        id.identified.rms_torque_nm,
        out.display()
    );
    println!(
        "  mass {:.4} kg (the twin's: {:.4}), centre of mass [{:.4}, {:.4}, {:.4}] m (the twin's: [{:.4}, {:.4}, {:.4}]), sensor frame",
        l.payload.mass, t.payload.mass, l.payload.com.x, l.payload.com.y, l.payload.com.z,
        t.payload.com.x, t.payload.com.y, t.payload.com.z
    );
    println!(
        "  force bias [{:.3}, {:.3}, {:.3}] N (the twin's: [{:.3}, {:.3}, {:.3}]), torque bias [{:.4}, {:.4}, {:.4}] N m (the twin's: [{:.4}, {:.4}, {:.4}])",
        l.force_bias.x, l.force_bias.y, l.force_bias.z, t.force_bias.x, t.force_bias.y, t.force_bias.z,
        l.torque_bias.x, l.torque_bias.y, l.torque_bias.z, t.torque_bias.x, t.torque_bias.y, t.torque_bias.z
    );
    Ok(())
}
