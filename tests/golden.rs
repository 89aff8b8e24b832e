//! Golden output: `coastnav replay` of every shipped session (`replay/*.ubx.gz`, with the
//! default configuration and again with `--oscillator none`), of the ZIMM day and of the
//! u-blox cold-start log gives, byte for byte, the JSON lines it gave when the hashes in
//! `tests/data/golden.sha256` were written. A change to any output figure, intended or
//! not, fails here naming the run. `COASTNAV_BLESS=1 cargo test --test golden` rewrites
//! the hashes; review why they changed before committing them.

use std::path::{Path, PathBuf};
use std::process::Command;

use sha2::{Digest, Sha256};

mod common;

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn golden_file() -> PathBuf {
    root().join("tests/data/golden.sha256")
}

/// One replay: the name of its output in golden.sha256 and the arguments after `replay`.
struct Run {
    name: String,
    args: Vec<PathBuf>,
}

fn runs() -> Vec<Run> {
    let mut sessions: Vec<String> = std::fs::read_dir(root().join("replay"))
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter_map(|f| f.strip_suffix(".ubx.gz").map(String::from))
        .collect();
    sessions.sort();
    assert!(sessions.len() >= 7, "shipped sessions: {sessions:?}");
    let mut runs = Vec::new();
    for s in &sessions {
        let ubx = root().join("replay").join(format!("{s}.ubx.gz"));
        runs.push(Run {
            name: format!("{s}.default.jsonl"),
            args: vec![ubx.clone()],
        });
        runs.push(Run {
            name: format!("{s}.none.jsonl"),
            args: vec![ubx, "--oscillator".into(), "none".into()],
        });
    }
    runs.push(Run {
        name: "zimm.jsonl".into(),
        args: vec![
            common::data("goGPS_MATLAB/zimm0010.21o.gz"),
            "--nav".into(),
            common::data("nav-solutions_data/cbw10010.21n"),
        ],
    });
    runs.push(Run {
        name: "coldstart.jsonl".into(),
        args: vec![common::data(
            "nav-solutions_data/16dBatt_no_interference_coldstart.ubx.gz",
        )],
    });
    runs
}

/// `coastnav replay ARGS` as a user runs it (no RUST_LOG, from the crate root): stdout.
fn replay(args: &[PathBuf]) -> Vec<u8> {
    let out = Command::new(env!("CARGO_BIN_EXE_coastnav"))
        .arg("replay")
        .args(args)
        .current_dir(root())
        .env_remove("RUST_LOG")
        .output()
        .expect("run coastnav");
    assert!(
        out.status.success(),
        "coastnav replay {args:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    out.stdout
}

fn hex(bytes: &[u8]) -> String {
    bytes.iter().map(|b| format!("{b:02x}")).collect()
}

/// `HASH  NAME` lines (sha256sum's format) as (name, hash).
fn read_golden(path: &Path) -> Vec<(String, String)> {
    let text =
        std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e} (COASTNAV_BLESS=1 makes it)", path.display()));
    text.lines()
        .filter(|l| !l.trim().is_empty())
        .map(|l| {
            let (hash, name) = l.split_once("  ").unwrap_or_else(|| panic!("bad line {l:?}"));
            (name.trim().to_string(), hash.to_string())
        })
        .collect()
}

#[test]
fn replay_outputs_match_golden_hashes() {
    let bless = std::env::var_os("COASTNAV_BLESS").is_some();
    let runs = runs();
    // two at a time: the runs are independent processes and the machine has two cores
    let outputs: Vec<Vec<u8>> = std::thread::scope(|s| {
        let halves: Vec<_> = [0, 1]
            .map(|k| {
                let runs = &runs;
                s.spawn(move || {
                    runs.iter()
                        .enumerate()
                        .filter(|(i, _)| i % 2 == k)
                        .map(|(i, r)| (i, replay(&r.args)))
                        .collect::<Vec<_>>()
                })
            })
            .into_iter()
            .collect();
        let mut all: Vec<(usize, Vec<u8>)> = halves.into_iter().flat_map(|h| h.join().unwrap()).collect();
        all.sort_by_key(|(i, _)| *i);
        all.into_iter().map(|(_, o)| o).collect()
    });
    let hashes: Vec<String> = outputs.iter().map(|o| hex(&Sha256::digest(o))).collect();
    if bless {
        let text: String = runs
            .iter()
            .zip(&hashes)
            .map(|(r, h)| format!("{h}  {}\n", r.name))
            .collect();
        std::fs::write(golden_file(), text).unwrap();
        return;
    }
    let golden = read_golden(&golden_file());
    let mut failures = Vec::new();
    for ((run, hash), out) in runs.iter().zip(&hashes).zip(&outputs) {
        let lines = out.iter().filter(|&&b| b == b'\n').count();
        match golden.iter().find(|(n, _)| *n == run.name) {
            Some((_, want)) if want == hash => eprintln!("{}: {lines} lines, sha256 {hash}", run.name),
            want => {
                let first = String::from_utf8_lossy(out);
                let first: String = first.lines().next().unwrap_or("").chars().take(300).collect();
                failures.push(format!(
                    "{}: sha256 {hash}, golden {}; {lines} lines, the first: {first}",
                    run.name,
                    want.map_or("(none)", |(_, h)| h.as_str()),
                ));
            }
        }
    }
    let names: Vec<&str> = runs.iter().map(|r| r.name.as_str()).collect();
    let stale: Vec<&str> = golden
        .iter()
        .map(|(n, _)| n.as_str())
        .filter(|n| !names.contains(n))
        .collect();
    assert!(
        stale.is_empty(),
        "golden.sha256 names runs that no longer exist: {stale:?}"
    );
    assert!(
        failures.is_empty(),
        "replay output differs from tests/data/golden.sha256 (COASTNAV_BLESS=1 rewrites it):\n{}",
        failures.join("\n")
    );
}
