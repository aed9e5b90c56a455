"""The optional C kernels (slosh_pin/_kernels.c); everything else is in pyproject.toml.

Built when a C compiler is there (``optional=True``: without one the install goes on and slosh_pin
runs its pure-Python path, the same arithmetic; ``slosh_pin.kernels.COMPILED`` says which).
"""
from setuptools import Extension, setup

setup(ext_modules=[Extension("slosh_pin._kernels", ["slosh_pin/_kernels.c"], optional=True,
                             # no fused multiply-add: the same roundings as the Python path
                             extra_compile_args=["-O2", "-ffp-contract=off"])])
