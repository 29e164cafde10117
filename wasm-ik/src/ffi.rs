//! The wasm boundary: plain functions over linear memory. Every buffer is a run of `f64` whose
//! layout is given by the `spec`, `input`, `output`, `state`, `body_input` and `body_output`
//! modules. Functions return a non-negative value (flag bits) on success and a negative
//! `SolveError` code on failure, in which case no output has been written. Nothing here panics on
//! bad input; the solve paths allocate nothing.

use crate::body::JOINT_COUNT;
use crate::limb::{
    input, is_position, is_swivel, is_unit_quat, normalized_quat, output, spec, state, unit_quat,
    Limb, LimbInput, SolveError,
};
use crate::skeleton::{body_input, body_output, Rig};
use glam::DVec3;
use std::cell::UnsafeCell;

pub const SLOTS: usize = 8;
/// Input of `ik_swivel_from_pose`: parent rotation 4, base 3, mid 3, end 3, base world rotation 4,
/// whether the base rotation is given 1.
pub const SWIVEL_INPUT_LEN: usize = 18;

struct Store {
    limbs: [Option<Limb>; SLOTS],
    rig: Option<Rig>,
    error_index: i32,
}

struct Shared(UnsafeCell<Store>);
// wasm32-unknown-unknown without threads: one caller at a time.
unsafe impl Sync for Shared {}
static STORE: Shared = Shared(UnsafeCell::new(Store {
    limbs: [None; SLOTS],
    rig: None,
    error_index: -1,
}));

fn store() -> &'static mut Store {
    // SAFETY: single-threaded module; no reference outlives one exported call.
    unsafe { &mut *STORE.0.get() }
}

/// A slice over caller memory, or None for a null or misaligned pointer.
/// Whether `len` f64 from `ptr` are a non-null, aligned run inside linear memory.
fn valid_run(ptr: usize, len: usize) -> bool {
    let end = len.checked_mul(8).and_then(|b| ptr.checked_add(b));
    let Some(end) = end else { return false };
    #[cfg(target_arch = "wasm32")]
    let inside = end <= core::arch::wasm32::memory_size(0) * 65536;
    #[cfg(not(target_arch = "wasm32"))]
    let inside = end > 0;
    ptr != 0 && ptr % std::mem::align_of::<f64>() == 0 && inside
}

/// Whether input, output and (when `with_state`) state runs of f64 (pointer, length) do not
/// overlap: an output written over its own input would be undefined behaviour.
fn separate(runs: &[(usize, usize); 3], with_state: bool) -> bool {
    let apart = |a: (usize, usize), b: (usize, usize)| {
        a.0.saturating_add(8 * a.1) <= b.0 || b.0.saturating_add(8 * b.1) <= a.0
    };
    apart(runs[0], runs[1]) && (!with_state || (apart(runs[0], runs[2]) && apart(runs[1], runs[2])))
}

unsafe fn view<'a>(ptr: *const f64, len: usize) -> Option<&'a [f64]> {
    if !valid_run(ptr as usize, len) {
        return None;
    }
    Some(std::slice::from_raw_parts(ptr, len))
}
unsafe fn view_mut<'a>(ptr: *mut f64, len: usize) -> Option<&'a mut [f64]> {
    if !valid_run(ptr as usize, len) {
        return None;
    }
    Some(std::slice::from_raw_parts_mut(ptr, len))
}

/// A position from input, or None when it is not finite or beyond MAX_MAGNITUDE.
fn position3(s: &[f64], at: usize) -> Option<DVec3> {
    is_position(s[at], s[at + 1], s[at + 2]).then(|| DVec3::new(s[at], s[at + 1], s[at + 2]))
}

