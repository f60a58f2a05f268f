//! The system file (TOML): components, their start values, connections, the algorithm.

use super::StartValue;
use std::collections::BTreeMap;
use std::path::PathBuf;

use serde::Deserialize;

use super::{MasterError, Result};

#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Algorithm {
    /// Every FMU steps from t to t + h on inputs held from t (a Jacobi step); at each
    /// communication point the outputs are read in the order of the declared direct
    /// feedthrough and passed on at once, so feedthrough is resolved at the same point. This
    /// is OMSimulator's fixed-step master (bit for bit at a power-of-two step).
    #[default]
    JacobiFeedthrough,
    /// All outputs are read, then all inputs set: feedthrough sees the previous point's values.
    Jacobi,
    /// The FMUs step one after another in dependency order (a component after those it has
    /// inputs from; the system file's order breaks cycles), each on its predecessors'
    /// outputs at t + h. Communication points are resolved as by `JacobiFeedthrough`.
    GaussSeidel,
}

impl Algorithm {
    const NAMES: [(Algorithm, &'static str); 3] =
        [(Algorithm::JacobiFeedthrough, "jacobi-feedthrough"), (Algorithm::Jacobi, "jacobi"), (Algorithm::GaussSeidel, "gauss-seidel")];

    /// The name a system file uses.
    pub fn name(self) -> &'static str {
        Self::NAMES.iter().find(|(a, _)| *a == self).map_or("jacobi-feedthrough", |(_, n)| n)
    }

    pub fn from_name(name: &str) -> Option<Algorithm> {
        Self::NAMES.iter().find(|(_, n)| *n == name).map(|(a, _)| *a)
    }
}

/// A system file (TOML): components, their start values, connections.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SystemFile {
    #[serde(default)]
    pub algorithm: Algorithm,
    pub components: Vec<ComponentFile>,
    #[serde(default)]
    pub connections: Vec<ConnectionFile>,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ComponentFile {
    pub name: String,
    /// Path of the .fmu, relative to the system file's folder (or the FMU folder given).
    pub fmu: PathBuf,
    /// Start values by variable name (numbers, booleans or strings).
    #[serde(default)]
    pub start: BTreeMap<String, StartValue>,
}

/// `from` and `to` are `component.variable`.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ConnectionFile {
    pub from: String,
    pub to: String,
}

impl SystemFile {
    pub fn parse(text: &str) -> Result<Self> {
        let file: SystemFile = toml::from_str(text).map_err(|e| MasterError::SystemFile(e.message().to_string()))?;
        file.check()?;
        Ok(file)
    }

    /// What every system must be, whatever file it came from: at least one component, each
    /// name once (a second `motor` was stepped and never connected).
    pub fn check(&self) -> Result<()> {
        if self.components.is_empty() {
            return Err(MasterError::SystemFile("the system has no components".into()));
        }
        for (i, c) in self.components.iter().enumerate() {
            if self.components[..i].iter().any(|other| other.name == c.name) {
                return Err(MasterError::SystemFile(format!("two components are named `{}`", crate::ssp::clip(&c.name))));
            }
        }
        Ok(())
    }
}
