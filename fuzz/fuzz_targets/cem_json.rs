//! Fuzzes the CEM topology reader and solver (`procgen3d cem` reads
//! untrusted files): any text gives a form or an error, never a panic,
//! overflow or hang. Sweeps are capped at 200 so one input stays fast; the
//! solver's own limits are what is under test.
#![no_main]

use libfuzzer_sys::fuzz_target;
use procgen3d::cem::json::{output_json, parse_problem};
use procgen3d::cem::solve;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else { return };
    let Ok(mut problem) = parse_problem(text) else { return };
    problem.options.tmax = problem.options.tmax.min(200);
    if let Ok(form) = solve(&problem.topology, &problem.options) {
        let _ = output_json(&problem, &form);
    }
});
