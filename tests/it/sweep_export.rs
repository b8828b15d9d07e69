//! `sweep export DIR --parquet FILE` (issue 29 item 3): the Parquet table read back with the
//! parquet crate equals the JSON records cell by cell (Q-learning with cases, DQN, halving and PBT), a large folder
//! is written in row groups, a folder of the first format exports as its conversion does, and bad
//! input (a missing folder, a FIFO, a torn last line, a record of another spec) gets one line and
//! loses nothing. The same comparison from pyarrow is in
//! `python/tests/test_sweep_export.py`.

use std::fs::File;
use std::path::Path;

use arrow_array::cast::AsArray;
use arrow_array::types::{Float32Type, Float64Type, UInt32Type, UInt64Type};
use arrow_array::{Array, RecordBatch};
use arrow_schema::DataType;
use parquet::arrow::arrow_reader::ParquetRecordBatchReaderBuilder;
use serde_json::{Map, Value};

use super::sweep::{lib_run, mazerl, p, tiny_dqn_spec, tiny_spec, tmp};
use super::sweep_scale::{format_1_folder, scale_spec, synthetic_folder};
use super::sweep_search::{pbt_spec, sampled_q};
use mazerl::sweep::export::export_parquet_with;
use mazerl::sweep::{Shard, Spec};

/// The Parquet file's batches and its row groups' sizes.
fn read_parquet(file: &Path) -> (Vec<RecordBatch>, Vec<i64>) {
    let builder = ParquetRecordBatchReaderBuilder::try_new(File::open(file).unwrap()).unwrap();
    let groups = builder.metadata().row_groups().iter().map(|g| g.num_rows()).collect();
    let batches = builder.build().unwrap().map(|b| b.unwrap()).collect();
    (batches, groups)
}

/// Each run of `dir` as one flat JSON object keyed like the table's columns: the line's own
/// fields, its configuration's case and settings from configs.jsonl, `metrics`, `timing` and
/// `curve` flattened (`curve_every`, `curve_steps`, `curve_loss`) and, when `scheduled`, the
/// `schedule` object's fields (null where absent), in the order of
/// runs.jsonl.
fn flat_records(dir: &Path, scheduled: bool) -> Vec<Map<String, Value>> {
    let configs: Vec<Value> = std::fs::read_to_string(dir.join("configs.jsonl"))
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    let text = std::fs::read_to_string(dir.join("runs.jsonl")).unwrap();
    text.lines()
        .filter_map(|l| serde_json::from_str::<Value>(l).ok())
        .map(|v| {
            let mut row = Map::new();
            for k in ["id", "config", "repeat", "seed"] {
                row.insert(k.into(), v[k].clone());
            }
            let c = &configs[v["config"].as_u64().unwrap() as usize];
            row.insert("case".into(), c["case"].clone());
            for (k, s) in c["settings"].as_object().unwrap() {
                row.insert(k.clone(), s.clone());
            }
            for part in ["metrics", "timing"] {
                for (k, m) in v[part].as_object().unwrap() {
                    let key = if row.contains_key(k) { format!("{part}.{k}") } else { k.clone() };
                    row.insert(key, m.clone());
                }
            }
            for (k, c) in v["curve"].as_object().unwrap() {
                row.insert(format!("curve_{k}"), c.clone());
            }
            if scheduled {
                let s = &v["schedule"];
                row.insert("rung".into(), s["rung"].clone());
                row.insert("lineage".into(), s["lineage"].clone());
                row.insert("population_steps".into(), s["population_steps"].clone());
                row.insert("first_shortest_episode".into(), s["first_shortest"][0].clone());
                row.insert("first_shortest_steps".into(), s["first_shortest"][1].clone());
            }
            row
        })
        .collect()
}

/// True when cell `i` of `a` holds JSON value `v` exactly (f32 cells: the JSON number read as f32).
fn cell_is(a: &dyn Array, i: usize, v: &Value) -> bool {
    if a.is_null(i) {
        return v.is_null();
    }
    match a.data_type() {
        DataType::UInt32 => v.as_u64() == Some(a.as_primitive::<UInt32Type>().value(i) as u64),
        DataType::UInt64 => v.as_u64() == Some(a.as_primitive::<UInt64Type>().value(i)),
        DataType::Float32 => v.as_f64().map(|x| x as f32) == Some(a.as_primitive::<Float32Type>().value(i)),
        DataType::Float64 => v.as_f64() == Some(a.as_primitive::<Float64Type>().value(i)),
        DataType::Boolean => v.as_bool() == Some(a.as_boolean().value(i)),
        // JSON text (`lineage`) is compared as the JSON it holds.
        DataType::Utf8 if !v.is_string() => {
            serde_json::from_str::<Value>(a.as_string::<i32>().value(i)).is_ok_and(|cell| cell == *v)
        }
        DataType::Utf8 => v.as_str() == Some(a.as_string::<i32>().value(i)),
        DataType::List(_) => {
            let items = a.as_list::<i32>().value(i);
            let Some(json) = v.as_array() else { return false };
            json.len() == items.len() && json.iter().enumerate().all(|(k, x)| cell_is(items.as_ref(), k, x))
        }
        other => panic!("a column of type {other} in the export"),
    }
}

