<?xml version="1.0"?>
<robot name="arm7">
  <link name="base">
    <visual><geometry><mesh filename="package://arm7_description/meshes/base.stl"/></geometry><material name="m0"><color rgba="0.3 0.3 0.35 1"/></material></visual>
    <collision><geometry><mesh filename="package://arm7_description/meshes/base.stl"/></geometry></collision>
  </link>
  <link name="link1">
    <visual><geometry><mesh filename="package://arm7_description/meshes/link1.stl"/></geometry><material name="m1"><color rgba="0.9 0.5 0.1 1"/></material></visual>
    <collision><geometry><mesh filename="package://arm7_description/meshes/link1.stl"/></geometry></collision>
  </link>
  <link name="link2">
    <visual><geometry><mesh filename="package://arm7_description/meshes/link2.stl"/></geometry><material name="m2"><color rgba="0.85 0.85 0.85 1"/></material></visual>
    <collision><geometry><mesh filename="package://arm7_description/meshes/link2.stl"/></geometry></collision>
  </link>
  <link name="link3">
    <visual><geometry><mesh filename="package://arm7_description/meshes/link3.stl"/></geometry><material name="m3"><color rgba="0.9 0.5 0.1 1"/></material></visual>
    <collision><geometry><mesh filename="package://arm7_description/meshes/link3.stl"/></geometry></collision>
  </link>
  <link name="link4">
    <visual><geometry><mesh filename="package://arm7_description/meshes/link4.stl"/></geometry><material name="m4"><color rgba="0.85 0.85 0.85 1"/></material></visual>
    <collision><geometry><mesh filename="package://arm7_description/meshes/link4.stl"/></geometry></collision>
  </link>
  <link name="link5">
    <visual><geometry><mesh filename="package://arm7_description/meshes/link5.stl"/></geometry><material name="m5"><color rgba="0.9 0.5 0.1 1"/></material></visual>
    <collision><geometry><mesh filename="package://arm7_description/meshes/link5.stl"/></geometry></collision>
  </link>
  <link name="link6">
    <visual><geometry><mesh filename="package://arm7_description/meshes/link6.stl"/></geometry><material name="m6"><color rgba="0.85 0.85 0.85 1"/></material></visual>
    <collision><geometry><mesh filename="package://arm7_description/meshes/link6.stl"/></geometry></collision>
  </link>
  <link name="link7">
    <visual><geometry><mesh filename="package://arm7_description/meshes/link7.stl"/></geometry><material name="m7"><color rgba="0.9 0.5 0.1 1"/></material></visual>
    <collision><geometry><mesh filename="package://arm7_description/meshes/link7.stl"/></geometry></collision>
  </link>
  <link name="tool">
    <visual><geometry><mesh filename="package://arm7_description/meshes/tool.stl"/></geometry><material name="m8"><color rgba="0.85 0.85 0.85 1"/></material></visual>
    <collision><geometry><mesh filename="package://arm7_description/meshes/tool.stl"/></geometry></collision>
  </link>
  <joint name="joint1" type="revolute">
    <parent link="base"/><child link="link1"/>
    <origin xyz="0 0 0.120" rpy="0 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-2.96706" upper="2.96706" effort="100" velocity="1.5"/>
  </joint>
  <joint name="joint2" type="revolute">
    <parent link="link1"/><child link="link2"/>
    <origin xyz="0 0 0.340" rpy="0 0 0"/><axis xyz="0 1 0"/>
    <limit lower="-2.09440" upper="2.09440" effort="100" velocity="1.5"/>
  </joint>
  <joint name="joint3" type="revolute">
    <parent link="link2"/><child link="link3"/>
    <origin xyz="0 0 0.120" rpy="0 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-2.96706" upper="2.96706" effort="100" velocity="1.5"/>
  </joint>
  <joint name="joint4" type="revolute">
    <parent link="link3"/><child link="link4"/>
    <origin xyz="0 0 0.400" rpy="0 1.5708 0"/><axis xyz="0 -1 0"/>
    <limit lower="-2.09440" upper="2.09440" effort="100" velocity="1.5"/>
  </joint>
  <joint name="joint5" type="revolute">
    <parent link="link4"/><child link="link5"/>
    <origin xyz="0 0 0.120" rpy="0 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-2.96706" upper="2.96706" effort="100" velocity="1.5"/>
  </joint>
  <joint name="joint6" type="revolute">
    <parent link="link5"/><child link="link6"/>
    <origin xyz="0 0 0.390" rpy="0 0 0"/><axis xyz="0 1 0"/>
    <limit lower="-2.09440" upper="2.09440" effort="100" velocity="1.5"/>
  </joint>
  <joint name="joint7" type="revolute">
    <parent link="link6"/><child link="link7"/>
    <origin xyz="0 0 0.120" rpy="0 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-3.05433" upper="3.05433" effort="100" velocity="1.5"/>
  </joint>
  <joint name="tool_joint" type="fixed">
    <parent link="link7"/><child link="tool"/>
    <origin xyz="0 0 0.12"/>
  </joint>
</robot>
