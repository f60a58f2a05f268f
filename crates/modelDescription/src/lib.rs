//! The FMI 2.0 modelDescription.xml schema (Co-Simulation subset plus what every FMU
//! carries) as serde types, written and read with quick-xml; FMI 3.0's in [`fmi3`]. The exporter writes it, the
//! importer reads it: one schema, so a round trip is a test.
//!
//! Attributes are the fields renamed with a leading `@`; child elements keep their FMI names.
//! (Over 600 lines: the schema's types one after another as the XSD has them, their checks
//! and the round-trip tests; one schema reads best in one place.)

use serde::{Deserialize, Serialize};

pub mod fmi3;

#[derive(Debug, thiserror::Error)]
pub enum Error {
    #[error("cannot read modelDescription.xml: {0}")]
    Read(#[from] quick_xml::DeError),
    #[error("cannot write modelDescription.xml: {0}")]
    Write(#[from] quick_xml::SeError),
    #[error("invalid modelDescription.xml: {0}")]
    Invalid(String),
}

#[serde_with::skip_serializing_none]
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(rename = "fmiModelDescription")]
pub struct ModelDescription {
    #[serde(rename = "@fmiVersion")]
    pub fmi_version: String,
    #[serde(rename = "@modelName")]
    pub model_name: String,
    #[serde(rename = "@guid")]
    pub guid: String,
    #[serde(rename = "@description")]
    pub description: Option<String>,
    #[serde(rename = "@author")]
    pub author: Option<String>,
    #[serde(rename = "@version")]
    pub version: Option<String>,
    #[serde(rename = "@generationTool")]
    pub generation_tool: Option<String>,
    #[serde(rename = "@variableNamingConvention")]
    pub variable_naming_convention: Option<String>,
    #[serde(rename = "@numberOfEventIndicators")]
    pub number_of_event_indicators: Option<u32>,
    #[serde(rename = "CoSimulation")]
    pub co_simulation: Option<CoSimulation>,
    #[serde(rename = "ModelExchange", default, skip_serializing)]
    pub model_exchange: Option<IgnoredElement>,
    #[serde(rename = "UnitDefinitions")]
    pub unit_definitions: Option<UnitDefinitions>,
    #[serde(rename = "TypeDefinitions")]
    pub type_definitions: Option<TypeDefinitions>,
    #[serde(rename = "LogCategories")]
    pub log_categories: Option<LogCategories>,
    #[serde(rename = "DefaultExperiment")]
    pub default_experiment: Option<DefaultExperiment>,
    #[serde(rename = "ModelVariables")]
    pub model_variables: ModelVariables,
    #[serde(rename = "ModelStructure")]
    pub model_structure: ModelStructure,
}

/// An element we read past (e.g. ModelExchange in an FMU that offers both kinds).
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct IgnoredElement {}

#[serde_with::skip_serializing_none]
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CoSimulation {
    #[serde(rename = "@modelIdentifier")]
    pub model_identifier: String,
    #[serde(rename = "@needsExecutionTool")]
    pub needs_execution_tool: Option<bool>,
    #[serde(rename = "@canHandleVariableCommunicationStepSize")]
    pub can_handle_variable_communication_step_size: Option<bool>,
    #[serde(rename = "@canInterpolateInputs")]
    pub can_interpolate_inputs: Option<bool>,
    #[serde(rename = "@maxOutputDerivativeOrder")]
    pub max_output_derivative_order: Option<u32>,
    #[serde(rename = "@canRunAsynchronuously")]
    pub can_run_asynchronuously: Option<bool>,
    #[serde(rename = "@canBeInstantiatedOnlyOncePerProcess")]
    pub can_be_instantiated_only_once_per_process: Option<bool>,
    #[serde(rename = "@canNotUseMemoryManagementFunctions")]
    pub can_not_use_memory_management_functions: Option<bool>,
    #[serde(rename = "@canGetAndSetFMUstate")]
    pub can_get_and_set_fmu_state: Option<bool>,
    #[serde(rename = "@canSerializeFMUstate")]
    pub can_serialize_fmu_state: Option<bool>,
    #[serde(rename = "@providesDirectionalDerivative")]
    pub provides_directional_derivative: Option<bool>,
}

#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct UnitDefinitions {
    #[serde(rename = "Unit", default)]
    pub units: Vec<Unit>,
}

