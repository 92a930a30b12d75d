//! Shared build script of every crate whose binaries or tests link MuJoCo:
//! embeds the directory of the pinned `libmujoco.so` (from
//! `MUJOCO_DYNAMIC_LINK_DIR`, set in `.cargo/config.toml`) as an rpath, so
//! `cargo run`, `cargo test` and the built binary need no `LD_LIBRARY_PATH`.
fn main() {
    println!("cargo::rerun-if-env-changed=MUJOCO_DYNAMIC_LINK_DIR");
    if let Ok(dir) = std::env::var("MUJOCO_DYNAMIC_LINK_DIR") {
        println!("cargo::rustc-link-arg=-Wl,-rpath,{dir}");
    }
}
