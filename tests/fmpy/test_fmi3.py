"""The FMI 3.0 FMUs (`derating export` writes them to OUT/fmi3) as fmpy sees them: valid,
simulated with no message, the same interface as the FMI 2.0 FMUs plus `time`, FMU states,
and five coupled laps that equal the FMI 2.0 FMUs' to 1e-12."""

import numpy as np
import pytest
from fmpy import extract, read_model_description, simulate_fmu
from fmpy.fmi1 import FMICallException
from fmpy.fmi3 import FMU3Model, FMU3Slave
from fmpy.validation import validate_fmu

from conftest import MODELS
from coupled_loop import Coupled

# fmpy's FMI 3.0 type names for the FMI 2.0 ones
TYPES = {"Real": "Float64", "Integer": "Int32", "Boolean": "Boolean", "String": "String", "Enumeration": "Enumeration"}


@pytest.fixture(scope="session")
def fmus3(fmu_dir):
    return {name: str(fmu_dir / "fmi3" / f"{name}.fmu") for name in MODELS}


@pytest.mark.parametrize("model", MODELS)
def test_validator_finds_no_problem(fmus3, model):
    assert validate_fmu(fmus3[model]) == []


@pytest.mark.parametrize("model", MODELS)
def test_the_interface_is_the_fmi2_one_plus_time(fmus, fmus3, model):
    md2, md3 = read_model_description(fmus[model]), read_model_description(fmus3[model])
    assert md3.fmiVersion == "3.0" and md3.guid == md2.guid
    assert md3.coSimulation.modelIdentifier == md2.coSimulation.modelIdentifier
    assert md3.modelExchange is None and md3.scheduledExecution is None
    v2 = {v.name: v for v in md2.modelVariables}
    v3 = {v.name: v for v in md3.modelVariables}
    time = v3.pop("time")
    assert time.causality == "independent" and time.valueReference == len(v2)
    assert v3.keys() == v2.keys()
    for name, v in v2.items():
        w = v3[name]
        assert (w.valueReference, w.causality, w.variability, TYPES[v.type]) == (v.valueReference, v.causality, v.variability, w.type), name
        assert (w.unit, w.min, w.max) == (v.unit, v.min, v.max), name
        assert str(w.start) == str(v.start), name
    outputs2 = {u.variable.name: sorted(d.name for d in u.dependencies) for u in md2.outputs}
    outputs3 = {u.variable.name: sorted(d.name for d in u.dependencies) for u in md3.outputs}
    assert outputs3 == outputs2


@pytest.mark.parametrize("model", MODELS)
def test_fmpy_simulates_as_with_fmi2(fmus, fmus3, model, capfd):
    r2 = simulate_fmu(fmus[model], stop_time=20.0, output_interval=0.5)
    r3 = simulate_fmu(fmus3[model], stop_time=20.0, output_interval=0.5)
    assert r3.dtype.names == r2.dtype.names and len(r3) == len(r2) == 41
    for name in r2.dtype.names:
        np.testing.assert_allclose(r3[name].astype(float), r2[name].astype(float), rtol=1e-12, atol=1e-12, err_msg=name)
    out, err = capfd.readouterr()
    assert out == "" and err == "", "no message from the FMU or fmpy"


def slave3(fmus3, model, tmp_path, name="instance"):
    md = read_model_description(fmus3[model])
    unzipdir = extract(fmus3[model], unzipdir=str(tmp_path / f"{model}-{name}"))
    fmu = FMU3Slave(guid=md.guid, unzipDirectory=unzipdir, modelIdentifier=md.coSimulation.modelIdentifier, instanceName=name)
    return fmu, {v.name: v.valueReference for v in md.modelVariables}, md


