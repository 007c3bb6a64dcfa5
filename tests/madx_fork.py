"""MAD-X processes for the test suite from a fork server: a fresh MAD-X in 15 ms, not
0.75 s.

Every ``cpymad.madx.Madx()`` starts a Python process that imports ``cpymad.libmadx``
(numpy with all its submodules, the MAD-X library: 0.75 s of CPU) before MAD-X starts;
the suite starts ~560 of them (~420 s of CPU, a third of the suite on 2 cores). Here one
server process per test process imports ``cpymad.libmadx`` once, without starting MAD-X,
and forks a child for each ``Madx()``: the child starts MAD-X (``libmadx.start()``, as
cpymad asks) and serves cpymad's RPC (``minrpc.service.Service``) exactly as the process
cpymad would have spawned. MAD-X's state lives in the child only (the server never
starts MAD-X), so each ``Madx()`` is a fresh MAD-X, as before.

:func:`install` replaces ``cpymad._rpc.LibMadxClient.spawn_subprocess`` (what ``Madx()``
calls); the server starts at the first ``Madx()`` (a forked test process starts its
own). The child gets what ``Popen`` would have given: standard streams (``False``:
``/dev/null``, a file descriptor, ``PIPE``, or inherited), the working directory
(``cwd``, else the test process's of the moment) and the environment of the moment.
Other ``Popen`` arguments, a platform without ``fork`` and ``socket.send_fds``, or a
server that fails, fall back to cpymad's own spawn. ``MADCRAB_MADX_FORK=0`` turns it
off (tests/conftest.py).
"""
from __future__ import annotations

import atexit
import json
import os
import select
import socket
import struct
import subprocess
import sys
import threading
from pathlib import Path

_HANDLED = {"stdin", "stdout", "stderr", "cwd", "bufsize"}
_lock = threading.Lock()
_server: tuple[socket.socket, subprocess.Popen] | None = None
_server_pid: int | None = None  # the process that started it (a fork of it starts its own)
_failed = False


class ForkedProcess:
    """What cpymad and minrpc use of a ``subprocess.Popen``: ``pid``, ``stdout`` (the
    read end of ``PIPE``), ``wait``, ``poll``, ``kill``, ``terminate``. The child holds
    the write end of a pipe (``alive``) until it exits: the read end sees EOF then."""

    def __init__(self, pid: int, alive: int, stdout=None):
        self.pid = pid
        self.stdout = stdout
        self.returncode: int | None = None
        self._alive = alive

    def poll(self) -> int | None:
        return self.wait(timeout=0) if self.returncode is None else self.returncode

    def wait(self, timeout: float | None = None) -> int | None:
        if self.returncode is not None:
            return self.returncode
        ready, _, _ = select.select([self._alive], [], [], timeout)
        if not ready:
            if timeout == 0:
                return None
            raise subprocess.TimeoutExpired("madx (forked)", timeout)
        while os.read(self._alive, 4096):
            pass
        os.close(self._alive)
        self.returncode = 0  # the server reaps its children; their status is not kept
        return self.returncode

    def _signal(self, sig: int) -> None:
        if self.returncode is None:
            try:
                os.kill(self.pid, sig)
            except ProcessLookupError:
                pass

    def kill(self) -> None:
        import signal

        self._signal(signal.SIGKILL)

    def terminate(self) -> None:
        import signal

        self._signal(signal.SIGTERM)


def _start_server() -> tuple[socket.socket, subprocess.Popen]:
    ours, theirs = socket.socketpair(socket.AF_UNIX, socket.SOCK_SEQPACKET)
    here = str(Path(__file__).resolve().parent)
    code = f"import sys; sys.path.insert(0, {here!r}); import madx_fork; madx_fork.serve()"
    proc = subprocess.Popen([sys.executable, "-c", code], stdin=theirs.fileno(),
                            close_fds=True)
    theirs.close()
    (ok,) = struct.unpack("!i", ours.recv(4))
    if ok != 0:
        raise RuntimeError("MAD-X fork server did not start")
    return ours, proc


def serve() -> None:
    """The server (its own process, the socket on stdin): fork a MAD-X service per
    request, send back its pid; stop when the test process closes the socket."""
    import cpymad.libmadx  # noqa: F401 - what every MAD-X process spent 0.75 s on
    import minrpc.service  # noqa: F401

    sock = socket.socket(fileno=os.dup(0))
    devnull = os.open(os.devnull, os.O_RDWR)
    os.dup2(devnull, 0)
    sock.send(struct.pack("!i", 0))
    while True:
        _reap()
        try:
            msg, fds, _, _ = socket.recv_fds(sock, 1 << 20, 8)
        except OSError:
            return
        if not msg:
            return
        pid = os.fork()
        if pid == 0:
            sock.close()
            _child(json.loads(msg), fds)  # never returns
        for fd in fds:
            os.close(fd)
        sock.send(struct.pack("!i", pid))


