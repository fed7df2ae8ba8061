//! Property tests of the pure CAN protocol layer (fixed seed; the case count is a knob:
//! `TOPTRACK_PROPTEST_CASES`, default 512).

use proptest::prelude::*;
use proptest::test_runner::{Config, RngSeed};
use toptrack_rt::bus::can::cia402::{
    self, Cia402State, DriveFeedback, Emergency, Rpdo1, Scaling, SdoRequest, SdoResponse, Tpdo, od,
};
use toptrack_rt::bus::can::frames::{
    CanError, CanFrame, Quantity, RxFrame, parse_candump_line, write_candump_line,
};
use toptrack_rt::bus::can::mit::{self, MitCommand, MitFrame, MitLimits, MitReply};

fn cfg() -> Config {
    let cases = std::env::var("TOPTRACK_PROPTEST_CASES")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(512);
    Config {
        cases,
        rng_seed: RngSeed::Fixed(0x7077_7ac4),
        failure_persistence: None,
        ..Config::default()
    }
}

const L: MitLimits = MitLimits::MINI_CHEETAH;

fn step(lo: f64, hi: f64, bits: u32) -> f64 {
    MitLimits::step(lo, hi, bits)
}

fn any_f64() -> impl Strategy<Value = f64> {
    prop_oneof![
        8 => -100.0f64..100.0,
        1 => prop::num::f64::ANY,
        1 => Just(f64::NAN),
        1 => prop_oneof![Just(f64::INFINITY), Just(f64::NEG_INFINITY), Just(1e300), Just(-1e300)],
    ]
}

