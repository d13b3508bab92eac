//! The structure-aware mutator shared by the fuzz targets: valid JSON
//! files with one to four values scaled by a plausible factor or replaced
//! by hostile ones, or members removed.
#![allow(dead_code)]

use proptest::prelude::*;
use serde_json::{json, Value};

pub fn config() -> ProptestConfig {
    let env = |k: &str| std::env::var(k).ok().and_then(|v| v.parse::<u64>().ok());
    ProptestConfig {
        cases: env("PROPTEST_CASES").map_or(64, |c| c as u32),
        rng_seed: proptest::test_runner::RngSeed::Fixed(env("PROPTEST_RNG_SEED").unwrap_or(7)),
        failure_persistence: None,
        ..ProptestConfig::default()
    }
}

/// JSON pointers of every leaf and every object member of `v`.
fn pointers(v: &Value, at: String, out: &mut Vec<String>) {
    match v {
        Value::Object(m) => {
            for (k, c) in m {
                let p = format!("{at}/{k}");
                out.push(p.clone());
                pointers(c, p, out);
            }
        }
        Value::Array(a) => {
            for (i, c) in a.iter().enumerate() {
                let p = format!("{at}/{i}");
                out.push(p.clone());
                pointers(c, p, out);
            }
        }
        _ => {}
    }
}

fn hostile(k: usize) -> Option<Value> {
    let v = [
        json!(0.0),
        json!(-1.0),
        json!(1e300),
        json!(-1e300),
        json!(1e-300),
        json!(0),
        json!(18446744073709551615u64),
        json!("x"),
        json!(null),
        json!(true),
        json!([]),
        json!({}),
        json!([[0.0, 1.0]]),
        json!({"deg": 1e308}),
        json!({"rad": -0.0}),
    ];
    // The last index removes the member.
    v.get(k % (v.len() + 1)).cloned()
}

/// `base` with the values at the chosen pointers replaced (or removed).
pub fn mutate(base: &Value, picks: &[(usize, usize)]) -> Value {
    let mut ptrs = Vec::new();
    pointers(base, String::new(), &mut ptrs);
    let mut v = base.clone();
    for &(p, h) in picks {
        let ptr = &ptrs[p % ptrs.len()];
        // Half the picks scale a number (a plausible but off value, which
        // reaches the models and the slew); the rest are hostile.
        const SCALES: [f64; 7] = [1e-3, 0.1, 0.5, 2.0, 10.0, 1e3, -1.0];
        if h < 50 {
            if let Some(Value::Number(n)) = v.pointer(ptr).cloned() {
                let x = n.as_f64().unwrap_or(0.0) * SCALES[h % SCALES.len()];
                if let Some(slot) = v.pointer_mut(ptr) {
                    *slot = json!(x);
                }
                continue;
            }
        }
        match hostile(h) {
            Some(new) => {
                if let Some(slot) = v.pointer_mut(ptr) {
                    *slot = new;
                }
            }
            None => {
                let (parent, key) = ptr.rsplit_once('/').unwrap();
                match v.pointer_mut(parent) {
                    Some(Value::Object(m)) => {
                        m.remove(key);
                    }
                    Some(Value::Array(a)) => {
                        if let Ok(i) = key.parse::<usize>() {
                            if i < a.len() {
                                a.remove(i);
                            }
                        }
                    }
                    _ => {}
                }
            }
        }
    }
    v
}
