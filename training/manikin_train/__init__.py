"""manikin-train: the Python (training-side) copy of the manikin-web body model.

`manikin_train.body` mirrors the Rust reference `wasm-ik/src/body.rs`; both are checked
against the shared test vectors in `tests/vectors/body.json`.
"""

__version__ = "0.1.0"
