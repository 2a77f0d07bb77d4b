//! Link the `blocksim` executable as a position-dependent (non-PIE) executable on Linux.
//!
//! A position-independent executable of this size (the rerun and arrow stacks linked in)
//! has some 44 000 relative relocations that the dynamic loader applies, page by page,
//! at every start: about half of the page faults and a sixth of the CPU time of a small
//! model's whole run as a process (`perf stat` of `blocksim run
//! benches/models/clutch_slipping.toml --quiet`: 360 -> 190 page faults, 2.65 -> 2.2 ms).
//! The linker resolves them once instead. Only the executable's link changes: the
//! crates stay position-independent code, which a non-PIE executable may contain.

fn main() {
    if std::env::var("CARGO_CFG_TARGET_OS").as_deref() == Ok("linux") {
        println!("cargo:rustc-link-arg-bins=-no-pie");
    }
}
