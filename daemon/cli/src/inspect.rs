//! `exoteach inspect MODEL.toml`: a readable summary of a skill.

use std::fmt::Write;
use std::path::PathBuf;

use super::train::read;
use super::{CliResult, out};
use exoteach_learn::skill::Skill;

/// Arguments of `exoteach inspect`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// A trained skill (TOML).
    pub model: PathBuf,
}

/// Runs `exoteach inspect`: prints the summary on stdout.
pub fn run(args: Args) -> CliResult {
    let skill = Skill::from_toml_str(&read(&args.model)?, &args.model.display().to_string())?;
    out!("{}", summary(&skill));
    Ok(())
}

/// The summary text of a skill.
pub fn summary(skill: &Skill) -> String {
    let mut s = String::new();
    let _ = writeln!(s, "skill format {}", skill.format_version);
    let _ = writeln!(s, "joints: {}", skill.joints.join(", "));
    let _ = writeln!(
        s,
        "duration: {:.3} s, interpolation: {:?}",
        skill.duration, skill.interpolation
    );
    let _ = writeln!(s, "demonstrations: {}", skill.demos.len());
    for d in &skill.demos {
        let _ = writeln!(
            s,
            "  {}  sha256 {}  {} samples, kept {}..={} ({:.3} s, {} Hz)",
            d.source,
            d.sha256.chars().take(16).collect::<String>(),
            d.samples,
            d.trimmed[0],
            d.trimmed[1],
            d.duration,
            d.sample_rate()
        );
    }
    for j in &skill.joint {
        let c = j.codebook.codewords();
        let _ = writeln!(s, "joint {}:", j.name);
        if let (Some(lo), Some(hi)) = (j.lower, j.upper) {
            let _ = writeln!(s, "  limits [{lo:.4}, {hi:.4}] rad");
        }
        let _ = writeln!(
            s,
            "  codebook {} codewords in [{:.4}, {:.4}] rad, RMS quantisation error {:.2e} rad",
            c.len(),
            c[0],
            c[c.len() - 1],
            j.distortion.sqrt()
        );
        let _ = writeln!(s, "  regions per demonstration {:?}", j.regions);
        let _ = writeln!(s, "  {} states, {} knots", j.states.len(), j.knots.len());
        let _ = writeln!(
            s,
            "  state       mu [rad]    tau     dwell    sd [rad]  visits"
        );
        for (k, st) in j.states.iter().enumerate() {
            let _ = writeln!(
                s,
                "  {k:>5} {:>12.5} {:>7.4} {:>8.4} {:>10.2e} {:>7.3}",
                st.mu,
                st.tau,
                st.dwell,
                st.variance.sqrt(),
                st.occupancy
            );
        }
    }
    s
}
