//! The shared vectors in tests/vectors/ must match what this crate computes (they are generated
//! from it by examples/gen_vectors.rs; TypeScript and Python check themselves against them).

use serde_json::Value;
use wasm_ik::body::*;
use wasm_ik::ffi;
use wasm_ik::limb::{input, output, spec};

fn read(name: &str) -> Value {
    let p = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../tests/vectors")
        .join(name);
    serde_json::from_str(
        &std::fs::read_to_string(&p).unwrap_or_else(|e| panic!("{}: {e}", p.display())),
    )
    .unwrap()
}

fn num(v: &Value) -> f64 {
    match v {
        Value::Number(n) => n.as_f64().unwrap(),
        Value::String(s) => s.parse::<f64>().unwrap_or_else(|_| match s.as_str() {
            "Infinity" => f64::INFINITY,
            "-Infinity" => f64::NEG_INFINITY,
            _ => f64::NAN,
        }),
        _ => panic!("not a number: {v}"),
    }
}
fn nums(v: &Value) -> Vec<f64> {
    v.as_array()
        .unwrap()
        .iter()
        .flat_map(|x| if x.is_array() { nums(x) } else { vec![num(x)] })
        .collect()
}
/// Segment overrides from a vector file's `overrides` object (absent or null: not overridden).
fn overrides(o: &Value) -> SegmentOverrides {
    let get = |k: &str| o.get(k).filter(|x| !x.is_null()).map(num);
    SegmentOverrides {
        upper_arm: get("upperArm"),
        forearm: get("forearm"),
        thigh: get("thigh"),
        shank: get("shank"),
        torso: get("torso"),
    }
}

fn close(a: &[f64], b: &[f64], tol: f64, what: &str) {
    assert_eq!(a.len(), b.len(), "{what}: length");
    for (i, (x, y)) in a.iter().zip(b).enumerate() {
        assert!((x - y).abs() <= tol, "{what}[{i}]: {x} vs {y}");
    }
}

#[test]
fn body_vectors_match() {
    let v = read("body.json");
    let joints = v["joints"].as_array().unwrap();
    for (j, e) in joints.iter().enumerate() {
        assert_eq!(e["name"], JOINT_NAMES[j]);
        assert_eq!(e["parent"].as_i64().unwrap() as i32, PARENTS[j]);
    }
    let d = Body::default_adult();
    close(
        &nums(&v["default"]["offsets"]),
        &d.offsets
            .iter()
            .flat_map(|o| o.to_array())
            .collect::<Vec<_>>(),
        0.0,
        "default offsets",
    );
    for (j, r) in v["rom"].as_array().unwrap().iter().enumerate() {
        close(&nums(&r["twist"]), &ROM[j].twist, 0.0, "twist");
        close(&nums(&r["hinge"]), &ROM[j].hinge, 0.0, "hinge");
        close(&nums(&r["swing1"]), &ROM[j].swing1, 0.0, "swing1");
        close(&nums(&r["swing2"]), &ROM[j].swing2, 0.0, "swing2");
        close(
            &nums(&r["hingeAxis"]),
            &ROM[j].hinge_axis,
            0.0,
            "hinge axis",
        );
    }
    for c in v["bodies"].as_array().unwrap() {
        let o = &c["overrides"];
        let ov = overrides(o);
        let b = Body::from_height(num(&c["height"]), ov).unwrap();
        close(
            &nums(&c["offsets"]),
            &b.offsets
                .iter()
                .flat_map(|o| o.to_array())
                .collect::<Vec<_>>(),
            1e-15,
            "body offsets",
        );
        assert!((b.height() - num(&c["standingHeight"])).abs() < 1e-15);
    }
    for e in v["errors"].as_array().unwrap() {
        let o = &e["overrides"];
        let ov = overrides(o);
        assert_eq!(
            Body::from_height(num(&e["height"]), ov)
                .unwrap_err()
                .field(),
            e["field"].as_str().unwrap()
        );
    }
}

#[test]
fn limb_vectors_match() {
    let v = read("limb-solver.json");
    for c in v["cases"].as_array().unwrap() {
        let s: [f64; spec::LEN] = nums(&c["spec"]).try_into().unwrap();
        assert_eq!(unsafe { ffi::ik_set_limb(7, s.as_ptr()) }, 0);
        let mut state = [0.0; 4];
        for f in c["frames"].as_array().unwrap() {
            let inp = nums(&f["input"]);
            assert_eq!(inp.len(), input::LEN);
            let mut out = [0.0; output::LEN];
            let sp = if c["stateful"].as_bool().unwrap() {
                state.as_mut_ptr()
            } else {
                std::ptr::null_mut()
            };
            let r = unsafe { ffi::ik_solve_limb(7, inp.as_ptr(), out.as_mut_ptr(), sp) };
            let o = &f["output"];
            assert_eq!(r as f64, num(&o["flags"]), "{}", c["name"]);
            let name = c["name"].as_str().unwrap();
            close(&out[0..4], &nums(&o["baseRotation"]), 1e-12, name);
            close(&out[4..8], &nums(&o["midRotation"]), 1e-12, name);
            close(&out[8..12], &nums(&o["endRotation"]), 1e-12, name);
            close(&out[12..15], &nums(&o["midPosition"]), 1e-12, name);
            close(&out[15..18], &nums(&o["endPosition"]), 1e-12, name);
            close(&out[18..19], &[num(&o["swivel"])], 1e-12, name);
        }
    }
    let e = &v["errors"];
    for c in e["cases"].as_array().unwrap() {
        let mut s: [f64; spec::LEN] = nums(&e["spec"]).try_into().unwrap();
        let mut inp: [f64; input::LEN] = nums(&e["input"]).try_into().unwrap();
        for kv in c["set"].as_array().unwrap() {
            let (i, x) = (kv[0].as_u64().unwrap() as usize, num(&kv[1]));
            if c["kind"] == "spec" {
                s[i] = x
            } else {
                inp[i] = x
            }
        }
        let set = unsafe { ffi::ik_set_limb(7, s.as_ptr()) };
        let code = if c["kind"] == "spec" {
            set
        } else {
            assert_eq!(set, 0);
            let mut out = [0.0; output::LEN];
            unsafe { ffi::ik_solve_limb(7, inp.as_ptr(), out.as_mut_ptr(), std::ptr::null_mut()) }
        };
        assert_eq!(code as i64, c["code"].as_i64().unwrap(), "{c}");
    }
}

#[test]
fn assembly_vectors_match() {
    use wasm_ik::skeleton::{body_input, body_output, Rig};
    let v = read("body-assembly.json");
    let bodies: Vec<Vec<f64>> = v["bodies"].as_array().unwrap().iter().map(nums).collect();
    let cases = v["cases"].as_array().unwrap();
    assert!(cases.len() >= 40);
    for (i, c) in cases.iter().enumerate() {
        let off = &bodies[c["body"].as_u64().unwrap() as usize];
        let offsets: [glam::DVec3; JOINT_COUNT] =
            std::array::from_fn(|j| glam::DVec3::new(off[3 * j], off[3 * j + 1], off[3 * j + 2]));
        let rig = Rig::from_offsets(&offsets).unwrap();
        let inp: [f64; body_input::LEN] = nums(&c["input"]).try_into().unwrap();
        let want = nums(&c["output"]);
        let mut out = [0.0; body_output::LEN];
        Rig::validate(&inp).unwrap();
        rig.solve(&inp, &mut out, None);
        close(&out, &want, 1e-9, &format!("assembly case {i}"));
    }
}
