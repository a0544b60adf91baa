import json

from quadnav import benchmarking


def test_harness_compares_ours_and_reference(tmp_path):
    (tmp_path / "bench_toy.py").write_text(
        "from quadnav.benchmarking import benchmark, report\n"
        "import time\n"
        "@benchmark('toy.fast', group='toy', role='ours')\n"
        "def f(quick):\n    return lambda: sum(range(10))\n"
        "@benchmark('toy.slow', group='toy', role='reference')\n"
        "def g(quick):\n    return lambda: time.sleep(0.002)\n"
        "@report('toy.report')\n"
        "def r(quick):\n    return {'x': 1}\n"
    )
    doc = benchmarking.run(quick=True, directory=tmp_path, select="toy")
    assert doc["schema"] == "quadnav.bench/1"
    assert set(doc["results"]) == {"toy.fast", "toy.slow"}
    (cmp,) = doc["comparisons"]
    assert cmp["speedup"] > 1
    assert doc["reports"]["toy.report"] == {"x": 1}
    json.dumps(doc)
    assert "toy.fast" in benchmarking.format_table(doc)
