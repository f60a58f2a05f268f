//! SSP 1.0 (System Structure and Parameterization): a system of FMUs as one file that system
//! tools open. `write_ssp` turns a system file and its FMUs into `LapSystem.ssp`
//! (SystemStructure.ssd, a parameter set per component as .ssv, the FMUs under resources/);
//! `read_ssd` turns an SSD back into the master's system file, so `run-system` takes .ssp,
//! .ssd and TOML alike.
//!
//! Connectors are every output of a component and its connected inputs (an SSP importer
//! sets every input connector it knows, so an unconnected one would be driven to zero);
//! String connectors are left out, which some tools cannot take.

use crate::master::StartValue;
use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::io::Write as _;
use std::path::{Path, PathBuf};

use model_description::{Causality, ModelDescription, Unit, VariableKind};
use quick_xml::escape::escape;
use quick_xml::events::{BytesStart, Event};

use crate::importer::read_model_description;
use crate::master::{ComponentFile, ConnectionFile, MasterError, Result, SystemFile};

/// The type of the annotation that carries the master's algorithm.
const ANNOTATION_TYPE: &str = "org.derating.master";

const NAMESPACES: &str = r#"xmlns:ssc="http://ssp-standard.org/SSP1/SystemStructureCommon" xmlns:ssd="http://ssp-standard.org/SSP1/SystemStructureDescription" xmlns:ssv="http://ssp-standard.org/SSP1/SystemStructureParameterValues""#;
/// The tools' own annotations' namespaces, declared on the root where those tools look
/// (libcosim's parser matches the `osp:` prefix literally).
const TOOL_NAMESPACES: &str = r#"xmlns:osp="http://opensimulationplatform.com/SSP/OSPAnnotations" xmlns:oms="https://raw.githubusercontent.com/OpenModelica/OMSimulator/master/schema/oms.xsd""#;

fn bad(message: impl Into<String>) -> MasterError {
    MasterError::SystemFile(message.into())
}

/// A component's start values as an SSP parameter set (.ssv); enumerations by item name.
fn parameter_set(name: &str, description: &ModelDescription, starts: &BTreeMap<String, StartValue>) -> Result<String> {
    let mut xml = format!(
        "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n<ssv:ParameterSet {NAMESPACES} version=\"1.0\" name=\"{}\">\n  <ssv:Parameters>\n",
        escape(name)
    );
    for (variable, value) in starts {
        let v = description.variable(variable).ok_or_else(|| bad(format!("{name}: no variable `{variable}`")))?;
        let element = match (&v.kind, value) {
            (VariableKind::Real(_), StartValue::Float(f)) => format!("<ssv:Real value=\"{f:?}\"/>"),
            (VariableKind::Real(_), StartValue::Integer(i)) => format!("<ssv:Real value=\"{i}\"/>"),
            (VariableKind::Integer(_), StartValue::Integer(i)) => format!("<ssv:Integer value=\"{i}\"/>"),
            (VariableKind::Boolean(_), StartValue::Boolean(b)) => format!("<ssv:Boolean value=\"{b}\"/>"),
            (VariableKind::String(_), StartValue::String(s)) => format!("<ssv:String value=\"{}\"/>", escape(s.as_str())),
            (VariableKind::Enumeration(_), StartValue::String(item)) => format!("<ssv:Enumeration value=\"{}\"/>", escape(item.as_str())),
            (VariableKind::Enumeration(e), StartValue::Integer(i)) => {
                let item = enumeration_item(description, &e.declared_type, *i)
                    .ok_or_else(|| bad(format!("{name}.{variable}: {i} is no item of {}", e.declared_type)))?;
                format!("<ssv:Enumeration value=\"{}\"/>", escape(item.as_str()))
            }
            _ => return Err(bad(format!("{name}.{variable}: a start value of the wrong type"))),
        };
        let _ = writeln!(xml, "    <ssv:Parameter name=\"{}\">{element}</ssv:Parameter>", escape(variable.as_str()));
    }
    xml += "  </ssv:Parameters>\n</ssv:ParameterSet>\n";
    Ok(xml)
}

