within VCOCosim;
package Structures "Controlled objects (structure role)"
  block SDOF "Single-degree-of-freedom structure (Table 3.1 = RCO of Table 4.1; S1 of Table 5.2 as a preset)"
    extends VCOCosim.Interfaces.StructurePorts(
      x(start=0, fixed=true, nominal=1e-6),
      v(start=0, fixed=true, nominal=1e-4));
    parameter Real m(unit="kg") = 1.2 "Mass m1 (Table 3.1)";
    parameter Real k(unit="N/m") = 1.0e6 "Stiffness k1 (Table 3.1)";
    parameter Real c(unit="N.s/m") = 10.95 "Damping c1 (Table 3.1)";
  equation
    der(x) = v;
    m*der(v) = -k*x - c*v + F_actuator + F_disturbance;
    a = der(v);
    annotation(Documentation(info="<html>
<p>Point mass on a spring and damper to ground (Fig. 3.3, Fig. 4.1):
<code>m der(v) = -k x - c v + F_actuator + F_disturbance</code>. The disturbance, the
actuator and the sensor all act on the one mass. Defaults are Table 3.1 (identical to the
RCO of Table 4.1): f_n = 145.3 Hz, damping ratio 0.5 %. Structure#S1 of Table 5.2
(m = 1.5 kg, k = 1e6 N/m, c = 12 N s/m) is a parameter preset.</p>
</html>"));
  end SDOF;

  block SDOFStiffnessRamp "SDOF structure whose stiffness rises linearly in time (S2 of Table 5.2)"
    extends VCOCosim.Interfaces.StructurePorts(
      x(start=0, fixed=true, nominal=1e-6),
      v(start=0, fixed=true, nominal=1e-4));
    parameter Real m(unit="kg") = 1.5 "Mass m1 (Table 5.2, S2)";
    parameter Real k_start(unit="N/m") = 1.0e6 "Stiffness before the ramp (Table 5.2, S2)";
    parameter Real k_end(unit="N/m") = 1.3e6 "Stiffness after the ramp (Table 5.2, S2)";
    parameter Real c(unit="N.s/m") = 12 "Damping c1 (Table 5.2, S2)";
    parameter Real t_ramp_start(unit="s") = 0 "Start of the stiffness ramp";
    parameter Real t_ramp_end(unit="s") = 60 "End of the stiffness ramp (> t_ramp_start)";
    Real k(unit="N/m") "Current stiffness k1(t)";
  equation
    k = k_start + (k_end - k_start)*min(max((time - t_ramp_start)*(t_ramp_end - t_ramp_start)^(-1), 0), 1);
    der(x) = v;
    m*der(v) = -k*x - c*v + F_actuator + F_disturbance;
    a = der(v);
    annotation(Documentation(info="<html>
<p>Structure#S2 of Table 5.2: <code>m der(v) = -k(t) x - c v + F_actuator + F_disturbance</code>
with <code>k(t)</code> rising linearly from <code>k_start</code> to <code>k_end</code> between
<code>t_ramp_start</code> and <code>t_ramp_end</code>, constant outside (continuous, kinks only:
no events). The thesis gives no ramp times; the default ramp spans 0-60 s, the whole length
of our S2 run (Table 5.3 runs last tens of seconds).</p>
</html>"));
  end SDOFStiffnessRamp;

  block TwoDOFChain "2-DOF chain ground-(k2,c2)-m2-(k1,c1)-m1 (Structure#5, Section 4.7.1)"
    extends VCOCosim.Interfaces.StructurePorts(
      x(start=0, fixed=true, nominal=1e-6),
      v(start=0, fixed=true, nominal=1e-4));
    parameter Real m1(unit="kg") = 2.0 "Free-end (damping point) mass";
    parameter Real m2(unit="kg") = 2.0 "Mass next to ground (excited by the disturbance)";
    parameter Real k1(unit="N/m") = 5.0e6 "Spring between m2 and m1";
    parameter Real k2(unit="N/m") = 5.0e6 "Spring between ground and m2";
    parameter Real c1(unit="N.s/m") = 31 "Damper between m2 and m1";
    parameter Real c2(unit="N.s/m") = 31 "Damper between ground and m2";
    Real x2(unit="m", start=0, fixed=true, nominal=1e-6) "Displacement of m2";
    Real v2(unit="m/s", start=0, fixed=true, nominal=1e-4) "Velocity of m2";
  equation
    // x, v, a are the motion of m1 (x1, v1, der(v1))
    der(x) = v;
    m1*der(v) = -k1*(x - x2) - c1*(v - v2) + F_actuator;
    der(x2) = v2;
    m2*der(v2) = -k2*x2 - c2*v2 + k1*(x - x2) + c1*(v - v2) + F_disturbance;
    a = der(v);
    annotation(Documentation(info="<html>
<p>Structure#5 of Section 4.7.1: m1 = m2 = 2.0 kg, k1 = k2 = 5.0e6 N/m, c1 = c2 = 31 N s/m.
Fig. 4.5 is not in the text; the topology chosen is ground-(k2,c2)-m2-(k1,c1)-m1, with the
disturbance w on m2 and the actuator and sensor on the free-end mass m1 (the damping point,
outputs <code>x</code>, <code>v</code>, <code>a</code> = x1, v1, der(v1)):</p>
<pre>m1 der(v1) = -k1 (x1 - x2) - c1 (v1 - v2) + F_actuator
m2 der(v2) = -k2 x2 - c2 v2 + k1 (x1 - x2) + c1 (v1 - v2) + F_disturbance</pre>
<p>Undamped modes: 155.5 Hz and 407.1 Hz, matching the 156/407 Hz peaks of Table 4.4.</p>
</html>"));
  end TwoDOFChain;

  block TwoDOFTimeVaryingMass "2-DOF chain with sinusoidally varying masses (Table 3.5; S3 of Table 5.2 as a preset)"
    extends VCOCosim.Interfaces.StructurePorts(
      x(start=0, fixed=true, nominal=1e-6),
      v(start=0, fixed=true, nominal=1e-4));
    parameter Real m1_nom(unit="kg") = 3.6 "Nominal mass m1 (Table 3.5)";
    parameter Real m2_nom(unit="kg") = 3.6 "Nominal mass m2 (Table 3.5)";
    parameter Real mass_amplitude(unit="1") = 0.2 "Relative mass variation (0.2 = +-20 %, Table 3.5)";
    parameter Real mass_period(unit="s") = 40 "Period of the mass variation (not in the thesis)";
    parameter Real phase1(unit="rad") = 0 "Phase of the m1 variation";
    parameter Real phase2(unit="rad") = 3.141592653589793 "Phase of the m2 variation";
    parameter Real k1(unit="N/m") = 1.0e6 "Spring between m2 and m1 (Table 3.5)";
    parameter Real k2(unit="N/m") = 1.0e6 "Spring between ground and m2 (Table 3.5)";
    parameter Real c1(unit="N.s/m") = 19 "Damper between m2 and m1 (Table 3.5)";
    parameter Real c2(unit="N.s/m") = 19 "Damper between ground and m2 (Table 3.5)";
    Real m1(unit="kg") "Current mass m1(t)";
    Real m2(unit="kg") "Current mass m2(t)";
    Real x2(unit="m", start=0, fixed=true, nominal=1e-6) "Displacement of m2";
    Real v2(unit="m/s", start=0, fixed=true, nominal=1e-4) "Velocity of m2";
  protected
    constant Real pi = 3.141592653589793;
  equation
    m1 = m1_nom*(1 + mass_amplitude*sin(2*pi*time*mass_period^(-1) + phase1));
    m2 = m2_nom*(1 + mass_amplitude*sin(2*pi*time*mass_period^(-1) + phase2));
    der(x) = v;
    m1*der(v) = -k1*(x - x2) - c1*(v - v2) + F_actuator;
    der(x2) = v2;
    m2*der(v2) = -k2*x2 - c2*v2 + k1*(x - x2) + c1*(v - v2) + F_disturbance;
    a = der(v);
    annotation(Documentation(info="<html>
<p>The time-varying 2-DOF object of Section 3.4.5 (Fig. 3.11, Table 3.5: m1, m2 = 3.6 kg
+-20 %, k1 = k2 = 1.0e6 N/m, c1 = c2 = 19 N s/m), same topology as
<a href=\"modelica://VCOCosim.Structures.TwoDOFChain\">TwoDOFChain</a>: disturbance on m2,
actuator and sensor on m1. The masses vary as
<code>m_i(t) = m_nom_i (1 + A sin(2 pi t / T + phase_i))</code>.</p>
<p>Modelling choice: the equation of motion is written <code>m(t) der(v) = forces</code>
(the mass change carries no momentum flux, i.e. the d(m)/dt v term is neglected).</p>
<p>The thesis gives no period or phases. Defaults: T = 40 s and opposite phases (0, pi), so
m1 is lightest and m2 heaviest at t = 30 s, where Fig. 3.13 shows the H-infinity result
deteriorate in its longer run. Structure#S3 of Table 5.2 (m = 1.0 kg +-30 %, k = 1e6 N/m,
c = 10 N s/m) is a parameter preset.</p>
</html>"));
  end TwoDOFTimeVaryingMass;

  partial block ModalStructure "Structure given by mass-normalised modes at A (disturbance) and B = C (damping point)"
    extends VCOCosim.Interfaces.StructurePorts;
    constant Integer n = 1 "Number of modes";
    parameter Real f[n](each unit="Hz") "Undamped natural frequencies";
    parameter Real zeta[n](each unit="1") "Modal damping ratios";
    parameter Real phi_A[n](each unit="1") "Mass-normalised mode shapes at the excitation point A (for 1 kg modal mass)";
    parameter Real phi_B[n](each unit="1") "Mass-normalised mode shapes at the damping point B = C (for 1 kg modal mass)";
    Real q[n](each unit="m", each start=0, each fixed=true, each nominal=1e-6) "Modal coordinates";
    Real qd[n](each unit="m/s", each start=0, each fixed=true, each nominal=1e-4) "Modal velocities";
  protected
    constant Real pi = 3.141592653589793;
    constant Real m_modal(unit="kg") = 1 "Modal mass of every mode (mass normalisation)";
    Real xs[n + 1](each unit="m") "Partial sums of phi_B[i]*q[i]";
    Real vs[n + 1](each unit="m/s") "Partial sums of phi_B[i]*qd[i]";
    Real as[n + 1](each unit="m/s2") "Partial sums of phi_B[i]*der(qd[i])";
  equation
    for i in 1:n loop
      der(q[i]) = qd[i];
      m_modal*(der(qd[i]) + 2*zeta[i]*(2*pi*f[i])*qd[i] + (2*pi*f[i])^2*q[i]) = phi_A[i]*F_disturbance + phi_B[i]*F_actuator;
    end for;
    xs[1] = 0;
    vs[1] = 0;
    as[1] = 0;
    for i in 1:n loop
      xs[i + 1] = xs[i] + phi_B[i]*q[i];
      vs[i + 1] = vs[i] + phi_B[i]*qd[i];
      as[i + 1] = as[i] + phi_B[i]*der(qd[i]);
    end for;
    x = xs[n + 1];
    v = vs[n + 1];
    a = as[n + 1];
    annotation(Documentation(info="<html>
<p>Modal model: for each mode i,
<code>der(qd_i) + 2 zeta_i w_i qd_i + w_i^2 q_i = phi_A,i F_disturbance + phi_B,i F_actuator</code>
(w_i = 2 pi f_i), and the damping point moves as <code>x = sum phi_B,i q_i</code>,
<code>v = sum phi_B,i qd_i</code>, <code>a = sum phi_B,i der(qd_i)</code>. Mode shapes are
normalised to a modal mass of 1 kg (numerically the mass-normalised shapes in kg^-1/2).
Sums are written as accumulator arrays because pymoca 0.12 has no reductions.
Presets (Plate1..Plate4) extend this class with <code>n</code> and the arrays.</p>
</html>"));
  end ModalStructure;

  block Plate1 "Aluminium cantilever plate 190 x 248 x 10 mm (Structure#1 / S4)"
    extends ModalStructure(n=9,
      f={114.993, 257.022, 486.228, 852.223, 1227.45, 1566.17, 1853.75, 2123.57, 2872.84},
      zeta={0.005, 0.005, 0.005, 0.005, 0.005, 0.005, 0.005, 0.005, 0.005},
      phi_A={0.868499, 1.05094, -0.505891, 0.0797647, -1.06178, 0.0327639, -1.13843, 0.070641, -0.573024},
      phi_B={1.43395, 1.39234, 0.701834, 1.3793, 0.336777, 0.959662, 1.0128, 0.928039, 0.263169});
    annotation(Documentation(info="<html>
<p>Structure#1 (Fig. 2.6) and Structure#S4: no added mass. Modes: 115.0 and 257.0 Hz (measured 114-116 and 256-257 Hz, Tables 2.4, 4.5), then 486, 852, 1227, 1566, 1854, 2124, 2873 Hz.</p>
<p>Derived by <code>scripts/derive_plate_models.py</code>: Rayleigh-Ritz on a Kirchhoff plate (E = 70 GPa, nu = 0.33, rho = 2700 kg/m3, h = 10 mm) with Legendre-polynomial trial functions (an elastic root clamp for #1-#3, rigid clamps for #4), point masses for the added weights, mass-normalised modes, all modes up to 3 kHz kept (9 for Structure#1-#3, 7 for Structure#4; Ritz frequencies converged to 0.2 %) (the controlled band is 50-1000 Hz). Modal damping ratio 0.5 % for every mode: the thesis gives no plate damping, and all its lumped models (Tables 3.1, 3.5, 4.1, 5.2, Structure#5) have a damping ratio of about 0.5 %.</p>
<p>Cantilever Structure#1-#3: clamped along a 190 mm edge, 248 mm free. The clamp is elastic: distributed springs k_w = 2.77e7 N/m per m (translation) and k_theta = 3.65e5 N m/rad per m (rotation) along the root, a two-parameter calibration fitted to Structure#1's first two peaks (a rigid clamp gives 139/413 Hz). Coordinates (x from the root, y from the centreline): disturbance A = (150 mm, -60 mm), actuator B = accelerometer C = (220 mm, -70 mm), on the side away from the added mass (B must see the first two modes of every plate, Table 2.4); the added mass of #2/#3 sits at M = (99 mm, 43 mm), fitted to Structure#2's two peaks. Positions are not given in the thesis.</p></html>"));
  end Plate1;

  block Plate2 "Cantilever plate with a 0.685 kg mass (Structure#2)"
    extends ModalStructure(n=9,
      f={105.015, 227.079, 403.332, 816.378, 1192.3, 1483.69, 1758.09, 2123.45, 2371.38},
      zeta={0.005, 0.005, 0.005, 0.005, 0.005, 0.005, 0.005, 0.005, 0.005},
      phi_A={0.7465, 1.06064, -0.638479, 0.0153483, -0.849558, 0.624159, -1.18509, 0.0794696, -0.0625782},
      phi_B={1.22466, 1.60348, 0.232197, 1.48674, 0.406869, 0.535314, 1.30625, 0.921857, 0.0250681});
    annotation(Documentation(info="<html>
<p>Structure#2 (Fig. 2.7): 0.685 kg point mass at M = (99 mm, 43 mm). Modes: 105.0 and 227.1 Hz (measured 105 and 225-228 Hz, Tables 2.4, 4.6), then 403, 816, 1192, 1484, 1758, 2123, 2371 Hz.</p>
<p>Derived by <code>scripts/derive_plate_models.py</code>: Rayleigh-Ritz on a Kirchhoff plate (E = 70 GPa, nu = 0.33, rho = 2700 kg/m3, h = 10 mm) with Legendre-polynomial trial functions (an elastic root clamp for #1-#3, rigid clamps for #4), point masses for the added weights, mass-normalised modes, all modes up to 3 kHz kept (9 for Structure#1-#3, 7 for Structure#4; Ritz frequencies converged to 0.2 %) (the controlled band is 50-1000 Hz). Modal damping ratio 0.5 % for every mode: the thesis gives no plate damping, and all its lumped models (Tables 3.1, 3.5, 4.1, 5.2, Structure#5) have a damping ratio of about 0.5 %.</p>
<p>Cantilever Structure#1-#3: clamped along a 190 mm edge, 248 mm free. The clamp is elastic: distributed springs k_w = 2.77e7 N/m per m (translation) and k_theta = 3.65e5 N m/rad per m (rotation) along the root, a two-parameter calibration fitted to Structure#1's first two peaks (a rigid clamp gives 139/413 Hz). Coordinates (x from the root, y from the centreline): disturbance A = (150 mm, -60 mm), actuator B = accelerometer C = (220 mm, -70 mm), on the side away from the added mass (B must see the first two modes of every plate, Table 2.4); the added mass of #2/#3 sits at M = (99 mm, 43 mm), fitted to Structure#2's two peaks. Positions are not given in the thesis.</p></html>"));
  end Plate2;

  block Plate3 "Cantilever plate with a 1.37 kg mass (Structure#3)"
    extends ModalStructure(n=9,
      f={96.209, 209.66, 380.3, 806.923, 1180.46, 1458.61, 1739.82, 2123.41, 2302.32},
      zeta={0.005, 0.005, 0.005, 0.005, 0.005, 0.005, 0.005, 0.005, 0.005},
      phi_A={0.643967, 1.08175, -0.703996, -0.004815, -0.773104, 0.764705, -1.15121, 0.0831427, -0.0377815},
      phi_B={1.05003, 1.71444, 0.046216, 1.50829, 0.427019, 0.425084, 1.34534, 0.919141, 0.0458734});
    annotation(Documentation(info="<html>
<p>Structure#3 (Fig. 2.8): 1.37 kg (two stacked 0.685 kg weights) at M. Modes: 96.2 and 209.7 Hz against the measured 97 and 216 Hz of Table 4.7 (Table 2.4 prints 190 Hz for the first peak, taken as a misprint of Table 4.7's 97 Hz); this plate is a prediction, not a fit. Then 380, 807, 1180, 1459, 1740, 2123, 2302 Hz.</p>
<p>Derived by <code>scripts/derive_plate_models.py</code>: Rayleigh-Ritz on a Kirchhoff plate (E = 70 GPa, nu = 0.33, rho = 2700 kg/m3, h = 10 mm) with Legendre-polynomial trial functions (an elastic root clamp for #1-#3, rigid clamps for #4), point masses for the added weights, mass-normalised modes, all modes up to 3 kHz kept (9 for Structure#1-#3, 7 for Structure#4; Ritz frequencies converged to 0.2 %) (the controlled band is 50-1000 Hz). Modal damping ratio 0.5 % for every mode: the thesis gives no plate damping, and all its lumped models (Tables 3.1, 3.5, 4.1, 5.2, Structure#5) have a damping ratio of about 0.5 %.</p>
<p>Cantilever Structure#1-#3: clamped along a 190 mm edge, 248 mm free. The clamp is elastic: distributed springs k_w = 2.77e7 N/m per m (translation) and k_theta = 3.65e5 N m/rad per m (rotation) along the root, a two-parameter calibration fitted to Structure#1's first two peaks (a rigid clamp gives 139/413 Hz). Coordinates (x from the root, y from the centreline): disturbance A = (150 mm, -60 mm), actuator B = accelerometer C = (220 mm, -70 mm), on the side away from the added mass (B must see the first two modes of every plate, Table 2.4); the added mass of #2/#3 sits at M = (99 mm, 43 mm), fitted to Structure#2's two peaks. Positions are not given in the thesis.</p></html>"));
  end Plate3;

  block Plate4 "Aluminium plate 548 x 100 x 10 mm supported at both ends (Structure#4 / S5)"
    extends ModalStructure(n=7,
      f={223.718, 616.38, 717.501, 1211.17, 1485.71, 2008.31, 2348.22},
      zeta={0.005, 0.005, 0.005, 0.005, 0.005, 0.005, 0.005},
      phi_A={0.724367, -1.24112, -0.847699, 1.22624, 1.30926, 0.589191, -1.15167},
      phi_B={1.05004, 1.27123, 1.10519, 0.44015, 1.24253, 0.765648, 0.282066});
    annotation(Documentation(info="<html>
<p>Structure#4 (Fig. 2.9) and Structure#S5: both ends held in rigid clamps, free span 490 mm (about 29 mm of each end clamped: calibration to the measured first peak 224 Hz, Table 2.4; simple supports on 548 mm would give 81 Hz, rigid clamps on 548 mm 179 Hz). Modes: 223.7, 616, 718 (first torsion), 1211, 1486, 2008, 2348 Hz. A = (120 mm, -30 mm), B = C = (330 mm, 30 mm) from one clamp.</p>
<p>Derived by <code>scripts/derive_plate_models.py</code>: Rayleigh-Ritz on a Kirchhoff plate (E = 70 GPa, nu = 0.33, rho = 2700 kg/m3, h = 10 mm) with Legendre-polynomial trial functions (an elastic root clamp for #1-#3, rigid clamps for #4), point masses for the added weights, mass-normalised modes, all modes up to 3 kHz kept (9 for Structure#1-#3, 7 for Structure#4; Ritz frequencies converged to 0.2 %) (the controlled band is 50-1000 Hz). Modal damping ratio 0.5 % for every mode: the thesis gives no plate damping, and all its lumped models (Tables 3.1, 3.5, 4.1, 5.2, Structure#5) have a damping ratio of about 0.5 %.</p>
</html>"));
  end Plate4;
  annotation(Documentation(info="<html>
<p>Controlled objects of the thesis: SDOF (Table 3.1/4.1, S1), SDOF with a stiffness ramp
(S2), the 2-DOF chain Structure#5, the time-varying 2-DOF object (Table 3.5, S3), and the
aluminium plates Structure#1-#4 (S4 = Plate1, S5 = Plate4) as modal models.</p>
</html>"));
end Structures;
