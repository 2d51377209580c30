<!--
  UR3e (Universal Robots) for jerkadm: a simplified MJCF written from UR's
  published data; not derived from any mesh/URDF file.

  Sources
  - Kinematics and dynamics: Universal Robots, "DH Parameters for calculations
    of kinematics and dynamics" (universal-robots.com articles, e-Series SW 5.1):
    d1 0.15185, a2 -0.24355, a3 -0.2132, d4 0.13105, d5 0.08535, d6 0.0921 m,
    alpha = pi/2, 0, 0, pi/2, -pi/2, 0; link masses 1.98, 3.4445, 1.437, 0.871,
    0.805, 0.261 kg with centres of mass (in DH frame i)
    [0,-0.02,0] [0.13,0,0.1157] [0.05,0,0.0238] [0,0,0.01] [0,0,0.01] [0,0,-0.02] m.
    UR notes the inertia tensors are negligible for UR3e/UR5e and publishes
    none; the diagonal inertias below are those of solid cylinders
    (r 32-45 mm, length = link length) about the CoM.
  - Limits: UR3e technical specifications / user manual: joint ranges +-360 deg
    (wrist 3 infinite; modelled as +-2 pi), max speed 180 deg/s (base, shoulder,
    elbow) and 360 deg/s (wrists), max joint torques 54/54/28/9/9/9 Nm
    (UR "Max. joint torques" article; sizes 2/2/1/0/0/0).
  - Conventions (joint naming, armature/damping on joint classes, gravity
    compensation through actuators) follow mujoco_menagerie's
    universal_robots_ur5e model; no file of it is copied.

  Frames: each body "link_i" has the pose of DH frame i (standard DH,
  theta_i = q_i), so the published CoMs are used as given; the hinge of joint i
  sits at the origin of DH frame i-1, expressed in frame i:
  pos = (-a_i, -sin(alpha_i) d_i, -cos(alpha_i) d_i), axis = (0, sin alpha_i, cos alpha_i).
  Site "flange" is the DH frame 6 origin; site "ee" is the centre of the
  15 mm radius ball at the end of the tool rod, 75 mm along the flange z axis.
  The tool is treated as massless. Body "payload" (a child of link_6 at the
  flange, mass 0 as compiled) carries the payload that URPlant.set_payload
  puts there: a point mass on the flange z axis.

  Drive-train parameters (estimates; UR does not publish them)
  - armature (rotor inertia reflected through a 101:1 strain-wave gear,
    J_out = J_rotor N^2): size 2 rotor ~1.2e-5 kg m^2 -> 0.12 kg m^2;
    size 1 ~6e-6 -> 0.06 kg m^2; size 0 ~2.5e-6 -> 0.025 kg m^2.  Frameless
    motors of this torque class (0.1-0.5 Nm at the rotor) have rotor inertias
    of 1e-6..2e-5 kg m^2.
  - frictionloss (Coulomb, Nm) 2.0/2.0/1.0/0.3/0.2/0.15 and damping (viscous,
    Nm s/rad) 2.0/2.0/1.0/0.3/0.2/0.15: strain-wave gear friction of a few
    percent of rated torque (2-4 %), chosen so that Coulomb + viscous friction
    at ~0.5 rad/s (hand-guided speed) stays below the paper's Experiment III
    deadzones F = 4/6/3/1/0.5/0.4 Nm: the force estimate (34) sees friction in
    the motor current as external force, and the deadzone had to hide it
    during free motion.

  Servo: per joint three actuators, summed on the joint and clamped by the
  joint's actuatorfrcrange (the torque limit), plus gravity compensation
  routed through the actuators (gravcomp + actuatorgravcomp):
    servo_p_j*  ctrl = v_r (rad/s), act = q_ref = integral of v_r (rad),
                force = kp (q_ref - q)                      [Nm]
    servo_v_j*  ctrl = v_r (rad/s), force = kv (v_r - qdot)  [Nm]
    servo_i_j*  ctrl = integral-term torque (Nm), set by robot.py each cycle.
  The gains written here are placeholders: jerkadm_env/robot.py (URPlant)
  overwrites them from its constructor arguments.
