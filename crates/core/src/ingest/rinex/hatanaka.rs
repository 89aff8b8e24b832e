//! Hatanaka compact RINEX (CRINEX 1.0 for RINEX 2, CRINEX 3.0 for RINEX 3) decompressor.
//!
//! Format (Y. Hatanaka, "A Compression Format and Tools for GNSS Observation Data",
//! Bulletin of the GSI 55, 2008; behaviour of RNXCMP `crx2rnx`):
//! - Two CRINEX header lines, then the RINEX header verbatim (trailing blanks removed).
//! - Per epoch: an epoch line, a receiver clock offset line, one data line per satellite.
//! - The epoch line is either written whole (first character `&` in CRINEX 1, `>` in
//!   CRINEX 3, which starts all satellite arcs afresh) or as a text difference to the
//!   previous epoch line: a blank keeps the old character, `&` sets a blank, anything else
//!   replaces. The whole satellite list of the epoch is on that one line.
//! - Data fields are integers (observation x 1000, clock x 1e9 / 1e12) separated by one
//!   blank. `N&value` starts an arc of difference order N: values are then sent as
//!   differences of increasing order until order N is reached. A blank field is a missing
//!   observation. After the fields come the LLI/SSI flags as a text difference.
//! - Epochs with event flags 2-5 are copied through with their header lines.
//!
//! Decoding is streaming: [`CrxReader`] is a [`BufRead`] that decodes one epoch at a time
//! into a reused buffer, so a day-long file never sits in memory.

use std::collections::HashMap;
use std::io::{self, BufRead, Read};

use super::{header_label, read_line_capped, MAX_LINE_BYTES};

/// Highest difference order the format allows (crx2rnx MAX_DIFF_ORDER).
const MAX_DIFF_ORDER: usize = 5;

/// Fractional digits of an observation value (F14.3).
const OBS_DECIMALS: u32 = 3;
const OBS_WIDTH: usize = 14;

/// Why decoding stopped, at which line of the compressed input. Travels inside an
/// [`io::Error`] of kind `InvalidData`; [`super::io_error`] turns it back into
/// [`super::RinexError::Crinex`].
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("CRINEX line {line}: {reason}")]
pub struct CrinexError {
    pub line: u64,
    pub reason: String,
}

/// Whether `line` (the first line of a file) opens a CRINEX file.
pub fn is_crinex_first_line(line: &[u8]) -> bool {
    let line = line.strip_suffix(b"\n").unwrap_or(line);
    let line = line.strip_suffix(b"\r").unwrap_or(line);
    header_label(line).starts_with(b"CRINEX VERS")
}

/// A [`BufRead`] yielding the plain RINEX text of a CRINEX stream.
pub struct CrxReader {
    input: Box<dyn BufRead>,
    line: Vec<u8>,
    line_no: u64,
    out: Vec<u8>,
    pos: usize,
    stage: Stage,
    failed: Option<CrinexError>,
    dec: Decoder,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Stage {
    /// Expecting CRINEX header line `n` (0 = CRINEX VERS, 1 = CRINEX PROG, 2 = RINEX VERSION).
    CrinexHeader(u8),
    RinexHeader,
    Body,
    Done,
}

impl CrxReader {
    /// Decode `input`, which must start with the CRINEX VERS / TYPE line.
    pub fn new(input: Box<dyn BufRead>) -> Self {
        CrxReader {
            input,
            line: Vec::with_capacity(512),
            line_no: 0,
            out: Vec::with_capacity(16 * 1024),
            pos: 0,
            stage: Stage::CrinexHeader(0),
            failed: None,
            dec: Decoder::default(),
        }
    }

    fn fail(&self, reason: impl Into<String>) -> CrinexError {
        CrinexError {
            line: self.line_no,
            reason: reason.into(),
        }
    }

    /// Read the next input line into `self.line` (terminator stripped); false at EOF.
    fn read_line(&mut self) -> Result<bool, CrinexError> {
        self.line.clear();
        let (n, cut) =
            read_line_capped(&mut self.input, &mut self.line).map_err(|e| self.fail(format!("read error: {e}")))?;
        if cut {
            return Err(self.fail(format!("line {} longer than {MAX_LINE_BYTES} bytes", self.line_no + 1)));
        }
        if n == 0 {
            return Ok(false);
        }
        self.line_no += 1;
        if self.line.ends_with(b"\n") {
            self.line.pop();
        }
        if self.line.ends_with(b"\r") {
            self.line.pop();
        }
        Ok(true)
    }

