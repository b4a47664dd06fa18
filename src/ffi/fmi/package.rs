//! Writing the FMU: the model description (FMI 3.0 or 2.0), the resources and the zip archive.

use std::fmt::Write as _;
use std::path::Path;

use super::{Causality, Config, Coupling, Model, Shape, Var, CONFIG_FILE, SCENARIO_FILE, VARS};
use crate::scenario::Scenario;

/// The model identifier (the name of the shared library inside the FMU).
pub const MODEL_IDENTIFIER: &str = "railtrack";

/// The licence texts packed under `documentation/licenses/`.
const LICENSES: [(&str, &str); 2] = [
    ("LICENSE-MIT.txt", include_str!("../../../LICENSE-MIT")),
    (
        "LICENSE-APACHE.txt",
        include_str!("../../../LICENSE-APACHE"),
    ),
];

/// What `railtrack fmu` was asked for.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Options {
    /// Wheels N (1 ..= [`crate::cosim::protocol::MAX_WHEELS`], 64).
    pub n_wheels: usize,
    /// The coupling.
    pub coupling: Coupling,
    /// 2 or 3.
    pub fmi_version: u32,
}

/// One file of the archive: its path inside it and its contents.
pub type FmuFile = (String, Vec<u8>);

/// What was written.
#[derive(Debug, Clone, PartialEq)]
pub struct Written {
    /// The instantiation token / GUID.
    pub token: String,
    /// Bytes of the archive (of the files, from [`fmu_files`]).
    pub bytes: usize,
    /// Path of the shared library inside the archive.
    pub binary: String,
    /// Number of model variables (FMI 2.0: scalars).
    pub variables: usize,
}

/// FNV-1a, 64 bit.
fn fnv1a(bytes: &[u8], seed: u64) -> u64 {
    let mut h = 0xcbf2_9ce4_8422_2325_u64 ^ seed;
    for &b in bytes {
        h ^= u64::from(b);
        h = h.wrapping_mul(0x0000_0100_0000_01b3);
    }
    h
}

/// The token of an FMU: a GUID-shaped digest of its scenario and options.
#[must_use]
pub fn token(scenario_toml: &str, o: &Options) -> String {
    let text = format!("{scenario_toml}\n{o:?}\n{}", env!("CARGO_PKG_VERSION"));
    let a = fnv1a(text.as_bytes(), 0);
    let b = fnv1a(text.as_bytes(), 0x9e37_79b9_7f4a_7c15);
    format!(
        "{{{:08x}-{:04x}-{:04x}-{:04x}-{:012x}}}",
        a >> 32,
        (a >> 16) & 0xffff,
        a & 0xffff,
        b >> 48,
        b & 0xffff_ffff_ffff
    )
}

fn xml_escape(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

fn list(v: &[f64]) -> String {
    v.iter()
        .map(|x| format!("{x:e}"))
        .collect::<Vec<_>>()
        .join(" ")
}

const UNITS: &str = r#"  <UnitDefinitions>
    <Unit name="m"><BaseUnit m="1"/></Unit>
    <Unit name="s"><BaseUnit s="1"/></Unit>
    <Unit name="N"><BaseUnit kg="1" m="1" s="-2"/></Unit>
    <Unit name="m/s"><BaseUnit m="1" s="-1"/></Unit>
    <Unit name="m/s2"><BaseUnit m="1" s="-2"/></Unit>
    <Unit name="m/N"><BaseUnit kg="-1" s="2"/></Unit>
    <Unit name="rad"><BaseUnit rad="1"/></Unit>
  </UnitDefinitions>
  <LogCategories>
    <Category name="logStatusError" description="Errors: the variable, value and allowed range, or the track's refusal"/>
    <Category name="logEvents" description="Other messages (with debug logging on)"/>
  </LogCategories>
"#;

/// Whether `v` is part of the FMU of `layout` (probe outputs need a probe, the lateral variables
/// a 3-D track).
fn present(v: Var, layout: &super::Layout) -> bool {
    layout.has(v)
}

fn causality_str(c: Causality) -> &'static str {
    match c {
        Causality::Independent => "independent",
        Causality::Parameter => "parameter",
        Causality::Input => "input",
        Causality::Output => "output",
    }
}

