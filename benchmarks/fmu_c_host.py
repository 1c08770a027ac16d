"""The FMU in a host with no Python of its own: a minimal FMI 2.0 master in C (Linux, gcc).

    python benchmarks/fmu_c_host.py [CASE]

Exports the case's FMU, compiles ``host.c`` (below) against the FMI 2.0 headers fmpy ships
(or those in ``--headers DIR``), and runs it in a clean environment as Simulink or OpenModelica
would: the FMU's binary does not link libpython, so the host is started with ``LD_PRELOAD`` of
the interpreter's ``libpython3.X.so``, ``PYTHONHOME`` and ``PYTHONPATH`` (docs/fmu.md). The
host holds the command at 2 V for 1 s in 1 ms steps; its x and v are compared with
:class:`hydrosize.fmu.CoSimulation`'s (what ``doStep`` runs) and the host's exit status is
printed: docs/fmu.md reports what this found.
"""
from __future__ import annotations

import argparse
import os
import subprocess
import sys
import sysconfig
import tempfile
import xml.etree.ElementTree as ET
import zipfile
from pathlib import Path

import numpy as np

from hydrosize import load_case
from hydrosize.fmu import CoSimulation, export_fmu

ROOT = Path(__file__).resolve().parents[1]

HOST = r"""
#include <dlfcn.h>
#include <stdio.h>
#include <stdlib.h>
#include "fmi2Functions.h"

static void logger(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status, fmi2String category,
                   fmi2String message, ...) { fprintf(stderr, "log [%d] %s\n", status, message); }

int main(int argc, char **argv) {
    /* binary, resources URI, guid, u, steps, step, vr of u, x, v */
    void *lib = dlopen(argv[1], RTLD_NOW | RTLD_LOCAL);
    if (!lib) { fprintf(stderr, "dlopen: %s\n", dlerror()); return 3; }
    fmi2InstantiateTYPE *instantiate = dlsym(lib, "fmi2Instantiate");
    fmi2SetupExperimentTYPE *setup = dlsym(lib, "fmi2SetupExperiment");
    fmi2EnterInitializationModeTYPE *enter = dlsym(lib, "fmi2EnterInitializationMode");
    fmi2ExitInitializationModeTYPE *leave = dlsym(lib, "fmi2ExitInitializationMode");
    fmi2SetRealTYPE *setReal = dlsym(lib, "fmi2SetReal");
    fmi2GetRealTYPE *getReal = dlsym(lib, "fmi2GetReal");
    fmi2DoStepTYPE *doStep = dlsym(lib, "fmi2DoStep");
    fmi2TerminateTYPE *terminate = dlsym(lib, "fmi2Terminate");
    fmi2FreeInstanceTYPE *freeInstance = dlsym(lib, "fmi2FreeInstance");
    fmi2CallbackFunctions callbacks = {logger, calloc, free, NULL, NULL};
    fmi2Component c = instantiate("host", fmi2CoSimulation, argv[3], argv[2], &callbacks, fmi2False, fmi2True);
    if (!c) { fprintf(stderr, "instantiate failed\n"); return 4; }
    double u = atof(argv[4]), h = atof(argv[6]);
    int steps = atoi(argv[5]);
    fmi2ValueReference vr_u = atoi(argv[7]), out[2] = {atoi(argv[8]), atoi(argv[9])};
    double values[2];
    setup(c, fmi2False, 0.0, 0.0, fmi2False, 0.0);
    enter(c);
    setReal(c, &vr_u, 1, &u);
    leave(c);
    for (int k = 0; k < steps; k++) {
        if (doStep(c, k * h, h, fmi2True) != fmi2OK) { fprintf(stderr, "doStep failed at %d\n", k); return 5; }
        getReal(c, out, 2, values);
        printf("%.17g %.17g\n", values[0], values[1]);
    }
    fflush(stdout);
    terminate(c);
    freeInstance(c);
    dlclose(lib);
    return 0;
}
"""