fn enumeration_item(description: &ModelDescription, type_name: &str, value: i64) -> Option<String> {
    description.enumeration_type(type_name)?.items.iter().find(|i| i64::from(i.value) == value).map(|i| i.name.clone())
}

fn unit_xml(unit: &Unit) -> String {
    let mut base = String::new();
    if let Some(b) = &unit.base_unit {
        let exponents = [("kg", b.kg), ("m", b.m), ("s", b.s), ("A", b.a), ("K", b.k), ("mol", b.mol), ("cd", b.cd), ("rad", b.rad)];
        for (name, exponent) in exponents {
            if let Some(e) = exponent.filter(|&e| e != 0) {
                let _ = write!(base, " {name}=\"{e}\"");
            }
        }
        if let Some(f) = b.factor {
            let _ = write!(base, " factor=\"{f:?}\"");
        }
        if let Some(o) = b.offset {
            let _ = write!(base, " offset=\"{o:?}\"");
        }
    }
    format!("    <ssc:Unit name=\"{}\"><ssc:BaseUnit{base}/></ssc:Unit>\n", escape(unit.name.as_str()))
}

/// Writes `out` (an .ssp): the system's components with their FMUs from `fmu_dir`, their
/// connectors and connections, units, enumerations, the default experiment (stop time and
/// communication step, also as the fixed-step masters of libcosim and OMSimulator read
/// them) and a parameter set per component that has start values. (Long: one document
/// written in the order of the SSD schema's elements, which reads best as one piece.)
pub fn write_ssp(name: &str, system: &SystemFile, fmu_dir: &Path, out: &Path, stop_time: f64, step: f64) -> Result<()> {
    let descriptions: Vec<ModelDescription> =
        system.components.iter().map(|c| read_model_description(&fmu_dir.join(&c.fmu))).collect::<std::result::Result<_, _>>()?;
    let connected = |component: &str, variable: &str| system.connections.iter().any(|k| k.to == format!("{component}.{variable}"));
    let mut elements = String::new();
    let mut units: BTreeMap<String, String> = BTreeMap::new();
    let mut enumerations: BTreeMap<String, String> = BTreeMap::new();
    let mut resources: Vec<(String, Vec<u8>)> = Vec::new();
    for (component, description) in system.components.iter().zip(&descriptions) {
        let file_name =
            component.fmu.file_name().and_then(|f| f.to_str()).ok_or_else(|| bad(format!("{}: no FMU file name", component.name)))?;
        let source = format!("resources/{file_name}");
        let _ = writeln!(
            elements,
            "      <ssd:Component name=\"{}\" type=\"application/x-fmu-sharedlibrary\" source=\"{}\">\n        <ssd:Connectors>",
            escape(component.name.as_str()),
            escape(source.as_str())
        );
        for v in &description.model_variables.variables {
            let kind = match v.causality() {
                Causality::Output => "output",
                Causality::Input if connected(&component.name, &v.name) => "input",
                Causality::Parameter if component.start.contains_key(&v.name) => "parameter",
                _ => continue,
            };
            let type_xml = match &v.kind {
                VariableKind::Real(r) => match &r.unit {
                    Some(unit) => format!("<ssc:Real unit=\"{}\"/>", escape(unit.as_str())),
                    None => "<ssc:Real/>".into(),
                },
                VariableKind::Integer(_) => "<ssc:Integer/>".into(),
                VariableKind::Boolean(_) => "<ssc:Boolean/>".into(),
                VariableKind::Enumeration(e) => format!("<ssc:Enumeration name=\"{}\"/>", escape(e.declared_type.as_str())),
                VariableKind::String(_) => continue,
            };
            if let VariableKind::Real(r) = &v.kind {
                if let Some(unit) = r.unit.as_ref().and_then(|u| description.unit_definitions.as_ref()?.units.iter().find(|d| &d.name == u))
                {
                    units.entry(unit.name.clone()).or_insert_with(|| unit_xml(unit));
                }
            }
            if let VariableKind::Enumeration(e) = &v.kind {
                if let Some(items) = description.enumeration_type(&e.declared_type) {
                    let listed: String = items
                        .items
                        .iter()
                        .map(|i| format!("<ssc:Item name=\"{}\" value=\"{}\"/>", escape(i.name.as_str()), i.value))
                        .collect();
                    enumerations.entry(e.declared_type.clone()).or_insert_with(|| {
                        format!("    <ssc:Enumeration name=\"{}\">{listed}</ssc:Enumeration>\n", escape(e.declared_type.as_str()))
                    });
                }
            }
            let _ = writeln!(
                elements,
                "          <ssd:Connector name=\"{}\" kind=\"{kind}\">{type_xml}</ssd:Connector>",
                escape(v.name.as_str())
            );
        }
        elements += "        </ssd:Connectors>\n";
        if !component.start.is_empty() {
            let ssv = format!("resources/{}.ssv", component.name);
            let _ = writeln!(
                elements,
                "        <ssd:ParameterBindings>\n          <ssd:ParameterBinding source=\"{}\"/>\n        </ssd:ParameterBindings>",
                escape(ssv.as_str())
            );
            resources.push((ssv, parameter_set(&component.name, description, &component.start)?.into_bytes()));
        }
        elements += "      </ssd:Component>\n";
        let bytes = std::fs::read(fmu_dir.join(&component.fmu)).map_err(|e| bad(format!("{}: {e}", component.fmu.display())))?;
        resources.push((source, bytes));
    }
    let mut connections = String::new();
    for k in &system.connections {
        let (from_c, from_v) = k.from.split_once('.').ok_or_else(|| bad(format!("`{}` is not `component.variable`", k.from)))?;
        let (to_c, to_v) = k.to.split_once('.').ok_or_else(|| bad(format!("`{}` is not `component.variable`", k.to)))?;
        let _ = writeln!(
            connections,
            "      <ssd:Connection startElement=\"{}\" startConnector=\"{}\" endElement=\"{}\" endConnector=\"{}\"/>",
            escape(from_c),
            escape(from_v),
            escape(to_c),
            escape(to_v)
        );
    }
    let mut ssd = format!("<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n<ssd:SystemStructureDescription {NAMESPACES} {TOOL_NAMESPACES} version=\"1.0\" name=\"{}\" generationTool=\"derating {}\">\n", escape(name), env!("CARGO_PKG_VERSION"));
    // The master's algorithm travels as a tool annotation: SSP itself names none. OMSimulator
    // needs its own annotation, and as the system's first.
    let _ = writeln!(
        ssd,
        "  <ssd:System name=\"{}\">\n    <ssd:Elements>\n{elements}    </ssd:Elements>\n    <ssd:Connections>\n{connections}    </ssd:Connections>\n    <ssd:Annotations>\n      <ssc:Annotation type=\"org.openmodelica\"><oms:Annotations><oms:SimulationInformation><oms:FixedStepMaster description=\"oms-ma\" stepSize=\"{step:?}\"/></oms:SimulationInformation></oms:Annotations></ssc:Annotation>\n      <ssc:Annotation type=\"{ANNOTATION_TYPE}\"><derating:Master xmlns:derating=\"urn:derating\" algorithm=\"{}\"/></ssc:Annotation>\n    </ssd:Annotations>\n  </ssd:System>",
        escape(name),
        system.algorithm.name()
    );
    if !enumerations.is_empty() {
        let _ = writeln!(ssd, "  <ssd:Enumerations>\n{}  </ssd:Enumerations>", enumerations.into_values().collect::<String>());
    }
    if !units.is_empty() {
        let _ = writeln!(ssd, "  <ssd:Units>\n{}  </ssd:Units>", units.into_values().collect::<String>());
    }
    let _ = writeln!(
        ssd,
        "  <ssd:DefaultExperiment startTime=\"0\" stopTime=\"{stop_time:?}\">\n    <ssd:Annotations>\n      <ssc:Annotation type=\"com.opensimulationplatform\"><osp:Algorithm><osp:FixedStepAlgorithm baseStepSize=\"{step:?}\"/></osp:Algorithm></ssc:Annotation>\n      <ssc:Annotation type=\"org.openmodelica\"><oms:Annotations><oms:SimulationInformation resultFile=\"{}_res.mat\" loggingInterval=\"0\" bufferSize=\"10\"/></oms:Annotations></ssc:Annotation>\n    </ssd:Annotations>\n  </ssd:DefaultExperiment>\n</ssd:SystemStructureDescription>",
        escape(name)
    );
    let file = std::fs::File::create(out).map_err(|e| bad(format!("{}: {e}", out.display())))?;
    let mut zip = zip::ZipWriter::new(file);
    let options = zip::write::SimpleFileOptions::default();
    let write_error = |e: &dyn std::fmt::Display| bad(format!("{}: {e}", out.display()));
    zip.start_file("SystemStructure.ssd", options).map_err(|e| write_error(&e))?;
    zip.write_all(ssd.as_bytes()).map_err(|e| write_error(&e))?;
    for (path, bytes) in &resources {
        zip.start_file(path.as_str(), options).map_err(|e| write_error(&e))?;
        zip.write_all(bytes).map_err(|e| write_error(&e))?;
    }
    zip.finish().map_err(|e| write_error(&e))?;
    Ok(())
}

