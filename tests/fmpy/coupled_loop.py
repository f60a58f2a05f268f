"""The three FMUs coupled by fmpy's FMU2Slave (FMI 2.0) or FMU3Slave (FMI 3.0), in the Rust
master's jacobi-feedthrough order."""

import math
from pathlib import Path

from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave
from fmpy.fmi3 import FMU3Slave

KELVIN = 273.15
# The Rust master's plan for assets/lap-system.toml with the outputs this loop records:
# level by level (by direct feedthrough), one getReal per component and level reading its
# connected and recorded outputs, then one setReal per receiving component with the values
# that level read. Each set names (input, source output); the source was read just before.
PLAN = [
    ("get", "vehicle", ["motor_speed", "distance", "vehicle_speed"]),
    ("get", "motor", ["end_winding_sensor_temperature", "end_winding_temperature"]),
    ("set", "controller", [("motor_speed", "vehicle.motor_speed"), ("end_winding_temperature", "motor.end_winding_sensor_temperature")]),
    ("set", "motor", [("motor_speed", "vehicle.motor_speed")]),
    ("get", "controller", ["allowed_torque_positive", "allowed_torque_negative", "normalised_torque_motor"]),
    ("set", "vehicle", [("allowed_torque_positive", "controller.allowed_torque_positive"), ("allowed_torque_negative", "controller.allowed_torque_negative")]),
    ("get", "vehicle", ["motor_torque"]),
    ("set", "motor", [("motor_torque", "vehicle.motor_torque")]),
    ("set", "controller", [("motor_torque", "vehicle.motor_torque")]),
    ("get", "motor", ["end_winding_copper_loss"]),
]
FILES = {"vehicle": "Vehicle.fmu", "controller": "DeratingController.fmu", "motor": "MotorThermal.fmu"}


class Coupled:
    """`fmu_dir` holds the FMUs of FMI version `fmi` (2 or 3)."""

    def __init__(self, fmu_dir, workdir, strategy="plp", dt=0.01, fmi=2):
        self.slaves, self.vrs = {}, {}
        for name, file in FILES.items():
            path = str(Path(fmu_dir) / file)
            md = read_model_description(path)
            unzipdir = extract(path, unzipdir=str(Path(workdir) / name))
            kind = FMU2Slave if fmi == 2 else FMU3Slave
            slave = kind(guid=md.guid, unzipDirectory=unzipdir, modelIdentifier=md.coSimulation.modelIdentifier, instanceName=name)
            slave.instantiate()
            if fmi == 2:
                slave.setupExperiment(startTime=0.0)
                get, set_real, set_enumeration = slave.getReal, slave.setReal, slave.setInteger
            else:
                # FMI 3.0: Float64 for Real, Int64 for Enumerations
                get, set_real, set_enumeration = slave.getFloat64, slave.setFloat64, slave.setInt64
            self.slaves[name] = (slave, get, set_real)
            self.vrs[name] = {v.name: v.valueReference for v in md.modelVariables}
            if name == "controller":
                items = [t for t in md.typeDefinitions if t.name == "Strategy"][0].items
                set_enumeration([self.vrs[name]["strategy"]], [int(next(i.value for i in items if i.name == strategy))])
            if name == "vehicle":
                set_real([self.vrs[name]["nominal_step"]], [dt])
        self.fmi = fmi
        self.dt, self.ticks = dt, 0
        self.values = {}
        self.actions = []
        for action, component, names in PLAN:
            _, get, set_real = self.slaves[component]
            vrs = self.vrs[component]
            if action == "get":
                self.actions.append((True, get, [vrs[n] for n in names], [f"{component}.{n}" for n in names]))
            else:
                self.actions.append((False, set_real, [vrs[n] for n, _ in names], [source for _, source in names]))
        for slave, _, _ in self.slaves.values():
            slave.enterInitializationMode(startTime=0.0) if fmi == 3 else slave.enterInitializationMode()
        self.propagate()
        for slave, _, _ in self.slaves.values():
            slave.exitInitializationMode()

    def propagate(self):
        values = self.values
        for is_get, call, vrs, ports in self.actions:
            if is_get:
                values.update(zip(ports, call(vrs)))
            else:
                call(vrs, [values[p] for p in ports])

    def advance(self):
        t = self.ticks * self.dt
        for slave, _, _ in self.slaves.values():
            result = slave.doStep(currentCommunicationPoint=t, communicationStepSize=self.dt)
            if self.fmi == 3:
                event, terminate, early, last = result
                assert not (event or terminate or early) and last == t + self.dt, result
        self.ticks += 1

    def run(self, steps, record_every=1):
        """Rows in the units of the Rust master's CSV (km/h, degC, rpm)."""
        rows = []
        for k in range(steps):
            self.propagate()
            if k % record_every == 0:
                v = self.values
                rows.append({
                    "time_s": self.ticks * self.dt, "distance_m": v["vehicle.distance"], "speed_kmh": v["vehicle.vehicle_speed"] * 3.6,
                    "motor_speed_rpm": v["vehicle.motor_speed"] * 30 / math.pi, "motor_torque_nm": v["vehicle.motor_torque"],
                    "allowed_positive_nm": v["controller.allowed_torque_positive"], "normalised_motor": v["controller.normalised_torque_motor"],
                    "end_winding_c": v["motor.end_winding_temperature"] - KELVIN, "end_winding_loss_w": v["motor.end_winding_copper_loss"],
                })
            self.advance()
        return rows

    def close(self):
        for slave, _, _ in self.slaves.values():
            slave.terminate()
            slave.freeInstance()
