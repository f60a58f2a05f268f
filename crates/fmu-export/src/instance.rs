//! One FMU instance in safe Rust: values, the model, the state machine, FMU states and
//! logging. The C ABI (abi.rs) only translates pointers and calls in here.

use std::path::PathBuf;

use serde::{Deserialize, Serialize};

use crate::fsm::State;
use crate::models::{DynModel, ModelKind, OutputGroup, Settable, Slot, TypeCode, Values, FEEDTHROUGH_GROUP, STATE_GROUP};
use crate::spec::{Causality, Variable, LOG_CATEGORIES};

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(i32)]
pub enum Status {
    Ok = 0,
    Warning = 1,
    Discard = 2,
    Error = 3,
    Fatal = 4,
    Pending = 5,
}

/// A failed call: its status and what to tell the user. `poisons` moves the instance to the
/// Error state (the model itself failed); argument and call-order errors leave it as it was.
/// Boxed, so a result is two registers and the hot paths never move a message around.
#[derive(Debug, Clone, PartialEq)]
pub struct FmiError(Box<ErrorDetail>);

#[derive(Debug, Clone, PartialEq)]
pub struct ErrorDetail {
    pub status: Status,
    pub message: String,
    pub poisons: bool,
}

impl std::ops::Deref for FmiError {
    type Target = ErrorDetail;
    fn deref(&self) -> &ErrorDetail {
        &self.0
    }
}

impl FmiError {
    #[cold]
    pub fn usage(message: impl Into<String>) -> Self {
        Self(Box::new(ErrorDetail { status: Status::Error, message: message.into(), poisons: false }))
    }
    #[cold]
    pub fn model(message: impl Into<String>) -> Self {
        Self(Box::new(ErrorDetail { status: Status::Error, message: message.into(), poisons: true }))
    }
    #[cold]
    pub fn discard(message: impl Into<String>) -> Self {
        Self(Box::new(ErrorDetail { status: Status::Discard, message: message.into(), poisons: false }))
    }
}

pub type FmiResult<T> = Result<T, FmiError>;

/// Where log messages go: the importer's callback, or a test's collector.
pub trait LogSink: Send {
    fn log(&self, status: Status, category: &str, message: &str);
}

/// Everything an FMU state (fmi2FMUstate) captures.
pub struct Snapshot {
    kind: ModelKind,
    state: State,
    time: f64,
    values: Values,
    model: Option<Box<dyn DynModel>>,
    /// For snapshots read from bytes: the model's state, applied to a freshly built model.
    model_state: Option<serde_json::Value>,
}

/// The serialized form of a snapshot (after the magic bytes and the format version).
#[derive(Serialize, Deserialize)]
struct SerializedSnapshot {
    model: String,
    guid: String,
    state: State,
    time: f64,
    values: Values,
    model_state: Option<serde_json::Value>,
}

pub const SNAPSHOT_MAGIC: &[u8; 8] = b"DERATFMU";
/// 2: the PLP windows keep their two long means in one window (session 3).
/// 3: the controller keeps a state per critical component, an observer and settling.
pub const SNAPSHOT_FORMAT_VERSION: u32 = 3;

pub struct Instance {
    pub kind: ModelKind,
    /// The model's declaration, owned so that nothing outlives the last instance.
    registered: crate::models::Registered,
    pub state: State,
    pub name: String,
    values: Values,
    model: Option<Box<dyn DynModel>>,
    /// What must be recomputed before it is read: the output groups' bits, and MODEL_STALE
    /// when a parameter changed (which makes every group stale too). One mask, so the
    /// common get finds in one test that nothing is to be done.
    stale: u8,
    time: f64,
    /// The stop time fmi2SetupExperiment defined, if it did: no step may pass it.
    stop_time: Option<f64>,
    resources: Option<PathBuf>,
    logging_on: bool,
    categories: [bool; LOG_CATEGORIES.len()],
    sink: Box<dyn LogSink>,
}

/// The longest communication step taken (any longer one is infinite or nonsense: the age of
/// the universe is 4e17 s).
const MAX_STEP_S: f64 = 1e300;

/// Set when the model must be rebuilt from the parameters.
const MODEL_STALE: u8 = 4;
const EVERYTHING_STALE: u8 = MODEL_STALE | STATE_GROUP | FEEDTHROUGH_GROUP;