/// `reference` (an FMU's or a parameter set's `source`) as a path inside `base`: relative,
/// and not leaving it through `..` or a link. An SSD names files of its own archive (or, on
/// disk, of its own folder), never `/etc/passwd` or an FMU elsewhere to be loaded.
fn inside(base: &Path, reference: &str) -> Result<PathBuf> {
    let refused = |why: &str| bad(format!("SystemStructure.ssd: the reference `{}` {why}", clip(reference)));
    let relative = Path::new(reference);
    if relative.is_absolute() || reference.contains(':') {
        return Err(refused("is not a path inside the system's archive or folder"));
    }
    let mut depth = 0i32;
    for part in relative.components() {
        match part {
            std::path::Component::ParentDir => depth -= 1,
            std::path::Component::Normal(_) => depth += 1,
            std::path::Component::CurDir => {}
            _ => return Err(refused("is not a path inside the system's archive or folder")),
        }
        if depth < 0 {
            return Err(refused("leaves the system's archive or folder"));
        }
    }
    let path = base.join(relative);
    // A link inside may still point out: where the file exists, its real place must be inside.
    if let (Ok(real), Ok(real_base)) = (std::fs::canonicalize(&path), std::fs::canonicalize(base)) {
        if !real.starts_with(&real_base) {
            return Err(refused("leaves the system's archive or folder through a link"));
        }
    }
    Ok(path)
}

