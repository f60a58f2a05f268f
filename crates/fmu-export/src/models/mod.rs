//! The three FMUs. Each file holds only what is particular to its model: the variable
//! declaration and the few lines that connect the variables to fmu-core.

mod controller;
mod motor_thermal;
mod vehicle;

use std::path::Path;

use fmu_core::Params;
use serde::de::DeserializeOwned;
use serde::Deserialize as _;
use serde::Serialize;

use crate::spec::{Causality, Kind, ModelSpec};

pub use controller::DeratingControllerFmu;
pub use motor_thermal::MotorThermalFmu;
pub use vehicle::VehicleFmu;

/// Declares a model's own variables once: an index enum and the table in the same order.
macro_rules! declare_variables {
    ($enum_name:ident { $($variant:ident => $decl:expr,)* }) => {
        #[derive(Debug, Clone, Copy, PartialEq, Eq)]
        #[repr(usize)]
        #[allow(dead_code)]
        pub enum $enum_name { $($variant,)* }

        impl From<$enum_name> for usize {
            fn from(v: $enum_name) -> usize {
                v as usize
            }
        }

        impl $enum_name {
            pub fn declarations() -> Vec<$crate::spec::Variable> {
                vec![$($decl,)*]
            }
        }
    };
}
pub(crate) use declare_variables;

/// The variable values of one instance, indexed by value reference (booleans, integers and
/// enumerations are held as exact f64).
#[derive(Debug, Clone, PartialEq, Serialize, serde::Deserialize)]
pub struct Values {
    pub numbers: Vec<f64>,
    pub strings: Vec<String>,
}

impl Values {
    pub fn start(spec: &ModelSpec) -> Self {
        Self {
            numbers: spec.variables.iter().map(|v| v.start.unwrap_or(0.0)).collect(),
            strings: spec.variables.iter().map(|v| v.start_string.clone().unwrap_or_default()).collect(),
        }
    }

    pub fn get(&self, index: impl Into<usize>) -> f64 {
        self.numbers[index.into()]
    }

    pub fn set(&mut self, index: impl Into<usize>, value: f64) {
        self.numbers[index.into()] = value;
    }

    pub fn string(&self, index: impl Into<usize>) -> &str {
        &self.strings[index.into()]
    }

    /// The core's parameter tree: defaults overwritten by every parameter the FMU exposes.
    /// A value that is a bound of its range in the FMU's unit is that bound in the core's (the
    /// degC/K and rpm/rad/s round trip is not exact in f64: 1000 degC came back 1e-13 above).
    pub fn params(&self, spec: &ModelSpec) -> Result<Params, ModelError> {
        let parameter = |e: &dyn std::fmt::Display| ModelError::Parameter(e.to_string());
        let mut tree = serde_json::to_value(Params::default()).map_err(|e| parameter(&e))?;
        for (i, v) in spec.variables.iter().enumerate() {
            let Some((path, conversion)) = v.core_path else { continue };
            let leaf = path
                .split('.')
                .try_fold(&mut tree, |node, key| node.get_mut(key))
                .ok_or_else(|| parameter(&format!("no parameter {path}")))?;
            let value = self.numbers[i];
            *leaf = match v.kind {
                Kind::Boolean => serde_json::Value::Bool(value != 0.0),
                Kind::Integer => serde_json::Value::from(value as i64),
                _ => serde_json::Value::from(at_bound(path, conversion.to_core(value))),
            };
        }
        let params: Params = serde_json::from_value(tree).map_err(|e| parameter(&e))?;
        params.validate().map_err(|e| parameter(&e))?;
        Ok(params)
    }
}

/// `value` (in the core's unit), snapped onto its parameter's bound where it lies within the
/// rounding of a unit conversion of it.
fn at_bound(path: &str, value: f64) -> f64 {
    let Some(info) = fmu_core::params::parameter_info(path) else { return value };
    [info.min, info.max].into_iter().find(|&bound| (value - bound).abs() <= 1e-12 * bound.abs().max(1.0)).unwrap_or(value)
}

/// Outputs are computed in two groups, each only when read after something it depends on
/// changed: after a step for the state group, after an input it feeds through for the other.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum OutputGroup {
    State,
    Feedthrough,
}