    /// Read a line that must exist (EOF here means a truncated file).
    fn require_line(&mut self, what: &str) -> Result<(), CrinexError> {
        if self.read_line()? {
            Ok(())
        } else {
            Err(self.fail(format!("file ends where {what} was due")))
        }
    }

    /// Decode until some output is produced or the input ends.
    fn produce(&mut self) -> Result<(), CrinexError> {
        while self.out.is_empty() && self.stage != Stage::Done {
            match self.stage {
                Stage::CrinexHeader(n) => self.crinex_header_line(n)?,
                Stage::RinexHeader => self.rinex_header_line()?,
                Stage::Body => self.body_step()?,
                Stage::Done => {}
            }
        }
        Ok(())
    }

    fn crinex_header_line(&mut self, n: u8) -> Result<(), CrinexError> {
        self.require_line("the CRINEX header")?;
        match n {
            0 => {
                if !is_crinex_first_line(&self.line) {
                    return Err(self.fail("no CRINEX VERS / TYPE record"));
                }
                self.dec.crinex3 = match self.line.get(..3) {
                    Some(b"1.0") => false,
                    Some(b"3.0") => true,
                    _ => return Err(self.fail("unsupported CRINEX version (1.0 and 3.0 are)")),
                };
                self.stage = Stage::CrinexHeader(1);
            }
            1 => self.stage = Stage::CrinexHeader(2),
            _ => {
                if header_label(&self.line) != b"RINEX VERSION / TYPE" {
                    return Err(self.fail("third line is not RINEX VERSION / TYPE"));
                }
                self.dec.rinex3 = match self.line.get(5) {
                    Some(b'2') => false,
                    Some(b'3' | b'4') => true,
                    _ => return Err(self.fail("RINEX version must be 2.x, 3.x or 4.x")),
                };
                push_chopped(&mut self.out, &self.line);
                self.stage = Stage::RinexHeader;
            }
        }
        Ok(())
    }

    fn rinex_header_line(&mut self) -> Result<(), CrinexError> {
        self.require_line("the RINEX header")?;
        self.dec.note_header_line(&self.line).map_err(|r| self.fail(r))?;
        push_chopped(&mut self.out, &self.line);
        if header_label(&self.line) == b"END OF HEADER" {
            self.stage = Stage::Body;
        }
        Ok(())
    }

    /// One epoch-line position of the body: an escape/blank line, an event, or an epoch.
    fn body_step(&mut self) -> Result<(), CrinexError> {
        if !self.read_line()? {
            self.stage = Stage::Done;
            return Ok(());
        }
        let first = self.line.first().copied();
        match first {
            // CRINEX 3 escape lines (comments of the compressor); blank lines carry nothing.
            Some(b'&') if self.dec.crinex3 => return Ok(()),
            None => return Ok(()),
            Some(0x1a) => {
                self.stage = Stage::Done; // DOS end-of-file mark
                return Ok(());
            }
            _ => {}
        }
        let initialised = first == Some(self.dec.epoch_mark_in());
        if initialised && !self.dec.flag_is_observation(&self.line) {
            return self.event();
        }
        if self.dec.after_event && !initialised {
            return Err(self.fail("epoch after an event record is not initialised"));
        }
        self.epoch(initialised)
    }

    /// Copy an event epoch (flag 2-5) and its header records through.
    fn event(&mut self) -> Result<(), CrinexError> {
        self.line[0] = self.dec.epoch_mark_out();
        push_chopped(&mut self.out, &self.line);
        let count_col = self.dec.flag_col() + 1;
        let n = if self.line.len() > 29 {
            atoi(self.line.get(count_col..).unwrap_or(&[]))
        } else {
            0
        };
        for _ in 0..n.max(0) {
            self.require_line("an event header record")?;
            self.dec.note_header_line(&self.line).map_err(|r| self.fail(r))?;
            push_chopped(&mut self.out, &self.line);
        }
        self.dec.after_event = true;
        Ok(())
    }

