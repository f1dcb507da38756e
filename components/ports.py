"""The port contracts of the engine, airframe and autopilot FMUs, written once.

Each entry is ``(name, description)``; the unit is the name's suffix (``_mps`` m/s,
``_rad``, ``_radps`` rad/s, ``_m``, ``_N``, ``_W``, ``_norm`` dimensionless). The
slaves register these ports, and the tool (trim, the engine-FMU adapter, the
design, scenarios) imports the names from here.
"""

from __future__ import annotations

#: the operating point the FMUs' start values describe and the paper's study flies from:
#: cruise at 54 m/s true airspeed, 2438 m (8000 ft) ISA (paper Table 4)
CRUISE_AIRSPEED_MPS = 54.0
CRUISE_ALTITUDE_M = 2438.0

# ----------------------------------------------------------------------------- engine
ENGINE_INPUTS = (
    ("throttle_norm", "Throttle command, 0..1 (saturates outside)"),
    ("airspeed_mps", "True airspeed"),
    ("altitude_m", "Altitude above sea level (ISA)"),
)
ENGINE_OUTPUTS = (
    ("thrust_N", "Propeller thrust along the thrust line"),
    ("power_available_W", "Power available at the current throttle"),
    ("propeller_efficiency_norm", "Propeller efficiency"),
    ("throttle_position_norm", "Throttle actuator position"),
)
#: the engine's throttle actuator start position (a parameter an engine FMU may have)
ENGINE_THROTTLE_START = "throttle_start_norm"
#: what any engine FMU must have to be trimmed, designed with or swapped in
ENGINE_REQUIRED = ("throttle_norm", "airspeed_mps", "altitude_m", "thrust_N")

# ----------------------------------------------------------------------------- airframe
SURFACES = ("elevator", "aileron", "rudder")
AIRFRAME_INPUTS = (("thrust_N", "Propeller thrust along the thrust line"),) + tuple(
    (f"{s}_cmd_rad", f"{s.capitalize()} command to its actuator") for s in SURFACES
)
AIRFRAME_OUTPUTS = (
    ("airspeed_mps", "True airspeed"),
    ("alpha_rad", "Angle of attack"),
    ("beta_rad", "Sideslip angle"),
    ("p_radps", "Roll rate"),
    ("q_radps", "Pitch rate"),
    ("r_radps", "Yaw rate"),
    ("phi_rad", "Bank angle"),
    ("theta_rad", "Pitch angle"),
    ("psi_rad", "Heading"),
    ("flight_path_rad", "Flight-path angle gamma"),
    ("altitude_m", "Altitude"),
    ("north_m", "North position"),
    ("east_m", "East position"),
    ("load_factor_x", "Body x load factor (specific force / g)"),
    ("load_factor_y", "Body y load factor (specific force / g)"),
    ("load_factor_z", "Body z load factor (specific force / g, -1 in level flight)"),
    ("elevator_rad", "Elevator position"),
    ("aileron_rad", "Aileron position"),
    ("rudder_rad", "Rudder position"),
)
#: the airframe start-state parameters the trim writes
AIRFRAME_TRIM_VARIABLES = (
    "airspeed_start_mps",
    "alpha_start_rad",
    "theta_start_rad",
    "altitude_start_m",
    "elevator_start_rad",
)

# ----------------------------------------------------------------------------- autopilot
AUTOPILOT_MEASURED = (
    ("airspeed_mps", "Measured true airspeed"),
    ("alpha_rad", "Measured angle of attack"),
    ("beta_rad", "Measured sideslip"),
    ("p_radps", "Measured roll rate"),
    ("q_radps", "Measured pitch rate"),
    ("r_radps", "Measured yaw rate"),
    ("phi_rad", "Measured bank angle"),
    ("theta_rad", "Measured pitch angle"),
    ("flight_path_rad", "Measured flight-path angle"),
)
AUTOPILOT_REFERENCES = (
    ("airspeed_ref_mps", "Airspeed reference"),
    ("flight_path_ref_rad", "Flight-path angle reference"),
)
AUTOPILOT_OUTPUTS = (
    ("elevator_cmd_rad", "Elevator command, limited to elevator_cmd_min..max_rad"),
    ("throttle_cmd_norm", "Throttle command, limited to throttle_cmd_min..max_norm"),
    ("aileron_cmd_rad", "Aileron command"),
    ("rudder_cmd_rad", "Rudder command"),
)


def names(ports) -> tuple[str, ...]:
    return tuple(name for name, _ in ports)


# ----------------------------------------------------------------------------- terminals
# Each FMU's ports grouped into terminals (FMI 3.0 terminalsAndIcons.xml): (name,
# description, port names). Members are matched by name (matchingRule "bus"): a host that
# draws blocks wires the engine's propulsion to the airframe's controls by thrust_N.
ENGINE_TERMINALS = (
    ("throttle_command", "The throttle command", ("throttle_norm",)),
    (
        "flight_condition",
        "Where the engine flies: true airspeed and altitude",
        ("airspeed_mps", "altitude_m"),
    ),
    ("propulsion", "What the engine delivers", names(ENGINE_OUTPUTS)),
)
AIRFRAME_TERMINALS = (
    ("controls", "Thrust and the surface commands", names(AIRFRAME_INPUTS)),
    (
        "state",
        "Air data, attitude, position, load factors and surface positions",
        names(AIRFRAME_OUTPUTS),
    ),
)
AUTOPILOT_TERMINALS = (
    ("measurements", "The airframe's measured outputs", names(AUTOPILOT_MEASURED)),
    ("references", "The airspeed and flight-path angle references", names(AUTOPILOT_REFERENCES)),
    ("commands", "The actuator commands", names(AUTOPILOT_OUTPUTS)),
)
