//! A co-simulation master for FMI 2.0 and 3.0 CS FMUs: a system of components and connections,
//! fixed communication steps in integer ticks (a shorter last one lands on the stop time),
//! three algorithms (see `Algorithm`), algebraic loops reported with their variables.
//!
//! Here: the `System` and its run loop. Beside it: `file` (the system file), `plan` (the
//! order of reads and writes from the declared feedthrough), `io` (typed values across the
//! C ABI, start values), `rows` (where rows go, what a run gives, interrupts, the bounds a
//! run is checked against), `error`.

use std::path::{Path, PathBuf};
use std::sync::Arc;

use model_description::{Causality, ScalarVariable};

use crate::importer::{Fmu, Instance, LogTarget, StepStatus};

mod error;
mod file;
mod io;
mod plan;
mod rows;

pub use error::{MasterError, Result};
pub use file::{Algorithm, ComponentFile, ConnectionFile, SystemFile};
use io::{read_outputs, read_type, write_inputs};
pub use io::{set_start, StartValue};
use plan::{Action, Connection, Node, Plan, ReadType};
pub use rows::{check_step, check_work, shortest, step_plan, Interrupt, RowSink, Run, MAX_ROWS, MAX_STEPS};

/// The three-FMU lap system the main job runs.
pub const LAP_SYSTEM_TOML: &str = include_str!("../../assets/lap-system.toml");

/// Start values for a component (by name) from its loaded FMU.
pub type StartValues<'a> = dyn Fn(&str, &Fmu) -> Result<Vec<(String, StartValue)>> + 'a;

struct Component {
    name: String,
    instance: Instance,
}

pub struct System {
    components: Vec<Component>,
    algorithm: Algorithm,
    nodes: Vec<Node>,
    connections: Vec<Connection>,
    plan: Plan,
    step: f64,
    start_time: f64,
    ticks: u64,
    /// The time after a last step shorter than `step`, which lands on the stop time.
    end_time: Option<f64>,
    /// The order components step in under Gauss-Seidel.
    step_order: Vec<usize>,
    /// Looked at before every step, if set.
    interrupt: Option<Interrupt>,
}

/// (component index, variable name) of `component.variable`.
fn split_port<'a>(port: &'a str, names: &[String]) -> Result<(usize, &'a str)> {
    let shown = crate::ssp::clip(port);
    let (component, variable) = port.split_once('.').ok_or_else(|| MasterError::Port(format!("`{shown}` is not `component.variable`")))?;
    let index = names
        .iter()
        .position(|n| n == component)
        .ok_or_else(|| MasterError::Port(format!("`{shown}`: no component `{}`", crate::ssp::clip(component))))?;
    Ok((index, variable))
}

impl System {
    /// Loads, instantiates and initialises a system; FMU paths are relative to `base`.
    pub fn new(file: &SystemFile, base: &Path, step: f64, start_time: f64, log: LogTarget) -> Result<System> {
        Self::with_starts(file, base, step, start_time, log, &|_, _| Ok(Vec::new()))
    }

    /// As `new`, with start values a caller derives from each component's description
    /// (applied after the system file's own).
    pub fn with_starts(
        file: &SystemFile,
        base: &Path,
        step: f64,
        start_time: f64,
        log: LogTarget,
        starts: &StartValues<'_>,
    ) -> Result<System> {
        check_step(step)?;
        file.check()?;
        let mut components = Vec::new();
        // One FMU file used by several components is unpacked and loaded once, its instances
        // apart (FMI 2.0 lets one library hold many); what the system unpacks is bounded.
        let mut loaded: Vec<(PathBuf, Arc<Fmu>)> = Vec::new();
        let mut unpacked = 0u64;
        for def in &file.components {
            let path = base.join(&def.fmu);
            let canonical = std::fs::canonicalize(&path).unwrap_or_else(|_| path.clone());
            let fmu = match loaded.iter().find(|(p, _)| *p == canonical) {
                // One that may be instantiated only once per process is refused the second
                // time, as the standard asks.
                Some((_, fmu)) if fmu.once_per_process() => {
                    return Err(MasterError::SystemFile(format!(
                        "{}: the FMU can be instantiated only once per process (canBeInstantiatedOnlyOncePerProcess) and is in the system twice",
                        path.display()
                    )))
                }
                Some((_, fmu)) => fmu.clone(),
                None => {
                    unpacked = unpacked.saturating_add(Fmu::unpacked_size(&path)?);
                    if unpacked > crate::importer::MAX_SYSTEM_UNPACKED_BYTES {
                        return Err(MasterError::TooLarge(format!(
                            "{}: the system's FMUs would unpack to more than {} bytes together",
                            path.display(),
                            crate::importer::MAX_SYSTEM_UNPACKED_BYTES
                        )));
                    }
                    let fmu = Fmu::load(&path)?;
                    loaded.push((canonical, fmu.clone()));
                    fmu
                }
            };
            let mut instance = Instance::new(&fmu, &def.name, false, log.clone())?;
            instance.setup_experiment(start_time, None)?;
            for (name, value) in def.start.iter().map(|(n, v)| (n.clone(), v.clone())).chain(starts(&def.name, &fmu)?) {
                set_start(&mut instance, &fmu, &name, &value)?;
            }
            components.push(Component { name: def.name.clone(), instance });
        }
        let mut system = System {
            components,
            algorithm: file.algorithm,
            nodes: Vec::new(),
            connections: Vec::new(),
            plan: Plan::default(),
            step,
            start_time,
            ticks: 0,
            end_time: None,
            step_order: Vec::new(),
            interrupt: None,
        };
        system.connect(&file.connections)?;
        for c in &mut system.components {
            c.instance.enter_initialization_mode()?;
        }
        system.propagate()?;
        for c in &mut system.components {
            c.instance.exit_initialization_mode()?;
        }
        Ok(system)
    }

