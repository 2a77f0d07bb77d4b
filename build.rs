//! Link the `blocksim` executable as a position-dependent (non-PIE) executable on Linux.
//!
//! A position-independent executable of this size (the rerun and arrow stacks linked in)
//! has some 44 000 relative relocations that the dynamic loader applies, page by page,
//! at every start: about half of the page faults and a sixth of the CPU time of a small
//! model's whole run as a process (`perf stat` of `blocksim run
//! benches/models/clutch_slipping.toml --quiet`: 360 -> 190 page faults, 2.65 -> 2.2 ms).
//! The linker resolves them once instead. Only the executable's link changes: the
//! crates stay position-independent code, which a non-PIE executable may contain.
//!
//! A static build (`cargo build-static`, .cargo/config.toml) is left to rustc: with its
//! `relocation-model=static` rustc links `-static -no-pie` itself, and `-no-pie` added to
//! the static-PIE link that `crt-static` alone asks for would give a binary that crashes
//! before `main`.

fn main() {
    let linux = std::env::var("CARGO_CFG_TARGET_OS").as_deref() == Ok("linux");
    let features = std::env::var("CARGO_CFG_TARGET_FEATURE").unwrap_or_default();
    let crt_static = features.split(',').any(|f| f == "crt-static");
    if linux && !crt_static {
        println!("cargo:rustc-link-arg-bins=-no-pie");
    }
}
