//! The call-order rules of FMI 2.0 Co-Simulation (standard section 4.2.4) and FMI 3.0
//! Co-Simulation (sections 3.2 and 4.2), one table per version: for each function, the states
//! it may be called in. One state set serves both: FMI 3.0's Step Mode is FMI 2.0's
//! StepComplete, and the states only FMI 3.0 has (configuration, event, intermediate update,
//! clock activation) are never entered by these FMUs, whose calls to enter them are refused.

use serde::{Deserialize, Serialize};

/// States of a Co-Simulation slave. Steps run synchronously, so StepInProgress and
/// StepCanceled never occur; they stay in the table to keep it the standard's.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum State {
    StartAndEnd,
    Instantiated,
    InitializationMode,
    StepComplete,
    StepInProgress,
    StepFailed,
    StepCanceled,
    Terminated,
    Error,
    Fatal,
    /// FMI 3.0 only (never entered here: no structural parameters, no event mode, no clocks).
    ConfigurationMode,
    ReconfigurationMode,
    EventMode,
    IntermediateUpdateMode,
    ClockActivationMode,
}

impl State {
    const fn bit(self) -> u16 {
        1 << self as u16
    }
}

const START: u16 = State::StartAndEnd.bit();
const INSTANTIATED: u16 = State::Instantiated.bit();
const INIT: u16 = State::InitializationMode.bit();
const STEP_COMPLETE: u16 = State::StepComplete.bit();
const STEP_IN_PROGRESS: u16 = State::StepInProgress.bit();
const STEP_FAILED: u16 = State::StepFailed.bit();
const STEP_CANCELED: u16 = State::StepCanceled.bit();
const TERMINATED: u16 = State::Terminated.bit();
const ERROR: u16 = State::Error.bit();
const FATAL: u16 = State::Fatal.bit();
const CONFIGURATION: u16 = State::ConfigurationMode.bit();
const RECONFIGURATION: u16 = State::ReconfigurationMode.bit();
const EVENT: u16 = State::EventMode.bit();
const INTERMEDIATE: u16 = State::IntermediateUpdateMode.bit();
const CLOCK_ACTIVATION: u16 = State::ClockActivationMode.bit();

const ANY: u16 = u16::MAX;
/// Every state of a living, non-fatal instance except a step in progress.
const ALIVE: u16 = INSTANTIATED | INIT | STEP_COMPLETE | STEP_FAILED | STEP_CANCELED | TERMINATED | ERROR;
const GETTERS: u16 = INIT | STEP_COMPLETE | STEP_FAILED | STEP_CANCELED | TERMINATED | ERROR;
const SETTERS: u16 = INSTANTIATED | INIT | STEP_COMPLETE;
const STATUS: u16 = STEP_COMPLETE | STEP_IN_PROGRESS | STEP_FAILED | TERMINATED;

/// A function of one FMI version's table.
pub trait Rule: Copy {
    fn name(self) -> &'static str;
    fn allowed_in(self, state: State) -> bool;
    /// False for the functions of an interface type these FMUs do not offer (Model
    /// Exchange, Scheduled Execution): allowed in no state of a Co-Simulation instance.
    fn offered(self) -> bool;
}

