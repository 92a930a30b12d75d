//! Fuzz targets of the pickle readers (the zoo's files and stable-baselines'
//! sb2 folders) and the safetensors reader (fuzz/engine.rs; docs/fuzzing.md):
//! hostile bytes are refused with an error, never a panic.

#[path = "../../../fuzz/engine.rs"]
mod engine;

use feint_agents::{Node, Pickle, Sb2Adversary, Tensors, ZooPolicy};

/// Every node the reader offers, to a bounded depth.
fn walk(node: Node, depth: usize) {
    let _ = (node.describe(), node.number(), node.str(), node.class(), node.ndarray().map(|a| a.data.len()));
    if depth == 0 {
        return;
    }
    if let Some(items) = node.items() {
        for item in items.into_iter().take(64) {
            walk(item, depth - 1);
        }
    }
    for key in ["mean", "var", "count", "data", "params"] {
        if let Some(child) = node.get(key) {
            walk(child, depth - 1);
        }
    }
    if let Some(state) = node.state() {
        walk(state, depth - 1);
    }
}

#[test]
fn pickle() {
    let dir = engine::scratch("pickle");
    engine::fuzz("pickle", |bytes| {
        if let Ok(p) = Pickle::parse(bytes) {
            walk(p.root(), 6);
        }
        let _ = feint_agents::load_f32_array(bytes);
        // The zoo's files, as each game's seats read them.
        for (obs, act) in [(380, 17), (137, 8), (395, 17), (2, 1)] {
            let _ = ZooPolicy::from_pickle_bytes(bytes, obs, act, "fuzz");
        }
        // A stable-baselines folder: the bytes as its statistics and its model.
        let _ = feint_agents::sb2::parse_npy(bytes);
        for name in ["obs_rms.pkl", "model.pkl", "ret_rms.pkl"] {
            std::fs::write(dir.join(name), bytes).unwrap();
        }
        let _ = Sb2Adversary::load(&dir);
        let _ = Tensors::from_bytes(bytes, std::path::Path::new("fuzz.safetensors"));
    });
    std::fs::remove_dir_all(&dir).unwrap();
}
