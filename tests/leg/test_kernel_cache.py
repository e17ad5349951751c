"""The leg's numba cache follows every edit of the package: a cached kernel that inlined a
kernel of another file runs the new code after only that other file changed (numba alone
checks a cached kernel against its own file and kept the old code). A copy of the package
with two added modules is compiled, edited and run again in fresh processes."""

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

import cosim.leg

pytestmark = pytest.mark.slow

CALLEE = "from .jit import kernel\n\n\n@kernel\ndef value():\n    return {value}\n"
CALLER = "from .jit import kernel\nfrom .probe_callee import value\n\n\n@kernel\ndef call():\n    return value() + 0.5\n"


def _call(root: Path) -> float:
    env = {k: v for k, v in os.environ.items() if k not in ("NUMBA_CACHE_DIR", "NUMBA_DISABLE_JIT")}
    result = subprocess.run([sys.executable, "-c", "from legcopy.probe_caller import call; print(call())"],
                            cwd=root, env=env, capture_output=True, text=True, check=True)
    return float(result.stdout)


def test_a_kernel_edit_reaches_the_cached_kernels_that_inlined_it(tmp_path):
    package = tmp_path / "legcopy"
    shutil.copytree(Path(cosim.leg.__file__).parent, package, ignore=shutil.ignore_patterns("__pycache__"))
    (package / "probe_callee.py").write_text(CALLEE.format(value="1.0"))
    (package / "probe_caller.py").write_text(CALLER)
    assert _call(tmp_path) == 1.5
    assert _call(tmp_path) == 1.5  # from the cache
    caller_stamp = (package / "probe_caller.py").stat().st_mtime_ns
    (package / "probe_callee.py").write_text(CALLEE.format(value="2.0"))
    assert (package / "probe_caller.py").stat().st_mtime_ns == caller_stamp
    assert _call(tmp_path) == 2.5
    caches = list((package / "__pycache__").glob("leg-kernels-*"))  # the old one removed
    assert len(caches) == 1 and any(caches[0].rglob("probe_caller.call-*.nbi"))
