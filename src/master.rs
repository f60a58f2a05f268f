//! A co-simulation master for FMI 2.0 CS FMUs: a system of components and connections,
//! fixed communication steps in integer ticks, Gauss-Seidel ordered by the FMUs' declared
//! direct feedthrough (or Jacobi), algebraic loops reported with their variables.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::Arc;

use model_description::{Causality, ScalarVariable, VariableKind};
use serde::Deserialize;

use crate::importer::{Fmu, ImportError, Instance, LogTarget};

/// The three-FMU lap system the main job runs.
pub const LAP_SYSTEM_TOML: &str = include_str!("../assets/lap-system.toml");

#[derive(Debug, thiserror::Error)]
pub enum MasterError {
    #[error(transparent)]
    Import(#[from] ImportError),
    #[error("system file: {0}")]
    System(String),
    #[error("algebraic loop through {0}")]
    AlgebraicLoop(String),
}

pub type Result<T> = std::result::Result<T, MasterError>;

#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Algorithm {
    /// Outputs are read in dependency order and passed on at once: direct feedthrough is
    /// resolved at the same communication point.
    #[default]
    GaussSeidel,
    /// All outputs are read, then all inputs set: feedthrough sees the previous point's values.
    Jacobi,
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
    pub start: BTreeMap<String, toml::Value>,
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
        toml::from_str(text).map_err(|e| MasterError::System(e.message().to_string()))
    }
}

/// Start values for a component (by name) from its loaded FMU.
pub type StartValues<'a> = dyn Fn(&str, &Fmu) -> Result<Vec<(String, toml::Value)>> + 'a;

struct Component {
    name: String,
    instance: Instance,
}

/// One move of the propagation plan: read outputs of one component into slots, or write
/// slots to inputs of one component; `scratch` keeps the call free of allocation.
enum Action {
    Get { component: usize, vrs: Vec<u32>, slots: Vec<usize>, scratch: Vec<f64> },
    Set { component: usize, vrs: Vec<u32>, slots: Vec<usize>, scratch: Vec<f64> },
}

pub struct System {
    components: Vec<Component>,
    plan: Vec<Action>,
    slots: Vec<f64>,
    step: f64,
    start_time: f64,
    ticks: u64,
    /// Output variable names per slot, for messages and results.
    slot_names: Vec<String>,
}

/// (component index, variable name) of `component.variable`.
fn split_port<'a>(port: &'a str, names: &[String]) -> Result<(usize, &'a str)> {
    let (component, variable) = port.split_once('.').ok_or_else(|| MasterError::System(format!("`{port}` is not `component.variable`")))?;
    let index = names.iter().position(|n| n == component).ok_or_else(|| MasterError::System(format!("`{port}`: no component `{component}`")))?;
    Ok((index, variable))
}

impl System {
    /// Loads, instantiates and initialises a system; FMU paths are relative to `base`.
    pub fn new(file: &SystemFile, base: &Path, step: f64, start_time: f64, log: LogTarget) -> Result<System> {
        Self::with_starts(file, base, step, start_time, log, &|_, _| Ok(Vec::new()))
    }

    /// As `new`, with start values a caller derives from each component's description
    /// (applied after the system file's own).
    pub fn with_starts(file: &SystemFile, base: &Path, step: f64, start_time: f64, log: LogTarget, starts: &StartValues<'_>) -> Result<System> {
        if !(step.is_finite() && step > 0.0) {
            return Err(MasterError::System(format!("step {step} must be positive")));
        }
        let names: Vec<String> = file.components.iter().map(|c| c.name.clone()).collect();
        let mut components = Vec::new();
        for def in &file.components {
            let fmu = Fmu::load(&base.join(&def.fmu))?;
            let mut instance = Instance::new(&fmu, &def.name, false, log.clone())?;
            instance.setup_experiment(start_time, None)?;
            for (name, value) in def.start.iter().map(|(n, v)| (n.clone(), v.clone())).chain(starts(&def.name, &fmu)?) {
                set_start(&mut instance, &fmu, &name, &value)?;
            }
            components.push(Component { name: def.name.clone(), instance });
        }
        let (plan, slot_names) = plan(file, &names, &components)?;
        let slots = vec![0.0; slot_names.len()];
        let mut system = System { components, plan, slots, step, start_time, ticks: 0, slot_names };
        for c in &mut system.components {
            c.instance.enter_initialization_mode()?;
        }
        system.propagate()?;
        for c in &mut system.components {
            c.instance.exit_initialization_mode()?;
        }
        Ok(system)
    }

