//! The FMI 3.0 modelDescription.xml schema, as far as Co-Simulation FMUs of scalar variables
//! use it: written by the exporter for its FMI 3.0 FMUs, read by the importer for any FMI 3.0
//! Co-Simulation FMU. What is not read (array dimensions' contents, clocks' timing,
//! terminals) is refused where it matters, by the importer, naming it.
//!
//! The element types shared with FMI 2.0 (units, log categories, default experiment,
//! enumeration items) are FMI 2.0's: their attributes did not change. Unknown attributes are
//! ignored on reading, as serde does; unknown variable or type elements are an error.

use serde::{Deserialize, Serialize};

use crate::{index_list, Category, DefaultExperiment, EnumerationItem, Error, Initial, LogCategories, UnitDefinitions, Variability};

#[serde_with::skip_serializing_none]
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(rename = "fmiModelDescription")]
pub struct ModelDescription {
    #[serde(rename = "@fmiVersion")]
    pub fmi_version: String,
    #[serde(rename = "@modelName")]
    pub model_name: String,
    #[serde(rename = "@instantiationToken")]
    pub instantiation_token: String,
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
    #[serde(rename = "ModelExchange", default, skip_serializing)]
    pub model_exchange: Option<crate::IgnoredElement>,
    #[serde(rename = "CoSimulation")]
    pub co_simulation: Option<CoSimulation>,
    #[serde(rename = "ScheduledExecution", default, skip_serializing)]
    pub scheduled_execution: Option<crate::IgnoredElement>,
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

#[serde_with::skip_serializing_none]
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct CoSimulation {
    #[serde(rename = "@modelIdentifier")]
    pub model_identifier: String,
    #[serde(rename = "@needsExecutionTool")]
    pub needs_execution_tool: Option<bool>,
    #[serde(rename = "@canBeInstantiatedOnlyOncePerProcess")]
    pub can_be_instantiated_only_once_per_process: Option<bool>,
    #[serde(rename = "@canGetAndSetFMUState")]
    pub can_get_and_set_fmu_state: Option<bool>,
    #[serde(rename = "@canSerializeFMUState")]
    pub can_serialize_fmu_state: Option<bool>,
    #[serde(rename = "@providesDirectionalDerivatives")]
    pub provides_directional_derivatives: Option<bool>,
    #[serde(rename = "@providesAdjointDerivatives")]
    pub provides_adjoint_derivatives: Option<bool>,
    #[serde(rename = "@providesPerElementDependencies")]
    pub provides_per_element_dependencies: Option<bool>,
    #[serde(rename = "@canHandleVariableCommunicationStepSize")]
    pub can_handle_variable_communication_step_size: Option<bool>,
    #[serde(rename = "@fixedInternalStepSize")]
    pub fixed_internal_step_size: Option<f64>,
    #[serde(rename = "@maxOutputDerivativeOrder")]
    pub max_output_derivative_order: Option<u32>,
    #[serde(rename = "@providesIntermediateUpdate")]
    pub provides_intermediate_update: Option<bool>,
    #[serde(rename = "@mightReturnEarlyFromDoStep")]
    pub might_return_early_from_do_step: Option<bool>,
    #[serde(rename = "@canReturnEarlyAfterIntermediateUpdate")]
    pub can_return_early_after_intermediate_update: Option<bool>,
    #[serde(rename = "@hasEventMode")]
    pub has_event_mode: Option<bool>,
}

#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct TypeDefinitions {
    #[serde(rename = "$value", default)]
    pub types: Vec<TypeDefinition>,
}

/// A type definition, by its element name.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum TypeDefinition {
    Float32Type(FloatType),
    Float64Type(FloatType),
    Int8Type(NamedType),
    UInt8Type(NamedType),
    Int16Type(NamedType),
    UInt16Type(NamedType),
    Int32Type(NamedType),
    UInt32Type(NamedType),
    Int64Type(NamedType),
    UInt64Type(NamedType),
    BooleanType(NamedType),
    StringType(NamedType),
    BinaryType(NamedType),
    EnumerationType(EnumerationType),
    ClockType(NamedType),
}

