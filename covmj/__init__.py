"""covmj: multi-robot coverage with reciprocal collision avoidance on MuJoCo physics.

Importing covmj has no side effects: it never sets ``MUJOCO_GL``. For headless video set
``MUJOCO_GL=egl`` (or ``osmesa``) in your environment before importing mujoco.
"""

from covmj.specs import SPECS, ModelSpec, spec

__all__ = ["SPECS", "ModelSpec", "spec"]
__version__ = "0.1.0"