    pub fn time(&self) -> f64 {
        self.start_time + self.ticks as f64 * self.step
    }

    pub fn step_size(&self) -> f64 {
        self.step
    }

    /// Passes every connection's value on, in the plan's order.
    pub fn propagate(&mut self) -> Result<()> {
        for action in &mut self.plan {
            match action {
                Action::Get { component, vrs, slots, scratch } => {
                    self.components[*component].instance.get_real(vrs, scratch)?;
                    for (&slot, &value) in slots.iter().zip(scratch.iter()) {
                        self.slots[slot] = value;
                    }
                }
                Action::Set { component, vrs, slots, scratch } => {
                    for (value, &slot) in scratch.iter_mut().zip(slots.iter()) {
                        *value = self.slots[slot];
                    }
                    self.components[*component].instance.set_real(vrs, scratch)?;
                }
            }
        }
        Ok(())
    }

    /// Every component steps from t to t + h; time is kept as an integer tick count.
    pub fn advance(&mut self) -> Result<()> {
        let t = self.time();
        for c in &mut self.components {
            c.instance.do_step(t, self.step)?;
        }
        self.ticks += 1;
        Ok(())
    }

    /// One communication step: propagate, then advance.
    pub fn step(&mut self) -> Result<()> {
        self.propagate()?;
        self.advance()
    }

    pub fn component(&mut self, name: &str) -> Option<&mut Instance> {
        self.components.iter_mut().find(|c| c.name == name).map(|c| &mut c.instance)
    }

    pub fn component_names(&self) -> Vec<&str> {
        self.components.iter().map(|c| c.name.as_str()).collect()
    }

    /// Connected outputs in the order they are read.
    pub fn evaluation_order(&self) -> Vec<&str> {
        self.plan
            .iter()
            .flat_map(|a| match a {
                Action::Get { slots, .. } => slots.iter().map(|&s| self.slot_names[s].as_str()).collect(),
                Action::Set { .. } => Vec::new(),
            })
            .collect()
    }

    /// Component index and variable of `component.variable`, resolved once.
    fn resolve(&self, port: &str) -> Result<(usize, ScalarVariable)> {
        let names: Vec<String> = self.components.iter().map(|c| c.name.clone()).collect();
        let (index, variable) = split_port(port, &names)?;
        Ok((index, self.components[index].instance.fmu().variable(variable)?.clone()))
    }

    /// Runs to `stop_time`, recording `ports` every `interval` steps (and at the end): the
    /// rows are time first, then the ports in order.
    pub fn run(&mut self, stop_time: f64, ports: &[String], interval: u64) -> Result<Vec<Vec<f64>>> {
        let ports = ports.iter().map(|p| self.resolve(p)).collect::<Result<Vec<_>>>()?;
        let steps = ((stop_time - self.start_time) / self.step).round().max(0.0) as u64;
        let interval = interval.max(1);
        let mut rows = Vec::new();
        for k in 0..=steps {
            self.propagate()?;
            if k % interval == 0 || k == steps {
                let mut row = vec![self.time()];
                for (index, variable) in &ports {
                    row.push(self.components[*index].instance.get_number(variable)?);
                }
                rows.push(row);
            }
            if k < steps {
                self.advance()?;
            }
        }
        Ok(rows)
    }

