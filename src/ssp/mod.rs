//! SSP 1.0 (System Structure and Parameterization): a system of FMUs as one file that system
//! tools open. `write_ssp` turns a system file and its FMUs into `LapSystem.ssp`
//! (SystemStructure.ssd, a parameter set per component as .ssv, the FMUs under resources/);
//! `read_ssd` turns an SSD back into the master's system file, so `run-system` takes .ssp,
//! .ssd and TOML alike.
//!
//! Connectors are every output of a component and its connected inputs (an SSP importer
//! sets every input connector it knows, so an unconnected one would be driven to zero);
//! String connectors are left out, which some tools cannot take.

mod xml;

use std::collections::BTreeMap;
use std::io::Write as _;
use std::path::{Path, PathBuf};

use model_description::{Causality, ModelDescription, ScalarVariable, Unit, VariableKind};
use quick_xml::events::{BytesStart, Event};
use xml::{AnnotationContent, ConnectorType, ParameterValue};

use crate::importer::read_model_description;
use crate::master::{ComponentFile, ConnectionFile, MasterError, Result, StartValue, SystemFile};

/// The type of the annotation that carries the master's algorithm.
const ANNOTATION_TYPE: &str = "org.derating.master";

fn bad(message: impl Into<String>) -> MasterError {
    MasterError::SystemFile(message.into())
}

/// A component's start values as an SSP parameter set (.ssv); enumerations by item name.
fn parameter_set(name: &str, description: &ModelDescription, starts: &BTreeMap<String, StartValue>) -> Result<xml::ParameterSet> {
    let mut parameters = Vec::new();
    for (variable, value) in starts {
        let v = description.variable(variable).ok_or_else(|| bad(format!("{name}: no variable `{variable}`")))?;
        let value = match (&v.kind, value) {
            (VariableKind::Real(_), StartValue::Float(f)) => ParameterValue::Real { value: *f },
            (VariableKind::Real(_), StartValue::Integer(i)) => ParameterValue::Real { value: *i as f64 },
            (VariableKind::Integer(_), StartValue::Integer(i)) => ParameterValue::Integer { value: *i },
            (VariableKind::Boolean(_), StartValue::Boolean(b)) => ParameterValue::Boolean { value: *b },
            (VariableKind::String(_), StartValue::String(s)) => ParameterValue::String { value: s.clone() },
            (VariableKind::Enumeration(_), StartValue::String(item)) => ParameterValue::Enumeration { value: item.clone() },
            (VariableKind::Enumeration(e), StartValue::Integer(i)) => {
                let item = enumeration_item(description, &e.declared_type, *i)
                    .ok_or_else(|| bad(format!("{name}.{variable}: {i} is no item of {}", e.declared_type)))?;
                ParameterValue::Enumeration { value: item }
            }
            _ => return Err(bad(format!("{name}.{variable}: a start value of the wrong type"))),
        };
        parameters.push(xml::Parameter { name: variable.clone(), value });
    }
    Ok(xml::ParameterSet::new(name, parameters))
}

fn enumeration_item(description: &ModelDescription, type_name: &str, value: i64) -> Option<String> {
    description.enumeration_type(type_name)?.items.iter().find(|i| i64::from(i.value) == value).map(|i| i.name.clone())
}

fn ssp_unit(unit: &Unit) -> xml::Unit {
    // Exponents of zero are left out, as FMI leaves them out.
    let nonzero = |e: Option<i32>| e.filter(|&e| e != 0);
    let base_unit = unit.base_unit.as_ref().map_or_else(model_description::BaseUnit::default, |b| model_description::BaseUnit {
        kg: nonzero(b.kg),
        m: nonzero(b.m),
        s: nonzero(b.s),
        a: nonzero(b.a),
        k: nonzero(b.k),
        mol: nonzero(b.mol),
        cd: nonzero(b.cd),
        rad: nonzero(b.rad),
        ..b.clone()
    });
    xml::Unit { name: unit.name.clone(), base_unit }
}

/// The connector of a variable in the component's SSD element, if it gets one: every
/// output, the connected inputs, the parameters given start values; no Strings.
fn connector(v: &ScalarVariable, connected: bool, has_start: bool) -> Option<xml::Connector> {
    let kind = match v.causality() {
        Causality::Output => "output",
        Causality::Input if connected => "input",
        Causality::Parameter if has_start => "parameter",
        _ => return None,
    };
    let type_ = match &v.kind {
        VariableKind::Real(r) => ConnectorType::Real { unit: r.unit.clone() },
        VariableKind::Integer(_) => ConnectorType::Integer,
        VariableKind::Boolean(_) => ConnectorType::Boolean,
        VariableKind::Enumeration(e) => ConnectorType::Enumeration { name: e.declared_type.clone() },
        VariableKind::String(_) => return None,
    };
    Some(xml::Connector { name: v.name.clone(), kind, type_ })
}

fn split_port(port: &str) -> Result<(String, String)> {
    let (component, variable) = port.split_once('.').ok_or_else(|| bad(format!("`{port}` is not `component.variable`")))?;
    Ok((component.to_string(), variable.to_string()))
}

