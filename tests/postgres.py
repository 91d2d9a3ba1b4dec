"""A throw-away PostgreSQL server for the tests: ``initdb`` and ``pg_ctl`` in a temporary folder.

The server listens only on a Unix socket in that folder. PostgreSQL refuses to run as root, so
when the tests run as root the server runs as the unprivileged user ``nobody`` (``runuser``).
"""

import contextlib
import glob
import os
import shutil
import socket
import subprocess
import tempfile
from pathlib import Path

INSTALL = "apt-get install -y postgresql (or run: make postgres-deps)"


def postgres_bin():
    """The folder of ``initdb``, ``pg_ctl`` and ``postgres`` (Debian's, or on the PATH)."""
    candidates = sorted(glob.glob("/usr/lib/postgresql/*/bin"), reverse=True)
    on_path = shutil.which("pg_ctl")
    if on_path:
        candidates.append(str(Path(on_path).resolve().parent))
    for folder in candidates:
        if all((Path(folder) / name).exists() for name in ("initdb", "pg_ctl", "postgres")):
            return Path(folder)
    raise RuntimeError(f"PostgreSQL's initdb and pg_ctl are not installed: {INSTALL}")


def _free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@contextlib.contextmanager
def postgres_server():
    """Start a PostgreSQL server; yield its SQLAlchemy URL (psycopg 3); stop and delete it."""
    bin_dir = postgres_bin()
    as_root = os.geteuid() == 0
    run_as = ["runuser", "-u", "nobody", "--"] if as_root else []
    root = Path(tempfile.mkdtemp(prefix="tutorial-pg-", dir="/tmp"))
    os.chmod(root, 0o755)
    if as_root:
        shutil.chown(root, "nobody", "nogroup" if _has_group("nogroup") else "nobody")
    data, port = root / "data", _free_port()
    env = {**os.environ, "LC_ALL": "C"}

    def run(*args):
        subprocess.run(
            [*run_as, *args], check=True, capture_output=True, text=True, env=env, cwd=root
        )

    try:
        run(
            str(bin_dir / "initdb"),
            "-D",
            str(data),
            "-A",
            "trust",
            "-U",
            "tune",
            "-E",
            "UTF8",
            "--no-sync",
        )
        options = f"-k {root} -p {port} -c listen_addresses='' -c fsync=off"
        log = str(root / "log")
        run(str(bin_dir / "pg_ctl"), "-D", str(data), "-l", log, "-o", options, "-w", "start")
        yield f"postgresql+psycopg://tune@/postgres?host={root}&port={port}"
    except subprocess.CalledProcessError as error:
        log = (root / "log").read_text() if (root / "log").exists() else ""
        raise RuntimeError(f"PostgreSQL did not start: {error.stderr}\n{log}") from None
    finally:
        with contextlib.suppress(subprocess.CalledProcessError):
            if (data / "postmaster.pid").exists():
                run(str(bin_dir / "pg_ctl"), "-D", str(data), "-m", "immediate", "-w", "stop")
        shutil.rmtree(root, ignore_errors=True)


def _has_group(name):
    import grp

    try:
        grp.getgrnam(name)
    except KeyError:
        return False
    return True
