//! Codec round trips and rejection of malformed samples.

use palmflow_messages::*;

fn roundtrip<M: Message + PartialEq>(msg: M) {
    let mut buf = Vec::new();
    let meta = WireMeta { seq: 42, stamp_ns: 1_000_000 };
    encode(&msg, meta, &mut buf).unwrap();
    let (header, _) = decode_header(&buf).unwrap();
    assert_eq!(header.type_name, M::NAME);
    assert_eq!(header.schema_hash, schema_hash::<M>());
    assert_eq!(header.meta, meta);
    let (meta2, back) = decode::<M>(&buf).unwrap();
    assert_eq!(meta2, meta);
    assert_eq!(back, msg);
    // every proper prefix is rejected, never accepted or panicking
    for n in 0..buf.len() {
        assert!(decode::<M>(&buf[..n]).is_err(), "{} prefix {n} accepted", M::NAME);
    }
}

#[test]
fn every_type_round_trips() {
    let mut js = JointState { stamp_ns: 5, seq: 6, ..Default::default() };
    js.q[3] = -1.25;
    js.tau_measured[6] = 3.5;
    roundtrip(js);
    roundtrip(JointTorque { stamp_ns: 1, seq: 2, tau: [1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0] });
    let mut lcs = LcsState::default();
    lcs.x[18] = 9.0;
    roundtrip(lcs);
    roundtrip(TrayPose { valid: true, q_wxyz: [1.0, 0.0, 0.0, 0.0], ..Default::default() });
    roundtrip(Target { phase: 2, ..Default::default() });
    roundtrip(C3Plan {
        n_knots: 2,
        x: vec![[0.5; 19]; 2],
        u: vec![[1.0, 2.0, 3.0]; 2],
        lambda: vec![0.25; 2 * 12],
        n_lambda: 12,
        status: SolveStatus::MaxIterations,
        ..Default::default()
    });
    roundtrip(EeSetpoint { p: [0.5, 0.0, 0.45], f: [0.0, 0.0, 9.81], hold: true, ..Default::default() });
    roundtrip(Image { width: 2, height: 2, data: vec![0, 64, 128, 255], ..Default::default() });
    roundtrip(TaskStatus {
        reached_ns: [Some(3), None, None, None, None, None, None, None],
        succeeded_ns: Some(9),
        ..Default::default()
    });
    roundtrip(LoopDiagnostics { cycles: 10, deadline_misses: 1, ..Default::default() });
    roundtrip(SimGroundTruth { n_contacts: 1, ..Default::default() });
    roundtrip(OscDiagnostics { status: SolveStatus::Solved, ..Default::default() });
}

#[test]
fn names_and_hashes_are_distinct_and_versioned() {
    let types = all_types();
    for (i, a) in types.iter().enumerate() {
        assert!(a.name.starts_with("palmflow/") && a.name.rsplit('/').next().unwrap().parse::<u32>().is_ok());
        for b in &types[i + 1..] {
            assert_ne!(a.name, b.name);
            assert_ne!((a.schema_hash)(), (b.schema_hash)(), "{} vs {}", a.name, b.name);
        }
        let schema = (a.json_schema)();
        assert_eq!(schema["title"], a.name);
        assert_eq!(schema["type"], "object", "{}", a.name);
    }
}

#[test]
fn wrong_type_is_rejected() {
    let mut buf = Vec::new();
    encode(&JointTorque::default(), WireMeta::default(), &mut buf).unwrap();
    match decode::<JointState>(&buf) {
        Err(CodecError::TypeMismatch { expected, found }) => {
            assert_eq!(expected, "palmflow/JointState/1");
            assert_eq!(found, "palmflow/JointTorque/1");
        }
        other => panic!("expected a type mismatch, got {other:?}"),
    }
}

/// A type that claims an existing name but has another layout: the schema hash catches it.
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize, schemars::JsonSchema)]
struct FakeTorque {
    stamp_ns: u64,
    seq: u64,
    tau: [f64; 6],
}
impl_message!(FakeTorque, "palmflow/JointTorque/1");

#[test]
fn same_name_other_schema_is_rejected() {
    assert_ne!(schema_hash::<FakeTorque>(), schema_hash::<JointTorque>());
    let mut buf = Vec::new();
    encode(&FakeTorque::default(), WireMeta::default(), &mut buf).unwrap();
    assert!(matches!(decode::<JointTorque>(&buf), Err(CodecError::SchemaMismatch { .. })));
}

#[test]
fn garbage_never_panics() {
    // xorshift, seeded: random bytes, random bytes after a valid header, flipped bits
    let mut s: u64 = 0x9e37_79b9_7f4a_7c15;
    let mut next = move || {
        s ^= s << 13;
        s ^= s >> 7;
        s ^= s << 17;
        s
    };
    let mut valid = Vec::new();
    encode(&C3Plan { x: vec![[1.0; 19]; 3], n_knots: 3, ..Default::default() }, WireMeta::default(), &mut valid)
        .unwrap();
    for round in 0..3000 {
        let mut bytes: Vec<u8> =
            if round % 3 == 0 { (0..(next() % 200)).map(|_| next() as u8).collect() } else { valid.clone() };
        if round % 3 != 0 {
            for _ in 0..1 + next() % 4 {
                let i = (next() as usize) % bytes.len();
                bytes[i] ^= 1 << (next() % 8);
            }
        }
        let _ = decode::<C3Plan>(&bytes);
        let _ = decode::<JointState>(&bytes);
        for t in all_types() {
            let _ = (t.decode_json)(&bytes);
        }
    }
    // a huge declared Vec length must fail without allocating it
    let mut huge = valid.clone();
    let (_, payload) = decode_header(&valid).unwrap();
    let off = valid.len() - payload.len();
    // after stamp_ns, seq, t0_ns, dt_s, n_knots(u32) comes the length of x (u64)
    let len_at = off + 8 * 4 + 4;
    huge[len_at..len_at + 8].copy_from_slice(&u64::MAX.to_le_bytes());
    assert!(matches!(decode::<C3Plan>(&huge), Err(CodecError::Payload { .. })));
}

#[test]
fn json_decoding_by_name() {
    let mut buf = Vec::new();
    let msg = JointTorque { stamp_ns: 7, seq: 8, tau: [0.5; 7] };
    encode(&msg, WireMeta { seq: 1, stamp_ns: 7 }, &mut buf).unwrap();
    let (header, _) = decode_header(&buf).unwrap();
    let ty = find_type(header.type_name).unwrap();
    let (_, json) = (ty.decode_json)(&buf).unwrap();
    assert_eq!(json["tau"][6], 0.5);
    assert_eq!(json["seq"], 8);
}
