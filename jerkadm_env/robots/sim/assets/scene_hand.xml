<!--
  jerkadm scene "hand": the UR3e plus an experimenter's hand (Experiments I, III).

  The hand is a mocap body whose position a scenario moves
  (URPlant.set_hand_target / data.mocap_pos).  It is joined to the robot's
  "ee" site by a zero-rest-length spatial tendon acting as a spring-damper:
  force on the ee = -k * L - d * dL/dt along the hand->ee line, with
  k = model.tendon_stiffness (N/m) and d = model.tendon_damping (N s/m),
  both changeable at run time (URPlant.set_hand_stiffness).  Defaults are 0:
  the hand is released and applies exactly zero force.  Nothing in the scene
  collides (the robot geoms have contype/conaffinity 0 except the tool, and
  the hand and floor have none).
-->
<mujoco model="ur3e_hand">
  <include file="ur3e.xml"/>
  <visual>
    <global offwidth="1280" offheight="720"/>
  </visual>
  <worldbody>
    <light name="top" pos="0 0 2" dir="0 0 -1" directional="true"/>
    <geom name="floor" type="plane" size="1 1 0.01" rgba="0.9 0.9 0.9 1" contype="0" conaffinity="0"/>
    <body name="hand" mocap="true" pos="0 -0.3 0.3">
      <site name="hand_site" size="0.01" rgba="0.9 0.6 0.5 1" group="1"/>
      <site name="hand_grip_x" pos="0.2 0 0" size="0.005" rgba="0.9 0.6 0.5 1" group="1"/>
      <site name="hand_grip_y" pos="0 0.2 0" size="0.005" rgba="0.9 0.6 0.5 1" group="1"/>
      <geom name="hand_geom" type="sphere" size="0.03" rgba="0.9 0.7 0.6 0.4" contype="0" conaffinity="0"/>
    </body>
  </worldbody>
  <tendon>
    <spatial name="hand_spring" stiffness="0" damping="0" springlength="0" width="0.003" rgba="0.9 0.5 0.3 1">
      <site site="hand_site"/>
      <site site="ee"/>
    </spatial>
    <!-- The grip: two more springs between points 0.2 m off the ee on the hand and on
         the tool. With them the hand also holds the tool's orientation (rotational
         stiffness about each axis ~ k (0.2 m)^2 per spring, Nm/rad, while adding only
         k per spring to the translational stiffness); 0 by default
         (a point push, as in Experiment I). -->
    <spatial name="hand_grip_x" stiffness="0" damping="0" springlength="0" width="0.002" rgba="0.9 0.5 0.3 1">
      <site site="hand_grip_x"/>
      <site site="grip_x"/>
    </spatial>
    <spatial name="hand_grip_y" stiffness="0" damping="0" springlength="0" width="0.002" rgba="0.9 0.5 0.3 1">
      <site site="hand_grip_y"/>
      <site site="grip_y"/>
    </spatial>
  </tendon>
</mujoco>