impl TypeDefinition {
    pub fn name(&self) -> &str {
        match self {
            TypeDefinition::Float32Type(t) | TypeDefinition::Float64Type(t) => &t.name,
            TypeDefinition::EnumerationType(t) => &t.name,
            TypeDefinition::Int8Type(t)
            | TypeDefinition::UInt8Type(t)
            | TypeDefinition::Int16Type(t)
            | TypeDefinition::UInt16Type(t)
            | TypeDefinition::Int32Type(t)
            | TypeDefinition::UInt32Type(t)
            | TypeDefinition::Int64Type(t)
            | TypeDefinition::UInt64Type(t)
            | TypeDefinition::BooleanType(t)
            | TypeDefinition::StringType(t)
            | TypeDefinition::BinaryType(t)
            | TypeDefinition::ClockType(t) => &t.name,
        }
    }
}

#[serde_with::skip_serializing_none]
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct FloatType {
    #[serde(rename = "@name")]
    pub name: String,
    #[serde(rename = "@unit")]
    pub unit: Option<String>,
    #[serde(rename = "@displayUnit")]
    pub display_unit: Option<String>,
    #[serde(rename = "@min")]
    pub min: Option<f64>,
    #[serde(rename = "@max")]
    pub max: Option<f64>,
}

#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct NamedType {
    #[serde(rename = "@name")]
    pub name: String,
}

#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct EnumerationType {
    #[serde(rename = "@name")]
    pub name: String,
    #[serde(rename = "Item", default)]
    pub items: Vec<EnumerationItem>,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "camelCase")]
pub enum Causality {
    StructuralParameter,
    Parameter,
    CalculatedParameter,
    Input,
    Output,
    Local,
    Independent,
}

#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct ModelVariables {
    #[serde(rename = "$value", default)]
    pub variables: Vec<Variable>,
}

/// `<Dimension>` of an array variable: read only so that the importer can refuse arrays.
#[serde_with::skip_serializing_none]
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct Dimension {
    #[serde(rename = "@start")]
    pub start: Option<u64>,
    #[serde(rename = "@valueReference")]
    pub value_reference: Option<u32>,
}

/// `<Start value="..."/>` of a String or Binary variable.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct Start {
    #[serde(rename = "@value")]
    pub value: String,
}

