within VCOCosim;
package Actuators "Actuator models"
  block ProofMassActuator "Electromagnetic proof-mass actuator as an SDOF system (Table 2.1)"
    extends VCOCosim.Interfaces.ActuatorPorts;
    parameter Real m0(unit="kg") = 0.2031 "Proof (moving coil) mass (Table 2.1)";
    parameter Real k0(unit="N/m") = 3518 "Suspension stiffness (Table 2.1)";
    parameter Real c0(unit="N.s/m") = 1.186 "Suspension damping (Table 2.1)";
    Real x0(unit="m", start=0, fixed=true, nominal=1e-6) "Proof-mass displacement";
    Real v0(unit="m/s", start=0, fixed=true, nominal=1e-4) "Proof-mass velocity";
  equation
    der(x0) = v0;
    m0*der(v0) = -k0*(x0 - x_host) - c0*(v0 - v_host) + u;
    F = k0*(x0 - x_host) + c0*(v0 - v_host) - u;
    annotation(Documentation(info="<html>
<p>Assumption (A1) of Section 2.2.1: the actuator is an SDOF system of proof mass
<code>m0</code> on a spring <code>k0</code> and damper <code>c0</code> mounted on the host.
The coil force <code>u</code> acts between proof mass and host:</p>
<pre>m0 der(v0) = -k0 (x0 - x_host) - c0 (v0 - v_host) + u
F          =  k0 (x0 - x_host) + c0 (v0 - v_host) - u</pre>
<p><code>F</code> is the force on the host (to be connected to the structure's
<code>F_actuator</code>). Its natural frequency sqrt(k0/m0)/(2 pi) = 20.9 Hz lies below the
50-1000 Hz controlled band (A4). <code>F</code> depends directly on <code>u</code>,
<code>x_host</code> and <code>v_host</code>; the structure's <code>x</code>, <code>v</code> have no
feedthrough, so the coupling has no algebraic loop.</p>
</html>"));
  end ProofMassActuator;
  annotation(Documentation(info="<html><p>Actuators (actuator role).</p></html>"));
end Actuators;
