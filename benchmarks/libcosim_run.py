"""A scenario run in OSP libcosim (libcosimpy), for the benchmarks that compare with it
(peers.py, accuracy.py; not a test): the same FMU files, start values (parameters and the
trim, from our master's initialization without stepping) and connections, a time-series
observer of the recorded ports, the scenario's step references applied by an override
manipulator when the execution reaches their time, with libcosim's fixed-step algorithm or
its ECCO algorithm (energy-conservation-based step control, Sadjina et al.) with a power
bond between the engine and the airframe (thrust x airspeed on both sides).
"""
from __future__ import annotations

import os
import time
from contextlib import contextmanager
from dataclasses import dataclass

NS_PER_S = 1_000_000_000
BOND = (("engine", "thrust_N"), ("engine", "airspeed_mps"),      # output, input of one side
        ("airframe", "airspeed_mps"), ("airframe", "thrust_N"))   # and of the other


@dataclass
class Samples:
    wall_time_s: float      # from the FMU files to the samples in memory
    time_s: list            # the steps' end times
    values: dict            # Port -> list of floats at those times
    applied_s: list         # when each time of reference steps was applied (the first step end >= it)


@contextmanager
def quiet_stdout():
    """File descriptor 1 to /dev/null: libcosimpy 0.0.6's ECCO prints a line per step."""
    saved = os.dup(1)
    null = os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(null, 1)
        yield
    finally:
        os.dup2(saved, 1)
        os.close(null)
        os.close(saved)


class LibcosimRun:
    """The scenario ``sc`` as a libcosim execution, built afresh for every ``run``."""

    def __init__(self, sc, ports=None):
        from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
        from cruisefmu.cosim.master import initial_values, record_ports
        from cruisefmu.cosim.ssp.write import parameter_values
        from cruisefmu.cosim.system import build_system
        log_output_level(CosimLogLevel.ERROR)
        self.sc = sc
        self.system = build_system(sc)
        start, _ = initial_values(self.system)
        self.values = parameter_values(self.system, start)
        self.ports = list(ports) if ports is not None else record_ports(self.system)
        events = [(ev.time_s, port, ev.target(self.values[port]))
                  for port, evs in self.system.references.items() for ev in evs]
        assert all(ev.kind == "step" for evs in self.system.references.values() for ev in evs)
        self.events = sorted(events, key=lambda e: e[0])

    def vr(self, port) -> int:
        return self.system.fmus[port.instance].variables[port.variable].valueReference

    def run(self, step_s: float | None = None, ecco=None) -> Samples:
        """Fixed step ``step_s`` (the scenario's by default), or ECCO with ``ecco``
        (libcosimpy's ``EccoParams``)."""
        from libcosimpy.CosimAlgorithm import CosimAlgorithm
        from libcosimpy.CosimEnums import CosimVariableType
        from libcosimpy.CosimExecution import CosimExecution
        from libcosimpy.CosimManipulator import CosimManipulator
        from libcosimpy.CosimObserver import CosimObserver
        from libcosimpy.CosimSlave import CosimLocalSlave
        from cruisefmu.cosim.records import Port
        sc, system, alg = self.sc, self.system, self.sc.algorithm
        started = time.perf_counter()
        algorithm = None
        if ecco is None:
            ex = CosimExecution.from_step_size(int(round((step_s or alg.step_s) * NS_PER_S)))
        else:
            algorithm = CosimAlgorithm.create_ecco_algorithm(ecco)
            ex = CosimExecution.from_algorithm(algorithm)
        index, slaves = {}, []
        for name in system.order:
            slaves.append(CosimLocalSlave(str(system.fmus[name].path), name))
            index[name] = ex.add_local_slave(slaves[-1])
        for port, value in self.values.items():
            ex.real_initial_value(index[port.instance], self.vr(port), float(value))
        for c in sc.connections:
            for target in c.targets:
                ex.connect_real_variables(index[c.source.instance], self.vr(c.source),
                                          index[target.instance], self.vr(target))
        observed = list(self.ports)
        if algorithm is not None:   # the bond's inputs must be observed to be read
            bond = [Port(*b) for b in BOND]
            assert algorithm.add_power_bond(*(x for k in (0, 2) for x in (
                index[bond[k].instance], self.vr(bond[k]), self.vr(bond[k + 1])))) == 0
            observed += [p for p in bond if p not in observed]
        capacity = 4 * int((alg.stop_time_s - alg.start_time_s) / 1e-4) + 10
        observer = CosimObserver.create_time_series(buffer_size=capacity)
        ex.add_observer(observer)
        for port in observed:
            observer.start_time_series(index[port.instance], self.vr(port), CosimVariableType.REAL)
        override = CosimManipulator.create_override()
        ex.add_manipulator(override)
        applied = []
        with quiet_stdout():
            for t in sorted({e[0] for e in self.events}):
                assert ex.simulate_until(int(round(t * NS_PER_S)))
                applied.append(ex.status().current_time / NS_PER_S)
                for name in {e[1].instance for e in self.events if e[0] == t}:
                    due = [(self.vr(port), value) for time_s, port, value in self.events
                           if time_s == t and port.instance == name]   # one call per slave
                    override.slave_real_values(index[name], *map(list, zip(*due)))
            assert ex.simulate_until(int(round(alg.stop_time_s * NS_PER_S)))
        values, times = {}, None
        for port in self.ports:
            t_ns, _, v = observer.time_series_real_samples(index[port.instance], self.vr(port), 1,
                                                           capacity)
            values[port] = list(v)
            times = [x / NS_PER_S for x in t_ns] if times is None else times
        elapsed = time.perf_counter() - started
        del ex, slaves, observer, override, algorithm
        return Samples(elapsed, times, values, applied)
