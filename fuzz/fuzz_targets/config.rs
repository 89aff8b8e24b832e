//! Configuration text through the loader: a clean error or a valid config that
//! builds an engine.
#![no_main]

use coastnav::config::Config;
use coastnav_core::engine::Engine;
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else { return };
    if let Ok(cfg) = Config::parse(text) {
        // a configuration accepted at load must run
        let _ = Engine::from_config(cfg.solver, &cfg.filter);
    }
});
