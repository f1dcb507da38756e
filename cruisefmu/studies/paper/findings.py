"""What the paper report claims, each claim computed from the metrics with the test it
passes: Table C as data (``paper_rows``) and the section "What agrees, what differs, and
why" (``summary``). Nothing here is said unconditionally of the numbers: a sentence that
compares them with the paper is chosen by the comparison.

A row of Table C *differs* from the paper (``departure``) when this model's number has the
other sign, is an order of magnitude away (a factor of ``ORDER_OF_MAGNITUDE`` or more), or
does not meet a bound the paper gives ("more than 4 s", "within ±0.3 deg", "below 1 m").
"""

from __future__ import annotations

from dataclasses import dataclass

from .. import experiments as ex
from ..paper_data import DESIGNS, PAPER_FULL_THROTTLE_S, PAPER_MARGINS, PAPER_RESULTS, TABLE4

VELOCITY = PAPER_RESULTS["velocity"]
SIMPLE_ERROR_PERCENT = VELOCITY["simple_final_error_percent"]  # "does not attain ... 32 percent"
PAPER_THROTTLE_PERCENT = {e: 100 * x for e, x in TABLE4["throttle_norm"].items()}
PAPER_GM, PAPER_PM = PAPER_MARGINS["gain_margin_dB"], PAPER_MARGINS["phase_margin_deg"]
COMPLEX = ("complex", "complex_calibrated")  # the complex engine's two settings
ORDER_OF_MAGNITUDE = 10.0
READING_MATCH_POINTS = 8.0  # a reading of experiment 1 this close to the paper's 32 matches it
REACHED_PERCENT = 2.0  # a final speed error within the settling band: the speed is reached


def docs_link(name: str) -> str:
    """A document of the repository, named as text: the report goes anywhere (``--out``) and
    report.html is one self-contained file, where a relative link would lead nowhere."""
    return f"`docs/{name}`"


def difference(m, key, designed="complex", complex_key="complex"):
    return m["experiments"][key]["by_design"][designed]["differences"][complex_key]


def _engine(m, key, flown):
    return m["experiments"][key]["by_design"]["complex"]["engines"][flown]


def departure(value: float, paper: float | None = None, bound: tuple | None = None) -> str | None:
    """Why ``value`` differs from the paper's number or bound (None when it does not):
    ``bound`` is ("more than" | "within ±" | "below", limit)."""
    if bound is not None:
        kind, limit = bound
        met = {"more than": value > limit, "within ±": abs(value) <= limit, "below": value < limit}[
            kind
        ]
        return None if met else f"not {kind}{'' if kind.endswith('±') else ' '}{limit:g}"
    if paper is None:
        return None
    if value == 0.0 or (value > 0.0) != (paper > 0.0):
        return "the opposite sign" if value else "zero"
    ratio = abs(value / paper)
    if ratio >= ORDER_OF_MAGNITUDE or ratio <= 1.0 / ORDER_OF_MAGNITUDE:
        return f"{ratio:.2g} times the paper's, an order of magnitude apart"
    return None


@dataclass(frozen=True)
class Row:
    """One row of Table C: this model's number with the decoded and (None: the same) the
    calibrated complex engine, and what the paper gives (a number, or a bound)."""

    quantity: str
    unit: str
    paper_text: str
    decoded: float
    calibrated: float | None
    fmt: str
    same_text: str = "same"
    paper: float | None = None
    bound: tuple | None = None
    context: str = ""  # numbers that say more of a row that differs

    def cells(self) -> list[str]:
        return [
            self.quantity,
            self.unit,
            self.paper_text,
            format(self.decoded, self.fmt),
            self.same_text if self.calibrated is None else format(self.calibrated, self.fmt),
        ]

    def departures(self) -> list[tuple[str, float, str]]:
        """(setting, value, why) for each setting whose number differs from the paper."""
        values = [("decoded", self.decoded)]
        if self.calibrated is not None:
            values.append(("calibrated", self.calibrated))
        out = []
        for label, value in values:
            why = departure(value, self.paper, self.bound)
            if why is not None:
                out.append((label, value, why))
        return out


