//! A model's one declaration: its variables with units, causality and start values. The
//! modelDescription.xml, the GUID and the C-ABI dispatch are all derived from it.

use fmu_core::params::{leaves, PARAMETER_INFO};
use fmu_core::Params;
use model_description as md;

pub use md::{Causality, Variability};

#[derive(Debug, Clone, PartialEq)]
pub enum Kind {
    Real,
    Integer,
    Boolean,
    String,
    /// An enumeration with its type name and items (name, description), valued 1, 2, ...
    Enumeration(&'static str, &'static [(&'static str, &'static str)]),
}

/// How a core value converts to the FMU's SI unit: fmu = core + offset or core * factor.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Conversion {
    None,
    CelsiusToKelvin,
    RpmToRadPerSecond,
    KmhToMetrePerSecond,
}

impl Conversion {
    pub const KELVIN_OFFSET: f64 = 273.15;

    pub fn to_fmu(self, core: f64) -> f64 {
        match self {
            Conversion::None => core,
            Conversion::CelsiusToKelvin => core + Self::KELVIN_OFFSET,
            Conversion::RpmToRadPerSecond => fmu_core::params::rpm_to_rad_s(core),
            Conversion::KmhToMetrePerSecond => core / 3.6,
        }
    }

    pub fn to_core(self, fmu: f64) -> f64 {
        match self {
            Conversion::None => fmu,
            Conversion::CelsiusToKelvin => fmu - Self::KELVIN_OFFSET,
            Conversion::RpmToRadPerSecond => fmu_core::params::rad_s_to_rpm(fmu),
            Conversion::KmhToMetrePerSecond => fmu * 3.6,
        }
    }

    /// The FMU unit and conversion for a unit of the core's parameter table.
    fn for_core_unit(unit: &'static str) -> (&'static str, Conversion) {
        match unit {
            "degC" => ("K", Conversion::CelsiusToKelvin),
            "rpm" => ("rad/s", Conversion::RpmToRadPerSecond),
            "km/h" => ("m/s", Conversion::KmhToMetrePerSecond),
            other => (other, Conversion::None),
        }
    }
}

#[derive(Debug, Clone)]
pub struct Variable {
    pub name: String,
    pub description: String,
    pub kind: Kind,
    pub causality: Causality,
    pub variability: Variability,
    pub unit: Option<&'static str>,
    /// Start value (in the FMU's unit); booleans and enumerations as numbers.
    pub start: Option<f64>,
    pub start_string: Option<String>,
    pub min: Option<f64>,
    pub max: Option<f64>,
    /// A difference (FMI relativeQuantity): no display-unit offset applies.
    pub relative_quantity: bool,
    /// For outputs: the names of the inputs they depend on at the same instant.
    pub depends_on: &'static [&'static str],
    /// For parameters taken from the core's tree: its dotted path and the unit conversion.
    pub core_path: Option<(&'static str, Conversion)>,
}

impl Variable {
    fn new(name: &str, description: &str, kind: Kind, causality: Causality, variability: Variability) -> Self {
        Self {
            name: name.into(),
            description: description.into(),
            kind,
            causality,
            variability,
            unit: None,
            start: None,
            start_string: None,
            min: None,
            max: None,
            relative_quantity: false,
            depends_on: &[],
            core_path: None,
        }
    }

    pub fn input(name: &str, unit: &'static str, start: f64, description: &str) -> Self {
        Self { unit: Some(unit), start: Some(start), ..Self::new(name, description, Kind::Real, Causality::Input, Variability::Continuous) }
    }

    pub fn output(name: &str, unit: &'static str, depends_on: &'static [&'static str], description: &str) -> Self {
        Self { unit: Some(unit), depends_on, ..Self::new(name, description, Kind::Real, Causality::Output, Variability::Continuous) }
    }

    pub fn discrete_output(name: &str, kind: Kind, depends_on: &'static [&'static str], description: &str) -> Self {
        Self { depends_on, ..Self::new(name, description, kind, Causality::Output, Variability::Discrete) }
    }

    pub fn parameter(name: &str, kind: Kind, start: f64, description: &str) -> Self {
        Self { start: Some(start), ..Self::new(name, description, kind, Causality::Parameter, Variability::Fixed) }
    }