    fn epoch(&mut self, initialised: bool) -> Result<(), CrinexError> {
        self.dec.after_event = false;
        self.dec
            .begin_epoch(&self.line, initialised)
            .map_err(|r| self.fail(r))?;
        self.require_line("the clock offset line")?;
        let clock = self.dec.clock_line(&self.line).map_err(|r| self.fail(r))?;
        self.dec
            .write_epoch_line(&mut self.out, clock)
            .map_err(|r| self.fail(r))?;
        for i in 0..self.dec.sat_ids.len() {
            self.require_line("a satellite data line")?;
            let id = self.dec.sat_ids[i];
            self.dec
                .sat_line(&mut self.out, id, &self.line)
                .map_err(|r| self.fail(r))?;
        }
        Ok(())
    }

    fn to_io(e: &CrinexError) -> io::Error {
        io::Error::new(io::ErrorKind::InvalidData, e.clone())
    }
}

impl Read for CrxReader {
    fn read(&mut self, buf: &mut [u8]) -> io::Result<usize> {
        let avail = self.fill_buf()?;
        let n = avail.len().min(buf.len());
        buf[..n].copy_from_slice(&avail[..n]);
        self.consume(n);
        Ok(n)
    }
}

impl BufRead for CrxReader {
    fn fill_buf(&mut self) -> io::Result<&[u8]> {
        if let Some(e) = &self.failed {
            return Err(Self::to_io(e));
        }
        if self.pos >= self.out.len() {
            self.out.clear();
            self.pos = 0;
            if let Err(e) = self.produce() {
                // Sticky: a corrupt stream cannot be decoded further.
                let err = Self::to_io(&e);
                self.out.clear();
                self.failed = Some(e);
                return Err(err);
            }
        }
        Ok(&self.out[self.pos..])
    }

    fn consume(&mut self, amt: usize) {
        self.pos = (self.pos + amt).min(self.out.len());
    }
}

/// One observable (or the clock) being reconstructed from its differences.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
struct Arc {
    /// Difference order the arc was started with.
    arc_order: usize,
    /// Order reached so far (grows by one per epoch up to `arc_order`).
    order: usize,
    /// `y[order]` is the value; `y[k]` for k < order the differences of order `order - k`.
    y: [i64; MAX_DIFF_ORDER + 1],
}

impl Arc {
    fn start(arc_order: usize, value: i64) -> Arc {
        let mut y = [0; MAX_DIFF_ORDER + 1];
        y[0] = value;
        Arc { arc_order, order: 0, y }
    }

    /// Integrate this epoch's highest-order difference `d` onto the previous state.
    fn next(&self, d: i64) -> Option<Arc> {
        let mut y = [0; MAX_DIFF_ORDER + 1];
        y[0] = d;
        let growing = self.order < self.arc_order;
        let order = if growing { self.order + 1 } else { self.order };
        for k in 0..order {
            let prev = if growing { self.y[k] } else { self.y[k + 1] };
            y[k + 1] = y[k].checked_add(prev)?;
        }
        Some(Arc {
            arc_order: self.arc_order,
            order,
            y,
        })
    }