#[serde_with::skip_serializing_none]
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Unit {
    #[serde(rename = "@name")]
    pub name: String,
    #[serde(rename = "BaseUnit")]
    pub base_unit: Option<BaseUnit>,
    #[serde(rename = "DisplayUnit", default)]
    pub display_units: Vec<DisplayUnit>,
}

/// Exponents of the SI base units, with factor and offset: value_SI = factor * value + offset.
#[serde_with::skip_serializing_none]
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct BaseUnit {
    #[serde(rename = "@kg")]
    pub kg: Option<i32>,
    #[serde(rename = "@m")]
    pub m: Option<i32>,
    #[serde(rename = "@s")]
    pub s: Option<i32>,
    #[serde(rename = "@A")]
    pub a: Option<i32>,
    #[serde(rename = "@K")]
    pub k: Option<i32>,
    #[serde(rename = "@mol")]
    pub mol: Option<i32>,
    #[serde(rename = "@cd")]
    pub cd: Option<i32>,
    #[serde(rename = "@rad")]
    pub rad: Option<i32>,
    #[serde(rename = "@factor")]
    pub factor: Option<f64>,
    #[serde(rename = "@offset")]
    pub offset: Option<f64>,
}

/// value_display = factor * value_unit + offset.
#[serde_with::skip_serializing_none]
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DisplayUnit {
    #[serde(rename = "@name")]
    pub name: String,
    #[serde(rename = "@factor")]
    pub factor: Option<f64>,
    #[serde(rename = "@offset")]
    pub offset: Option<f64>,
}

impl DisplayUnit {
    /// A value in this display unit as a value in its unit. A relative quantity (a
    /// difference, `relativeQuantity="true"`) takes no offset.
    pub fn to_unit(&self, display: f64, relative: bool) -> f64 {
        let offset = if relative { 0.0 } else { self.offset.unwrap_or(0.0) };
        (display - offset) / self.factor.unwrap_or(1.0)
    }

    /// A value in its unit as a value in this display unit.
    pub fn to_display(&self, value: f64, relative: bool) -> f64 {
        let offset = if relative { 0.0 } else { self.offset.unwrap_or(0.0) };
        self.factor.unwrap_or(1.0) * value + offset
    }
}

#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct TypeDefinitions {
    #[serde(rename = "SimpleType", default)]
    pub simple_types: Vec<SimpleType>,
}

#[serde_with::skip_serializing_none]
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SimpleType {
    #[serde(rename = "@name")]
    pub name: String,
    #[serde(rename = "@description")]
    pub description: Option<String>,
    #[serde(rename = "$value")]
    pub kind: SimpleTypeKind,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum SimpleTypeKind {
    Real(RealType),
    Integer(IntegerType),
    Boolean(Empty),
    String(Empty),
    Enumeration(EnumerationType),
}

#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct Empty {}

#[serde_with::skip_serializing_none]
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct RealType {
    #[serde(rename = "@quantity")]
    pub quantity: Option<String>,
    #[serde(rename = "@unit")]
    pub unit: Option<String>,
    #[serde(rename = "@displayUnit")]
    pub display_unit: Option<String>,
    #[serde(rename = "@min")]
    pub min: Option<f64>,
    #[serde(rename = "@max")]
    pub max: Option<f64>,
}

#[serde_with::skip_serializing_none]
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct IntegerType {
    #[serde(rename = "@quantity")]
    pub quantity: Option<String>,
    #[serde(rename = "@min")]
    pub min: Option<i32>,
    #[serde(rename = "@max")]
    pub max: Option<i32>,
}

#[serde_with::skip_serializing_none]
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct EnumerationType {
    #[serde(rename = "@quantity")]
    pub quantity: Option<String>,
    #[serde(rename = "Item", default)]
    pub items: Vec<EnumerationItem>,
}

#[serde_with::skip_serializing_none]
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EnumerationItem {
    #[serde(rename = "@name")]
    pub name: String,
    #[serde(rename = "@value")]
    pub value: i32,
    #[serde(rename = "@description")]
    pub description: Option<String>,
}

#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct LogCategories {
    #[serde(rename = "Category", default)]
    pub categories: Vec<Category>,
}

