within;
package TestLib "Small models for the FMU builder's tests"
  package Interfaces
    partial block StructurePorts
      input Real F_actuator(unit = "N") "Actuator force at the damping point";
      input Real F_disturbance(unit = "N") "Disturbance force";
      output Real x(unit = "m") "Displacement of the damping point";
      output Real v(unit = "m/s") "Velocity of the damping point";
      output Real a(unit = "m/s2") "Acceleration of the damping point";
    end StructurePorts;
    partial block ActuatorPorts
      input Real u(unit = "N") "Coil force command";
      input Real x_host(unit = "m") "Host displacement";
      input Real v_host(unit = "m/s") "Host velocity";
      output Real F(unit = "N") "Force on the host";
    end ActuatorPorts;
  end Interfaces;

  model SDOF "Single-degree-of-freedom structure"
    extends Interfaces.StructurePorts;
    parameter Real m(unit = "kg") = 1.2 "Mass";
    parameter Real k(unit = "N/m") = 1e6 "Stiffness";
    parameter Real c(unit = "N.s/m") = 10.95 "Damping";
    Real q(start = 0, nominal = 1e-4) "Displacement state";
    Real qd(start = 0, nominal = 1e-2) "Velocity state";
  equation
    der(q) = qd;
    m * der(qd) = -k * q - c * qd + F_actuator + F_disturbance;
    x = q;
    v = qd;
    a = der(qd);
  end SDOF;

  model Actuator "Proof-mass actuator"
    extends Interfaces.ActuatorPorts;
    parameter Real m0(unit = "kg") = 0.1 "Proof mass";
    parameter Real k0(unit = "N/m") = 1e3 "Suspension stiffness";
    parameter Real c0(unit = "N.s/m") = 1 "Suspension damping";
    Real x0(start = 0, nominal = 1e-4) "Proof-mass displacement";
    Real v0(start = 0, nominal = 1e-2) "Proof-mass velocity";
  equation
    der(x0) = v0;
    m0 * der(v0) = -k0 * (x0 - x_host) - c0 * (v0 - v_host) + u;
    F = k0 * (x0 - x_host) + c0 * (v0 - v_host) - u;
  end Actuator;

  model Chain "N-mass chain with arrays, for loops and a structural size parameter"
    extends Interfaces.StructurePorts;
    parameter Integer n = 3 "Number of masses";
    parameter Real m[n] = {1.0, 0.5, 0.25} "Masses";
    parameter Real k = 1e4 "Spring stiffness";
    parameter Real c = 2 "Damper";
    Real q[n](each nominal = 1e-4);
    Real qd[n](each nominal = 1e-2);
    Real f[n] "Spring forces";
  equation
    for i in 1:n loop
      der(q[i]) = qd[i];
    end for;
    f[1] = -k * q[1] - c * qd[1] + k * (q[2] - q[1]);
    for i in 2:n-1 loop
      f[i] = -k * (q[i] - q[i-1]) + k * (q[i+1] - q[i]);
    end for;
    f[n] = -k * (q[n] - q[n-1]) - c * qd[n];
    m[1] * der(qd[1]) = f[1] + F_disturbance;
    for i in 2:n-1 loop
      m[i] * der(qd[i]) = f[i];
    end for;
    m[n] * der(qd[n]) = f[n] + F_actuator;
    x = q[n];
    v = qd[n];
    a = der(qd[n]);
  end Chain;
  model Features "Calculated parameters, parameter starts, a linear algebraic loop"
    parameter Real m(unit = "kg") = 2 "Mass";
    parameter Real k(unit = "N/m") = 800 "Stiffness";
    parameter Real wn = sqrt(k / m) "Natural frequency (a calculated parameter)";
    parameter Real x_init(unit = "m") = 0.01 "Initial displacement";
    parameter Boolean use_damping = true "Structural switch";
    parameter Integer n = 2 "Structural size";
    parameter Real g[n] = {1, 2} "Gains";
    constant Real half = 0.5;
    input Real u(start = 0) "Force";
    output Real y1 "Loop output 1";
    output Real y2 "Loop output 2";
    output Real y3 "Rectified input (noEvent if-expression)";
    Real x(start = x_init, nominal = 0.01) "Displacement";
    Real v(start = 0) "Velocity";
  equation
    der(x) = v;
    der(v) = -wn ^ 2 * x - (if use_damping then 0.1 else 0) * v + u / m;
    y1 + half * y2 = g[1] * x;
    half * y1 - y2 = g[2] * u;
    y3 = noEvent(if u > 0 then u else 0);
  end Features;
end TestLib;
