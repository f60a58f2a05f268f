//! An FMI 3.0 modelDescription.xml seen as the importer sees every FMU: the FMI 2.0 schema's
//! types (`model_description::ModelDescription`), which the master, run-fmu and the SSP reader
//! work with, plus what only calls need: each variable's FMI 3.0 type, by value reference.
//!
//! Float32/Float64 are Real; the integer types are Integer (values within i64; a start value
//! beyond i32 is not shown); Boolean, String and Enumeration keep their kinds. Variables the
//! importer cannot use (arrays, clocked variables, Binary, Clock) are left out of the view and
//! listed with the reason, so a system naming one is told why.

use std::collections::HashMap;

use model_description as md;
use model_description::fmi3;

/// The FMI 3.0 type of a variable: which getter and setter it takes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Type3 {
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
    /// Read and written with fmi3GetInt64 / fmi3SetInt64.
    Enumeration,
}

impl Type3 {
    /// The smallest and largest value of an integer type (Enumerations are Int64).
    pub fn integer_range(self) -> Option<(i128, i128)> {
        Some(match self {
            Type3::Int8 => (i8::MIN.into(), i8::MAX.into()),
            Type3::UInt8 => (0, u8::MAX.into()),
            Type3::Int16 => (i16::MIN.into(), i16::MAX.into()),
            Type3::UInt16 => (0, u16::MAX.into()),
            Type3::Int32 => (i32::MIN.into(), i32::MAX.into()),
            Type3::UInt32 => (0, u32::MAX.into()),
            Type3::Int64 | Type3::Enumeration => (i64::MIN.into(), i64::MAX.into()),
            Type3::UInt64 => (0, u64::MAX.into()),
            _ => return None,
        })
    }
}

/// An FMI 3.0 description as the importer's view.
pub struct View {
    pub description: md::ModelDescription,
    pub types: HashMap<u32, Type3>,
    /// Variables left out of the view: name and why.
    pub unusable: Vec<(String, &'static str)>,
}

fn causality(c: fmi3::Causality) -> md::Causality {
    match c {
        fmi3::Causality::StructuralParameter | fmi3::Causality::Parameter => md::Causality::Parameter,
        fmi3::Causality::CalculatedParameter => md::Causality::CalculatedParameter,
        fmi3::Causality::Input => md::Causality::Input,
        fmi3::Causality::Output => md::Causality::Output,
        fmi3::Causality::Local => md::Causality::Local,
        fmi3::Causality::Independent => md::Causality::Independent,
    }
}

fn small(value: Option<i64>) -> Option<i32> {
    value.and_then(|v| i32::try_from(v).ok())
}

/// The variable's kind in the view and its FMI 3.0 type, or why it is left out.
fn kind_of(v: &fmi3::Variable) -> Result<(md::VariableKind, Type3), &'static str> {
    let integer = |i: &fmi3::IntVariable| {
        md::VariableKind::Integer(md::IntegerVariable {
            declared_type: i.declared_type.clone(),
            min: small(i.min),
            max: small(i.max),
            start: small(i.start),
        })
    };
    let float = |f: &fmi3::FloatVariable| {
        md::VariableKind::Real(md::RealVariable {
            declared_type: f.declared_type.clone(),
            unit: f.unit.clone(),
            display_unit: f.display_unit.clone(),
            relative_quantity: f.relative_quantity,
            min: f.min,
            max: f.max,
            start: f.start,
        })
    };
    Ok(match v {
        fmi3::Variable::Float32(f) => (float(f), Type3::Float32),
        fmi3::Variable::Float64(f) => (float(f), Type3::Float64),
        fmi3::Variable::Int8(i) => (integer(i), Type3::Int8),
        fmi3::Variable::UInt8(i) => (integer(i), Type3::UInt8),
        fmi3::Variable::Int16(i) => (integer(i), Type3::Int16),
        fmi3::Variable::UInt16(i) => (integer(i), Type3::UInt16),
        fmi3::Variable::Int32(i) => (integer(i), Type3::Int32),
        fmi3::Variable::UInt32(i) => (integer(i), Type3::UInt32),
        fmi3::Variable::Int64(i) => (integer(i), Type3::Int64),
        fmi3::Variable::UInt64(u) => (
            md::VariableKind::Integer(md::IntegerVariable {
                declared_type: u.declared_type.clone(),
                min: u.min.and_then(|m| i32::try_from(m).ok()),
                max: u.max.and_then(|m| i32::try_from(m).ok()),
                start: u.start.and_then(|s| i32::try_from(s).ok()),
            }),
            Type3::UInt64,
        ),
        fmi3::Variable::Boolean(b) => {
            (md::VariableKind::Boolean(md::BooleanVariable { declared_type: b.declared_type.clone(), start: b.start }), Type3::Boolean)
        }
        fmi3::Variable::String(s) => (
            md::VariableKind::String(md::StringVariable {
                declared_type: s.declared_type.clone(),
                start: s.start.first().map(|s| s.value.clone()),
            }),
            Type3::String,
        ),
        fmi3::Variable::Enumeration(e) => (
            md::VariableKind::Enumeration(md::EnumerationVariable {
                declared_type: e.declared_type.clone().unwrap_or_default(),
                min: small(e.min),
                max: small(e.max),
                start: small(e.start),
            }),
            Type3::Enumeration,
        ),
        fmi3::Variable::Binary(_) => return Err("a Binary variable, which this importer does not read"),
        fmi3::Variable::Clock(_) => return Err("a Clock, which this importer does not use (no event mode)"),
    })
}

