<?xml version="1.0"?>
<!--
Triana stack (Observatory + GUS + STAR-48), London 2001, "A fully coupled multi-rigid-body
fuel slosh dynamics model applied to the Triana stack". Written by slosh_pin.stacks; do not edit.
Frame: SAS, origin at the separation plane (SEP) on the SRM centreline, z along the spin axis.
 stack mass 2989 kg; principal inertia about the system CM: IT = 1843.5195, Ispin = 575.4170 kg m^2
 system CM 0.55613 m from SEP; tank centre 1.47617 m from SEP (section "A Pendulum Slosh Model")
 propellant 145 kg hydrazine, 28-inch (0.3556 m radius) spherical tank, fill 0.689
3-DOF pendulum (Ref. 5 fits evaluated at fill 0.689):
 pivot h1 = 0.06854 m below the tank centre (toward SEP); L2 = 0.1126 m, bob hanging toward SEP
 m2 = 49.44 kg pendulum, m3 = 95.56 kg fixed at h0 = 0.29847 m below the tank centre
 Io = 1.0281 kg m^2: fixed-mass transverse moments; Io about z split by mass: pendulum 49.44/145 Io,
 fixed 95.56/145 Io; pendulum transverse moments 0 (point mass, the paper's literal reading)
 pivot stiffness 54.74 N m/rad about x, y and 0 about the swirl axis z; damping 4.569 N m s/rad
Core body: whatever makes the whole stack at rest match the totals (slosh_pin.builder.core_for_totals).
-->
<robot name="triana_pendulum">
  <link name="core">
    <inertial>
      <origin xyz="0 0 0.522399885654" rpy="0 0 0"/>
      <mass value="2844"/>
      <inertia ixx="1775.34327132" ixy="0" ixz="0" iyy="1775.34327132" iyz="0" izz="574.3889"/>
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
  <link name="pendulum">
    <inertial>
      <origin xyz="0 0 -0.1126" rpy="0 0 0"/>
      <mass value="49.44"/>
      <inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0.350546648276"/>
    </inertial>
    <visual>
      <origin xyz="0 0 -0.1126" rpy="0 0 0"/>
      <geometry><sphere radius="0.06"/></geometry>
      <material name="bob"><color rgba="0.2 0.5 0.95 1"/></material>
    </visual>
  </link>
  <joint name="tank_pivot" type="floating">
    <parent link="core"/>
    <child link="pendulum"/>
    <origin xyz="0 0 1.40763" rpy="0 0 0"/>
  </joint>
  <slosh joint="tank_pivot" model="pendulum" stiffness="54.74 54.74 0" damping="4.569 4.569 4.569"/>
  <link name="fixed_propellant">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="95.56"/>
      <inertia ixx="1.0281" ixy="0" ixz="0" iyy="1.0281" iyz="0" izz="0.677553351724"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.29847" rpy="0 0 0"/>
      <geometry><sphere radius="0.3556"/></geometry>
      <material name="tank"><color rgba="0.8 0.85 0.9 0.35"/></material>
    </visual>
  </link>
  <joint name="fixed_propellant_mount" type="fixed">
    <parent link="core"/>
    <child link="fixed_propellant"/>
    <origin xyz="0 0 1.1777" rpy="0 0 0"/>
  </joint>
</robot>
