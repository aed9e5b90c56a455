"""``python -m slosh_pin``: the ``slosh-pin`` command line."""
from .cli import main

if __name__ == "__main__":  # guarded: tests import every module
    raise SystemExit(main())