    pub fn string_parameter(name: &str, start: &str, description: &str) -> Self {
        Self { start_string: Some(start.into()), ..Self::new(name, description, Kind::String, Causality::Parameter, Variability::Fixed) }
    }

    pub fn with_unit(mut self, unit: &'static str) -> Self {
        self.unit = Some(unit);
        self
    }

    pub fn with_min(mut self, min: f64) -> Self {
        self.min = Some(min);
        self
    }

    pub fn with_max(mut self, max: f64) -> Self {
        self.max = Some(max);
        self
    }
}

/// Parameters of the core's tree whose path starts with one of `prefixes`, with the
/// defaults as start values.
pub fn core_parameters(prefixes: &[&str]) -> Vec<Variable> {
    let defaults = serde_json::to_value(Params::default()).expect("parameters serialise");
    let values: std::collections::HashMap<String, serde_json::Value> = leaves(&defaults).into_iter().collect();
    PARAMETER_INFO
        .iter()
        .filter(|info| prefixes.iter().any(|p| info.path.starts_with(p)))
        .map(|info| {
            let (unit, conversion) = Conversion::for_core_unit(info.unit);
            let value = &values[info.path];
            let (kind, start) = match value {
                serde_json::Value::Bool(b) => (Kind::Boolean, if *b { 1.0 } else { 0.0 }),
                serde_json::Value::Number(n) if n.is_f64() => (Kind::Real, conversion.to_fmu(n.as_f64().unwrap())),
                serde_json::Value::Number(n) => (Kind::Integer, n.as_f64().unwrap()),
                other => panic!("parameter {} has an unsupported type: {other}", info.path),
            };
            let mut v = Variable::parameter(fmu_core::params::quantity_name(info.path), kind.clone(), start, info.description);
            // The core's range, in the FMU's unit (a parameter outside it is refused at
            // initialisation, naming it).
            if kind != Kind::Boolean {
                v.min = Some(conversion.to_fmu(info.min));
                v.max = Some(conversion.to_fmu(info.max));
            }
            if kind == Kind::Real {
                v.unit = Some(unit);
                // Core temperatures in K (not degC) are differences: margins, steps.
                v.relative_quantity = info.unit == "K";
            }
            v.core_path = Some((info.path, conversion));
            v
        })
        .collect()
}

/// Everything particular to one FMU.
#[derive(Debug, Clone)]
pub struct ModelSpec {
    pub identifier: &'static str,
    pub description: &'static str,
    pub variables: Vec<Variable>,
    pub stop_time: f64,
    pub step_size: f64,
}

