//! The other languages' side of the wasm boundary, generated from this crate: `src/ik/abi.ts`
//! (TypeScript) and `training/manikin_train/abi.py` (Python, the ctypes wrapper): the flat
//! layouts' field offsets, the flag bits, the error codes with their messages, the body assembly
//! constants. `cargo run --example gen_abi` writes both; `tests/abi_gen.rs` fails when a committed
//! file is not what this renders, so the languages cannot drift apart.

use crate::body::JOINT_COUNT;
use crate::ffi::{SLOTS, SWIVEL_INPUT_LEN};
use crate::limb::{flags, input, output, spec, state, SolveError};
use crate::bend::BEND_MAX;
use crate::skeleton::{body_input, body_output, reach_assist, MAX_KNEE_SOFTNESS, REACH_MAX_TURN};
use std::fmt::Write;

/// (name, value, doc) of one field.
type Field = (&'static str, usize, &'static str);

fn layout(out: &mut String, name: &str, fields: &[Field]) {
    writeln!(out, "export const {name} = {{").unwrap();
    for (field, value, doc) in fields {
        if !doc.is_empty() {
            writeln!(out, "  /** {doc} */").unwrap();
        }
        writeln!(out, "  {field}: {value},").unwrap();
    }
    writeln!(out, "}} as const;\n").unwrap();
}

/// Every flat layout: (name, fields).
fn layouts() -> Vec<(&'static str, Vec<Field>)> {
    use spec as s;
    use body_input as bi;
    use body_output as bo;
    vec![
    ("SPEC", vec![
        ("MID_OFFSET", s::MID_OFFSET, ""), ("END_OFFSET", s::END_OFFSET, ""), ("HINGE_AXIS", s::HINGE_AXIS, ""),
        ("HINGE_RANGE", s::HINGE_RANGE, ""), ("BASE_TWIST", s::BASE_TWIST, ""), ("END_TWIST", s::END_TWIST, ""),
        ("SWING_AXIS", s::SWING_AXIS, ""), ("SWING1", s::SWING1, ""), ("SWING2", s::SWING2, ""),
        ("SWIVEL_AXIS", s::SWIVEL_AXIS, ""), ("SWIVEL_ZERO", s::SWIVEL_ZERO, ""), ("SWIVEL_SIGN", s::SWIVEL_SIGN, ""),
        ("TWIST_AT_MID", s::TWIST_AT_MID, ""), ("AIM_OFFSET", s::AIM_OFFSET, ""),
        ("BASE_TWIST_REFERENCE", s::BASE_TWIST_REFERENCE, "Base rotation (x, y, z, w) the base twist is measured from; all zero: the rest pose."), ("LEN", s::LEN, ""),
    ]),
    ("INPUT", vec![
        ("PARENT_ROTATION", input::PARENT_ROTATION, ""), ("BASE_POSITION", input::BASE_POSITION, ""),
        ("TARGET_POSITION", input::TARGET_POSITION, ""), ("TARGET_ROTATION", input::TARGET_ROTATION, ""),
        ("SWIVEL", input::SWIVEL, ""), ("AIM", input::AIM, ""), ("LEN", input::LEN, ""),
    ]),
    ("OUTPUT", vec![
        ("BASE_ROTATION", output::BASE_ROTATION, ""), ("MID_ROTATION", output::MID_ROTATION, ""),
        ("END_ROTATION", output::END_ROTATION, ""), ("MID_POSITION", output::MID_POSITION, ""),
        ("END_POSITION", output::END_POSITION, ""), ("SWIVEL", output::SWIVEL, ""), ("FLAGS", output::FLAGS, ""),
        ("LEN", output::LEN, ""),
    ]),
    ("STATE", vec![("SIDE", state::SIDE, ""), ("VALID", state::VALID, ""), ("LEN", state::LEN, "")]),
    ("BODY_INPUT", vec![
        ("ROOT_POSITION", bi::ROOT_POSITION, ""), ("LOCAL_ROTATIONS", bi::LOCAL_ROTATIONS, ""), ("LIMBS", bi::LIMBS, ""),
        ("LIMB_TARGET_POSITION", bi::LIMB_TARGET_POSITION, ""), ("LIMB_TARGET_ROTATION", bi::LIMB_TARGET_ROTATION, ""),
        ("LIMB_SWIVEL", bi::LIMB_SWIVEL, ""), ("LIMB_AIM", bi::LIMB_AIM, ""), ("LIMB_LEN", bi::LIMB_LEN, ""),
        ("ROOT_FROM_HEAD", bi::ROOT_FROM_HEAD, "1: ROOT_POSITION is the head joint's target (the root is placed under it); 0: the root's."),
        ("REACH_ASSIST", bi::REACH_ASSIST, "Reach assist (REACH): 0 none; 1 the collars turn; 2 the torso bends about the head joint, then the collars turn (needs ROOT_FROM_HEAD)."),
        ("KNEE_SOFTNESS", bi::KNEE_SOFTNESS, "Soft knees: distance (m) from full reach where leg targets start being drawn in; 0: off."),
        ("LEN", bi::LEN, ""),
    ]),
    ("BODY_OUTPUT", vec![
        ("LOCAL_ROTATIONS", bo::LOCAL_ROTATIONS, ""), ("WORLD_POSITIONS", bo::WORLD_POSITIONS, ""), ("SWIVELS", bo::SWIVELS, ""),
        ("FLAGS", bo::FLAGS, ""), ("ROOT_POSITION", bo::ROOT_POSITION, "The root used (placed under the head target when ROOT_FROM_HEAD)."),
        ("LEN", bo::LEN, ""),
    ]),
    ]
}