/// Why a model refused: what an FMU function logs before it returns fmi2Error.
#[derive(Debug, thiserror::Error)]
pub enum ModelError {
    /// A parameter, or a combination of them, the model cannot be built with.
    #[error("{0}")]
    Parameter(String),
    /// A resource the model reads (the Vehicle's track file) is missing or no track.
    #[error("{0}")]
    Resource(String),
    /// A step the model refuses: too long, or one that would leave the model's range.
    #[error("{0}")]
    Step(String),
    /// A state no run could have reached, or one of another model.
    #[error("{0}")]
    State(String),
    /// The GUID names none of this binary's models.
    #[error("{0}")]
    UnknownModel(String),
}

/// What a model must provide; everything else (state machine, get/set, FMU state,
/// logging, the XML) is shared.
pub trait FmuModel: Sized + Clone + Send + 'static {
    type State: Serialize + DeserializeOwned + Clone;
    fn spec() -> ModelSpec;
    fn build(spec: &ModelSpec, values: &Values, resources: Option<&Path>) -> Result<Self, ModelError>;
    /// Outputs that depend on the state only (declared with no input dependencies).
    fn state_outputs(&self, values: &mut Values);
    /// Outputs with direct feedthrough: from the inputs and the state at this instant.
    fn feedthrough_outputs(&self, values: &mut Values);
    /// Advances from `time` by `h`; returns a message for the logEvents category if
    /// something worth telling happened (at most one thing does in one step).
    fn do_step(&mut self, values: &Values, time: f64, h: f64) -> Result<Option<String>, ModelError>;
    fn state(&self) -> Self::State;
    /// Restores a state; one that no run could have reached (a deserialized state is only
    /// checked for its shape by serde) is refused and changes nothing.
    fn set_state(&mut self, state: Self::State) -> Result<(), ModelError>;
}

/// A serialized model state as `M`'s state, or why it is none.
fn parse_state<M: FmuModel>(state: &serde_json::Value) -> Result<M::State, ModelError> {
    M::State::deserialize(state).map_err(|e| ModelError::State(format!("model state does not fit: {e}")))
}

/// The object-safe face of a model inside an instance.
pub trait DynModel: Send {
    fn outputs(&self, values: &mut Values, group: OutputGroup);
    fn do_step(&mut self, values: &Values, time: f64, h: f64) -> Result<Option<String>, ModelError>;
    fn state_json(&self) -> serde_json::Value;
    fn set_state_json(&mut self, state: serde_json::Value) -> Result<(), ModelError>;
    fn clone_box(&self) -> Box<dyn DynModel>;
}

impl<M: FmuModel> DynModel for M {
    fn outputs(&self, values: &mut Values, group: OutputGroup) {
        match group {
            OutputGroup::State => self.state_outputs(values),
            OutputGroup::Feedthrough => self.feedthrough_outputs(values),
        }
    }
    fn do_step(&mut self, values: &Values, time: f64, h: f64) -> Result<Option<String>, ModelError> {
        FmuModel::do_step(self, values, time, h)
    }
    fn state_json(&self) -> serde_json::Value {
        serde_json::to_value(self.state()).expect("model state serialises")
    }
    fn set_state_json(&mut self, state: serde_json::Value) -> Result<(), ModelError> {
        self.set_state(parse_state::<M>(&state)?)
    }
    fn clone_box(&self) -> Box<dyn DynModel> {
        Box::new(self.clone())
    }
}

/// The models this library serves; the GUID passed to fmi2Instantiate selects one.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ModelKind {
    MotorThermal,
    DeratingController,
    Vehicle,
}

/// A model's spec and GUID, computed once per process (immutable afterwards).
pub struct Registered {
    pub kind: ModelKind,
    pub spec: ModelSpec,
    pub guid: String,
    /// Per value reference, packed for the get/set paths.
    pub slots: Vec<Slot>,
}

/// The FMI type a value reference is read and written with.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TypeCode {
    Real,
    /// Integer and Enumeration variables.
    Integer,
    Boolean,
    String,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Settable {
    Never,
    Input,
    Parameter,
}

