model MotorDrive
  "Cable drive of one muscle: DC motor, gearbox and cable drum, with a saturated PD position controller on the cable take-up and a servo amplifier that limits the current (peak and continuous)"
  // i(nominal = 10): in the drive the current's scale is the amplifier's, ~10 A (30 A peak), so
  // its absolute tolerance is atol * 10 A; at DCMotor's own 1 A the current decided nearly every
  // substep on the walk, for errors far below the other outputs' (README, solver tolerances).
  DCMotor motor(phi(fixed = false), i(nominal = 10)) "Motor plant (paper eqs. 16-17) and winding temperature";
  parameter Real ratio(unit = "1", min = 1, max = 1000) = 26 "Gear reduction (Maxon GP 42 C, 26:1); ideal, lossless";
  parameter Real r_drum(unit = "m", min = 1e-4, max = 0.1) = 0.01 "Cable drum radius at the gear output";
  parameter Real Kp(unit = "V/m", min = 0, max = 1e7) = 5e4 "Proportional gain (paper's 50, read as V/mm)";
  parameter Real Kd(unit = "V.s/m", min = 0, max = 1e5) = 1e3 "Derivative gain (paper's 1, read as V/(mm/s))";
  parameter Real V_max(unit = "V", min = 0, max = 1000) = 24 "Supply voltage: the applied voltage saturates at +-V_max";
  parameter Real I_peak(unit = "A", min = 1e-3, max = 1000) = 30 "Amplifier peak current limit (maxon ESCON 70/10, 422969: 30 A for < 4 s)";
  parameter Real I_cont(unit = "A", min = 1e-3, max = 1000) = 5.77 "Continuous current limit: the RE 40's nominal current (the ESCON 70/10 gives 10 A; set to the motor's rating)";
  parameter Real t_peak(unit = "s", min = 1e-3, max = 1e5) = 4 "Time at I_peak from rest until the limit falls to I_cont (i^2 t budget (I_peak^2 - I_cont^2) t_peak; ESCON 70/10: 4 s)";
  parameter Real K_current(unit = "V/A", min = 0, max = 1000) = 1.35 "Current limiter gain: at the limit the current settles with time constant L / (R + K_current) = 50 us";
  parameter Real x_start(unit = "m", min = -1000, max = 1000) = 0 "Cable take-up at t = 0 (sets the motor angle through an initial equation)";
  input Real x_ref(unit = "m") "Cable take-up reference";
  input Real v_ref(unit = "m/s") "Cable take-up velocity reference (feed-forward of the D term)";
  input Real f_load(unit = "N") "Cable tension pulling the drum back (the muscle force)";
  output Real x(unit = "m") "Cable take-up (drum angle times radius)";
  output Real v(unit = "m/s") "Cable take-up velocity";
  output Real i(unit = "A") "Armature current";
  output Real V(unit = "V") "Applied armature voltage";
  output Real w(unit = "rad/s") "Rotor speed";
  output Real V_demand(unit = "V") "Position controller voltage before the supply and current limits";
  output Real I_limit(unit = "A") "Present current limit: I_peak, falling to I_cont when the i^2 t budget is spent";
  output Real voltage_saturated(unit = "1") "1 when the supply voltage limits the applied voltage, else 0";
  output Real current_limited(unit = "1") "1 when the current limiter lowers the applied voltage, else 0";
  output Real T_winding(unit = "K") "Winding temperature";
  output Real T_housing(unit = "K") "Motor housing temperature";
  Real overload(unit = "A2.s", start = 0, fixed = true, nominal = 100) "Spent i^2 t budget: integral of i^2 - I_cont^2 (refills below I_cont, never below 0)";
  Real V_supply(unit = "V") "Demand clipped to the supply";
  Real V_high(unit = "V") "Highest voltage the current limiter allows";
  Real V_low(unit = "V") "Lowest voltage the current limiter allows";
initial equation
  motor.phi = x_start * ratio / r_drum;
equation
  x = r_drum * motor.phi / ratio;
  v = r_drum * motor.w / ratio;
  V_demand = Kp * (x_ref - x) + Kd * (v_ref - v);
  V_supply = min(max(V_demand, -V_max), V_max);
  // i^2 t limit: the full peak until the budget is spent, then down to I_cont over its last 1 %.
  der(overload) = if overload > 0 or motor.i ^ 2 > I_cont ^ 2 then motor.i ^ 2 - I_cont ^ 2 else 0;
  I_limit = I_cont + (I_peak - I_cont) * min(max((1 - overload / max((I_peak ^ 2 - I_cont ^ 2) * t_peak, 1e-12)) / 0.01, 0), 1);
  // Current limiter: the voltage band that gives L di/dt = K_current (+-I_limit - i) at the
  // limit, so the current approaches +-I_limit from inside without overshoot.
  V_high = motor.R * I_limit + motor.Ke * motor.w + K_current * (I_limit - motor.i);
  V_low = -motor.R * I_limit + motor.Ke * motor.w - K_current * (I_limit + motor.i);
  V = min(max(min(max(V_supply, V_low), V_high), -V_max), V_max);
  voltage_saturated = if (V_demand > V_max and V_high >= V_max) or (V_demand < -V_max and V_low <= -V_max) then 1 else 0;
  current_limited = if V_supply > V_high or V_supply < V_low then 1 else 0;
  motor.V = V;
  motor.tau_load = f_load * r_drum / ratio;
  i = motor.i;
  w = motor.w;
  T_winding = motor.T_winding;
  T_housing = motor.T_housing;
  // No experiment(Tolerance) of its own: the toolchain's 1e-6, as for every model. On the biped
  // walk's inputs the drives' current transients (the limiter's min/max, taken without event
  // location) need it: at 1e-5 two of the 18 drives exceed 1e-4 of an output's range
  // (benchmarks/bench_toolchain.py --every-component, README "Modelica-to-FMU pipeline").
end MotorDrive;
