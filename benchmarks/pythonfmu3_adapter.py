"""EngineSimple for pythonfmu3 0.3.4 over the existing slave (benchmarks/pythonfmu3_compare.py).

pythonfmu3's Fmi3Slave with its Co-Simulation and Model Exchange mixins, holding one
cruisefmu EngineSimple slave (components/slaves, made with fmi_version "3.0") and passing
every call on to it: the variables (pythonfmu3 Float64 twins of the slave's, for its model
description), fmi3GetFloat64/SetFloat64, fmi3DoStep, the initialization and the Model
Exchange calls. What pythonfmu3's C++ runtime does around the slave is what is compared.
pythonfmu3 does not tell the slave which interface the host instantiated (its keyword
arguments are instance_name, resources, logger and visible), so the slave follows the
Co-Simulation state machine, and Model Exchange calls are refused by it.
"""
from cruisefmu_components.slaves.engine_simple import EngineSimple as Slave
from pythonfmu3 import Fmi3Causality, Fmi3Slave, Fmi3Variability, Float64
from pythonfmu3.cosimulation import CoSimulation
from pythonfmu3.enums import Fmi3Initial
from pythonfmu3.fmi3slave import Fmi3StepResult
from pythonfmu3.modelexchange import Fmi3UpdateDiscreteStatesResult, ModelExchange


class EngineSimple(Fmi3Slave, CoSimulation, ModelExchange):
    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.time = 0.0
        self.slave = Slave(instance_name=kwargs["instance_name"], fmi_version="3.0",
                           resources=kwargs.get("resources"))
        derivative = {s.derivative: s.name for s in self.slave.states}
        vr = {v.name: k for k, v in self.slave.vars.items()}
        for k, v in self.slave.vars.items():
            causality = Fmi3Causality[v.causality.name]
            start = getattr(self.slave, v.name) if v.start is not None else None
            initial = Fmi3Initial[v.initial.name] if v.initial is not None else None
            self.register_variable(Float64(
                v.name, start=start, causality=causality,
                variability=Fmi3Variability[v.variability.name], initial=initial,
                derivative=vr[derivative[v.name]] if v.name in derivative else None,
                getter=lambda: 0.0, setter=lambda value: None), nested=False)
        # FMI 3.0 requires an independent variable, which pythonfmu3 does not add: the
        # slave's own time, at the value reference the slave gives it (after every other)
        self.register_variable(Float64("time", causality=Fmi3Causality.independent,
                                       variability=Fmi3Variability.continuous,
                                       getter=lambda: 0.0), nested=False)

    # every call passed on to the slave
    def get_float64(self, vrs):
        return self.slave.get_real(vrs)

    def set_float64(self, vrs, values):
        self.slave.set_real(vrs, values)

    def setup_experiment(self, start_time):
        self.start = start_time

    def enter_initialization_mode(self):
        self.slave.enter_initialization_mode(getattr(self, "start", 0.0))

    def exit_initialization_mode(self):
        self.slave.exit_initialization_mode()

    def do_step(self, current_time, step_size):
        discarded, terminate, _ = self.slave.do_step3(current_time, step_size)
        return Fmi3StepResult(status=2 if discarded else 0, terminateSimulation=terminate)

    def terminate(self):
        self.slave.terminate()

    # pythonfmu3's runtime answers fmi3EnterContinuousTimeMode and fmi3EnterEventMode in C++
    # without telling the slave: the slave's state machine is brought along here
    def _continuous(self):
        if self.slave.fmi_state == "eventMode":
            self.slave.enter_continuous_time_mode()

    def get_continuous_states(self):
        return self.slave.get_continuous_states(len(self.slave.states))

    def set_continuous_states(self, values):
        self._continuous()
        self.slave.set_continuous_states(list(values))

    def get_continuous_state_derivatives(self):
        return self.slave.get_derivatives(len(self.slave.states))

    def get_event_indicators(self):
        return self.slave.get_event_indicators(len(self.slave.indicators))

    def get_number_of_event_indicators(self):
        return len(self.slave.indicators)

    def get_number_of_continuous_states(self):
        return len(self.slave.states)

    def get_nominals_of_continuous_states(self, size):
        return self.slave.get_nominals_of_continuous_states(size)

    def set_time(self, time):
        self.time = time
        self._continuous()
        self.slave.set_time(time)

    def update_discrete_states(self):
        if self.slave.fmi_state == "continuousTimeMode":
            self.slave.enter_event_mode()
        _, terminate, nominals, *_ = self.slave.new_discrete_states()
        return Fmi3UpdateDiscreteStatesResult(terminateSimulation=terminate,
                                             nominalsOfContinuousStatesChanged=nominals)