/// What fmi2Get/Set need to know of one variable, without touching its declaration.
#[derive(Debug, Clone, Copy)]
pub struct Slot {
    pub type_code: TypeCode,
    pub settable: Settable,
    /// Bit 0: a state output, bit 1: a feedthrough output.
    pub group_bits: u8,
    /// An input some output depends on directly.
    pub feeds_through: bool,
    /// Bounds of a Real or Integer (infinite if none).
    pub min: f64,
    pub max: f64,
    /// Number of items of an enumeration (0 otherwise).
    pub items: i64,
}

pub const STATE_GROUP: u8 = 1;
pub const FEEDTHROUGH_GROUP: u8 = 2;

fn slot_of(v: &crate::spec::Variable, all: &[crate::spec::Variable]) -> Slot {
    let (type_code, items) = match &v.kind {
        Kind::Real => (TypeCode::Real, 0),
        Kind::Integer => (TypeCode::Integer, 0),
        Kind::Enumeration(_, items) => (TypeCode::Integer, items.len() as i64),
        Kind::Boolean => (TypeCode::Boolean, 0),
        Kind::String => (TypeCode::String, 0),
    };
    let settable = match v.causality {
        Causality::Input => Settable::Input,
        Causality::Parameter => Settable::Parameter,
        _ => Settable::Never,
    };
    let group_bits = match v.causality {
        Causality::Output if v.depends_on.is_empty() => STATE_GROUP,
        Causality::Output => FEEDTHROUGH_GROUP,
        _ => 0,
    };
    let feeds_through = all.iter().any(|o| o.depends_on.contains(&v.name.as_str()));
    let (min, max) = (v.min.unwrap_or(f64::NEG_INFINITY), v.max.unwrap_or(f64::INFINITY));
    Slot { type_code, settable, group_bits, feeds_through, min, max, items }
}

impl ModelKind {
    pub const ALL: [ModelKind; 3] = [ModelKind::MotorThermal, ModelKind::DeratingController, ModelKind::Vehicle];

    /// The model's declaration with its GUID and value-reference slots. Built for each
    /// instance (tens of microseconds beside milliseconds of initialisation) and dropped with
    /// it: a cache in a static would outlive the library when an importer unloads it.
    pub fn registered(self) -> Registered {
        let spec = match self {
            ModelKind::MotorThermal => MotorThermalFmu::spec(),
            ModelKind::DeratingController => DeratingControllerFmu::spec(),
            ModelKind::Vehicle => VehicleFmu::spec(),
        };
        let guid = spec.guid();
        let slots = spec.variables.iter().map(|v| slot_of(v, &spec.variables)).collect();
        Registered { kind: self, spec, guid, slots }
    }

    /// The declaration of the model whose GUID this is, or why there is none.
    pub fn for_guid(guid: &str) -> Result<Registered, ModelError> {
        let mut known = Vec::new();
        for kind in Self::ALL {
            let registered = kind.registered();
            if registered.guid == guid {
                return Ok(registered);
            }
            known.push(format!("{} {}", registered.spec.identifier, registered.guid));
        }
        Err(ModelError::UnknownModel(format!("GUID {guid} matches none of this binary's models ({})", known.join(", "))))
    }

    /// Whether a serialized model state parses into this model's state type.
    pub fn check_state(self, state: &serde_json::Value) -> Result<(), ModelError> {
        fn parses<M: FmuModel>(state: &serde_json::Value) -> Result<(), ModelError> {
            parse_state::<M>(state).map(|_| ())
        }
        match self {
            ModelKind::MotorThermal => parses::<MotorThermalFmu>(state),
            ModelKind::DeratingController => parses::<DeratingControllerFmu>(state),
            ModelKind::Vehicle => parses::<VehicleFmu>(state),
        }
    }

