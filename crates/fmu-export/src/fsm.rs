//! The FMI 2.0 Co-Simulation call-order rules (standard section 4.2.4), in one table: for
//! each of the 34 functions, the states it may be called in.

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

const ANY: u16 = START | INSTANTIATED | INIT | STEP_COMPLETE | STEP_IN_PROGRESS | STEP_FAILED | STEP_CANCELED | TERMINATED | ERROR | FATAL;
/// Every state of a living, non-fatal instance except a step in progress.
const ALIVE: u16 = INSTANTIATED | INIT | STEP_COMPLETE | STEP_FAILED | STEP_CANCELED | TERMINATED | ERROR;
const GETTERS: u16 = INIT | STEP_COMPLETE | STEP_FAILED | STEP_CANCELED | TERMINATED | ERROR;
const SETTERS: u16 = INSTANTIATED | INIT | STEP_COMPLETE;
const STATUS: u16 = STEP_COMPLETE | STEP_IN_PROGRESS | STEP_FAILED | TERMINATED;

macro_rules! functions {
    ($($variant:ident = $name:literal : $mask:expr,)*) => {
        /// The 34 functions of the FMI 2.0 Co-Simulation interface.
        #[derive(Debug, Clone, Copy, PartialEq, Eq)]
        pub enum Function { $($variant,)* }

        /// (C name, allowed states) in the order of `Function`.
        pub const RULES: &[(&str, u16)] = &[$(($name, $mask),)*];
    };
}

functions! {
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

impl Function {
    pub fn name(self) -> &'static str {
        RULES[self as usize].0
    }

    pub fn allowed_in(self, state: State) -> bool {
        RULES[self as usize].1 & state.bit() != 0
    }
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
