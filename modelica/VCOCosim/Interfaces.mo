within VCOCosim;
package Interfaces "Port sets of the three roles: structure, actuator, rig"
  partial block StructurePorts "Ports of a structure: forces in, motion of the damping point out"
    input Real F_actuator(unit="N") "Actuator force on the damping point (from the actuator's F)";
    input Real F_disturbance(unit="N") "Disturbance (shaker) force at the excitation point A";
    output Real x(unit="m") "Displacement of the damping point B = C";
    output Real v(unit="m/s") "Velocity of the damping point";
    output Real a(unit="m/s2") "Acceleration of the damping point (direct feedthrough from the forces)";
    annotation(Documentation(info="<html>
<p>Structure role. The actuator force <code>F_actuator</code> is added to the equation of
motion at the damping point B; <code>F_disturbance</code> acts at the excitation point A.
<code>x</code> and <code>v</code> are functions of the states only (no feedthrough);
<code>a</code> depends directly on both forces.</p>
</html>"));
  end StructurePorts;

  partial block ActuatorPorts "Ports of an actuator: coil command and host motion in, force on the host out"
    input Real u(unit="N") "Coil force command (control input)";
    input Real x_host(unit="m") "Displacement of the host (damping point) x1";
    input Real v_host(unit="m/s") "Velocity of the host (damping point) v1";
    output Real F(unit="N") "Force applied by the actuator on the host";
    annotation(Documentation(info="<html>
<p>Actuator role, sign convention of Fig. 2.3:
<code>F = k0 (x0 - x_host) + c0 (v0 - v_host) - u</code>.</p>
</html>"));
  end ActuatorPorts;

  partial block RigPorts "Ports of a rig: command and disturbance in, damping-point motion out"
    input Real u(unit="N") "Coil force command of the actuator";
    input Real F_disturbance(unit="N") "Disturbance (shaker) force at the excitation point A";
    output Real x(unit="m") "Displacement of the damping point";
    output Real v(unit="m/s") "Velocity of the damping point";
    output Real a(unit="m/s2") "Acceleration of the damping point (the measured output)";
    annotation(Documentation(info="<html>
<p>Rig role: a structure and the proof-mass actuator coupled in one model, the monolithic
reference for the structure + actuator co-simulation.</p>
</html>"));
  end RigPorts;
  annotation(Documentation(info="<html>
<p>Partial blocks declaring the port variables of each role. Port names are a contract of
the project (docs/architecture.md): every model of a role uses exactly these names.</p>
</html>"));
end Interfaces;
