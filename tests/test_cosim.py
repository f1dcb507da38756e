"""The generic co-simulation layer with no aircraft in it: two engine FMUs side by
side, built in Python (SystemBuilder), stepped by hand, driven by functions and
timed events, recorded by observers, with both algorithms and the instance pool."""
import math
from pathlib import Path

import numpy as np
import pytest

import cruisefmu
from cruisefmu.api import SystemBuilder, open_system, simulate
from cruisefmu.cosim import initializers
from cruisefmu.flight import INITIALIZERS
from cruisefmu.cosim.algorithms import ALGORITHMS, algorithm_class
from cruisefmu.cosim.events import TimedEvent
from cruisefmu.cosim.instance import InstancePool
from cruisefmu.cosim.master import Master
from cruisefmu.cosim.observers import CsvRecorder, MemoryRecorder
from cruisefmu.cosim.results import read_results
from cruisefmu.errors import UserError

TAU_S = 0.1  # the engines' default throttle actuator lag


def two_engines(fmu_dir, stop_time_s=1.0, method="gauss-seidel"):
    """EngineSimple and EngineComplex side by side at 54 m/s, 2438 m, no connections."""
    b = SystemBuilder("two_engines", step_s=0.01, stop_time_s=stop_time_s, method=method)
    for name, model in (("simple", "EngineSimple"), ("complex", "EngineComplex")):
        b.add(name, fmu_dir / f"{model}.fmu", parameters={"throttle_start_norm": 0.2})
        b.start(f"{name}.throttle_norm", 0.2).start(f"{name}.airspeed_mps", 54.0)
        b.start(f"{name}.altitude_m", 2438.0)
        b.record(f"{name}.throttle_position_norm", f"{name}.thrust_N")
    return b


def test_the_generic_layer_imports_nothing_of_the_aircraft():
    import ast
    folder = Path(cruisefmu.__file__).parent / "cosim"
    for path in folder.rglob("*.py"):
        tree = ast.parse(path.read_text())
        for node in ast.walk(tree):
            if isinstance(node, ast.ImportFrom):
                module = ("." * node.level) + (node.module or "")
                assert not module.startswith(("cruisefmu_components", "components", "..flight", "..studies")), (path, module)
                assert "trim" not in module, (path, module)
            elif isinstance(node, ast.Import):
                assert not any(a.name.startswith(("cruisefmu_components", "components")) for a in node.names), path


def test_an_uncoupled_throttle_step_follows_the_first_order_actuator(fmu_dir):
    b = two_engines(fmu_dir).step("simple.throttle_norm", 0.0, value=0.6)
    r = simulate(b)
    assert r.status == "completed", r.message
    t, pos = r.time_s, r["simple.throttle_position_norm"]
    # first-order lag to 0.6: the 2 /s rate limit binds at first (the lag asks 4 /s),
    # after that the position closes on the command as exp(-t / tau) from where it is
    late = t > 0.4
    expected = 0.6 - (0.6 - pos[late][0]) * np.exp(-(t[late] - t[late][0]) / TAU_S)
    assert np.max(np.abs(pos[late] - expected)) < 2e-3
    assert np.all(np.diff(pos) >= -1e-15) and pos[-1] == pytest.approx(0.6, abs=1e-3)
    # the other engine was not touched
    assert np.ptp(r["complex.throttle_position_norm"]) == 0.0
    assert r.units["simple.thrust_N"] == "N"


@pytest.mark.parametrize("method", sorted(set(ALGORITHMS) - {"model-exchange"}))
def test_every_co_simulation_algorithm_gives_the_same_uncoupled_system(fmu_dir, method):
    """Bit for bit at a fixed step; the adaptive step integrates the engines over steps of
    its own (their RK4 substeps fall elsewhere): within 10 times its default tolerances
    (rtol 1e-4, atol 1e-6). model-exchange: the next test."""
    base = simulate(two_engines(fmu_dir).step("complex.throttle_norm", 0.1, value=0.9))
    other = simulate(two_engines(fmu_dir, method=method).step("complex.throttle_norm", 0.1,
                                                              value=0.9))
    for name in base.names:
        if method == "adaptive":
            assert np.allclose(other[name], base[name], rtol=1e-3, atol=1e-5), name
        else:
            assert np.array_equal(base[name], other[name]), name