fn header(
    version: &str,
    token_attr: &str,
    token: &str,
    scenario: &Scenario,
    o: &Options,
) -> String {
    let mut s = String::new();
    let _ = write!(
        s,
        "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n<fmiModelDescription fmiVersion=\"{version}\" \
         modelName=\"railtrack\" {token_attr}=\"{token}\" description=\"{}\" \
         generationTool=\"railtrack {}\" variableNamingConvention=\"{}\"{}>\n",
        xml_escape(&format!(
            "Flexible railway track (rail on discrete sleepers, wheel-rail contact) for {} \
             wheel(s), {} coupling, solver.dt_s = {} s",
            o.n_wheels,
            match o.coupling {
                Coupling::Displacement => "displacement",
                Coupling::Force => "force",
            },
            scenario.solver.dt_s
        )),
        env!("CARGO_PKG_VERSION"),
        if o.fmi_version == 2 { "structured" } else { "flat" },
        if o.fmi_version == 2 {
            " numberOfEventIndicators=\"0\""
        } else {
            ""
        },
    );
    s
}

/// The FMI 3.0 model description of `model`.
#[must_use]
pub fn model_description_3(scenario: &Scenario, o: &Options, token: &str, model: &Model) -> String {
    let l = &model.layout;
    let c = o.coupling;
    let dt = scenario.solver.dt_s;
    let mut s = header("3.0", "instantiationToken", token, scenario, o);
    let _ = writeln!(
        s,
        "  <CoSimulation modelIdentifier=\"{MODEL_IDENTIFIER}\" canHandleVariableCommunicationStepSize=\"true\" \
         fixedInternalStepSize=\"{dt:e}\" canGetAndSetFMUState=\"true\" canSerializeFMUState=\"true\" \
         providesDirectionalDerivatives=\"false\" providesAdjointDerivatives=\"false\" \
         hasEventMode=\"false\" maxOutputDerivativeOrder=\"0\"/>"
    );
    s.push_str(UNITS);
    let _ = writeln!(
        s,
        "  <DefaultExperiment startTime=\"0\" stopTime=\"{:e}\" stepSize=\"{dt:e}\"/>",
        scenario.solver.duration_s
    );
    s.push_str("  <ModelVariables>\n");
    for &v in VARS.iter().filter(|&&v| present(v, l)) {
        let cz = v.causality();
        let mut attrs = format!(
            "name=\"{}\" valueReference=\"{}\" description=\"{}\" causality=\"{}\"",
            v.name(c),
            v.vr3(),
            xml_escape(v.description(c)),
            causality_str(cz)
        );
        let variability = match (v, cz) {
            (Var::Theta, _) => "constant",
            (_, Causality::Parameter) => "fixed",
            _ => "continuous",
        };
        let _ = write!(attrs, " variability=\"{variability}\"");
        if v.unit(c) != "1" {
            let _ = write!(attrs, " unit=\"{}\"", v.unit(c));
        }
        if matches!(cz, Causality::Parameter | Causality::Input) || v == Var::Theta {
            let _ = write!(attrs, " start=\"{}\"", list(model.values(v)));
        }
        let dims = match v.shape() {
            Shape::Scalar => String::new(),
            Shape::Wheels | Shape::LateralWheels => format!("<Dimension start=\"{}\"/>", l.n),
            Shape::WheelsSquared => {
                format!("<Dimension start=\"{0}\"/><Dimension start=\"{0}\"/>", l.n)
            }
            Shape::Probes | Shape::StructureProbes => format!("<Dimension start=\"{}\"/>", l.p),
        };
        if dims.is_empty() {
            let _ = writeln!(s, "    <Float64 {attrs}/>");
        } else {
            let _ = writeln!(s, "    <Float64 {attrs}>{dims}</Float64>");
        }
    }
    s.push_str("  </ModelVariables>\n  <ModelStructure>\n");
    let outputs: Vec<Var> = VARS
        .iter()
        .copied()
        .filter(|&v| v.causality() == Causality::Output && present(v, l))
        .collect();
    for v in &outputs {
        let _ = writeln!(s, "    <Output valueReference=\"{}\"/>", v.vr3());
    }
    for v in outputs.iter().filter(|&&v| v != Var::Theta) {
        let _ = writeln!(s, "    <InitialUnknown valueReference=\"{}\"/>", v.vr3());
    }
    s.push_str("  </ModelStructure>\n</fmiModelDescription>\n");
    s
}

