"""Benchmark results as data: the manifest every result JSON carries."""

import json

import jax

from jaxscale.testing.results import write_result


def test_result_json_carries_its_manifest(tmp_path):
    path = tmp_path / "sub" / "r.json"
    out = write_result(str(path), "benchmarks/x.py", ["--n", "3"], {"rows": [{"a": 1.5}]}, extra={"sync": True})
    back = json.loads(path.read_text())
    assert back == json.loads(json.dumps(out))
    m = back["manifest"]
    assert m["script"] == "benchmarks/x.py" and m["args"] == ["--n", "3"]
    assert m["versions"]["jax"] == jax.__version__
    assert m["machine"]["cpus"] >= 1 and m["machine"]["device"].startswith("cpu")
    assert m["settings"] == {"sync": True}
    assert m["commit"] is None or len(m["commit"].split("+")[0]) == 40
    assert back["data"] == {"rows": [{"a": 1.5}]}