def test_model_exchange_gives_the_uncoupled_system_to_the_integrators_accuracy(fmu_dir):
    """No connections, no coupling error: CVODE and each engine's own RK4 at 0.01 s differ by
    their integrators alone. The RK4 is within 1e-7 of the exact lag here; CVODE controls its
    local error to rtol = 1e-6, and its global error after the restart where the rate limit
    ends (BDF from order 1) is about ten times that (1.1e-5): bound 50 rtol of each scale."""
    base = simulate(two_engines(fmu_dir).step("complex.throttle_norm", 0.1, value=0.9))
    other = simulate(two_engines(fmu_dir, method="model-exchange")
                     .step("complex.throttle_norm", 0.1, value=0.9))
    assert other.status == "completed", other.message
    assert other.algorithm_report["events"] == {"state": 1, "time": 1}   # the step, the limit
    for name in base.names:
        scale = max(1.0, float(np.abs(base[name]).max()))
        assert np.abs(base[name] - other[name]).max() < 50 * 1e-6 * scale, name


def test_stepping_by_hand_reads_and_writes_between_steps(fmu_dir):
    with open_system(two_engines(fmu_dir)) as m:
        assert m.time_s == 0.0
        assert m.get("simple.throttle_position_norm") == pytest.approx(0.2)
        m.set("simple.throttle_norm", 1.0)
        t = m.step()
        assert t == pytest.approx(0.01) and m.state.steps == 1
        m.simulate_until(0.5)
        assert m.time_s == pytest.approx(0.5)
        assert m.get("simple.throttle_position_norm") > 0.9
        assert m.get("complex.throttle_position_norm") == pytest.approx(0.2)
        with pytest.raises(UserError, match="no instance 'nobody'"):
            m.get("nobody.x")
        with pytest.raises(UserError, match="expected a finite number"):
            m.set("simple.throttle_norm", math.nan)


def test_a_python_function_drives_an_input(fmu_dir):
    r = simulate(two_engines(fmu_dir, stop_time_s=2.0),
                 signals={"simple.throttle_norm": lambda t: 0.5 + 0.3 * math.sin(2 * math.pi * t)})
    pos = r["simple.throttle_position_norm"]
    assert r.ok and pos.max() > 0.6 and pos.min() < 0.4  # it follows the sine, lagged


def test_a_signal_that_returns_nan_raises_naming_it_with_the_samples_so_far(fmu_dir):
    with pytest.raises(UserError, match=r"signals= simple.throttle_norm: .* gave nan at t=0\.5 s"
                       ) as caught:
        simulate(two_engines(fmu_dir),
                 signals={"simple.throttle_norm": lambda t: math.nan if t >= 0.5 else 0.3})
    result = caught.value.result
    assert result.status == "failed" and result.time_s[-1] == pytest.approx(0.5)


def test_one_driver_per_input(fmu_dir):
    b = two_engines(fmu_dir).step("simple.throttle_norm", 0.5, value=0.4)
    with pytest.raises(UserError, match="already driven"):
        simulate(b, signals={"simple.throttle_norm": lambda t: 0.3})


def test_a_timed_event_acts_once_at_its_time(fmu_dir):
    seen = []

    def throttle_up(master):
        seen.append(master.time_s)
        master.set("complex.throttle_norm", 0.8)

    r = simulate(two_engines(fmu_dir), events=[TimedEvent(0.3, throttle_up)])
    assert seen == [pytest.approx(0.3)]
    pos, t = r["complex.throttle_position_norm"], r.time_s
    assert np.all(pos[t <= 0.3 + 1e-9] == pytest.approx(0.2)) and pos[-1] > 0.7


def test_observers_see_every_sample_and_the_end(fmu_dir, tmp_path):
    system = two_engines(fmu_dir).system()
    memory, csv = MemoryRecorder(), CsvRecorder(tmp_path / "r.csv")
    state = Master(system).run(observers=[memory, csv])
    assert state.status == "completed" and len(memory.rows) == 101
    data = read_results(tmp_path / "r.csv")
    assert np.array_equal(data["simple.thrust_N"], memory.array()[:, 2])


