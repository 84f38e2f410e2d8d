"""Benchmarks behind `plugwork bench NAME`: each returns {key: (value, unit)}."""

from .app import bench_app
from .control import bench_control
from .ethercat import bench_ethercat
from .faults import bench_faults
from .identify import bench_identify
from .model import bench_model
from .reconfigure import bench_reconfigure

BENCHMARKS = {"app": bench_app, "model": bench_model, "control": bench_control, "reconfigure": bench_reconfigure, "ethercat": bench_ethercat,
              "faults": bench_faults, "identify": bench_identify}
