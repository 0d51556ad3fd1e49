within;
package VCOCosim "Structures, proof-mass actuator and test rigs for VCO-based model-free active vibration control"
  annotation(Documentation(info="<html>
<p>Modelica library of <code>vco-cosim</code>: the controlled objects, the electromagnetic
proof-mass actuator and complete rigs of the thesis on model-free active vibration control
with a virtual controlled object (VCO-MFC).</p>
<p>All models are causal blocks with plain <code>input Real</code>/<code>output Real</code>
ports declared in <a href=\"modelica://VCOCosim.Interfaces\">Interfaces</a>: a structure takes
forces and returns the motion of its damping point, the actuator takes the host motion and
returns its force. Only smooth ODEs are used (no events), which keeps the models loadable by
pymoca 0.12 and by OpenModelica.</p>
<p>pymoca 0.12 restrictions honoured here: no short connector classes, no reductions
(<code>sum</code>), no vector products, no division operator (written as <code>y*x^(-1)</code>),
no references to package-level constants (each class declares its own <code>pi</code>).</p>
</html>"));
end VCOCosim;