/// Writes `out` (an .ssp): the system's components with their FMUs from `fmu_dir`, their
/// connectors and connections, units, enumerations, the default experiment (stop time and
/// communication step, also as the fixed-step masters of libcosim and OMSimulator read
/// them) and a parameter set per component that has start values.
pub fn write_ssp(name: &str, system: &SystemFile, fmu_dir: &Path, out: &Path, stop_time: f64, step: f64) -> Result<()> {
    let descriptions: Vec<ModelDescription> =
        system.components.iter().map(|c| read_model_description(&fmu_dir.join(&c.fmu))).collect::<std::result::Result<_, _>>()?;
    let connected = |component: &str, variable: &str| system.connections.iter().any(|k| k.to == format!("{component}.{variable}"));
    let mut components = Vec::new();
    let mut units: BTreeMap<String, xml::Unit> = BTreeMap::new();
    let mut enumerations: BTreeMap<String, xml::Enumeration> = BTreeMap::new();
    let mut resources: Vec<(String, Vec<u8>)> = Vec::new();
    for (component, description) in system.components.iter().zip(&descriptions) {
        let file_name =
            component.fmu.file_name().and_then(|f| f.to_str()).ok_or_else(|| bad(format!("{}: no FMU file name", component.name)))?;
        let source = format!("resources/{file_name}");
        let mut connectors = Vec::new();
        for v in &description.model_variables.variables {
            let Some(c) = connector(v, connected(&component.name, &v.name), component.start.contains_key(&v.name)) else { continue };
            if let VariableKind::Real(r) = &v.kind {
                if let Some(unit) = r.unit.as_ref().and_then(|u| description.unit_definitions.as_ref()?.units.iter().find(|d| &d.name == u))
                {
                    units.entry(unit.name.clone()).or_insert_with(|| ssp_unit(unit));
                }
            }
            if let VariableKind::Enumeration(e) = &v.kind {
                if let Some(declared) = description.enumeration_type(&e.declared_type) {
                    enumerations.entry(e.declared_type.clone()).or_insert_with(|| xml::Enumeration {
                        name: e.declared_type.clone(),
                        items: declared.items.iter().map(|i| xml::Item { name: i.name.clone(), value: i64::from(i.value) }).collect(),
                    });
                }
            }
            connectors.push(c);
        }
        let parameter_bindings = if component.start.is_empty() {
            None
        } else {
            let ssv = format!("resources/{}.ssv", component.name);
            let set = parameter_set(&component.name, description, &component.start)?;
            resources.push((ssv.clone(), xml::to_xml(&set).map_err(|e| bad(e.to_string()))?.into_bytes()));
            Some(xml::ParameterBindings { binding: xml::ParameterBinding { source: ssv } })
        };
        components.push(xml::Component {
            name: component.name.clone(),
            mime_type: "application/x-fmu-sharedlibrary",
            source: source.clone(),
            connectors: xml::Connectors { connectors },
            parameter_bindings,
        });
        let bytes = std::fs::read(fmu_dir.join(&component.fmu)).map_err(|e| bad(format!("{}: {e}", component.fmu.display())))?;
        resources.push((source, bytes));
    }
    let mut connections = Vec::new();
    for k in &system.connections {
        let ((start_element, start_connector), (end_element, end_connector)) = (split_port(&k.from)?, split_port(&k.to)?);
        connections.push(xml::Connection { start_element, start_connector, end_element, end_connector });
    }
    // The master's algorithm travels as a tool annotation: SSP itself names none. OMSimulator
    // needs its own annotation, and as the system's first.
    let oms_master = xml::OmsSimulationInformation {
        fixed_step_master: Some(xml::OmsFixedStepMaster { description: "oms-ma", step_size: step }),
        ..Default::default()
    };
    let system_annotations = vec![
        xml::Annotation { type_: "org.openmodelica", content: AnnotationContent::Oms { simulation_information: oms_master } },
        xml::Annotation {
            type_: ANNOTATION_TYPE,
            content: AnnotationContent::Master { namespace: "urn:derating", algorithm: system.algorithm.name() },
        },
    ];
    let oms_results = xml::OmsSimulationInformation {
        result_file: Some(format!("{name}_res.mat")),
        logging_interval: Some("0"),
        buffer_size: Some("10"),
        fixed_step_master: None,
    };
    let experiment_annotations = vec![
        xml::Annotation {
            type_: "com.opensimulationplatform",
            content: AnnotationContent::Osp { fixed_step: xml::OspFixedStep { base_step_size: step } },
        },
        xml::Annotation { type_: "org.openmodelica", content: AnnotationContent::Oms { simulation_information: oms_results } },
    ];
    let mut ssd = xml::SystemStructure::new(
        name,
        xml::System {
            name: name.to_string(),
            elements: xml::Elements { components },
            connections: xml::Connections { connections },
            annotations: xml::Annotations { annotations: system_annotations },
        },
        xml::DefaultExperiment { start_time: 0.0, stop_time, annotations: xml::Annotations { annotations: experiment_annotations } },
    );
    ssd.enumerations = (!enumerations.is_empty()).then(|| xml::Enumerations { enumerations: enumerations.into_values().collect() });
    ssd.units = (!units.is_empty()).then(|| xml::Units { units: units.into_values().collect() });
    let ssd = xml::to_xml(&ssd).map_err(|e| bad(e.to_string()))?;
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
