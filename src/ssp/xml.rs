//! The SSP 1.0 documents `write_ssp` writes, as serde types (quick-xml writes them): the
//! system structure (SystemStructure.ssd) and a component's parameter set (.ssv). Only what
//! this project writes is declared; `read_ssd` reads any SSD event by event.

use serde::Serialize;

const SSC: &str = "http://ssp-standard.org/SSP1/SystemStructureCommon";
const SSD: &str = "http://ssp-standard.org/SSP1/SystemStructureDescription";
const SSV: &str = "http://ssp-standard.org/SSP1/SystemStructureParameterValues";
/// The tools' own annotations' namespaces, declared on the root where those tools look
/// (libcosim's parser matches the `osp:` prefix literally).
const OSP: &str = "http://opensimulationplatform.com/SSP/OSPAnnotations";
const OMS: &str = "https://raw.githubusercontent.com/OpenModelica/OMSimulator/master/schema/oms.xsd";

#[serde_with::skip_serializing_none]
#[derive(Serialize)]
#[serde(rename = "ssd:SystemStructureDescription")]
pub struct SystemStructure {
    #[serde(rename = "@xmlns:ssc")]
    ssc: &'static str,
    #[serde(rename = "@xmlns:ssd")]
    ssd: &'static str,
    #[serde(rename = "@xmlns:ssv")]
    ssv: &'static str,
    #[serde(rename = "@xmlns:osp")]
    osp: &'static str,
    #[serde(rename = "@xmlns:oms")]
    oms: &'static str,
    #[serde(rename = "@version")]
    version: &'static str,
    #[serde(rename = "@name")]
    name: String,
    #[serde(rename = "@generationTool")]
    generation_tool: String,
    #[serde(rename = "ssd:System")]
    pub system: System,
    #[serde(rename = "ssd:Enumerations")]
    pub enumerations: Option<Enumerations>,
    #[serde(rename = "ssd:Units")]
    pub units: Option<Units>,
    #[serde(rename = "ssd:DefaultExperiment")]
    pub default_experiment: DefaultExperiment,
}

impl SystemStructure {
    pub fn new(name: &str, system: System, default_experiment: DefaultExperiment) -> Self {
        Self {
            ssc: SSC,
            ssd: SSD,
            ssv: SSV,
            osp: OSP,
            oms: OMS,
            version: "1.0",
            name: name.to_string(),
            generation_tool: format!("derating {}", env!("CARGO_PKG_VERSION")),
            system,
            enumerations: None,
            units: None,
            default_experiment,
        }
    }
}

#[derive(Serialize)]
pub struct System {
    #[serde(rename = "@name")]
    pub name: String,
    #[serde(rename = "ssd:Elements")]
    pub elements: Elements,
    #[serde(rename = "ssd:Connections")]
    pub connections: Connections,
    #[serde(rename = "ssd:Annotations")]
    pub annotations: Annotations,
}

#[derive(Serialize)]
pub struct Elements {
    #[serde(rename = "ssd:Component")]
    pub components: Vec<Component>,
}

#[serde_with::skip_serializing_none]
#[derive(Serialize)]
pub struct Component {
    #[serde(rename = "@name")]
    pub name: String,
    #[serde(rename = "@type")]
    pub mime_type: &'static str,
    #[serde(rename = "@source")]
    pub source: String,
    #[serde(rename = "ssd:Connectors")]
    pub connectors: Connectors,
    #[serde(rename = "ssd:ParameterBindings")]
    pub parameter_bindings: Option<ParameterBindings>,
}

#[derive(Serialize)]
pub struct Connectors {
    #[serde(rename = "ssd:Connector")]
    pub connectors: Vec<Connector>,
}

#[derive(Serialize)]
pub struct Connector {
    #[serde(rename = "@name")]
    pub name: String,
    #[serde(rename = "@kind")]
    pub kind: &'static str,
    #[serde(rename = "$value")]
    pub type_: ConnectorType,
}

#[serde_with::skip_serializing_none]
#[derive(Serialize)]
pub enum ConnectorType {
    #[serde(rename = "ssc:Real")]
    Real {
        #[serde(rename = "@unit")]
        unit: Option<String>,
    },
    #[serde(rename = "ssc:Integer")]
    Integer,
    #[serde(rename = "ssc:Boolean")]
    Boolean,
    #[serde(rename = "ssc:Enumeration")]
    Enumeration {
        #[serde(rename = "@name")]
        name: String,
    },
}

#[derive(Serialize)]
pub struct ParameterBindings {
    #[serde(rename = "ssd:ParameterBinding")]
    pub binding: ParameterBinding,
}

#[derive(Serialize)]
pub struct ParameterBinding {
    #[serde(rename = "@source")]
    pub source: String,
}

#[derive(Serialize)]
pub struct Connections {
    #[serde(rename = "ssd:Connection")]
    pub connections: Vec<Connection>,
}

#[derive(Serialize)]
pub struct Connection {
    #[serde(rename = "@startElement")]
    pub start_element: String,
    #[serde(rename = "@startConnector")]
    pub start_connector: String,
    #[serde(rename = "@endElement")]
    pub end_element: String,
    #[serde(rename = "@endConnector")]
    pub end_connector: String,
}

#[derive(Serialize)]
pub struct Annotations {
    #[serde(rename = "ssc:Annotation")]
    pub annotations: Vec<Annotation>,
}

