use super::*;
use crate::encode::ObservationSpec;

/// Deterministic pseudo-random values in [−scale, scale].
fn values(n: usize, seed: u64, scale: f32) -> Vec<f32> {
    let mut s = seed.wrapping_mul(0x9E37_79B9_7F4A_7C15).wrapping_add(1);
    (0..n)
        .map(|_| {
            s = s.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            ((s >> 40) as f32 / (1u64 << 24) as f32 * 2.0 - 1.0) * scale
        })
        .collect()
}

fn body(spec: ObservationSpec, hidden: &[usize], seed: u64) -> PolicyBody {
    let mut b = synthetic_policy(spec, hidden, seed);
    b.provenance.method = "ours-24".into();
    b
}

/// The textbook forward pass in f64.
fn reference(body: &PolicyBody, obs: &[f32]) -> [f64; 2] {
    let mut x: Vec<f64> = obs.iter().map(|&v| f64::from(v)).collect();
    for l in &body.layers {
        let (n_in, n_out) = (l.inputs as usize, l.outputs as usize);
        let mut y: Vec<f64> = l.bias.iter().map(|&b| f64::from(b)).collect();
        for (r, xr) in x.iter().enumerate().take(n_in) {
            for (c, yc) in y.iter_mut().enumerate() {
                *yc += xr * f64::from(l.weight[r * n_out + c]);
            }
        }
        for v in &mut y {
            *v = match l.activation {
                Activation::Relu => v.max(0.0),
                Activation::Tanh => v.tanh(),
                Activation::Linear => *v,
            };
        }
        x = y;
    }
    [x[0], x[1]]
}

#[test]
fn file_round_trip() {
    let b = body(ObservationSpec::paper(12), &[16, 16], 1);
    let bytes = encode_policy(&b).unwrap();
    assert_eq!(&bytes[..8], b"SLAMNAVP");
    assert_eq!(decode_policy(&bytes, "x.policy").unwrap(), b);
}

/// A file in the version-1 layout (no decision period), as earlier exporters wrote it.
fn version_1_file(b: &PolicyBody) -> Vec<u8> {
    let v1 = PolicyBodyV1 {
        observation: b.observation,
        observation_hash: b.observation_hash,
        action: ActionSpecV1 {
            max_linear_mps: b.action.max_linear_mps,
            max_angular_radps: b.action.max_angular_radps,
            control_period_s: b.action.control_period_s,
        },
        layers: b.layers.clone(),
        provenance: b.provenance.clone(),
    };
    framed(1, &postcard::to_stdvec(&v1).unwrap())
}

/// A file in the version-2 layout (no acceleration limits).
fn version_2_file(b: &PolicyBody) -> Vec<u8> {
    let v2 = PolicyBodyV2 {
        observation: b.observation,
        observation_hash: b.observation_hash,
        action: ActionSpecV2 {
            max_linear_mps: b.action.max_linear_mps,
            max_angular_radps: b.action.max_angular_radps,
            control_period_s: b.action.control_period_s,
            action_repeat: b.action.action_repeat,
        },
        layers: b.layers.clone(),
        provenance: b.provenance.clone(),
    };
    framed(2, &postcard::to_stdvec(&v2).unwrap())
}

/// A file in the version-3 layout (no training image size).
fn version_3_file(b: &PolicyBody) -> Vec<u8> {
    let v3 = PolicyBodyV3 {
        observation: b.observation,
        observation_hash: b.observation_hash,
        action: b.action,
        layers: b.layers.clone(),
        provenance: b.provenance.clone(),
    };
    framed(3, &postcard::to_stdvec(&v3).unwrap())
}

#[test]
fn older_files_load_with_what_their_format_implied() {
    let mut b = body(ObservationSpec::paper(12), &[8], 3);
    b.action.action_repeat = 5;
    b.action.max_angular_accel_radps2 = 2.0;
    b.training_image = Some(ImageSize { width: 320, height: 240 });
    let v4 = decode_policy(&encode_policy(&b).unwrap(), "v4.policy").unwrap();
    assert_eq!(v4.training_image, Some(ImageSize { width: 320, height: 240 }), "version 4 keeps the image size");
    let v3 = decode_policy(&version_3_file(&b), "v3.policy").unwrap();
    assert_eq!(v3.action, b.action, "version 3 keeps the decision period and the ramp");
    assert_eq!(v3.training_image, None, "version 3 did not record the image size");
    let v2 = decode_policy(&version_2_file(&b), "v2.policy").unwrap();
    assert_eq!(v2.action.action_repeat, 5, "version 2 keeps the decision period");
    assert_eq!(
        (v2.action.max_linear_accel_mps2, v2.action.max_angular_accel_radps2),
        (f64::INFINITY, f64::INFINITY),
        "version 2 was trained without a ramp"
    );
    let v1 = decode_policy(&version_1_file(&b), "v1.policy").unwrap();
    assert_eq!(v1.action.action_repeat, 1, "version 1 had one decision per period");
    assert_eq!(v1.action.max_linear_accel_mps2, f64::INFINITY);
    assert_eq!((v1.layers, v1.provenance), (b.layers, b.provenance));
}

