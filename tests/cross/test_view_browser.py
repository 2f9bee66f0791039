"""The view in a real browser: headless Chromium (Debian's) loads the page against a running
seeded match, and against a recording, and what the page says it drew (its #drawn mirror, in
field metres converted back from canvas pixels) is checked against the truth.

Artifacts in the test's tmp folder: ``view.png`` (the screenshot; also copied to
``$CROSS_VIEW_SCREENSHOT`` when set) and ``latency.json`` (the browser's own latency figures,
with the load average while it ran)."""

from __future__ import annotations

import json
import os
import shutil
import signal
import time
from collections import deque

import pytest

from cross import keys
from cross.codec import Decoder
from cross.messages import Truth
from experiment.launch import launch
from sim_bridge.recording import read_recording
from view_harness import CHROMIUM, NO_CHROMIUM, ROOT, Chromium, viewer, wait_until, write_recording

pytestmark = pytest.mark.skipif(CHROMIUM is None, reason=NO_CHROMIUM)

TOLERANCE_M = 0.03  # the page's pixels are about 1.2 cm; the mirror goes through them
LATENCY_P95_MS = 100.0


def _assert_drawn_where(drawn: dict, truth: Truth) -> None:
    by_robot = {(r["team"], r["robot"]): r for r in drawn["robots"]}
    assert set(by_robot) == {(r.team, r.robot) for r in truth.robots} and len(by_robot) == 4, drawn["robots"]
    for r in truth.robots:
        d = by_robot[(r.team, r.robot)]
        assert abs(d["x"] - r.x_m) <= TOLERANCE_M and abs(d["y"] - r.y_m) <= TOLERANCE_M, (r, d)
    ball = drawn["ball"]
    assert abs(ball["x"] - truth.ball.x_m) <= TOLERANCE_M and abs(ball["y"] - truth.ball.y_m) <= TOLERANCE_M, ball


def _live_complete(drawn: dict) -> dict | None:
    ready = (len(drawn.get("robots", [])) == 4 and drawn.get("ball") and drawn.get("cases")
             and drawn["latency"]["n"] >= 100 and len(drawn.get("beliefs", [])) == 4
             and drawn.get("source") == "stream")  # the simulator's view stream, not every message
    return drawn if ready else None


def _keep_screenshot(browser: Chromium, path) -> None:
    browser.screenshot(path)
    if os.environ.get("CROSS_VIEW_SCREENSHOT"):
        shutil.copyfile(path, os.environ["CROSS_VIEW_SCREENSHOT"])


@pytest.mark.slow
@pytest.mark.timeout(300)
def test_the_page_draws_a_live_seeded_match_where_the_truth_says_and_explains_its_case(tmp_path):
    heard: deque[bytes] = deque(maxlen=20_000)
    # trial after trial until the test stops it: one trial (11.6 s of realtime) can end before a
    # browser on a loaded host has drawn a hundred frames, and then the stream ends with it
    sets = ["trials=0", "sim.seed=1", "run.mode=realtime", f'run.folder="{tmp_path / "runs"}"']
    with launch(ROOT / "compose" / "match.toml", sets, single_process=True, stop_signal=signal.SIGTERM) as match:
        match.session.declare_subscriber(keys.SIM_TRUTH, lambda s: heard.append(s.payload.to_bytes()))
        with viewer("--listen", "127.0.0.1:0", "--zenoh-connect", match.hub, timeout_s=60) as (_, url):
            browser = Chromium(url, tmp_path / "chromium")
            try:
                drawn = wait_until(lambda: _live_complete(browser.drawn()), 150, 0.5)
                assert drawn, f"the page never drew the whole match: {browser.drawn()}"
                _keep_screenshot(browser, tmp_path / "view.png")
                case_text = browser.evaluate("document.getElementById('cases').textContent")
            finally:
                browser.close()
    decoder = Decoder()
    # every trial counts its ticks from 0 again: the stamp tells the trials apart (to within the
    # page's float64, which holds a stamp in nanoseconds to a few hundred)
    tick, stamp_ns = drawn["truth"]["tick"], drawn["truth"]["stamp_ns"]
    truths = [t for t in (decoder.decode(keys.SIM_TRUTH, p, Truth) for p in heard)
              if t is not None and t.tick == tick and abs(t.stamp_ns - stamp_ns) < 1_000]
    assert len(truths) == 1, f"the page drew tick {tick} at {stamp_ns}, which the test heard {len(truths)} times"
    _assert_drawn_where(drawn, truths[0])
    assert {c["team"] for c in drawn["coordinators"]} >= {"blue"}, drawn["coordinators"]
    assert len(drawn["cones"]) == 4
    case = drawn["cases"][0]
    assert case["case"] and isinstance(case["sim"], float) and case["case"] in case_text, (case, case_text)
    latency = {**drawn["latency"], "load_average_1m": os.getloadavg()[0], "mode": "realtime"}
    (tmp_path / "latency.json").write_text(json.dumps(latency) + "\n")
    print("view latency:", json.dumps(latency))
    assert latency["p95_ms"] <= LATENCY_P95_MS, latency


@pytest.mark.slow
@pytest.mark.timeout(120)
def test_the_page_plays_pauses_and_seeks_a_recording_and_hides_the_truth_on_request(tmp_path):
    path = write_recording(tmp_path, 120)
    truths = read_recording(path).truths
    with viewer("--replay", str(path), "--listen", "127.0.0.1:0") as (_, url):
        browser = Chromium(url, tmp_path / "chromium")
        try:
            def at(index: int):
                return lambda: (d := browser.drawn()).get("replay", {}).get("index") == index and d

            first = wait_until(at(0), 30)
            assert first and first["mode"] == "replay", browser.drawn()
            _assert_drawn_where(first, truths[0])
            browser.evaluate("(() => { const s = document.getElementById('seek'); s.value = '80';"
                             " s.dispatchEvent(new Event('input')); })()")
            seeked = wait_until(at(80), 10)
            assert seeked, browser.drawn()
            _assert_drawn_where(seeked, truths[80])
            browser.evaluate("document.getElementById('play').click()")
            playing = wait_until(lambda: (d := browser.drawn())["replay"]["index"] > 85 and d, 10)
            assert playing and playing["replay"]["playing"], browser.drawn()
            browser.evaluate("document.getElementById('play').click()")
            time.sleep(0.3)
            paused = browser.drawn()["replay"]
            time.sleep(0.6)
            assert not paused["playing"] and browser.drawn()["replay"]["index"] == paused["index"]
            browser.evaluate("(() => { const c = document.getElementById('show-truth'); c.checked = false;"
                             " c.dispatchEvent(new Event('change')); })()")
            hidden = wait_until(lambda: (d := browser.drawn())["truth_shown"] is False and d, 10)
            assert hidden and hidden["robots"] == [] and hidden["ball"] is None
            browser.evaluate("(() => { const s = document.getElementById('seek'); s.value = '119';"
                             " s.dispatchEvent(new Event('input')); })()")
            last = wait_until(at(119), 10)
            assert last and last["referee"]["outcome"] == "goal", last
        finally:
            browser.close()
