<?xml version="1.0"?>
<!--
FUSE spacecraft, separation: spherical-slug model, London 2001 Table 2 (60 rpm).
Written by slosh_pin.stacks; do not edit. Origin at the system CM, z along spin.
 Ispin = 500, IT = 1450 kg m^2 (Table 2); Houghton's time constant 826 s
 Iss = 0.85289 kg m^2: NOT given in the paper; derived by inverting Flatley's
   tau_min = 2 IT^2/(Iss w (IT - Ispin)) on Houghton's three time constants (mean; they agree to 0.04%)
 damping = c_F = Iss Ispin w / IT at 60 rpm = 1.84789 N m s/rad
 stack mass 1000 kg and slug mass 10 kg are placeholders (not in the paper): with the
   slug at the system CM they do not enter the rotational dynamics.
-->
<robot name="fuse_separation">
  <link name="core">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="990"/>
      <inertia ixx="1449.14710589" ixy="0" ixz="0" iyy="1449.14710589" iyz="0" izz="499.147105888"/>
    </inertial>
  </link>
  <link name="slug">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="10"/>
      <inertia ixx="0.852894112345" ixy="0" ixz="0" iyy="0.852894112345" iyz="0" izz="0.852894112345"/>
    </inertial>
  </link>
  <joint name="slug_pivot" type="floating">
    <parent link="core"/>
    <child link="slug"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
  </joint>
  <slosh joint="slug_pivot" model="slug" stiffness="0" damping="1.84789370871"/>
</robot>