/// Asserts that `file` holds the runs of `dir`, row for line, with a column for every field of
/// every record and no other, and returns the table's column names.
fn assert_table_is_the_records(dir: &Path, file: &Path) -> Vec<String> {
    let (batches, _) = read_parquet(file);
    let records = flat_records(dir, batches[0].schema().field_with_name("rung").is_ok());
    let schema = batches[0].schema();
    let names: Vec<String> = schema.fields().iter().map(|f| f.name().clone()).collect();
    let mut keys: Vec<&String> = records[0].keys().collect();
    keys.sort();
    let mut sorted: Vec<&String> = names.iter().collect();
    sorted.sort();
    assert_eq!(sorted, keys, "the table's columns and the records' fields");
    let mut row = 0;
    for b in &batches {
        for i in 0..b.num_rows() {
            let r = &records[row];
            for (name, col) in names.iter().zip(b.columns()) {
                assert!(
                    cell_is(col.as_ref(), i, &r[name]),
                    "run {}: column {name}: {:?} vs {}",
                    r["id"],
                    col.slice(i, 1),
                    r[name]
                );
            }
            row += 1;
        }
    }
    assert_eq!(row, records.len());
    names
}

/// The type of column `name`.
fn column_type(file: &Path, name: &str) -> DataType {
    let (batches, _) = read_parquet(file);
    batches[0].schema().field_with_name(name).unwrap().data_type().clone()
}

