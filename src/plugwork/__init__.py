"""plugwork: plug-and-work modular robots.

The pipeline, one package per stage: ``bus`` (ESC model, virtual ring, SOEM, emulator)
-> ``topology`` (network tree) -> ``catalog`` (modules) -> ``model`` (body tree, URDF,
SRDF, MJCF, dynamics) -> ``control`` (stack of tasks) -> ``runtime`` (loop, hot-plug);
``sim`` is the MuJoCo plant, ``drawing`` the paper's application, ``app`` the command line.
"""

__version__ = "0.1.0"
