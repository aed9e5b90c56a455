<?xml version="1.0"?>
<!--
Triana stack (Observatory + GUS + STAR-48), London 2001, "A fully coupled multi-rigid-body
fuel slosh dynamics model applied to the Triana stack". Written by slosh_pin.stacks; do not edit.
Frame: SAS, origin at the separation plane (SEP) on the SRM centreline, z along the spin axis.
 stack mass 2989 kg; principal inertia about the system CM: IT = 1843.5195, Ispin = 575.4170 kg m^2
 system CM 0.55613 m from SEP; tank centre 1.47617 m from SEP (section "A Pendulum Slosh Model")
 propellant 145 kg hydrazine, 28-inch (0.3556 m radius) spherical tank, fill 0.689
Spherical slug at the system CM (section "Maximum Dissipation Spherical Slug Model"):
 Iss = (2/5)(145 kg)(0.3556 m)^2 = 7.3342 kg m^2
 damping = Flatley's c_F = Iss Ispin w / IT at 60 rpm = 14.3836 N m s/rad (Table 1: 14.3836)
-->
<robot name="triana_slug">
  <link name="core">
    <inertial>
      <origin xyz="0 0 0.55613" rpy="0 0 0"/>
      <mass value="2844"/>
      <inertia ixx="1836.18532112" ixy="0" ixz="0" iyy="1836.18532112" iyz="0" izz="568.08282112"/>
    </inertial>
    <visual>
      <origin xyz="1.2 0 1.45" rpy="0 0 0"/>
      <geometry><box size="0.8 0.04 0.6"/></geometry>
      <material name="panel"><color rgba="0.15 0.2 0.55 1"/></material>
    </visual>
    <visual>
      <origin xyz="0 0 0.15" rpy="0 0 0"/>
      <geometry><cylinder radius="0.62" length="0.3"/></geometry>
      <material name="gus"><color rgba="0.55 0.55 0.6 1"/></material>
    </visual>
    <visual>
      <origin xyz="0 0 0.78" rpy="0 0 0"/>
      <geometry><cylinder radius="0.62" length="1.25"/></geometry>
      <material name="srm"><color rgba="0.35 0.35 0.38 1"/></material>
    </visual>
    <visual>
      <origin xyz="0 0 1.45" rpy="0 0 0"/>
      <geometry><cylinder radius="0.8" length="0.9"/></geometry>
      <material name="observatory"><color rgba="0.85 0.72 0.25 1"/></material>
    </visual>
  </link>
  <link name="slug">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="145"/>
      <inertia ixx="7.33417888" ixy="0" ixz="0" iyy="7.33417888" iyz="0" izz="7.33417888"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.3556"/></geometry>
      <material name="slug"><color rgba="0.2 0.5 0.95 0.6"/></material>
    </visual>
  </link>
  <joint name="slug_pivot" type="floating">
    <parent link="core"/>
    <child link="slug"/>
    <origin xyz="0 0 0.55613" rpy="0 0 0"/>
  </joint>
  <slosh joint="slug_pivot" model="slug" stiffness="0" damping="14.3835576781"/>
</robot>
