//! Writes `src/ik/abi.ts` (TypeScript) and `training/manikin_train/abi.py` (Python), the other
//! languages' side of the wasm boundary, from this crate (`wasm_ik::abi_gen`); `tests/abi_gen.rs`
//! checks the committed files are current. Run: `cargo run --example gen_abi` (from wasm-ik/).

fn main() {
    let root = concat!(env!("CARGO_MANIFEST_DIR"), "/..");
    std::fs::write(format!("{root}/src/ik/abi.ts"), wasm_ik::abi_gen::render_ts()).expect("write src/ik/abi.ts");
    std::fs::write(format!("{root}/training/manikin_train/abi.py"), wasm_ik::abi_gen::render_python()).expect("write training/manikin_train/abi.py");
    println!("wrote src/ik/abi.ts and training/manikin_train/abi.py");
}
