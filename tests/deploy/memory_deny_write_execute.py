"""Load the daemon's native dependencies under systemd's MemoryDenyWriteExecute= rules.

systemd (up to 252 always, later where the kernel lacks PR_SET_MDWE) enforces the option with
a seccomp filter that fails with EPERM: mmap() asking for PROT_WRITE|PROT_EXEC, mprotect() and
pkey_mprotect() adding PROT_EXEC, shmat() with SHM_EXEC. This script installs the same filter
on itself (x86-64 only), then imports and exercises what the daemon loads, so a dependency that
needs executable writable memory (a JIT, an executable stack) fails here rather than on the
shop-floor PC. Run by tests/deploy/test_deploy_memory_protection.py; prints "ok" on success.
"""

from __future__ import annotations

import ctypes
import mmap
import sys

BPF_LD_W_ABS = 0x20
BPF_JEQ_K = 0x15
BPF_JSET_K = 0x45
BPF_AND_K = 0x54
BPF_RET_K = 0x06
SECCOMP_RET_ALLOW = 0x7FFF0000
SECCOMP_RET_EPERM = 0x00050000 | 1
AUDIT_ARCH_X86_64 = 0xC000003E
NR_MMAP, NR_MPROTECT, NR_SHMAT, NR_PKEY_MPROTECT = 9, 10, 30, 329
PROT_WRITE, PROT_EXEC, SHM_EXEC = 0x2, 0x4, 0o100000
ARCH_OFFSET, NR_OFFSET, ARG2_OFFSET = 4, 0, 16 + 2 * 8  # struct seccomp_data, low 32 bits
PR_SET_NO_NEW_PRIVS, PR_SET_SECCOMP, SECCOMP_MODE_FILTER = 38, 22, 2


class SockFilter(ctypes.Structure):
    _fields_ = (
        ("code", ctypes.c_uint16),
        ("jt", ctypes.c_uint8),
        ("jf", ctypes.c_uint8),
        ("k", ctypes.c_uint32),
    )


class SockFprog(ctypes.Structure):
    _fields_ = (("len", ctypes.c_ushort), ("filter", ctypes.POINTER(SockFilter)))


Instruction = tuple[int, int, str | None, str | None]


def assemble(program: list[tuple[str | None, Instruction]]) -> list[SockFilter]:
    """Resolves jump labels (None: fall through) into BPF's relative jump offsets."""
    where = {label: index for index, (label, _) in enumerate(program) if label}

    def offset(target: str | None, index: int) -> int:
        return 0 if target is None else where[target] - index - 1

    return [
        SockFilter(code, offset(jt, i), offset(jf, i), k)
        for i, (_, (code, k, jt, jf)) in enumerate(program)
    ]


def memory_deny_write_execute_filter() -> list[SockFilter]:
    return assemble(
        [
            (None, (BPF_LD_W_ABS, ARCH_OFFSET, None, None)),
            (None, (BPF_JEQ_K, AUDIT_ARCH_X86_64, None, "allow")),
            (None, (BPF_LD_W_ABS, NR_OFFSET, None, None)),
            (None, (BPF_JEQ_K, NR_MMAP, "mmap", None)),
            (None, (BPF_JEQ_K, NR_MPROTECT, "exec", None)),
            (None, (BPF_JEQ_K, NR_PKEY_MPROTECT, "exec", None)),
            (None, (BPF_JEQ_K, NR_SHMAT, "shm", None)),
            (None, (BPF_RET_K, SECCOMP_RET_ALLOW, None, None)),
            ("mmap", (BPF_LD_W_ABS, ARG2_OFFSET, None, None)),
            (None, (BPF_AND_K, PROT_WRITE | PROT_EXEC, None, None)),
            (None, (BPF_JEQ_K, PROT_WRITE | PROT_EXEC, "deny", "allow")),
            ("exec", (BPF_LD_W_ABS, ARG2_OFFSET, None, None)),
            (None, (BPF_JSET_K, PROT_EXEC, "deny", "allow")),
            ("shm", (BPF_LD_W_ABS, ARG2_OFFSET, None, None)),
            (None, (BPF_JSET_K, SHM_EXEC, "deny", "allow")),
            ("allow", (BPF_RET_K, SECCOMP_RET_ALLOW, None, None)),
            ("deny", (BPF_RET_K, SECCOMP_RET_EPERM, None, None)),
        ]
    )


def install_filter() -> None:
    libc = ctypes.CDLL(None, use_errno=True)
    instructions = memory_deny_write_execute_filter()
    program = SockFprog(len(instructions), (SockFilter * len(instructions))(*instructions))
    if libc.prctl(PR_SET_NO_NEW_PRIVS, 1, 0, 0, 0) != 0:
        raise OSError(ctypes.get_errno(), "prctl(PR_SET_NO_NEW_PRIVS)")
    if libc.prctl(PR_SET_SECCOMP, SECCOMP_MODE_FILTER, ctypes.byref(program), 0, 0) != 0:
        raise OSError(ctypes.get_errno(), "prctl(PR_SET_SECCOMP)")


def exercise_dependencies() -> None:
    """Imports load every native extension; the calls start OpenBLAS threads and SQLite."""
    import asyncio
    import sqlite3

    import fastapi
    import numpy as np
    import prometheus_client
    import pydantic
    import scipy.linalg
    import scipy.optimize
    import serial
    import uvicorn
    import websockets

    rng = np.random.default_rng(0)
    jacobian = rng.standard_normal((3000, 27))
    np.linalg.svd(jacobian, full_matrices=False)
    np.linalg.lstsq(jacobian, rng.standard_normal(3000), rcond=None)
    scipy.linalg.qr(jacobian, mode="economic")
    scipy.optimize.least_squares(lambda x: x - np.arange(3.0), np.zeros(3))
    with sqlite3.connect(":memory:") as db:
        db.execute("CREATE TABLE t (x REAL)")
        db.executemany("INSERT INTO t VALUES (?)", [(1.0,), (2.0,)])
        assert db.execute("SELECT sum(x) FROM t").fetchone() == (3.0,)
    pydantic.TypeAdapter(list[float]).validate_python(["1.5", 2])
    asyncio.run(asyncio.to_thread(sum, [1.0, 2.0]))
    prometheus_client.generate_latest()
    assert fastapi.FastAPI and uvicorn.Config and websockets.__version__ and serial.VERSION


def main() -> int:
    install_filter()
    try:
        mmap.mmap(-1, mmap.PAGESIZE, prot=mmap.PROT_READ | mmap.PROT_WRITE | mmap.PROT_EXEC)
    except PermissionError:
        pass
    else:
        print("the filter is not active: a writable executable mapping succeeded")
        return 1
    exercise_dependencies()
    print("ok")
    return 0


if __name__ == "__main__":
    sys.exit(main())
