"""The result of a simulation: a plain dataclass of arrays, saved and loaded as ``.npz``."""
from __future__ import annotations

from dataclasses import asdict, dataclass, fields
from pathlib import Path

import numpy as np

from .errors import SloshModelError


@dataclass
class History:
    """Sampled states of one run (SI units, world frame unless noted).

    t: s; nutation: rad (spin axis vs angular momentum about the CM); spin_rate: rad/s (core body rate
    about its spin axis); energy: J (kinetic + pivot springs); momentum: N m s, angular about the CM;
    linear_momentum: kg m/s; joint_angles: rad, rotation vector of each slosh joint (n, nj, 3, joint
    frame); joint_rates: rad/s (n, nj, 3, joint frame); q, v: Pinocchio states (for replay/animation).
    spin_axis: the body-fixed spin axis (root frame); joint_names, model, source, w (rad/s), dt (s).
    """
    t: np.ndarray
    nutation: np.ndarray
    spin_rate: np.ndarray
    energy: np.ndarray
    momentum: np.ndarray
    linear_momentum: np.ndarray
    joint_angles: np.ndarray
    joint_rates: np.ndarray
    q: np.ndarray
    v: np.ndarray
    spin_axis: np.ndarray
    joint_names: tuple
    model: str
    source: str
    w: float
    dt: float
    integrator: str

    @property
    def nutation_deg(self) -> np.ndarray:
        return np.degrees(self.nutation)

    def euler_angles(self, joint: int = 0) -> np.ndarray:
        """(n, 3) roll-pitch-yaw (x-y-z fixed-axis) angles of slosh joint ``joint`` (rad), as the paper
        reports for its pendulum."""
        import pinocchio as pin
        return np.array([pin.rpy.matrixToRpy(pin.exp3(th)) for th in self.joint_angles[:, joint]])

    def save(self, path: str | Path) -> None:
        d = asdict(self)
        d["joint_names"] = np.array(self.joint_names, dtype=str)
        np.savez_compressed(path, **{k: np.asarray(val) for k, val in d.items()})

    @classmethod
    def load(cls, path: str | Path) -> "History":
        try:
            with np.load(path, allow_pickle=False) as f:
                kw = {}
                for fl in fields(cls):
                    val = f[fl.name]
                    if fl.name == "joint_names":
                        val = tuple(str(x) for x in val)
                    elif fl.name in ("model", "source", "integrator"):
                        val = str(val)
                    elif fl.name in ("w", "dt"):
                        val = float(val)
                    kw[fl.name] = val
        except (OSError, KeyError, ValueError) as e:
            raise SloshModelError(f"{path}: not a slosh_pin history file ({e})") from None
        return cls(**kw)
