//! The committed TypeScript and Python ABIs (`src/ik/abi.ts`, `training/manikin_train/abi.py`) are
//! what the crate renders: field offsets, flag bits and error codes come from here, not from
//! hand-kept copies. Regenerate with `cargo run --example gen_abi`.

#[test]
fn the_typescript_abi_is_generated_from_the_crate() {
    let committed = include_str!("../../src/ik/abi.ts");
    assert!(committed == wasm_ik::abi_gen::render_ts(), "src/ik/abi.ts is not what the crate renders: run `cargo run --example gen_abi` in wasm-ik/");
}

#[test]
fn the_python_abi_is_generated_from_the_crate() {
    let committed = include_str!("../../training/manikin_train/abi.py");
    assert!(committed == wasm_ik::abi_gen::render_python(), "training/manikin_train/abi.py is not what the crate renders: run `cargo run --example gen_abi` in wasm-ik/");
}

#[test]
fn every_error_has_its_code_and_a_message() {
    use wasm_ik::limb::SolveError;
    let mut codes: Vec<i32> = SolveError::ALL.iter().map(|e| e.code()).collect();
    assert!(SolveError::ALL.iter().all(|e| !e.message().is_empty()));
    codes.dedup();
    assert_eq!(codes.len(), SolveError::ALL.len());
    assert_eq!(SolveError::AssemblyInvalid.code(), -21);
}
