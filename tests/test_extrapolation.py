"""Input extrapolation (issue 30): the polynomials over a step (their mean, which an FMU
holding its input integrates, their value at the end, their derivatives at the start, which
an FMU that interpolates its inputs takes), and the order of convergence it gives
Gauss-Seidel and Jacobi on the open-loop doublet of docs/master.md against the monolithic
model, with the FMUs interpolating and with one that does not. (Constant extrapolation
gives the results of before bit for bit: tests/test_same_results.py; the FMUs' own
interpolation: tests/test_input_derivatives.py.)"""
from __future__ import annotations

import pytest

from cruisefmu.api import load_scenario
import re
import zipfile
from dataclasses import replace
from pathlib import Path

from cruisefmu.cosim.algorithms.extrapolation import History, derivative_weights, step_weights
from cruisefmu.cosim.master import Master
from cruisefmu.cosim.system import build_system
from cruisefmu.studies.convergence import convergence, observed_orders
from cruisefmu.errors import UserError

from helpers.doc_numbers import unit_of_last_digit
from helpers.scenario_files import copy_scenario

ROOT = Path(__file__).resolve().parents[1]


def test_the_mean_and_end_of_a_quadratic_over_a_step_are_exact():
    def y(t):
        return 3.0 - 2.0 * t + 0.7 * t * t
    times, t, h = [0.1, 0.25, 0.3], 0.3, 0.08  # unequal steps, as an adaptive run takes
    mean, end = step_weights(times, t, h)
    exact_mean = (3.0 * h - (t + h) ** 2 + t ** 2 + 0.7 * ((t + h) ** 3 - t ** 3) / 3.0) / h
    assert sum(w * y(s) for w, s in zip(mean, times)) == pytest.approx(exact_mean, rel=1e-13)
    assert sum(w * y(s) for w, s in zip(end, times)) == pytest.approx(y(t + h), rel=1e-13)


def test_the_derivatives_at_the_start_of_a_quadratic_are_exact():
    times, t = [0.1, 0.25, 0.3], 0.3
    first, second = derivative_weights(times, t)
    values = [3.0 - 2.0 * s + 0.7 * s * s for s in times]
    assert sum(w * y for w, y in zip(first, values)) == pytest.approx(-2.0 + 1.4 * t, rel=1e-12)
    assert sum(w * y for w, y in zip(second, values)) == pytest.approx(1.4, rel=1e-10)
    assert derivative_weights([0.3, 0.38], 0.3) == (pytest.approx([-12.5, 12.5]), [0.0, 0.0])


def test_the_history_keeps_what_the_degree_needs_and_restarts_at_a_discontinuity():
    history = History(2)
    history.restart(0.0, [1.0])
    for k in range(1, 6):
        history.push(0.1 * k, [1.0 + k])
    assert history.times == pytest.approx([0.3, 0.4, 0.5]) and history.points[-1] == [6.0]
    w = history.weights(0.5, 0.1)
    assert w.end == pytest.approx([7.0]) and w.mean == pytest.approx([6.5])   # a line
    # through (0.4, 5), (0.5, 6) and a new value 8 at 0.6: Simpson's rule is exact for it
    assert w.interpolated(0, 8.0) == pytest.approx((6.0 + 4.0 * (7.0 - 1.0 / 8.0) + 8.0) / 6.0)
    history.restart(0.5, [-1.0])    # after a step of an input: constant until it has points
    assert history.weights(0.5, 0.1).mean == [-1.0]


@pytest.fixture(scope="module")
def doublet(fmu_dir, tmp_path_factory):
    path = copy_scenario("open_loop", tmp_path_factory.mktemp("ol"), fmu_dir)
    return load_scenario(path).with_stop_time(4.0)


def _declaring_no_interpolation(fmu_dir, dest):
    """A folder of the FMUs with the Airframe's modelDescription.xml saying
    canInterpolateInputs="false" (its binary unchanged)."""
    dest.mkdir()
    for fmu in fmu_dir.glob("*.fmu"):
        with zipfile.ZipFile(fmu) as src, zipfile.ZipFile(dest / fmu.name, "w") as out:
            for item in src.infolist():
                data = src.read(item)
                if fmu.stem == "Airframe" and item.filename == "modelDescription.xml":
                    data = data.replace(b'canInterpolateInputs="true"', b'canInterpolateInputs="false"')
                out.writestr(item, data)
    return dest


@pytest.fixture(scope="module")
def mixed(fmu_dir, tmp_path_factory):
    """The doublet with the Airframe not declaring canInterpolateInputs."""
    root = tmp_path_factory.mktemp("mixed")
    path = copy_scenario("open_loop", root / "ol", _declaring_no_interpolation(fmu_dir, root / "fmus"))
    return load_scenario(path).with_stop_time(4.0)


_RUNS: dict = {}


def _points(scenario, method: str, extrapolation: str, key: str) -> list:
    """The convergence points of a doublet with this coupling (each computed once)."""
    if (key, method, extrapolation) not in _RUNS:
        sc = scenario.with_algorithm(method, {"extrapolation": extrapolation})
        _RUNS[key, method, extrapolation] = convergence(sc, "complex")[0]
    return _RUNS[key, method, extrapolation]