#[test]
fn a_training_image_size_outside_the_camera_range_is_refused_naming_the_side() {
    for (width, height, field) in [(0, 240, "training_image.width"), (320, 5000, "training_image.height")] {
        let mut b = body(ObservationSpec::paper(12), &[8], 3);
        b.training_image = Some(ImageSize { width, height });
        let e = decode_policy(&encode_policy(&b).unwrap(), "x.policy").unwrap_err().to_string();
        assert!(e.contains(field), "{e}");
    }
}

#[test]
fn a_ramp_that_is_not_a_positive_rate_is_refused() {
    for bad in [0.0, -1.0, f64::NAN] {
        let mut b = body(ObservationSpec::paper(12), &[8], 3);
        b.action.max_linear_accel_mps2 = bad;
        let e = decode_policy(&encode_policy(&b).unwrap(), "x.policy").unwrap_err().to_string();
        assert!(e.contains("action.max_linear_accel_mps2"), "{e}");
    }
}

#[test]
fn an_implausible_decision_period_is_refused() {
    let mut b = body(ObservationSpec::paper(12), &[8], 4);
    b.action.action_repeat = 0;
    let e = decode_policy(&encode_policy(&b).unwrap(), "zero.policy").unwrap_err();
    assert!(e.to_string().contains("action.action_repeat"), "{e}");
}

/// The observation's speed limits (how the last command is scaled for the actor) and the
/// action's (how the actor's output is scaled to a command) are one specification: a file in
/// which they differ is refused, naming the field.
#[test]
fn speed_limits_that_differ_between_observation_and_action_are_refused() {
    let mut b = body(ObservationSpec::paper(12), &[8], 4);
    b.action.max_linear_mps = 0.26;
    let e = decode_policy(&encode_policy(&b).unwrap(), "limits.policy").unwrap_err().to_string();
    assert!(e.contains("observation.max_linear_mps") && e.contains("0.26"), "{e}");
    let mut b = body(ObservationSpec::paper(12), &[8], 4);
    b.observation.max_angular_radps = 1.0;
    b.observation_hash = b.observation.hash();
    let e = decode_policy(&encode_policy(&b).unwrap(), "limits.policy").unwrap_err().to_string();
    assert!(e.contains("observation.max_angular_radps"), "{e}");
}

/// A file whose checksum holds but whose action limits are not positive finite numbers is
/// refused at load, naming the field, instead of stopping every period as `invalid-command`.
#[test]
fn non_finite_action_limits_are_refused() {
    type Edit = fn(&mut ActionSpec);
    let cases: [(&str, Edit); 5] = [
        ("action.max_linear_mps", |a| a.max_linear_mps = f64::NAN),
        ("action.max_linear_mps", |a| a.max_linear_mps = f64::INFINITY),
        ("action.max_angular_radps", |a| a.max_angular_radps = -0.1),
        ("action.control_period_s", |a| a.control_period_s = f64::NAN),
        ("action.control_period_s", |a| a.control_period_s = 0.0),
    ];
    for (field, edit) in cases {
        let mut b = body(ObservationSpec::paper(12), &[8], 4);
        edit(&mut b.action);
        let e = decode_policy(&encode_policy(&b).unwrap(), "limits.policy").unwrap_err().to_string();
        assert!(e.contains(field) && e.contains("positive finite"), "{field}: {e}");
    }
}

