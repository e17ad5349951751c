model PrescribedMotion
  "Benchmark stand-in for the leg: the motor reference and the joint-side motion of one muscle as sinusoids of time, with the amplitudes of a walking gait"
  parameter Real f_gait(unit = "Hz", min = 0, max = 10) = 1 "Gait (stride) frequency";
  parameter Real phase(unit = "rad", min = -10, max = 10) = 0 "Phase of this muscle in the stride";
  parameter Real x_joint_amp(unit = "m", min = 0, max = 1) = 0.03 "Joint-side displacement amplitude (moment arm times joint swing)";
  parameter Real f_mean(unit = "N", min = 0, max = 1e4) = 250 "Mean of the muscle force reference";
  parameter Real f_amp(unit = "N", min = 0, max = 1e4) = 100 "Amplitude of the muscle force reference";
  parameter Real lag(unit = "rad", min = -10, max = 10) = 2 "Phase of the force reference after the joint motion";
  parameter Real K(unit = "N/m", min = 1, max = 1e6) = 3000 "Muscle spring stiffness that turns the force reference into cable stretch";
  output Real x_ref(unit = "m") "Cable take-up reference: joint-side position plus the stretch f_ref / K";
  output Real v_ref(unit = "m/s") "Cable take-up velocity reference, d x_ref / dt";
  output Real x_joint(unit = "m") "Joint-side displacement";
  output Real v_joint(unit = "m/s") "Joint-side velocity";
  output Real f_ref(unit = "N") "Muscle force reference";
  Real tau(unit = "s", start = 0, fixed = true) "Clock state, tau = time (cosim's compiler has no 'time')";
equation
  der(tau) = 1;
  x_joint = x_joint_amp * sin(6.283185307179586 * f_gait * tau + phase) - f_mean / K;
  v_joint = 6.283185307179586 * f_gait * x_joint_amp * cos(6.283185307179586 * f_gait * tau + phase);
  f_ref = f_mean + f_amp * sin(6.283185307179586 * f_gait * tau + phase + lag);
  x_ref = x_joint + f_ref / K;
  v_ref = v_joint + 6.283185307179586 * f_gait * f_amp * cos(6.283185307179586 * f_gait * tau + phase + lag) / K;
end PrescribedMotion;
