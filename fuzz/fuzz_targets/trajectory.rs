//! The trajectory-file parser on arbitrary text: it returns a trajectory or an error with a
//! position, never panics, and a parsed trajectory gives finite goals at any time.
#![no_main]

use libfuzzer_sys::fuzz_target;
use simrun::traj::Trajectory;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    match Trajectory::parse(text, "fuzz", "fuzz.toml") {
        Ok(traj) => {
            for t in [0.0, 0.37, 1.0, 4.0, 1e6] {
                let g = traj.goal(t);
                assert!(g.iter().all(|v| v.is_finite()), "goal({t}) = {g:?}");
            }
        }
        Err(e) => {
            let msg = e.to_string();
            assert!(
                msg.starts_with("fuzz.toml") && !msg.contains('\n'),
                "{msg:?}"
            );
        }
    }
});