def paper_rows(m: dict) -> list[Row]:
    """Table C: the paper's numbers against this model's, design made with the complex model."""
    t4 = m["table4"]
    g = m["designs"]["complex"]["gamma_loop_margins"]

    def both(fn) -> tuple[float, float]:
        return fn("complex"), fn("complex_calibrated")

    def points(key) -> tuple[float, float]:
        return both(
            lambda c: difference(m, key, complex_key=c)["steady_throttle_difference_points"]
        )

    def percent(key) -> tuple[float, float]:
        return both(
            lambda c: difference(m, key, complex_key=c)["steady_throttle_difference_percent"]
        )

    rows = [
        Row(
            "Table 4 angle of attack",
            "deg",
            f"{TABLE4['alpha_deg']:.3f}",
            *both(lambda c: t4[c]["alpha_deg"]),
            ".3f",
            paper=TABLE4["alpha_deg"],
        ),
        Row(
            "Table 4 elevator",
            "deg",
            f"{TABLE4['elevator_deg']:.3f}",
            *both(lambda c: t4[c]["elevator_deg"]),
            ".3f",
            paper=TABLE4["elevator_deg"],
        ),
        Row(
            "Table 4 throttle, simple engine",
            "%",
            f"{PAPER_THROTTLE_PERCENT['simple']:.2f}",
            t4["simple"]["throttle_percent"],
            None,
            ".2f",
            paper=PAPER_THROTTLE_PERCENT["simple"],
        ),
        Row(
            "Table 4 throttle, complex engine",
            "%",
            f"{PAPER_THROTTLE_PERCENT['complex']:.2f}",
            *both(lambda c: t4[c]["throttle_percent"]),
            ".2f",
            paper=PAPER_THROTTLE_PERCENT["complex"],
        ),
        Row(
            "flight-path loop gain margin",
            "dB",
            f"{PAPER_GM:g}",
            g["gain_margin_dB"],
            None,
            ".1f",
            "same design",
            paper=PAPER_GM,
        ),
        Row(
            "flight-path loop phase margin",
            "deg",
            f"{PAPER_PM:g}",
            g["phase_margin_deg"],
            None,
            ".1f",
            "same design",
            paper=PAPER_PM,
        ),
    ]
    for exp in ex.EXPERIMENTS:
        n = exp.key.replace("_", " ")
        paper = exp.paper["throttle_difference"]
        rows += [
            Row(
                f"{n}: steady throttle difference complex - simple",
                "percentage points",
                f"{paper:g}",
                *points(exp.key),
                ".2f",
                paper=paper,
            ),
            Row(
                f"{n}: the same difference",
                "percent of the complex throttle",
                "–",
                *percent(exp.key),
                ".1f",
            ),
        ]
    fp = {f: _engine(m, "flight_path", f)["final_speed_error_mps"] for f in ("simple", *COMPLEX)}
    rows += [
        Row(
            "velocity: time at full throttle, complex engine",
            "s",
            f"> {PAPER_FULL_THROTTLE_S:g}",
            *both(lambda c: _engine(m, "velocity", c)["time_at_full_throttle_s"]),
            ".2f",
            bound=("more than", PAPER_FULL_THROTTLE_S),
        ),
        Row(
            "velocity: flight-path angle excursion, complex engine",
            "deg",
            f"within ±{VELOCITY['gamma_band_deg']:g} (Fig. 3 axis)",
            *both(lambda c: max(abs(x) for x in _engine(m, "velocity", c)["gamma_range_deg"])),
            ".2f",
            bound=("within ±", VELOCITY["gamma_band_deg"]),
        ),
        Row(
            "velocity: altitude excursion, complex engine",
            "m",
            f"below {VELOCITY['altitude_band_m']:g} (Fig. 3 axis)",
            *both(lambda c: max(abs(x) for x in _engine(m, "velocity", c)["altitude_range_m"])),
            ".2f",
            bound=("below", VELOCITY["altitude_band_m"]),
        ),
        Row(
            "velocity: final speed error, simple engine",
            "percent of the step",
            f"{SIMPLE_ERROR_PERCENT:g}",
            _engine(m, "velocity", "simple")["final_speed_error_percent"],
            None,
            ".1f",
            paper=SIMPLE_ERROR_PERCENT,
        ),
        Row(
            "flight path: final speed difference complex - simple",
            "m/s",
            f"{PAPER_RESULTS['flight_path']['speed_difference_mps']:g}",
            *both(
                lambda c: difference(m, "flight_path", complex_key=c)["final_speed_difference_mps"]
            ),
            ".3f",
            paper=PAPER_RESULTS["flight_path"]["speed_difference_mps"],
            context=f"final speed error (reference minus speed): simple {fp['simple']:.3f} m/s, "
            f"complex decoded {fp['complex']:.3f} m/s, calibrated "
            f"{fp['complex_calibrated']:.3f} m/s",
        ),
        Row(
            "combined: mean speed tracking error, simple engine",
            "percent of the step",
            f"about {PAPER_RESULTS['combined']['simple_mean_error_percent']:g}",
            _engine(m, "combined", "simple")["mean_speed_error_percent"],
            None,
            ".1f",
            paper=PAPER_RESULTS["combined"]["simple_mean_error_percent"],
        ),
        Row(
            "combined: mean flight-path tracking error, simple engine",
            "percent of the step",
            f"about {PAPER_RESULTS['combined']['simple_mean_error_percent']:g}",
            _engine(m, "combined", "simple")["mean_gamma_error_percent"],
            None,
            ".1f",
            paper=PAPER_RESULTS["combined"]["simple_mean_error_percent"],
        ),
    ]
    return rows


