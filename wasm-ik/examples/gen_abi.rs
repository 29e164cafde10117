//! Writes `src/ik/abi.ts` (the TypeScript side of the wasm boundary) from this crate
//! (`wasm_ik::abi_ts::render`); `tests/abi_ts.rs` checks the committed file is current.
//! Run: `cargo run --example gen_abi` (from wasm-ik/).

fn main() {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../src/ik/abi.ts");
    std::fs::write(path, wasm_ik::abi_ts::render()).expect("write src/ik/abi.ts");
    println!("wrote src/ik/abi.ts");
}