#[test]
fn every_bad_file_is_refused_with_its_reason() {
    let b = body(ObservationSpec::paper(12), &[8], 2);
    let good = encode_policy(&b).unwrap();
    let err = |bytes: &[u8]| decode_policy(bytes, "bad.policy").unwrap_err();

    for cut in [0, 5, 12, 30, good.len() - 1] {
        let e = err(&good[..cut]);
        assert!(matches!(e, PolicyError::Truncated { .. }), "cut at {cut}: {e}");
        assert!(e.to_string().starts_with("bad.policy: truncated"), "{e}");
    }
    let mut wrong_magic = good.clone();
    wrong_magic[..8].copy_from_slice(b"PK\x03\x04zipx");
    assert!(matches!(err(&wrong_magic), PolicyError::Magic { .. }));

    let mut newer = good.clone();
    newer[8..12].copy_from_slice(&7u32.to_le_bytes());
    let e = err(&newer);
    assert!(matches!(e, PolicyError::Version { found: 7, supported: POLICY_FORMAT_VERSION, oldest: 1, .. }), "{e}");

    let mut flipped = good.clone();
    let mid = 20 + (good.len() - 24) / 2;
    flipped[mid] ^= 0x40;
    assert!(matches!(err(&flipped), PolicyError::Checksum { .. }));

    let mut longer = good.clone();
    longer.push(0);
    assert!(matches!(err(&longer), PolicyError::Trailing { trailing: 1, .. }));

    let mut huge = good;
    huge[12..20].copy_from_slice(&u64::MAX.to_le_bytes());
    assert!(matches!(err(&huge), PolicyError::Malformed { .. }));
}

#[test]
fn a_policy_for_another_encoder_names_the_field_and_both_values() {
    let b = body(ObservationSpec::paper(12), &[8], 3);
    let e = check_spec(&b, &ObservationSpec::paper(8), "p.policy").unwrap_err();
    let msg = e.to_string();
    assert!(
        matches!(&e, PolicyError::SpecMismatch { field, policy, runtime, .. }
        if field == "sectors" && policy == "12" && runtime == "8"),
        "{msg}"
    );
    assert!(msg.contains("observation.sectors is 12 in the policy, 8 in this runtime"), "{msg}");
    check_spec(&b, &ObservationSpec::paper(12), "p.policy").unwrap();

    let mut tampered = b.clone();
    tampered.observation_hash ^= 1;
    assert!(matches!(check_spec(&tampered, &ObservationSpec::paper(12), "p"), Err(PolicyError::Invalid { .. })));
}

#[test]
fn actor_matches_the_reference_forward_pass() {
    for (spec, hidden) in [
        (ObservationSpec::paper(12), vec![512, 512, 512]),
        (ObservationSpec::naive(), vec![37, 5]),
        (ObservationSpec::paper(18), vec![3]),
        (ObservationSpec::paper(8), vec![130, 70]),
    ] {
        let b = body(spec, &hidden, 7);
        let mut actor = FrozenActor::new(&b, "t").unwrap();
        let mut portable = FrozenActor::new(&b, "t").unwrap();
        portable.force_portable();
        for k in 0..20 {
            let mut obs = values(spec.dims(), 1000 + k, 1.0);
            // Zeros, as empty map regions give, exercise the skipped rows.
            obs.iter_mut().step_by(3).for_each(|v| *v = 0.0);
            let want = reference(&b, &obs);
            for got in [actor.act(&obs).unwrap(), portable.act(&obs).unwrap()] {
                for i in 0..2 {
                    assert!((f64::from(got[i]) - want[i]).abs() < 1e-5, "{hidden:?} obs {k}: {got:?} vs {want:?}");
                }
            }
        }
    }
}

#[test]
fn actor_refuses_bad_layers_and_bad_input() {
    let spec = ObservationSpec::naive();
    let mut b = body(spec, &[8], 4);
    b.layers[1].inputs = 9;
    let e = FrozenActor::new(&b, "f.policy").unwrap_err().to_string();
    assert!(e.contains("layers[1].inputs"), "{e}");

    let mut b = body(spec, &[8], 4);
    b.layers[0].weight[3] = f32::NAN;
    assert!(FrozenActor::new(&b, "f").unwrap_err().to_string().contains("layers[0].weight"));

    let mut b = body(spec, &[8], 4);
    b.layers[1].bias.pop();
    assert!(FrozenActor::new(&b, "f").unwrap_err().to_string().contains("layers[1].bias"));

    let mut actor = FrozenActor::new(&body(spec, &[8], 4), "f").unwrap();
    assert_eq!(actor.act(&[0.0; 3]), None, "wrong length");
    let mut obs = vec![0.0; spec.dims()];
    obs[2] = f32::INFINITY;
    assert_eq!(actor.act(&obs), None, "non-finite input");
}

#[test]
fn action_scaling_matches_training() {
    let a = ActionSpec {
        max_linear_mps: 0.06,
        max_angular_radps: 0.1,
        control_period_s: 0.1,
        action_repeat: 1,
        max_linear_accel_mps2: 0.5,
        max_angular_accel_radps2: 1.0,
    };
    assert_eq!(a.command([-1.0, 0.0]), (0.0, 0.0));
    assert_eq!(a.command([1.0, -1.0]), (0.06, -0.1));
    assert_eq!(a.command([3.0, 2.0]), (0.06, 0.1), "clamped");
}