#[test]
fn q_and_dqn_exports_equal_the_json_records_cell_by_cell() {
    let dir = tmp("export-records");
    let q = dir.join("q");
    lib_run(&tiny_spec(&dir, 4), &q, 5, Shard::ALL, false);
    let file = dir.join("q.parquet");
    let (code, text) = mazerl(&["sweep", "export", p(&q), "--parquet", p(&file)]);
    assert_eq!(code, 0, "{text}");
    assert!(text.contains("wrote 12 runs"), "{text}");
    let names = assert_table_is_the_records(&q, &file);
    assert!(names.contains(&"metrics.episodes".to_string()) && names.contains(&"episodes".to_string()));
    for (name, ty) in [
        ("id", DataType::UInt32),
        ("case", DataType::UInt32),
        ("alpha", DataType::Float32),
        ("episodes", DataType::UInt32),
        ("no_epsilon", DataType::Boolean),
        ("maze", DataType::Utf8),
        ("converged", DataType::Boolean),
        ("converged_episode", DataType::UInt32),
        ("mean_steps", DataType::Float64),
        ("batch_seconds", DataType::Float64),
    ] {
        assert_eq!(column_type(&file, name), ty, "{name}");
    }
    assert!(
        matches!(column_type(&file, "curve_steps"), DataType::List(f) if *f.data_type() == DataType::Float64)
    );

    let dqn = dir.join("dqn");
    lib_run(&tiny_dqn_spec(&dir), &dqn, 3, Shard::ALL, false);
    let file = dir.join("dqn.parquet");
    let (code, text) = mazerl(&["sweep", "export", p(&dqn), "--parquet", p(&file)]);
    assert_eq!(code, 0, "{text}");
    let names = assert_table_is_the_records(&dqn, &file);
    for n in ["hidden", "lr", "updates", "r2_targets", "agent_seconds", "curve_loss"] {
        assert!(names.contains(&n.to_string()), "{n} in {names:?}");
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn halving_and_pbt_exports_carry_each_records_schedule() {
    let dir = tmp("export-schedule");
    let halving = "[schedule]\nkind = \"halving\"\nrungs = [8, 20]\nkeep = 0.5\nmetric = \"mean_steps\"";
    for (name, spec) in [("halving", sampled_q(&dir, halving, 8, 2, 30)), ("pbt", pbt_spec(&dir))] {
        let out = dir.join(name);
        lib_run(&spec, &out, 64, Shard::ALL, false);
        let file = dir.join(format!("{name}.parquet"));
        let (code, text) = mazerl(&["sweep", "export", p(&out), "--parquet", p(&file)]);
        assert_eq!(code, 0, "{text}");
        assert_table_is_the_records(&out, &file);
        let (batches, _) = read_parquet(&file);
        let filled = |col: &str| batches.iter().map(|b| b[col].len() - b[col].null_count()).sum::<usize>();
        if name == "halving" {
            assert_eq!(filled("rung"), 16, "every halving record has its rung");
        } else {
            assert!(filled("lineage") > 0 && filled("population_steps") == 32, "{name}");
        }
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_folder_of_the_first_format_exports_the_same_table_as_its_conversion() {
    let dir = tmp("export-format-1");
    let (old, new) = (dir.join("old"), dir.join("new"));
    format_1_folder(&old);
    let (code, text) = mazerl(&["sweep", "merge", p(&new), p(&old)]);
    assert_eq!(code, 0, "{text}");
    let (a, b) = (dir.join("old.parquet"), dir.join("new.parquet"));
    for (d, f) in [(&old, &a), (&new, &b)] {
        let (code, text) = mazerl(&["sweep", "export", p(d), "--parquet", p(f)]);
        assert_eq!(code, 0, "{text}");
    }
    assert_table_is_the_records(&new, &b);
    // Both folders list the runs by id, so the tables are equal row for row.
    assert_eq!(read_parquet(&a).0, read_parquet(&b).0);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_large_folder_is_written_in_row_groups_in_its_line_order() {
    let dir = tmp("export-groups");
    let spec = Spec::load(&scale_spec(&dir, 4, 2_500)).unwrap();
    let out = dir.join("out");
    synthetic_folder(&spec, &out, None);
    let file = dir.join("runs.parquet");
    let r = export_parquet_with(&out, &file, 4096).unwrap();
    assert_eq!((r.rows, r.torn), (10_000, false));
    let (batches, groups) = read_parquet(&file);
    assert_eq!(groups, [4096, 4096, 1808]);
    let ids: Vec<u32> =
        batches.iter().flat_map(|b| b["id"].as_primitive::<UInt32Type>().values().to_vec()).collect();
    let lines: Vec<u32> =
        flat_records(&out, false).iter().map(|r| r["id"].as_u64().unwrap() as u32).collect();
    assert_eq!(ids, lines);
    assert_table_is_the_records(&out, &file);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn bad_export_targets_and_folders_get_one_line_and_lose_nothing() {
    let dir = tmp("export-bad");
    let spec = tiny_spec(&dir, 4);
    let out = dir.join("out");
    lib_run(&spec, &out, 12, Shard::ALL, false);
    let one_line = |code: i32, text: &str, needle: &str| {
        assert_ne!(code, 0, "{text}");
        assert_eq!(text.trim().lines().count(), 1, "{text}");
        assert!(text.contains(needle), "{needle} not in: {text}");
        assert!(!text.contains("panicked"), "{text}");
    };
    // A folder that does not exist.
    let missing = dir.join("no-such-folder/runs.parquet");
    let (code, text) = mazerl(&["sweep", "export", p(&out), "--parquet", p(&missing)]);
    one_line(code, &text, "does not exist");
    assert!(!dir.join("no-such-folder").exists());
    // A folder as the target.
    let (code, text) = mazerl(&["sweep", "export", p(&out), "--parquet", p(&dir)]);
    one_line(code, &text, "is a folder");
    // A FIFO: refused before it is opened (opening it would wait for a reader).
    let fifo = dir.join("out.fifo");
    let made = std::process::Command::new("mkfifo").arg(&fifo).status().is_ok_and(|s| s.success());
    if made {
        let (code, text) = mazerl(&["sweep", "export", p(&out), "--parquet", p(&fifo)]);
        one_line(code, &text, "not a regular file");
    }
    // A good export, then failures that must leave it as it was.
    let file = dir.join("runs.parquet");
    let (code, text) = mazerl(&["sweep", "export", p(&out), "--parquet", p(&file)]);
    assert_eq!(code, 0, "{text}");
    let good = std::fs::read(&file).unwrap();
    let runs = out.join("runs.jsonl");
    let lines = std::fs::read_to_string(&runs).unwrap();
    // A record of another spec (another seed) appended.
    let other = dir.join("other");
    lib_run(&tiny_spec(&dir, 5), &other, 12, Shard::ALL, false);
    let foreign = std::fs::read_to_string(other.join("runs.jsonl")).unwrap();
    std::fs::write(&runs, format!("{lines}{}\n", foreign.lines().next().unwrap())).unwrap();
    let (code, text) = mazerl(&["sweep", "export", p(&out), "--parquet", p(&file)]);
    one_line(code, &text, "runs.jsonl");
    assert_eq!(std::fs::read(&file).unwrap(), good, "a failed export changed the file");
    // No folder at all.
    let (code, text) = mazerl(&["sweep", "export", p(&dir.join("nothing")), "--parquet", p(&file)]);
    one_line(code, &text, "nothing");
    assert_eq!(std::fs::read(&file).unwrap(), good);
    // A torn last line: left out with a note, the whole lines exported.
    std::fs::write(&runs, format!("{lines}{}", &lines[..60])).unwrap();
    let (code, text) = mazerl(&["sweep", "export", p(&out), "--parquet", p(&file)]);
    assert_eq!(code, 0, "{text}");
    assert!(text.contains("wrote 12 runs") && text.contains("torn"), "{text}");
    let (batches, _) = read_parquet(&file);
    assert_eq!(batches.iter().map(|b| b.num_rows()).sum::<usize>(), 12);
    assert_eq!(
        std::fs::read_to_string(&runs).unwrap(),
        format!("{lines}{}", &lines[..60]),
        "export changed runs.jsonl"
    );
    // Nothing but the outputs was left in the folders (no temporary files).
    let mut names: Vec<String> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    names.sort();
    let mut want = vec!["other", "out", "runs.parquet", "tiny-4.toml", "tiny-5.toml"];
    if made {
        want.insert(2, "out.fifo");
    }
    assert_eq!(names, want);
    let _ = std::fs::remove_dir_all(&dir);
}
