"""Fixtures and hooks: the wiring of ``tests/support`` into the tests, and the rule that keeps the pure set pure.

``fcu_daemon`` (a factory) starts ``fcu run`` as a subprocess (:func:`tests.support.daemon.start_daemon`)::

    @pytest.mark.e2e
    def test_something(fcu_daemon):
        fcu = fcu_daemon("--speed-factor", "2")      # started, first HEARTBEAT already seen on the API link
        take_off(fcu.api)                             # tests.support.flight
        fcu.api.wait_for("LOCAL_POSITION_NED", lambda m: abs(m.z + 2.5) < 0.1, timeout=10)

Teardown always stops every daemon it started (SIGTERM, then SIGKILL after 5 s), and a failing test shows
their stderr as report sections.  ``zenoh_tap`` opens :class:`tests.support.zenoh_peer.ZenohTap` sessions
and closes them at teardown.

A test that opens a socket or starts a process must be marked ``e2e``: in any other test either raises
at once (:func:`_refuse_io_outside_e2e`), so ``pytest -m "not e2e"`` is the pure set, and stays so.
"""

from __future__ import annotations

import sys
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import pytest

from tests.support.daemon import DaemonProcess, start_daemon
from tests.support.zenoh_peer import ZenohTap

# Audit events (see the Python docs' audit events table) by which a test reaches outside its process.
_IO_EVENTS = frozenset({"socket.__new__", "subprocess.Popen", "os.posix_spawn", "os.fork", "os.system",
                        "os.exec"})
_pure_test: list[str] = []  # the node id of the running test while it is not marked e2e


def _refuse_io_outside_e2e(event: str, args: tuple[Any, ...]) -> None:
    if _pure_test and event in _IO_EVENTS:
        raise RuntimeError(f"{_pure_test[0]}: {event} in a test not marked e2e (mark it @pytest.mark.e2e)")


sys.addaudithook(_refuse_io_outside_e2e)


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_protocol(item: pytest.Item, nextitem: pytest.Item | None) -> Iterator[None]:
    if item.get_closest_marker("e2e") is None:
        _pure_test.append(item.nodeid)
    try:
        yield
    finally:
        _pure_test.clear()


def _daemons(node: pytest.Item | pytest.Collector, tmp_dir: Path) -> Iterator[Callable[..., DaemonProcess]]:
    """A daemon factory whose daemons are listed on ``node`` (for the failure report) and stopped at the end."""
    started: list[DaemonProcess] = []

    def start(*extra: str, **kwargs: Any) -> DaemonProcess:
        daemon = start_daemon(tmp_dir / f"daemon{len(started)}", *extra, **kwargs)
        started.append(daemon)
        return daemon

    node.fcu_daemons = started
    yield start
    for daemon in started:
        daemon.stop()


@pytest.fixture
def fcu_daemon(request: pytest.FixtureRequest, tmp_path: Path) -> Iterator[Callable[..., DaemonProcess]]:
    """Factory: ``fcu_daemon(*extra_args, gcs_client=True, external_api=False, zenoh=False, wait_heartbeat=30.0)``
    starts a daemon (see :func:`~tests.support.daemon.start_daemon`); every daemon it started is stopped at
    teardown."""
    yield from _daemons(request.node, tmp_path)


@pytest.fixture(scope="class")
def shared_fcu_daemon(request: pytest.FixtureRequest,
                      tmp_path_factory: pytest.TempPathFactory) -> Iterator[Callable[..., DaemonProcess]]:
    """:func:`fcu_daemon` for one flight that the tests of a class check in turn (a class-scoped fixture of
    theirs starts it and flies the common part); its daemons stop after the class's last test."""
    yield from _daemons(request.node, tmp_path_factory.mktemp("shared-daemons"))


@pytest.fixture
def zenoh_tap() -> Iterator[Callable[..., ZenohTap]]:
    """Factory of :class:`~tests.support.zenoh_peer.ZenohTap`; every session it opened is closed at teardown
    (zenoh hangs at exit otherwise)."""
    taps: list[ZenohTap] = []

    def open_tap(*args: Any, **kwargs: Any) -> ZenohTap:
        taps.append(ZenohTap(*args, **kwargs))
        return taps[-1]

    yield open_tap
    for tap in taps:
        tap.close()


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_makereport(item: pytest.Item, call: pytest.CallInfo) -> Iterator[None]:
    outcome = yield
    report = outcome.get_result()
    if report.failed:
        daemons = [daemon for node in item.listchain() for daemon in getattr(node, "fcu_daemons", [])]
        for i, daemon in enumerate(daemons):
            report.sections.append((f"fcu run #{i} stderr", daemon.stderr_text()[-6000:]))


def pytest_sessionstart(session: pytest.Session) -> None:
    """Compile every kernel once, before any test (and before pytest-xdist starts its workers): every
    ``fcu run`` started later loads them from the on-disk cache instead of compiling them in the background
    during a timed test.  Load
    matplotlib's font list too: on a fresh machine building it runs ``fc-list``, a process, which a pure
    test that draws a figure must not be blamed for."""
    import matplotlib.font_manager  # noqa: F401

    # registers the fleet's kernel and the streams' packer, compiled with the core's
    import fcu.autopilot.fleet_kernel
    import fcu.mavlink.fleet_telemetry  # noqa: F401
    from fcu.core.flight_core import compile_kernel

    compile_kernel(wait=True)