fn category_index(name: &str) -> Option<usize> {
    LOG_CATEGORIES.iter().position(|(n, _)| *n == name)
}

impl Instance {
    pub fn new(
        registered: crate::models::Registered,
        name: &str,
        resources: Option<PathBuf>,
        logging_on: bool,
        sink: Box<dyn LogSink>,
    ) -> Self {
        Self {
            kind: registered.kind,
            values: Values::start(&registered.spec),
            registered,
            state: State::Instantiated,
            name: name.into(),
            model: None,
            stale: EVERYTHING_STALE,
            time: 0.0,
            stop_time: None,
            resources,
            logging_on,
            categories: [true; LOG_CATEGORIES.len()],
            sink,
        }
    }

    #[inline]
    fn variables(&self) -> &[Variable] {
        &self.registered.spec.variables
    }

    /// Errors and fatal errors are always reported; the rest when logging is on for the category.
    #[inline]
    pub fn log(&self, status: Status, category: &str, message: &str) {
        if self.logging_on || matches!(status, Status::Error | Status::Fatal) {
            self.log_filtered(status, category, message);
        }
    }

    #[cold]
    fn log_filtered(&self, status: Status, category: &str, message: &str) {
        let always = matches!(status, Status::Error | Status::Fatal);
        let enabled = self.logging_on && category_index(category).is_none_or(|i| self.categories[i]);
        if always || enabled {
            self.sink.log(status, category, message);
        }
    }

    /// FMI 2.0, 2.1.5: no categories switch every category; with categories, on logs
    /// exactly those, off silences those. An unknown category changes nothing.
    pub fn set_debug_logging(&mut self, on: bool, categories: &[&str]) -> FmiResult<()> {
        if categories.is_empty() {
            self.logging_on = on;
            self.categories = [on; LOG_CATEGORIES.len()];
            return Ok(());
        }
        let indices = categories
            .iter()
            .map(|name| {
                category_index(name).ok_or_else(|| {
                    FmiError::usage(format!(
                        "unknown log category `{name}`; known: {}",
                        LOG_CATEGORIES.iter().map(|c| c.0).collect::<Vec<_>>().join(", ")
                    ))
                })
            })
            .collect::<FmiResult<Vec<usize>>>()?;
        if on {
            self.categories = [false; LOG_CATEGORIES.len()];
        }
        for i in indices {
            self.categories[i] = on;
        }
        self.logging_on = self.categories.iter().any(|&c| c);
        Ok(())
    }

    pub fn setup_experiment(&mut self, start_time: f64, stop_time: Option<f64>) -> FmiResult<()> {
        if !start_time.is_finite() {
            return Err(FmiError::usage(format!("start time {start_time} is not finite")));
        }
        if let Some(stop) = stop_time.filter(|stop| !(stop.is_finite() && *stop >= start_time)) {
            return Err(FmiError::usage(format!("stop time {stop} is not a finite time at or after the start time {start_time}")));
        }
        self.time = start_time;
        self.stop_time = stop_time;
        Ok(())
    }

    /// Builds the model from the parameters if they changed since.
    #[inline]
    fn ensure_model(&mut self) -> FmiResult<()> {
        if self.stale & MODEL_STALE != 0 || self.model.is_none() {
            self.build_model()?;
        }
        Ok(())
    }

    #[cold]
    fn build_model(&mut self) -> FmiResult<()> {
        let model = self
            .kind
            .build(&self.registered.spec, &self.values, self.resources.as_deref())
            .map_err(|e| FmiError::model(format!("cannot initialise {}: {e}", self.registered.spec.identifier)))?;
        self.model = Some(model);
        self.stale = STATE_GROUP | FEEDTHROUGH_GROUP;
        Ok(())
    }

    /// Brings the output groups in `groups` (bits) up to date, each only if it is stale.
    #[inline]
    fn refresh_groups(&mut self, groups: u8) -> FmiResult<()> {
        if groups & self.stale != 0 {
            self.refresh_stale(groups)?;
        }
        Ok(())
    }