-->
<mujoco model="ur3e">
  <compiler angle="radian" autolimits="true" inertiafromgeom="false"/>
  <option timestep="0.0005" integrator="implicitfast" cone="pyramidal"/>
  <!-- Arena for the solver's stack: the scenes use under 6 KB (d.maxuse_arena over Exps I-III);
       MuJoCo's default of 13 MB made each new MjData cost 3 ms of zeroing at every env reset. -->
  <size memory="256K"/>

  <default>
    <joint range="-6.28318530718 6.28318530718" actuatorgravcomp="true"/>
    <geom contype="0" conaffinity="0" group="1" rgba="0.49 0.678 0.8 1"/>
    <site group="4" size="0.005"/>
    <general ctrllimited="false" forcelimited="false"/>
    <default class="size2">
      <joint armature="0.12" frictionloss="2.0" damping="2.0" actuatorfrcrange="-54 54"/>
    </default>
    <default class="size1">
      <joint armature="0.06" frictionloss="1.0" damping="1.0" actuatorfrcrange="-28 28"/>
    </default>
    <default class="size0">
      <joint armature="0.025" frictionloss="0.3" damping="0.3" actuatorfrcrange="-9 9"/>
    </default>
    <default class="servo_p">
      <general dyntype="integrator" gaintype="fixed" biastype="affine"
               gainprm="1000" biasprm="0 -1000 0"/>
    </default>
    <default class="servo_v">
      <general gaintype="fixed" biastype="affine" gainprm="10" biasprm="0 0 -10"/>
    </default>
    <default class="servo_i">
      <general gaintype="fixed" biastype="none" gainprm="1"/>
    </default>
  </default>

  <asset>
    <material name="urblue" rgba="0.49 0.678 0.8 1"/>
    <material name="grey" rgba="0.75 0.75 0.75 1"/>
    <material name="dark" rgba="0.15 0.15 0.15 1"/>
    <material name="steel" rgba="0.6 0.6 0.65 1"/>
  </asset>

  <worldbody>
    <body name="base" pos="0 0 0">
      <geom name="base_geom" type="cylinder" size="0.064 0.045" pos="0 0 0.045" material="dark"/>
      <body name="link_1" pos="0 0 0.15185" quat="0.70710678 0.70710678 0 0" gravcomp="1">
        <inertial mass="1.98" pos="0 -0.02 0" diaginertia="3.378e-03 3.378e-03 2.005e-03"/>
        <joint name="shoulder_pan_joint" class="size2" pos="0 -0.15185 0" axis="0 1 0"/>
        <geom type="capsule" fromto="0 -0.10 0 0 0 0" size="0.045" material="urblue"/>
        <geom type="cylinder" fromto="0 0 -0.03 0 0 0.13" size="0.045" material="dark"/>
        <body name="link_2" pos="-0.24355 0 0" gravcomp="1">
          <inertial mass="3.4445" pos="0.13 0 0.1157" diaginertia="3.488e-03 1.883e-02 1.883e-02"/>
          <joint name="shoulder_lift_joint" class="size2" pos="0.24355 0 0" axis="0 0 1"/>
          <geom type="capsule" fromto="0.24355 0 0.12 0 0 0.12" size="0.038" material="grey"/>
          <geom type="cylinder" fromto="0 0 0.02 0 0 0.13" size="0.04" material="urblue"/>
          <body name="link_3" pos="-0.2132 0 0" gravcomp="1">
            <inertial mass="1.437" pos="0.05 0 0.0238" diaginertia="8.802e-04 5.873e-03 5.873e-03"/>
            <joint name="elbow_joint" class="size1" pos="0.2132 0 0" axis="0 0 1"/>
            <geom type="capsule" fromto="0.2132 0 0.02 0 0 0.02" size="0.032" material="grey"/>
            <body name="link_4" pos="0 0 0.13105" quat="0.70710678 0.70710678 0 0" gravcomp="1">
              <inertial mass="0.871" pos="0 0 0.01" diaginertia="9.488e-04 4.460e-04 9.488e-04"/>
              <joint name="wrist_1_joint" class="size0" pos="0 -0.13105 0" axis="0 1 0"/>
              <geom type="cylinder" fromto="0 -0.05 0 0 0.03 0" size="0.032" material="urblue"/>
              <body name="link_5" pos="0 0 0.08535" quat="0.70710678 -0.70710678 0 0" gravcomp="1">
                <inertial mass="0.805" pos="0 0 0.01" diaginertia="8.769e-04 4.122e-04 8.769e-04"/>
                <joint name="wrist_2_joint" class="size0" pos="0 0.08535 0" axis="0 -1 0" frictionloss="0.2" damping="0.2"/>
                <geom type="cylinder" fromto="0 0.05 0 0 -0.03 0" size="0.032" material="urblue"/>
                <body name="link_6" pos="0 0 0.0921" gravcomp="1">
                  <inertial mass="0.261" pos="0 0 -0.02" diaginertia="1.016e-04 1.016e-04 1.336e-04"/>
                  <joint name="wrist_3_joint" class="size0" pos="0 0 -0.0921" axis="0 0 1" frictionloss="0.15" damping="0.15"/>
                  <geom name="flange_geom" type="cylinder" fromto="0 0 -0.03 0 0 0" size="0.032" material="dark"/>
                  <!-- Tool: a rod (visual only) ending in a 15 mm radius ball; the ball is the only
                       robot geom that can collide (contype/conaffinity 2, see scene_pole.xml).  A ball
                       gives one contact point against the pole whatever the tool's tilt. -->
                  <geom name="tool_rod" type="capsule" fromto="0 0 0.005 0 0 0.075" size="0.008" material="steel"/>
                  <geom name="ee_geom" type="sphere" pos="0 0 0.075" size="0.015"
                        material="steel" contype="2" conaffinity="2" condim="3" friction="0.3 0.005 0.0001"/>
                  <site name="flange" pos="0 0 0"/>
                  <!-- the payload: mass 0 as compiled (the nominal tool is massless); URPlant.set_payload -->
                  <body name="payload" gravcomp="1">
                    <inertial mass="0" pos="0 0 0" diaginertia="0 0 0"/>
                  </body>
                  <site name="ee" pos="0 0 0.075"/>
                  <!-- grip points: with the hand's grip_x/grip_y sites (scene_hand.xml) they
                       let a grasping hand hold the tool's orientation -->
                  <site name="grip_x" pos="0.2 0 0.075"/>
                  <site name="grip_y" pos="0 0.2 0.075"/>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>
    </body>
  </worldbody>

  <actuator>
    <general name="servo_p_j0" class="servo_p" joint="shoulder_pan_joint"/>
    <general name="servo_p_j1" class="servo_p" joint="shoulder_lift_joint"/>
    <general name="servo_p_j2" class="servo_p" joint="elbow_joint"/>
    <general name="servo_p_j3" class="servo_p" joint="wrist_1_joint"/>
    <general name="servo_p_j4" class="servo_p" joint="wrist_2_joint"/>
    <general name="servo_p_j5" class="servo_p" joint="wrist_3_joint"/>
    <general name="servo_v_j0" class="servo_v" joint="shoulder_pan_joint"/>
    <general name="servo_v_j1" class="servo_v" joint="shoulder_lift_joint"/>
    <general name="servo_v_j2" class="servo_v" joint="elbow_joint"/>
    <general name="servo_v_j3" class="servo_v" joint="wrist_1_joint"/>
    <general name="servo_v_j4" class="servo_v" joint="wrist_2_joint"/>
    <general name="servo_v_j5" class="servo_v" joint="wrist_3_joint"/>
    <general name="servo_i_j0" class="servo_i" joint="shoulder_pan_joint"/>
    <general name="servo_i_j1" class="servo_i" joint="shoulder_lift_joint"/>
    <general name="servo_i_j2" class="servo_i" joint="elbow_joint"/>
    <general name="servo_i_j3" class="servo_i" joint="wrist_1_joint"/>
    <general name="servo_i_j4" class="servo_i" joint="wrist_2_joint"/>
    <general name="servo_i_j5" class="servo_i" joint="wrist_3_joint"/>
  </actuator>
  <!-- Read by URPlant's per-cycle limit check as one contiguous block:
       sensordata[0:6] = joint velocities (rad/s), [6:12] = joint actuator
       torques after the torque-limit clamp, gravity compensation included (Nm). -->
  <sensor>
    <jointvel name="qd_j0" joint="shoulder_pan_joint"/>
    <jointvel name="qd_j1" joint="shoulder_lift_joint"/>
    <jointvel name="qd_j2" joint="elbow_joint"/>
    <jointvel name="qd_j3" joint="wrist_1_joint"/>
    <jointvel name="qd_j4" joint="wrist_2_joint"/>
    <jointvel name="qd_j5" joint="wrist_3_joint"/>
    <jointactuatorfrc name="tau_j0" joint="shoulder_pan_joint"/>
    <jointactuatorfrc name="tau_j1" joint="shoulder_lift_joint"/>
    <jointactuatorfrc name="tau_j2" joint="elbow_joint"/>
    <jointactuatorfrc name="tau_j3" joint="wrist_1_joint"/>
    <jointactuatorfrc name="tau_j4" joint="wrist_2_joint"/>
    <jointactuatorfrc name="tau_j5" joint="wrist_3_joint"/>
  </sensor>
</mujoco>
