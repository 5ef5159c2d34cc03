<?xml version="1.0"?>
<!-- A BERT-like upper-torso humanoid (thesis Chapter 3, Fig. 3.1), written for amb-sim.
     Frames: x forward, y left, z up; the base origin is on the table-top plane
     behind the table. A 2-DOF neck (pan, tilt) carries the RGB-D camera; a 7-DOF
     right arm (3 shoulder, elbow, 3 wrist with two intersecting, near-orthogonal
     (88 deg) axes) ends in a hand whose palm, four fingers of unequal length and
     thumb are not symmetric about any joint axis. All geometry is primitive.
     At the zero pose the upper arm points 60 deg forward, the forearm is horizontal
     and the head looks at the hand, about 0.7 m from the camera. -->
<robot name="bert">
  <material name="torso"><color rgba="0.25 0.30 0.45 1"/></material>
  <material name="grey"><color rgba="0.80 0.80 0.82 1"/></material>
  <material name="dark"><color rgba="0.18 0.18 0.20 1"/></material>
  <material name="skin"><color rgba="0.90 0.72 0.58 1"/></material>
  <material name="wood"><color rgba="0.62 0.46 0.30 1"/></material>
  <link name="base_link">
    <visual><origin xyz="0 0 0.25" rpy="0 0 0"/><geometry><box size="0.22 0.36 0.5"/></geometry><material name="torso"/></visual>
    <collision><origin xyz="0 0 0.25" rpy="0 0 0"/><geometry><box size="0.22 0.36 0.5"/></geometry></collision>
    <visual><origin xyz="0 0 0.53" rpy="0 0 0"/><geometry><box size="0.16 0.16 0.06"/></geometry><material name="torso"/></visual>
    <collision><origin xyz="0 0 0.53" rpy="0 0 0"/><geometry><box size="0.16 0.16 0.06"/></geometry></collision>
  </link>
  <joint name="table_joint" type="fixed">
    <parent link="base_link"/><child link="table"/>
    <origin xyz="0.62 0 -0.02" rpy="0 0 0"/>
  </joint>
  <link name="table">
    <visual><origin xyz="0 0 0" rpy="0 0 0"/><geometry><box size="0.8 1.2 0.04"/></geometry><material name="wood"/></visual>
    <collision><origin xyz="0 0 0" rpy="0 0 0"/><geometry><box size="0.8 1.2 0.04"/></geometry></collision>
    <visual><origin xyz="0.30 0.50 -0.37" rpy="0 0 0"/><geometry><box size="0.06 0.06 0.7"/></geometry><material name="wood"/></visual>
    <collision><origin xyz="0.30 0.50 -0.37" rpy="0 0 0"/><geometry><box size="0.06 0.06 0.7"/></geometry></collision>
    <visual><origin xyz="0.30 -0.50 -0.37" rpy="0 0 0"/><geometry><box size="0.06 0.06 0.7"/></geometry><material name="wood"/></visual>
    <collision><origin xyz="0.30 -0.50 -0.37" rpy="0 0 0"/><geometry><box size="0.06 0.06 0.7"/></geometry></collision>
  </link>
  <joint name="neck_pan" type="revolute">
    <parent link="base_link"/><child link="neck_pan_link"/>
    <origin xyz="0 0 0.56" rpy="0 0 -0.3840"/>
    <axis xyz="0 0 1"/>
    <limit lower="-1.04720" upper="1.74533" effort="40" velocity="1.0"/>
  </joint>
  <link name="neck_pan_link">
    <visual><origin xyz="0 0 0.03" rpy="0 0 0"/><geometry><cylinder radius="0.03" length="0.06"/></geometry><material name="dark"/></visual>
    <collision><origin xyz="0 0 0.03" rpy="0 0 0"/><geometry><cylinder radius="0.03" length="0.06"/></geometry></collision>
  </link>
  <joint name="neck_tilt" type="revolute">
    <parent link="neck_pan_link"/><child link="head"/>
    <origin xyz="0 0 0.08" rpy="0 0.6109 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-1.04720" upper="0.34907" effort="40" velocity="1.0"/>
  </joint>
  <link name="head">
    <visual><origin xyz="0.02 0 0.03" rpy="0 0 0"/><geometry><box size="0.07 0.28 0.045"/></geometry><material name="dark"/></visual>
    <collision><origin xyz="0.02 0 0.03" rpy="0 0 0"/><geometry><box size="0.07 0.28 0.045"/></geometry></collision>
    <visual><origin xyz="0 0 0.0" rpy="0 0 0"/><geometry><box size="0.03 0.05 0.03"/></geometry><material name="dark"/></visual>
    <collision><origin xyz="0 0 0.0" rpy="0 0 0"/><geometry><box size="0.03 0.05 0.03"/></geometry></collision>
  </link>
  <joint name="r_shoulder_pitch" type="revolute">
    <parent link="base_link"/><child link="r_shoulder_pitch_link"/>
    <origin xyz="0 -0.245 0.46" rpy="0 -1.0472 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-2.09440" upper="1.57080" effort="40" velocity="1.0"/>
  </joint>
  <link name="r_shoulder_pitch_link">
    <visual><origin xyz="0 0 0" rpy="0 0 0"/><geometry><sphere radius="0.045"/></geometry><material name="grey"/></visual>
    <collision><origin xyz="0 0 0" rpy="0 0 0"/><geometry><sphere radius="0.045"/></geometry></collision>
  </link>
  <joint name="r_shoulder_roll" type="revolute">
    <parent link="r_shoulder_pitch_link"/><child link="r_shoulder_roll_link"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-1.74533" upper="0.20944" effort="40" velocity="1.0"/>
  </joint>
  <link name="r_shoulder_roll_link">
    <visual><origin xyz="0 0 -0.05" rpy="0 0 0"/><geometry><cylinder radius="0.04" length="0.03"/></geometry><material name="grey"/></visual>
    <collision><origin xyz="0 0 -0.05" rpy="0 0 0"/><geometry><cylinder radius="0.04" length="0.03"/></geometry></collision>
  </link>
  <joint name="r_shoulder_yaw" type="revolute">
    <parent link="r_shoulder_roll_link"/><child link="r_upper_arm"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-1.57080" upper="1.57080" effort="40" velocity="1.0"/>
  </joint>
  <link name="r_upper_arm">
    <visual><origin xyz="0 0 -0.165" rpy="0 0 0"/><geometry><cylinder radius="0.038" length="0.19"/></geometry><material name="grey"/></visual>
    <collision><origin xyz="0 0 -0.165" rpy="0 0 0"/><geometry><cylinder radius="0.038" length="0.19"/></geometry></collision>
  </link>
  <joint name="r_elbow" type="revolute">
    <parent link="r_upper_arm"/><child link="r_elbow_link"/>
    <origin xyz="0 0 -0.28" rpy="0 -0.5236 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-0.52360" upper="1.91986" effort="40" velocity="1.0"/>
  </joint>
  <link name="r_elbow_link">
    <visual><origin xyz="0 0 0" rpy="0 0 0"/><geometry><sphere radius="0.04"/></geometry><material name="grey"/></visual>
    <collision><origin xyz="0 0 0" rpy="0 0 0"/><geometry><sphere radius="0.04"/></geometry></collision>
  </link>
  <joint name="r_wrist_roll" type="revolute">
    <parent link="r_elbow_link"/><child link="r_forearm"/>
    <origin xyz="0 0 -0.05" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.09440" upper="2.09440" effort="40" velocity="1.0"/>
  </joint>
  <link name="r_forearm">
    <visual><origin xyz="0 0 -0.085" rpy="0 0 0"/><geometry><cylinder radius="0.032" length="0.15"/></geometry><material name="grey"/></visual>
    <collision><origin xyz="0 0 -0.085" rpy="0 0 0"/><geometry><cylinder radius="0.032" length="0.15"/></geometry></collision>
  </link>
  <joint name="r_wrist_pitch" type="revolute">
    <parent link="r_forearm"/><child link="r_wrist_link"/>
    <origin xyz="0 0 -0.20" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-1.22173" upper="1.22173" effort="40" velocity="1.0"/>
  </joint>
  <link name="r_wrist_link">
    <visual><origin xyz="0 0 0" rpy="0 0 0"/><geometry><sphere radius="0.028"/></geometry><material name="dark"/></visual>
    <collision><origin xyz="0 0 0" rpy="0 0 0"/><geometry><sphere radius="0.028"/></geometry></collision>
  </link>
  <joint name="r_wrist_yaw" type="revolute">
    <parent link="r_wrist_link"/><child link="r_hand"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0.999391 0.034899 0"/>
    <limit lower="-1.04720" upper="1.04720" effort="40" velocity="1.0"/>
  </joint>
  <link name="r_hand">
    <visual><origin xyz="0 0 -0.025" rpy="0 0 0"/><geometry><cylinder radius="0.025" length="0.03"/></geometry><material name="skin"/></visual>
    <collision><origin xyz="0 0 -0.025" rpy="0 0 0"/><geometry><cylinder radius="0.025" length="0.03"/></geometry></collision>
    <visual><origin xyz="0.004 0 -0.085" rpy="0 0 0"/><geometry><box size="0.085 0.03 0.09"/></geometry><material name="skin"/></visual>
    <collision><origin xyz="0.004 0 -0.085" rpy="0 0 0"/><geometry><box size="0.085 0.03 0.09"/></geometry></collision>
    <visual><origin xyz="-0.0290 0.0035 -0.1613" rpy="0.1047 0 0"/><geometry><capsule radius="0.0085" length="0.05"/></geometry><material name="skin"/></visual>
    <collision><origin xyz="-0.0290 0.0035 -0.1613" rpy="0.1047 0 0"/><geometry><capsule radius="0.0085" length="0.05"/></geometry></collision>
    <visual><origin xyz="-0.0095 0.0067 -0.1659" rpy="0.1745 0 0"/><geometry><capsule radius="0.0085" length="0.06"/></geometry><material name="skin"/></visual>
    <collision><origin xyz="-0.0095 0.0067 -0.1659" rpy="0.1745 0 0"/><geometry><capsule radius="0.0085" length="0.06"/></geometry></collision>
    <visual><origin xyz="0.0095 0.0088 -0.1634" rpy="0.2443 0 0"/><geometry><capsule radius="0.0085" length="0.056"/></geometry><material name="skin"/></visual>
    <collision><origin xyz="0.0095 0.0088 -0.1634" rpy="0.2443 0 0"/><geometry><capsule radius="0.0085" length="0.056"/></geometry></collision>
    <visual><origin xyz="0.0290 0.0104 -0.1567" rpy="0.3491 0 0"/><geometry><capsule radius="0.0085" length="0.044"/></geometry><material name="skin"/></visual>
    <collision><origin xyz="0.0290 0.0104 -0.1567" rpy="0.3491 0 0"/><geometry><capsule radius="0.0085" length="0.044"/></geometry></collision>
    <visual><origin xyz="0.062 0.012 -0.075" rpy="-0.45 0.75 0"/><geometry><capsule radius="0.01" length="0.045"/></geometry><material name="skin"/></visual>
    <collision><origin xyz="0.062 0.012 -0.075" rpy="-0.45 0.75 0"/><geometry><capsule radius="0.01" length="0.045"/></geometry></collision>
  </link>
</robot>