    pub fn terminate(&mut self) -> Result<()> {
        for c in &mut self.components {
            c.instance.terminate()?;
        }
        Ok(())
    }
}

fn set_start(instance: &mut Instance, fmu: &Arc<Fmu>, name: &str, value: &toml::Value) -> Result<()> {
    let variable = fmu.variable(name)?.clone();
    let bad = || MasterError::System(format!("{}: start value of `{name}` has the wrong type", fmu.path.display()));
    match (&variable.kind, value) {
        (VariableKind::String(_), toml::Value::String(s)) => instance.set_string(&[variable.value_reference], &[s])?,
        (_, toml::Value::Float(f)) => instance.set_number(&variable, *f)?,
        (_, toml::Value::Integer(i)) => instance.set_number(&variable, *i as f64)?,
        (_, toml::Value::Boolean(b)) => instance.set_number(&variable, *b as u8 as f64)?,
        _ => return Err(bad()),
    }
    Ok(())
}

/// The propagation plan. Nodes are connected outputs; an output depends on the outputs
/// feeding the inputs it has direct feedthrough from (per ModelStructure).
fn plan(file: &SystemFile, names: &[String], components: &[Component]) -> Result<(Vec<Action>, Vec<String>)> {
    /// A connected output: a node of the plan, and the slot its value lives in.
    struct Output {
        component: usize,
        name: String,
        vr: u32,
    }
    struct Connection {
        from_slot: usize,
        to: (usize, u32),
        to_name: String,
    }
    let mut connections: Vec<Connection> = Vec::new();
    let mut outputs: Vec<Output> = Vec::new();
    for c in &file.connections {
        let (from_c, from_v) = split_port(&c.from, names)?;
        let (to_c, to_v) = split_port(&c.to, names)?;
        let from_var = components[from_c].instance.fmu().variable(from_v)?;
        let to_var = components[to_c].instance.fmu().variable(to_v)?;
        if from_var.causality() != Causality::Output || to_var.causality() != Causality::Input {
            return Err(MasterError::System(format!("{} -> {}: connections go from an output to an input", c.from, c.to)));
        }
        if !matches!(from_var.kind, VariableKind::Real(_)) || !matches!(to_var.kind, VariableKind::Real(_)) {
            return Err(MasterError::System(format!("{} -> {}: only Real variables can be connected", c.from, c.to)));
        }
        if connections.iter().any(|k| k.to == (to_c, to_var.value_reference)) {
            return Err(MasterError::System(format!("{} is connected twice", c.to)));
        }
        let from_slot = match outputs.iter().position(|o| o.component == from_c && o.name == from_v) {
            Some(slot) => slot,
            None => {
                outputs.push(Output { component: from_c, name: from_v.to_string(), vr: from_var.value_reference });
                outputs.len() - 1
            }
        };
        connections.push(Connection { from_slot, to: (to_c, to_var.value_reference), to_name: to_v.to_string() });
    }
    let slot_names: Vec<String> = outputs.iter().map(|o| format!("{}.{}", names[o.component], o.name)).collect();
    let n = outputs.len();
    // depends[i]: outputs that must be read before output i. Jacobi waits on nothing, so its
    // order is the declaration order and every output is on level 0 below.
    let mut depends: Vec<Vec<usize>> = vec![Vec::new(); n];
    if file.algorithm == Algorithm::GaussSeidel {
        for (i, output) in outputs.iter().enumerate() {
            let feedthrough = components[output.component].instance.fmu().description.feedthrough(&output.name).unwrap_or_default();
            for input in feedthrough {
                if let Some(k) = connections.iter().find(|k| k.to.0 == output.component && k.to_name == input.name) {
                    depends[i].push(k.from_slot);
                }
            }
        }
    }
    let order = topological_order(&depends).map_err(|cycle| MasterError::AlgebraicLoop(cycle.iter().map(|&i| slot_names[i].clone()).collect::<Vec<_>>().join(" -> ")))?;
    // Level by level: an output's level is one more than the highest of the outputs it waits
    // on, so the outputs of one level never wait on each other. Each level reads its outputs
    // with one call per component, then passes them on with one call per receiving component.
    let mut level = vec![0usize; n];
    for &slot in &order {
        level[slot] = depends[slot].iter().map(|&d| level[d] + 1).max().unwrap_or(0);
    }
    let levels = level.iter().copied().max().map_or(0, |m| m + 1);
    // (component, value references, slots) per component, in order of first appearance
    fn grouped(items: impl Iterator<Item = (usize, u32, usize)>) -> Vec<(usize, Vec<u32>, Vec<usize>)> {
        let mut groups: Vec<(usize, Vec<u32>, Vec<usize>)> = Vec::new();
        for (component, vr, slot) in items {
            match groups.iter_mut().find(|(c, _, _)| *c == component) {
                Some((_, vrs, slots)) => {
                    vrs.push(vr);
                    slots.push(slot);
                }
                None => groups.push((component, vec![vr], vec![slot])),
            }
        }
        groups
    }
    let mut actions = Vec::new();
    for l in 0..levels {
        let slots: Vec<usize> = order.iter().copied().filter(|&s| level[s] == l).collect();
        for (component, vrs, slots) in grouped(slots.iter().map(|&s| (outputs[s].component, outputs[s].vr, s))) {
            actions.push(Action::Get { component, scratch: vec![0.0; vrs.len()], vrs, slots });
        }
        let sinks = slots.iter().flat_map(|&s| connections.iter().filter(move |k| k.from_slot == s).map(move |k| (k.to.0, k.to.1, s)));
        for (component, vrs, slots) in grouped(sinks) {
            actions.push(Action::Set { component, scratch: vec![0.0; vrs.len()], vrs, slots });
        }
    }
    Ok((actions, slot_names))
}