/// Every unit the FMUs use: its name, its SI base-unit exponents (kg, m, s, A, K, rad; 0 is
/// left out of the XML) and its display units (name, factor, offset: display = factor * value
/// + offset). `"1"` has no base unit at all.
type DisplayUnitRow = (&'static str, Option<f64>, Option<f64>);

#[rustfmt::skip]
const UNITS: &[(&str, [i32; 6], &[DisplayUnitRow])] = &[
    ("K",       [0, 0, 0, 0, 1, 0],   &[("degC", None, Some(-273.15))]),
    ("rad/s",   [0, 0, -1, 0, 0, 1],  &[("rpm", Some(30.0 / std::f64::consts::PI), None)]),
    ("m/s",     [0, 1, -1, 0, 0, 0],  &[("km/h", Some(3.6), None)]),
    ("N.m",     [1, 2, -2, 0, 0, 0],  &[]),
    ("W",       [1, 2, -3, 0, 0, 0],  &[("kW", Some(1e-3), None)]),
    ("s",       [0, 0, 1, 0, 0, 0],   &[]),
    ("m",       [0, 1, 0, 0, 0, 0],   &[]),
    ("kg",      [1, 0, 0, 0, 0, 0],   &[]),
    ("m2",      [0, 2, 0, 0, 0, 0],   &[]),
    ("kg/m3",   [1, -3, 0, 0, 0, 0],  &[]),
    ("m/s2",    [0, 1, -2, 0, 0, 0],  &[]),
    ("N.m/A",   [1, 2, -2, -1, 0, 0], &[]),
    ("Ohm",     [1, 2, -3, -2, 0, 0], &[]),
    ("A",       [0, 0, 0, 1, 0, 0],   &[]),
    ("1/K",     [0, 0, 0, 0, -1, 0],  &[]),
    ("1/s",     [0, 0, -1, 0, 0, 0],  &[]),
    ("1/(K.s)", [0, 0, -1, 0, -1, 0], &[]),
    ("J/K",     [1, 2, -2, 0, -1, 0], &[]),
    ("K/W",     [-1, -2, 3, 0, 1, 0], &[]),
    ("W2/s",    [2, 4, -7, 0, 0, 0],  &[]),
    ("K2/s",    [0, 0, -1, 0, 2, 0],  &[]),
    ("1",       [0; 6],               &[]),
];

/// The unit definition of `name` (from `UNITS`).
fn unit_definition(name: &str) -> md::Unit {
    let Some(&(_, [kg, m, s, a, k, rad], displays)) = UNITS.iter().find(|(n, _, _)| *n == name) else {
        panic!("unit `{name}` has no definition")
    };
    let exponent = |e: i32| (e != 0).then_some(e);
    let base_unit = (name != "1").then(|| md::BaseUnit {
        kg: exponent(kg),
        m: exponent(m),
        s: exponent(s),
        a: exponent(a),
        k: exponent(k),
        rad: exponent(rad),
        ..md::BaseUnit::default()
    });
    let display_units =
        displays.iter().map(|&(display, factor, offset)| md::DisplayUnit { name: display.into(), factor, offset }).collect();
    md::Unit { name: name.into(), base_unit, display_units }
}

fn display_unit_of(unit: &str) -> Option<String> {
    match unit {
        "K" => Some("degC".into()),
        "rad/s" => Some("rpm".into()),
        "m/s" => Some("km/h".into()),
        _ => None,
    }
}

pub const LOG_CATEGORIES: &[(&str, &str)] = &[
    ("logStatusWarning", "Warnings"),
    ("logStatusError", "Errors (always reported)"),
    ("logStatusFatal", "Fatal errors (always reported)"),
    ("logEvents", "Model events, e.g. derating becoming active or a lap completed"),
    ("logCalls", "Every FMI function call"),
];

impl ModelSpec {
    pub fn index_of(&self, name: &str) -> Option<usize> {
        self.variables.iter().position(|v| v.name == name)
    }

    /// The description with an empty GUID: what the GUID is computed from. (Long: the
    /// schema's elements in their order, each a few lines.)
    fn description_without_guid(&self) -> md::ModelDescription {
        let mut units: Vec<&str> = self.variables.iter().filter_map(|v| v.unit).collect();
        units.sort_unstable();
        units.dedup();
        let enumerations: Vec<md::SimpleType> = {
            let mut seen = Vec::new();
            for v in &self.variables {
                if let Kind::Enumeration(name, items) = &v.kind {
                    if !seen.iter().any(|(n, _)| n == name) {
                        seen.push((*name, *items));
                    }
                }
            }
            seen.into_iter()
                .map(|(name, items)| md::SimpleType {
                    name: name.into(),
                    description: None,
                    kind: md::SimpleTypeKind::Enumeration(md::EnumerationType {
                        quantity: None,
                        items: items
                            .iter()
                            .enumerate()
                            .map(|(i, (n, d))| md::EnumerationItem {
                                name: (*n).into(),
                                value: i as i32 + 1,
                                description: Some((*d).into()),
                            })
                            .collect(),
                    }),
                })
                .collect()
        };
        let variables: Vec<md::ScalarVariable> = self.variables.iter().enumerate().map(|(vr, v)| self.scalar_variable(vr, v)).collect();
        let index =
            |name: &str| self.index_of(name).map(|i| i as u32 + 1).unwrap_or_else(|| panic!("{}: no variable `{name}`", self.identifier));
        let parameters: Vec<u32> =
            self.variables.iter().enumerate().filter(|(_, v)| v.causality == Causality::Parameter).map(|(i, _)| i as u32 + 1).collect();
        let outputs: Vec<md::Unknown> = self
            .variables
            .iter()
            .enumerate()
            .filter(|(_, v)| v.causality == Causality::Output)
            .map(|(i, v)| md::Unknown { index: i as u32 + 1, dependencies: Some(v.depends_on.iter().map(|n| index(n)).collect()) })
            .collect();
        // At initialisation an output also depends on the parameters the model is built from.
        let initial_unknowns = outputs
            .iter()
            .map(|u| {
                let mut deps = u.dependencies.clone().unwrap_or_default();
                deps.extend(&parameters);
                deps.sort_unstable();
                md::Unknown { index: u.index, dependencies: Some(deps) }
            })
            .collect();
        md::ModelDescription {
            fmi_version: "2.0".into(),
            model_name: self.identifier.into(),
            guid: String::new(),
            description: Some(self.description.into()),
            author: None,
            version: Some(env!("CARGO_PKG_VERSION").into()),
            generation_tool: Some(format!("fmu-export {}", env!("CARGO_PKG_VERSION"))),
            variable_naming_convention: Some("flat".into()),
            number_of_event_indicators: Some(0),
            co_simulation: Some(md::CoSimulation {
                model_identifier: self.identifier.into(),
                needs_execution_tool: Some(false),
                can_handle_variable_communication_step_size: Some(true),
                can_interpolate_inputs: Some(false),
                max_output_derivative_order: Some(0),
                can_run_asynchronuously: Some(false),
                can_be_instantiated_only_once_per_process: Some(false),
                can_not_use_memory_management_functions: Some(true),
                can_get_and_set_fmu_state: Some(true),
                can_serialize_fmu_state: Some(true),
                provides_directional_derivative: Some(false),
            }),
            model_exchange: None,
            unit_definitions: Some(md::UnitDefinitions { units: units.into_iter().map(unit_definition).collect() }),
            type_definitions: (!enumerations.is_empty()).then_some(md::TypeDefinitions { simple_types: enumerations }),
            log_categories: Some(md::LogCategories {
                categories: LOG_CATEGORIES
                    .iter()
                    .map(|(n, d)| md::Category { name: (*n).into(), description: Some((*d).into()) })
                    .collect(),
            }),
            default_experiment: Some(md::DefaultExperiment {
                start_time: Some(0.0),
                stop_time: Some(self.stop_time),
                tolerance: None,
                step_size: Some(self.step_size),
            }),
            model_variables: md::ModelVariables { variables },
            model_structure: md::ModelStructure {
                outputs: Some(md::Unknowns { unknowns: outputs }),
                derivatives: None,
                initial_unknowns: Some(md::Unknowns { unknowns: initial_unknowns }),
            },
        }
    }

    fn scalar_variable(&self, vr: usize, v: &Variable) -> md::ScalarVariable {
        let is_output = v.causality == Causality::Output;
        let kind = match &v.kind {
            Kind::Real => md::VariableKind::Real(md::RealVariable {
                declared_type: None,
                unit: v.unit.map(String::from),
                // A difference in K is shown in K: degC's offset would turn 1.5 K into -271.65 degC.
                display_unit: if v.relative_quantity { None } else { v.unit.and_then(display_unit_of) },
                relative_quantity: v.relative_quantity.then_some(true),
                min: v.min,
                max: v.max,
                start: v.start,
            }),
            Kind::Integer => md::VariableKind::Integer(md::IntegerVariable {
                start: v.start.map(|s| s as i32),
                min: v.min.map(|m| m as i32),
                max: v.max.map(|m| m as i32),
                ..Default::default()
            }),
            Kind::Boolean => md::VariableKind::Boolean(md::BooleanVariable { declared_type: None, start: v.start.map(|s| s != 0.0) }),
            Kind::String => md::VariableKind::String(md::StringVariable { declared_type: None, start: v.start_string.clone() }),
            Kind::Enumeration(name, _) => md::VariableKind::Enumeration(md::EnumerationVariable {
                declared_type: (*name).into(),
                min: None,
                max: None,
                start: v.start.map(|s| s as i32),
            }),
        };
        md::ScalarVariable {
            name: v.name.clone(),
            value_reference: vr as u32,
            description: Some(v.description.clone()),
            causality: Some(v.causality),
            variability: Some(v.variability),
            initial: is_output.then_some(md::Initial::Calculated),
            kind,
            annotations: None,
        }
    }

    /// A deterministic GUID from the model's interface: identifier, version and every
    /// variable's name, value reference, type, causality, variability, unit and start value.
    /// (A compact text rather than the whole XML: every instance's library computes it.)
    pub fn guid(&self) -> String {
        let mut interface = format!("{} {}\n", self.identifier, env!("CARGO_PKG_VERSION"));
        for (vr, v) in self.variables.iter().enumerate() {
            interface += &format!(
                "{vr} {} {:?} {:?} {:?} {:?} {:?} {:?} {:?} {} {:?}\n",
                v.name,
                v.kind,
                v.causality,
                v.variability,
                v.unit,
                v.start,
                v.start_string,
                (v.min, v.max),
                v.relative_quantity,
                v.depends_on
            );
        }
        format!("{{{}}}", uuid::Uuid::new_v5(&uuid::Uuid::NAMESPACE_OID, interface.as_bytes()))
    }

    /// The value reference of FMI 3.0's independent variable `time`: after the declared
    /// variables, so that theirs are the same in both versions. (FMI 2.0 has no time variable.)
    pub fn time_value_reference(&self) -> u32 {
        self.variables.len() as u32
    }

    /// The FMI 3.0 description of the same declaration: the same variables with the same
    /// value references (Real as Float64, Integer as Int32), plus the independent `time`,
    /// and the GUID as instantiation token (the interface is the same).
    pub fn model_description3(&self) -> md::fmi3::ModelDescription {
        use md::fmi3;
        let v2 = self.model_description();
        let causality = |c: Causality| match c {
            Causality::Parameter => fmi3::Causality::Parameter,
            Causality::CalculatedParameter => fmi3::Causality::CalculatedParameter,
            Causality::Input => fmi3::Causality::Input,
            Causality::Output => fmi3::Causality::Output,
            Causality::Local => fmi3::Causality::Local,
            Causality::Independent => fmi3::Causality::Independent,
        };
        let mut variables: Vec<fmi3::Variable> = v2
            .model_variables
            .variables
            .iter()
            .map(|sv| {
                let (name, value_reference, description) = (sv.name.clone(), sv.value_reference, sv.description.clone());
                let (causality, variability, initial) = (sv.causality.map(causality), sv.variability, sv.initial);
                // The attributes every variable has, the same in both versions, beside those of its type.
                macro_rules! variable {
                    ($variant:ident, $type:ident { $($field:ident: $value:expr),* $(,)? }) => {
                        fmi3::Variable::$variant(fmi3::$type {
                            name,
                            value_reference,
                            description,
                            causality,
                            variability,
                            initial,
                            $($field: $value,)*
                            ..Default::default()
                        })
                    };
                }
                match &sv.kind {
                    md::VariableKind::Real(r) => variable!(
                        Float64,
                        FloatVariable {
                            unit: r.unit.clone(),
                            display_unit: r.display_unit.clone(),
                            relative_quantity: r.relative_quantity,
                            min: r.min,
                            max: r.max,
                            start: r.start,
                        }
                    ),
                    md::VariableKind::Integer(i) => variable!(
                        Int32,
                        IntVariable { min: i.min.map(i64::from), max: i.max.map(i64::from), start: i.start.map(i64::from) }
                    ),
                    md::VariableKind::Boolean(b) => variable!(Boolean, BooleanVariable { start: b.start }),
                    md::VariableKind::String(t) => variable!(
                        String,
                        StringVariable { start: t.start.iter().map(|value| fmi3::Start { value: value.clone() }).collect() }
                    ),
                    md::VariableKind::Enumeration(e) => variable!(
                        Enumeration,
                        EnumerationVariable { declared_type: Some(e.declared_type.clone()), start: e.start.map(i64::from) }
                    ),
                }
            })
            .collect();
        variables.push(fmi3::Variable::Float64(fmi3::FloatVariable {
            name: "time".into(),
            value_reference: self.time_value_reference(),
            description: Some("Simulation time".into()),
            causality: Some(fmi3::Causality::Independent),
            variability: Some(Variability::Continuous),
            unit: Some("s".into()),
            ..Default::default()
        }));
        // FMI 2.0 lists unknowns by 1-based index; with value references 0, 1, ... in
        // declaration order, an index is the value reference + 1.
        let by_reference = |unknowns: Option<md::Unknowns>| -> Vec<fmi3::Unknown> {
            unknowns
                .map(|u| u.unknowns)
                .unwrap_or_default()
                .into_iter()
                .map(|u| fmi3::Unknown {
                    value_reference: u.index - 1,
                    dependencies: u.dependencies.map(|deps| deps.into_iter().map(|i| i - 1).collect()),
                })
                .collect()
        };
        let mut units = v2.unit_definitions.unwrap_or_default();
        if !units.units.iter().any(|u| u.name == "s") {
            units.units.push(unit_definition("s"));
            units.units.sort_by(|a, b| a.name.cmp(&b.name));
        }
        let enumerations = v2.type_definitions.map(|t| fmi3::TypeDefinitions {
            types: t
                .simple_types
                .into_iter()
                .filter_map(|st| match st.kind {
                    md::SimpleTypeKind::Enumeration(e) => {
                        Some(fmi3::TypeDefinition::EnumerationType(fmi3::EnumerationType { name: st.name, items: e.items }))
                    }
                    _ => None,
                })
                .collect(),
        });
        fmi3::ModelDescription {
            fmi_version: "3.0".into(),
            model_name: v2.model_name,
            instantiation_token: v2.guid,
            description: v2.description,
            author: None,
            version: v2.version,
            generation_tool: v2.generation_tool,
            variable_naming_convention: v2.variable_naming_convention,
            model_exchange: None,
            co_simulation: Some(fmi3::CoSimulation {
                model_identifier: self.identifier.into(),
                needs_execution_tool: Some(false),
                can_be_instantiated_only_once_per_process: Some(false),
                can_get_and_set_fmu_state: Some(true),
                can_serialize_fmu_state: Some(true),
                provides_directional_derivatives: Some(false),
                provides_adjoint_derivatives: Some(false),
                provides_per_element_dependencies: Some(false),
                can_handle_variable_communication_step_size: Some(true),
                max_output_derivative_order: Some(0),
                provides_intermediate_update: Some(false),
                might_return_early_from_do_step: Some(false),
                can_return_early_after_intermediate_update: Some(false),
                has_event_mode: Some(false),
                ..Default::default()
            }),
            scheduled_execution: None,
            unit_definitions: Some(units),
            type_definitions: enumerations,
            log_categories: v2.log_categories,
            default_experiment: v2.default_experiment,
            model_variables: fmi3::ModelVariables { variables },
            model_structure: fmi3::ModelStructure {
                outputs: by_reference(v2.model_structure.outputs),
                initial_unknowns: by_reference(v2.model_structure.initial_unknowns),
                ..Default::default()
            },
        }
    }

    pub fn model_description(&self) -> md::ModelDescription {
        let mut description = self.description_without_guid();
        description.guid = self.guid();
        description
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The conversions the models compute with and the display units the XML declares are
    /// written apart (the models' on the hot path in fmu-core's own arithmetic): they agree,
    /// so an importer converting by the declared units gets the values the models use.
    #[test]
    fn conversions_agree_with_the_declared_display_units() {
        for core_unit in ["degC", "rpm", "km/h"] {
            let (unit, conversion) = Conversion::for_core_unit(core_unit);
            let declared = unit_definition(unit);
            let display = declared.display_units.iter().find(|d| d.name == core_unit).expect("declared as a display unit");
            assert_eq!(display_unit_of(unit).as_deref(), Some(core_unit));
            for core in [-40.0, 0.0, 65.0, 180.0, 8000.0, 20000.0] {
                let fmu = conversion.to_fmu(core);
                assert!((fmu - display.to_unit(core, false)).abs() <= 1e-12 * fmu.abs().max(1.0), "{core_unit} {core}");
                assert!((conversion.to_core(fmu) - display.to_display(fmu, false)).abs() <= 1e-12 * core.abs().max(1.0));
            }
        }
    }
}
