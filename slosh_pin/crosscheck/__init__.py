"""Independent cross-checks of slosh_pin (tests and benchmarks use them; the library never does).

:mod:`slosh_pin.crosscheck.mjcf`: the same stack in MuJoCo, converted from our URDF convention (the
``crosscheck`` extra: ``pip install 'slosh_pin[crosscheck]'`` brings MuJoCo).
"""