/// Scalar name of element `e` of `v` (FMI 2.0: `name[i]`, `compliance[i,j]`, 1-based).
#[must_use]
pub fn scalar_name(v: Var, c: Coupling, n: usize, e: usize) -> String {
    match v.shape() {
        Shape::Scalar => v.name(c).to_string(),
        Shape::WheelsSquared => format!("{}[{},{}]", v.name(c), e / n + 1, e % n + 1),
        _ => format!("{}[{}]", v.name(c), e + 1),
    }
}

/// The FMI 2.0 model description of `model` and its number of scalar variables.
#[must_use]
pub fn model_description_2(
    scenario: &Scenario,
    o: &Options,
    token: &str,
    model: &Model,
) -> (String, usize) {
    let l = &model.layout;
    let c = o.coupling;
    let dt = scenario.solver.dt_s;
    let mut s = header("2.0", "guid", token, scenario, o);
    let _ = writeln!(
        s,
        "  <CoSimulation modelIdentifier=\"{MODEL_IDENTIFIER}\" canHandleVariableCommunicationStepSize=\"true\" \
         canGetAndSetFMUstate=\"true\" canSerializeFMUstate=\"true\" canNotUseMemoryManagementFunctions=\"true\" \
         canInterpolateInputs=\"false\" maxOutputDerivativeOrder=\"0\" providesDirectionalDerivative=\"false\"/>"
    );
    s.push_str(UNITS);
    let _ = writeln!(
        s,
        "  <DefaultExperiment startTime=\"0\" stopTime=\"{:e}\" stepSize=\"{dt:e}\"/>",
        scenario.solver.duration_s
    );
    s.push_str("  <ModelVariables>\n");
    let mut index = 0;
    let mut outputs = Vec::new();
    let mut initial = Vec::new();
    for &v in VARS.iter().filter(|&&v| v != Var::Time && present(v, l)) {
        let cz = v.causality();
        for e in 0..l.len(v) {
            index += 1;
            let variability = match (v, cz) {
                (Var::Theta, _) => "constant",
                (_, Causality::Parameter) => "fixed",
                _ => "continuous",
            };
            let mut real = String::new();
            if v.unit(c) != "1" {
                let _ = write!(real, " unit=\"{}\"", v.unit(c));
            }
            if matches!(cz, Causality::Parameter | Causality::Input) || v == Var::Theta {
                let _ = write!(real, " start=\"{:e}\"", model.values(v)[e]);
            }
            let initial_attr = if cz == Causality::Output && v != Var::Theta {
                initial.push(index);
                " initial=\"calculated\""
            } else {
                ""
            };
            if cz == Causality::Output {
                outputs.push(index);
            }
            let _ = writeln!(
                s,
                "    <ScalarVariable name=\"{}\" valueReference=\"{}\" description=\"{}\" causality=\"{}\" \
                 variability=\"{variability}\"{initial_attr}><Real{real}/></ScalarVariable>",
                scalar_name(v, c, l.n, e),
                l.vr2(v, e),
                xml_escape(v.description(c)),
                causality_str(cz),
            );
        }
    }
    s.push_str("  </ModelVariables>\n  <ModelStructure>\n    <Outputs>\n");
    for i in &outputs {
        let _ = writeln!(s, "      <Unknown index=\"{i}\"/>");
    }
    s.push_str("    </Outputs>\n    <InitialUnknowns>\n");
    for i in &initial {
        let _ = writeln!(s, "      <Unknown index=\"{i}\"/>");
    }
    s.push_str("    </InitialUnknowns>\n  </ModelStructure>\n</fmiModelDescription>\n");
    (s, index)
}

