"""Fixtures of the GCS tests: a recorded run written with the real bag writer, a browser.

The recorded run is a closed-form platoon: the leader drives at ``V`` [m/s], every follower
keeps exactly the constant-time-headway gap ``h V + d`` (DESIGN.md spacing policy), so its
spacing error is 0 and vehicle ``i``'s front bumper is at ``V t - i (h V + d + length)``.
"""

from __future__ import annotations

import math
import os
import shutil
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pytest

from platoonlab.io import msgs
from platoonlab.io.bags import SegmentedWriter
from platoonlab.runtime import keys

CHROMIUM = Path("/usr/bin/chromium")
CHROMIUM_ARGS = [
    "--no-sandbox",
    "--disable-gpu",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--no-first-run",
]
ARTIFACTS = Path(__file__).resolve().parents[2] / "test-artifacts"
WAIT = 30_000
"""Longest wait for a page to reach a state [ms]: generous, for a loaded 2-core CI machine."""
FIRST_START = 120.0
"""Longest wait for a fresh browser's first page [s] (an empty font cache is built then)."""
_PAGE_STATE = """() => ({
  connection: document.getElementById('conn') && document.getElementById('conn').textContent,
  message: document.getElementById('message') && document.getElementById('message').textContent,
  visibility: document.visibilityState,
  received: window.gcs ? window.gcs.received.length : null,
  connections: window.gcs ? window.gcs.connections : null,
  t: window.gcs && window.gcs.snapshot ? window.gcs.snapshot.t : null,
})"""


def until(page: Any, expression: str, timeout: float = WAIT) -> None:
    """Wait until ``expression`` is true in ``page``, polled every 100 ms.

    Interval polling, not Playwright's default of animation frames: a page that is not in
    front gets none, so it would never be looked at again. On a timeout the assertion says
    what the page showed (connection, message, pushes received), not only that it waited.
    """
    from playwright.sync_api import Error as PlaywrightError

    try:
        page.wait_for_function(expression, polling=100, timeout=timeout)
    except PlaywrightError as exc:
        try:
            state = page.evaluate(_PAGE_STATE)
        except PlaywrightError as again:
            state = f"(not readable: {again.message})"
        raise AssertionError(
            f"{expression!r} not true within {timeout / 1000:g} s; the page showed {state}"
            f" ({exc.message.splitlines()[0]})"
        ) from None


@dataclass(frozen=True)
class SyntheticRun:
    """The closed-form platoon written into ``path``."""

    path: Path
    vehicles: int = 3
    speed: float = 2.0  # V [m/s]
    headway: float = 0.78  # h [s]
    standstill: float = 0.6  # d [m]
    length: float = 0.5  # [m]
    duration: float = 4.0  # [s]
    rate: float = 10.0  # [Hz]
    t0_ns: int = 1_700_000_000_000_000_000

    @property
    def gap(self) -> float:
        return self.headway * self.speed + self.standstill

    def position(self, i: int, t: float) -> float:
        return self.speed * t - i * (self.gap + self.length)


def write_run(run: SyntheticRun) -> None:
    """Write the run as a launch would: one recording per vehicle, ``vehicle<i>/``."""
    steps = round(run.duration * run.rate) + 1
    mode = {0: msgs.constant("VehicleState", "MODE_LEADER")}
    cacc = msgs.constant("VehicleState", "MODE_CACC")
    for i in range(run.vehicles):
        with SegmentedWriter(run.path / f"vehicle{i}", segment=1e6) as writer:
            for k in range(steps):
                t = k / run.rate
                ns = run.t0_ns + round(t * 1e9)
                gap = run.gap if i > 0 else math.nan
                common: dict[str, Any] = {"vehicle": i, "seq": k + 1, "stamp_ns": ns, "t": t}
                state = msgs.make(
                    "VehicleState",
                    **common,
                    p=run.position(i, t),
                    v=run.speed,
                    a=0.0,
                    u=0.0,
                    gap=gap,
                    mode=mode.get(i, cacc),
                )
                beat = msgs.make(
                    "Heartbeat", **common, mode=mode.get(i, cacc), started=True, recording=True
                )
                _write(writer, keys.vehicle("platoon", i, "state"), state, ns)
                _write(writer, keys.vehicle("platoon", i, "heartbeat"), beat, ns)
                if i > 0:
                    # the predecessor's beacon as received (1 ms later): recorded twice
                    pred = msgs.make(
                        "VehicleState",
                        vehicle=i - 1,
                        seq=k + 1,
                        stamp_ns=ns,
                        t=t,
                        p=run.position(i - 1, t),
                        v=run.speed,
                        a=0.0,
                        u=0.0,
                        gap=run.gap if i > 1 else math.nan,
                        mode=mode.get(i - 1, cacc),
                    )
                    _write(writer, keys.vehicle("platoon", i - 1, "state"), pred, ns + 1_000_000)
                    cmd = msgs.make(
                        "ControlCommand",
                        **common,
                        u=0.0,
                        u_applied=0.0,
                        v_ref=run.speed,
                        p_est=run.position(i, t),
                        v_est=run.speed,
                        a_est=0.0,
                        gap=gap,
                        spacing_error=0.0,
                        mode=cacc,
                        period=1 / run.rate,
                    )
                    _write(writer, keys.vehicle("platoon", i, "cmd"), cmd, ns)
                    link = msgs.make(
                        "Link",
                        sender=i - 1,
                        received=k + 1,
                        lost=0,
                        loss=0.0,
                        delay_last=0.002,
                        delay_mean=0.002,
                        delay_max=0.003,
                        age=0.1,
                        stale=False,
                    )
                    stats = msgs.make(
                        "LinkStats", **common, links=[link], forged=0, replayed=0, malformed=0
                    )
                    _write(writer, keys.vehicle("platoon", i, "links"), stats, ns)


def _write(writer: SegmentedWriter, key: str, msg: Any, ns: int) -> None:
    writer.write(keys.bag_topic(key), msg.__msgtype__, msgs.encode(msg), ns)


def pytest_configure(config: pytest.Config) -> None:
    config.addinivalue_line("markers", "process: starts real processes on loopback (slow)")


@pytest.fixture(scope="session")
def synthetic_run(tmp_path_factory: pytest.TempPathFactory) -> SyntheticRun:
    run = SyntheticRun(tmp_path_factory.mktemp("bag") / "run")
    write_run(run)
    return run


def _warm_up(browser: Any) -> None:
    """Render one page with text before any test: a fresh machine's first page waits for
    fontconfig to build its cache, which must not eat a test's own wait."""
    page = browser.new_page()
    try:
        page.set_default_timeout(FIRST_START * 1000)
        page.set_content("<p style='font-family: sans-serif'>platoonlab 0.123</p>")
        page.screenshot()
    finally:
        page.close()


@pytest.fixture(scope="package")
def browser() -> Iterator[Any]:
    """Debian's chromium driven by Playwright; skipped when missing (fails when CI=true).

    Package scope: Playwright's sync API keeps an event loop running in this thread while
    it is open, so it must be closed before the tests of other folders (``asyncio.run``).
    """
    if not CHROMIUM.exists() and shutil.which("chromium") is None:
        reason = "chromium not installed (apt-get install chromium)"
        if os.environ.get("CI") == "true":
            pytest.fail(reason)
        pytest.skip(reason)
    from playwright.sync_api import sync_playwright

    with sync_playwright() as pw:
        b = pw.chromium.launch(executable_path=str(CHROMIUM), args=CHROMIUM_ARGS)
        try:
            _warm_up(b)
            yield b
        finally:
            b.close()