@pytest.mark.parametrize("model", MODELS)
def test_fmu_state_save_restore_and_serialize_reproduce_a_run(fmus3, tmp_path, model):
    fmu, vrs, md = slave3(fmus3, model, tmp_path)
    fmu.instantiate()
    fmu.enterInitializationMode(startTime=0.0)
    fmu.exitInitializationMode()
    outs = [v.valueReference for v in md.modelVariables if v.causality == "output" and v.type == "Float64"] + [vrs["time"]]

    def run(t0, n):
        rows = []
        for k in range(n):
            rows.append(fmu.getFloat64(outs))
            fmu.doStep(currentCommunicationPoint=t0 + k * 0.5, communicationStepSize=0.5)
        return np.array(rows)

    run(0.0, 60)
    state = fmu.getFMUState()
    serialized = fmu.serializeFMUState(state)
    first = run(30.0, 80)
    assert first[0, -1] == 30.0 and first[-1, -1] == 69.5, "time reads the communication point"
    fmu.setFMUState(state)
    np.testing.assert_array_equal(run(30.0, 80), first)
    restored = fmu.deserializeFMUState(serialized)
    fmu.setFMUState(restored)
    np.testing.assert_array_equal(run(30.0, 80), first)
    fmu.freeFMUState(state)
    fmu.freeFMUState(restored)
    fmu.terminate()
    fmu.freeInstance()


def test_what_is_not_offered_is_refused_with_a_message(fmus3, tmp_path):
    messages = []

    def log(environment, status, category, message):
        messages.append((status, message.decode()))

    md = read_model_description(fmus3["DeratingController"])
    unzipdir = extract(fmus3["DeratingController"], unzipdir=str(tmp_path / "me"))
    model_exchange = FMU3Model(guid=md.guid, unzipDirectory=unzipdir, modelIdentifier=md.coSimulation.modelIdentifier, instanceName="me")
    with pytest.raises(Exception):
        model_exchange.instantiate(logMessage=log)
    assert messages and "Co-Simulation only" in messages[-1][1]

    fmu, vrs, md = slave3(fmus3, "DeratingController", tmp_path, "cs")
    fmu.instantiate(logMessage=log)
    with pytest.raises(FMICallException):
        fmu.getFloat64([vrs["time"]])  # no getter before initialisation
    assert "not allowed in state Instantiated" in messages[-1][1]
    fmu.enterInitializationMode(startTime=0.0)
    fmu.exitInitializationMode()
    # Enumerations are read with Int64 (FMI 3.0), not Int32
    strategy = next(v for v in md.modelVariables if v.name == "strategy")
    assert fmu.getInt64([vrs["strategy"]]) == [int(strategy.start)]
    with pytest.raises(FMICallException):
        fmu.getInt32([vrs["strategy"]])
    assert "is Enumeration, not an Int32" in messages[-1][1]
    with pytest.raises(FMICallException):
        fmu.enterEventMode()
    with pytest.raises(FMICallException):
        fmu.setFloat64([vrs["time"]], [3.0])
    assert any("no event mode" in m for _, m in messages)
    assert any("`time` is the independent variable" in m for _, m in messages)
    fmu.terminate()
    fmu.freeInstance()


@pytest.mark.parametrize("strategy,laps", [("plp", 5), ("basic", 1)])
def test_five_coupled_laps_equal_the_fmi2_fmus(fmu_dir, tmp_path, strategy, laps):
    steps = round(laps * 86.0 / 0.01)  # a lap of the handling circuit is about 86 s
    fmi2 = Coupled(fmu_dir, tmp_path / "fmi2", strategy=strategy)
    fmi3 = Coupled(fmu_dir / "fmi3", tmp_path / "fmi3", strategy=strategy, fmi=3)
    rows2, rows3 = fmi2.run(steps, record_every=10), fmi3.run(steps, record_every=10)
    fmi2.close()
    fmi3.close()
    assert rows2[-1]["distance_m"] > laps * 0.95 * 1900, "the laps were driven"
    for column in rows2[0]:
        expected = np.array([r[column] for r in rows2])
        actual = np.array([r[column] for r in rows3])
        np.testing.assert_allclose(actual, expected, rtol=1e-12, atol=1e-12, err_msg=column)
