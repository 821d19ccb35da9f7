<?xml version="1.0"?>
<!--
  The paper's RP manipulator (jaxscale/dynamics/models/rp.xml) written as a URDF, for the
  tests: the same inertial parameters, damping and Coulomb friction, plus velocity and
  effort limits, which a URDF can state and an MJCF cannot: effort 20 (the paper's torque
  limit, N m and N) and velocity 2.5 (the paper's upper velocity limit; a URDF limit is
  symmetric) for theta1, 1.2 for d2 (so that the two joints differ). The links reference mesh files that are not in the
  repository (package:// names as ROS exports them): every link has an <inertial>, so the
  dynamics do not need them.
-->
<robot name="rp_urdf">
  <link name="base"/>
  <link name="link1">
    <inertial>
      <origin xyz="0 0 0.10" rpy="0 0 0"/>
      <mass value="23.90"/>
      <inertia ixx="2.521" iyy="1.358" izz="1.671" ixy="0" ixz="0" iyz="0"/>
    </inertial>
    <visual><geometry><mesh filename="package://rp_description/meshes/link1.dae"/></geometry></visual>
    <collision><geometry><mesh filename="package://rp_description/meshes/link1.stl"/></geometry></collision>
  </link>
  <link name="link2">
    <inertial>
      <origin xyz="-0.30 0 0" rpy="0 0 0"/>
      <mass value="3.88"/>
      <inertia ixx="0.026" iyy="0.336" izz="0.336" ixy="0" ixz="0" iyz="0"/>
    </inertial>
    <collision><geometry><mesh filename="package://rp_description/meshes/link2.stl"/></geometry></collision>
  </link>
  <joint name="theta1" type="continuous">
    <parent link="base"/>
    <child link="link1"/>
    <axis xyz="0 0 1"/>
    <limit effort="20" velocity="2.5"/>
    <dynamics damping="1.5e-3" friction="2"/>
  </joint>
  <joint name="d2" type="prismatic">
    <parent link="link1"/>
    <child link="link2"/>
    <axis xyz="1 0 0"/>
    <limit lower="0.1" upper="1.5" effort="20" velocity="1.2"/>
    <dynamics damping="2.8e-3" friction="2"/>
  </joint>
</robot>