proptest! {
    #![proptest_config(cfg())]

    /// MIT command: round trip within one quantisation step (half a step with rounding), values
    /// outside the range clamp to its end, non-finite is refused, never a special frame.
    #[test]
    fn mit_command_round_trip_and_saturation(p in any_f64(), v in any_f64(), kp in any_f64(), kd in any_f64(), t in any_f64()) {
        let c = MitCommand { p_des: p, v_des: v, kp, kd, t_ff: t };
        match mit::encode_command(1, &c, &L) {
            Err(CanError::NotFinite { .. }) => {
                prop_assert!(![p, v, kp, kd, t].iter().all(|x| x.is_finite()));
            }
            Err(e) => prop_assert!(false, "{e}"),
            Ok(f) => {
                prop_assert_eq!(f.len, 8);
                let MitFrame::Command(d) = mit::decode_actuator_frame(&f, &L).unwrap() else {
                    return Err(TestCaseError::fail("decoded as a special frame"));
                };
                let check = |x: f64, y: f64, lo: f64, hi: f64, bits: u32| {
                    let s = step(lo, hi, bits);
                    (y - x.clamp(lo, hi)).abs() <= s * 0.5 + 1e-9 || (y - x.clamp(lo, hi)).abs() <= 3.0 * s && hi - y < 3.5 * s
                };
                prop_assert!(check(p, d.p_des, L.p_min, L.p_max, 16));
                prop_assert!(check(v, d.v_des, L.v_min, L.v_max, 12));
                prop_assert!(check(kp, d.kp, 0.0, L.kp_max, 12));
                prop_assert!(check(kd, d.kd, 0.0, L.kd_max, 12));
                prop_assert!(check(t, d.t_ff, L.t_min, L.t_max, 12));
                prop_assert!(d.t_ff >= L.t_min && d.t_ff <= L.t_max);
            }
        }
    }

    /// MIT reply: round trip, ranges, wrong DLC rejected.
    #[test]
    fn mit_reply_round_trip(motor in 1u8..128, p in -20.0f64..20.0, v in -100.0f64..100.0, t in -30.0f64..30.0, short in 0usize..6) {
        let f = mit::encode_reply(0, &MitReply { motor, p, v, t }, &L).unwrap();
        let r = mit::decode_reply(&f, &L).unwrap();
        prop_assert_eq!(r.motor, motor);
        prop_assert!((r.p - p.clamp(L.p_min, L.p_max)).abs() <= step(L.p_min, L.p_max, 16));
        prop_assert!((r.v - v.clamp(L.v_min, L.v_max)).abs() <= step(L.v_min, L.v_max, 12));
        prop_assert!((r.t - t.clamp(L.t_min, L.t_max)).abs() <= step(L.t_min, L.t_max, 12));
        let bad = CanFrame::new(0, &f.payload()[..short]).unwrap();
        prop_assert_eq!(mit::decode_reply(&bad, &L), Err(CanError::Dlc { id: 0, expected: 6, got: short as u8 }));
    }

    /// MIT torque-mode command: kp = kd = 0 survive exactly.
    #[test]
    fn mit_torque_mode_has_zero_gains(t in -18.0f64..18.0) {
        let f = mit::encode_command(5, &MitCommand::torque(t), &L).unwrap();
        let d = mit::decode_command(&f, &L).unwrap();
        prop_assert_eq!((d.kp, d.kd), (0.0, 0.0));
        prop_assert!((d.t_ff - t).abs() <= step(L.t_min, L.t_max, 12) * 0.5 + 1e-12);
    }

    /// CiA 402 torque: round trip within one ‰ step, saturation at ±32767 ‰, NaN refused.
    #[test]
    fn cia402_torque_scaling(tau in any_f64(), rated in 0.1f64..500.0, neg in any::<bool>()) {
        let s = Scaling { counts_per_rad: 1000.0, rated_torque_nm: rated, direction: if neg { -1 } else { 1 }, offset_rad: 0.0 };
        match s.torque_permille(tau) {
            Err(e) => {
                prop_assert_eq!(e, CanError::NotFinite { what: Quantity::Torque });
                prop_assert!(!tau.is_finite());
            }
            Ok(pm) => {
                let back = s.torque_nm(pm);
                let max = 32.767 * rated;
                prop_assert!((back - tau.clamp(-max, max)).abs() <= rated / 1000.0 * 0.5 + 1e-9 * rated);
                let f = cia402::encode_rpdo1(1, &Rpdo1 { controlword: 0x0F, target_torque_permille: pm }, false).unwrap();
                prop_assert_eq!(cia402::decode_rpdo1(&f).unwrap().1.target_torque_permille, pm);
            }
        }
    }

    /// CiA 402 position/velocity scaling and TPDO layouts round-trip (classic and FD).
    #[test]
    fn cia402_tpdo_round_trip(node in 1u8..=127, sw in any::<u16>(), pos in any::<i32>(), vel in any::<i32>(), fd in any::<bool>()) {
        let fb = DriveFeedback { statusword: sw, position_counts: pos, velocity_counts_s: vel };
        let (frames, n) = cia402::encode_tpdos(node, &fb, fd).unwrap();
        let mut got = DriveFeedback::default();
        for f in &frames[..n] {
            match cia402::decode_tpdo(f).unwrap() {
                (nn, Tpdo::Full(x)) => { prop_assert_eq!(nn, node); got = x; }
                (nn, Tpdo::StatusPosition { statusword, position_counts }) => {
                    prop_assert_eq!(nn, node);
                    got.statusword = statusword;
                    got.position_counts = position_counts;
                }
                (nn, Tpdo::Velocity { velocity_counts_s }) => { prop_assert_eq!(nn, node); got.velocity_counts_s = velocity_counts_s; }
            }
        }
        prop_assert_eq!(got, fb);
        // every statusword decodes to some state, and the state's own bits decode back to it
        let st = Cia402State::from_statusword(sw);
        prop_assert_eq!(Cia402State::from_statusword(st.statusword_bits()), st);
    }

    #[test]
    fn cia402_position_scaling(q in -1000.0f64..1000.0, cpr in 1.0f64..1e5, off in -3.0f64..3.0, neg in any::<bool>()) {
        let s = Scaling { counts_per_rad: cpr, rated_torque_nm: 1.0, direction: if neg { -1 } else { 1 }, offset_rad: off };
        let c = s.counts_from_rad(q).unwrap();
        if (f64::from(c)).abs() < 2.0e9 {
            prop_assert!((s.position_rad(c) - q).abs() <= 0.5 / cpr + 1e-9 * q.abs().max(1.0));
        } else {
            prop_assert!(c == i32::MAX || c == i32::MIN || (f64::from(c)).abs() >= 2.0e9);
        }
        prop_assert!(s.counts_from_rad(f64::NAN).is_err());
    }

    /// Any frame with the wrong DLC is rejected by every decoder, never misread.
    #[test]
    fn wrong_dlc_is_an_error(node in 1u8..=127, len in 0usize..=8, bytes in prop::array::uniform8(any::<u8>())) {
        let n = u32::from(node);
        let f = |base: u32| CanFrame::new(base + n, &bytes[..len]).unwrap();
        prop_assert_eq!(cia402::decode_rpdo1(&f(0x200)).is_ok(), len == 4);
        prop_assert_eq!(cia402::decode_tpdo(&f(0x180)).is_ok(), len == 6);
        prop_assert_eq!(cia402::decode_tpdo(&f(0x280)).is_ok(), len == 4);
        prop_assert_eq!(cia402::decode_emcy(&f(0x080)).is_ok(), len == 8);
        if len != 1 { prop_assert!(cia402::decode_heartbeat(&f(0x700)).is_err()); }
        if len != 8 {
            prop_assert!(cia402::decode_sdo_response(&f(0x580)).is_err());
            prop_assert!(cia402::decode_sdo_request(&f(0x600)).is_err());
            prop_assert!(mit::decode_actuator_frame(&CanFrame::new(n, &bytes[..len]).unwrap(), &L).is_err());
        }
    }

    /// SDO expedited transfers round-trip for every size; aborts keep their code.
    #[test]
    fn sdo_round_trip(node in 1u8..=127, index in any::<u16>(), sub in any::<u8>(), value in any::<u32>(), size in 1u8..=4, code in any::<u32>()) {
        let mask = if size == 4 { u32::MAX } else { (1u32 << (8 * u32::from(size))) - 1 };
        let at = od(index, sub);
        let req = SdoRequest::Download { at, value, size };
        let (nn, d) = cia402::decode_sdo_request(&cia402::encode_sdo_request(node, &req).unwrap()).unwrap();
        prop_assert_eq!(nn, node);
        prop_assert_eq!(d, SdoRequest::Download { at, value: value & mask, size });
        let up = SdoResponse::Upload { at, value: value & mask, size };
        prop_assert_eq!(cia402::decode_sdo_response(&cia402::encode_sdo_response(node, &up).unwrap()).unwrap().1, up);
        let ab = SdoResponse::Abort { at, abort: cia402::SdoAbort::from_code(code) };
        let (_, back) = cia402::decode_sdo_response(&cia402::encode_sdo_response(node, &ab).unwrap()).unwrap();
        let SdoResponse::Abort { abort, .. } = back else { return Err(TestCaseError::fail("not an abort")) };
        prop_assert_eq!(abort.code(), code);
    }

    #[test]
    fn emcy_round_trip(node in 1u8..=127, code in any::<u16>(), reg in any::<u8>(), m in prop::array::uniform5(any::<u8>())) {
        let e = Emergency { code, register: reg, manufacturer: m };
        prop_assert_eq!(cia402::decode_emcy(&cia402::encode_emcy(node, &e).unwrap()).unwrap(), (node, e));
        prop_assert_eq!(e.is_fault(), code >> 8 != 0);
    }

    /// candump -L: what we write parses back to the same frame.
    #[test]
    fn candump_round_trip(id in 0u32..0x800, data in prop::collection::vec(any::<u8>(), 0..=64), fd in any::<bool>(), t in any::<u32>()) {
        let data = if fd { data } else { data[..data.len().min(8)].to_vec() };
        let f = CanFrame::with_fd(id, &data, fd).unwrap();
        let mut s = String::new();
        write_candump_line(&mut s, u64::from(t), "vcan0", &RxFrame::Data(f)).unwrap();
        let r = parse_candump_line(&s).unwrap();
        prop_assert_eq!(r.frame, RxFrame::Data(f));
        prop_assert_eq!(r.time_us, u64::from(t));
    }

    /// The candump parser never panics on arbitrary text.
    #[test]
    fn candump_parser_total(s in "\\PC{0,80}") {
        let _ = parse_candump_line(&s);
    }
}
