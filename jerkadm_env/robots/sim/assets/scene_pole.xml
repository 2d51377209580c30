<!--
  jerkadm scene "pole": the UR3e plus a rigid aluminium pole fixed to the
  world (Experiment II).

  Pole: vertical aluminium rod, radius 20 mm, 0.6 m tall, body "pole" with no
  joint (welded to the world).  Its body origin is the foot of its axis on the
  table plane z = 0; move it with model.body_pos of body "pole"
  (URPlant.set_pole_position).  The default position (0.6, 0.6, 0) m is out of
  the arm's reach so that no initial pose starts in penetration.  The rod is a
  capsule (a cylinder with hemispherical ends far from where the tool touches
  it) so that tool-pole contact is the smooth analytic capsule-capsule case.

  Contact: only the explicit pair (ee_geom, pole_geom) below is generated:
  every robot geom but the tool has contype = conaffinity = 0, and the pole
  geom has 0 too, so no other pair can arise.

  Contact stiffness.  A real contact of a metal tool with a 20 mm aluminium
  pole clamped to the robot's base is compliant mainly through the pole's
  bending and its clamp (cantilever 3EI/L^3 with E = 69 GPa, I = pi r^4/4 =
  1.26e-7 m^4: ~2e5 N/m at L = 0.5 m), the tool and its mount, and (not
  modelled elsewhere, since the model's joints are rigid) the strain-wave
  gear's torsional compliance seen at the tool (~1e4 Nm/rad at 0.3-0.4 m
  lever: ~6e4-1e5 N/m).  In series these give a few 1e4 N/m; the target here
  is 5e4 N/m.

  MuJoCo's contact is a soft constraint.  With direct (negative) solref
  (-k, -b) and impedance d, the solver gives a contact force
  f = -(k r + b dr/dt) / R with R = (1-d)/d * A0, where A0 is MuJoCo's
  diagonal approximation of the inverse inertia at the contact (from the
  model's body_invweight0, fixed at compile time).  So the contact acts as a
  linear spring-damper K = k/R, B = b/R that does not depend on the arm's
  posture, provided d does not depend on depth: solimp dmin = dmax = 0.02.  A
  small d also keeps the spring physical: the constrained direction's apparent
  mass grows only by 1/(1-d) = 1.02 (a large d, e.g. 0.95, would make it 20x
  heavier and the contact much stiffer than k suggests).
    solref = "-742 -1.855", solimp = "0.02 0.02 0.001 0.5 2"
  MEASURED (jerkadm_env.robots.sim.plant.measure_pole_stiffness, static push by the
  servo with joint 0, 15 N and 45 N levels; tests/test_robot.py):
    K = 5.00e4 N/m (slope 50030 N/m, secants 50029/50030 N/m), the same at
    three postures and with armature changed; penetration 0.33 mm at 16 N.
  The damping b/k = B/K = 2.5 ms gives B = 125 N s/m: damping ratio ~0.3
  against the tool tip's effective mass (~0.8 kg along the push direction at
  the test pose), i.e. a lightly damped metal contact plus gear damping.
  The tool ball (radius 15 mm) against the capsule always gives one contact
  point, so K does not double when the tool is parallel to the pole.
  Friction: mu = 0.3 (steel on aluminium, lubricated/oxidised surfaces).
-->
<mujoco model="ur3e_pole">
  <include file="ur3e.xml"/>
  <visual>
    <global offwidth="1280" offheight="720"/>
  </visual>
  <worldbody>
    <light name="top" pos="0 0 2" dir="0 0 -1" directional="true"/>
    <geom name="floor" type="plane" size="1 1 0.01" rgba="0.9 0.9 0.9 1" contype="0" conaffinity="0"/>
    <body name="pole" pos="0.6 0.6 0">
      <geom name="pole_geom" type="capsule" fromto="0 0 0 0 0 0.6" size="0.02"
            rgba="0.8 0.8 0.85 1" contype="0" conaffinity="0"/>
    </body>
  </worldbody>
  <contact>
    <pair name="tool_pole" geom1="ee_geom" geom2="pole_geom" condim="3"
          friction="0.3 0.3 0.005 0.0001 0.0001"
          solref="-742 -1.855" solimp="0.02 0.02 0.001 0.5 2"/>
  </contact>
  <!-- sensordata[12]: 1 while the tool touches the pole (after the robot's 12 sensors, see ur3e.xml);
       the compiled control tick reads contact from it. -->
  <sensor>
    <contact name="tool_pole_contact" geom1="ee_geom" geom2="pole_geom" num="1" data="found"/>
  </sensor>
</mujoco>
