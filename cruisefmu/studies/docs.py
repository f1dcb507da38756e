"""The docs' generated sections of the studies, written by one command:

    python -m cruisefmu.studies.docs [OUT/metrics.json]

rewrites the section ``designs`` of docs/design.md from the shipped designs
(scenarios/designs) and, given the metrics.json of a ``cruisefmu paper`` run, the section
``paper-numbers`` of docs/validation.md. tests/test_design.py and tests/test_paper.py check
that the docs carry what these functions give.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

from ..provenance import REPOSITORY_ROOT
from . import experiments as ex
from .design.design_file import SHIPPED_DESIGNS, file_name, read_design_record
from .docs_sections import write_section
from .paper.findings import difference
from .paper.markdown_report import table
from .paper_data import (
    CRUISE_AIRSPEED_MPS,
    CRUISE_ALTITUDE_M,
    DESIGNS,
    PAPER_FULL_THROTTLE_S,
    PAPER_RESULTS,
    VELOCITY_STEP_MPS,
)

DESIGN_DOC = REPOSITORY_ROOT / "docs" / "design.md"
DESIGN_SECTION = "designs"
VALIDATION_DOC = REPOSITORY_ROOT / "docs" / "validation.md"
VALIDATION_SECTION = "paper-numbers"


# ------------------------------------------------------------------ docs/design.md
CRITERIA_TEXT = {
    "min_decay_rate_per_s": ("slowest closed-loop pole, Re <=", "-{} 1/s"),
    "max_overshoot": ("overshoot of unit steps of each reference <=", "{:.0%}"),
    "max_settling_gamma_s": ("settling (2 %) of a flight-path step <=", "{} s"),
    "max_settling_speed_s": ("settling (2 %) of an airspeed step <=", "{} s"),
    "min_gain_margin_dB": ("gain margin of each loop >=", "{} dB"),
    "min_phase_margin_deg": ("phase margin of each loop >=", "{} deg"),
    "min_gamma_phase_margin_deg": ("phase margin of the flight-path loop >=", "{} deg"),
    "min_gamma_gain_margin_dB": ("gain margin of the flight-path loop >=", "{} dB"),
    "target_gamma_gain_margin_dB": ("flight-path gain margin pulled towards (cost)", "{} dB"),
    "max_elevator_per_gamma": ("peak elevator per flight-path step <=", "{} rad/rad"),
    "max_throttle_per_speed": ("peak throttle per 1 m/s airspeed step <=", "{}"),
    "velocity_step_mps": ("velocity step (linear, throttle command limited)", "+{} m/s"),
    "max_velocity_step_gamma_deg": ("  flight-path angle within", "+-{} deg"),
    "max_velocity_step_altitude_m": ("  altitude within", "+-{} m"),
    "min_velocity_step_full_throttle_s": ("  full throttle for at least", "{} s"),
}


def design_markdown(records: dict) -> str:
    """The generated section of docs/design.md: {engine: design record} -> Markdown."""
    engines = list(records)
    L = [
        "### Margins, bandwidths, steps",
        "",
        "| | " + " | ".join(f"designed with {e}" for e in engines) + " |",
        "|---|" + "---|" * len(engines),
    ]

    def row(label, fn):
        L.append(f"| {label} | " + " | ".join(fn(records[e]) for e in engines) + " |")

    pairs = (  # label, table, first key, second key, format of one pair
        (
            "flight-path loop gain / phase margin",
            "gamma_loop_margins",
            "gain_margin_dB",
            "phase_margin_deg",
            "{:.1f} dB / {:.1f} deg",
        ),
        (
            "flight-path loop gain / phase crossover",
            "gamma_loop_margins",
            "gain_crossover_radps",
            "phase_crossover_radps",
            "{:.2f} / {:.2f} rad/s",
        ),
        (
            "airspeed loop gain / phase margin",
            "speed_loop_margins",
            "gain_margin_dB",
            "phase_margin_deg",
            "{:.1f} dB / {:.1f} deg",
        ),
        (
            "bandwidth (-3 dB) gamma / V",
            "bandwidths",
            "gamma_radps",
            "speed_radps",
            "{:.2f} / {:.2f} rad/s",
        ),
        (
            "unit gamma step: overshoot (fraction), settling",
            "gamma_step",
            "overshoot",
            "settling_time_s",
            "{:.3f}, {:.2f} s",
        ),
        (
            "unit V step: overshoot (fraction), settling",
            "speed_step",
            "overshoot",
            "settling_time_s",
            "{:.3f}, {:.2f} s",
        ),
        (
            "velocity step: gamma range",
            "velocity_step",
            "gamma_min_deg",
            "gamma_max_deg",
            "{:+.3f} .. {:+.3f} deg",
        ),
        (
            "velocity step: altitude range",
            "velocity_step",
            "altitude_min_m",
            "altitude_max_m",
            "{:+.2f} .. {:+.2f} m",
        ),
    )
    for label, name, k1, k2, fmt in pairs:
        row(label, lambda r, f=fmt, t=name, a=k1, b=k2: f.format(r[t][a], r[t][b]))
    row("velocity step: full throttle", lambda r: f"{r['velocity_step']['full_throttle_s']:.2f} s")
    row(
        "velocity step: peak command before the limit",
        lambda r: f"{r['velocity_step']['peak_throttle_command_unlimited']:.2f}",
    )
    row(
        "constraints met",
        lambda r: (
            "yes"
            if r["optimizer"]["constraints_met"]
            else "no (" + ", ".join(r["optimizer"].get("unmet", [])) + ")"
        ),
    )
    row(
        "optimizer",
        lambda r: (
            f"{r['optimizer']['starts']} starts + polish, "
            f"{r['optimizer']['evaluations']} evaluations"
        ),
    )
    L += [
        "",
        "### Constraint set",
        "",
        "| constraint | " + " | ".join(f"designed with {e}" for e in engines) + " |",
        "|---|" + "---|" * len(engines),
    ]
    for key, (text, fmt) in CRITERIA_TEXT.items():
        L.append(
            f"| {text} | "
            + " | ".join(
                (fmt.format(records[e]["criteria"][key]) if records[e]["criteria"][key] else "none")
                for e in engines
            )
            + " |"
        )
    L += ["", "### Gains", ""]
    for e in engines:
        p = records[e]["parameters"]
        t = records[e]["tuning"]
        K = [
            [p[f"k_{u}_{y}"] for y in ("airspeed", "alpha", "q", "theta")]
            for u in ("elevator", "throttle")
        ]
        L += [
            f"Designed with the {e} engine: LQR weights `weight_speed` {t['weight_speed']:.4g}, "
            f"`weight_gamma` {t['weight_gamma']:.4g}; K (rows elevator, throttle; columns V, "
            f"alpha, q, theta) = [[{', '.join(f'{k:.4g}' for k in K[0])}], "
            f"[{', '.join(f'{k:.4g}' for k in K[1])}]] (the elevator's speed-error gain zeroed); "
            f"`k_elevator_speed_change` {p['k_elevator_speed_change']:.4g} rad per m/s; "
            f"Tf_gamma = {p['gamma_num_2']:.4g} (s^2 + {t['gamma_b1']:.4g} s + "
            f"{t['gamma_b0']:.4g}) "
            f"/ (s (s + {p['gamma_den_1']:g})); Tf_V = {p['speed_num_1']:.4g} (s + "
            f"{p['speed_num_0'] / p['speed_num_1']:.4g}) / (s + {p['speed_den_0']:g}).",
            "",
        ]
    L += ["### Closed-loop poles", "", "Without the Pade delay poles (below -100 1/s).", ""]
    for e in engines:
        poles = [
            f"{re:.3f}{im:+.3f}j" if abs(im) > 1e-9 else f"{re:.4f}"
            for re, im in records[e]["closed_loop_poles"]
            if re > -100 and im >= -1e-9
        ]
        L += [f"* designed with {e}: " + ", ".join(poles)]
    return "\n".join(L) + "\n"


def shipped_records(designs_dir: Path = SHIPPED_DESIGNS) -> dict:
    """{engine: design record} of the designs in a folder, the complex model's first."""
    return {e: read_design_record(Path(designs_dir) / file_name(e)) for e in DESIGNS}


