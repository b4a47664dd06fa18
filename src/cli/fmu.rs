//! `railtrack fmu`: an FMI Co-Simulation FMU of the scenario's track.

use std::path::{Path, PathBuf};

use railtrack::scenario::Scenario;

/// Write an FMI Co-Simulation FMU (3.0, or 2.0) that embeds the scenario's track.
/// `--coupling` of the FMU.
#[derive(Debug, Clone, Copy, clap::ValueEnum)]
pub enum FmuCoupling {
    /// The FMU solves the contact law from wheel displacements.
    Displacement,
    /// The master sends contact forces.
    Force,
}

#[derive(Debug, clap::Args)]
pub struct FmuArgs {
    /// Scenario file (TOML); without it the embedded default `paper2016`.
    pub scenario: Option<PathBuf>,
    /// The FMU to write.
    #[arg(long)]
    pub out: PathBuf,
    /// Number of wheels N (1..=16; default: the scenario vehicle's wheels on its track).
    /// Default positions: the vehicle's wheels behind `run.start_x_m`, or axles 2.5 m
    /// apart; all moved forward when the last would be behind the track's start.
    #[arg(long)]
    pub wheels: Option<usize>,
    /// `displacement` (the FMU solves the contact law from wheel displacements) or
    /// `force` (the master sends contact forces).
    #[arg(long, value_enum, default_value_t = FmuCoupling::Displacement)]
    pub coupling: FmuCoupling,
    /// FMI version: 3 or 2.
    #[arg(long = "fmi-version", default_value_t = 3)]
    pub fmi_version: u32,
    /// The shared library to pack (default: librailtrack.so beside this executable).
    #[arg(long)]
    pub library: Option<PathBuf>,
    /// Override a scenario key (repeatable).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub sets: Vec<String>,
}

impl FmuArgs {
    /// Runs the subcommand.
    ///
    /// # Errors
    /// Its error message, printed by `main`.
    pub fn run(self) -> Result<(), String> {
        cmd_fmu(
            self.scenario.as_deref(),
            &self.out,
            self.wheels,
            self.coupling,
            self.fmi_version,
            self.library.as_deref(),
            &self.sets,
        )
    }
}

fn cmd_fmu(
    path: Option<&Path>,
    out: &Path,
    wheels: Option<usize>,
    coupling: FmuCoupling,
    fmi_version: u32,
    library: Option<&Path>,
    sets: &[String],
) -> Result<(), String> {
    use railtrack::ffi::fmi::{package, Coupling};
    let scenario = Scenario::load(path, sets).map_err(|e| e.to_string())?;
    let coupling = match coupling {
        FmuCoupling::Displacement => Coupling::Displacement,
        FmuCoupling::Force => Coupling::Force,
    };
    let n_wheels = match wheels {
        Some(n) => n,
        None => railtrack::ffi::fmi::default_wheel_count(&scenario),
    };
    let library = match library {
        Some(p) => p.to_path_buf(),
        None => find_library()?,
    };
    if let Some(dir) = out.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir)
            .map_err(|e| format!("cannot create {}: {e}", dir.display()))?;
    }
    let o = package::Options {
        n_wheels,
        coupling,
        fmi_version,
    };
    let w = package::write_fmu(&scenario, &o, &library, out)?;
    out!(
        "fmu: FMI {fmi_version} Co-Simulation, {n_wheels} wheel(s), {} coupling, {} variables, {} ({} bytes); token {}",
        match coupling {
            Coupling::Displacement => "displacement",
            Coupling::Force => "force",
        },
        w.variables,
        out.display(),
        w.bytes,
        w.token
    );
    Ok(())
}

/// `librailtrack.so` beside this executable (cargo builds both into the same directory; `cargo
/// test` leaves it in `deps/`).
fn find_library() -> Result<PathBuf, String> {
    let exe = std::env::current_exe().map_err(|e| format!("cannot locate this executable: {e}"))?;
    let dir = exe.parent().unwrap_or(Path::new("."));
    let name = format!(
        "{}railtrack{}",
        std::env::consts::DLL_PREFIX,
        std::env::consts::DLL_SUFFIX
    );
    for cand in [dir.join(&name), dir.join("deps").join(&name)] {
        if cand.is_file() {
            return Ok(cand);
        }
    }
    Err(format!(
        "{name} not found beside {} (build it with `cargo build --release`, or pass --library PATH)",
        exe.display()
    ))
}