    #[inline(never)]
    fn refresh_stale(&mut self, groups: u8) -> FmiResult<()> {
        self.ensure_model()?;
        let model = self.model.as_ref().expect("ensure_model built it");
        let due = groups & self.stale;
        if due & STATE_GROUP != 0 {
            model.outputs(&mut self.values, OutputGroup::State);
        }
        if due & FEEDTHROUGH_GROUP != 0 {
            model.outputs(&mut self.values, OutputGroup::Feedthrough);
        }
        self.stale &= !due;
        Ok(())
    }

    /// Every output up to date (for initialisation).
    fn refresh_all(&mut self) -> FmiResult<()> {
        self.ensure_model()?;
        self.refresh_groups(STATE_GROUP | FEEDTHROUGH_GROUP)
    }

    pub fn enter_initialization_mode(&mut self) -> FmiResult<()> {
        self.state = State::InitializationMode;
        self.ensure_model()
    }

    pub fn exit_initialization_mode(&mut self) -> FmiResult<()> {
        self.refresh_all()?;
        self.state = State::StepComplete;
        Ok(())
    }

    pub fn terminate(&mut self) -> FmiResult<()> {
        self.state = State::Terminated;
        Ok(())
    }

    pub fn reset(&mut self) -> FmiResult<()> {
        self.values = Values::start(&self.registered.spec);
        self.model = None;
        self.stale = EVERYTHING_STALE;
        self.time = 0.0;
        self.stop_time = None;
        self.state = State::Instantiated;
        Ok(())
    }

    /// The slot of `vr` if it is of type `code`.
    #[inline]
    fn slot(&self, vr: u32, code: TypeCode) -> FmiResult<&Slot> {
        match self.registered.slots.get(vr as usize) {
            Some(slot) if slot.type_code == code => Ok(slot),
            _ => Err(self.reference_error(vr, code)),
        }
    }

    #[cold]
    fn reference_error(&self, vr: u32, code: TypeCode) -> FmiError {
        match self.variables().get(vr as usize) {
            None => FmiError::usage(format!("unknown value reference {vr}")),
            Some(v) => FmiError::usage(format!("value reference {vr} (`{}`) is not of type {code:?}", v.name)),
        }
    }

    /// FMI 3.0's value reference of the independent variable `time` (after the declared ones).
    pub fn time_value_reference(&self) -> u32 {
        self.registered.spec.time_value_reference()
    }

    /// A declared variable and its slot, if `vr` names one.
    pub fn slot_of(&self, vr: u32) -> Option<(&Variable, &Slot)> {
        Some((self.variables().get(vr as usize)?, self.registered.slots.get(vr as usize)?))
    }

    /// Values of numeric variables (Real, Integer/Enumeration, Boolean) by reference, each
    /// converted by `convert` into `out`.
    #[inline]
    pub fn get_numbers<T>(&mut self, vrs: &[u32], code: TypeCode, out: &mut [T], convert: impl Fn(f64) -> T) -> FmiResult<()> {
        let mut groups = 0u8;
        for &vr in vrs {
            groups |= self.slot(vr, code)?.group_bits;
        }
        self.refresh_groups(groups)?;
        let numbers = &self.values.numbers;
        for (o, &vr) in out.iter_mut().zip(vrs) {
            *o = convert(numbers[vr as usize]);
        }
        Ok(())
    }

    #[cold]
    fn not_settable(&self, vr: u32) -> FmiError {
        let v = &self.variables()[vr as usize];
        match v.causality {
            Causality::Parameter => {
                FmiError::usage(format!("`{}` is a fixed parameter: it can be set only before fmi2ExitInitializationMode", v.name))
            }
            _ => FmiError::usage(format!("`{}` is an output and cannot be set", v.name)),
        }
    }

    #[cold]
    fn invalid_value(&self, vr: u32, value: f64) -> FmiError {
        let v = &self.variables()[vr as usize];
        match (v.min, v.max) {
            (Some(min), _) if value < min => FmiError::usage(format!("{value:?} is below the minimum {min:?} of `{}`", v.name)),
            (_, Some(max)) if value > max => FmiError::usage(format!("{value:?} is above the maximum {max:?} of `{}`", v.name)),
            _ => FmiError::usage(format!("{value} is not a valid value for `{}`", v.name)),
        }
    }