#[serde_with::skip_serializing_none]
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Category {
    #[serde(rename = "@name")]
    pub name: String,
    #[serde(rename = "@description")]
    pub description: Option<String>,
}

#[serde_with::skip_serializing_none]
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct DefaultExperiment {
    #[serde(rename = "@startTime")]
    pub start_time: Option<f64>,
    #[serde(rename = "@stopTime")]
    pub stop_time: Option<f64>,
    #[serde(rename = "@tolerance")]
    pub tolerance: Option<f64>,
    #[serde(rename = "@stepSize")]
    pub step_size: Option<f64>,
}

#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct ModelVariables {
    #[serde(rename = "ScalarVariable", default)]
    pub variables: Vec<ScalarVariable>,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "camelCase")]
pub enum Causality {
    Parameter,
    CalculatedParameter,
    Input,
    Output,
    Local,
    Independent,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "camelCase")]
pub enum Variability {
    Constant,
    Fixed,
    Tunable,
    Discrete,
    Continuous,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "camelCase")]
pub enum Initial {
    Exact,
    Approx,
    Calculated,
}

#[serde_with::skip_serializing_none]
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ScalarVariable {
    #[serde(rename = "@name")]
    pub name: String,
    #[serde(rename = "@valueReference")]
    pub value_reference: u32,
    #[serde(rename = "@description")]
    pub description: Option<String>,
    #[serde(rename = "@causality")]
    pub causality: Option<Causality>,
    #[serde(rename = "@variability")]
    pub variability: Option<Variability>,
    #[serde(rename = "@initial")]
    pub initial: Option<Initial>,
    #[serde(rename = "$value")]
    pub kind: VariableKind,
    /// Tool-specific data (FMI 2.0 fmi2VariableVendorAnnotations), kept as tool names.
    #[serde(rename = "Annotations")]
    pub annotations: Option<Annotations>,
}

/// `<Annotations>`: one `<Tool name="...">` per tool; what a tool writes inside is its own.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct Annotations {
    #[serde(rename = "Tool", default)]
    pub tools: Vec<ToolAnnotation>,
}

#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct ToolAnnotation {
    #[serde(rename = "@name")]
    pub name: String,
}

impl ScalarVariable {
    /// FMI 2.0 defaults: causality local, variability continuous.
    pub fn causality(&self) -> Causality {
        self.causality.unwrap_or(Causality::Local)
    }
    pub fn variability(&self) -> Variability {
        self.variability.unwrap_or(Variability::Continuous)
    }
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum VariableKind {
    Real(RealVariable),
    Integer(IntegerVariable),
    Boolean(BooleanVariable),
    String(StringVariable),
    Enumeration(EnumerationVariable),
}

#[serde_with::skip_serializing_none]
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct RealVariable {
    #[serde(rename = "@declaredType")]
    pub declared_type: Option<String>,
    #[serde(rename = "@unit")]
    pub unit: Option<String>,
    #[serde(rename = "@displayUnit")]
    pub display_unit: Option<String>,
    /// True for a difference (a temperature difference in K takes no offset to degC).
    #[serde(rename = "@relativeQuantity")]
    pub relative_quantity: Option<bool>,
    #[serde(rename = "@min")]
    pub min: Option<f64>,
    #[serde(rename = "@max")]
    pub max: Option<f64>,
    #[serde(rename = "@start")]
    pub start: Option<f64>,
}

#[serde_with::skip_serializing_none]
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct IntegerVariable {
    #[serde(rename = "@declaredType")]
    pub declared_type: Option<String>,
    #[serde(rename = "@min")]
    pub min: Option<i32>,
    #[serde(rename = "@max")]
    pub max: Option<i32>,
    #[serde(rename = "@start")]
    pub start: Option<i32>,
}

#[serde_with::skip_serializing_none]
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct BooleanVariable {
    #[serde(rename = "@declaredType")]
    pub declared_type: Option<String>,
    #[serde(rename = "@start")]
    pub start: Option<bool>,
}

#[serde_with::skip_serializing_none]
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct StringVariable {
    #[serde(rename = "@declaredType")]
    pub declared_type: Option<String>,
    #[serde(rename = "@start")]
    pub start: Option<String>,
}

#[serde_with::skip_serializing_none]
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct EnumerationVariable {
    #[serde(rename = "@declaredType")]
    pub declared_type: String,
    #[serde(rename = "@min")]
    pub min: Option<i32>,
    #[serde(rename = "@max")]
    pub max: Option<i32>,
    #[serde(rename = "@start")]
    pub start: Option<i32>,
}

#[serde_with::skip_serializing_none]
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct ModelStructure {
    #[serde(rename = "Outputs")]
    pub outputs: Option<Unknowns>,
    #[serde(rename = "Derivatives")]
    pub derivatives: Option<Unknowns>,
    #[serde(rename = "InitialUnknowns")]
    pub initial_unknowns: Option<Unknowns>,
}

#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct Unknowns {
    #[serde(rename = "Unknown", default)]
    pub unknowns: Vec<Unknown>,
}