/// A value as a message shows it: at most 60 characters (a 50 MB name is not echoed whole).
pub fn clip(text: &str) -> String {
    match text.char_indices().nth(60) {
        Some((at, _)) => format!("{}...", &text[..at]),
        None => text.to_string(),
    }
}

fn attributes(e: &BytesStart) -> Result<BTreeMap<String, String>> {
    let mut out = BTreeMap::new();
    for a in e.attributes() {
        let a = a.map_err(|e| bad(format!("SystemStructure.ssd: {e}")))?;
        let key = a.key.local_name().as_ref().to_string();
        let value =
            a.normalized_value(quick_xml::XmlVersion::Implicit1_0).map_err(|e| bad(format!("SystemStructure.ssd: {e}")))?.into_owned();
        out.insert(key, value);
    }
    Ok(out)
}

/// The system an SSD describes (one system of FMU components; nested systems, signal
/// dictionaries and parameter mappings are refused by name). FMU sources and .ssv files
/// are read relative to `base`, where the .ssp was unpacked.
pub fn read_ssd(text: &str, base: &Path) -> Result<SystemFile> {
    let mut reader = quick_xml::Reader::from_str(text);
    let mut components: Vec<ComponentFile> = Vec::new();
    let mut connections = Vec::new();
    let mut depth_in_system = 0usize;
    let mut algorithm = crate::master::Algorithm::default();
    loop {
        let event = reader.read_event().map_err(|e| bad(format!("SystemStructure.ssd: {e}")))?;
        let (e, is_start) = match &event {
            Event::Start(e) => (e, true),
            Event::Empty(e) => (e, false),
            Event::End(e) => {
                if e.local_name().as_ref() == "System" {
                    depth_in_system = depth_in_system.saturating_sub(1);
                }
                continue;
            }
            Event::Eof => break,
            _ => continue,
        };
        let name = e.local_name();
        match name.as_ref() {
            "System" => {
                if depth_in_system > 0 {
                    return Err(bad("SystemStructure.ssd: nested <ssd:System> elements are not supported"));
                }
                if is_start {
                    depth_in_system += 1;
                }
            }
            "Component" => {
                let a = attributes(e)?;
                let kind = a.get("type").map(String::as_str).unwrap_or("application/x-fmu-sharedlibrary");
                if kind != "application/x-fmu-sharedlibrary" {
                    return Err(bad(format!("SystemStructure.ssd: component type `{kind}` is not an FMU")));
                }
                let component = a.get("name").ok_or_else(|| bad("SystemStructure.ssd: <ssd:Component> without a name"))?;
                let source = a.get("source").ok_or_else(|| bad(format!("SystemStructure.ssd: component `{component}` has no source")))?;
                inside(base, source)?;
                components.push(ComponentFile { name: component.clone(), fmu: PathBuf::from(source), start: BTreeMap::new() });
            }
            "ParameterBinding" => {
                let a = attributes(e)?;
                let Some(component) = components.last_mut() else {
                    return Err(bad("SystemStructure.ssd: a system-level <ssd:ParameterBinding> is not supported"));
                };
                let source = a
                    .get("source")
                    .ok_or_else(|| bad("SystemStructure.ssd: <ssd:ParameterBinding> without a source (inline values are not supported)"))?;
                let ssv = crate::text_file::read_text(&inside(base, source)?).map_err(|e| bad(format!("{}: {e}", clip(source))))?;
                component.start.extend(read_ssv(&ssv, source)?);
            }
            "Connection" => {
                let a = attributes(e)?;
                let port = |element: &str, connector: &str| -> Result<String> {
                    match (a.get(element), a.get(connector)) {
                        (Some(e), Some(c)) => Ok(format!("{e}.{c}")),
                        _ => Err(bad("SystemStructure.ssd: connections to the system's own connectors are not supported")),
                    }
                };
                connections.push(ConnectionFile { from: port("startElement", "startConnector")?, to: port("endElement", "endConnector")? });
            }
            "Master" => {
                if let Some(name) = attributes(e)?.get("algorithm") {
                    algorithm = crate::master::Algorithm::from_name(name)
                        .ok_or_else(|| bad(format!("SystemStructure.ssd: unknown algorithm `{name}`")))?;
                }
            }
            "SignalDictionary" | "SignalDictionaryReference" | "ParameterMapping" => {
                return Err(bad(format!("SystemStructure.ssd: <ssd:{}> is not supported", name.as_ref())));
            }
            _ => {}
        }
    }
    if components.is_empty() {
        return Err(bad("SystemStructure.ssd: no <ssd:Component>"));
    }
    Ok(SystemFile { algorithm, components, connections })
}

