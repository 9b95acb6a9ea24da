"""PyBullet backend of the HAL: the arm, its overhead camera and a scripted demonstrator.

`sim_backend.backend.open_robot(spec, options)` builds one `SimWorld` (its own DIRECT
PyBullet client: table, backplane, the 6-DOF arm of which two joints move, the orange
fingertip ball, the pink object ball, an overhead camera) and returns it as a
`hal.registry.Robot`. Time is simulated: waiting on the robot's clock steps the physics,
so nothing here sleeps in wall time. The world doubles as ground truth (`hal.truth`).
Imports only `hal`, `pybullet` and `numpy`.
"""

import os as _os


def _import_pybullet_quietly() -> None:
    # pybullet's C code prints its build time on stderr at import; keep the CLI's stderr for
    # messages that mean something.
    try:
        saved = _os.dup(2)
    except OSError:
        import pybullet
        return
    try:
        with open(_os.devnull, "w") as devnull:
            _os.dup2(devnull.fileno(), 2)
            import pybullet  # noqa: F401
    finally:
        _os.dup2(saved, 2)
        _os.close(saved)


_import_pybullet_quietly()
