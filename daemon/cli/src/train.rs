//! `exoteach train DEMO.csv... --out MODEL.toml [--codebook N] [--robot URDF] [--config FILE]`.

use std::path::{Path, PathBuf};

use super::{CliError, CliResult};
use exoteach_learn::config::LearnConfig;
use exoteach_learn::demo::Demo;
use exoteach_learn::limits::JointRange;
use exoteach_learn::train::train;

/// Arguments of `exoteach train`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Demonstrations: CSV files with header `t,<joint names>` (seconds, radians).
    #[arg(required = true)]
    pub demos: Vec<PathBuf>,
    /// Where to write the trained skill (TOML).
    #[arg(long)]
    pub out: PathBuf,
    /// Codebook size for every joint (default: chosen per joint by the configured rule).
    #[arg(long)]
    pub codebook: Option<usize>,
    /// Robot description (URDF): joint limits are checked and the trajectory clamped to them.
    #[arg(long)]
    pub robot: Option<PathBuf>,
    /// The daemon's configuration file: its `[learn]` table configures the learner.
    #[arg(long)]
    pub config: Option<PathBuf>,
}

/// Runs `exoteach train`: progress on stderr; the model is written atomically, and nothing at all
/// is written when anything fails.
pub fn run(args: Args) -> CliResult {
    let mut config = match &args.config {
        Some(path) => {
            let text = read(path)?;
            LearnConfig::from_daemon_config_str(&text, &path.display().to_string())?
        }
        None => LearnConfig::default(),
    };
    if let Some(n) = args.codebook {
        if n == 0 {
            return Err("--codebook 0: a codebook needs at least 1 codeword".into());
        }
        config.codebook_size = Some(n);
    }
    let limits = args.robot.as_deref().map(robot_limits).transpose()?;
    let demos = args
        .demos
        .iter()
        .map(|p| Demo::read_csv(p))
        .collect::<Result<Vec<_>, _>>()?;
    // A command of its own: the joints train on every core the machine has.
    let threads = std::thread::available_parallelism().map_or(1, |t| t.get());
    let skill = train(&demos, &config, limits.as_deref(), threads, &mut |p| {
        tracing::info!("{p}")
    })?;
    let text = skill
        .to_toml_string()
        .map_err(|e| format!("{}: cannot represent the skill: {e}", args.out.display()))?;
    write_atomically(&args.out, text.as_bytes())?;
    eprintln!("wrote {}", args.out.display());
    Ok(())
}

/// The joint position limits of a robot description (URDF), through the plant's model reader.
fn robot_limits(path: &Path) -> Result<Vec<JointRange>, CliError> {
    let model = sim_plant::urdf::from_file(path).map_err(|e| format!("--robot: {e}"))?;
    exoteachd::daemon::joint_ranges(&model).map_err(|e| format!("--robot: {e}").into())
}

/// Reads a text file; the error names it.
pub(crate) fn read(path: &Path) -> Result<String, CliError> {
    std::fs::read_to_string(path)
        .map_err(|e| format!("{}: cannot read: {e}", path.display()).into())
}

/// Writes `bytes` to `path` atomically ([`exoteachd::storage::write_atomic`]: a temporary
/// file in the same folder, fsync, rename, fsync of the folder). On failure `path` is untouched.
pub(crate) fn write_atomically(path: &Path, bytes: &[u8]) -> Result<(), CliError> {
    exoteachd::storage::write_atomic(path, bytes).map_err(|e| e.to_string().into())
}
