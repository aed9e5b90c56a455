"""A small design study: how the Triana pendulum's pivot damping sets the nutation time constant at
60 rpm (linear, 12 values on a log scale), and the damping that grows the nutation fastest.

    python examples/design_study.py
"""
import slosh_pin as sp

sm = sp.load("triana_pendulum")
rows = sp.sweep(sm, {"tank_pivot.damping": "0.5:100:12:log"}, rpm=60.0, workers=1)
print(f"{'damping, N m s/rad':>20}  {'tau, s':>9}")
for r in rows:
    print(f"{r['tank_pivot.damping']:20.3f}  {r['tau_s']:9.1f}")
worst = min((r for r in rows if not r["error"]), key=lambda r: r["tau_s"])
print(f"fastest growth: tau = {worst['tau_s']:.1f} s at damping {worst['tank_pivot.damping']:.3f} N m s/rad "
      f"(the URDF's {sm.joint('tank_pivot').damping[0]:g} gives {sp.time_constant(sm, 60).tau_s:.1f} s)")