    fn component_names(&self) -> Vec<String> {
        self.components.iter().map(|c| c.name.clone()).collect()
    }

    /// The node reading `component.variable`, added if it is new.
    fn node(&mut self, component: usize, variable: &ScalarVariable) -> Result<usize> {
        if let Some(i) =
            self.nodes.iter().position(|n| n.component == component && n.vr == variable.value_reference && n.name == variable.name)
        {
            return Ok(i);
        }
        let Some(read) = read_type(variable) else {
            return Err(MasterError::Port(format!(
                "{}.{} is a String: only numbers can be read",
                self.components[component].name, variable.name
            )));
        };
        self.nodes.push(Node {
            component,
            name: variable.name.clone(),
            vr: variable.value_reference,
            read,
            waits_for: Vec::new(),
            connected: false,
        });
        Ok(self.nodes.len() - 1)
    }

    fn connect(&mut self, connections: &[ConnectionFile]) -> Result<()> {
        let names = self.component_names();
        for c in connections {
            let (from_c, from_v) = split_port(&c.from, &names)?;
            let (to_c, to_v) = split_port(&c.to, &names)?;
            let from_var = self.components[from_c].instance.fmu().variable(from_v)?.clone();
            let to_var = self.components[to_c].instance.fmu().variable(to_v)?.clone();
            if from_var.causality() != Causality::Output || to_var.causality() != Causality::Input {
                return Err(MasterError::Connection(format!("{} -> {}: connections go from an output to an input", c.from, c.to)));
            }
            if read_type(&from_var).is_none() || read_type(&from_var) != read_type(&to_var) {
                return Err(MasterError::Connection(format!(
                    "{} -> {}: connections join two Real, two Integer (or Enumeration) or two Boolean variables; String connections are not supported",
                    c.from, c.to
                )));
            }
            let kind = read_type(&to_var).expect("checked above");
            if self.connections.iter().any(|k| k.to_component == to_c && k.to_vr == to_var.value_reference && k.kind == kind) {
                return Err(MasterError::Connection(format!("{} is connected twice", c.to)));
            }
            let from = self.node(from_c, &from_var)?;
            self.nodes[from].connected = true;
            self.connections.push(Connection { from, to_component: to_c, to_vr: to_var.value_reference, kind });
        }
        // Jacobi waits on nothing among connected outputs: every one is read before any input is set.
        if self.algorithm != Algorithm::Jacobi {
            for i in 0..self.nodes.len() {
                self.nodes[i].waits_for = self.feedthrough_connections(i);
            }
        }
        self.step_order = self.dependency_order();
        self.replan()
    }

    /// Components in dependency order: each after the components it has inputs from, the
    /// system file's order deciding among the ready ones and breaking cycles.
    fn dependency_order(&self) -> Vec<usize> {
        let n = self.components.len();
        let sources = |c: usize| {
            self.connections.iter().filter(move |k| k.to_component == c).map(|k| self.nodes[k.from].component).filter(move |&s| s != c)
        };
        let mut done = vec![false; n];
        let mut order = Vec::with_capacity(n);
        while order.len() < n {
            let ready = (0..n).find(|&c| !done[c] && sources(c).all(|s| done[s]));
            // In a cycle nothing is ready: the first one listed goes first.
            let next = ready.unwrap_or_else(|| (0..n).find(|&c| !done[c]).expect("a component is left"));
            done[next] = true;
            order.push(next);
        }
        order
    }