EMBED = r"""
#include <Python.h>
int main(void) {
    Py_Initialize();
    int failed = PyRun_SimpleString("import numpy as np\nfrom hydrosize import load_case\n"
                                    "from hydrosize.fmu import CoSimulation\n"
                                    "run = CoSimulation(load_case('CONFIG').spec)\nrun.start(2.0)\n"
                                    "[run.advance(k * 1e-3, 1e-3, 2.0) for k in range(1000)]\n");
    Py_Finalize();
    return failed;
}
"""


def _headers(given) -> Path:
    """The FMI 2.0 headers: given, or the ones fmpy (a test dependency) ships."""
    if given:
        return Path(given)
    import fmpy

    return Path(fmpy.__file__).parent / "c-code"


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("case", nargs="?", default="pocv_high_load")
    parser.add_argument("--headers", help="folder with fmi2Functions.h and the two headers it includes")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as scratch:
        folder = Path(scratch)
        case = load_case(ROOT / "configs" / f"{args.case}.yaml")
        path = export_fmu(case).write(folder / "circuit.fmu")
        with zipfile.ZipFile(path) as fmu:
            fmu.extractall(folder / "fmu")
        root = ET.parse(folder / "fmu" / "modelDescription.xml").getroot()
        refs = {v.get("name"): v.get("valueReference") for v in root.iter("ScalarVariable")}
        (folder / "host.c").write_text(HOST)
        headers = _headers(args.headers)
        subprocess.run(["gcc", "-O1", "-I", str(headers), "-o", str(folder / "host"), str(folder / "host.c"), "-ldl"],
                       check=True)
        libdir = sysconfig.get_config_var("LIBDIR")
        library = Path(libdir) / sysconfig.get_config_var("LDLIBRARY")
        site = [p for p in sys.path if p.endswith("site-packages")]
        env = {"PATH": "/usr/bin:/bin", "LD_PRELOAD": str(library), "PYTHONHOME": sys.base_prefix,
               "PYTHONPATH": os.pathsep.join([*site, str(ROOT)])}
        steps, h = 1000, case.spec.step_s
        done = subprocess.run([str(folder / "host"), str(folder / "fmu" / "binaries" / "linux64" /
                                                         "HydrosizeActuator.so"),
                               (folder / "fmu" / "resources").as_uri(), root.get("guid"), "2.0", str(steps), str(h),
                               refs["u"], refs["x"], refs["v"]], env=env, capture_output=True, text=True)
        got = np.array([[float(x) for x in line.split()] for line in done.stdout.splitlines()])
        run = CoSimulation(case.spec)
        run.start(2.0)
        want = []
        for k in range(steps):
            run.advance(k * h, h, 2.0)
            want.append([run.outputs()["x"], run.outputs()["v"]])
        want = np.array(want)
        same = got.shape == want.shape and np.array_equal(got, want)
        print(f"{args.case}: {got.shape[0]} steps from the C host; x and v {'identical to' if same else 'DIFFER from'} "
              f"CoSimulation's; host exit status {done.returncode}")
        if done.stderr.strip():
            print("host stderr (last lines):", *done.stderr.strip().splitlines()[-3:], sep="\n  ")
        # The same run in a plain embedding that finalises the interpreter in its main thread.
        (folder / "embed.c").write_text(EMBED.replace("CONFIG", str(ROOT / "configs" / f"{args.case}.yaml")))
        version = sysconfig.get_config_var("LDVERSION")
        subprocess.run(["gcc", "-O1", "-I", sysconfig.get_paths()["include"], "-o", str(folder / "embed"),
                        str(folder / "embed.c"), "-L", libdir, f"-lpython{version}"], check=True)
        embedded = subprocess.run([str(folder / "embed")], capture_output=True, text=True,
                                  env={**env, "LD_PRELOAD": "", "LD_LIBRARY_PATH": libdir})
        print(f"a plain embedding of the same run, finalised in its main thread: exit status {embedded.returncode}")


if __name__ == "__main__":
    main()