#[derive(Serialize)]
pub struct Annotation {
    #[serde(rename = "@type")]
    pub type_: &'static str,
    #[serde(rename = "$value")]
    pub content: AnnotationContent,
}

/// What the tools' annotations hold: OMSimulator's, libcosim's (OSP) and the master's own.
#[derive(Serialize)]
pub enum AnnotationContent {
    #[serde(rename = "oms:Annotations")]
    Oms {
        #[serde(rename = "oms:SimulationInformation")]
        simulation_information: OmsSimulationInformation,
    },
    #[serde(rename = "osp:Algorithm")]
    Osp {
        #[serde(rename = "osp:FixedStepAlgorithm")]
        fixed_step: OspFixedStep,
    },
    #[serde(rename = "derating:Master")]
    Master {
        #[serde(rename = "@xmlns:derating")]
        namespace: &'static str,
        #[serde(rename = "@algorithm")]
        algorithm: &'static str,
    },
}

/// OMSimulator's simulation information: in the system, its fixed-step master; in the
/// default experiment, its result file settings.
#[serde_with::skip_serializing_none]
#[derive(Serialize, Default)]
pub struct OmsSimulationInformation {
    #[serde(rename = "@resultFile")]
    pub result_file: Option<String>,
    #[serde(rename = "@loggingInterval")]
    pub logging_interval: Option<&'static str>,
    #[serde(rename = "@bufferSize")]
    pub buffer_size: Option<&'static str>,
    #[serde(rename = "oms:FixedStepMaster")]
    pub fixed_step_master: Option<OmsFixedStepMaster>,
}

#[derive(Serialize)]
pub struct OmsFixedStepMaster {
    #[serde(rename = "@description")]
    pub description: &'static str,
    #[serde(rename = "@stepSize")]
    pub step_size: f64,
}

#[derive(Serialize)]
pub struct OspFixedStep {
    #[serde(rename = "@baseStepSize")]
    pub base_step_size: f64,
}

#[derive(Serialize)]
pub struct Enumerations {
    #[serde(rename = "ssc:Enumeration")]
    pub enumerations: Vec<Enumeration>,
}

#[derive(Serialize)]
pub struct Enumeration {
    #[serde(rename = "@name")]
    pub name: String,
    #[serde(rename = "ssc:Item")]
    pub items: Vec<Item>,
}

#[derive(Serialize)]
pub struct Item {
    #[serde(rename = "@name")]
    pub name: String,
    #[serde(rename = "@value")]
    pub value: i64,
}

#[derive(Serialize)]
pub struct Units {
    #[serde(rename = "ssc:Unit")]
    pub units: Vec<Unit>,
}

#[derive(Serialize)]
pub struct Unit {
    #[serde(rename = "@name")]
    pub name: String,
    /// The same attributes as FMI's BaseUnit (SI exponents, factor, offset).
    #[serde(rename = "ssc:BaseUnit")]
    pub base_unit: model_description::BaseUnit,
}

#[derive(Serialize)]
pub struct DefaultExperiment {
    #[serde(rename = "@startTime")]
    pub start_time: f64,
    #[serde(rename = "@stopTime")]
    pub stop_time: f64,
    #[serde(rename = "ssd:Annotations")]
    pub annotations: Annotations,
}

#[derive(Serialize)]
#[serde(rename = "ssv:ParameterSet")]
pub struct ParameterSet {
    #[serde(rename = "@xmlns:ssc")]
    ssc: &'static str,
    #[serde(rename = "@xmlns:ssd")]
    ssd: &'static str,
    #[serde(rename = "@xmlns:ssv")]
    ssv: &'static str,
    #[serde(rename = "@version")]
    version: &'static str,
    #[serde(rename = "@name")]
    name: String,
    #[serde(rename = "ssv:Parameters")]
    pub parameters: Parameters,
}

impl ParameterSet {
    pub fn new(name: &str, parameters: Vec<Parameter>) -> Self {
        Self { ssc: SSC, ssd: SSD, ssv: SSV, version: "1.0", name: name.to_string(), parameters: Parameters { parameters } }
    }
}

#[derive(Serialize)]
pub struct Parameters {
    #[serde(rename = "ssv:Parameter")]
    pub parameters: Vec<Parameter>,
}

#[derive(Serialize)]
pub struct Parameter {
    #[serde(rename = "@name")]
    pub name: String,
    #[serde(rename = "$value")]
    pub value: ParameterValue,
}

#[derive(Serialize)]
pub enum ParameterValue {
    #[serde(rename = "ssv:Real")]
    Real {
        #[serde(rename = "@value")]
        value: f64,
    },
    #[serde(rename = "ssv:Integer")]
    Integer {
        #[serde(rename = "@value")]
        value: i64,
    },
    #[serde(rename = "ssv:Boolean")]
    Boolean {
        #[serde(rename = "@value")]
        value: bool,
    },
    #[serde(rename = "ssv:String")]
    String {
        #[serde(rename = "@value")]
        value: String,
    },
    #[serde(rename = "ssv:Enumeration")]
    Enumeration {
        #[serde(rename = "@value")]
        value: String,
    },
}

/// A document as UTF-8 XML with its declaration, indented.
pub fn to_xml(document: &impl Serialize) -> Result<String, quick_xml::SeError> {
    let mut body = String::new();
    let mut serializer = quick_xml::se::Serializer::new(&mut body);
    serializer.indent(' ', 2);
    document.serialize(serializer)?;
    Ok(format!("<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n{body}\n"))
}