/// `index` is 1-based into ModelVariables; `dependencies` lists 1-based indices too. An
/// absent list means "depends on everything", an empty one "depends on no input".
#[serde_with::skip_serializing_none]
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Unknown {
    #[serde(rename = "@index")]
    pub index: u32,
    #[serde(rename = "@dependencies", default, skip_serializing_if = "Option::is_none", with = "index_list")]
    pub dependencies: Option<Vec<u32>>,
}

pub(crate) mod index_list {
    use serde::{Deserialize, Deserializer, Serializer};

    pub fn serialize<S: Serializer>(value: &Option<Vec<u32>>, s: S) -> Result<S::Ok, S::Error> {
        match value {
            Some(list) => s.serialize_str(&list.iter().map(u32::to_string).collect::<Vec<_>>().join(" ")),
            None => s.serialize_none(),
        }
    }

    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<Option<Vec<u32>>, D::Error> {
        let text: Option<String> = Option::deserialize(d)?;
        text.map(|t| t.split_whitespace().map(|n| n.parse::<u32>().map_err(serde::de::Error::custom)).collect()).transpose()
    }
}

/// The `fmiVersion` of modelDescription.xml text, read before the text is parsed as one
/// version's schema.
pub fn fmi_version(xml: &str) -> Result<String, Error> {
    #[derive(Deserialize)]
    struct Root {
        #[serde(rename = "@fmiVersion")]
        fmi_version: String,
    }
    Ok(quick_xml::de::from_str::<Root>(xml)?.fmi_version)
}

/// modelDescription.xml text of either FMI version (UTF-8, with declaration, indented).
pub(crate) fn write_xml(description: &impl Serialize) -> Result<String, Error> {
    let mut body = String::new();
    let mut serializer = quick_xml::se::Serializer::new(&mut body);
    serializer.indent(' ', 2);
    description.serialize(serializer)?;
    Ok(format!("<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n{body}\n"))
}

/// A unit (and display unit) that `place` names is defined in `units`.
pub(crate) fn check_unit(place: &str, units: &[Unit], unit: &Option<String>, display: &Option<String>) -> Result<(), Error> {
    let Some(unit) = unit else {
        return match display {
            Some(d) => Err(Error::Invalid(format!("{place}: displayUnit `{d}` without a unit"))),
            None => Ok(()),
        };
    };
    let Some(definition) = units.iter().find(|u| &u.name == unit) else {
        return Err(Error::Invalid(format!("{place}: unit `{unit}` is not defined in <UnitDefinitions>")));
    };
    match display {
        Some(d) if !definition.display_units.iter().any(|du| &du.name == d) => {
            Err(Error::Invalid(format!("{place}: displayUnit `{d}` is not defined for unit `{unit}`")))
        }
        _ => Ok(()),
    }
}

impl ModelDescription {
    /// Parses modelDescription.xml text.
    pub fn from_xml(xml: &str) -> Result<Self, Error> {
        let md: ModelDescription = quick_xml::de::from_str(xml)?;
        md.check()?;
        Ok(md)
    }

    /// Writes modelDescription.xml text (UTF-8, with declaration, indented).
    pub fn to_xml(&self) -> Result<String, Error> {
        write_xml(self)
    }