/// The attributes every variable element has (fmi3AbstractVariable), written out in each
/// variable type: quick-xml reads attributes through `#[serde(flatten)]` as strings only.
macro_rules! variable_types {
    ($( $(#[$doc:meta])* $type:ident { $( $(#[$fdoc:meta])* $field:ident: $ty:ty = $xml:literal ),* $(,)? } )*) => {
        $(
            $(#[$doc])*
            #[serde_with::skip_serializing_none]
            #[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
            pub struct $type {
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
                #[serde(rename = "@declaredType")]
                pub declared_type: Option<String>,
                /// Set only for clocked variables (which the importer refuses).
                #[serde(rename = "@clocks")]
                pub clocks: Option<String>,
                // `default` here: serde knows an absent attribute as None by an `Option<..>`
                // it reads in the source, and `Option<$ty>` reaches it as a macro fragment.
                $( $(#[$fdoc])* #[serde(rename = $xml, default)] pub $field: Option<$ty>, )*
                #[serde(rename = "Dimension", default, skip_serializing_if = "Vec::is_empty")]
                pub dimensions: Vec<Dimension>,
            }
        )*
    };
}

variable_types! {
    /// Float32 and Float64.
    FloatVariable {
        unit: String = "@unit",
        display_unit: String = "@displayUnit",
        relative_quantity: bool = "@relativeQuantity",
        #[serde(with = "scalar")]
        min: f64 = "@min",
        #[serde(with = "scalar")]
        max: f64 = "@max",
        #[serde(with = "scalar")]
        start: f64 = "@start",
        derivative: u32 = "@derivative",
    }
    /// Int8 .. Int64 and UInt8 .. UInt32 (every value fits an i64).
    IntVariable {
        #[serde(with = "scalar")]
        min: i64 = "@min",
        #[serde(with = "scalar")]
        max: i64 = "@max",
        #[serde(with = "scalar")]
        start: i64 = "@start",
    }
    UInt64Variable {
        #[serde(with = "scalar")]
        min: u64 = "@min",
        #[serde(with = "scalar")]
        max: u64 = "@max",
        #[serde(with = "scalar")]
        start: u64 = "@start",
    }
    BooleanVariable {
        start: bool = "@start",
    }
    /// Enumerations are accessed with fmi3GetInt64 / fmi3SetInt64.
    EnumerationVariable {
        #[serde(with = "scalar")]
        min: i64 = "@min",
        #[serde(with = "scalar")]
        max: i64 = "@max",
        #[serde(with = "scalar")]
        start: i64 = "@start",
    }
    /// Clocks (refused by the importer; read so that the rest of a description is).
    ClockVariable {}
}

/// String and Binary keep their start values in `<Start value="..."/>` children.
#[serde_with::skip_serializing_none]
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct StringVariable {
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
    #[serde(rename = "@declaredType")]
    pub declared_type: Option<String>,
    #[serde(rename = "@clocks")]
    pub clocks: Option<String>,
    #[serde(rename = "Dimension", default, skip_serializing_if = "Vec::is_empty")]
    pub dimensions: Vec<Dimension>,
    #[serde(rename = "Start", default, skip_serializing_if = "Vec::is_empty")]
    pub start: Vec<Start>,
}

/// A numeric attribute that is one value for a scalar and a list for an array (whose start,
/// min and max the importer does not read: an array is refused by name, not by a parse error).
mod scalar {
    use serde::{Deserialize, Deserializer, Serialize, Serializer};

    pub fn serialize<S: Serializer, T: Serialize>(value: &Option<T>, s: S) -> Result<S::Ok, S::Error> {
        match value {
            Some(v) => v.serialize(s),
            None => s.serialize_none(),
        }
    }

    pub fn deserialize<'de, D: Deserializer<'de>, T: std::str::FromStr>(d: D) -> Result<Option<T>, D::Error>
    where
        T::Err: std::fmt::Display,
    {
        let Some(text) = Option::<String>::deserialize(d)? else { return Ok(None) };
        if text.split_whitespace().nth(1).is_some() {
            return Ok(None);
        }
        text.trim().parse().map(Some).map_err(serde::de::Error::custom)
    }
}

/// A variable, by its element name.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum Variable {
    Float32(FloatVariable),
    Float64(FloatVariable),
    Int8(IntVariable),
    UInt8(IntVariable),
    Int16(IntVariable),
    UInt16(IntVariable),
    Int32(IntVariable),
    UInt32(IntVariable),
    Int64(IntVariable),
    UInt64(UInt64Variable),
    Boolean(BooleanVariable),
    String(StringVariable),
    Binary(StringVariable),
    Enumeration(EnumerationVariable),
    Clock(ClockVariable),
}

/// The attributes every variable has, borrowed from whichever type it is.
#[derive(Debug, Clone, Copy)]
pub struct Common<'a> {
    pub name: &'a str,
    pub value_reference: u32,
    pub description: Option<&'a str>,
    pub causality: Causality,
    pub variability: Variability,
    pub initial: Option<Initial>,
    pub declared_type: Option<&'a str>,
    /// Clocked (`clocks` set) or an array (`<Dimension>`): what a scalar importer cannot use.
    pub clocked: bool,
    pub array: bool,
}

macro_rules! common_of {
    ($v:expr, $($variant:ident),*) => {
        match $v {
            $(Variable::$variant(x) => Common {
                name: &x.name,
                value_reference: x.value_reference,
                description: x.description.as_deref(),
                causality: x.causality.unwrap_or(Causality::Local),
                variability: x.variability.unwrap_or(Variable::default_variability($v)),
                initial: x.initial,
                declared_type: x.declared_type.as_deref(),
                clocked: x.clocks.is_some(),
                array: !x.dimensions.is_empty(),
            },)*
        }
    };
}

impl Variable {
    /// FMI 3.0: continuous for Float32/Float64, discrete for every other type.
    fn default_variability(&self) -> Variability {
        match self {
            Variable::Float32(_) | Variable::Float64(_) => Variability::Continuous,
            _ => Variability::Discrete,
        }
    }

    pub fn common(&self) -> Common<'_> {
        common_of!(
            self,
            Float32,
            Float64,
            Int8,
            UInt8,
            Int16,
            UInt16,
            Int32,
            UInt32,
            Int64,
            UInt64,
            Boolean,
            String,
            Binary,
            Enumeration,
            Clock
        )
    }

    /// The element name (the FMI 3.0 type).
    pub fn type_name(&self) -> &'static str {
        match self {
            Variable::Float32(_) => "Float32",
            Variable::Float64(_) => "Float64",
            Variable::Int8(_) => "Int8",
            Variable::UInt8(_) => "UInt8",
            Variable::Int16(_) => "Int16",
            Variable::UInt16(_) => "UInt16",
            Variable::Int32(_) => "Int32",
            Variable::UInt32(_) => "UInt32",
            Variable::Int64(_) => "Int64",
            Variable::UInt64(_) => "UInt64",
            Variable::Boolean(_) => "Boolean",
            Variable::String(_) => "String",
            Variable::Binary(_) => "Binary",
            Variable::Enumeration(_) => "Enumeration",
            Variable::Clock(_) => "Clock",
        }
    }
}

#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct ModelStructure {
    #[serde(rename = "Output", default, skip_serializing_if = "Vec::is_empty")]
    pub outputs: Vec<Unknown>,
    #[serde(rename = "ContinuousStateDerivative", default, skip_serializing_if = "Vec::is_empty")]
    pub continuous_state_derivatives: Vec<Unknown>,
    #[serde(rename = "ClockedState", default, skip_serializing_if = "Vec::is_empty")]
    pub clocked_states: Vec<Unknown>,
    #[serde(rename = "InitialUnknown", default, skip_serializing_if = "Vec::is_empty")]
    pub initial_unknowns: Vec<Unknown>,
    #[serde(rename = "EventIndicator", default, skip_serializing_if = "Vec::is_empty")]
    pub event_indicators: Vec<Unknown>,
}