/// Check one limb input (no square roots: the batch checks everything before solving anything).
#[inline]
pub fn check_input(s: &[f64]) -> Result<(), SolveError> {
    let q = |at: usize| is_unit_quat(s[at], s[at + 1], s[at + 2], s[at + 3]);
    let f3 = |at: usize| is_position(s[at], s[at + 1], s[at + 2]);
    if !q(input::PARENT_ROTATION) {
        return Err(SolveError::ParentRotationInvalid);
    }
    if !f3(input::BASE_POSITION) {
        return Err(SolveError::BasePositionInvalid);
    }
    if !f3(input::TARGET_POSITION) {
        return Err(SolveError::TargetPositionInvalid);
    }
    if !q(input::TARGET_ROTATION) {
        return Err(SolveError::TargetRotationInvalid);
    }
    if !is_swivel(s[input::SWIVEL]) {
        return Err(SolveError::SwivelInvalid);
    }
    if !f3(input::AIM) {
        return Err(SolveError::AimInvalid);
    }
    Ok(())
}

/// Read one limb input that passed `check_input`.
#[inline]
pub fn read_input(s: &[f64]) -> LimbInput {
    let q = |at: usize| normalized_quat(s[at], s[at + 1], s[at + 2], s[at + 3]);
    let v = |at: usize| DVec3::new(s[at], s[at + 1], s[at + 2]);
    LimbInput {
        parent_rotation: q(input::PARENT_ROTATION),
        base_position: v(input::BASE_POSITION),
        target_position: v(input::TARGET_POSITION),
        target_rotation: q(input::TARGET_ROTATION),
        swivel: s[input::SWIVEL],
        aim: v(input::AIM),
    }
}

/// Parse and check one limb input.
pub fn parse_input(s: &[f64]) -> Result<LimbInput, SolveError> {
    check_input(s)?;
    Ok(read_input(s))
}

#[inline]
fn write_pose(out: &mut [f64], p: &crate::limb::LimbPose) {
    out[output::BASE_ROTATION..][..4].copy_from_slice(&p.base_rotation.to_array());
    out[output::MID_ROTATION..][..4].copy_from_slice(&p.mid_rotation.to_array());
    out[output::END_ROTATION..][..4].copy_from_slice(&p.end_rotation.to_array());
    out[output::MID_POSITION..][..3].copy_from_slice(&p.mid_position.to_array());
    out[output::END_POSITION..][..3].copy_from_slice(&p.end_position.to_array());
    out[output::SWIVEL] = p.swivel;
    out[output::FLAGS] = p.flags as f64;
}

fn state_array(s: &mut [f64]) -> &mut [f64; state::LEN] {
    s.try_into().expect("state slice has state::LEN elements")
}

fn limb_at(slot: u32) -> Result<&'static Limb, SolveError> {
    store()
        .limbs
        .get(slot as usize)
        .and_then(|l| l.as_ref())
        .ok_or(SolveError::BadArguments)
}

fn code(r: Result<i32, SolveError>) -> i32 {
    r.unwrap_or_else(|e| e.code())
}

/// Sizes of the flat layouts, so the wrapper can check it agrees with this module.
#[no_mangle]
pub extern "C" fn ik_layout(which: u32) -> u32 {
    (match which {
        0 => spec::LEN,
        1 => input::LEN,
        2 => output::LEN,
        3 => state::LEN,
        4 => body_input::LEN,
        5 => body_output::LEN,
        6 => JOINT_COUNT,
        7 => SLOTS,
        8 => SWIVEL_INPUT_LEN,
        _ => 0,
    }) as u32
}

/// Allocate `count` f64 in linear memory (setup only, never in a solve path). Null on failure.
#[no_mangle]
pub extern "C" fn ik_alloc(count: u32) -> *mut f64 {
    let Ok(layout) = std::alloc::Layout::array::<f64>(count.max(1) as usize) else {
        return std::ptr::null_mut();
    };
    // SAFETY: non-zero size layout.
    unsafe { std::alloc::alloc_zeroed(layout) as *mut f64 }
}

/// Free memory from `ik_alloc` (same count).
#[no_mangle]
pub unsafe extern "C" fn ik_free(ptr: *mut f64, count: u32) {
    if let (false, Ok(layout)) = (
        ptr.is_null(),
        std::alloc::Layout::array::<f64>(count.max(1) as usize),
    ) {
        std::alloc::dealloc(ptr as *mut u8, layout);
    }
}