# ------------------------------------------------------------------ the summary
def _central_finding(m: dict) -> str:
    runs = [
        (
            exp.key,
            designed,
            c,
            difference(m, exp.key, designed, c)["steady_throttle_difference_points"],
        )
        for exp in ex.EXPERIMENTS
        for designed in DESIGNS
        for c in COMPLEX
    ]
    more = [r for r in runs if not r[3] > 0.0]
    if more:
        return (
            "* **Differs: the central finding.** The simple engine needs as much throttle as "
            f"the complex one or more in {len(more)} of {len(runs)} steady states (Table D): "
            + "; ".join(
                f"{k.replace('_', ' ')}, designed with {d}, {c.replace('_', ' ')}: {p:+.2f} points"
                for k, d, c, p in more
            )
            + "."
        )
    power = {e: m["table4"][e]["power_available_W"] / 1e3 for e in ("simple", *COMPLEX)}
    why = (
        f", and it has more power available at the trim speed: {power['simple']:.1f} kW at "
        f"full throttle against {power['complex']:.1f} kW decoded and "
        f"{power['complex_calibrated']:.1f} kW calibrated (Table A, Fig. 2b)"
        if power["simple"] > max(power[c] for c in COMPLEX)
        else ""
    )
    return (
        "* **Agrees: the central finding.** In every experiment, with both designs and both "
        "settings of the complex engine, the simple engine holds the steady state with less "
        f"throttle than the complex one (Table D){why}."
    )


def _trim(m: dict) -> str:
    t4, cal = m["table4"], m["calibration"]
    c, s = t4["complex"], t4["simple"]
    simple = (
        f"The simple engine's throttle {s['throttle_percent']:.2f} % is Table 4's, its "
        "propeller efficiency calibrated to it"
        if round(s["throttle_percent"], 2) == PAPER_THROTTLE_PERCENT["simple"]
        else f"The simple engine's throttle is {s['throttle_percent']:.2f} % (paper "
        f"{PAPER_THROTTLE_PERCENT['simple']:.2f} %)"
    )
    return (
        f"* **Table 4's airframe trim**: angle of attack {c['alpha_deg']:.3f} deg (paper "
        f"{TABLE4['alpha_deg']:.3f}, {c['alpha_deg'] - TABLE4['alpha_deg']:+.3f}), elevator "
        f"{c['elevator_deg']:.3f} deg (paper {TABLE4['elevator_deg']:.3f}, "
        f"{c['elevator_deg'] - TABLE4['elevator_deg']:+.3f}); why they differ: the decoded "
        f"C_L, {docs_link('validation.md')} section 3.1. {simple}; the complex engine's "
        f"calibrated setting ({cal['parameter']} = {cal['value']:.4f}) gives "
        f"{t4['complex_calibrated']['throttle_percent']:.2f} % against the paper's "
        f"{PAPER_THROTTLE_PERCENT['complex']:.2f} % (decoded: {c['throttle_percent']:.2f} %)."
    )


