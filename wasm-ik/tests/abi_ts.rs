//! The committed TypeScript ABI (`src/ik/abi.ts`) is what the crate renders: field offsets, flag
//! bits and error codes come from here, not from a hand-kept copy. Regenerate with
//! `cargo run --example gen_abi`.

#[test]
fn the_typescript_abi_is_generated_from_the_crate() {
    let committed = include_str!("../../src/ik/abi.ts");
    let rendered = wasm_ik::abi_ts::render();
    assert!(committed == rendered, "src/ik/abi.ts is not what the crate renders: run `cargo run --example gen_abi` in wasm-ik/");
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
