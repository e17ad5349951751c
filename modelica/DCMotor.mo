model DCMotor
  "Permanent-magnet DC motor: armature circuit and rotor (paper eqs. 16-17) and a two-node thermal model of the winding. Defaults: Maxon RE 40 (148867), 24 V, 150 W"
  parameter Real J(unit = "kg.m2", min = 1e-9, max = 1) = 1.42e-5 "Rotor inertia J (142 g.cm2)";
  parameter Real b(unit = "N.m.s/rad", min = 0, max = 1) = 5.21e-6 "Viscous friction b (from no-load current 137 mA at 7580 rpm)";
  parameter Real Ke(unit = "V.s/rad", min = 1e-6, max = 10) = 0.0302 "Back-emf constant Ke (speed constant 317 rpm/V)";
  parameter Real Kt(unit = "N.m/A", min = 1e-6, max = 10) = 0.0302 "Torque constant Kt (30.2 mN.m/A)";
  parameter Real L(unit = "H", min = 1e-9, max = 1) = 8.23e-5 "Armature inductance L (0.0823 mH)";
  parameter Real R(unit = "Ohm", min = 1e-6, max = 1000) = 0.299 "Armature resistance R (at 25 degC; held constant, also for the heating R i^2)";
  parameter Real R_th_winding(unit = "K/W", min = 1e-3, max = 1000) = 1.93 "Thermal resistance winding-housing (catalogue)";
  parameter Real R_th_housing(unit = "K/W", min = 1e-3, max = 1000) = 4.65 "Thermal resistance housing-ambient (catalogue)";
  parameter Real tau_winding(unit = "s", min = 1e-3, max = 1e5) = 41.6 "Thermal time constant of the winding (catalogue): its heat capacity times R_th_winding";
  parameter Real tau_motor(unit = "s", min = 1e-3, max = 1e6) = 1120 "Thermal time constant of the motor (catalogue): the housing's heat capacity times R_th_housing";
  parameter Real T_ambient(unit = "K", min = 173.15, max = 473.15) = 298.15 "Ambient temperature (25 degC); winding and housing start at it";
  parameter Real T_winding_max(unit = "K", min = 273.15, max = 673.15) = 428.15 "Maximum permissible winding temperature (catalogue: 155 degC)";
  input Real V(unit = "V") "Armature voltage";
  input Real tau_load(unit = "N.m") "Load torque on the rotor, opposing positive rotation";
  // nominal: the size the solver's absolute tolerance is measured in (atol * nominal), the
  // magnitude each state has in a drive at work
  output Real phi(unit = "rad", start = 0, fixed = true, nominal = 10) "Rotor angle (nominal: a few turns, ~1 cm of cable at the 26:1 drum)";
  output Real w(unit = "rad/s", start = 0, fixed = true, nominal = 100) "Rotor speed (nominal: ~1000 rpm; no-load speed 794 rad/s)";
  output Real i(unit = "A", start = 0, fixed = true, nominal = 1) "Armature current (nominal: 1 A, the scale of a 1 V step; stall current ~80 A; MotorDrive, at ~10 A in use, sets 10 A)";
  output Real T_winding(unit = "K", start = 298.15, fixed = false, nominal = 300) "Winding temperature";
  output Real T_housing(unit = "K", start = 298.15, fixed = false, nominal = 300) "Housing (stator) temperature";
initial equation
  T_winding = T_ambient;
  T_housing = T_ambient;
equation
  der(phi) = w;
  J * der(w) + b * w = Kt * i - tau_load;
  L * der(i) + R * i = V - Ke * w;
  // Two-node thermal model: C_w dT_w/dt = R i^2 - (T_w - T_h) / R_th_winding,
  // C_h dT_h/dt = (T_w - T_h) / R_th_winding - (T_h - T_ambient) / R_th_housing, with the heat
  // capacities C_w = tau_winding / R_th_winding and C_h = tau_motor / R_th_housing.
  tau_winding * der(T_winding) = R_th_winding * R * i ^ 2 - (T_winding - T_housing);
  tau_motor * der(T_housing) = R_th_housing / R_th_winding * (T_winding - T_housing) - (T_housing - T_ambient);
end DCMotor;