def _throttle_differences(m: dict) -> str:
    keys = [e.key for e in ex.EXPERIMENTS]
    paper = {e.key: e.paper["throttle_difference"] for e in ex.EXPERIMENTS}
    d = {(k, c): difference(m, k, complex_key=c) for k in keys for c in COMPLEX}
    pts = {kc: v["steady_throttle_difference_points"] for kc, v in d.items()}
    pct = {kc: v["steady_throttle_difference_percent"] for kc, v in d.items()}
    ratios = [pct[kc] / pts[kc] for kc in d]

    def same(values, what):  # rounded to the paper's whole numbers
        hits = [
            f"{'decoded' if c == 'complex' else 'calibrated'} {k.replace('_', ' ')}"
            for (k, c), v in values.items()
            if round(v) == paper[k]
        ]
        return f"{len(hits)} of the {len(values)} {what}" + (
            f" ({', '.join(hits)})" if hits else ""
        )

    def three(c):
        return " / ".join(f"{pts[(k, c)]:.1f}" for k in keys)

    return (
        "* **Throttle differences, in percentage points** (the reading the paper's figures "
        f"support, {docs_link('validation.md')} section 3.5): paper "
        f"{' / '.join(f'{paper[k]:g}' for k in keys)}; calibrated complex engine "
        f"{three('complex_calibrated')}; decoded {three('complex')}. As percent of the complex "
        f"throttle they are {min(ratios):.1f} to {max(ratios):.1f} times as large (Table C). "
        f"Rounded to whole numbers as the paper gives them, {same(pts, 'in points')} equal the "
        f"paper's, and {same(pct, 'in percent')}."
    )


def _velocity_step(m: dict) -> str:
    vel = {f: _engine(m, "velocity", f) for f in ("simple", *COMPLEX)}
    full = {c: vel[c]["time_at_full_throttle_s"] for c in COMPLEX}
    met = [c for c in COMPLEX if full[c] > PAPER_FULL_THROTTLE_S]
    held = (
        "met by both"
        if len(met) == 2
        else "met by neither"
        if not met
        else f"met by the {'decoded' if met == ['complex'] else 'calibrated'} one only"
    )
    gr, hr = vel["complex"]["gamma_range_deg"], vel["complex"]["altitude_range_m"]
    inside = (
        max(map(abs, gr)) <= VELOCITY["gamma_band_deg"]
        and max(map(abs, hr)) < VELOCITY["altitude_band_m"]
    )
    return (
        "* **Velocity step.** Complex engine at full throttle for "
        f"{full['complex']:.2f} s decoded, {full['complex_calibrated']:.2f} s calibrated "
        f"(paper: more than {PAPER_FULL_THROTTLE_S:g} s, {held}); flight-path angle "
        f"{gr[0]:+.2f} … {gr[1]:+.2f} deg and altitude {hr[0]:+.2f} … {hr[1]:+.2f} m, decoded "
        f"({'inside' if inside else 'not inside'} the paper's axes of "
        f"±{VELOCITY['gamma_band_deg']:g} deg and {VELOCITY['altitude_band_m']:g} m)."
    )


def _experiment1(m: dict) -> str:
    readings = m["velocity_readings"]
    error = _engine(m, "velocity", "simple")["final_speed_error_percent"]
    best = min(
        readings, key=lambda k: abs(readings[k]["final_speed_error_percent"] - SIMPLE_ERROR_PERCENT)
    )
    close = [
        k
        for k, r in readings.items()
        if abs(r["final_speed_error_percent"] - SIMPLE_ERROR_PERCENT) <= READING_MATCH_POINTS
    ]
    verdict = "Agrees" if abs(error - SIMPLE_ERROR_PERCENT) <= READING_MATCH_POINTS else "Differs"
    return (
        f"* **{verdict}: experiment 1, simple engine.** The paper says the simple model does "
        f"not attain the speed ({SIMPLE_ERROR_PERCENT:g} percent error). Here its final error "
        f"is {error:.1f} percent of the step; of the readings tried, '{best}' comes closest "
        f"({readings[best]['final_speed_error_percent']:.1f} percent). "
        + (
            f"Within {READING_MATCH_POINTS:g} points of {SIMPLE_ERROR_PERCENT:g} percent: "
            f"{', '.join(close)}"
            if close
            else (
                f"None is within {READING_MATCH_POINTS:g} points of "
                f"{SIMPLE_ERROR_PERCENT:g} percent"
            )
        )
        + " (section *Experiment 1 with the simple engine*)."
    )


