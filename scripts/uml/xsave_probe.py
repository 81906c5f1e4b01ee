#!/usr/bin/env python3
"""Measure the host's XSAVE image the way user-mode Linux meets it: through ptrace.

scripts/with-vcan decides on its xstate fix from this (standard library only: it runs
before the project's venv exists, from scripts/bootstrap too). A child stops itself under
PTRACE_TRACEME; we ask PTRACE_GETREGSET NT_X86_XSTATE with a large buffer, and the host
shortens the iovec to its whole standard-format image (11008 B on an AVX-512 + AMX Xeon,
the same as CPUID leaf 0xD subleaf 0 EBX; dmesg's "context size" is the kernel's smaller
compacted size). Then we try PTRACE_SETREGSET with the first 832 bytes only, the size of
struct _xstate, which is what a UML that does not size its buffer from the host writes: the
host refuses it wherever its image is larger (EFAULT).

Prints one line of key=value pairs, for example:
    size=11008 set832=refused(EFAULT) xfeatures_in_use=0xa3
and exits 0; on failure prints "size= error=..." and exits 1.
"""

from __future__ import annotations

import ctypes
import errno
import os
import signal
import struct
import sys

PTRACE_TRACEME = 0
PTRACE_GETREGSET = 0x4204
PTRACE_SETREGSET = 0x4205
NT_X86_XSTATE = 0x202
XSAVE_HDR_OFFSET = 512
UML_XSTATE_SIZE = 832
BUFFER = 1 << 20


class IoVec(ctypes.Structure):
    _fields_ = [("base", ctypes.c_void_p), ("len", ctypes.c_size_t)]


def probe() -> str:
    libc = ctypes.CDLL(None, use_errno=True)
    libc.ptrace.restype = ctypes.c_long
    libc.ptrace.argtypes = [ctypes.c_long, ctypes.c_long, ctypes.c_void_p, ctypes.c_void_p]
    pid = os.fork()
    if pid == 0:
        try:
            libc.ptrace(PTRACE_TRACEME, 0, None, None)
            os.kill(os.getpid(), signal.SIGSTOP)
        finally:
            os._exit(0)
    try:
        _, status = os.waitpid(pid, os.WUNTRACED)
        if not os.WIFSTOPPED(status):
            raise OSError("the ptrace child did not stop")
        buf = ctypes.create_string_buffer(BUFFER)
        iov = IoVec(ctypes.cast(buf, ctypes.c_void_p), BUFFER)
        if libc.ptrace(PTRACE_GETREGSET, pid, NT_X86_XSTATE, ctypes.byref(iov)) != 0:
            err = ctypes.get_errno()
            raise OSError(err, f"PTRACE_GETREGSET NT_X86_XSTATE: {os.strerror(err)}")
        size = iov.len
        (in_use,) = struct.unpack_from("<Q", buf.raw, XSAVE_HDR_OFFSET)
        short = IoVec(ctypes.cast(buf, ctypes.c_void_p), min(UML_XSTATE_SIZE, size))
        if libc.ptrace(PTRACE_SETREGSET, pid, NT_X86_XSTATE, ctypes.byref(short)) == 0:
            set832 = "accepted"
        else:
            err = ctypes.get_errno()
            set832 = f"refused({errno.errorcode.get(err, err)})"
        return f"size={size} set832={set832} xfeatures_in_use={in_use:#x}"
    finally:
        os.kill(pid, signal.SIGKILL)
        os.waitpid(pid, 0)


def main() -> int:
    try:
        print(probe())
    except OSError as error:
        print(f"size= error={str(error).replace(' ', '_')}")
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