def _reap() -> None:
    """Collect the children that exited (their CPU time then counts in the server's,
    and the server's in the test process's, as a spawned MAD-X's did)."""
    try:
        while os.waitpid(-1, os.WNOHANG)[0]:
            pass
    except ChildProcessError:
        pass


def _child(request: dict, fds: list[int]) -> None:
    """A forked child: the standard streams, directory and environment of the request,
    then cpymad's service on the request's pipes (as ``python -m minrpc.service``)."""
    code = 0
    try:
        stdin, stdout, stderr, recv, send, alive = fds
        for fd, std in ((stdin, 0), (stdout, 1), (stderr, 2)):
            os.dup2(fd, std)
        for fd in {stdin, stdout, stderr}:
            if fd > 2:
                os.close(fd)
        os.set_inheritable(alive, False)
        os.environ.clear()
        os.environ.update(request["env"])
        os.chdir(request["cwd"])
        from minrpc.connection import Connection
        from minrpc.service import Service

        conn = Connection.from_fd(recv, send)
        conn.send("ready")
        try:
            svc = Service(conn)
            svc.configure_logging()
            svc.run()
        finally:
            conn.close()
    except BaseException:  # noqa: BLE001 - a child must never return into the server
        code = 1
    finally:
        os._exit(code)


def _stream(value, default: int, devnull: int, pipes: list) -> int:
    """The file descriptor ``Popen`` would give the child for one standard stream."""
    if value is None:
        return default
    if value is False:
        return devnull
    if value == subprocess.PIPE:
        r, w = os.pipe()
        pipes.append((r, w))
        return w
    if isinstance(value, int):
        return value
    return value.fileno()


def spawn_subprocess(cls, lock=None, **Popen_args):
    """``LibMadxClient.spawn_subprocess`` through the fork server (see the module
    docstring); cpymad's own spawn when the arguments or the server do not allow it."""
    global _server, _server_pid, _failed
    if (_failed or set(Popen_args) - _HANDLED
            or subprocess.PIPE in (Popen_args.get("stdin"), Popen_args.get("stderr"))):
        return _ORIGINAL(cls, lock=lock, **Popen_args)
    from minrpc.ipc import create_ipc_connection

    conn, remote_recv, remote_send = create_ipc_connection()
    devnull = os.open(os.devnull, os.O_RDWR)
    pipes: list = []
    alive_r, alive_w = os.pipe()
    try:
        streams = [_stream(Popen_args.get(k), std, devnull, pipes)
                   for k, std in (("stdin", 0), ("stdout", 1), ("stderr", 2))]
        cwd = Popen_args.get("cwd")
        request = {"cwd": os.getcwd() if cwd is None else os.fspath(cwd),
                   "env": dict(os.environ)}
        fds = [*streams, int(remote_recv), int(remote_send), alive_w]
        with _lock:
            try:
                if _server is None or _server_pid != os.getpid():
                    _server, _server_pid = _start_server(), os.getpid()
                sock = _server[0]
                socket.send_fds(sock, [json.dumps(request).encode()], fds)
                (pid,) = struct.unpack("!i", sock.recv(4))
            except (OSError, RuntimeError, struct.error):
                _failed = True
                pid = None
    finally:
        os.close(devnull)
        os.close(alive_w)
        for _, w in pipes:
            os.close(w)
        remote_recv.close()
        remote_send.close()
    if pid is None:
        os.close(alive_r)
        for r, _ in pipes:
            os.close(r)
        conn.close()
        return _ORIGINAL(cls, lock=lock, **Popen_args)
    stdout = os.fdopen(pipes[0][0], "rb", 0) if pipes else None
    proc = ForkedProcess(pid, alive_r, stdout)
    if conn.recv() != "ready":
        raise RuntimeError("forked MAD-X service did not start")
    return cls(conn, lock=lock, proc=proc), proc


#: cpymad's (minrpc's) own ``spawn_subprocess`` function, once :func:`install` ran
_ORIGINAL = None


def install() -> None:
    """Let ``cpymad.madx.Madx()`` fork its MAD-X from the server (idempotent)."""
    global _ORIGINAL
    from cpymad import _rpc

    if _ORIGINAL is not None or not (hasattr(socket, "send_fds") and hasattr(os, "fork")):
        return
    _ORIGINAL = _rpc.LibMadxClient.spawn_subprocess.__func__
    _rpc.LibMadxClient.spawn_subprocess = classmethod(spawn_subprocess)
    atexit.register(_stop_server)


def _stop_server() -> None:
    """Close the server's socket (it exits on the EOF) and reap it."""
    global _server
    with _lock:
        if _server is None or _server_pid != os.getpid():
            return
        sock, proc = _server
        _server = None
    sock.close()
    try:
        proc.wait(timeout=10)
    except subprocess.TimeoutExpired:
        proc.kill()