/// The parameters of an .ssv as start values (enumerations by item name).
fn read_ssv(text: &str, source: &str) -> Result<Vec<(String, StartValue)>> {
    let mut reader = quick_xml::Reader::from_str(text);
    let mut out = Vec::new();
    let mut current: Option<String> = None;
    loop {
        let event = reader.read_event().map_err(|e| bad(format!("{source}: {e}")))?;
        let e = match &event {
            Event::Start(e) | Event::Empty(e) => e,
            Event::Eof => break,
            _ => continue,
        };
        let a = attributes(e)?;
        let value = || a.get("value").cloned().ok_or_else(|| bad(format!("{source}: a value without `value`")));
        let parsed = match e.local_name().as_ref() {
            "Parameter" => {
                current = a.get("name").cloned();
                continue;
            }
            "Real" => StartValue::Float(
                value()?.parse().map_err(|_| bad(format!("{source}: `{}` is not a number", value().unwrap_or_default())))?,
            ),
            "Integer" => StartValue::Integer(
                value()?.parse().map_err(|_| bad(format!("{source}: `{}` is not an integer", value().unwrap_or_default())))?,
            ),
            // xs:boolean: true, false, 1 or 0; anything else is no Boolean.
            "Boolean" => StartValue::Boolean(match value()?.as_str() {
                "true" | "1" => true,
                "false" | "0" => false,
                other => return Err(bad(format!("{source}: `{}` is not a Boolean (true, false, 1, 0)", clip(other)))),
            }),
            "String" | "Enumeration" => StartValue::String(value()?),
            _ => continue,
        };
        let name = current.take().ok_or_else(|| bad(format!("{source}: a value outside <ssv:Parameter>")))?;
        out.push((name, parsed));
    }
    Ok(out)
}