/// An unknown by value reference (FMI 2.0 used indices); `dependencies` lists value
/// references. An absent list means "depends on everything", an empty one "on no input".
#[serde_with::skip_serializing_none]
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Unknown {
    #[serde(rename = "@valueReference")]
    pub value_reference: u32,
    #[serde(rename = "@dependencies", default, skip_serializing_if = "Option::is_none", with = "index_list")]
    pub dependencies: Option<Vec<u32>>,
}

impl ModelDescription {
    /// Parses modelDescription.xml text of FMI version 3.x.
    pub fn from_xml(xml: &str) -> Result<Self, Error> {
        let md: ModelDescription = quick_xml::de::from_str(xml)?;
        md.check()?;
        Ok(md)
    }

    /// Writes modelDescription.xml text (UTF-8, with declaration, indented).
    pub fn to_xml(&self) -> Result<String, Error> {
        crate::write_xml(self)
    }

    /// Structural checks an importer relies on: FMI 3.x, unique names and value references,
    /// one independent variable, ModelStructure references that exist, units defined.
    pub fn check(&self) -> Result<(), Error> {
        if !self.fmi_version.starts_with("3.") {
            return Err(Error::Invalid(format!("fmiVersion `{}` is not 3.x", self.fmi_version)));
        }
        let mut names = std::collections::HashSet::new();
        let mut references = std::collections::HashSet::new();
        for v in &self.model_variables.variables {
            let c = v.common();
            if !names.insert(c.name) {
                return Err(Error::Invalid(format!("variable name `{}` appears twice", c.name)));
            }
            if !references.insert(c.value_reference) {
                return Err(Error::Invalid(format!("value reference {} appears twice (`{}`)", c.value_reference, c.name)));
            }
        }
        let independent = self.model_variables.variables.iter().filter(|v| v.common().causality == Causality::Independent).count();
        if independent != 1 {
            return Err(Error::Invalid(format!("{independent} independent variables; FMI 3.0 asks for exactly one")));
        }
        let s = &self.model_structure;
        for unknown in s
            .outputs
            .iter()
            .chain(&s.continuous_state_derivatives)
            .chain(&s.clocked_states)
            .chain(&s.initial_unknowns)
            .chain(&s.event_indicators)
        {
            let known = |vr: &u32| references.contains(vr);
            if !known(&unknown.value_reference) || !unknown.dependencies.iter().flatten().all(known) {
                return Err(Error::Invalid(format!(
                    "ModelStructure names an unknown value reference in Unknown {}",
                    unknown.value_reference
                )));
            }
        }
        let units = self.unit_definitions.as_ref().map_or(&[][..], |u| u.units.as_slice());
        for v in &self.model_variables.variables {
            if let Variable::Float32(f) | Variable::Float64(f) = v {
                crate::check_unit(&format!("<{} name=\"{}\">", v.type_name(), f.name), units, &f.unit, &f.display_unit)?;
            }
        }
        Ok(())
    }

    pub fn variable(&self, name: &str) -> Option<&Variable> {
        self.model_variables.variables.iter().find(|v| v.common().name == name)
    }

    pub fn enumeration_type(&self, type_name: &str) -> Option<&EnumerationType> {
        self.type_definitions.as_ref()?.types.iter().find_map(|t| match t {
            TypeDefinition::EnumerationType(e) if e.name == type_name => Some(e),
            _ => None,
        })
    }

