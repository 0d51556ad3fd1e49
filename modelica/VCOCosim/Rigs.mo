within VCOCosim;
package Rigs "Structure + actuator + disturbance input in one model: monolithic references"
  block RigSDOF "SDOF structure (Table 3.1 / RCO) with the proof-mass actuator"
    extends VCOCosim.Interfaces.RigPorts;
    VCOCosim.Structures.SDOF s "Structure";
    VCOCosim.Actuators.ProofMassActuator act "Proof-mass actuator at the damping point";
  equation
    act.u = u;
    act.x_host = s.x;
    act.v_host = s.v;
    s.F_actuator = act.F;
    s.F_disturbance = F_disturbance;
    x = s.x;
    v = s.v;
    a = s.a;
    annotation(Documentation(info="<html>
<p>Monolithic reference for the co-simulation of
<a href=\"modelica://VCOCosim.Structures.SDOF\">Structures.SDOF</a> and
<a href=\"modelica://VCOCosim.Actuators.ProofMassActuator\">Actuators.ProofMassActuator</a>:
the actuator's host motion is the structure's damping-point motion and its force
<code>F</code> is the structure's <code>F_actuator</code>; the disturbance enters the structure.
Parameters are those of the components (<code>s.*</code>, <code>act.*</code>).</p>
</html>"));
  end RigSDOF;

  block RigTwoDOFChain "2-DOF chain Structure#5 with the proof-mass actuator on m1"
    extends VCOCosim.Interfaces.RigPorts;
    VCOCosim.Structures.TwoDOFChain s "Structure";
    VCOCosim.Actuators.ProofMassActuator act "Proof-mass actuator at the damping point";
  equation
    act.u = u;
    act.x_host = s.x;
    act.v_host = s.v;
    s.F_actuator = act.F;
    s.F_disturbance = F_disturbance;
    x = s.x;
    v = s.v;
    a = s.a;
    annotation(Documentation(info="<html>
<p>Monolithic reference for the co-simulation of
<a href=\"modelica://VCOCosim.Structures.TwoDOFChain\">Structures.TwoDOFChain</a> and
<a href=\"modelica://VCOCosim.Actuators.ProofMassActuator\">Actuators.ProofMassActuator</a>:
the actuator's host motion is the structure's damping-point motion and its force
<code>F</code> is the structure's <code>F_actuator</code>; the disturbance enters the structure.
Parameters are those of the components (<code>s.*</code>, <code>act.*</code>).</p>
</html>"));
  end RigTwoDOFChain;

  block RigTwoDOFTimeVaryingMass "Time-varying 2-DOF object (Table 3.5) with the proof-mass actuator on m1"
    extends VCOCosim.Interfaces.RigPorts;
    VCOCosim.Structures.TwoDOFTimeVaryingMass s "Structure";
    VCOCosim.Actuators.ProofMassActuator act "Proof-mass actuator at the damping point";
  equation
    act.u = u;
    act.x_host = s.x;
    act.v_host = s.v;
    s.F_actuator = act.F;
    s.F_disturbance = F_disturbance;
    x = s.x;
    v = s.v;
    a = s.a;
    annotation(Documentation(info="<html>
<p>Monolithic reference for the co-simulation of
<a href=\"modelica://VCOCosim.Structures.TwoDOFTimeVaryingMass\">Structures.TwoDOFTimeVaryingMass</a> and
<a href=\"modelica://VCOCosim.Actuators.ProofMassActuator\">Actuators.ProofMassActuator</a>:
the actuator's host motion is the structure's damping-point motion and its force
<code>F</code> is the structure's <code>F_actuator</code>; the disturbance enters the structure.
Parameters are those of the components (<code>s.*</code>, <code>act.*</code>).</p>
</html>"));
  end RigTwoDOFTimeVaryingMass;

  block RigPlate1 "Cantilever plate Structure#1 with the proof-mass actuator at B"
    extends VCOCosim.Interfaces.RigPorts;
    VCOCosim.Structures.Plate1 s "Structure";
    VCOCosim.Actuators.ProofMassActuator act "Proof-mass actuator at the damping point";
  equation
    act.u = u;
    act.x_host = s.x;
    act.v_host = s.v;
    s.F_actuator = act.F;
    s.F_disturbance = F_disturbance;
    x = s.x;
    v = s.v;
    a = s.a;
    annotation(Documentation(info="<html>
<p>Monolithic reference for the co-simulation of
<a href=\"modelica://VCOCosim.Structures.Plate1\">Structures.Plate1</a> and
<a href=\"modelica://VCOCosim.Actuators.ProofMassActuator\">Actuators.ProofMassActuator</a>:
the actuator's host motion is the structure's damping-point motion and its force
<code>F</code> is the structure's <code>F_actuator</code>; the disturbance enters the structure.
Parameters are those of the components (<code>s.*</code>, <code>act.*</code>).</p>
</html>"));
  end RigPlate1;

  annotation(Documentation(info="<html>
<p>Rigs (rig role): structure and actuator coupled by equations in one model, the reference
for the explicit structure-actuator co-simulation.</p>
</html>"));
end Rigs;