    fn value(&self) -> i64 {
        self.y[self.order]
    }
}

/// A data field as sent: blank, arc start (`N&v`) or a difference.
enum Field {
    Blank,
    Start(usize, i64),
    Diff(i64),
}

fn parse_field(s: &[u8]) -> Result<Field, String> {
    match s {
        [] => Ok(Field::Blank),
        [n @ b'0'..=b'9', b'&', rest @ ..] => {
            let order = usize::from(n - b'0');
            if order > MAX_DIFF_ORDER {
                return Err(format!("difference order {order} above {MAX_DIFF_ORDER}"));
            }
            Ok(Field::Start(order, parse_i64(rest)?))
        }
        _ => Ok(Field::Diff(parse_i64(s)?)),
    }
}

fn parse_i64(s: &[u8]) -> Result<i64, String> {
    let bad = || format!("bad number {:?}", String::from_utf8_lossy(s));
    let (neg, digits) = match s.split_first() {
        Some((b'-', rest)) => (true, rest),
        _ => (false, s),
    };
    if digits.is_empty() || digits.len() > 18 || !digits.iter().all(u8::is_ascii_digit) {
        return Err(bad());
    }
    let v = digits.iter().fold(0i64, |acc, &d| acc * 10 + i64::from(d - b'0'));
    Ok(if neg { -v } else { v })
}

/// C `atoi`: leading blanks, optional sign, digits; 0 if none.
fn atoi(s: &[u8]) -> i64 {
    let s = &s[s.iter().position(|&b| b != b' ').unwrap_or(s.len())..];
    let (neg, s) = match s.split_first() {
        Some((b'-', rest)) => (true, rest),
        Some((b'+', rest)) => (false, rest),
        _ => (false, s),
    };
    let v = s
        .iter()
        .take_while(|b| b.is_ascii_digit())
        .take(18)
        .fold(0i64, |a, &d| a * 10 + i64::from(d - b'0'));
    if neg {
        -v
    } else {
        v
    }
}

/// Decoding state of one satellite, kept while it stays in consecutive epochs.
#[derive(Debug, Default)]
struct SatState {
    /// Epoch counter value when last seen.
    seen: u64,
    fields: Vec<Option<Arc>>,
    /// LLI and SSI characters, two per observable.
    flags: Vec<u8>,
}

/// Clock offset arc; its order survives a missing clock line as in crx2rnx.
#[derive(Debug, Default)]
struct ClockState {
    arc: Option<Arc>,
    arc_order: usize,
}

#[derive(Debug)]
struct Decoder {
    crinex3: bool,
    rinex3: bool,
    /// RINEX 2: one observable count for all systems.
    ntype_v2: usize,
    /// RINEX 3: observable count per system letter.
    ntype_by_sys: [Option<usize>; 128],
    /// The current epoch line, rebuilt from the differences.
    epoch_line: Vec<u8>,
    clock: ClockState,
    sats: HashMap<[u8; 3], SatState>,
    /// Incremented per epoch; by two at an initialised epoch so no satellite continues.
    epoch_counter: u64,
    sat_ids: Vec<[u8; 3]>,
    after_event: bool,
}

impl Default for Decoder {
    fn default() -> Self {
        Decoder {
            crinex3: false,
            rinex3: false,
            ntype_v2: 0,
            ntype_by_sys: [None; 128],
            epoch_line: Vec::with_capacity(512),
            clock: ClockState::default(),
            sats: HashMap::new(),
            epoch_counter: 2,
            sat_ids: Vec::new(),
            after_event: false,
        }
    }
}

impl Decoder {
    /// First character of an initialised epoch line in the compressed input.
    fn epoch_mark_in(&self) -> u8 {
        if self.rinex3 {
            b'>'
        } else {
            b'&'
        }
    }

    /// First character of an epoch line in RINEX.
    fn epoch_mark_out(&self) -> u8 {
        if self.rinex3 {
            b'>'
        } else {
            b' '
        }
    }

    /// Column of the epoch flag.
    fn flag_col(&self) -> usize {
        if self.rinex3 {
            31
        } else {
            28
        }
    }

    fn flag_is_observation(&self, line: &[u8]) -> bool {
        matches!(line.get(self.flag_col()), Some(b'0' | b'1'))
    }

    /// Track the observable counts, which fix how many fields a data line has.
    fn note_header_line(&mut self, line: &[u8]) -> Result<(), String> {
        let label = header_label(line);
        if label == b"# / TYPES OF OBSERV" && line.get(5).is_some_and(|&b| b != b' ') {
            self.ntype_v2 = usize::try_from(atoi(line)).map_err(|_| "negative observable count")?;
        } else if label == b"SYS / # / OBS TYPES" {
            if let Some(&sys) = line.first().filter(|&&b| b != b' ') {
                let n = usize::try_from(atoi(line.get(3..).unwrap_or(&[]))).map_err(|_| "negative observable count")?;
                *self.ntype_by_sys.get_mut(usize::from(sys)).ok_or("bad system letter")? = Some(n);
            }
        }
        Ok(())
    }

