//! Values across the C ABI as the master holds them (f64): typed reads and writes of
//! connected variables, and start values of the variable's own type.

use std::sync::Arc;

use model_description::{ScalarVariable, VariableKind};

use serde::Deserialize;

use super::plan::ReadType;
use super::{MasterError, Result};
use crate::importer::{Fmu, Instance};

/// The numeric type a variable is read and written with (None: a String).
/// A start value as a system file, an SSP parameter set or the command line gives it, before
/// it is set as the variable's own type (see `set_start`).
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(untagged)]
pub enum StartValue {
    Boolean(bool),
    Integer(i64),
    Float(f64),
    String(String),
}

impl std::fmt::Display for StartValue {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            StartValue::Boolean(b) => write!(f, "{b}"),
            StartValue::Integer(i) => write!(f, "{i}"),
            StartValue::Float(x) => write!(f, "{x:?}"),
            StartValue::String(s) => write!(f, "{s:?}"),
        }
    }
}

impl StartValue {
    /// The value's type as a message names it.
    pub fn type_str(&self) -> &'static str {
        match self {
            StartValue::Boolean(_) => "boolean",
            StartValue::Integer(_) => "integer",
            StartValue::Float(_) => "float",
            StartValue::String(_) => "string",
        }
    }
}

pub(super) fn read_type(v: &ScalarVariable) -> Option<ReadType> {
    match v.kind {
        VariableKind::Real(_) => Some(ReadType::Real),
        VariableKind::Integer(_) | VariableKind::Enumeration(_) => Some(ReadType::Integer),
        VariableKind::Boolean(_) => Some(ReadType::Boolean),
        VariableKind::String(_) => None,
    }
}

/// Writes `values` (as the master holds them, f64) to the inputs `vrs` of type `kind`.
pub(super) fn write_inputs(instance: &mut Instance, kind: ReadType, vrs: &[u32], values: &[f64], ints: &mut [i32]) -> Result<()> {
    match kind {
        ReadType::Real => instance.set_real(vrs, values)?,
        ReadType::Integer => {
            // Integer slots hold what an Integer output gave: exact in f64.
            for (int, &value) in ints.iter_mut().zip(values) {
                *int = value as i32;
            }
            instance.set_integer(vrs, ints)?
        }
        ReadType::Boolean => instance.set_boolean(vrs, &values.iter().map(|&v| v != 0.0).collect::<Vec<_>>())?,
    }
    Ok(())
}

/// Reads the outputs `vrs` of type `kind` into `out` as the master holds them (f64); `ints`
/// is the buffer for Integer and Boolean reads.
pub(super) fn read_outputs(instance: &mut Instance, kind: ReadType, vrs: &[u32], out: &mut [f64], ints: &mut [i32]) -> Result<()> {
    match kind {
        ReadType::Real => instance.get_real(vrs, out)?,
        ReadType::Integer => {
            instance.get_integer(vrs, ints)?;
            for (o, &v) in out.iter_mut().zip(ints.iter()) {
                *o = f64::from(v);
            }
        }
        ReadType::Boolean => {
            instance.get_boolean_raw(vrs, ints)?;
            for (o, &v) in out.iter_mut().zip(ints.iter()) {
                *o = f64::from(v != 0);
            }
        }
    }
    Ok(())
}

/// Sets a start value of the variable's own type: a Real from a number, an Integer from an
/// integer, an Enumeration from an integer or an item's name, a Boolean from a Boolean, a
/// String from a string; anything else is refused, naming the types (a Boolean once went
/// silently into the strategy enumeration).
pub fn set_start(instance: &mut Instance, fmu: &Arc<Fmu>, name: &str, value: &StartValue) -> Result<()> {
    let variable = fmu.variable(name)?.clone();
    let kind_name = match &variable.kind {
        VariableKind::Real(_) => "a Real",
        VariableKind::Integer(_) => "an Integer",
        VariableKind::Enumeration(_) => "an Enumeration",
        VariableKind::Boolean(_) => "a Boolean",
        VariableKind::String(_) => "a String",
    };
    let bad = || {
        MasterError::StartValue(format!(
            "{}: `{name}` is {kind_name}, and its start value is of type {}",
            fmu.path.display(),
            value.type_str()
        ))
    };
    match (&variable.kind, value) {
        (VariableKind::String(_), StartValue::String(s)) => instance.set_string(&[variable.value_reference], &[s])?,
        // An enumeration by its item's name (as SSP parameter sets give it).
        (VariableKind::Enumeration(e), StartValue::String(item)) => {
            let value = fmu.description.enumeration_value(&e.declared_type, item).ok_or_else(|| {
                MasterError::StartValue(format!("{}: `{item}` is no item of {} (`{name}`)", fmu.path.display(), e.declared_type))
            })?;
            instance.set_number(&variable, value as f64)?
        }
        (VariableKind::Real(_) | VariableKind::Integer(_) | VariableKind::Enumeration(_), StartValue::Float(f)) => {
            instance.set_number(&variable, *f)?
        }
        (VariableKind::Real(_) | VariableKind::Integer(_) | VariableKind::Enumeration(_), StartValue::Integer(i)) => {
            instance.set_number(&variable, *i as f64)?
        }
        (VariableKind::Boolean(_), StartValue::Boolean(b)) => instance.set_number(&variable, *b as u8 as f64)?,
        _ => return Err(bad()),
    }
    Ok(())
}
