"""A throwaway PostgreSQL server on loopback for the ledger tests (Debian's ``postgresql`` packages).

``initdb`` into a fresh temporary folder, then ``pg_ctl start`` on a free port, listening on 127.0.0.1
only, trust authentication, no fsync (the tests kill clients, never the server). PostgreSQL refuses to
run as root, so under root the server runs as ``postgres`` (or ``nobody``) in a folder that user owns.
"""

from __future__ import annotations

import glob
import os
import pwd
import re
import shutil
import socket
import subprocess
import tempfile
from pathlib import Path

SUPERUSER = "rowsight"


class PostgresUnavailable(RuntimeError):
    """No server could be started; the message says why (the tests skip with it)."""


def _version_key(path: str) -> tuple[int, ...]:
    return tuple(int(n) for n in re.findall(r"\d+", path))


def find_bindir() -> Path | None:
    """A folder holding both ``initdb`` and ``pg_ctl``: from ``pg_config --bindir``, ``initdb`` on PATH,
    or the newest ``/usr/lib/postgresql/*/bin``."""
    candidates: list[Path] = []
    pg_config = shutil.which("pg_config")
    if pg_config:
        try:
            out = subprocess.run([pg_config, "--bindir"], capture_output=True, text=True, timeout=10)
            if out.returncode == 0 and out.stdout.strip():
                candidates.append(Path(out.stdout.strip()))
        except (OSError, subprocess.SubprocessError):
            pass
    initdb = shutil.which("initdb")
    if initdb:
        candidates.append(Path(os.path.realpath(initdb)).parent)
    candidates += [Path(p) for p in sorted(glob.glob("/usr/lib/postgresql/*/bin"), key=_version_key, reverse=True)]
    candidates += [Path("/usr/local/pgsql/bin")]
    for bindir in candidates:
        if all(os.access(bindir / tool, os.X_OK) for tool in ("initdb", "pg_ctl")):
            return bindir
    return None


def _free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


class ThrowawayPostgres:
    """Start with :meth:`start` (returns the URL of its ``postgres`` database), end with :meth:`stop`."""

    def __init__(self, bindir: Path) -> None:
        self.bindir = bindir
        self.base: Path | None = None
        self.data: Path | None = None
        self.url: str | None = None
        self._as: dict[str, object] = {}

    def _run(self, *args: str, timeout: float = 60) -> subprocess.CompletedProcess[str]:
        assert self.base is not None
        return subprocess.run(
            list(args), capture_output=True, text=True, timeout=timeout, cwd=self.home, **self._as  # type: ignore[arg-type]
        )

    def start(self) -> str:
        """initdb + pg_ctl start; raises :class:`PostgresUnavailable` with the reason when it cannot."""
        self.base = Path(tempfile.mkdtemp(prefix="rowsight-pg-"))
        self.home = self.base / "pg"
        self.home.mkdir(mode=0o700)
        if os.geteuid() == 0:
            user = next((u for u in ("postgres", "nobody") if _has_user(u)), None)
            if user is None:
                raise PostgresUnavailable("running as root and no 'postgres' or 'nobody' user to run PostgreSQL as")
            pw = pwd.getpwnam(user)
            os.chmod(self.base, 0o711)
            os.chown(self.home, pw.pw_uid, pw.pw_gid)
            self._as = {"user": pw.pw_uid, "group": pw.pw_gid, "extra_groups": [],
                        "env": {**os.environ, "HOME": str(self.home), "USER": user, "LOGNAME": user}}
        self.data = self.home / "data"
        try:
            init = self._run(str(self.bindir / "initdb"), "-D", str(self.data), "-A", "trust", "-U", SUPERUSER,
                             "-E", "UTF8", "--locale=C", "--no-sync")
        except (OSError, subprocess.SubprocessError) as exc:
            self.stop()
            raise PostgresUnavailable(f"initdb failed to run: {exc}") from None
        if init.returncode != 0:
            self.stop()
            raise PostgresUnavailable(f"initdb failed: {(init.stderr or init.stdout).strip()[-300:]}")
        last = ""
        for _ in range(3):  # a free port can be taken between the probe and the start
            port = _free_port()
            opts = (f"-k {self.home} -p {port} -c listen_addresses=127.0.0.1 -c fsync=off "
                    "-c synchronous_commit=off -c full_page_writes=off -c max_connections=50")
            try:
                started = self._run(str(self.bindir / "pg_ctl"), "-D", str(self.data), "-l", str(self.home / "log"),
                                    "-w", "-t", "30", "-o", opts, "start")
            except (OSError, subprocess.SubprocessError) as exc:
                last = str(exc)
                continue
            if started.returncode == 0:
                self.url = f"postgresql://{SUPERUSER}@127.0.0.1:{port}/postgres"
                return self.url
            log = (self.home / "log").read_text(errors="replace") if (self.home / "log").exists() else ""
            last = (started.stderr + log).strip()[-300:]
        self.stop()
        raise PostgresUnavailable(f"pg_ctl start failed: {last}")

    def stop(self) -> None:
        """Stop the server (immediate mode) and remove its folder."""
        if self.data is not None and (self.data / "postmaster.pid").exists():
            try:
                self._run(str(self.bindir / "pg_ctl"), "-D", str(self.data), "-m", "immediate", "-w", "stop",
                          timeout=30)
            except (OSError, subprocess.SubprocessError):
                pass
        if self.base is not None:
            shutil.rmtree(self.base, ignore_errors=True)
        self.base = self.data = self.url = None


def _has_user(name: str) -> bool:
    try:
        pwd.getpwnam(name)
        return True
    except KeyError:
        return False
