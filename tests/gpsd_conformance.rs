//! coastnav's gpsd protocol against the real gpsd 3.22 (Debian's `gpsd`): both
//! daemons read the same u-blox cold-start log (its first minute less a few
//! seconds: 20 epochs before the receiver knows the time, then the first
//! fixes) from ptys fed at the log's real pace, each watched with
//! `?WATCH={"enable":true,"json":true}`. Class by class, every field each sends
//! (nested ones as `satellites[].PRN`) with its JSON types is compared; the
//! differences that are meant are listed, each with its reason, in
//! `tests/data/gpsd_intended_differences.toml`. The test fails on a difference
//! not listed and on a listed one that is gone, printing the entries to add or
//! remove. `nmea` watchers are compared by the sentences each sends (class
//! "NMEA", one field per talker and type); watchers with `raw` 1 and 2 on both
//! must get the same bytes.

use std::collections::{BTreeMap, BTreeSet};

use serde::{Deserialize, Serialize};
use serde_json::Value;

mod common;
#[path = "common/gpsd.rs"]
mod gpsd_harness;
#[path = "common/daemon.rs"]
mod harness;

use gpsd_harness::{epochs_of, feed_at_real_pace, lines_of, RealGpsd, Watcher};
use harness::{pty, wait_for_log, Daemon};

/// Epochs fed: the cold start's 20 without a time, then its first fixes.
const EPOCHS: usize = 45;
/// The most bytes (hex: characters) of the log's start gpsd may drop while its
/// lexer hunts (measured: 180 bytes, 366 hex characters with their line ends).
const RAW_HUNT_BYTES: usize = 1000;
const TABLE: &str = "gpsd_intended_differences.toml";
const WATCH_JSON: &str = "?WATCH={\"enable\":true,\"json\":true}\n";

/// Field path -> the JSON types it was sent with, per class.
type Shapes = BTreeMap<String, BTreeMap<String, BTreeSet<&'static str>>>;

fn type_name(v: &Value) -> &'static str {
    match v {
        Value::Null => "null",
        Value::Bool(_) => "boolean",
        Value::Number(n) if n.is_f64() => "number",
        Value::Number(_) => "integer",
        Value::String(_) => "string",
        Value::Array(_) => "array",
        Value::Object(_) => "object",
    }
}

/// Every field of `v` under `prefix`, objects in arrays as `name[].field`.
fn fields(v: &Value, prefix: &str, out: &mut BTreeMap<String, BTreeSet<&'static str>>) {
    let Value::Object(map) = v else { return };
    for (k, x) in map {
        let path = format!("{prefix}{k}");
        out.entry(path.clone()).or_default().insert(type_name(x));
        match x {
            Value::Object(_) => fields(x, &format!("{path}."), out),
            Value::Array(items) => items.iter().for_each(|i| fields(i, &format!("{path}[]."), out)),
            _ => {}
        }
    }
}

fn shapes(lines: &[String], who: &str) -> Shapes {
    let mut s = Shapes::new();
    for l in lines {
        let v: Value =
            serde_json::from_str(l).unwrap_or_else(|e| panic!("{who} sent a line that is not JSON ({e}): {l}"));
        let class = v["class"].as_str().unwrap_or_else(|| panic!("{who}: no class: {l}"));
        fields(&v, "", s.entry(class.to_string()).or_default());
    }
    s
}

/// One difference: a class or field one daemon sends and the other does not,
/// or sends with other JSON types. `field` "*" stands for the whole class.
#[derive(Debug, Clone, PartialEq, Eq, PartialOrd, Ord, Serialize, Deserialize)]
struct Difference {
    class: String,
    field: String,
    gpsd: Vec<String>,
    coastnav: Vec<String>,
    #[serde(default, skip_serializing_if = "String::is_empty")]
    reason: String,
}

impl Difference {
    fn key(&self) -> (&str, &str, &[String], &[String]) {
        (&self.class, &self.field, &self.gpsd, &self.coastnav)
    }

    fn toml(&self) -> String {
        let list = |v: &[String]| v.iter().map(|t| format!("{t:?}")).collect::<Vec<_>>().join(", ");
        format!(
            "[[difference]]\nclass = {:?}\nfield = {:?}\ngpsd = [{}]\ncoastnav = [{}]\nreason = \"TODO: why this is intended\"\n",
            self.class,
            self.field,
            list(&self.gpsd),
            list(&self.coastnav)
        )
    }
}

#[derive(Debug, Deserialize)]
struct Table {
    #[serde(default)]
    difference: Vec<Difference>,
}

fn names(types: Option<&BTreeSet<&'static str>>) -> Vec<String> {
    types.into_iter().flatten().map(|t| t.to_string()).collect()
}