/// Index (frame * 4 + limb) of the item that made the last batch call fail, or -1.
#[no_mangle]
pub extern "C" fn ik_error_index() -> i32 {
    store().error_index
}

/// Validate a limb spec and keep it in `slot`. Slots 0-3 are the body's limbs: the whole-body
/// solve uses the same ones.
#[no_mangle]
pub unsafe extern "C" fn ik_set_limb(slot: u32, spec_ptr: *const f64) -> i32 {
    code((|| {
        let s = view(spec_ptr, spec::LEN).ok_or(SolveError::BadArguments)?;
        let limb = Limb::new(s.try_into().map_err(|_| SolveError::BadArguments)?)?;
        let st = store();
        *st.limbs
            .get_mut(slot as usize)
            .ok_or(SolveError::BadArguments)? = Some(limb);
        if let (Some(rig), true) = (st.rig.as_mut(), (slot as usize) < 4) {
            rig.limbs[slot as usize] = limb;
        }
        Ok(0)
    })())
}

/// Copy the spec in `slot` out.
#[no_mangle]
pub unsafe extern "C" fn ik_get_limb(slot: u32, out_ptr: *mut f64) -> i32 {
    code((|| {
        let limb = limb_at(slot)?;
        view_mut(out_ptr, spec::LEN)
            .ok_or(SolveError::BadArguments)?
            .copy_from_slice(limb.raw());
        Ok(0)
    })())
}

/// Reach of the limb in `slot`: [min distance, max distance, min flexion, max flexion].
#[no_mangle]
pub unsafe extern "C" fn ik_limb_reach(slot: u32, out_ptr: *mut f64) -> i32 {
    code((|| {
        let limb = limb_at(slot)?;
        let out = view_mut(out_ptr, 4).ok_or(SolveError::BadArguments)?;
        let (d0, d1) = limb.reach();
        let (t0, t1) = limb.hinge_range();
        out.copy_from_slice(&[d0, d1, t0, t1]);
        Ok(0)
    })())
}

/// Set the body (22 x 3 rest offsets): builds the rig for `ik_solve_body` and puts its four limbs
/// in slots 0-3 (left arm, right arm, left leg, right leg).
#[no_mangle]
pub unsafe extern "C" fn ik_set_body(offsets_ptr: *const f64) -> i32 {
    code((|| {
        let s = view(offsets_ptr, 3 * JOINT_COUNT).ok_or(SolveError::BadArguments)?;
        let mut offsets = [DVec3::ZERO; JOINT_COUNT];
        for (j, o) in offsets.iter_mut().enumerate() {
            *o = DVec3::new(s[3 * j], s[3 * j + 1], s[3 * j + 2]);
        }
        let rig = Rig::from_offsets(&offsets)?;
        let st = store();
        for (slot, limb) in st.limbs.iter_mut().zip(rig.limbs.iter()) {
            *slot = Some(*limb);
        }
        st.rig = Some(rig);
        Ok(0)
    })())
}

/// Solve one limb with the spec in `slot`. `state_ptr` (STATE_LEN f64, or null) selects the
/// stateful variant. Returns the flag bits.
#[no_mangle]
pub unsafe extern "C" fn ik_solve_limb(
    slot: u32,
    in_ptr: *const f64,
    out_ptr: *mut f64,
    state_ptr: *mut f64,
) -> i32 {
    code((|| {
        let limb = limb_at(slot)?;
        let runs = [
            (in_ptr as usize, input::LEN),
            (out_ptr as usize, output::LEN),
            (state_ptr as usize, state::LEN),
        ];
        if !separate(&runs, !state_ptr.is_null()) {
            return Err(SolveError::BadArguments);
        }
        let inp = parse_input(view(in_ptr, input::LEN).ok_or(SolveError::BadArguments)?)?;
        let out = view_mut(out_ptr, output::LEN).ok_or(SolveError::BadArguments)?;
        let st = if state_ptr.is_null() {
            None
        } else {
            Some(state_array(
                view_mut(state_ptr, state::LEN).ok_or(SolveError::BadArguments)?,
            ))
        };
        let pose = limb.solve(&inp, st);
        write_pose(out, &pose);
        Ok(pose.flags as i32)
    })())
}