/// The platform folder of the shared library for this build.
///
/// # Errors
/// A platform FMI names no folder for.
pub fn platform_dir(fmi_version: u32) -> Result<&'static str, String> {
    match (fmi_version, std::env::consts::ARCH, std::env::consts::OS) {
        (3, "x86_64", "linux") => Ok("x86_64-linux"),
        (3, "aarch64", "linux") => Ok("aarch64-linux"),
        (2, "x86_64", "linux") => Ok("linux64"),
        (v, a, os) => Err(format!(
            "FMI {v}: no binary folder for {a}-{os} in this version of railtrack"
        )),
    }
}

/// Writes the FMU for `scenario` with the shared library at `library` to `out`.
///
/// # Errors
/// Options out of range, a scenario whose default wheels do not fit the track, or an I/O
/// error (the message names the file).
pub fn write_fmu(
    scenario: &Scenario,
    o: &Options,
    library: &Path,
    out: &Path,
) -> Result<Written, String> {
    let lib = std::fs::read(library).map_err(|e| format!("{}: {e}", library.display()))?;
    let (files, mut w) = fmu_files(scenario, o, lib)?;
    let zip = zip_stored(&files);
    std::fs::write(out, &zip).map_err(|e| format!("{}: {e}", out.display()))?;
    w.bytes = zip.len();
    Ok(w)
}

/// The files of the FMU (path inside the archive, contents) with `library` as its binary.
///
/// # Errors
/// As [`write_fmu`].
pub fn fmu_files(
    scenario: &Scenario,
    o: &Options,
    library: Vec<u8>,
) -> Result<(Vec<FmuFile>, Written), String> {
    if !(1..=crate::cosim::protocol::MAX_WHEELS).contains(&o.n_wheels) {
        return Err(format!(
            "--wheels {}: must be in 1..={}",
            o.n_wheels,
            crate::cosim::protocol::MAX_WHEELS
        ));
    }
    if o.fmi_version != 2 && o.fmi_version != 3 {
        return Err(format!("--fmi-version {}: must be 2 or 3", o.fmi_version));
    }
    let toml = scenario.to_toml();
    let tok = token(&toml, o);
    let config = Config {
        n_wheels: o.n_wheels,
        coupling: o.coupling,
        fmi_version: o.fmi_version,
        token: tok.clone(),
    };
    // The default wheels must fit the track: initialize once.
    let mut model = Model::new(scenario, config.clone())?;
    model.enter_initialization(0.0)?;
    model.initialize().map_err(|e| {
        format!("{e}; move the vehicle with --set run.start_x_m=… or lengthen the track")
    })?;
    let (md, variables) = if o.fmi_version == 3 {
        let md = model_description_3(scenario, o, &tok, &model);
        let n = VARS.iter().filter(|&&v| present(v, &model.layout)).count();
        (md, n)
    } else {
        model_description_2(scenario, o, &tok, &model)
    };
    let lib = library;
    let binary = format!(
        "binaries/{}/{MODEL_IDENTIFIER}.so",
        platform_dir(o.fmi_version)?
    );
    let cfg = serde_json::to_string_pretty(&config).map_err(|e| e.to_string())?;
    let index = documentation_html(o);
    let mut files: Vec<FmuFile> = vec![
        ("modelDescription.xml".into(), md.into_bytes()),
        (binary.clone(), lib),
        (format!("resources/{SCENARIO_FILE}"), toml.into_bytes()),
        (format!("resources/{CONFIG_FILE}"), cfg.into_bytes()),
        ("documentation/index.html".into(), index.into_bytes()),
    ];
    for (name, text) in LICENSES {
        files.push((
            format!("documentation/licenses/{name}"),
            text.as_bytes().to_vec(),
        ));
    }
    let bytes = files.iter().map(|f| f.1.len()).sum();
    Ok((
        files,
        Written {
            token: tok,
            bytes,
            binary,
            variables,
        },
    ))
}