fn differences(gpsd: &Shapes, ours: &Shapes) -> Vec<Difference> {
    let mut out = Vec::new();
    let classes: BTreeSet<&String> = gpsd.keys().chain(ours.keys()).collect();
    for class in classes {
        let (g, c) = (gpsd.get(class), ours.get(class));
        if g.is_none() || c.is_none() {
            let only = |s: Option<&BTreeMap<String, BTreeSet<&str>>>| {
                if s.is_some() {
                    vec!["class".to_string()]
                } else {
                    vec![]
                }
            };
            out.push(Difference {
                class: class.clone(),
                field: "*".into(),
                gpsd: only(g),
                coastnav: only(c),
                reason: String::new(),
            });
            continue;
        }
        let (g, c) = (g.unwrap(), c.unwrap());
        let fields: BTreeSet<&String> = g.keys().chain(c.keys()).collect();
        for f in fields {
            let (gt, ct) = (names(g.get(f)), names(c.get(f)));
            if gt != ct {
                out.push(Difference {
                    class: class.clone(),
                    field: f.clone(),
                    gpsd: gt,
                    coastnav: ct,
                    reason: String::new(),
                });
            }
        }
    }
    out
}

/// What the table says against what was seen: (entries to add, entries to remove).
fn judge(seen: &[Difference], table: &[Difference]) -> (Vec<Difference>, Vec<Difference>) {
    let listed: BTreeSet<_> = table.iter().map(Difference::key).collect();
    let found: BTreeSet<_> = seen.iter().map(Difference::key).collect();
    let add = seen.iter().filter(|d| !listed.contains(&d.key())).cloned().collect();
    let stale = table.iter().filter(|d| !found.contains(&d.key())).cloned().collect();
    (add, stale)
}

/// An `nmea` watcher's sentences (after the JSON replies) by talker and type,
/// as the fields of a class "NMEA" (the type "sentence").
fn sentences(lines: &[String]) -> BTreeMap<String, BTreeSet<&'static str>> {
    let mut out = BTreeMap::new();
    for l in lines.iter().filter(|l| l.starts_with('$')) {
        let kind = l[1..].split([',', '*']).next().unwrap_or("");
        out.entry(kind.to_string())
            .or_insert_with(BTreeSet::new)
            .insert("sentence");
    }
    out
}

/// What a watcher got after the server's reply to its WATCH (the WATCH object's line).
fn after_watch(bytes: &[u8]) -> &[u8] {
    let at = bytes
        .windows(17)
        .position(|w| w == b"{\"class\":\"WATCH\",")
        .expect("a WATCH reply");
    let end = at + bytes[at..].iter().position(|&c| c == b'\n').unwrap() + 1;
    &bytes[end..]
}

fn read_table() -> Vec<Difference> {
    let text = std::fs::read_to_string(common::data(TABLE)).unwrap();
    let table: Table = toml::from_str(&text).unwrap_or_else(|e| panic!("{TABLE}: {e}"));
    for d in &table.difference {
        assert!(
            !d.reason.trim().is_empty(),
            "{TABLE}: {}.{} has no reason",
            d.class,
            d.field
        );
    }
    table.difference
}

