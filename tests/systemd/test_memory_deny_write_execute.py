"""MemoryDenyWriteExecute=yes does not break the daemon (numpy, OSQP, ctypes, python-can); it
leaves the compiled kernel's functions on their Python source (a JIT needs executable memory),
and says so.

No systemd PID 1 runs here, so the unit cannot be started. Instead the daemon runs under the
seccomp filter systemd installs for MemoryDenyWriteExecute= (src/shared/seccomp-util.c,
seccomp_memory_deny_write_execute): EPERM for mmap() with PROT_WRITE|PROT_EXEC, for
mprotect()/pkey_mprotect() adding PROT_EXEC, and for shmat() with SHM_EXEC. The filter is set
up in the child between fork and exec, after PR_SET_NO_NEW_PRIVS, as systemd does.
"""

from __future__ import annotations

import ctypes
import os
import platform
import signal
import struct
import subprocess
import sys
from pathlib import Path

import pytest

from fwid.config.keys import TEST_KEY_DIR

REPO = Path(__file__).resolve().parents[2]

# struct sock_filter / sock_fprog (linux/filter.h), seccomp_data offsets (linux/seccomp.h).
_LD_W_ABS, _JEQ_K, _JSET_K, _AND_K, _RET_K = 0x20, 0x15, 0x45, 0x54, 0x06
_RET_ALLOW, _RET_ERRNO = 0x7FFF0000, 0x00050000
_EPERM = 1
_PR_SET_NO_NEW_PRIVS, _PR_SET_SECCOMP, _SECCOMP_MODE_FILTER = 38, 22, 2
_PROT_WRITE, _PROT_EXEC, _SHM_EXEC = 0x2, 0x4, 0o100000
_OFFSET_NR, _OFFSET_ARCH, _OFFSET_ARG2_LOW = 0, 4, 16 + 2 * 8

# (AUDIT_ARCH_*, {syscall: number}) per machine.
_ARCHES = {
    "x86_64": (0xC000003E, {"mmap": 9, "mprotect": 10, "shmat": 30, "pkey_mprotect": 329}),
    "aarch64": (0xC00000B7, {"mmap": 222, "mprotect": 226, "shmat": 196,
                             "pkey_mprotect": 288}),
}


class _SockFilter(ctypes.Structure):
    _fields_ = [("code", ctypes.c_uint16), ("jt", ctypes.c_uint8), ("jf", ctypes.c_uint8),
                ("k", ctypes.c_uint32)]


class _SockFprog(ctypes.Structure):
    _fields_ = [("len", ctypes.c_ushort), ("filter", ctypes.POINTER(_SockFilter))]


def _mdwe_program() -> list[tuple[int, int, int, int]]:
    """The filter as (code, jt, jf, k); jumps are by label, resolved to forward offsets."""
    arch, numbers = _ARCHES[platform.machine()]
    program: list[tuple] = [
        # label, code, jump if true, jump if false, k
        ("", _LD_W_ABS, None, None, _OFFSET_ARCH),
        ("", _JEQ_K, None, "allow", arch),            # another ABI: not this filter's job
        ("", _LD_W_ABS, None, None, _OFFSET_NR),
        ("", _JEQ_K, "mmap", None, numbers["mmap"]),
        ("", _JEQ_K, "exec", None, numbers["mprotect"]),
        ("", _JEQ_K, "exec", None, numbers["pkey_mprotect"]),
        ("", _JEQ_K, "shm", None, numbers["shmat"]),
        ("", _RET_K, None, None, _RET_ALLOW),
        ("mmap", _LD_W_ABS, None, None, _OFFSET_ARG2_LOW),    # prot
        ("", _AND_K, None, None, _PROT_WRITE | _PROT_EXEC),
        ("", _JEQ_K, "deny", "allow", _PROT_WRITE | _PROT_EXEC),
        ("exec", _LD_W_ABS, None, None, _OFFSET_ARG2_LOW),    # prot
        ("", _JSET_K, "deny", "allow", _PROT_EXEC),
        ("shm", _LD_W_ABS, None, None, _OFFSET_ARG2_LOW),     # shmflg
        ("", _JSET_K, "deny", "allow", _SHM_EXEC),
        ("deny", _RET_K, None, None, _RET_ERRNO | _EPERM),
        ("allow", _RET_K, None, None, _RET_ALLOW),
    ]
    labels = {label: index for index, (label, *_) in enumerate(program) if label}

    def offset(target: str | None, index: int) -> int:
        if target is None:
            return 0
        assert labels[target] > index, "BPF jumps only go forward"
        return labels[target] - index - 1

    return [(code, offset(jt, i), offset(jf, i), k)
            for i, (_, code, jt, jf, k) in enumerate(program)]


def _install_filter(fprog: _SockFprog) -> None:
    libc = ctypes.CDLL(None, use_errno=True)
    if libc.prctl(_PR_SET_NO_NEW_PRIVS, 1, 0, 0, 0) != 0:
        os._exit(120)
    if libc.prctl(_PR_SET_SECCOMP, _SECCOMP_MODE_FILTER, ctypes.byref(fprog), 0, 0) != 0:
        os._exit(121)