/// A system read from a file: TOML, an .ssd, or an .ssp (unpacked into a temporary folder
/// that lives as long as this).
pub struct OpenedSystem {
    pub file: SystemFile,
    /// The folder the components' FMU paths are relative to.
    pub base: PathBuf,
    _unpacked: Option<tempfile::TempDir>,
}

/// A system-file error named after the file it is in, once (it read "x.ssp: system file:
/// x.ssp: system file: ..." when each layer added both).
fn in_file(path: &Path) -> impl Fn(MasterError) -> MasterError + '_ {
    move |e| e.in_file(path)
}

/// Opens a system file by its extension: `.ssp`, `.ssd`, anything else as TOML.
pub fn open_system(path: &Path) -> Result<OpenedSystem> {
    let extension = path.extension().and_then(|e| e.to_str()).map(str::to_ascii_lowercase);
    let read = |p: &Path| crate::text_file::read_text(p).map_err(|e| bad(format!("{}: {e}", p.display())));
    let folder = path.parent().map(Path::to_path_buf).unwrap_or_default();
    match extension.as_deref() {
        Some("ssp") => {
            let unpacked = tempfile::Builder::new()
                .prefix(&crate::scratch::prefix("derating-ssp"))
                .tempdir()
                .map_err(|e| bad(format!("cannot create a temporary folder: {e}")))?;
            crate::importer::unpack_archive(path, unpacked.path())?;
            let file = read_ssd(&read(&unpacked.path().join("SystemStructure.ssd"))?, unpacked.path()).map_err(in_file(path))?;
            Ok(OpenedSystem { file, base: unpacked.path().to_path_buf(), _unpacked: Some(unpacked) })
        }
        Some("ssd") => Ok(OpenedSystem { file: read_ssd(&read(path)?, &folder).map_err(in_file(path))?, base: folder, _unpacked: None }),
        _ => Ok(OpenedSystem { file: SystemFile::parse(&read(path)?).map_err(in_file(path))?, base: folder, _unpacked: None }),
    }
}
