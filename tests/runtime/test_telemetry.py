import enum
import json
import threading
import time
from pathlib import Path

import numpy as np
import pytest

from quadnav.errors import InvalidInput
from quadnav.runtime.telemetry import (
    SCHEMA,
    TELEMETRY_FILENAME,
    Telemetry,
    follow_telemetry,
    format_record,
    read_telemetry,
)


class Color(enum.StrEnum):
    RED = "red"


def test_records_roundtrip(tmp_path):
    echoed = []
    tel = Telemetry(tmp_path, echo=echoed.append)
    assert tel.path == tmp_path / TELEMETRY_FILENAME
    tel.event("state", "planning", state="planning", previous="scanning")
    tel.t_sim = 1.5
    tel.cycle(0, timings_ms={"vision": np.float32(12.5), "plan": 3.0}, plan_status=Color.RED,
              goal=np.array([2.0, 1.0]), bad=float("nan"), path=Path("a/b"))
    (tmp_path / "hm_000.png").write_bytes(b"x")
    tel.artifact("heightmap_png", tmp_path / "hm_000.png", cycle=0)
    tel.pose(1.5, 0.1, -0.2, 0.05)
    recs = read_telemetry(tmp_path)
    assert [r["type"] for r in recs] == ["meta", "event", "cycle", "artifact", "pose"]
    assert [r["seq"] for r in recs] == list(range(5))
    assert recs[0]["schema"] == SCHEMA
    assert recs[1]["t_sim"] is None and recs[2]["t_sim"] == 1.5
    c = recs[2]
    assert c["timings_ms"] == {"vision": 12.5, "plan": 3.0}
    assert c["plan_status"] == "red" and c["goal"] == [2.0, 1.0] and c["bad"] is None and c["path"] == "a/b"
    assert recs[3]["path"] == "hm_000.png"
    assert recs[4] == {**recs[4], "x": 0.1, "y": -0.2, "yaw": 0.05, "source": "odom"}
    assert len(echoed) == 5 and echoed[1]["kind"] == "state"
    assert tel.records[-1]["type"] == "pose"
    # every line is strict JSON (no NaN tokens)
    for line in (tmp_path / TELEMETRY_FILENAME).read_text().splitlines():
        json.loads(line, parse_constant=lambda s: pytest.fail(f"non-standard JSON constant {s}"))
    tel.close()
    with pytest.raises(InvalidInput):
        tel.event("info", "after close")


def test_each_line_is_flushed_immediately(tmp_path):
    tel = Telemetry(tmp_path / "t.jsonl")
    tel.event("info", "hello")
    # read by another handle without closing: the line must already be there
    assert read_telemetry(tmp_path / "t.jsonl")[-1]["message"] == "hello"
    tel.close()


def test_reserved_and_bad_fields(tmp_path):
    tel = Telemetry(None)
    with pytest.raises(InvalidInput, match="reserved"):
        tel.event("info", "x", seq=3)
    with pytest.raises(InvalidInput):
        tel.event("", "x")
    rec = tel.event("info", "obj", thing=object())  # unserialisable -> repr, never a crash
    assert "object" in json.dumps(rec, default=repr)


def test_thread_safety(tmp_path):
    tel = Telemetry(tmp_path)

    def worker(k):
        for i in range(200):
            tel.cycle(i, worker=k, data=list(range(20)))

    threads = [threading.Thread(target=worker, args=(k,)) for k in range(4)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    tel.close()
    recs = read_telemetry(tmp_path)
    assert len(recs) == 1 + 800
    assert [r["seq"] for r in recs] == list(range(801))
    for k in range(4):
        assert [r["index"] for r in recs if r.get("worker") == k] == list(range(200))


def test_read_skips_partial_last_line_and_reports_bad_lines(tmp_path):
    p = tmp_path / TELEMETRY_FILENAME
    p.write_text('{"type":"event","seq":0}\n{"type":"ev')
    assert len(read_telemetry(p)) == 1
    p.write_text('{"type":"event","seq":0}\nnot json\n{"type":"pose","seq":2}\n')
    with pytest.raises(InvalidInput, match=":2:"):
        read_telemetry(p)
    assert [r["seq"] for r in read_telemetry(p, strict=False)] == [0, 2]
    with pytest.raises(InvalidInput, match="no such"):
        read_telemetry(tmp_path / "missing.jsonl")


def test_follow_sees_appended_records_and_truncation(tmp_path):
    p = tmp_path / TELEMETRY_FILENAME
    stop = threading.Event()
    got = []

    def consume():
        for rec in follow_telemetry(p, poll_s=0.01, stop=stop):
            got.append(rec)

    th = threading.Thread(target=consume, daemon=True)
    th.start()  # before the file exists
    tel = Telemetry(p)
    for i in range(3):
        tel.cycle(i)
    deadline = time.monotonic() + 5
    while len(got) < 4 and time.monotonic() < deadline:
        time.sleep(0.01)
    assert [r["type"] for r in got] == ["meta", "cycle", "cycle", "cycle"]
    tel.close()
    # a new run truncates the file: the follower starts over
    tel2 = Telemetry(p)
    tel2.event("info", "second run")
    while len(got) < 6 and time.monotonic() < deadline:
        time.sleep(0.01)
    assert got[-1].get("message") == "second run"
    stop.set()
    th.join(2)
    assert not th.is_alive()
    tel2.close()


def test_follow_from_end_and_idle_timeout(tmp_path):
    tel = Telemetry(tmp_path)
    tel.event("info", "old")
    recs = list(follow_telemetry(tmp_path, from_start=False, poll_s=0.01, idle_timeout_s=0.1))
    assert recs == []
    assert len(list(follow_telemetry(tmp_path, poll_s=0.01, idle_timeout_s=0.1))) == 2


def test_format_record():
    line = format_record({"type": "event", "t_sim": 3.0, "kind": "state", "message": "walking", "state": "walking"})
    assert "[state] walking" in line and "3.00s" in line
    assert "cycle 4" in format_record({"type": "cycle", "index": 4, "t_sim": None, "t_wall": 0,
                                       "timings_ms": {"vision": 12.345}})


def test_append_continues_numbering(tmp_path):
    with Telemetry(tmp_path) as tel:
        tel.event("info", "first")
    with Telemetry(tmp_path, append=True) as tel:
        tel.event("info", "second")
    assert [r["seq"] for r in read_telemetry(tmp_path)] == [0, 1, 2, 3]


def test_clock_stamps_t_sim(tmp_path):
    class Clk:
        t = 7.0

        def now(self):
            return self.t

    clk = Clk()
    tel = Telemetry(tmp_path, clock=clk)
    clk.t = 9.5
    assert tel.event("info", "x")["t_sim"] == 9.5
    with pytest.raises(InvalidInput):
        tel.t_sim = 1.0
    with pytest.raises(InvalidInput):
        Telemetry(None, clock=object())
    assert read_telemetry(tmp_path)[0]["t_sim"] == 7.0