def _run_filtered(code: str, timeout: float = 300.0) -> subprocess.CompletedProcess[str]:
    instructions = _mdwe_program()
    array = (_SockFilter * len(instructions))(*[_SockFilter(*i) for i in instructions])
    fprog = _SockFprog(len(instructions), ctypes.cast(array, ctypes.POINTER(_SockFilter)))
    return subprocess.run([sys.executable, "-c", code], cwd=REPO, capture_output=True,
                          text=True, timeout=timeout, preexec_fn=lambda: _install_filter(fprog))


pytestmark = pytest.mark.skipif(platform.machine() not in _ARCHES,
                                reason=f"syscall numbers not tabled for {platform.machine()}")

_PROBE = """
import mmap, ctypes, sys
try:
    mmap.mmap(-1, 4096, prot=mmap.PROT_READ | mmap.PROT_WRITE | mmap.PROT_EXEC)
except PermissionError:
    print("W+X refused")
m = mmap.mmap(-1, 4096, prot=mmap.PROT_READ | mmap.PROT_WRITE)
libc = ctypes.CDLL(None, use_errno=True)
address = ctypes.addressof(ctypes.c_char.from_buffer(m))
print("mprotect X", libc.mprotect(ctypes.c_void_p(address), 4096, 5), ctypes.get_errno())
"""

# Everything the daemon loads and does, short of the bus: the controller with its OSQP
# problem, a few MPC solves on a manoeuvre-like state, numpy/BLAS, ctypes callbacks (libffi
# closures), python-can and cantools with the DBC.
_DAEMON_WORKLOAD = """
import ctypes, gc
import numpy as np
import can, cantools, osqp, scipy.sparse as sparse
from fwid.dbc import DBC_PATH
cantools.database.load_file(DBC_PATH)
a = np.random.default_rng(0).normal(size=(200, 200)); (a @ a.T).sum(); np.linalg.eigh(a @ a.T)
callback = ctypes.CFUNCTYPE(ctypes.c_int, ctypes.c_int)(lambda x: x + 1)
assert callback(41) == 42
problem = osqp.OSQP()
problem.setup(sparse.csc_matrix(np.eye(4)), -np.ones(4), sparse.csc_matrix(np.eye(4)),
              np.zeros(4), np.ones(4), verbose=False)
assert problem.solve().info.status == "solved"
import fwid.daemon.cli, daemon.service, daemon.tick
from fwid.config.vehicle import CONFIG_DIR, load_vehicle
from fwid.daemon.core.controller import StabilityController
from fwid.daemon.core.tuning import load_tuning
tuning = load_tuning(CONFIG_DIR / "controller.yaml")
assert tuning.kernel.value == "compiled"
controller = StabilityController(load_vehicle(), tuning)
assert controller.kernel.value == "python", controller.kernel
assert "executable memory" in controller.kernel_unavailable, controller.kernel_unavailable
gc.collect()
print("workload ok")
"""


def test_the_filter_refuses_write_execute_memory():
    """Control: the emulated filter is in force (W+X mmap and mprotect(PROT_EXEC) refused)."""
    result = _run_filtered(_PROBE, timeout=60)
    assert result.returncode == 0, result.stderr
    assert "W+X refused" in result.stdout, result.stdout
    assert "mprotect X -1 1" in result.stdout, result.stdout   # EPERM


def test_daemon_workload_runs_without_write_execute_memory():
    result = _run_filtered(_DAEMON_WORKLOAD)
    assert result.returncode == 0, result.stderr[-3000:]
    assert "workload ok" in result.stdout


def test_daemon_process_runs_under_the_filter(abstract_notify_listener, tmp_path):
    """The daemon itself (python -m fwid.daemon.cli) starts, loops and stops under the filter."""
    instructions = _mdwe_program()
    array = (_SockFilter * len(instructions))(*[_SockFilter(*i) for i in instructions])
    fprog = _SockFprog(len(instructions), ctypes.cast(array, ctypes.POINTER(_SockFilter)))
    log_path = tmp_path / "daemon.log"
    with log_path.open("wb") as log:
        daemon = subprocess.Popen(
            [sys.executable, "-m", "fwid.daemon.cli", "--channel", "fwidtest0"], cwd=REPO,
            stdout=log, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL,
            env={**os.environ, "NOTIFY_SOCKET": abstract_notify_listener.address,
                 "WATCHDOG_USEC": "600000", "CREDENTIALS_DIRECTORY": str(TEST_KEY_DIR),
                 "STATE_DIRECTORY": str(tmp_path / "state")},
            preexec_fn=lambda: _install_filter(fprog))
    try:
        assert abstract_notify_listener.wait_for("WATCHDOG=1", timeout=60), log_path.read_text()
        daemon.send_signal(signal.SIGTERM)
        assert daemon.wait(timeout=10) == 0, log_path.read_text()
    finally:
        if daemon.poll() is None:
            daemon.kill()
            daemon.wait()
    text = log_path.read_text()
    assert "Traceback" not in text
    assert "kernel: the Python source (same results, slower)" in text, text


def test_filter_layout():
    """Every instruction is a valid struct sock_filter."""
    for code, jt, jf, k in _mdwe_program():
        struct.pack("HBBI", code, jt, jf, k)
