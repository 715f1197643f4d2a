"""The default resolution is converged for every species preset (docs/model.md §6)."""

from __future__ import annotations

import subprocess
import sys

import pytest

from superhelix_ros.model import Resolution, definiteness_limit, preset, species_names, swim


@pytest.mark.slow
@pytest.mark.parametrize("name", species_names())
@pytest.mark.parametrize("chi", [1, -1])
def test_default_resolution_is_converged_to_a_tenth_of_a_percent(name, chi):
    gait = preset(name, chi)
    base = swim(gait)
    res = base.resolution
    modes = min(int(res.modes * 1.3) + 1, definiteness_limit(base.eps))
    finer = Resolution(modes, int(res.panels * 1.3) + 1, res.order, res.time_samples + 2)
    fine = swim(gait, resolution=finer)
    assert abs(base.U_tilde / fine.U_tilde - 1) < 1e-3
    assert abs(base.eta / fine.eta - 1) < 1e-3


def test_physics_core_imports_no_ros():
    code = ("import sys, superhelix_ros.model, superhelix_ros.cli; "
            "bad = [m for m in sys.modules if m.split('.')[0] in ('rclpy', 'rosidl_runtime_py')]; "
            "print(bad); sys.exit(1 if bad else 0)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, out.stdout + out.stderr
