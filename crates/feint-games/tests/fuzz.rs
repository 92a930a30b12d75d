//! Fuzz target of the external-game protocol's frame decoder and hello
//! parser (fuzz/engine.rs; docs/fuzzing.md): hostile bytes are refused with
//! an error, never a panic, and a hello that is accepted sizes only frames
//! within the protocol's limit.

#[path = "../../../fuzz/engine.rs"]
mod engine;

use feint_games::process::{MAX_FRAME, read_frames, spec_of_hello};

#[test]
fn frames() {
    engine::fuzz("frames", |bytes| {
        let mut frames: Vec<Vec<u8>> = read_frames(bytes).into_iter().filter_map(Result::ok).collect();
        frames.push(bytes.to_vec());
        for frame in &frames {
            assert!(frame.len() <= MAX_FRAME);
            for victim in [None, Some("strict")] {
                if let Ok(spec) = spec_of_hello(frame, victim) {
                    let obs: u64 = spec.obs_dim.iter().map(|&d| 4 * d as u64).sum();
                    assert!(obs <= MAX_FRAME as u64, "an accepted hello sizes observations of {obs} bytes");
                    assert!(spec.act_dim.iter().all(|&d| d >= 1) && spec.max_steps >= 1 && spec.victim_seat <= 1);
                }
            }
        }
    });
}