/// The flag bits: (name, bit, doc).
fn flag_bits() -> [(&'static str, u32, &'static str); 8] {
    [
        ("TARGET_FAR", flags::TARGET_FAR, "Target beyond reach: the limb points at it, fully extended."),
        ("TARGET_NEAR", flags::TARGET_NEAR, "Target closer than full flexion allows: the limb points at it, fully flexed."),
        ("BASE_TWIST_LIMIT", flags::BASE_TWIST_LIMIT, "Base twist hit its range; the limb was rotated about its axis (end effector unmoved)."),
        ("END_TWIST_LIMIT", flags::END_TWIST_LIMIT, "Forearm pronation/supination or ankle twist hit its range."),
        ("END_SWING_LIMIT", flags::END_SWING_LIMIT, "Wrist or ankle swing hit its range."),
        ("AXIS_FALLBACK", flags::AXIS_FALLBACK, "Target on the base joint: the limb axis fell back to the swivel reference axis."),
        ("SWIVEL_UNDEFINED", flags::SWIVEL_UNDEFINED, "swivelFromPose only: no usable elbow/knee direction; swivel reported as 0."),
        ("CONTINUITY_BLEND", flags::CONTINUITY_BLEND, "Stateful solve kept a near-straight limb's twist continuous with the previous frame."),
    ]
}