/// Kahn's algorithm, ties broken by index so the order is deterministic; on a cycle, the
/// nodes of one cycle.
fn topological_order(depends: &[Vec<usize>]) -> std::result::Result<Vec<usize>, Vec<usize>> {
    let n = depends.len();
    let mut done = vec![false; n];
    let mut order = Vec::with_capacity(n);
    while order.len() < n {
        let next = (0..n).find(|&i| !done[i] && depends[i].iter().all(|&d| done[d]));
        match next {
            Some(i) => {
                done[i] = true;
                order.push(i);
            }
            None => {
                // Walk dependencies among the remaining nodes until one repeats.
                let mut path = vec![(0..n).find(|&i| !done[i]).expect("some node remains")];
                loop {
                    let last = *path.last().unwrap();
                    let dep = *depends[last].iter().find(|&&d| !done[d]).expect("a remaining node waits on a remaining node");
                    if let Some(at) = path.iter().position(|&p| p == dep) {
                        let mut cycle: Vec<usize> = path[at..].to_vec();
                        cycle.reverse();
                        cycle.push(cycle[0]);
                        return Err(cycle);
                    }
                    path.push(dep);
                }
            }
        }
    }
    Ok(order)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn topological_order_and_cycles() {
        assert_eq!(topological_order(&[vec![1], vec![], vec![0, 1]]), Ok(vec![1, 0, 2]));
        let cycle = topological_order(&[vec![2], vec![0], vec![1], vec![]]).unwrap_err();
        assert_eq!(cycle.first(), cycle.last());
        assert_eq!(cycle.len(), 4);
    }

    #[test]
    fn the_embedded_lap_system_parses() {
        let system = SystemFile::parse(LAP_SYSTEM_TOML).unwrap();
        assert_eq!(system.components.len(), 3);
        assert_eq!(system.algorithm, Algorithm::GaussSeidel);
    }
}
