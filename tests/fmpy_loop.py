"""A hand-written fmpy co-simulation of the AUV plant and a controller, for the FMU tests.

Independent of the master's algorithm: the tests of the FMUs must not depend on the master
they are later used with. Only the FMU log plumbing is shared with it (``orchestrate.master``
keeps every instance's warnings and errors by instance name), because fmpy's native logger
proxy forwards to a single Python function per process.

The loop is the delay-free sampled controller: at each communication point plant outputs
-> controller inputs -> controller torques -> plant inputs, then both FMUs step.
"""

from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave

from orchestrate.master import LOGS, shared_callbacks

MEASURED = ("x", "y", "z", "theta", "psi", "u", "v", "w", "q", "r")


class Instance:
    """An instantiated FMI 2.0 co-simulation FMU with its log captured in ``messages``."""

    def __init__(self, fmu_path, name, start_values=None):
        self.description = read_model_description(str(fmu_path))
        self.messages = LOGS[name] = []  # (status, text) of its warnings and errors
        self.references = {v.name: v.valueReference for v in self.description.modelVariables}
        self.types = {v.name: v.type for v in self.description.modelVariables}
        self.slave = FMU2Slave(guid=self.description.guid, unzipDirectory=extract(str(fmu_path)),
                               modelIdentifier=self.description.coSimulation.modelIdentifier,
                               instanceName=name)
        self.slave.instantiate(callbacks=shared_callbacks(), loggingOn=True)
        for variable, value in (start_values or {}).items():
            self.set(variable, value)

    def set(self, name, value):
        kind = self.types[name]
        setter = {"Real": self.slave.setReal, "Integer": self.slave.setInteger,
                  "Boolean": self.slave.setBoolean}[kind]
        setter([self.references[name]], [value])

    def get(self, *names):
        return self.slave.getReal([self.references[n] for n in names])

    def initialize(self, start_time=0.0):
        self.slave.setupExperiment(startTime=start_time)
        self.slave.enterInitializationMode()
        self.slave.exitInitializationMode()

    def terminate(self):
        self.slave.terminate()
        self.slave.freeInstance()


def closed_loop(plant, controller, stop_time, step=0.01, start_time=0.0, record=(), on_point=None):
    """Co-simulate from ``start_time`` to ``stop_time``; returns {name: list} of ``record``
    (plant or controller variables, plus 'time') at every communication point."""
    plant_measured = [plant.references[n] for n in MEASURED]
    controller_measured = [controller.references[n] for n in MEASURED]
    torques_out = [controller.references["tau_q"], controller.references["tau_r"]]
    torques_in = [plant.references["tau_q"], plant.references["tau_r"]]
    recorded = {name: [] for name in ("time", *record)}
    steps = round((stop_time - start_time) / step)
    for k in range(steps + 1):
        time = start_time + k * step
        controller.slave.setReal(controller_measured, plant.slave.getReal(plant_measured))
        plant.slave.setReal(torques_in, controller.slave.getReal(torques_out))
        recorded["time"].append(time)
        for name in record:
            owner = controller if name in controller.references and name not in MEASURED else plant
            recorded[name].append(owner.get(name)[0])
        if on_point is not None:
            on_point(k, time)
        if k == steps:
            break
        plant.slave.doStep(time, step)
        controller.slave.doStep(time, step)
    return recorded
