//! The per-epoch engine step allocates nothing after warm-up (static-size
//! matrices, fixed-capacity lists): a counting global allocator proves it.

mod common;

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

use coastnav_core::config::SolverConfig;
use coastnav_core::engine::Engine;
use coastnav_core::gnss::ephemeris::NavStore;
use coastnav_core::ingest::rinex::nav::read_nav;
use coastnav_core::ingest::rinex::obs::ObsReader;
use coastnav_core::nav::filter::FilterConfig;

struct Counting;

thread_local! {
    /// Per thread: the tests run side by side and count only their own.
    static ALLOCATIONS: Cell<usize> = const { Cell::new(0) };
}

fn allocations() -> usize {
    ALLOCATIONS.with(Cell::get)
}

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        // not during the thread's teardown, when the counter is gone
        let _ = ALLOCATIONS.try_with(|n| n.set(n.get() + 1));
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

/// The ZIMM day's epochs and its broadcast ephemerides.
/// (Boxed, as the reader hands them out.)
fn zimm() -> (Vec<Box<coastnav_core::obs::EpochObs>>, NavStore) {
    let epochs = ObsReader::open(&common::data("goGPS_MATLAB/zimm0010.21o.gz"))
        .unwrap()
        .map(Result::unwrap)
        .collect();
    let nav = read_nav(&common::data("nav-solutions_data/cbw10010.21n")).unwrap();
    let mut store = NavStore::new();
    for e in nav.ephemerides {
        store.insert(e);
    }
    store.iono = nav.iono;
    (epochs, store)
}

#[test]
fn engine_step_does_not_allocate() {
    let (epochs, store) = zimm();
    // snapshot, and clock-aided with the position + clock filter
    let filter = FilterConfig {
        oscillator: "csac".into(),
        ..Default::default()
    };
    // and with the ionospheric residual as a field (the low-rank covariance term)
    let mut field = SolverConfig::default();
    field.model.error.iono_field = true;
    // and on two frequencies (ZIMM: C1 + P2)
    let dual = SolverConfig {
        frequencies: coastnav_core::nav::iono_free::Frequencies::Dual,
        ..Default::default()
    };
    for mut engine in [
        Engine::default(),
        Engine::from_config(SolverConfig::default(), &filter).unwrap(),
        Engine::from_config(field, &filter).unwrap(),
        Engine::from_config(dual, &filter).unwrap(),
    ] {
        for o in &epochs[..10] {
            engine.step(o, &store);
        }
        let before = allocations();
        // fixes and no-fix epochs alike (the day starts without enough ephemerides)
        let fixes = epochs[10..]
            .iter()
            .filter(|o| engine.step(o, &store).fix.is_ok())
            .count();
        let allocated = allocations() - before;
        assert!(fixes > 2000, "{fixes} fixes");
        assert_eq!(
            allocated,
            0,
            "{allocated} allocations in {} engine steps",
            epochs.len() - 10
        );
    }
}

/// The session around the engine adds no allocation per epoch either: solutions
/// go into a vector the caller reuses.
#[test]
fn session_push_into_does_not_allocate() {
    use coastnav_core::obs::IngestEvent;
    use coastnav_core::session::Session;

    let (epochs, store) = zimm();
    let mut session = Session::new(Engine::default(), store);
    let mut out = Vec::with_capacity(2);
    let mut events = epochs.into_iter().map(IngestEvent::Observations);
    for ev in events.by_ref().take(10) {
        session.push_into(ev, &mut out);
        out.clear();
    }
    let rest: Vec<_> = events.collect();
    let n = rest.len();
    let mut solutions = 0;
    let before = allocations();
    for ev in rest {
        session.push_into(ev, &mut out);
        solutions += out.len();
        out.clear();
    }
    let allocated = allocations() - before;
    assert_eq!(solutions, n, "one solution per epoch at once (no NAV-PVT in RINEX)");
    assert_eq!(allocated, 0, "{allocated} allocations in {n} session epochs");
}

/// With Dopplers (ZIMM's RINEX has none): the velocity solve and its residual
/// test on the shipped static-tcxo session allocate nothing either.
#[test]
fn velocity_solve_does_not_allocate() {
    use coastnav_core::obs::IngestEvent;

    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("replay/static-tcxo.ubx.gz");
    let (mut epochs, mut store) = (Vec::new(), NavStore::new());
    for ev in coastnav_core::ingest::recording::UbxFile::open(&path).unwrap() {
        match ev.unwrap() {
            IngestEvent::Observations(o) if epochs.len() < 300 => epochs.push(*o),
            IngestEvent::Ephemeris(e) => {
                store.insert(e);
            }
            _ => {}
        }
    }
    let mut engine = Engine::default();
    for o in &epochs[..10] {
        engine.step(o, &store);
    }
    let before = allocations();
    let velocities = epochs[10..]
        .iter()
        .filter(|o| engine.step(o, &store).velocity.is_ok())
        .count();
    let allocated = allocations() - before;
    assert_eq!(velocities, epochs.len() - 10);
    assert_eq!(
        allocated, 0,
        "{allocated} allocations in {velocities} steps with a velocity"
    );
}