/// The text of `src/ik/abi.ts`.
pub fn render_ts() -> String {
    let mut o = String::new();
    o.push_str(
        "// Generated by wasm-ik (src/abi_gen.rs, `cargo run --example gen_abi` in wasm-ik/): do not edit.\n\
         /**\n \
         * The flat layouts of the wasm-ik boundary (`wasm-ik/src/limb.rs`, `skeleton.rs` and `ffi.rs`;\n \
         * the loader checks the lengths against the module). Every buffer is a run of f64;\n \
         * quaternions are (x, y, z, w). Documented in docs/solver-abi.md.\n \
         */\n\n",
    );
    for (name, fields) in layouts() {
        layout(&mut o, name, &fields);
    }
    writeln!(
        o,
        "/**\n * Body assembly constants of the crate (wasm-ik/src/skeleton.rs, bend.rs): the reach assist turns a\n \
         * collar at most REACH_MAX_TURN (rad, 35 degrees) and bends the torso at most BEND_MAX (rad, 135\n \
         * degrees); KNEE_SOFTNESS is at most MAX_KNEE_SOFTNESS (m).\n */\n\
         export const REACH_MAX_TURN = {REACH_MAX_TURN:?};\nexport const BEND_MAX = {BEND_MAX:?};\nexport const MAX_KNEE_SOFTNESS = {MAX_KNEE_SOFTNESS:?};\n\
         /** REACH_ASSIST values. */\nexport const REACH = {{ NONE: {:?}, COLLARS: {:?}, TORSO: {:?} }} as const;\n",
        reach_assist::NONE, reach_assist::COLLARS, reach_assist::TORSO
    )
    .unwrap();
    writeln!(
        o,
        "/** Input of swivelFromPose: parent rotation 4, base 3, mid 3, end 3, base rotation 4, has base rotation 1. */\n\
         export const SWIVEL_INPUT_LEN = {SWIVEL_INPUT_LEN};\nexport const SLOTS = {SLOTS};\n/** Joints of the body (the layouts' 22). */\nexport const JOINTS = {JOINT_COUNT};\n"
    )
    .unwrap();
    o.push_str("/** Flag bits a solve returns. */\nexport const SolveFlags = Object.freeze({\n");
    for (name, bit, doc) in flag_bits() {
        writeln!(o, "  /** {doc} */\n  {name}: {bit},").unwrap();
    }
    o.push_str("});\n\n");
    o.push_str(
        "/** `ik_layout(i)` must return LAYOUT_CHECK[i]. */\n\
         export const LAYOUT_CHECK = [SPEC.LEN, INPUT.LEN, OUTPUT.LEN, STATE.LEN, BODY_INPUT.LEN, BODY_OUTPUT.LEN, JOINTS, SLOTS, SWIVEL_INPUT_LEN] as const;\n\n",
    );
    o.push_str("/** What each negative return code means, naming the input it refers to. */\nexport const ERROR_MESSAGES: Readonly<Record<number, string>> = Object.freeze({\n");
    for e in SolveError::ALL {
        writeln!(o, "  [{}]: {:?},", e.code(), e.message()).unwrap();
    }
    o.push_str("});\n");
    o
}

/// The text of `training/manikin_train/abi.py`.
pub fn render_python() -> String {
    let mut o = String::from(
        "# Generated by wasm-ik (src/abi_gen.rs, `cargo run --example gen_abi` in wasm-ik/): do not edit.\n\
         \"\"\"The flat layouts of the wasm-ik boundary (docs/solver-abi.md), the flag bits, the error codes\n\
         and the body assembly constants, generated from the crate: what crate_solver.py and\n\
         limb_spec.py index the solver's buffers with.\"\"\"\n\n",
    );
    for (name, fields) in layouts() {
        writeln!(o, "\nclass {name}:").unwrap();
        for (field, value, _) in fields {
            writeln!(o, "    {field} = {value}").unwrap();
        }
        o.push('\n');
    }
    writeln!(o, "\nclass REACH:\n    NONE = {:?}\n    COLLARS = {:?}\n    TORSO = {:?}\n", reach_assist::NONE, reach_assist::COLLARS, reach_assist::TORSO).unwrap();
    writeln!(o, "\nREACH_MAX_TURN = {REACH_MAX_TURN:?}\nBEND_MAX = {BEND_MAX:?}\nMAX_KNEE_SOFTNESS = {MAX_KNEE_SOFTNESS:?}\nSWIVEL_INPUT_LEN = {SWIVEL_INPUT_LEN}\nSLOTS = {SLOTS}\nJOINTS = {JOINT_COUNT}\n").unwrap();
    o.push_str("\nclass SolveFlags:\n");
    for (name, bit, doc) in flag_bits() {
        writeln!(o, "    {name} = {bit}  # {doc}").unwrap();
    }
    o.push_str("\n\n#: The crate's `SolveError` variant of each negative return code.\nERROR_NAMES = {\n");
    for e in SolveError::ALL {
        writeln!(o, "    {}: {:?},", e.code(), format!("{e:?}")).unwrap();
    }
    o.push_str("}\n");
    o.push_str("\n#: What each negative return code means, naming the input it refers to.\nERROR_MESSAGES = {\n");
    for e in SolveError::ALL {
        writeln!(o, "    {}: {:?},", e.code(), e.message()).unwrap();
    }
    o.push_str("}\n");
    o
}