    /// Sets numeric variables; every value is checked before any is written. Inlined into
    /// each fmi2Set* so the checks of its one type are all that remain.
    #[inline(always)]
    pub fn set_numbers(&mut self, vrs: &[u32], values: &[f64], code: TypeCode) -> FmiResult<()> {
        let parameters_open = matches!(self.state, State::Instantiated | State::InitializationMode);
        let mut becomes_stale = 0u8;
        for (&vr, &value) in vrs.iter().zip(values) {
            let slot = self.slot(vr, code)?;
            becomes_stale |= match slot.settable {
                // An input only the step reads leaves every output as it is.
                Settable::Input if slot.feeds_through => FEEDTHROUGH_GROUP,
                Settable::Input => 0,
                Settable::Parameter if parameters_open => EVERYTHING_STALE,
                _ => return Err(self.not_settable(vr)),
            };
            let valid = match code {
                TypeCode::Real => value.is_finite() && value >= slot.min && value <= slot.max,
                TypeCode::Integer if slot.items > 0 => (1..=slot.items).contains(&(value as i64)),
                TypeCode::Integer => value >= slot.min && value <= slot.max,
                _ => true,
            };
            if !valid {
                return Err(self.invalid_value(vr, value));
            }
        }
        let numbers = &mut self.values.numbers;
        for (&vr, &value) in vrs.iter().zip(values) {
            numbers[vr as usize] = value;
        }
        self.stale |= becomes_stale;
        Ok(())
    }

    pub fn get_strings(&mut self, vrs: &[u32]) -> FmiResult<Vec<String>> {
        for &vr in vrs {
            self.slot(vr, TypeCode::String)?;
        }
        Ok(vrs.iter().map(|&vr| self.values.strings[vr as usize].clone()).collect())
    }

    pub fn set_strings(&mut self, vrs: &[u32], values: &[String]) -> FmiResult<()> {
        let parameters_open = matches!(self.state, State::Instantiated | State::InitializationMode);
        for &vr in vrs {
            match self.slot(vr, TypeCode::String)?.settable {
                Settable::Input => {}
                Settable::Parameter if parameters_open => {}
                _ => return Err(self.not_settable(vr)),
            }
        }
        for (&vr, value) in vrs.iter().zip(values) {
            self.values.strings[vr as usize] = value.clone();
        }
        self.stale = EVERYTHING_STALE;
        Ok(())
    }

    pub fn do_step(&mut self, communication_point: f64, h: f64) -> FmiResult<()> {
        // Plain comparisons, false for NaN. A finite bound, not infinity: LLVM turns
        // `0 < h < inf` into a float classification of twenty instructions.
        let off = (communication_point - self.time).abs();
        if !(h > 0.0 && h <= MAX_STEP_S && off <= 1e-9 * self.time.abs().max(1.0)) {
            return Err(self.step_refused(communication_point, h));
        }
        // FMI 2.0, 2.1.6: a defined stop time is not to be stepped past (rounding aside).
        if let Some(stop) = self.stop_time {
            if communication_point + h > stop + 1e-9 * stop.abs().max(1.0) {
                return Err(self.past_stop_time(communication_point + h, stop));
            }
        }
        self.ensure_model()?;
        let model = self.model.as_mut().expect("ensure_model built it");
        match model.do_step(&self.values, communication_point, h) {
            Ok(None) => {}
            Ok(Some(event)) => self.log(Status::Ok, "logEvents", &event),
            Err(e) => return Err(Self::step_failed(communication_point, &e.to_string())),
        }
        self.time = communication_point + h;
        self.stale |= STATE_GROUP | FEEDTHROUGH_GROUP;
        Ok(())
    }

    #[cold]
    fn past_stop_time(&self, end: f64, stop: f64) -> FmiError {
        FmiError::usage(format!("a step to t = {end} s passes the stop time {stop} s set by fmi2SetupExperiment"))
    }

    #[cold]
    fn step_refused(&self, communication_point: f64, h: f64) -> FmiError {
        if !(h > 0.0 && h <= MAX_STEP_S) {
            FmiError::usage(format!("communication step size {h} must be positive and at most {MAX_STEP_S:e} s"))
        } else {
            FmiError::usage(format!("communication point {communication_point} does not continue the last one, {}", self.time))
        }
    }

    #[cold]
    fn step_failed(communication_point: f64, error: &str) -> FmiError {
        FmiError::model(format!("step from t = {communication_point} s failed: {error}"))
    }

    pub fn time(&self) -> f64 {
        self.time
    }