    /// Rebuild the epoch line from `dline` and read its satellite list.
    fn begin_epoch(&mut self, dline: &[u8], initialised: bool) -> Result<(), String> {
        self.epoch_counter += 1;
        if initialised {
            self.epoch_counter += 1;
            self.epoch_line.clear();
            self.epoch_line.push(self.epoch_mark_out());
            repair(&mut self.epoch_line, dline.get(1..).unwrap_or(&[]), 1);
        } else {
            repair(&mut self.epoch_line, dline, 0);
        }
        let l = &self.epoch_line;
        let off = if self.rinex3 { 6 } else { 3 };
        let flag_ok = l.get(off + 25).is_some_and(u8::is_ascii_digit);
        if l.first() != Some(&self.epoch_mark_out())
            || l.len() < 26 + off
            || l[off + 23] != b' '
            || l[off + 24] != b' '
            || !flag_ok
        {
            return Err(format!("bad epoch line {:?}", String::from_utf8_lossy(l)));
        }
        while self.epoch_line.last() == Some(&b' ') {
            self.epoch_line.pop();
        }
        let (nsat_col, list_col) = if self.rinex3 { (32, 41) } else { (29, 32) };
        let nsat = usize::try_from(atoi(field3(&self.epoch_line, nsat_col))).map_err(|_| "negative satellite count")?;
        self.sat_ids.clear();
        for k in 0..nsat {
            let id = self
                .epoch_line
                .get(list_col + 3 * k..list_col + 3 * k + 3)
                .ok_or_else(|| format!("satellite list shorter than the count {nsat}"))?;
            self.sat_ids.push([id[0], id[1], id[2]]);
        }
        Ok(())
    }

    /// The receiver clock offset of this epoch (integer, 1e-9 s in RINEX 2, 1e-12 s in 3).
    fn clock_line(&mut self, line: &[u8]) -> Result<Option<i64>, String> {
        let arc = match parse_field(line)? {
            Field::Blank => None,
            Field::Start(order, v) => {
                self.clock.arc_order = order;
                Some(Arc::start(order, v))
            }
            // crx2rnx restarts the arc (keeping its order) when the previous clock was blank.
            Field::Diff(d) => Some(match &self.clock.arc {
                Some(prev) => prev.next(d).ok_or("clock offset overflow")?,
                None => Arc::start(self.clock.arc_order, d),
            }),
        };
        self.clock.arc = arc;
        Ok(arc.map(|a| a.value()))
    }

    fn write_epoch_line(&self, out: &mut Vec<u8>, clock: Option<i64>) -> Result<(), String> {
        let l = &self.epoch_line;
        if self.rinex3 {
            let head = &l[..l.len().min(41)];
            out.extend_from_slice(head);
            match clock {
                Some(c) => {
                    out.resize(out.len() + 41 - head.len(), b' ');
                    put_fixed(out, c, 12, 15).map_err(|_| "clock offset out of range")?;
                }
                None => chop_trailing(out, out.len() - head.len()),
            }
            out.push(b'\n');
            return Ok(());
        }
        let head = &l[..l.len().min(68)];
        out.extend_from_slice(head);
        if let Some(c) = clock {
            out.resize(out.len() + 68 - head.len(), b' ');
            put_fixed(out, c, 9, 12).map_err(|_| "clock offset out of range")?;
        }
        out.push(b'\n');
        let mut start = 68;
        for _ in 1..self.sat_ids.len().div_ceil(12) {
            out.extend_from_slice(&[b' '; 32]);
            out.extend_from_slice(l.get(start..l.len().min(start + 36)).unwrap_or(&[]));
            out.push(b'\n');
            start += 36;
        }
        Ok(())
    }