    /// The order components step in under Gauss-Seidel, by name.
    pub fn step_order(&self) -> Vec<&str> {
        self.step_order.iter().map(|&c| self.components[c].name.as_str()).collect()
    }

    /// The connections into the inputs that node `i` has direct feedthrough from.
    fn feedthrough_connections(&self, i: usize) -> Vec<usize> {
        let node = &self.nodes[i];
        let fmu = self.components[node.component].instance.fmu();
        // An output ModelStructure does not list may depend on anything: assume every input.
        let inputs = fmu
            .description
            .feedthrough(&node.name)
            .unwrap_or_else(|| fmu.description.model_variables.variables.iter().filter(|v| v.causality() == Causality::Input).collect());
        inputs
            .iter()
            .filter_map(|input| {
                self.connections
                    .iter()
                    .position(|k| k.to_component == node.component && k.to_vr == input.value_reference && Some(k.kind) == read_type(input))
            })
            .collect()
    }

    /// Reads `ports` (`component.variable`, any numeric variable) at every communication point
    /// from now on: an output as soon as the inputs it depends on are set, an input once it is
    /// set, anything else after all connections are passed on; in the calls the propagation
    /// makes anyway where it can. Returns their handles for `value`.
    pub fn watch<S: AsRef<str>>(&mut self, ports: &[S]) -> Result<Vec<usize>> {
        let names = self.component_names();
        let mut slots = Vec::new();
        for port in ports {
            let (component, variable) = split_port(port.as_ref(), &names)?;
            let variable = self.components[component].instance.fmu().variable(variable)?.clone();
            let i = self.node(component, &variable)?;
            if !self.nodes[i].connected {
                let into_component = |k: &&Connection| k.to_component == component;
                let connections = self.connections.iter().enumerate();
                self.nodes[i].waits_for = match variable.causality() {
                    Causality::Output => self.feedthrough_connections(i),
                    // an input is read once the master has set it
                    Causality::Input => {
                        let kind = read_type(&variable);
                        connections
                            .filter(|(_, k)| into_component(k) && k.to_vr == variable.value_reference && Some(k.kind) == kind)
                            .map(|(k, _)| k)
                            .collect()
                    }
                    // ModelStructure says nothing of the rest: read after every input is set
                    _ => connections.filter(|(_, k)| into_component(k)).map(|(k, _)| k).collect(),
                };
            }
            slots.push(i);
        }
        self.replan()?;
        // The new reads take effect at once: values at the current communication point.
        self.propagate()?;
        Ok(slots)
    }

    /// The value of a watched (or connected) output at the last propagation.
    #[inline]
    pub fn value(&self, handle: usize) -> f64 {
        self.plan.slots[self.plan.position[handle]]
    }

    pub fn time(&self) -> f64 {
        if let Some(end) = self.end_time {
            return end;
        }
        self.start_time + self.ticks as f64 * self.step
    }

    pub fn step_size(&self) -> f64 {
        self.step
    }

    /// The plan for the nodes and connections as they are now.
    fn replan(&mut self) -> Result<()> {
        let label = |i: usize| format!("{}.{}", self.components[self.nodes[i].component].name, self.nodes[i].name);
        self.plan = Plan::build(&self.nodes, &self.connections)
            .map_err(|cycle| MasterError::AlgebraicLoop(cycle.iter().map(|&i| label(i)).collect::<Vec<_>>().join(" -> ")))?;
        Ok(())
    }

    /// Reads every node and passes every connection's value on, in the plan's order.
    pub fn propagate(&mut self) -> Result<()> {
        for action in &mut self.plan.actions {
            match action {
                Action::Get { component, read, vrs, slots, ints, .. } => {
                    read_outputs(&mut self.components[*component].instance, *read, vrs, &mut self.plan.slots[slots.clone()], ints)?;
                }
                Action::Set { component, write, vrs, sources, scratch, ints, .. } => {
                    for (value, &slot) in scratch.iter_mut().zip(sources.iter()) {
                        *value = self.plan.slots[slot];
                    }
                    write_inputs(&mut self.components[*component].instance, *write, vrs, scratch, ints)?;
                }
            }
        }
        Ok(())
    }