def _departures(rows: list[Row]) -> list[str]:
    found = [(row, d) for row in rows for d in row.departures()]
    rule = (
        f"the other sign, a factor of {ORDER_OF_MAGNITUDE:g} or more, or a bound the paper "
        "gives not met"
    )
    if not found:
        return [
            f"* **Every row of Table C** has the paper's sign and order of magnitude and meets "
            f"its bounds ({rule} would count as a difference)."
        ]
    L = [f"* **Differs from the paper in Table C** ({rule}):"]
    for row in dict.fromkeys(row for row, _ in found):
        ds = row.departures()
        values = ", ".join(
            f"{label} {format(value, row.fmt)}"
            if row.calibrated is not None
            else format(value, row.fmt)
            for label, value, _ in ds
        )
        why = "; ".join(dict.fromkeys(w for _, _, w in ds))
        L.append(
            f"    * {row.quantity}: paper {row.paper_text} {row.unit}, here {values} ({why})"
            + (f"; {row.context}" if row.context else "")
            + "."
        )
    return L


def summary(m: dict) -> list[str]:
    """What agrees, what differs, why: each sentence chosen by the numbers it states."""
    g = m["designs"]["complex"]["gamma_loop_margins"]
    return [
        "## What agrees, what differs, and why",
        "",
        _central_finding(m),
        _trim(m),
        _throttle_differences(m),
        f"* **Margins.** Flight-path loop {g['gain_margin_dB']:.1f} dB / "
        f"{g['phase_margin_deg']:.1f} deg (paper {PAPER_GM:g} dB / {PAPER_PM:g} deg), as "
        f"constraints of the tuning ({docs_link('design.md')}).",
        _velocity_step(m),
        _experiment1(m),
        *_departures(paper_rows(m)),
        "* **Why the closed-loop curves can differ.** Eq. 38 is only partly legible and the "
        "paper gives neither the LQR weights, the actuator models nor the tuning criteria: "
        "the gains here come from this project's constrained optimization, so the curves "
        "compare in shape and size, not digit for digit.",
        "",
    ]


def readings_verdict(m: dict) -> str:
    """The sentence under Table H: which readings of experiment 1 come near the paper's 32."""
    errors = {
        r.key: m["velocity_readings"][r.key]["final_speed_error_percent"] for r in ex.READINGS
    }
    close = [k for k, v in errors.items() if abs(v - SIMPLE_ERROR_PERCENT) <= READING_MATCH_POINTS]
    if close:
        return (
            f"Within {READING_MATCH_POINTS:g} points of the paper's {SIMPLE_ERROR_PERCENT:g} "
            f"percent: {', '.join(close)}."
        )
    t4 = m["table4"]
    more_power = t4["simple"]["power_available_W"] > t4["complex"]["power_available_W"]
    reached = all(abs(v) <= REACHED_PERCENT for v in errors.values())
    return (
        f"None of them leaves a {SIMPLE_ERROR_PERCENT:g} percent error (the largest is "
        f"{max(errors.values()):.1f} percent)"
        + (", with more power available than the complex engine (Table A)" if more_power else "")
        + (
            f": the simple engine reaches the commanded speed, to {REACHED_PERCENT:g} percent "
            "of the step, in every reading"
            if reached
            else ""
        )
        + ", so the paper's number is not reproduced by any single change tried here "
        f"({docs_link('validation.md')} section 3.6). The default stays Eq. 24 with the "
        "current airspeed; the Table 3 reading is the EngineSimple parameter "
        "`thrust_speed_mps`."
    )