    /// Structural checks an importer relies on: unique names, ModelStructure indices in range.
    pub fn check(&self) -> Result<(), Error> {
        let vars = &self.model_variables.variables;
        let mut names = std::collections::HashSet::new();
        for v in vars {
            if !names.insert(v.name.as_str()) {
                return Err(Error::Invalid(format!("variable name `{}` appears twice", v.name)));
            }
        }
        self.check_units()?;
        let n = vars.len() as u32;
        let lists = [&self.model_structure.outputs, &self.model_structure.derivatives, &self.model_structure.initial_unknowns];
        for unknown in lists.into_iter().flatten().flat_map(|u| &u.unknowns) {
            let in_range = |i: &u32| (1..=n).contains(i);
            if !in_range(&unknown.index) || !unknown.dependencies.iter().flatten().all(in_range) {
                return Err(Error::Invalid(format!("ModelStructure index out of range in Unknown {}", unknown.index)));
            }
        }
        Ok(())
    }

    /// Every unit a variable or type uses is defined in UnitDefinitions, and so is every
    /// display unit it names (FMI 2.0, 2.2.2).
    fn check_units(&self) -> Result<(), Error> {
        let units = self.unit_definitions.as_ref().map_or(&[][..], |u| u.units.as_slice());
        for t in self.type_definitions.iter().flat_map(|t| &t.simple_types) {
            if let SimpleTypeKind::Real(r) = &t.kind {
                check_unit(&format!("<SimpleType name=\"{}\">", t.name), units, &r.unit, &r.display_unit)?;
            }
        }
        for v in &self.model_variables.variables {
            if let VariableKind::Real(r) = &v.kind {
                check_unit(&format!("<ScalarVariable name=\"{}\">", v.name), units, &r.unit, &r.display_unit)?;
            }
        }
        Ok(())
    }

    /// The enumeration type `type_name` of the TypeDefinitions.
    pub fn enumeration_type(&self, type_name: &str) -> Option<&EnumerationType> {
        self.type_definitions.as_ref()?.simple_types.iter().find(|t| t.name == type_name).and_then(|t| match &t.kind {
            SimpleTypeKind::Enumeration(e) => Some(e),
            _ => None,
        })
    }

    /// The value of item `item` of the enumeration type `type_name`.
    pub fn enumeration_value(&self, type_name: &str, item: &str) -> Option<i32> {
        self.enumeration_type(type_name)?.items.iter().find(|i| i.name == item).map(|i| i.value)
    }

    /// The display unit `display` of unit `unit` as the unit definitions declare it.
    pub fn display_unit(&self, unit: &str, display: &str) -> Option<&DisplayUnit> {
        let units = self.unit_definitions.as_ref()?;
        units.units.iter().find(|u| u.name == unit)?.display_units.iter().find(|d| d.name == display)
    }

    pub fn variable(&self, name: &str) -> Option<&ScalarVariable> {
        self.model_variables.variables.iter().find(|v| v.name == name)
    }

