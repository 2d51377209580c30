"""A throwaway PostgreSQL server on 127.0.0.1, for tests and benchmarks.

    with PostgresServer() as pg:
        pg.url            # postgresql://postgres@127.0.0.1:PORT/jerkadm
        pg.restart()      # a fast restart: every client loses its connection

It runs ``initdb`` on a fresh directory, starts ``postgres`` on a free port
of 127.0.0.1 (trust authentication, nothing else is reachable), creates one
database and removes everything on :meth:`stop`. PostgreSQL refuses to run
as root, so under root the server runs as the ``postgres`` system user in a
directory that user owns (pytest's own temporary directories are root's,
mode 0700, out of its reach).
"""

from __future__ import annotations

import glob
import os
import shutil
import socket
import subprocess
import tempfile

__all__ = ["PostgresServer", "find_pg_bin", "PG_USER"]

#: The system user that runs the server when we are root, and the database role.
PG_USER = "postgres"
#: Seconds pg_ctl waits for the server to start or stop.
PG_CTL_TIMEOUT = 60
#: Where Debian's packages put the server binaries (newest version first).
DEBIAN_PG_BINS = "/usr/lib/postgresql/*/bin"


def find_pg_bin() -> str | None:
    """The directory holding ``initdb`` and ``pg_ctl``, or None where PostgreSQL is not installed."""
    found = shutil.which("initdb")
    if found:  # Debian links a few of the binaries onto PATH; the rest stay beside the real one
        d = os.path.dirname(os.path.realpath(found))
        if os.path.exists(os.path.join(d, "pg_ctl")):
            return d
    for d in sorted(
        glob.glob(DEBIAN_PG_BINS),
        key=lambda p: int(p.split("/")[-2]) if p.split("/")[-2].isdigit() else 0,
        reverse=True,
    ):
        if os.path.exists(os.path.join(d, "initdb")) and os.path.exists(os.path.join(d, "pg_ctl")):
            return d
    return None


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class PostgresServer:
    """A PostgreSQL server of its own, on 127.0.0.1 and a free port.

    Args:
        database: name of the database created for the caller.
        bin_dir: PostgreSQL's binaries (default: :func:`find_pg_bin`).

    Raises:
        RuntimeError: PostgreSQL is not installed, or it did not start (with its log).
    """

    def __init__(self, database: str = "jerkadm", bin_dir: str | None = None) -> None:
        self.bin_dir = bin_dir or find_pg_bin()
        if self.bin_dir is None:
            raise RuntimeError(
                "PostgreSQL is not installed (no initdb/pg_ctl on PATH or in /usr/lib/postgresql/*/bin); "
                "on Debian: apt-get install -y postgresql"
            )
        self.database = database
        self.root = os.geteuid() == 0
        self.user = PG_USER if self.root else None
        self.dir: str | None = None
        self.port: int | None = None

    # ------------------------------------------------------------------ commands
    def _run(self, *args: str, check: bool = True) -> subprocess.CompletedProcess:
        cmd = [os.path.join(self.bin_dir, args[0]), *args[1:]]
        if self.root:
            cmd = ["runuser", "-u", PG_USER, "--", *cmd]
        res = subprocess.run(cmd, capture_output=True, text=True, timeout=PG_CTL_TIMEOUT + 30)
        if check and res.returncode != 0:
            raise RuntimeError(
                f"{' '.join(cmd)} failed ({res.returncode}):\n{res.stdout}\n{res.stderr}\n{self.log_tail()}"
            )
        return res

    @property
    def data_dir(self) -> str:
        return os.path.join(self.dir, "data")

    @property
    def log_file(self) -> str:
        return os.path.join(self.dir, "server.log")

    @property
    def url(self) -> str:
        """SQLAlchemy URL of the database (psycopg 3 under SQLAlchemy >= 2.1)."""
        return f"postgresql://{PG_USER}@127.0.0.1:{self.port}/{self.database}"

    def log_tail(self, chars: int = 3000) -> str:
        try:
            with open(self.log_file) as fh:
                return fh.read()[-chars:]
        except OSError:
            return ""

    # ------------------------------------------------------------------ lifecycle
    def start(self) -> PostgresServer:
        """initdb, start, create the database; returns self."""
        self.dir = tempfile.mkdtemp(prefix="jerkadm-pg-")
        os.chmod(self.dir, 0o700)
        if self.root:
            import pwd

            pw = pwd.getpwnam(PG_USER)
            os.chown(self.dir, pw.pw_uid, pw.pw_gid)
        try:
            self._run("initdb", "-D", self.data_dir, "-A", "trust", "-U", PG_USER, "--no-sync", "-E", "UTF8")
            self.port = _free_port()
            self._pg_ctl_start()
            self._run("createdb", "-h", "127.0.0.1", "-p", str(self.port), "-U", PG_USER, self.database)
        except BaseException:
            self.stop()
            raise
        return self

    def _pg_ctl_start(self) -> None:
        opts = f"-h 127.0.0.1 -p {self.port} -k {self.dir} -c fsync=off"
        self._run(
            "pg_ctl", "-D", self.data_dir, "-l", self.log_file, "-o", opts, "-t", str(PG_CTL_TIMEOUT), "-w", "start"
        )

    def restart(self) -> None:
        """Stop (fast: clients are disconnected) and start again on the same port and data."""
        self._run("pg_ctl", "-D", self.data_dir, "-m", "fast", "-t", str(PG_CTL_TIMEOUT), "-w", "stop")
        self._pg_ctl_start()

    def stop(self) -> None:
        """Stop the server and remove its directory."""
        if self.dir is None:
            return
        self._run("pg_ctl", "-D", self.data_dir, "-m", "fast", "-t", str(PG_CTL_TIMEOUT), "-w", "stop", check=False)
        shutil.rmtree(self.dir, ignore_errors=True)
        self.dir = None

    def __enter__(self) -> PostgresServer:
        return self.start()

    def __exit__(self, *exc) -> None:
        self.stop()