/// The view of an FMI 3.0 description.
pub fn view(d3: fmi3::ModelDescription) -> View {
    let mut variables = Vec::new();
    let mut types = HashMap::new();
    let mut unusable = Vec::new();
    for v in &d3.model_variables.variables {
        let c = v.common();
        let kind = if c.array {
            Err("an array (FMI 3.0 <Dimension>), which this importer does not read")
        } else if c.clocked {
            Err("a clocked variable, which this importer does not use (no event mode)")
        } else {
            kind_of(v)
        };
        match kind {
            Ok((kind, type3)) => {
                types.insert(c.value_reference, type3);
                variables.push(md::ScalarVariable {
                    name: c.name.to_string(),
                    value_reference: c.value_reference,
                    description: c.description.map(str::to_string),
                    causality: Some(causality(c.causality)),
                    variability: Some(c.variability),
                    initial: c.initial,
                    kind,
                    annotations: None,
                });
            }
            Err(why) => unusable.push((c.name.to_string(), why)),
        }
    }
    // FMI 3.0 names unknowns by value reference, FMI 2.0 by 1-based index.
    let index: HashMap<u32, u32> = variables.iter().enumerate().map(|(i, v)| (v.value_reference, i as u32 + 1)).collect();
    let unknowns = |list: &[fmi3::Unknown]| -> Option<md::Unknowns> {
        let unknowns: Vec<md::Unknown> = list
            .iter()
            .filter_map(|u| {
                Some(md::Unknown {
                    index: *index.get(&u.value_reference)?,
                    dependencies: u.dependencies.as_ref().map(|deps| deps.iter().filter_map(|vr| index.get(vr).copied()).collect()),
                })
            })
            .collect();
        (!unknowns.is_empty()).then_some(md::Unknowns { unknowns })
    };
    let model_structure = md::ModelStructure {
        outputs: unknowns(&d3.model_structure.outputs),
        derivatives: None,
        initial_unknowns: unknowns(&d3.model_structure.initial_unknowns),
    };
    let simple_types = d3
        .type_definitions
        .iter()
        .flat_map(|t| &t.types)
        .filter_map(|t| match t {
            fmi3::TypeDefinition::EnumerationType(e) => Some(md::SimpleType {
                name: e.name.clone(),
                description: None,
                kind: md::SimpleTypeKind::Enumeration(md::EnumerationType { quantity: None, items: e.items.clone() }),
            }),
            fmi3::TypeDefinition::Float32Type(f) | fmi3::TypeDefinition::Float64Type(f) => Some(md::SimpleType {
                name: f.name.clone(),
                description: None,
                kind: md::SimpleTypeKind::Real(md::RealType {
                    quantity: None,
                    unit: f.unit.clone(),
                    display_unit: f.display_unit.clone(),
                    min: f.min,
                    max: f.max,
                }),
            }),
            _ => None,
        })
        .collect::<Vec<_>>();
    let co_simulation = d3.co_simulation.as_ref().map(|cs| md::CoSimulation {
        model_identifier: cs.model_identifier.clone(),
        needs_execution_tool: cs.needs_execution_tool,
        can_handle_variable_communication_step_size: cs.can_handle_variable_communication_step_size,
        can_interpolate_inputs: None,
        max_output_derivative_order: cs.max_output_derivative_order,
        can_run_asynchronuously: None,
        can_be_instantiated_only_once_per_process: cs.can_be_instantiated_only_once_per_process,
        can_not_use_memory_management_functions: None,
        can_get_and_set_fmu_state: cs.can_get_and_set_fmu_state,
        can_serialize_fmu_state: cs.can_serialize_fmu_state,
        provides_directional_derivative: cs.provides_directional_derivatives,
    });
    let description = md::ModelDescription {
        fmi_version: d3.fmi_version,
        model_name: d3.model_name,
        guid: d3.instantiation_token,
        description: d3.description,
        author: d3.author,
        version: d3.version,
        generation_tool: d3.generation_tool,
        variable_naming_convention: d3.variable_naming_convention,
        number_of_event_indicators: None,
        co_simulation,
        model_exchange: None,
        unit_definitions: d3.unit_definitions,
        type_definitions: (!simple_types.is_empty()).then_some(md::TypeDefinitions { simple_types }),
        log_categories: d3.log_categories,
        default_experiment: d3.default_experiment,
        model_variables: md::ModelVariables { variables },
        model_structure,
    };
    View { description, types, unusable }
}
