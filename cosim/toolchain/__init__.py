"""cosim.toolchain: Modelica -> FMI Co-Simulation FMU (rumoca front end, CasADi numerics, generated
C on a generic runtime, gcc); `builder` builds on demand and knows where models and FMUs live."""