    /// Every component steps from t to t + h; time is kept as an integer tick count.
    pub fn advance(&mut self) -> Result<()> {
        self.advance_by(self.step)
    }

    /// As `advance` with a step of `h`; a step other than the system's is the last one.
    fn advance_by(&mut self, h: f64) -> Result<()> {
        let t = self.time();
        if let Some(interrupt) = &self.interrupt {
            interrupt.check(t)?;
        }
        let sequential = self.algorithm == Algorithm::GaussSeidel;
        for position in 0..self.components.len() {
            let c = if sequential { self.step_order[position] } else { position };
            if sequential {
                self.pass_inputs(c)?;
            }
            let component = &mut self.components[c];
            if component.instance.do_step(t, h)? == StepStatus::Discarded {
                return Err(MasterError::Discarded(component.instance.discard_reason(t, h)));
            }
        }
        if h == self.step {
            self.ticks += 1;
        } else {
            self.end_time = Some(t + h);
        }
        Ok(())
    }

    /// Sets component `c`'s connected inputs from its sources' outputs as they are now (under
    /// Gauss-Seidel: at t + h for the sources that stepped already).
    fn pass_inputs(&mut self, c: usize) -> Result<()> {
        for k in 0..self.connections.len() {
            if self.connections[k].to_component != c {
                continue;
            }
            let node = &self.nodes[self.connections[k].from];
            let (source, vr, kind) = (node.component, node.vr, self.connections[k].kind);
            let mut value = [0.0];
            read_outputs(&mut self.components[source].instance, kind, &[vr], &mut value, &mut [0])?;
            let to_vr = self.connections[k].to_vr;
            write_inputs(&mut self.components[c].instance, kind, &[to_vr], &value, &mut [0])?;
        }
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

    /// Connected outputs in the order they are read.
    pub fn evaluation_order(&self) -> Vec<String> {
        self.plan
            .actions
            .iter()
            .flat_map(|a| match a {
                Action::Get { component, nodes, .. } => nodes
                    .iter()
                    .filter(|&&n| self.nodes[n].connected)
                    .map(|&n| format!("{}.{}", self.components[*component].name, self.nodes[n].name))
                    .collect(),
                Action::Set { .. } => Vec::new(),
            })
            .collect()
    }

    /// The calls of one propagation, a line each: `get COMPONENT OUTPUT...` or
    /// `set COMPONENT INPUT<-COMPONENT.OUTPUT...` (then each component's fmi2DoStep).
    pub fn describe_plan(&self) -> Vec<String> {
        let port = |node: usize| format!("{}.{}", self.components[self.nodes[node].component].name, self.nodes[node].name);
        self.plan
            .actions
            .iter()
            .map(|action| match action {
                Action::Get { component, read, nodes, .. } => {
                    let names: Vec<&str> = nodes.iter().map(|&n| self.nodes[n].name.as_str()).collect();
                    let call = match read {
                        ReadType::Real => "get",
                        ReadType::Integer => "get-integer",
                        ReadType::Boolean => "get-boolean",
                    };
                    format!("{call} {} {}", self.components[*component].name, names.join(" "))
                }
                Action::Set { component, write, vrs, nodes, .. } => {
                    let fmu = self.components[*component].instance.fmu();
                    let inputs: Vec<String> = vrs
                        .iter()
                        .zip(nodes)
                        .map(|(&vr, &s)| {
                            let input = fmu
                                .description
                                .model_variables
                                .variables
                                .iter()
                                .find(|v| v.value_reference == vr && v.causality() == Causality::Input && read_type(v) == Some(*write))
                                .map_or("?", |v| v.name.as_str());
                            format!("{input}<-{}", port(s))
                        })
                        .collect();
                    let call = match write {
                        ReadType::Real => "set",
                        ReadType::Integer => "set-integer",
                        ReadType::Boolean => "set-boolean",
                    };
                    format!("{call} {} {}", self.components[*component].name, inputs.join(" "))
                }
            })
            .collect()
    }

    /// Runs to `stop_time`, recording `ports` every `interval` steps (and at the end): the
    /// rows are time first, then the ports in order. A stop time that is no multiple of the
    /// step gets a shorter last step that lands on it. A component that discards a step
    /// ends the run there: the rows so far come back with the reason.
    pub fn run(&mut self, stop_time: f64, ports: &[String], interval: u64) -> Result<Run> {
        let mut rows = Vec::new();
        let stopped = self.run_into(stop_time, ports, interval, &mut rows)?;
        Ok(Run { rows, stopped })
    }

    fn check_stop_time(&self, stop_time: f64) -> Result<()> {
        if !(stop_time.is_finite() && stop_time >= self.start_time) {
            return Err(MasterError::Argument(format!(
                "the stop time ({stop_time} s) must be finite and not before the start time ({} s)",
                self.start_time
            )));
        }
        Ok(())
    }

    /// How many rows `run` to `stop_time` recording every `interval`-th step writes at most
    /// (the first and the last point included, and one more should a component end the run
    /// by discarding a step), for a caller that reserves them up front.
    pub fn planned_rows(&self, stop_time: f64, interval: u64) -> Result<u64> {
        self.check_stop_time(stop_time)?;
        let (full, last) = step_plan(stop_time - self.start_time, self.step)?;
        let steps = full + last.is_some() as u64;
        let interval = interval.max(1);
        check_work(steps, interval)?;
        Ok(steps / interval + 2)
    }

    /// `run`, each row handed to `sink` as it is computed; returns why the run ended early,
    /// if a component discarded a step. An error part way is `Stopped` with its time, the
    /// rows before it delivered.
    pub fn run_into(&mut self, stop_time: f64, ports: &[String], interval: u64, sink: &mut dyn RowSink) -> Result<Option<String>> {
        self.check_stop_time(stop_time)?;
        let (full, last) = step_plan(stop_time - self.start_time, self.step)?;
        if let (Some(_), Some(fixed)) = (last, self.components.iter().find(|c| c.instance.fmu().fixed_step_only())) {
            return Err(fixed_step_refusal(stop_time - self.start_time, self.step, &fixed.name, fixed.instance.fmu()));
        }
        let steps = full + last.is_some() as u64;
        let interval = interval.max(1);
        check_work(steps, interval)?;
        let handles = self.watch(ports)?;
        sink.header(&std::iter::once("time".to_string()).chain(ports.iter().cloned()).collect::<Vec<_>>())?;
        let mut row = vec![0.0; handles.len() + 1];
        let mut last_row_time = None;
        let stopped_at = |time_s: f64| move |e: MasterError| MasterError::Stopped { time_s, cause: Box::new(e) };
        for k in 0..=steps {
            self.propagate().map_err(stopped_at(self.time()))?;
            if k % interval == 0 || k == steps {
                self.read_row(&handles, &mut row);
                sink.row(&row)?;
                last_row_time = Some(row[0]);
            }
            if k == steps {
                break;
            }
            let h = if k < full { self.step } else { last.unwrap_or(self.step) };
            match self.advance_by(h) {
                Ok(()) => {}
                Err(MasterError::Discarded(reason)) => {
                    // The state at the last completed point, so the rows end with it.
                    if last_row_time != Some(self.time()) {
                        self.read_row(&handles, &mut row);
                        sink.row(&row)?;
                    }
                    return Ok(Some(reason));
                }
                Err(e @ MasterError::Interrupted(_)) => return Err(e),
                Err(e) => return Err(stopped_at(self.time())(e)),
            }
        }
        Ok(None)
    }

    fn read_row(&self, handles: &[usize], row: &mut [f64]) {
        row[0] = self.time();
        for (value, &h) in row[1..].iter_mut().zip(handles) {
            *value = self.value(h);
        }
    }

    /// Makes `run` and `advance` stop with `Interrupted` once `interrupt` is raised.
    pub fn set_interrupt(&mut self, interrupt: Interrupt) {
        self.interrupt = Some(interrupt);
    }

    pub fn terminate(&mut self) -> Result<()> {
        for c in &mut self.components {
            c.instance.terminate()?;
        }
        Ok(())
    }
}

/// Why a run whose last step would be shorter cannot go to an FMU that takes steps of one
/// size only.
pub fn fixed_step_refusal(span: f64, step: f64, component: &str, fmu: &Fmu) -> MasterError {
    MasterError::Argument(format!(
        "a run of {span} s is no whole number of {step} s steps, and `{component}` ({}) takes steps of one size only (canHandleVariableCommunicationStepSize is not true): choose a stop time of k * {step} s",
        fmu.path.display()
    ))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_embedded_lap_system_parses() {
        let system = SystemFile::parse(LAP_SYSTEM_TOML).unwrap();
        assert_eq!(system.components.len(), 3);
        assert_eq!(system.algorithm, Algorithm::JacobiFeedthrough);
    }
}
