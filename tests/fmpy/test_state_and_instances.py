"""FMU state save/restore through fmpy, two instances in one process, and logging."""

import ctypes

import numpy as np
import pytest
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave, fmi2CallbackFunctions, fmi2CallbackLoggerTYPE, fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE
from fmpy.fmi1 import FMICallException

from conftest import MODELS


def slave(fmus, model, tmp_path, name="instance"):
    md = read_model_description(fmus[model])
    unzipdir = extract(fmus[model], unzipdir=str(tmp_path / f"{model}-{name}"))
    fmu = FMU2Slave(guid=md.guid, unzipDirectory=unzipdir, modelIdentifier=md.coSimulation.modelIdentifier, instanceName=name)
    vrs = {v.name: v.valueReference for v in md.modelVariables}
    return fmu, vrs


def start(fmu):
    fmu.instantiate()
    fmu.setupExperiment(startTime=0.0)
    fmu.enterInitializationMode()
    fmu.exitInitializationMode()


def drive_motor(fmu, vrs, t0, n, torque=230.0, speed=900.0):
    out = []
    for k in range(n):
        fmu.setReal([vrs["motor_torque"], vrs["motor_speed"]], [torque, speed])
        out.append(fmu.getReal([vrs["end_winding_temperature"], vrs["total_loss"]]))
        fmu.doStep(currentCommunicationPoint=t0 + k * 0.5, communicationStepSize=0.5)
    return np.array(out)


@pytest.mark.parametrize("model", MODELS)
def test_fmu_state_save_restore_and_serialize_reproduce_a_run(fmus, tmp_path, model):
    fmu, vrs = slave(fmus, model, tmp_path)
    start(fmu)
    md = read_model_description(fmus[model])
    outs = [v.valueReference for v in md.modelVariables if v.causality == "output" and v.type == "Real"]

    def run(t0, n):
        rows = []
        for k in range(n):
            rows.append(fmu.getReal(outs))
            fmu.doStep(currentCommunicationPoint=t0 + k * 0.5, communicationStepSize=0.5)
        return np.array(rows)

    run(0.0, 60)
    state = fmu.getFMUstate()
    serialized = fmu.serializeFMUstate(state)
    first = run(30.0, 80)
    fmu.setFMUstate(state)
    np.testing.assert_array_equal(run(30.0, 80), first)
    restored = fmu.deSerializeFMUstate(serialized)
    fmu.setFMUstate(restored)
    np.testing.assert_array_equal(run(30.0, 80), first)
    fmu.freeFMUstate(state)
    fmu.freeFMUstate(restored)
    fmu.terminate()
    fmu.freeInstance()


def test_two_instances_in_one_process_do_not_interfere(fmus, tmp_path):
    a, vrs = slave(fmus, "MotorThermal", tmp_path, "a")
    b, _ = slave(fmus, "MotorThermal", tmp_path, "b")
    start(a)
    start(b)
    alone, _ = slave(fmus, "MotorThermal", tmp_path, "alone")
    start(alone)
    reference = drive_motor(alone, vrs, 0.0, 100, torque=230.0)
    # interleaved calls with different inputs
    got_a, got_b = [], []
    for k in range(100):
        got_a.append(drive_motor(a, vrs, k * 0.5, 1, torque=230.0)[0])
        got_b.append(drive_motor(b, vrs, k * 0.5, 1, torque=40.0)[0])
    np.testing.assert_array_equal(np.array(got_a), reference)
    assert not np.array_equal(np.array(got_b), reference)
    for fmu in (a, b, alone):
        fmu.terminate()
        fmu.freeInstance()


def logged_instance(fmus, model, tmp_path, name, logging_on):
    """An instantiated slave whose log messages, (status, category, message), are collected."""
    fmu, vrs = slave(fmus, model, tmp_path, name)
    messages = []

    def logger(env, instance, status, category, message):
        messages.append((status, category.decode(), message.decode()))

    callbacks = fmi2CallbackFunctions()
    callbacks.logger = fmi2CallbackLoggerTYPE(logger)
    callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(lambda n, size: None)
    callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(lambda p: None)
    fmu.instantiate(callbacks=callbacks, loggingOn=logging_on)  # the slave keeps the callbacks alive
    return fmu, vrs, messages


