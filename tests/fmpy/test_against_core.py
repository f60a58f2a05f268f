"""Each FMU simulated by fmpy with input signals matches fmu-core driven directly (1e-9)."""

import numpy as np
import pytest
from fmpy import simulate_fmu

from conftest import run_core

STEP = 0.1


def simulate_and_compare(fmus, core_reference, tmp_path, model, signals, inputs, outputs, stop_time):
    result = simulate_fmu(
        fmus[model], stop_time=stop_time, step_size=STEP, output_interval=STEP, input=signals, output=inputs + outputs
    )
    # fmpy samples after each step, when the inputs of that step are still set
    applied = np.array([[result["time"][k]] + [result[n][k + 1] for n in inputs] for k in range(len(result) - 1)])
    reference = run_core(core_reference, model, applied, inputs, STEP, tmp_path)
    np.testing.assert_allclose(result["time"][1:], reference["time"], rtol=0, atol=1e-12)
    for name in outputs:
        got = result[name][1:].astype(float)
        np.testing.assert_allclose(got, reference[name], rtol=1e-9, atol=1e-9, err_msg=f"{model}.{name}")
    return result


def steps(times, columns):
    """An fmpy input signal: rows of (time, values...), constant between rows."""
    dtype = [("time", np.float64)] + [(name, np.float64) for name in columns]
    return np.array([tuple([t] + list(v)) for t, v in times], dtype=dtype)


def test_motor_thermal_torque_and_speed_step(fmus, core_reference, tmp_path):
    rad = np.pi / 30
    signals = steps(
        [(0.0, (0.0, 0.0, 338.15)), (10.0, (0.0, 0.0, 338.15)), (10.0, (220.0, 6000 * rad, 338.15)), (60.0, (220.0, 6000 * rad, 338.15)),
         (60.0, (-120.0, 12000 * rad, 343.15)), (100.0, (-120.0, 12000 * rad, 343.15))],
        ["motor_torque", "motor_speed", "coolant_inlet_temperature"],
    )
    outputs = ["end_winding_temperature", "end_winding_sensor_temperature", "stator_temperature", "rotor_temperature", "heat_end_winding", "heat_stator", "heat_rotor", "total_loss", "end_winding_copper_loss", "electrical_power"]
    result = simulate_and_compare(fmus, core_reference, tmp_path, "MotorThermal", signals, ["motor_torque", "motor_speed", "coolant_inlet_temperature"], outputs, 100.0)
    assert result["end_winding_temperature"][-1] > 400.0, "the step heats the end windings"


def test_derating_controller_temperature_ramp(fmus, core_reference, tmp_path):
    rad = np.pi / 30
    # the end-winding sensor ramps from 150 to 185 degC while the speed and torque swing
    times = np.arange(0.0, 120.0 + 1e-9, 5.0)
    rows = [(t, (rad * (5000 + 3000 * np.sin(t / 7)), 273.15 + 150 + 35 * t / 120, 150 + 80 * np.cos(t / 3), 338.15)) for t in times]
    inputs = ["motor_speed", "end_winding_temperature", "motor_torque", "coolant_inlet_temperature"]
    signals = steps(rows, inputs)
    outputs = ["allowed_torque_positive", "allowed_torque_negative", "max_torque", "normalised_torque_motor", "normalised_torque_generator", "derating_active", "load_ratio", "table_factor"]
    result = simulate_and_compare(fmus, core_reference, tmp_path, "DeratingController", signals, inputs, outputs, 120.0)
    assert result["derating_active"][-1], "PLP latched active on the way to 185 degC"
    assert result["allowed_torque_positive"][-1] == 0.0, "the last resort stops the motor at the critical 180 degC and above"


def test_vehicle_with_torque_limits(fmus, core_reference, tmp_path):
    signals = steps([(0.0, (250.0, -250.0)), (30.0, (250.0, -250.0)), (30.0, (120.0, -60.0)), (200.0, (120.0, -60.0))], ["allowed_torque_positive", "allowed_torque_negative"])
    outputs = ["motor_torque", "motor_speed", "vehicle_speed", "desired_speed", "distance", "completed_laps", "last_lap_time"]
    result = simulate_and_compare(fmus, core_reference, tmp_path, "Vehicle", signals, ["allowed_torque_positive", "allowed_torque_negative"], outputs, 200.0)
    assert result["completed_laps"][-1] >= 2