    /// Decode one satellite's data line and write its RINEX record.
    fn sat_line(&mut self, out: &mut Vec<u8>, id: [u8; 3], line: &[u8]) -> Result<(), String> {
        let ntype = if self.rinex3 {
            self.ntype_by_sys
                .get(usize::from(id[0]))
                .copied()
                .flatten()
                .ok_or_else(|| format!("no SYS / # / OBS TYPES for system {:?}", char::from(id[0])))?
        } else {
            self.ntype_v2
        };
        let counter = self.epoch_counter;
        let st = self.sats.entry(id).or_default();
        let continuing = st.seen + 1 == counter && st.fields.len() == ntype;
        if !continuing {
            st.fields.clear();
            st.fields.resize(ntype, None);
            st.flags.clear();
            st.flags.resize(2 * ntype, b' ');
        }
        st.seen = counter;
        let flags_diff = decode_fields(&mut st.fields, line, continuing)?;
        repair_fixed(&mut st.flags, flags_diff);
        let mut line_start = out.len();
        if self.rinex3 {
            out.extend_from_slice(&id);
        }
        for j in 0..ntype {
            match st.fields[j] {
                Some(arc) => {
                    put_fixed(out, arc.value(), OBS_DECIMALS, OBS_WIDTH).map_err(|_| "observation out of range")?;
                    out.extend_from_slice(&st.flags[2 * j..2 * j + 2]);
                }
                // CRINEX 1 blanks the flags of a missing value; CRINEX 3 keeps them.
                None if !self.crinex3 => {
                    out.extend_from_slice(&[b' '; OBS_WIDTH + 2]);
                    st.flags[2 * j..2 * j + 2].copy_from_slice(b"  ");
                }
                None => {
                    out.extend_from_slice(&[b' '; OBS_WIDTH]);
                    out.extend_from_slice(&st.flags[2 * j..2 * j + 2]);
                }
            }
            if j + 1 == ntype || (!self.rinex3 && (j + 1) % 5 == 0) {
                let keep = if self.rinex3 { line_start + 3 } else { line_start };
                chop_trailing(out, keep);
                out.push(b'\n');
                line_start = out.len();
            }
        }
        if ntype == 0 && self.rinex3 {
            out.push(b'\n');
        }
        Ok(())
    }
}

/// Split a data line into its fields, update the arcs, and return the flag difference text.
fn decode_fields<'a>(arcs: &mut [Option<Arc>], line: &'a [u8], continuing: bool) -> Result<&'a [u8], String> {
    let mut rest = line;
    for arc in arcs.iter_mut() {
        let text = match rest.iter().position(|&b| b == b' ') {
            Some(p) => {
                let t = &rest[..p];
                rest = &rest[p + 1..];
                t
            }
            None => std::mem::take(&mut rest),
        };
        *arc = match parse_field(text)? {
            Field::Blank => None,
            Field::Start(order, v) => Some(Arc::start(order, v)),
            Field::Diff(d) => {
                let prev = arc
                    .as_ref()
                    .filter(|_| continuing)
                    .ok_or("difference without an initialised arc")?;
                Some(prev.next(d).ok_or("observation overflow")?)
            }
        };
    }
    Ok(rest)
}

/// Apply a text difference to `old` from column `from` on: blank keeps, `&` blanks, other
/// characters replace; a longer difference extends the text.
fn repair(old: &mut Vec<u8>, diff: &[u8], from: usize) {
    for (k, &d) in diff.iter().enumerate() {
        let c = if d == b'&' { b' ' } else { d };
        match old.get_mut(from + k) {
            Some(slot) if d != b' ' => *slot = c,
            Some(_) => {}
            None => old.push(c),
        }
    }
}

/// [`repair`] on a fixed-length flag buffer (extra difference characters are ignored).
fn repair_fixed(old: &mut [u8], diff: &[u8]) {
    for (slot, &d) in old.iter_mut().zip(diff) {
        match d {
            b' ' => {}
            b'&' => *slot = b' ',
            c => *slot = c,
        }
    }
}

/// Columns `col..col+3` of an epoch line (a count field).
fn field3(line: &[u8], col: usize) -> &[u8] {
    super::field(line, col, 3)
}

/// Write `v / 10^decimals` right-aligned in `width` columns as crx2rnx does: no leading zero
/// before the point (`.123`, `-.500`). Err if it does not fit.
fn put_fixed(out: &mut Vec<u8>, v: i64, decimals: u32, width: usize) -> Result<(), ()> {
    let scale = 10u64.pow(decimals);
    let mag = v.unsigned_abs();
    let (mut int_part, mut frac) = (mag / scale, mag % scale);
    // Built least significant character first, then copied out reversed.
    let mut rev = [0u8; 48];
    let mut n = 0;
    for _ in 0..decimals {
        rev[n] = b'0' + (frac % 10) as u8;
        frac /= 10;
        n += 1;
    }
    rev[n] = b'.';
    n += 1;
    while int_part > 0 {
        rev[n] = b'0' + (int_part % 10) as u8;
        int_part /= 10;
        n += 1;
    }
    if v < 0 {
        rev[n] = b'-';
        n += 1;
    }
    if n > width {
        return Err(());
    }
    out.resize(out.len() + width - n, b' ');
    out.extend(rev[..n].iter().rev());
    Ok(())
}