    pub fn build(self, spec: &ModelSpec, values: &Values, resources: Option<&Path>) -> Result<Box<dyn DynModel>, ModelError> {
        Ok(match self {
            ModelKind::MotorThermal => Box::new(MotorThermalFmu::build(spec, values, resources)?),
            ModelKind::DeratingController => Box::new(DeratingControllerFmu::build(spec, values, resources)?),
            ModelKind::Vehicle => Box::new(VehicleFmu::build(spec, values, resources)?),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A refusal says what kind of thing was wrong: a parameter, a resource, the GUID.
    #[test]
    fn refusals_are_typed_by_what_was_wrong() {
        let registered = ModelKind::Vehicle.registered();
        let spec = &registered.spec;
        let mut values = Values::start(spec);
        let track = spec.variables.iter().position(|v| v.name == "track_file").unwrap();
        values.strings[track] = "circuit.json".into();
        assert!(matches!(ModelKind::Vehicle.build(spec, &values, None), Err(ModelError::Resource(_))));
        let mut values = Values::start(spec);
        let mass = spec.variables.iter().position(|v| v.name == "vehicle.mass").unwrap();
        values.numbers[mass] = -1.0;
        assert!(matches!(ModelKind::Vehicle.build(spec, &values, None), Err(ModelError::Parameter(_))));
        assert!(matches!(ModelKind::for_guid("{not-ours}"), Err(ModelError::UnknownModel(_))));
    }

    /// A parameter at a bound of its declared range (in the FMU's unit) is in range for the
    /// core too (issue 20: `basic.end` at 1273.15 K came back as 1000.0000000000001 degC and
    /// was refused); the motor's inputs take every speed and torque an in-range motor has.
    #[test]
    fn parameters_at_their_declared_bounds_are_accepted_and_ranges_agree() {
        for kind in ModelKind::ALL {
            let spec = &kind.registered().spec;
            for (i, v) in spec.variables.iter().enumerate() {
                let Some((path, _)) = v.core_path else { continue };
                for bound in [v.min, v.max].into_iter().flatten() {
                    let mut values = Values::start(spec);
                    values.numbers[i] = bound;
                    if let Err(e) = values.params(spec) {
                        // Bounds that break a rule between parameters (an end below its start)
                        // are refused for that rule, never for the bound itself.
                        assert!(
                            matches!(e, ModelError::Parameter(_)) && !e.to_string().contains(&format!("`{path}` must lie in")),
                            "{path} at {bound}: {e}"
                        );
                    }
                }
            }
        }
        let speed = spec_variable(ModelKind::MotorThermal, "motor_speed");
        let fastest = fmu_core::params::rpm_to_rad_s(fmu_core::params::parameter_info("motor.max_speed_rpm").unwrap().max);
        assert!(speed.max.unwrap() >= fastest * (1.0 - 1e-15) && speed.min.unwrap() <= -fastest * (1.0 - 1e-15));
        let torque = spec_variable(ModelKind::MotorThermal, "motor_torque");
        assert!(torque.max.unwrap() >= fmu_core::params::parameter_info("motor.max_torque").unwrap().max);
    }

    fn spec_variable(kind: ModelKind, name: &str) -> crate::spec::Variable {
        let spec = &kind.registered().spec;
        spec.variables[spec.index_of(name).unwrap()].clone()
    }

    /// Each output group writes exactly its outputs, so lazy refreshing can never serve a
    /// value that was not computed.
    #[test]
    fn output_groups_cover_their_outputs_exactly() {
        for kind in ModelKind::ALL {
            let registered = kind.registered();
            let mut values = Values::start(&registered.spec);
            let model = kind.build(&registered.spec, &values, None).unwrap();
            for (group_under_test, bit) in [(OutputGroup::State, STATE_GROUP), (OutputGroup::Feedthrough, FEEDTHROUGH_GROUP)] {
                for (i, slot) in registered.slots.iter().enumerate() {
                    if slot.group_bits != 0 {
                        values.numbers[i] = f64::NAN;
                    }
                }
                model.outputs(&mut values, group_under_test);
                for (i, slot) in registered.slots.iter().enumerate() {
                    let name = &registered.spec.variables[i].name;
                    if slot.group_bits == bit {
                        assert!(!values.numbers[i].is_nan(), "{kind:?}: {name} not written by its group");
                    } else if slot.group_bits != 0 {
                        assert!(values.numbers[i].is_nan(), "{kind:?}: {name} written by the wrong group");
                    }
                }
            }
        }
    }
}
