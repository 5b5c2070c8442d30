"""The three ways of running the flight pipeline (docs/hil.md):

* ``inproc``: ``stereonav.flight.Pipeline``, the pipeline of stereonav-fsw bound into Python;
* ``host``: the host-built ``stereonav-fsw`` over a pipe (stdin/stdout) or a pty (``--device``);
* ``aarch64``: the aarch64-built ``stereonav-fsw`` under ``qemu-aarch64 -L /usr/aarch64-linux-gnu``,
  over a pipe.

Each target takes the telecommand byte stream and returns the telemetry byte stream. A pty has no
end of file, so every run ends its telecommands with a REQUEST_HK "barrier" (:func:`run_stream`):
its HOUSEKEEPING + CYCLES answer comes after the telemetry of everything sent before it.
"""
from __future__ import annotations

import os
import select
import shutil
import subprocess
import threading
import time
import tty
from pathlib import Path

from .packets import TC_APID, TmDecoder

REPO_ROOT = Path(__file__).resolve().parents[3]
FSW_ENV = {"host": "STEREONAV_FSW", "aarch64": "STEREONAV_FSW_AARCH64"}
FSW_DEFAULT = {"host": "build/host/flight/stereonav-fsw", "aarch64": "build/aarch64/flight/stereonav-fsw"}
QEMU_LD_PREFIX = "/usr/aarch64-linux-gnu"


class TargetUnavailable(RuntimeError):
    """The target's executable (or qemu) is not there; the message says how to build it."""


def find_fsw(target: str, path: str | os.PathLike | None = None) -> Path:
    """The stereonav-fsw of a target: ``path`` if given, else $STEREONAV_FSW (host) or
    $STEREONAV_FSW_AARCH64 (aarch64), else build/host/flight/stereonav-fsw or
    build/aarch64/flight/stereonav-fsw under the repository (make test-host / make test-aarch64)."""
    cand = path or os.environ.get(FSW_ENV[target]) or (REPO_ROOT / FSW_DEFAULT[target])
    p = Path(cand)
    if not p.is_file() or not os.access(p, os.X_OK):
        make = "make fsw" if target == "host" else "make fsw-aarch64"
        raise TargetUnavailable(f"no {target} stereonav-fsw at {p} (build it with `{make}`, or pass --fsw PATH / "
                                f"set ${FSW_ENV[target]})")
    return p


def fsw_command(target: str, fsw: Path) -> list[str]:
    if target == "host":
        return [str(fsw)]
    qemu = shutil.which("qemu-aarch64")
    if qemu is None:
        raise TargetUnavailable("qemu-aarch64 not found (Debian package qemu-user)")
    return [qemu, "-L", QEMU_LD_PREFIX, str(fsw)]


def _barrier_done(dec: TmDecoder, got: list, barrier_seq: int) -> bool:
    """True once the HOUSEKEEPING answer to the barrier and the CYCLES packet after it are in."""
    for i, tm in enumerate(got):
        f = tm.fields
        if (tm.name == "HOUSEKEEPING" and f["last_tc_apid"] == TC_APID["REQUEST_HK"]
                and f["last_tc_seq"] == barrier_seq):
            return any(t.name == "CYCLES" for t in got[i + 1:])
    return False


def run_inproc(tc: bytes, *, chunk: int = 4096) -> bytes:
    """The telemetry of ``tc`` through stereonav.flight.Pipeline, fed in ``chunk``-byte pieces."""
    import stereonav.flight as fl

    p = fl.Pipeline()
    out = list(p.start())
    for i in range(0, len(tc), chunk):
        out += p.feed(tc[i:i + chunk])
    out += p.end_of_stream()
    return b"".join(out)


def run_pipe(cmd: list[str], tc: bytes, *, timeout_s: float = 120.0) -> tuple[bytes, int]:
    """Run ``cmd`` with ``tc`` on stdin (then end of file); returns (stdout bytes, exit code)."""
    try:
        r = subprocess.run(cmd, input=tc, stdout=subprocess.PIPE, stderr=subprocess.PIPE, timeout=timeout_s)
    except subprocess.TimeoutExpired as exc:
        raise RuntimeError(f"{cmd[0]} did not finish within {timeout_s} s") from exc
    return r.stdout, r.returncode


def run_pty(cmd: list[str], tc: bytes, barrier_seq: int, *, timeout_s: float = 120.0) -> tuple[bytes, int]:
    """Run ``cmd --device PTY`` on a fresh pseudo-terminal: write ``tc`` (which must end with the
    REQUEST_HK barrier of sequence count ``barrier_seq``) to the master, read telemetry until the
    barrier's answer is in, then hang up. Returns (telemetry bytes, exit code)."""
    master, slave = os.openpty()
    tty.setraw(slave)  # raw before the fsw starts, so nothing is echoed or translated meanwhile
    name = os.ttyname(slave)
    proc = subprocess.Popen(cmd + ["--device", name], stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL,
                            stderr=subprocess.PIPE)
    err: list[BaseException] = []

    def writer() -> None:
        try:
            view = memoryview(tc)
            while view:
                n = os.write(master, view[:4096])
                view = view[n:]
        except OSError as exc:  # the fsw went away
            err.append(exc)

    th = threading.Thread(target=writer, daemon=True)
    th.start()
    data = bytearray()
    dec = TmDecoder()
    got: list = []
    deadline = time.monotonic() + timeout_s
    try:
        while time.monotonic() < deadline:
            r, _, _ = select.select([master], [], [], 0.2)
            if r:
                try:
                    chunk = os.read(master, 65536)
                except OSError:
                    break
                if not chunk:
                    break
                data += chunk
                got += dec.feed(chunk)
                if _barrier_done(dec, got, barrier_seq):
                    break
            elif proc.poll() is not None:
                break
        else:
            raise RuntimeError(f"{cmd[0]} over a pty: no answer to the barrier within {timeout_s} s")
    finally:
        th.join(timeout=5)
        os.close(slave)
        os.close(master)  # hang-up: the fsw's read returns, it drains and exits
        try:
            code = proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            proc.kill()
            code = proc.wait()
        if proc.stderr:
            proc.stderr.close()
    return bytes(data), code
