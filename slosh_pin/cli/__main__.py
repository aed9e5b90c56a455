"""``python -m slosh_pin.cli``."""
from . import main

if __name__ == "__main__":  # guarded: tests import every module
    raise SystemExit(main())