fn documentation_html(o: &Options) -> String {
    let input = Var::Input.name(o.coupling);
    format!(
        "<!DOCTYPE html>\n<html><head><meta charset=\"utf-8\"><title>railtrack FMU</title></head><body>\n\
         <h1>railtrack: flexible railway track</h1>\n\
         <p>An Euler&ndash;Bernoulli (or Timoshenko) rail on discrete sleepers with pads and ballast, solved \
         implicitly with the wheel&ndash;rail contact; {n} wheel(s); inputs <code>wheel_x_m</code> (positions \
         at the end of the communication step) and <code>{input}</code> (at the last collocation time \
         t + h &minus; &Delta;t + &theta;&Delta;t, &theta; = <code>collocation_theta</code>). Outputs: contact force, \
         penetration, rail displacement under each wheel, the rail's free displacement and compliance \
         (w = w_free + H Q) and probe states. Communication steps are multiples of the internal step. \
         The FMU state can be read, set and serialized: roll a step back and repeat it to couple strongly.</p>\n\
         <p>The resolved scenario is <code>resources/{SCENARIO_FILE}</code>. Licences: \
         <a href=\"licenses/LICENSE-MIT.txt\">MIT</a> or <a href=\"licenses/LICENSE-APACHE.txt\">Apache-2.0</a>.</p>\n\
         </body></html>\n",
        n = o.n_wheels
    )
}

/// CRC-32 (IEEE), as zip uses it.
#[must_use]
pub fn crc32(bytes: &[u8]) -> u32 {
    let mut table = [0u32; 256];
    for (i, t) in table.iter_mut().enumerate() {
        let mut c = i as u32;
        for _ in 0..8 {
            c = if c & 1 != 0 {
                0xedb8_8320 ^ (c >> 1)
            } else {
                c >> 1
            };
        }
        *t = c;
    }
    let mut c = 0xffff_ffff_u32;
    for &b in bytes {
        c = table[((c ^ u32::from(b)) & 0xff) as usize] ^ (c >> 8);
    }
    c ^ 0xffff_ffff
}

/// A zip archive of `files`, stored without compression (every reader takes it).
#[must_use]
pub fn zip_stored(files: &[FmuFile]) -> Vec<u8> {
    // 1980-01-01 00:00 (DOS time/date): reproducible archives.
    const TIME: u16 = 0;
    const DATE: u16 = (1 << 5) | 1;
    let mut out = Vec::new();
    let mut central = Vec::new();
    for (name, data) in files {
        let offset = out.len() as u32;
        let crc = crc32(data);
        let size = data.len() as u32;
        let n = name.len() as u16;
        let mut local = Vec::new();
        local.extend_from_slice(&0x0403_4b50_u32.to_le_bytes());
        for v in [20u16, 0, 0, TIME, DATE] {
            local.extend_from_slice(&v.to_le_bytes());
        }
        for v in [crc, size, size] {
            local.extend_from_slice(&v.to_le_bytes());
        }
        local.extend_from_slice(&n.to_le_bytes());
        local.extend_from_slice(&0u16.to_le_bytes());
        out.extend_from_slice(&local);
        out.extend_from_slice(name.as_bytes());
        out.extend_from_slice(data);
        central.extend_from_slice(&0x0201_4b50_u32.to_le_bytes());
        for v in [20u16, 20, 0, 0, TIME, DATE] {
            central.extend_from_slice(&v.to_le_bytes());
        }
        for v in [crc, size, size] {
            central.extend_from_slice(&v.to_le_bytes());
        }
        for v in [n, 0, 0, 0, 0] {
            central.extend_from_slice(&v.to_le_bytes());
        }
        central.extend_from_slice(&0u32.to_le_bytes()); // external attributes
        central.extend_from_slice(&offset.to_le_bytes());
        central.extend_from_slice(name.as_bytes());
    }
    let cd_offset = out.len() as u32;
    let cd_size = central.len() as u32;
    out.extend_from_slice(&central);
    out.extend_from_slice(&0x0605_4b50_u32.to_le_bytes());
    let count = files.len() as u16;
    for v in [0u16, 0, count, count] {
        out.extend_from_slice(&v.to_le_bytes());
    }
    out.extend_from_slice(&cd_size.to_le_bytes());
    out.extend_from_slice(&cd_offset.to_le_bytes());
    out.extend_from_slice(&0u16.to_le_bytes());
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn crc32_of_the_check_string() {
        // The standard check value of CRC-32/IEEE.
        assert_eq!(crc32(b"123456789"), 0xcbf4_3926);
    }
}