    pub fn snapshot(&self) -> Snapshot {
        Snapshot {
            kind: self.kind,
            state: self.state,
            time: self.time,
            values: self.values.clone(),
            model: if self.stale & MODEL_STALE != 0 { None } else { self.model.as_ref().map(|m| m.clone_box()) },
            model_state: None,
        }
    }

    pub fn restore(&mut self, snapshot: &Snapshot) -> FmiResult<()> {
        if snapshot.kind != self.kind {
            return Err(FmiError::usage(format!("the FMU state belongs to {:?}, not to {:?}", snapshot.kind, self.kind)));
        }
        let model = match (&snapshot.model, &snapshot.model_state) {
            (Some(model), _) => Some(model.clone_box()),
            (None, Some(state)) => {
                let mut model = self
                    .kind
                    .build(&self.registered.spec, &snapshot.values, self.resources.as_deref())
                    .map_err(|e| FmiError::usage(format!("cannot rebuild the model for the FMU state: {e}")))?;
                model.set_state_json(state.clone()).map_err(|e| FmiError::usage(e.to_string()))?;
                Some(model)
            }
            (None, None) => None,
        };
        self.stale = if model.is_none() { EVERYTHING_STALE } else { STATE_GROUP | FEEDTHROUGH_GROUP };
        self.model = model;
        self.values = snapshot.values.clone();
        self.time = snapshot.time;
        self.state = snapshot.state;
        Ok(())
    }

    pub fn serialize(&self, snapshot: &Snapshot) -> FmiResult<Vec<u8>> {
        let registered = &self.registered;
        let model_state = match (&snapshot.model, &snapshot.model_state) {
            (Some(model), _) => Some(model.state_json()),
            (None, state) => state.clone(),
        };
        let body = SerializedSnapshot {
            model: registered.spec.identifier.into(),
            guid: registered.guid.clone(),
            state: snapshot.state,
            time: snapshot.time,
            values: snapshot.values.clone(),
            model_state,
        };
        let mut bytes = SNAPSHOT_MAGIC.to_vec();
        bytes.extend_from_slice(&SNAPSHOT_FORMAT_VERSION.to_le_bytes());
        serde_json::to_writer(&mut bytes, &body).map_err(|e| FmiError::usage(format!("cannot serialize the FMU state: {e}")))?;
        Ok(bytes)
    }

    /// Reads bytes written by `serialize`, refusing another model's, another format
    /// version's, or anything that does not parse into this model's state.
    pub fn deserialize(&self, bytes: &[u8]) -> FmiResult<Snapshot> {
        let corrupt = |why: &str| FmiError::usage(format!("not a serialized FMU state of {}: {why}", self.registered.spec.identifier));
        if bytes.len() < 12 || &bytes[..8] != SNAPSHOT_MAGIC {
            return Err(corrupt("wrong magic bytes"));
        }
        let version = u32::from_le_bytes(bytes[8..12].try_into().expect("four bytes"));
        if version != SNAPSHOT_FORMAT_VERSION {
            return Err(corrupt(&format!("format version {version}, this FMU reads {SNAPSHOT_FORMAT_VERSION}")));
        }
        let body: SerializedSnapshot = serde_json::from_slice(&bytes[12..]).map_err(|e| corrupt(&e.to_string()))?;
        let registered = &self.registered;
        if body.model != registered.spec.identifier || body.guid != registered.guid {
            return Err(corrupt(&format!("it was written by {} with GUID {}", body.model, body.guid)));
        }
        let n = registered.spec.variables.len();
        if body.values.numbers.len() != n || body.values.strings.len() != n || body.values.numbers.iter().any(|v| !v.is_finite()) {
            return Err(corrupt("its variable values do not fit this model"));
        }
        if !matches!(body.state, State::Instantiated | State::InitializationMode | State::StepComplete | State::Terminated) {
            return Err(corrupt(&format!("it was taken in state {:?}, from which no simulation continues", body.state)));
        }
        if let Some(state) = &body.model_state {
            self.kind.check_state(state).map_err(|e| corrupt(&e.to_string()))?;
        }
        Ok(Snapshot {
            kind: self.kind,
            state: body.state,
            time: body.time,
            values: body.values,
            model: None,
            model_state: body.model_state,
        })
    }
}