    /// Output variables that depend directly on at least one input (direct feedthrough).
    pub fn feedthrough(&self, output_name: &str) -> Option<Vec<&ScalarVariable>> {
        let index = self.model_variables.variables.iter().position(|v| v.name == output_name)? as u32 + 1;
        let unknown = self.model_structure.outputs.as_ref()?.unknowns.iter().find(|u| u.index == index)?;
        let vars = &self.model_variables.variables;
        Some(match &unknown.dependencies {
            Some(deps) => deps.iter().map(|&i| &vars[i as usize - 1]).filter(|v| v.causality() == Causality::Input).collect(),
            None => vars.iter().filter(|v| v.causality() == Causality::Input).collect(),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const SAMPLE: &str = r#"<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="Lag" guid="{1234}" generationTool="hand" numberOfEventIndicators="0">
  <CoSimulation modelIdentifier="lag" canHandleVariableCommunicationStepSize="true" canGetAndSetFMUstate="false"/>
  <UnitDefinitions>
    <Unit name="K"><BaseUnit K="1"/><DisplayUnit name="degC" offset="-273.15"/></Unit>
  </UnitDefinitions>
  <TypeDefinitions>
    <SimpleType name="Mode"><Enumeration><Item name="a" value="1"/><Item name="b" value="2"/></Enumeration></SimpleType>
  </TypeDefinitions>
  <LogCategories><Category name="logAll" description="everything"/></LogCategories>
  <DefaultExperiment startTime="0" stopTime="10" stepSize="0.1"/>
  <ModelVariables>
    <ScalarVariable name="u" valueReference="0" causality="input" variability="continuous"><Real start="1" unit="K"/></ScalarVariable>
    <ScalarVariable name="y" valueReference="1" causality="output"><Real/></ScalarVariable>
    <ScalarVariable name="mode" valueReference="2" causality="parameter" variability="fixed"><Enumeration declaredType="Mode" start="1"/></ScalarVariable>
    <ScalarVariable name="on" valueReference="3" causality="parameter" variability="fixed"><Boolean start="true"/></ScalarVariable>
  </ModelVariables>
  <ModelStructure>
    <Outputs><Unknown index="2" dependencies="1"/></Outputs>
    <InitialUnknowns><Unknown index="2" dependencies=""/></InitialUnknowns>
  </ModelStructure>
</fmiModelDescription>"#;

    #[test]
    fn reads_a_hand_written_description() {
        let md = ModelDescription::from_xml(SAMPLE).unwrap();
        assert_eq!(md.co_simulation.as_ref().unwrap().model_identifier, "lag");
        assert_eq!(md.model_variables.variables.len(), 4);
        assert!(matches!(md.model_variables.variables[0].kind, VariableKind::Real(RealVariable { start: Some(s), .. }) if s == 1.0));
        assert!(matches!(&md.model_variables.variables[2].kind, VariableKind::Enumeration(e) if e.declared_type == "Mode"));
        assert_eq!(md.variable("y").unwrap().causality(), Causality::Output);
        // Attributes left out are None, and stay out when written.
        assert!(md.description.is_none() && md.variable("y").unwrap().description.is_none());
        assert!(matches!(md.model_variables.variables[1].kind, VariableKind::Real(RealVariable { start: None, unit: None, .. })));
        assert!(!md.to_xml().unwrap().contains("description=\"\""));
        let outputs = md.model_structure.outputs.as_ref().unwrap();
        assert_eq!(outputs.unknowns[0].dependencies, Some(vec![1]));
        assert_eq!(md.model_structure.initial_unknowns.as_ref().unwrap().unknowns[0].dependencies, Some(vec![]));
        assert_eq!(md.feedthrough("y").unwrap()[0].name, "u");
        let display = &md.unit_definitions.as_ref().unwrap().units[0].display_units[0];
        assert_eq!(display.offset, Some(-273.15));
    }

    #[test]
    fn annotations_inside_a_variable_are_read_and_kept() {
        let xml = SAMPLE.replace(
            r#"<Boolean start="true"/></ScalarVariable>"#,
            r#"<Boolean start="true"/><Annotations><Tool name="Dymola"><Data a="1"/></Tool></Annotations></ScalarVariable>"#,
        );
        let md = ModelDescription::from_xml(&xml).unwrap();
        assert_eq!(md.variable("on").unwrap().annotations.as_ref().unwrap().tools[0].name, "Dymola");
        assert_eq!(ModelDescription::from_xml(&md.to_xml().unwrap()).unwrap(), md);
    }

    #[test]
    fn units_used_must_be_defined() {
        let undefined = SAMPLE.replace(r#"<Real start="1" unit="K"/>"#, r#"<Real start="1" unit="rad/s"/>"#);
        let err = ModelDescription::from_xml(&undefined).unwrap_err().to_string();
        assert!(err.contains(r#"<ScalarVariable name="u">"#) && err.contains("`rad/s` is not defined"), "{err}");
        let display = SAMPLE.replace(r#"<Real start="1" unit="K"/>"#, r#"<Real start="1" unit="K" displayUnit="degF"/>"#);
        let err = ModelDescription::from_xml(&display).unwrap_err().to_string();
        assert!(err.contains("displayUnit `degF`"), "{err}");
    }

    #[test]
    fn round_trip_is_lossless() {
        let md = ModelDescription::from_xml(SAMPLE).unwrap();
        let xml = md.to_xml().unwrap();
        let back = ModelDescription::from_xml(&xml).unwrap();
        assert_eq!(md, back, "{xml}");
    }

    #[test]
    fn malformed_xml_is_an_error_not_a_panic() {
        for bad in [
            "",
            "<fmiModelDescription",
            "<fmiModelDescription fmiVersion=\"2.0\"/>",
            &SAMPLE.replace("index=\"2\" dependencies=\"1\"", "index=\"9\""),
        ] {
            assert!(ModelDescription::from_xml(bad).is_err(), "{bad}");
        }
    }
}