    pub fn log_category_names(&self) -> Vec<&str> {
        self.log_categories.iter().flat_map(|c| &c.categories).map(|c: &Category| c.name.as_str()).collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const SAMPLE: &str = r#"<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="3.0" modelName="Stair" instantiationToken="{abc}" generationTool="hand">
  <ModelExchange modelIdentifier="Stair"/>
  <CoSimulation modelIdentifier="Stair" canHandleVariableCommunicationStepSize="true" canGetAndSetFMUState="true" hasEventMode="true"/>
  <UnitDefinitions><Unit name="K"><BaseUnit K="1"/><DisplayUnit name="degC" offset="-273.15"/></Unit></UnitDefinitions>
  <TypeDefinitions>
    <Float64Type name="Temperature" unit="K"/>
    <EnumerationType name="Mode"><Item name="a" value="1"/><Item name="b" value="2"/></EnumerationType>
  </TypeDefinitions>
  <LogCategories><Category name="logEvents"/></LogCategories>
  <DefaultExperiment startTime="0" stopTime="10" stepSize="0.2"/>
  <ModelVariables>
    <Float64 name="time" valueReference="0" causality="independent" variability="continuous"/>
    <Int32 name="counter" valueReference="1" causality="output" variability="discrete" initial="exact" start="1"/>
    <Float64 name="T" valueReference="2" causality="input" start="300" unit="K" displayUnit="degC"/>
    <UInt64 name="big" valueReference="3" causality="parameter" variability="fixed" start="18446744073709551615"/>
    <Boolean name="on" valueReference="4" causality="parameter" variability="tunable" start="true"/>
    <String name="label" valueReference="5" causality="parameter" variability="fixed"><Start value="hi"/></String>
    <Enumeration name="mode" valueReference="6" causality="parameter" variability="fixed" declaredType="Mode" start="2"/>
    <Float64 name="v" valueReference="7" causality="output"><Dimension start="3"/></Float64>
  </ModelVariables>
  <ModelStructure>
    <Output valueReference="1"/>
    <Output valueReference="7" dependencies="2"/>
    <InitialUnknown valueReference="7" dependencies=""/>
  </ModelStructure>
</fmiModelDescription>"#;

    #[test]
    fn reads_a_hand_written_description() {
        let md = ModelDescription::from_xml(SAMPLE).unwrap();
        assert_eq!(md.co_simulation.as_ref().unwrap().has_event_mode, Some(true));
        let vars = &md.model_variables.variables;
        assert_eq!(vars.len(), 8);
        assert_eq!(vars[0].common().causality, Causality::Independent);
        assert!(matches!(&vars[1], Variable::Int32(i) if i.start == Some(1)));
        assert_eq!(vars[1].common().variability, Variability::Discrete);
        assert_eq!(vars[2].common().variability, Variability::Continuous);
        assert!(matches!(&vars[3], Variable::UInt64(u) if u.start == Some(u64::MAX)));
        assert!(matches!(&vars[5], Variable::String(s) if s.start[0].value == "hi"));
        assert!(vars[7].common().array);
        assert_eq!(md.enumeration_type("Mode").unwrap().items.len(), 2);
        assert_eq!(md.model_structure.outputs[1].dependencies, Some(vec![2]));
        // Attributes left out are None: a list of dependencies, a start, a description.
        assert_eq!(md.model_structure.outputs[0].dependencies, None);
        assert!(matches!(&vars[0], Variable::Float64(f) if f.start.is_none() && f.description.is_none()));
        assert_eq!(md.model_structure.initial_unknowns[0].dependencies, Some(vec![]));
        // ModelExchange is read past, never written.
        let written = ModelDescription { model_exchange: None, ..md.clone() };
        assert_eq!(ModelDescription::from_xml(&md.to_xml().unwrap()).unwrap(), written);
    }

    #[test]
    fn malformed_descriptions_are_errors() {
        for bad in [
            SAMPLE.replace("fmiVersion=\"3.0\"", "fmiVersion=\"2.0\""),
            SAMPLE.replace("causality=\"independent\"", "causality=\"local\""),
            SAMPLE.replace("valueReference=\"7\" causality", "valueReference=\"6\" causality"),
            SAMPLE.replace("dependencies=\"2\"", "dependencies=\"99\""),
            SAMPLE.replace("<Int32 ", "<Int33 ").replace("</Int32>", "</Int33>"),
            SAMPLE.replace("unit=\"K\" displayUnit", "unit=\"rad\" displayUnit"),
        ] {
            assert!(ModelDescription::from_xml(&bad).is_err(), "{bad}");
        }
    }
}