def test_errors_reach_the_logger_with_percent_escaped(fmus, tmp_path):
    fmu, vrs, messages = logged_instance(fmus, "Vehicle", tmp_path, "log", True)
    with pytest.raises(FMICallException):
        fmu.doStep(currentCommunicationPoint=0.0, communicationStepSize=0.01)
    assert any(s == 3 and "fmi2DoStep is not allowed in state Instantiated" in m for s, _, m in messages), messages
    fmu.setString([vrs["track_file"]], ["100%-missing.json"])
    with pytest.raises(FMICallException):
        fmu.enterInitializationMode()
    assert any("100%%-missing.json" in m for _, _, m in messages), messages
    fmu.reset()
    fmu.setDebugLogging(True, ["logEvents"])
    with pytest.raises(FMICallException):
        fmu.setDebugLogging(True, ["noSuchCategory"])
    fmu.freeInstance()


def test_events_reach_the_logger_in_their_category_only_when_asked(fmus, tmp_path):
    """A completed lap (Vehicle) and derating becoming active (DeratingController) are logged
    once, under logEvents, and not at all while that category is off."""

    def run(model, logging_on, drive):
        fmu, vrs, messages = logged_instance(fmus, model, tmp_path, f"events-{logging_on}", logging_on)
        if logging_on:
            fmu.setDebugLogging(True, ["logEvents"])
        fmu.setupExperiment(startTime=0.0)
        fmu.enterInitializationMode()
        fmu.exitInitializationMode()
        drive(fmu, vrs)
        fmu.terminate()
        fmu.freeInstance()
        return [(category, message) for _, category, message in messages]

    def lap(fmu, vrs):
        for k in range(1000):  # 100 s: more than one lap of the handling circuit, not two
            fmu.doStep(currentCommunicationPoint=k * 0.1, communicationStepSize=0.1)

    def heat_up(fmu, vrs):
        for k, end_winding_c in enumerate(np.linspace(170.0, 179.0, 20)):
            fmu.setReal([vrs["end_winding_temperature"]], [end_winding_c + 273.15])
            fmu.doStep(currentCommunicationPoint=k * 1.0, communicationStepSize=1.0)

    laps = [m for c, m in run("Vehicle", True, lap) if c == "logEvents"]
    assert len(laps) == 1 and laps[0].startswith("lap 1 completed at t = "), laps
    derating = [m for c, m in run("DeratingController", True, heat_up) if c == "logEvents"]
    assert len(derating) == 1 and "derating became active at t = " in derating[0], derating
    assert run("Vehicle", False, lap) == [] and run("DeratingController", False, heat_up) == []


def test_debug_logging_logs_exactly_the_categories_asked_for(fmus, tmp_path):
    """fmi2SetDebugLogging(true, [logEvents]) logs events only: no logCalls line after it."""
    fmu, vrs, messages = logged_instance(fmus, "Vehicle", tmp_path, "categories", True)
    fmu.setDebugLogging(True, ["logEvents"])
    messages.clear()
    fmu.setupExperiment(startTime=0.0)
    fmu.enterInitializationMode()
    fmu.exitInitializationMode()
    for k in range(1000):  # more than one lap: one event
        fmu.doStep(currentCommunicationPoint=k * 0.1, communicationStepSize=0.1)
    categories = {category for _, category, _ in messages}
    assert categories == {"logEvents"}, messages[:5]
    fmu.terminate()
    fmu.freeInstance()


def test_a_step_past_the_stop_time_is_an_error(fmus, tmp_path):
    fmu, vrs, messages = logged_instance(fmus, "MotorThermal", tmp_path, "stop", False)
    fmu.setupExperiment(startTime=0.0, stopTime=1.0)
    fmu.enterInitializationMode()
    fmu.exitInitializationMode()
    fmu.doStep(currentCommunicationPoint=0.0, communicationStepSize=0.75)
    with pytest.raises(FMICallException):
        fmu.doStep(currentCommunicationPoint=0.75, communicationStepSize=0.5)
    assert any(s == 3 and "passes the stop time 1 s" in m for s, _, m in messages), messages
    fmu.doStep(currentCommunicationPoint=0.75, communicationStepSize=0.25)  # landing on it is fine
    fmu.terminate()
    fmu.freeInstance()
