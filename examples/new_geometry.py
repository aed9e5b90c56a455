"""A new multi-tank geometry, written as URDF: a core with three propellant tanks 120 deg apart, each
a pendulum (the tank's moving fluid) on a damped spherical pivot. Then its nutation time constant at
30 rpm, by the linearisation and by a simulation with an exponential fit.

    python examples/new_geometry.py        # writes three_tanks.urdf in the current folder

The convention (docs/urdf.md): the root link is the core body; a `floating` joint carries a slosh
body, and a top-level <slosh joint=... model="pendulum|slug" stiffness=... damping=.../> says what it
is (N m/rad and N m s/rad about the pivot's x, y, z). Masses kg, lengths m, inertias kg m^2.
"""
import math

import slosh_pin as sp


def tank(i: int, angle_deg: float, radius=0.6, height=0.5, arm=0.3, mass=80.0, damping=40.0) -> str:
    c, s = math.cos(math.radians(angle_deg)), math.sin(math.radians(angle_deg))
    return f"""
  <link name="tank{i}_fluid">
    <inertial>
      <origin xyz="{arm * c:.6f} {arm * s:.6f} 0"/>   <!-- pivot -> fluid CM: radial, outward -->
      <mass value="{mass}"/>
      <inertia ixx="2" ixy="0" ixz="0" iyy="2" iyz="0" izz="2"/>
    </inertial>
  </link>
  <joint name="tank{i}_pivot" type="floating">
    <parent link="core"/>
    <child link="tank{i}_fluid"/>
    <origin xyz="{radius * c:.6f} {radius * s:.6f} {height}"/>
  </joint>
  <slosh joint="tank{i}_pivot" model="pendulum" stiffness="0 0 0" damping="{damping} {damping} {damping}"/>"""


URDF = f"""<?xml version="1.0"?>
<robot name="three_tanks">
  <link name="core">
    <inertial>
      <origin xyz="0 0 0.5"/>
      <mass value="960"/>
      <inertia ixx="796.8" ixy="0" ixz="0" iyy="796.8" iyz="0" izz="399.6"/>
    </inertial>
  </link>{"".join(tank(i, 120 * i) for i in range(3))}
</robot>
"""

with open("three_tanks.urdf", "w") as f:
    f.write(URDF)
sm = sp.load("three_tanks.urdf")
print(f"{sm.name}: {len(sm.slosh)} slosh bodies ({', '.join(j.name for j in sm.slosh)})")
lin = sp.time_constant(sm, 30)
sim = sp.time_constant(sm, 30, method="simulate", duration=120.0)
print(f"30 rpm: linear tau = {lin.tau_s:.2f} s, simulated tau = {sim.tau_s:.2f} s "
      f"(nutation frequency {lin.frequency_rad_s:.4f} rad/s)")
