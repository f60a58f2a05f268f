"""The three FMUs coupled by fmpy's FMU2Slave, in the Rust master's Gauss-Seidel order."""

import math
from pathlib import Path

from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave

KELVIN = 273.15
# (source, sinks) in the order the master reads them (see `derating`'s evaluation_order)
CONNECTIONS = [
    ("vehicle.motor_speed", ["controller.motor_speed", "motor.motor_speed"]),
    ("motor.end_winding_temperature", ["controller.end_winding_temperature"]),
    ("controller.allowed_torque_positive", ["vehicle.allowed_torque_positive"]),
    ("controller.allowed_torque_negative", ["vehicle.allowed_torque_negative"]),
    ("vehicle.motor_torque", ["motor.motor_torque"]),
    ("motor.end_winding_copper_loss", ["controller.end_winding_loss"]),
]
FILES = {"vehicle": "Vehicle.fmu", "controller": "DeratingController.fmu", "motor": "MotorThermal.fmu"}


class Coupled:
    def __init__(self, fmu_dir, workdir, strategy="plp", dt=0.01):
        self.slaves, self.vrs = {}, {}
        for name, file in FILES.items():
            path = str(Path(fmu_dir) / file)
            md = read_model_description(path)
            unzipdir = extract(path, unzipdir=str(Path(workdir) / name))
            slave = FMU2Slave(guid=md.guid, unzipDirectory=unzipdir, modelIdentifier=md.coSimulation.modelIdentifier, instanceName=name)
            slave.instantiate()
            slave.setupExperiment(startTime=0.0)
            self.slaves[name] = slave
            self.vrs[name] = {v.name: v.valueReference for v in md.modelVariables}
            if name == "controller":
                items = [t for t in md.typeDefinitions if t.name == "Strategy"][0].items
                slave.setInteger([self.vrs[name]["strategy"]], [int(next(i.value for i in items if i.name == strategy))])
            if name == "vehicle":
                slave.setReal([self.vrs[name]["nominal_step"]], [dt])
        self.dt, self.ticks = dt, 0
        self.plan = [(self._port(src), [self._port(s) for s in sinks]) for src, sinks in CONNECTIONS]
        for slave in self.slaves.values():
            slave.enterInitializationMode()
        self.propagate()
        for slave in self.slaves.values():
            slave.exitInitializationMode()

    def _port(self, port):
        component, variable = port.split(".")
        return self.slaves[component], self.vrs[component][variable]

    def get(self, component, names):
        return self.slaves[component].getReal([self.vrs[component][n] for n in names])

    def propagate(self):
        for (slave, vr), sinks in self.plan:
            value = slave.getReal([vr])
            for sink, sink_vr in sinks:
                sink.setReal([sink_vr], value)

    def advance(self):
        t = self.ticks * self.dt
        for slave in self.slaves.values():
            slave.doStep(currentCommunicationPoint=t, communicationStepSize=self.dt)
        self.ticks += 1

    def run(self, steps, record_every=1):
        """Rows in the units of the Rust master's CSV (km/h, degC, rpm)."""
        rows = []
        for k in range(steps):
            self.propagate()
            if k % record_every == 0:
                distance, speed, motor_speed, torque = self.get("vehicle", ["distance", "vehicle_speed", "motor_speed", "motor_torque"])
                positive, normalised = self.get("controller", ["allowed_torque_positive", "normalised_torque_motor"])
                end_winding, loss = self.get("motor", ["end_winding_temperature", "end_winding_copper_loss"])
                rows.append({
                    "time_s": self.ticks * self.dt, "distance_m": distance, "speed_kmh": speed * 3.6,
                    "motor_speed_rpm": motor_speed * 30 / math.pi, "motor_torque_nm": torque,
                    "allowed_positive_nm": positive, "normalised_motor": normalised,
                    "end_winding_c": end_winding - KELVIN, "end_winding_loss_w": loss,
                })
            self.advance()
        return rows

    def close(self):
        for slave in self.slaves.values():
            slave.terminate()
            slave.freeInstance()