@pytest.mark.parametrize("method", ["gauss-seidel", "jacobi"])
@pytest.mark.parametrize("extrapolation, order", [("constant", 1.0), ("linear", 2.0),
                                                  ("quadratic", 3.0)])
def test_the_coupling_converges_at_the_order_of_its_extrapolation(doublet, method,
                                                                 extrapolation, order):
    """The doublet of docs/master.md (4 s, communication steps 0.04 .. 0.005 s, the
    airframe's internal step at the reference's 0.001 s, so only the coupling differs):
    the error of the thrust the airframe integrates over a step falls as h^(p+1) for an
    extrapolation of degree p, so the run converges at order 1 (constant), 2 (linear) and 3
    (quadratic): the FMUs interpolate their inputs (canInterpolateInputs), so they are given
    the polynomial itself, its value and derivatives at the start of the step."""
    points = _points(doublet, method, extrapolation, "doublet")
    orders = observed_orders(points)
    assert all(abs(o - order) <= 0.3 for o in orders), orders
    # at 0.005 s: 2.1e-6 (Gauss-Seidel) and 6.3e-6 (Jacobi) held, 4e-8 or less linear,
    # 3.2e-10 or less quadratic
    assert points[-1].error < {"constant": 1e-5, "linear": 1e-7, "quadratic": 1e-9}[extrapolation]


def test_an_fmu_that_does_not_interpolate_its_inputs_is_given_their_mean(mixed):
    """A mixed system: the Airframe not declaring canInterpolateInputs holds its thrust at
    the quadratic's mean over the step (which leaves an error of order 2: the input's
    variation inside the step), while the engine is given the derivatives; the report
    names the FMUs given them."""
    orders = observed_orders(_points(mixed, "gauss-seidel", "quadratic", "mixed"))
    assert all(abs(o - 2.0) <= 0.3 for o in orders), orders
    sc = mixed.with_algorithm("gauss-seidel", {"extrapolation": "quadratic"})
    short = replace(sc, algorithm=replace(sc.algorithm, stop_time_s=0.1))
    assert Master(build_system(short)).run([]).algorithm_report["input_derivatives"] == ["engine"]


def test_the_table_of_orders_in_the_docs_is_what_the_code_gives(doublet, mixed):
    """docs/master.md, "Input extrapolation": each cell's order (between the two finest
    steps, within 0.01) and error at 0.005 s (within one unit of its last digit)."""
    text = (ROOT / "docs" / "master.md").read_text()
    rows = re.findall(r"^\| (constant|linear|quadratic)(, the Airframe holding its mean)? \| "
                      r"([\d.]+) \(([\d.e-]+)\) \| ([\d.]+) \(([\d.e-]+)\) \|$", text, re.M)
    assert len(rows) == 4
    for extrapolation, held, *cells in rows:
        for method, order, error in zip(("gauss-seidel", "jacobi"), cells[::2], cells[1::2]):
            points = _points(mixed if held else doublet, method, extrapolation,
                             "mixed" if held else "doublet")
            assert observed_orders(points)[-1] == pytest.approx(float(order), abs=0.01)
            assert abs(points[-1].error - float(error)) <= 1.0001 * unit_of_last_digit(error), (
                extrapolation, held, method, points[-1].error, error)


def test_a_write_restarts_only_the_outputs_it_reaches_by_direct_feedthrough(fmu_dir, tmp_path):
    """The velocity step's reference: the Autopilot's longitudinal commands depend on it
    directly (they jump), the engine's thrust depends on the throttle command only through the actuator's
    state, so nothing further jumps; a written parameter may move every output of its FMU."""
    from cruisefmu.cosim.algorithms.coupling import plan_of
    from cruisefmu.cosim.algorithms.sweep import jumping_slots
    from cruisefmu.cosim.records import Port

    system = build_system(load_scenario(copy_scenario("velocity_step", tmp_path, fmu_dir)))
    plan = plan_of(system, {name: None for name in system.order})
    jumped = {plan.outputs[k] for k in jumping_slots(
        system, plan, (Port("autopilot", "airspeed_ref_mps"),))}
    # the longitudinal law's commands; the lateral ones (aileron, rudder) do not depend on it
    assert jumped == {Port("autopilot", "throttle_cmd_norm"), Port("autopilot", "elevator_cmd_rad")}
    everything = {plan.outputs[k] for k in jumping_slots(
        system, plan, (Port("engine", "throttle_time_constant_s"),))}
    assert {p for p in plan.outputs if p.instance == "engine"} <= everything
    assert jumping_slots(system, plan, ()) == frozenset()


def test_an_unknown_extrapolation_is_one_line_naming_the_flag(doublet):
    from cruisefmu.cli.scenarios import CLI_NAMES
    from cruisefmu.api import with_changes
    with pytest.raises(UserError, match=r"^--extrapolation: expected one of constant, linear, "
                                        r"quadratic, got 'cubic'$"):
        with_changes(doublet, algorithm_options={"extrapolation": "cubic"}, names=CLI_NAMES)