/// Swivel angle of a limb pose for the spec in `slot` (see `SWIVEL_INPUT_LEN`); writes
/// [swivel, flags] to `out_ptr`.
#[no_mangle]
pub unsafe extern "C" fn ik_swivel_from_pose(
    slot: u32,
    in_ptr: *const f64,
    out_ptr: *mut f64,
) -> i32 {
    code((|| {
        let limb = limb_at(slot)?;
        let s = view(in_ptr, SWIVEL_INPUT_LEN).ok_or(SolveError::BadArguments)?;
        let out = view_mut(out_ptr, 2).ok_or(SolveError::BadArguments)?;
        let parent = unit_quat(s[0], s[1], s[2], s[3]).ok_or(SolveError::ParentRotationInvalid)?;
        let base = position3(s, 4).ok_or(SolveError::BasePositionInvalid)?;
        let mid = position3(s, 7).ok_or(SolveError::MidPositionInvalid)?;
        let end = position3(s, 10).ok_or(SolveError::TargetPositionInvalid)?;
        let base_rot = if s[17] != 0.0 {
            Some(unit_quat(s[13], s[14], s[15], s[16]).ok_or(SolveError::BaseRotationInvalid)?)
        } else {
            None
        };
        let (phi, flags) = limb.swivel_from_pose(parent, base, mid, end, base_rot);
        out[0] = phi;
        out[1] = flags as f64;
        Ok(flags as i32)
    })())
}

/// Solve `frames` x 4 limbs (slots 0-3 in each frame): inputs and outputs frame-major,
/// `state_ptr` (4 x STATE_LEN, or null) carried through the frames in order. All inputs are
/// checked before anything is written; on failure `ik_error_index` names the bad item.
/// Returns the OR of all flags.
#[no_mangle]
pub unsafe extern "C" fn ik_solve_batch(
    frames: u32,
    in_ptr: *const f64,
    out_ptr: *mut f64,
    state_ptr: *mut f64,
) -> i32 {
    store().error_index = -1;
    code((|| {
        let n = (frames as usize)
            .checked_mul(4)
            .ok_or(SolveError::BadArguments)?;
        let limbs = [limb_at(0)?, limb_at(1)?, limb_at(2)?, limb_at(3)?];
        let (n_in, n_out) = (n.checked_mul(input::LEN), n.checked_mul(output::LEN));
        let (Some(n_in), Some(n_out)) = (n_in, n_out) else {
            return Err(SolveError::BadArguments);
        };
        let runs = [
            (in_ptr as usize, n_in),
            (out_ptr as usize, n_out),
            (state_ptr as usize, 4 * state::LEN),
        ];
        if !separate(&runs, !state_ptr.is_null()) {
            return Err(SolveError::BadArguments);
        }
        let inp = view(in_ptr, n_in).ok_or(SolveError::BadArguments)?;
        let out = view_mut(out_ptr, n_out).ok_or(SolveError::BadArguments)?;
        let mut states = if state_ptr.is_null() {
            None
        } else {
            Some(view_mut(state_ptr, 4 * state::LEN).ok_or(SolveError::BadArguments)?)
        };
        for (i, chunk) in inp.chunks_exact(input::LEN).enumerate() {
            if let Err(e) = check_input(chunk) {
                store().error_index = i as i32;
                return Err(e);
            }
        }
        let mut all = 0u32;
        match states.as_deref_mut() {
            Some(states) => {
                for (i, (chunk, o)) in inp
                    .chunks_exact(input::LEN)
                    .zip(out.chunks_exact_mut(output::LEN))
                    .enumerate()
                {
                    let limb = i % 4;
                    let st = state_array(&mut states[limb * state::LEN..(limb + 1) * state::LEN]);
                    let pose = limbs[limb].solve(&read_input(chunk), Some(st));
                    write_pose(o, &pose);
                    all |= pose.flags;
                }
            }
            None => {
                // Limbs in pairs (the arms, then the legs of each frame), two lanes at a time
                // where the pose allows (crate::pair), else interleaved scalar solves.
                let pairs = [
                    crate::pair::Pair::new(limbs[0], limbs[1]),
                    crate::pair::Pair::new(limbs[2], limbs[3]),
                ];
                for (pair, (chunk, o)) in inp
                    .chunks_exact(2 * input::LEN)
                    .zip(out.chunks_exact_mut(2 * output::LEN))
                    .enumerate()
                {
                    let l = (2 * pair) % 4;
                    let (ia, ib) = (
                        read_input(&chunk[..input::LEN]),
                        read_input(&chunk[input::LEN..]),
                    );
                    let fast = pairs[l / 2].as_ref().and_then(|p| p.solve(&ia, &ib));
                    let (pa, pb) = fast
                        .unwrap_or_else(|| Limb::solve_pair((limbs[l], &ia), (limbs[l + 1], &ib)));
                    let (oa, ob) = o.split_at_mut(output::LEN);
                    write_pose(oa, &pa);
                    write_pose(ob, &pb);
                    all |= pa.flags | pb.flags;
                }
            }
        }
        Ok(all as i32)
    })())
}