/// Remove trailing blanks of `out`, but not before index `keep`.
fn chop_trailing(out: &mut Vec<u8>, keep: usize) {
    while out.len() > keep && out.last() == Some(&b' ') {
        out.pop();
    }
}

/// Append a header line with trailing blanks removed, as crx2rnx writes it.
fn push_chopped(out: &mut Vec<u8>, line: &[u8]) {
    let start = out.len();
    out.extend_from_slice(line);
    chop_trailing(out, start);
    out.push(b'\n');
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::io::Cursor;

    fn decode(text: &str) -> Result<String, io::Error> {
        let mut r = CrxReader::new(Box::new(Cursor::new(text.as_bytes().to_vec())));
        let mut out = String::new();
        r.read_to_string(&mut out)?;
        Ok(out)
    }

    fn fixed(v: i64, d: u32, w: usize) -> String {
        let mut out = Vec::new();
        put_fixed(&mut out, v, d, w).unwrap();
        String::from_utf8(out).unwrap()
    }

    #[test]
    fn fixed_point_formatting_matches_crx2rnx() {
        assert_eq!(fixed(23_710_570_930, 3, 14), "  23710570.930");
        assert_eq!(fixed(-5123, 3, 14), "        -5.123");
        assert_eq!(fixed(123, 3, 14), "          .123");
        assert_eq!(fixed(-500, 3, 14), "         -.500");
        assert_eq!(fixed(0, 3, 14), "          .000");
        assert_eq!(fixed(-123_456_789, 9, 12), " -.123456789");
        assert_eq!(fixed(1_500_000_000, 9, 12), " 1.500000000");
        assert_eq!(fixed(5, 12, 15), "  .000000000005");
        let mut out = Vec::new();
        assert!(put_fixed(&mut out, 10_000_000_000_000, 3, 14).is_err());
    }

    #[test]
    fn arcs_integrate_differences() {
        // Values 100, 103, 109, 118, 130 (second differences 3, 3, 3) sent with order 2.
        let a0 = Arc::start(2, 100);
        let a1 = a0.next(3).unwrap();
        assert_eq!(a1.value(), 103);
        let a2 = a1.next(3).unwrap();
        assert_eq!(a2.value(), 109);
        let a3 = a2.next(3).unwrap();
        assert_eq!(a3.value(), 118);
        let a4 = a3.next(3).unwrap();
        assert_eq!(a4.value(), 130);
    }

    #[test]
    fn text_difference() {
        let mut old = b" 05  4  2  0  0  0.0000000".to_vec();
        repair(&mut old, b"                3", 0);
        assert_eq!(old, b" 05  4  2  0  0 30.0000000");
        repair(&mut old, b"              1 &", 0);
        assert_eq!(old, b" 05  4  2  0  1  0.0000000");
        repair(&mut old, b"                          XY", 0);
        assert_eq!(old, b" 05  4  2  0  1  0.0000000XY");
    }

    const V2_HEADER: &str = "1.0                 COMPACT RINEX FORMAT                    CRINEX VERS   / TYPE
RNX2CRX ver.4.1.0                       14-Dec-26 16:32     CRINEX PROG / DATE
     2.10           OBSERVATION DATA    G (GPS)             RINEX VERSION / TYPE
     2    C1    L1                                          # / TYPES OF OBSERV
                                                            END OF HEADER
";

    #[test]
    fn crinex1_epochs_clock_and_event() {
        let body = "&05  4  2  0  0  0.0000000  0  2G 3G 7
3&123456789
3&24767686375 3&55923622160  1 5
3&24361933475 3&-691177898
                3
1000
28244296 148426281
-2041349 -10730547   3
&                           4  1
A COMMENT LINE                                              COMMENT
&05  4  2  0  1  0.0000000  0  1G 3

3&24767686375
";
        let out = decode(&(V2_HEADER.to_string() + body)).unwrap();
        let e1 = format!("{:<68}{:>12}", " 05  4  2  0  0  0.0000000  0  2G 3G 7", ".123456789");
        let e2 = format!("{:<68}{:>12}", " 05  4  2  0  0 30.0000000  0  2G 3G 7", ".123457789");
        let expected = [
            "     2.10           OBSERVATION DATA    G (GPS)             RINEX VERSION / TYPE",
            "     2    C1    L1                                          # / TYPES OF OBSERV",
            "                                                            END OF HEADER",
            &e1,
            "  24767686.375 1  55923622.160 5",
            "  24361933.475     -691177.898",
            &e2,
            "  24795930.671 1  56072048.441 5",
            "  24359892.126     -701908.4453",
            "                            4  1",
            "A COMMENT LINE                                              COMMENT",
            " 05  4  2  0  1  0.0000000  0  1G 3",
            "  24767686.375",
        ];
        assert_eq!(out.lines().collect::<Vec<_>>(), expected);
    }

    #[test]
    fn more_than_twelve_satellites_continue() {
        let ids: String = (1..=14).map(|p| format!("G{p:02}")).collect();
        let mut text = V2_HEADER.to_string();
        text += &format!("&21  1  1  0  0  0.0000000  0 14{ids}\n\n");
        for p in 1..=14 {
            text += &format!("3&{p}000\n");
        }
        let out = decode(&text).unwrap();
        let lines: Vec<&str> = out.lines().collect();
        assert_eq!(lines[3], format!(" 21  1  1  0  0  0.0000000  0 14{}", &ids[..36]));
        assert_eq!(lines[4], format!("{:32}{}", "", &ids[36..]));
        assert_eq!(lines[5], "         1.000");
        assert_eq!(lines.len(), 4 + 1 + 14);
    }

    #[test]
    fn errors_instead_of_panics() {
        // A difference with no arc started.
        let bad = V2_HEADER.to_string() + "&05  4  2  0  0  0.0000000  0  1G 3\n\n12345\n";
        let e = decode(&bad).unwrap_err();
        assert_eq!(e.kind(), io::ErrorKind::InvalidData);
        let inner = e.get_ref().and_then(|i| i.downcast_ref::<CrinexError>()).unwrap();
        assert_eq!(inner.line, 8);
        // Truncated inside an epoch.
        let cut = V2_HEADER.to_string() + "&05  4  2  0  0  0.0000000  0  2G 3G 7\n\n3&1\n";
        assert!(decode(&cut).is_err());
        // Not an epoch line.
        assert!(decode(&(V2_HEADER.to_string() + "garbage\n\n")).is_err());
        // Missing header.
        assert!(decode("1.0                                                         CRINEX VERS   / TYPE\n").is_err());
        // Satellite list shorter than its count.
        assert!(decode(&(V2_HEADER.to_string() + "&05  4  2  0  0  0.0000000  0  3G 3\n\n")).is_err());
        // Huge difference orders and numbers.
        assert!(decode(&(V2_HEADER.to_string() + "&05  4  2  0  0  0.0000000  0  1G 3\n\n9&1\n")).is_err());
        assert!(
            decode(&(V2_HEADER.to_string() + "&05  4  2  0  0  0.0000000  0  1G 3\n\n3&99999999999999999\n")).is_err()
        );
    }

    #[test]
    fn crinex3_escape_lines_and_flags() {
        let text = "3.0                 COMPACT RINEX FORMAT                    CRINEX VERS   / TYPE
RNX2CRX ver.4.0.8                       06-Jul-22 13:22     CRINEX PROG / DATE
     3.05           OBSERVATION DATA    M (MIXED)           RINEX VERSION / TYPE
G    3 C1C L1C S1C                                          SYS / # / OBS TYPES
                                                            END OF HEADER
&an escape line
> 2020 06 25 00 00 00.0000000  0  1      G05

3&22145206876 3&115315936111 3&52750 &8&7&8
                   3

-100  -2 &  2
";
        let out = decode(text).unwrap();
        let lines: Vec<&str> = out.lines().collect();
        assert_eq!(lines[3], "> 2020 06 25 00 00 00.0000000  0  1");
        assert_eq!(lines[4], "G05  22145206.876 8 115315936.111 7        52.750 8");
        assert_eq!(lines[5], "> 2020 06 25 00 00 30.0000000  0  1");
        let blank_l1 = format!("{:14} 2", "");
        assert_eq!(lines[6], format!("G05  22145206.776 8{blank_l1}        52.748 8"));
    }
}
