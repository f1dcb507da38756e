"""Cruise autopilot design (paper section IV, Fig. 1, Eqs 32-38).

1. trim and linearize the aircraft (any engine: a model by name or an FMU);
2. longitudinal model in measured coordinates y = [V, alpha, q, theta];
3. stability augmentation by LQR: Q = H^T H over the tracked outputs
   (V, gamma = theta - alpha, each weighted), R = I (Eqs 32-37); u = v - K y;
4. outer loops of Fig. 1 with the Eq. 38 structure:
   Tf_gamma = k_g (s^2 + b1 s + b0) / (s (s + p_g))   (PI lead-lag, elevator)
   Tf_V     = k_V (s + z_V) / (s + p_V)                (lead-lag, throttle);
5. tuning of (k_g, k_V, LQR weights) by constrained optimization (scipy
   COBYLA, the paper used fmincon) on the closed-loop step responses of the
   linear model with actuators: overshoot, settling time, actuator use, and
   stability margins;
6. report gain and phase margins of both loops and the closed-loop poles.

The closed loop is built from the same law as the Autopilot FMU
(``components.autopilot``), with the FMU's actuator time constants.

One module per job:

* ``tuning``: the tuned knobs (``Tuning``), the measured-coordinate model, the LQR gains
  and the Autopilot FMU's parameters that follow (steps 2-4);
* ``loop``: the linear closed loop of Fig. 1 and what is measured on it: poles, unit
  steps, loop-at-a-time margins, the velocity step with the throttle limit (step 6);
* ``optimizer``: the criteria, the constraints and ``design()`` (steps 1 and 5);
* ``design_file``: a design as the Autopilot FMU's parameter file and back
  (``write_design``, ``read_design_record``), and whether a design made again is the shipped
  one to the optimizer's resolution (``compare_designs``).
"""