/// Whole-body solve with the body from `ik_set_body` (see `body_input` / `body_output`);
/// `state_ptr` is 4 x STATE_LEN or null. Returns the OR of the four limbs' flags. On a bad input,
/// `ik_error_index` gives the joint (local rotation) or limb (target) it concerns.
#[no_mangle]
pub unsafe extern "C" fn ik_solve_body(
    in_ptr: *const f64,
    out_ptr: *mut f64,
    state_ptr: *mut f64,
) -> i32 {
    store().error_index = -1;
    code((|| {
        let rig = store().rig.as_ref().ok_or(SolveError::BadArguments)?;
        let runs = [
            (in_ptr as usize, body_input::LEN),
            (out_ptr as usize, body_output::LEN),
            (state_ptr as usize, 4 * state::LEN),
        ];
        if !separate(&runs, !state_ptr.is_null()) {
            return Err(SolveError::BadArguments);
        }
        let inp: &[f64; body_input::LEN] = view(in_ptr, body_input::LEN)
            .and_then(|v| v.try_into().ok())
            .ok_or(SolveError::BadArguments)?;
        let out: &mut [f64; body_output::LEN] = view_mut(out_ptr, body_output::LEN)
            .and_then(|v| v.try_into().ok())
            .ok_or(SolveError::BadArguments)?;
        let states: Option<&mut [f64; 4 * state::LEN]> = if state_ptr.is_null() {
            None
        } else {
            Some(
                view_mut(state_ptr, 4 * state::LEN)
                    .and_then(|v| v.try_into().ok())
                    .ok_or(SolveError::BadArguments)?,
            )
        };
        if let Err((e, at)) = Rig::validate(inp) {
            store().error_index = at as i32;
            return Err(e);
        }
        rig.solve(inp, out, states);
        let flags = out[body_output::FLAGS..]
            .iter()
            .fold(0u32, |a, &f| a | f as u32);
        Ok(flags as i32)
    })())
}

/// Degrees of freedom of a limb pose for the spec in `slot`: reads base, mid, end local rotations
/// (3 x 4) and writes [base twist, hinge flexion, end twist, swing1, swing2] (radians).
#[no_mangle]
pub unsafe extern "C" fn ik_joint_angles(slot: u32, rot_ptr: *const f64, out_ptr: *mut f64) -> i32 {
    store().error_index = -1;
    code((|| {
        let limb = limb_at(slot)?;
        let s = view(rot_ptr, 12).ok_or(SolveError::BadArguments)?;
        let q = |i: usize| {
            let at = 4 * i;
            unit_quat(s[at], s[at + 1], s[at + 2], s[at + 3]).ok_or_else(|| {
                store().error_index = i as i32;
                SolveError::LocalRotationInvalid
            })
        };
        let a = limb.joint_angles(q(0)?, q(1)?, q(2)?);
        view_mut(out_ptr, 5)
            .ok_or(SolveError::BadArguments)?
            .copy_from_slice(&a);
        Ok(0)
    })())
}