# ------------------------------------------------------------------ docs/validation.md
def validation_markdown(m: dict) -> str:
    """The generated part of docs/validation.md sections 3.4-3.6, from a study's metrics."""
    cal, t4 = m["calibration"], m["table4"]
    where = f"{CRUISE_AIRSPEED_MPS:g} m/s, {CRUISE_ALTITUDE_M:g} m"
    simple_W = t4["simple"]["power_available_W"]
    L = [
        f"Calibration: `{cal['parameter']}` = {cal['value']:.6f}; trim throttle "
        f"{100 * cal['trim_throttle_norm']:.3f} % "
        f"(Table 4: {100 * cal['target_throttle_norm']:.2f} %; "
        f"decoded {t4['complex']['throttle_percent']:.2f} %). Full-throttle P_av at {where}: "
        f"simple {t4['simple']['power_available_W'] / 1e3:.3f} kW, complex decoded "
        f"{t4['complex']['power_available_W'] / 1e3:.3f} kW, calibrated "
        f"{t4['complex_calibrated']['power_available_W'] / 1e3:.3f} kW (ratios to the simple "
        f"model {t4['complex']['power_available_W'] / simple_W:.3f} and "
        f"{t4['complex_calibrated']['power_available_W'] / simple_W:.3f}).",
        "",
        "Steady throttle difference, complex minus simple engine, design made with the complex "
        "model (`cruisefmu paper`):",
        "",
    ]
    rows = []
    for exp in ex.EXPERIMENTS:
        row = [exp.key.replace("_", " "), f"{exp.paper['throttle_difference']:g}"]
        for c in ("complex", "complex_calibrated"):
            d = difference(m, exp.key, complex_key=c)
            row += [
                f"{d['steady_throttle_difference_points']:.2f}",
                f"{d['steady_throttle_difference_percent']:.1f}",
            ]
        rows.append(row)
    L += table(
        [
            "experiment",
            "paper ('percent')",
            "decoded: points",
            "decoded: percent of complex",
            "calibrated: points",
            "calibrated: percent of complex",
        ],
        rows,
    )
    vel = m["experiments"]["velocity"]["by_design"]["complex"]["engines"]
    L += [
        f"Velocity step, time at full throttle: complex decoded "
        f"{vel['complex']['time_at_full_throttle_s']:.2f} s, calibrated "
        f"{vel['complex_calibrated']['time_at_full_throttle_s']:.2f} s, simple "
        f"{vel['simple']['time_at_full_throttle_s']:.2f} s (paper: complex more than "
        f"{PAPER_FULL_THROTTLE_S:g} s).",
        "",
        "Experiment 1 with the simple engine, the readings (final speed error after 30 s, percent "
        f"of the {VELOCITY_STEP_MPS:g} m/s step; paper: "
        f"{PAPER_RESULTS['velocity']['simple_final_error_percent']:g}):",
        "",
    ]
    L += table(
        ["reading", "final error m/s", "percent of the step"],
        [
            [
                r.title,
                f"{m['velocity_readings'][r.key]['final_speed_error_mps']:.3f}",
                f"{m['velocity_readings'][r.key]['final_speed_error_percent']:.1f}",
            ]
            for r in ex.READINGS
        ],
    )
    return "\n".join(L)


def update(metrics_path: Path | str | None = None) -> list[Path]:
    """Rewrite the design section (and, given a study's metrics, the validation section);
    returns the docs that changed."""
    changed = []
    if write_section(DESIGN_DOC, DESIGN_SECTION, design_markdown(shipped_records())):
        changed.append(DESIGN_DOC)
    if metrics_path is not None:
        metrics = json.loads(Path(metrics_path).read_text(encoding="utf-8"))
        if write_section(VALIDATION_DOC, VALIDATION_SECTION, validation_markdown(metrics)):
            changed.append(VALIDATION_DOC)
    return changed


def main(argv: list[str]) -> int:
    if len(argv) > 1 or (argv and argv[0].startswith("-")):
        print("usage: python -m cruisefmu.studies.docs [OUT/metrics.json]", file=sys.stderr)
        return 2
    changed = update(argv[0] if argv else None)
    print(
        "updated: " + ", ".join(str(p.relative_to(REPOSITORY_ROOT)) for p in changed)
        if changed
        else "the docs were up to date"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
