"""fmpy's validator and a plain fmpy simulation accept every FMU."""

import zipfile
from xml.etree import ElementTree

import numpy as np
import pytest
from fmpy import read_model_description, simulate_fmu
from fmpy.validation import validate_fmu

from conftest import MODELS


@pytest.mark.parametrize("model", MODELS)
def test_validator_finds_no_problem(fmus, model):
    assert validate_fmu(fmus[model]) == []


@pytest.mark.parametrize("model", MODELS)
def test_model_description_declares_what_we_promise(fmus, model):
    md = read_model_description(fmus[model])
    assert md.fmiVersion == "2.0"
    cs = md.coSimulation
    assert cs.modelIdentifier == model
    assert cs.canGetAndSetFMUstate and cs.canSerializeFMUstate and cs.canHandleVariableCommunicationStepSize
    units = {u.name: u for u in md.unitDefinitions}
    for unit, display in [("K", "degC"), ("rad/s", "rpm")]:
        if unit in units:
            assert [d.name for d in units[unit].displayUnits] == [display]
    assert "rad/s" in units
    assert {c.name for c in md.logCategories} >= {"logStatusError", "logEvents", "logCalls"}
    outputs = [v for v in md.modelVariables if v.causality == "output"]
    assert [u.variable for u in md.outputs] == outputs
    assert {u.variable.name for u in md.initialUnknowns} == {v.name for v in outputs}


def test_direct_feedthrough_is_declared(fmus):
    deps = lambda model, name: sorted(
        d.name for u in read_model_description(fmus[model]).outputs if u.variable.name == name for d in u.dependencies
    )
    assert deps("Vehicle", "motor_torque") == ["allowed_torque_negative", "allowed_torque_positive"]
    assert deps("Vehicle", "motor_speed") == []
    assert deps("DeratingController", "allowed_torque_positive") == ["coolant_inlet_temperature", "end_winding_temperature", "motor_speed", "rotor_temperature"]
    assert deps("MotorThermal", "end_winding_copper_loss") == ["motor_speed", "motor_torque"]
    assert deps("MotorThermal", "end_winding_temperature") == []


@pytest.mark.parametrize("model", MODELS)
def test_fmpy_simulates_with_defaults(fmus, model):
    result = simulate_fmu(fmus[model], stop_time=2.0)
    assert len(result) > 10 and result["time"][-1] == pytest.approx(2.0)


def test_differences_are_relative_and_times_have_seconds(fmus):
    """A temperature difference takes no degC offset (relativeQuantity), so 5 K can be set as
    5; every parameter that is a time carries the unit s."""
    with zipfile.ZipFile(fmus["DeratingController"]) as z:
        root = ElementTree.fromstring(z.read("modelDescription.xml"))
    step = next(v for v in root.iter("ScalarVariable") if v.get("name") == "plp.table_inlet_step").find("Real")
    assert step.get("unit") == "K" and step.get("relativeQuantity") == "true" and step.get("displayUnit") is None
    assert float(step.get("start")) == 5.0
    result = simulate_fmu(fmus["DeratingController"], stop_time=0.1, start_values={"plp.table_inlet_step": 10.0}, output=["plp.table_inlet_step"])
    assert len(result) > 0 and np.all(result["plp.table_inlet_step"] == 10.0), "the start value took effect"
    nominal = next(v for v in read_model_description(fmus["Vehicle"]).modelVariables if v.name == "nominal_step")
    assert nominal.unit == "s"