#[test]
fn the_table_catches_new_and_stale_differences() {
    let d = |class: &str, field: &str, g: &[&str], c: &[&str]| Difference {
        class: class.into(),
        field: field.into(),
        gpsd: g.iter().map(|s| s.to_string()).collect(),
        coastnav: c.iter().map(|s| s.to_string()).collect(),
        reason: String::new(),
    };
    let line = |s: &str| vec![s.to_string()];
    let gpsd = shapes(
        &[
            line(r#"{"class":"TPV","mode":3,"altHAE":1.5,"time":"x"}"#),
            line(r#"{"class":"RAW","rawdata":[]}"#),
            line(r#"{"class":"SKY","satellites":[{"PRN":1,"az":0.0}]}"#),
        ]
        .concat(),
        "gpsd",
    );
    let ours = shapes(
        &[
            line(r#"{"class":"TPV","mode":3,"time":"x","prRes":[1.0]}"#),
            line(r#"{"class":"SKY","satellites":[{"PRN":1,"az":0}]}"#),
        ]
        .concat(),
        "coastnav",
    );
    let seen = differences(&gpsd, &ours);
    assert_eq!(
        seen,
        [
            d("RAW", "*", &["class"], &[]),
            d("SKY", "satellites[].az", &["number"], &["integer"]),
            d("TPV", "altHAE", &["number"], &[]),
            d("TPV", "prRes", &[], &["array"]),
        ]
    );
    let mut table = seen[1..].to_vec();
    table.push(d("TPV", "ept", &["number"], &[]));
    let (add, stale) = judge(&seen, &table);
    assert_eq!(add, [seen[0].clone()]);
    assert_eq!(stale, [d("TPV", "ept", &["number"], &[])]);
    // the printed entry reads back as a table entry
    let back: Table = toml::from_str(&seen[1].toml()).unwrap();
    assert_eq!(back.difference[0].key(), seen[1].key());
}

#[test]
fn fields_and_types_as_gpsd_sends_them() {
    gpsd_harness::require_gpsd();
    let table = read_table();
    let all = common::data_bytes("nav-solutions_data/16dBatt_no_interference_coldstart.ubx.gz");
    let epochs = epochs_of(&all);
    let epochs = &epochs[..EPOCHS];
    let (mut gpsd_master, _gpsd_slave, gpsd_tty) = pty();
    let (mut our_master, _our_slave, our_tty) = pty();
    let gpsd = RealGpsd::start(&gpsd_tty);
    let dir = tempfile::tempdir().unwrap();
    let d = Daemon::serving(
        &format!("serial:{}", our_tty.display()),
        dir.path(),
        "127.0.0.1:0",
        &["-v"],
    );
    wait_for_log(&d, "source up", 1);
    let theirs = Watcher::start(&gpsd.addr, WATCH_JSON);
    let ours = Watcher::start(d.gpsd(), WATCH_JSON);
    // and the raw modes, as gpsmon and `gpspipe -R` ask for them
    let raw = |addr: &str| [1, 2].map(|mode| Watcher::start(addr, &format!("?WATCH={{\"raw\":{mode}}}\n")));
    let (their_raw, our_raw) = (raw(&gpsd.addr), raw(d.gpsd()));
    let nmea = |addr: &str| Watcher::start(addr, "?WATCH={\"enable\":true,\"nmea\":true}\n");
    let (their_nmea, our_nmea) = (nmea(&gpsd.addr), nmea(d.gpsd()));
    feed_at_real_pace(&mut [&mut gpsd_master, &mut our_master], epochs);
    // the last epoch's reports
    std::thread::sleep(std::time::Duration::from_millis(1500));
    let (theirs, ours) = (lines_of(&theirs.finish()), lines_of(&ours.finish()));
    let (their_raw, our_raw) = (their_raw.map(|w| w.finish()), our_raw.map(|w| w.finish()));
    let (their_nmea, our_nmea) = (lines_of(&their_nmea.finish()), lines_of(&our_nmea.finish()));
    let gpsd_log = gpsd.log();
    drop(gpsd);
    let (status, log) = d.terminate();
    assert!(status.success(), "{log}");
    let count = |lines: &[String], class: &str| {
        lines
            .iter()
            .filter(|l| l.contains(&format!("\"class\":\"{class}\"")))
            .count()
    };
    // both really ran the log: a TPV and a SKY an epoch (give or take the edges)
    for (who, lines) in [("gpsd", &theirs), ("coastnav", &ours)] {
        let (tpv, sky) = (count(lines, "TPV"), count(lines, "SKY"));
        assert!(
            tpv >= EPOCHS - 3 && sky >= EPOCHS - 3,
            "{who}: {tpv} TPV, {sky} SKY\n{gpsd_log}"
        );
    }
    let fix = |lines: &[String]| {
        lines
            .iter()
            .any(|l| l.contains("\"class\":\"TPV\"") && l.contains("\"mode\":3"))
    };
    assert!(fix(&theirs) && fix(&ours), "no 3D fix from both in {EPOCHS} epochs");
    // raw 1 and 2: what each sends after its WATCH reply, byte for byte the
    // same, but for the log's first packets, which gpsd's lexer drops while it
    // hunts for the stream's speed and framing (the log's first 180 bytes)
    for (mode, (g, c)) in [1, 2].iter().zip(their_raw.iter().zip(&our_raw)) {
        let (g, c) = (after_watch(g), after_watch(c));
        assert!(g.len() > 100_000, "raw {mode}: gpsd sent {} bytes", g.len());
        let skipped = c.len().saturating_sub(g.len());
        if !c.ends_with(g) || skipped > RAW_HUNT_BYTES {
            let (g_end, c_end) = (&g[g.len().saturating_sub(60)..], &c[c.len().saturating_sub(60)..]);
            panic!(
                "raw {mode}: gpsd sent {} bytes, coastnav {}: not gpsd's stream after at most {RAW_HUNT_BYTES} \
                 bytes more; gpsd ends {:?}, coastnav {:?}",
                g.len(),
                c.len(),
                String::from_utf8_lossy(g_end),
                String::from_utf8_lossy(c_end)
            );
        }
        println!(
            "raw {mode}: {} bytes from gpsd, the same from coastnav after {skipped} more",
            g.len()
        );
    }
    let (mut gpsd_shapes, mut our_shapes) = (shapes(&theirs, "gpsd"), shapes(&ours, "coastnav"));
    gpsd_shapes.insert("NMEA".into(), sentences(&their_nmea));
    our_shapes.insert("NMEA".into(), sentences(&our_nmea));
    let seen = differences(&gpsd_shapes, &our_shapes);
    let (add, stale) = judge(&seen, &table);
    let mut msg = String::new();
    if !add.is_empty() {
        msg += &format!(
            "\n{} difference(s) from gpsd 3.22 not in tests/data/{TABLE}: fix them, or add (with a reason):\n\n",
            add.len()
        );
        msg += &add.iter().map(Difference::toml).collect::<Vec<_>>().join("\n");
    }
    if !stale.is_empty() {
        msg += &format!(
            "\n{} entr(y/ies) of tests/data/{TABLE} no longer differ: remove\n",
            stale.len()
        );
        for s in &stale {
            msg += &format!(
                "  class {:?} field {:?} (gpsd {:?}, coastnav {:?})\n",
                s.class, s.field, s.gpsd, s.coastnav
            );
        }
    }
    assert!(msg.is_empty(), "{msg}");
}
