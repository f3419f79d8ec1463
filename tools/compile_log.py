"""Where the test suite's compile time goes: every Numba compile, in every process.

    .venv/bin/python tools/compile_log.py install   # a .pth in the venv loads the listener
    HEAVYHAUL_COMPILE_LOG=/tmp/compiles.tsv make test
    .venv/bin/python tools/compile_log.py report /tmp/compiles.tsv
    .venv/bin/python tools/compile_log.py uninstall

With the log's variable set, every Python process of the venv imports Numba at start,
so the four tests that check that ``heavyhaul --help`` and ``import heavyhaul`` start
without it fail; without the variable the listener does nothing. Each line of the log: time, pid, seconds, the test running
(``PYTEST_CURRENT_TEST``, inherited by a test's subprocesses) and the outermost function
compiled with its argument types; compiles under a second are left out.
"""

from __future__ import annotations

import os
import sys
import sysconfig
import time
from collections import defaultdict
from pathlib import Path

PTH = Path(sysconfig.get_paths()["purelib"]) / "zz_heavyhaul_compile_log.pth"


def listen() -> None:
    """Append each outermost compile of this process to ``$HEAVYHAUL_COMPILE_LOG``."""
    path = os.environ.get("HEAVYHAUL_COMPILE_LOG")
    if not path:
        return
    from numba.core import event

    depth, start, name = [0], [0.0], [""]

    class Listener(event.Listener):
        def on_start(self, ev):
            if depth[0] == 0:
                start[0] = time.perf_counter()
                d = ev.data or {}
                f = getattr(d.get("dispatcher"), "py_func", None)
                name[0] = (f"{f.__module__}.{f.__qualname__}" if f else "?") + " " + \
                    str(d.get("args", ""))[:200]
            depth[0] += 1

        def on_end(self, ev):
            depth[0] -= 1
            dt = time.perf_counter() - start[0]
            if depth[0] == 0 and dt > 1.0:
                test = os.environ.get("PYTEST_CURRENT_TEST", "-")
                with open(path, "a") as fh:
                    fh.write(f"{time.time():.0f}\t{os.getpid()}\t{dt:.1f}\t{test}\t{name[0]}\n")

    event.register("numba:compile", Listener())


def report(path: str) -> None:
    """Seconds of compiling per function (generated modules by kind) and per test file."""
    per_kernel, per_file = defaultdict(float), defaultdict(float)
    for line in Path(path).read_text().splitlines():
        _t, _pid, dt, test, what = line.split("\t")
        fn = what.split(" ")[0]
        if fn.startswith("heavyhaul_kernels."):  # one generated module per chain structure
            fn = "generated " + fn.split(".")[1].split("_")[0] + "." + fn.split(".")[-1]
        per_kernel[fn] += float(dt)
        per_file[test.split("::")[0]] += float(dt)
    for title, table in (("function", per_kernel), ("test file", per_file)):
        print(f"\nseconds  {title}")
        for k, v in sorted(table.items(), key=lambda kv: -kv[1]):
            print(f"{v:7.1f}  {k}")
    print(f"{sum(per_kernel.values()):7.1f}  in all")


if __name__ == "__main__":
    cmd = sys.argv[1] if len(sys.argv) > 1 else ""
    if cmd == "install":
        here = Path(__file__).resolve().parent
        PTH.write_text(f"import sys; sys.path.append({str(here)!r}); import compile_log; "
                       "compile_log.listen()\n")
        print(f"listener installed: {PTH}")
    elif cmd == "uninstall":
        PTH.unlink(missing_ok=True)
        print(f"listener removed: {PTH}")
    elif cmd == "report" and len(sys.argv) == 3:
        report(sys.argv[2])
    else:
        sys.exit(__doc__)