macro_rules! functions {
    ($(#[$doc:meta])* $enum:ident, $rules:ident: $($variant:ident = $name:literal : $mask:expr,)*) => {
        $(#[$doc])*
        #[derive(Debug, Clone, Copy, PartialEq, Eq)]
        pub enum $enum { $($variant,)* }

        /// (C name, allowed states) in the order of the enum.
        pub const $rules: &[(&str, u16)] = &[$(($name, $mask),)*];

        impl Rule for $enum {
            fn name(self) -> &'static str {
                $rules[self as usize].0
            }

            fn allowed_in(self, state: State) -> bool {
                $rules[self as usize].1 & state.bit() != 0
            }

            fn offered(self) -> bool {
                $rules[self as usize].1 != 0
            }
        }
    };
}

functions! {
    /// The 34 functions of the FMI 2.0 Co-Simulation interface.
    Function, RULES:
    GetTypesPlatform = "fmi2GetTypesPlatform": ANY,
    GetVersion = "fmi2GetVersion": ANY,
    SetDebugLogging = "fmi2SetDebugLogging": ALIVE,
    Instantiate = "fmi2Instantiate": START,
    // Also in Fatal: the standard allows nothing there, but an importer must be able to release memory.
    FreeInstance = "fmi2FreeInstance": ALIVE | FATAL,
    SetupExperiment = "fmi2SetupExperiment": INSTANTIATED,
    EnterInitializationMode = "fmi2EnterInitializationMode": INSTANTIATED,
    ExitInitializationMode = "fmi2ExitInitializationMode": INIT,
    Terminate = "fmi2Terminate": STEP_COMPLETE | STEP_FAILED,
    Reset = "fmi2Reset": ALIVE,
    GetReal = "fmi2GetReal": GETTERS,
    GetInteger = "fmi2GetInteger": GETTERS,
    GetBoolean = "fmi2GetBoolean": GETTERS,
    GetString = "fmi2GetString": GETTERS,
    SetReal = "fmi2SetReal": SETTERS,
    SetInteger = "fmi2SetInteger": SETTERS,
    SetBoolean = "fmi2SetBoolean": SETTERS,
    SetString = "fmi2SetString": SETTERS,
    GetFMUstate = "fmi2GetFMUstate": ALIVE,
    SetFMUstate = "fmi2SetFMUstate": ALIVE,
    // States live in the instance's table: freeing one is harmless in any state, even after fmi2Fatal.
    FreeFMUstate = "fmi2FreeFMUstate": ALIVE | FATAL,
    SerializedFMUstateSize = "fmi2SerializedFMUstateSize": ALIVE,
    SerializeFMUstate = "fmi2SerializeFMUstate": ALIVE,
    DeSerializeFMUstate = "fmi2DeSerializeFMUstate": ALIVE,
    GetDirectionalDerivative = "fmi2GetDirectionalDerivative": GETTERS,
    SetRealInputDerivatives = "fmi2SetRealInputDerivatives": SETTERS,
    GetRealOutputDerivatives = "fmi2GetRealOutputDerivatives": STEP_COMPLETE | STEP_FAILED | STEP_CANCELED | TERMINATED | ERROR,
    DoStep = "fmi2DoStep": STEP_COMPLETE,
    CancelStep = "fmi2CancelStep": STEP_IN_PROGRESS,
    GetStatus = "fmi2GetStatus": STATUS,
    GetRealStatus = "fmi2GetRealStatus": STATUS,
    GetIntegerStatus = "fmi2GetIntegerStatus": STATUS,
    GetBooleanStatus = "fmi2GetBooleanStatus": STATUS,
    GetStringStatus = "fmi2GetStringStatus": STATUS,
}

/// FMI 3.0 (sections 3.2, 4.2): the FMU-state-settable states, the getters' and setters'.
/// No state but Step Mode of these is ever entered beside Instantiated, Initialization
/// Mode and Terminated, but the table keeps the standard's.
const SETTABLE3: u16 = INSTANTIATED | CONFIGURATION | INIT | EVENT | STEP_COMPLETE | RECONFIGURATION | TERMINATED;
const GETTERS3: u16 = CONFIGURATION | INIT | EVENT | STEP_COMPLETE | RECONFIGURATION | INTERMEDIATE | CLOCK_ACTIVATION | TERMINATED;
const SETTERS3: u16 = INSTANTIATED | CONFIGURATION | INIT | EVENT | STEP_COMPLETE | RECONFIGURATION | INTERMEDIATE | CLOCK_ACTIVATION;
/// Alive and not fatal: where fmi3Reset and fmi3SetDebugLogging may come (after an error too).
const ALIVE3: u16 = SETTABLE3 | INTERMEDIATE | CLOCK_ACTIVATION | ERROR;
/// Clocks and discrete states: Event Mode and Clock Activation Mode, never entered here.
const CLOCKED3: u16 = EVENT | CLOCK_ACTIVATION | INTERMEDIATE;
/// The functions of an interface type not offered: allowed in no state.
const NOT_OFFERED: u16 = 0;

functions! {
    /// The functions of the FMI 3.0 C API: the common ones, Co-Simulation's, and those of Model
    /// Exchange and Scheduled Execution, exported so that any importer's look-up succeeds and
    /// refused as an interface type these FMUs do not offer.
    Function3, RULES3:
    GetVersion = "fmi3GetVersion": ANY,
    SetDebugLogging = "fmi3SetDebugLogging": ALIVE3,
    InstantiateModelExchange = "fmi3InstantiateModelExchange": NOT_OFFERED,
    InstantiateCoSimulation = "fmi3InstantiateCoSimulation": START,
    InstantiateScheduledExecution = "fmi3InstantiateScheduledExecution": NOT_OFFERED,
    // Also in Fatal: the standard allows nothing there, but an importer must be able to release memory.
    FreeInstance = "fmi3FreeInstance": ALIVE3 | FATAL,
    EnterInitializationMode = "fmi3EnterInitializationMode": INSTANTIATED,
    ExitInitializationMode = "fmi3ExitInitializationMode": INIT,
    EnterEventMode = "fmi3EnterEventMode": STEP_COMPLETE,
    Terminate = "fmi3Terminate": STEP_COMPLETE | EVENT | CLOCK_ACTIVATION,
    Reset = "fmi3Reset": ALIVE3,
    GetFloat32 = "fmi3GetFloat32": GETTERS3,
    GetFloat64 = "fmi3GetFloat64": GETTERS3,
    GetInt8 = "fmi3GetInt8": GETTERS3,
    GetUInt8 = "fmi3GetUInt8": GETTERS3,
    GetInt16 = "fmi3GetInt16": GETTERS3,
    GetUInt16 = "fmi3GetUInt16": GETTERS3,
    GetInt32 = "fmi3GetInt32": GETTERS3,
    GetUInt32 = "fmi3GetUInt32": GETTERS3,
    GetInt64 = "fmi3GetInt64": GETTERS3,
    GetUInt64 = "fmi3GetUInt64": GETTERS3,
    GetBoolean = "fmi3GetBoolean": GETTERS3,
    GetString = "fmi3GetString": GETTERS3,
    GetBinary = "fmi3GetBinary": GETTERS3,
    GetClock = "fmi3GetClock": CLOCKED3,
    SetFloat32 = "fmi3SetFloat32": SETTERS3,
    SetFloat64 = "fmi3SetFloat64": SETTERS3,
    SetInt8 = "fmi3SetInt8": SETTERS3,
    SetUInt8 = "fmi3SetUInt8": SETTERS3,
    SetInt16 = "fmi3SetInt16": SETTERS3,
    SetUInt16 = "fmi3SetUInt16": SETTERS3,
    SetInt32 = "fmi3SetInt32": SETTERS3,
    SetUInt32 = "fmi3SetUInt32": SETTERS3,
    SetInt64 = "fmi3SetInt64": SETTERS3,
    SetUInt64 = "fmi3SetUInt64": SETTERS3,
    SetBoolean = "fmi3SetBoolean": SETTERS3,
    SetString = "fmi3SetString": SETTERS3,
    SetBinary = "fmi3SetBinary": SETTERS3,
    SetClock = "fmi3SetClock": CLOCKED3,
    GetNumberOfVariableDependencies = "fmi3GetNumberOfVariableDependencies": SETTABLE3,
    GetVariableDependencies = "fmi3GetVariableDependencies": SETTABLE3,
    GetFMUState = "fmi3GetFMUState": SETTABLE3,
    // From Error too: the standard's way back is restoring a state or resetting.
    SetFMUState = "fmi3SetFMUState": SETTABLE3 | ERROR,
    // States live in the instance's table: freeing one is harmless in any state.
    FreeFMUState = "fmi3FreeFMUState": ALIVE3 | FATAL,
    SerializedFMUStateSize = "fmi3SerializedFMUStateSize": SETTABLE3,
    SerializeFMUState = "fmi3SerializeFMUState": SETTABLE3,
    DeserializeFMUState = "fmi3DeserializeFMUState": SETTABLE3,
    GetDirectionalDerivative = "fmi3GetDirectionalDerivative": INIT | EVENT | STEP_COMPLETE | TERMINATED,
    GetAdjointDerivative = "fmi3GetAdjointDerivative": INIT | EVENT | STEP_COMPLETE | TERMINATED,
    EnterConfigurationMode = "fmi3EnterConfigurationMode": INSTANTIATED | EVENT | STEP_COMPLETE,
    ExitConfigurationMode = "fmi3ExitConfigurationMode": CONFIGURATION | RECONFIGURATION,
    GetIntervalDecimal = "fmi3GetIntervalDecimal": CLOCKED3,
    GetIntervalFraction = "fmi3GetIntervalFraction": CLOCKED3,
    GetShiftDecimal = "fmi3GetShiftDecimal": CLOCKED3,
    GetShiftFraction = "fmi3GetShiftFraction": CLOCKED3,
    SetIntervalDecimal = "fmi3SetIntervalDecimal": CLOCKED3,
    SetIntervalFraction = "fmi3SetIntervalFraction": CLOCKED3,
    SetShiftDecimal = "fmi3SetShiftDecimal": CLOCKED3,
    SetShiftFraction = "fmi3SetShiftFraction": CLOCKED3,
    EvaluateDiscreteStates = "fmi3EvaluateDiscreteStates": CLOCKED3,
    UpdateDiscreteStates = "fmi3UpdateDiscreteStates": CLOCKED3,
    EnterContinuousTimeMode = "fmi3EnterContinuousTimeMode": NOT_OFFERED,
    CompletedIntegratorStep = "fmi3CompletedIntegratorStep": NOT_OFFERED,
    SetTime = "fmi3SetTime": NOT_OFFERED,
    SetContinuousStates = "fmi3SetContinuousStates": NOT_OFFERED,
    GetContinuousStateDerivatives = "fmi3GetContinuousStateDerivatives": NOT_OFFERED,
    GetEventIndicators = "fmi3GetEventIndicators": NOT_OFFERED,
    GetContinuousStates = "fmi3GetContinuousStates": NOT_OFFERED,
    GetNominalsOfContinuousStates = "fmi3GetNominalsOfContinuousStates": NOT_OFFERED,
    GetNumberOfEventIndicators = "fmi3GetNumberOfEventIndicators": NOT_OFFERED,
    GetNumberOfContinuousStates = "fmi3GetNumberOfContinuousStates": NOT_OFFERED,
    EnterStepMode = "fmi3EnterStepMode": EVENT,
    GetOutputDerivatives = "fmi3GetOutputDerivatives": STEP_COMPLETE | TERMINATED,
    DoStep = "fmi3DoStep": STEP_COMPLETE,
    ActivateModelPartition = "fmi3ActivateModelPartition": NOT_OFFERED,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn table_has_all_34_functions() {
        assert_eq!(RULES.len(), 34);
        assert_eq!(Function::GetStringStatus as usize, 33);
        let mut names: Vec<&str> = RULES.iter().map(|r| r.0).collect();
        names.sort_unstable();
        names.dedup();
        assert_eq!(names.len(), 34);
    }

    #[test]
    fn the_fmi3_table_has_every_function_of_the_header_once() {
        // fmi3Functions.h of FMI 3.0.2 declares 75 functions.
        assert_eq!(RULES3.len(), 75);
        let mut names: Vec<&str> = RULES3.iter().map(|r| r.0).collect();
        names.sort_unstable();
        names.dedup();
        assert_eq!(names.len(), 75);
        assert!(Function3::DoStep.allowed_in(State::StepComplete));
        assert!(!Function3::GetFloat64.allowed_in(State::Instantiated));
        assert!(!Function3::GetFloat64.allowed_in(State::Error));
        assert!(Function3::SetFMUState.allowed_in(State::Error));
        assert!(!Function3::SetTime.offered());
        assert!(Function3::GetVersion.allowed_in(State::Fatal));
    }

    #[test]
    fn a_few_rules_of_the_standard() {
        assert!(Function::DoStep.allowed_in(State::StepComplete));
        assert!(!Function::DoStep.allowed_in(State::InitializationMode));
        assert!(!Function::GetReal.allowed_in(State::Instantiated));
        assert!(Function::SetReal.allowed_in(State::Instantiated));
        assert!(!Function::SetReal.allowed_in(State::Terminated));
        assert!(!Function::Reset.allowed_in(State::Fatal));
        assert!(Function::GetVersion.allowed_in(State::Fatal));
        assert!(!Function::CancelStep.allowed_in(State::StepComplete));
    }
}
