"""hydrosize: size, identify and control pump-controlled single-rod hydraulic actuators.

The library API — ``load_case``, and every stage's run function and result:
``simulate``, ``size_valves``, ``identify_plants``, ``design_qft``, ``run_closed_loop``,
``verify_design``, ``calibrate_model``, ``run_codesign`` — is imported lazily, so the
command line starts fast for ``--version``, ``validate`` and ``schema``. No run function
has a module's name (``hydrosize.verify`` is the package, ``hydrosize.verify_design`` its runner).
"""
# The command line's Ctrl-C and SIGTERM handler goes in first, before the imports
# (importlib.metadata's alone take 35 ms): a signal during start-up is then
# acted on like any other, not a KeyboardInterrupt traceback from inside an import.
# A library import leaves the process's handlers alone (hydrosize.interrupts).
import hydrosize.interrupts as _interrupts

if _interrupts.launched_as_the_command():
    _interrupts.install()

from importlib.metadata import PackageNotFoundError, version as _version  # noqa: E402

try:
    __version__ = _version("hydrosize")
except PackageNotFoundError:  # running from a source tree that is not installed
    __version__ = "0.0.0+unknown"

# The spec entry points, and every registered stage's run function and result type: named by the
# registry (``module:attribute``, loaded on first use, like its runners), as collecting it at import
# would cost every import of a subpackage.
from hydrosize.lazy import exports as _exports  # noqa: E402

__getattr__, __dir__, _ = _exports(__name__, {"CaseSpec": ".specs", "LoadedCase": ".specs", "load_case": ".specs"},
                                   more="hydrosize.stages:exports")


# numba's on-disk cache (``cache=True``) is keyed on each jitted function's own file, not on what it
# inlines: after an edit of the parameter layout or the right-hand side, an unchanged integrator
# module would load machine code that reads the old indices. So the cache is dropped whenever any
# kernel source changes (a hash of them all, kept beside the cache).
_KERNEL_SOURCES = ("circuits/layout.py", "circuits/components.py", "circuits/rhs.py", "sim/integrate.py",
                   "sim/implicit.py", "sim/rkc.py", "closedloop/kernel.py", "qft/bounds.py")


def _drop_stale_kernel_cache(root=None):
    import hashlib
    from pathlib import Path

    root = Path(root) if root is not None else Path(__file__).resolve().parent
    digest = hashlib.sha256()
    for name in _KERNEL_SOURCES:
        try:
            digest.update((root / name).read_bytes())
        except OSError:
            return
    marker = root / "__pycache__" / "numba-kernel-sources.sha256"
    try:
        if marker.is_file() and marker.read_text() == digest.hexdigest():
            return
        stale = [path for name in _KERNEL_SOURCES for pattern in ("*.nbi", "*.nbc")
                 for path in ((root / name).parent / "__pycache__").glob(pattern)]
        import os

        elsewhere = os.environ.get("NUMBA_CACHE_DIR")
        if elsewhere:  # numba's cache kept apart: its folders name the source path
            stale += [path for pattern in ("*.nbi", "*.nbc") for path in Path(elsewhere).rglob(pattern)
                      if "hydrosize" in str(path.parent)]
        for path in stale:
            path.unlink(missing_ok=True)
        marker.parent.mkdir(exist_ok=True)
        partial = marker.with_name(f"{marker.name}.{os.getpid()}.tmp")
        partial.write_text(digest.hexdigest())
        os.replace(partial, marker)  # a concurrent reader sees the old record or the new, never half
    except OSError:  # a read-only install: numba's user-wide cache is used then, and not checked
        pass


_drop_stale_kernel_cache()
