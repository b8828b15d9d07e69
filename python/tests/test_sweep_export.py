"""`mazerl sweep export DIR --parquet FILE` read back with pyarrow equals the JSON records: one row
per run in runs.jsonl's order, a column for every field (settings from configs.jsonl, metrics,
timing, the curve as lists), typed, nulls where the record has null."""

import json
import pathlib
import subprocess

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from test_learners import mazerl_bin

ROOT = pathlib.Path(__file__).resolve().parents[2]
MAZE = ROOT / "mazes/tiny-5x5.txt"

SPECS = {
    "q": f"""
algorithm = "q"
name = "export-q"
seed = 4
repeats = 3
[fixed]
maze = "{MAZE}"
max_steps = 200
[cases]
alpha = [0.5, 0.9]
episodes = [30, 40]
[grid]
no_epsilon = [false, true]
""",
    "dqn": f"""
algorithm = "dqn"
name = "export-dqn"
seed = 5
repeats = 2
[fixed]
maze = "{MAZE}"
iterations = 60
max_steps = 50
buffer = 500
learn_start = 16
batch_size = 8
check_every = 5
[grid]
hidden = [4, 9]
""",
}


def flat_records(folder):
    """Each line of runs.jsonl as one flat dict keyed like the table's columns."""
    configs = [json.loads(l) for l in (folder / "configs.jsonl").read_text().splitlines()]
    rows = []
    for line in (folder / "runs.jsonl").read_text().splitlines():
        r = json.loads(line)
        row = {k: r[k] for k in ("id", "config", "repeat", "seed")}
        c = configs[r["config"]]
        row["case"] = c["case"]
        row.update(c["settings"])
        for part in ("metrics", "timing"):
            for k, v in r[part].items():
                row[f"{part}.{k}" if k in row else k] = v
        for k, v in r["curve"].items():
            row[f"curve_{k}"] = v
        rows.append(row)
    return rows


def same(kind, cell, value):
    if cell is None or value is None:
        return cell is None and value is None
    if pa.types.is_list(kind):
        return len(cell) == len(value) and all(same(kind.value_type, c, v) for c, v in zip(cell, value))
    if pa.types.is_float32(kind):
        return np.float32(cell) == np.float32(value)
    if pa.types.is_boolean(kind):
        return cell is value
    return type(cell) is type(value) and cell == value


@pytest.mark.parametrize("algorithm", ["q", "dqn"])
def test_the_parquet_export_equals_the_json_records(tmp_path, algorithm):
    spec = tmp_path / "spec.toml"
    spec.write_text(SPECS[algorithm])
    out = tmp_path / "out"
    run = lambda *a: subprocess.run([mazerl_bin(), *a], check=True, capture_output=True, text=True)
    run("sweep", "run", str(spec), "--out", str(out), "--backend", "cpu", "--batch", "5")
    table_path = tmp_path / "runs.parquet"
    done = run("sweep", "export", str(out), "--parquet", str(table_path))
    records = flat_records(out)
    assert f"wrote {len(records)} runs" in done.stderr
    table = pq.read_table(table_path)
    assert table.num_rows == len(records) == (12 if algorithm == "q" else 4)
    assert sorted(table.column_names) == sorted(records[0])
    types = {f.name: f.type for f in table.schema}
    assert types["id"] == types["seed"] == pa.uint32()
    assert types["gamma"] == pa.float32() and types["maze"] == pa.string()
    assert types["converged"] == pa.bool_() and types["mean_steps"] == pa.float64()
    assert types["curve_steps"] == pa.list_(pa.float64())
    if algorithm == "q":
        assert types["case"] == pa.uint32() and types["metrics.episodes"] == pa.uint32()
    else:
        assert types["hidden"] == pa.uint32() and types["curve_loss"] == pa.list_(pa.float64())
    for row, record in zip(table.to_pylist(), records):
        for name, value in record.items():
            assert same(types[name], row[name], value), (record["id"], name, row[name], value)