def test_unset_inputs_are_listed_with_their_start_values(fmu_dir):
    b = SystemBuilder("lonely", stop_time_s=0.1).add("e", fmu_dir / "EngineSimple.fmu")
    b.start("e.airspeed_mps", 50.0)
    unset = dict((str(p), v) for p, v in b.system().unset_inputs)
    assert unset == {"e.throttle_norm": 0.5, "e.altitude_m": 2438.0}


def test_initialization_reports_values_that_do_not_settle(fmu_dir):
    """The autopilot standing alone, its elevator command fed back as its measured pitch
    angle: an algebraic loop (direct feedthrough) the propagation cannot settle."""
    design = Path(cruisefmu.__file__).parents[1] / "scenarios" / "designs" / "autopilot_complex.toml"
    b = SystemBuilder("loop", stop_time_s=0.02).add("ap", fmu_dir / "Autopilot.fmu",
                                                    parameter_file=design)
    b.connect("ap.elevator_cmd_rad", "ap.theta_rad")
    b.algorithm(iterate_loops=True)  # else refused before the run (tests/test_master_checks.py)
    m = open_system(b)
    try:
        assert any("did not settle" in w and "ap.elevator_cmd_rad" in w for w in m.state.warnings)
    finally:
        m.close()


def test_the_pool_resets_and_reuses_instances(fmu_dir):
    b = two_engines(fmu_dir).step("simple.throttle_norm", 0.2, value=0.7)
    with InstancePool() as pool:
        first = simulate(b, pool=pool)
        assert pool.idle == 2
        second = simulate(b, pool=pool)
        assert pool.idle == 2
    for name in first.names:
        assert np.array_equal(first[name], second[name]), name


def test_builder_errors_name_the_system_and_the_value(fmu_dir):
    with pytest.raises(UserError, match="<python:x>: algorithm.method"):
        SystemBuilder("x", method="euler")
    b = SystemBuilder("x").add("e", fmu_dir / "EngineSimple.fmu")
    with pytest.raises(UserError, match="already added"):
        b.add("e", fmu_dir / "EngineSimple.fmu")
    with pytest.raises(UserError, match="is an input, expected output"):
        b.connect("e.throttle_norm", "e.airspeed_mps").system()


def test_initializers_are_plug_ins_passed_in_not_registered():
    assert initializers.load_plugin(INITIALIZERS["trim"]).__name__ == "TrimInitializer"
    assert not hasattr(initializers, "register")  # nothing registers itself at import
    assert all(algorithm_class(name).name == name for name in ALGORITHMS)


def test_the_system_builder_checks_each_call_as_it_is_made(fmu_dir, tmp_path):
    """A missing FMU fails at add, an unknown variable at connect (or record, start, step),
    naming the call, not later in the terms of a scenario file ([[connections]] 16)."""
    b = SystemBuilder("by_hand")
    with pytest.raises(UserError, match=r"^<python:by_hand>: add\('e', '.*Nope.fmu'\): FMU file "
                                        r".*Nope.fmu not found"):
        b.add("e", tmp_path / "Nope.fmu")
    b.add("e", fmu_dir / "EngineSimple.fmu").add("a", fmu_dir / "Airframe.fmu")
    for call, said in [
            (lambda: b.connect("e.thrust", "a.thrust_N"),
             r"connect\('e.thrust', 'a.thrust_N'\): EngineSimple.fmu has no variable 'thrust'"),
            (lambda: b.connect("e.thrust_N", "a.thrust"),
             r"connect\('e.thrust_N', 'a.thrust'\): to: Airframe.fmu has no variable 'thrust'"),
            (lambda: b.connect("e.thrust_N", "x.y"), r"to: unknown instance 'x' \(instances: e, a\)"),
            (lambda: b.connect("e.thrust_N", "a.elevator_cmd_rad"), r"unit mismatch"),
            (lambda: b.record("e.nope"), r"record\('e.nope'\): EngineSimple.fmu has no variable"),
            (lambda: b.step("a.airspeed_mps", 1.0, value=2.0), r"a.airspeed_mps is an output"),
            (lambda: b.add("p", fmu_dir / "EngineSimple.fmu", parameters={"massa": 1.0}),
             r"add\('p', .*\): parameters 'massa': EngineSimple.fmu has no variable 'massa'")]:
        with pytest.raises(UserError, match=said):
            call()
    b.connect("e.thrust_N", "a.thrust_N")
    assert len(b.scenario().connections) == 1 and "p" not in b.scenario().instances
