"""``fcu run`` as a subprocess, on free loopback ports, with a :class:`~tests.support.mavclient.MavClient` on
each link.

Every daemon gets its own free ports: the clients bind first (port 0, so no race) and are passed as
``--gcs-udp``/``--api-udp``; the daemon's local ports are probed free ports passed as
``--gcs-local-port``/``--api-local-port``.  ``--no-zenoh`` unless ``zenoh=True``.  stderr goes to a file: it
is appended to the failure message of every wait that times out.
"""

from __future__ import annotations

import signal
import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

from tests.support.mavclient import MavClient
from tests.support.ports import free_ports, free_udp_port
from tests.support.status import Status, parse_status_lines

REPO = Path(__file__).resolve().parents[2]


SHUTDOWN_TIMEOUT_S = 10.0  # for fcu run to exit after SIGTERM/SIGINT: ~0.1 s on a quiet machine; a bound, not a claim


def fcu_run_command(*args: str) -> list[str]:
    return [sys.executable, "-m", "fcu", "run", *args]


def link_args(*, gcs_remote: int, api_remote: int, gcs_local: int, api_local: int) -> list[str]:
    """The options that put both MAVLink links of ``fcu run`` on the given loopback ports."""
    return ["--gcs-udp", f"127.0.0.1:{gcs_remote}", "--api-udp", f"127.0.0.1:{api_remote}",
            "--gcs-local-port", str(gcs_local), "--api-local-port", str(api_local)]


@dataclass
class DaemonProcess:
    """A running ``fcu run`` with a client on each link (either may be None: see :func:`start_daemon`)."""

    proc: subprocess.Popen
    args: list[str]
    stderr_path: Path
    api: MavClient | None
    gcs: MavClient | None
    ports: dict[str, int]
    started_wall: float
    clients: list[MavClient] = field(default_factory=list)

    def stderr_text(self) -> str:
        try:
            return self.stderr_path.read_text(errors="replace")
        except OSError:
            return ""

    def diagnose(self) -> str:
        state = "running" if self.proc.poll() is None else f"exited with {self.proc.returncode}"
        tail = "\n".join(self.stderr_text().splitlines()[-25:])
        watcher = self.api or self.gcs
        texts = [t for _, t in watcher.statustexts[-10:]] if watcher else []
        return f"daemon ({state}): {' '.join(self.args)}\nSTATUSTEXT seen: {texts}\nstderr tail:\n{tail}"

    def stop(self, sig: int = signal.SIGTERM, timeout: float = 5.0) -> int:
        """Signal the process and wait; SIGKILL if it does not end within ``timeout``.  The exit code."""
        if self.proc.poll() is None:
            self.proc.send_signal(sig)
            try:
                self.proc.wait(timeout)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait(5.0)
        for client in self.clients:
            client.close()
        self.clients.clear()
        return self.proc.returncode

    def status_lines(self) -> list[Status]:
        return parse_status_lines(self.stderr_text())

    def wait_status(self, *, after: int, timeout: float, pump: MavClient) -> Status:
        """The first status line after the ``after``-th, pumping ``pump`` (its setpoint stream) meanwhile."""
        until = time.monotonic() + timeout
        while time.monotonic() < until:
            lines = self.status_lines()
            if len(lines) > after:
                return lines[after]
            for _ in pump.messages(0.1):
                pass
        pump.fail(f"no status line #{after + 1} within {timeout} s")


def start_daemon(tmp_dir: Path, *extra: str, gcs_client: bool = True, external_api: bool = False,
                 zenoh: bool = False, wait_heartbeat: float | None = 30.0) -> DaemonProcess:
    """Start ``fcu run`` on fresh ports with clients bound for both links; wait for its first HEARTBEAT
    (``wait_heartbeat`` wall seconds; None = do not wait).  ``external_api``: no client of ours on the API
    link, which sends to the free port ``ports["api_remote"]`` for another program (gcs fly, MAVSDK), and the
    first HEARTBEAT awaited is the GCS link's.  Extra arguments come last, so they win."""
    gcs_local, api_local = free_ports(2)
    holder: list[DaemonProcess] = []

    def diagnose() -> str:
        return holder[0].diagnose() if holder else ""

    speed = float(extra[extra.index("--speed-factor") + 1]) if "--speed-factor" in extra else 1.0
    api = None if external_api else MavClient("api", diagnose, speed=speed)
    gcs = MavClient("gcs", diagnose, speed=speed) if gcs_client or external_api else None
    api_remote = api.port if api else free_udp_port()
    # Without a GCS client, point the GCS link at a port nobody reads: the daemon must cope.
    gcs_remote = gcs.port if gcs else free_udp_port()
    args = [*link_args(gcs_remote=gcs_remote, api_remote=api_remote, gcs_local=gcs_local, api_local=api_local),
            *(() if zenoh else ("--no-zenoh",)), *extra]
    tmp_dir.mkdir(parents=True, exist_ok=True)
    stderr_path = tmp_dir / f"fcu-run-{api_local}.stderr"
    with open(stderr_path, "wb") as err:
        proc = subprocess.Popen(fcu_run_command(*args), cwd=REPO, stdin=subprocess.DEVNULL,
                                stdout=subprocess.DEVNULL, stderr=err)
    clients = [c for c in (api, gcs) if c is not None]
    daemon = DaemonProcess(proc, fcu_run_command(*args), stderr_path, api, gcs,
                           {"gcs_local": gcs_local, "api_local": api_local, "gcs_remote": gcs_remote,
                            "api_remote": api_remote}, time.monotonic(), clients)
    holder.append(daemon)
    if wait_heartbeat is not None:
        try:
            clients[0].heartbeat(timeout=wait_heartbeat, what=f"(first one, {clients[0].name} link)")
        except BaseException:
            daemon.stop()
            raise
    return daemon
