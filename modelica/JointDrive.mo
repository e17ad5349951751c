model JointDrive
  "Conventional joint actuator: the muscle drives' motor, gearbox and saturated PD position control (MotorDrive) with its gear output shaft at the joint (drum radius 1 m: the take-up x is the output angle in rad, f_load the output torque in N.m), coupled to the joint through the gearbox's torsional stiffness and damping"
  MotorDrive drive(ratio = 78, r_drum = 1, Kp = 1500, Kd = 30) "Motor, gear 78:1 (26:1 times the muscle's 30 mm pulley over the 10 mm drum: the same joint torque per amp and joint speed per motor speed as one muscle drive) and PD position control of the output angle; Kp, Kd are the muscle drive's 5e4 V/m and 1e3 V.s/m times the 30 mm pulley";
  parameter Real k_gear(unit = "N.m/rad", min = 1, max = 1e7) = 1000 "Torsional stiffness of the gearbox output (a small planetary gearhead; 400x the muscle pair's 2.6 N.m/rad joint stiffness)";
  parameter Real b_gear(unit = "N.m.s/rad", min = 0, max = 1e4) = 2 "Torsional damping of the gearbox output";
  input Real q_ref(unit = "rad") "Output angle reference";
  input Real w_ref(unit = "rad/s") "Output speed reference (feed-forward of the D term)";
  input Real q_joint(unit = "rad") "Joint angle";
  input Real w_joint(unit = "rad/s") "Joint angular velocity";
  output Real tau(unit = "N.m") "Torque on the joint (gearbox deflection times stiffness, plus damping)";
  output Real q_out(unit = "rad") "Gear output angle";
  output Real i(unit = "A") "Armature current";
  output Real V(unit = "V") "Applied armature voltage";
  output Real V_demand(unit = "V") "Controller voltage before saturation";
  output Real I_limit(unit = "A") "Present current limit of the drive's amplifier";
  output Real voltage_saturated(unit = "1") "1 when the supply voltage limits the applied voltage, else 0";
  output Real current_limited(unit = "1") "1 when the amplifier's current limiter lowers the applied voltage, else 0";
  output Real T_winding(unit = "K") "Motor winding temperature";
equation
  drive.x_ref = q_ref;
  drive.v_ref = w_ref;
  tau = k_gear * (drive.x - q_joint) + b_gear * (drive.v - w_joint);
  drive.f_load = tau;
  q_out = drive.x;
  i = drive.i;
  V = drive.V;
  V_demand = drive.V_demand;
  I_limit = drive.I_limit;
  voltage_saturated = drive.voltage_saturated;
  current_limited = drive.current_limited;
  T_winding = drive.T_winding;
end JointDrive;
