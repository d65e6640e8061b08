//! The pipeline kernel against the per-agent pipeline rules, bit for bit.

use super::square_threshold;

#[test]
fn squared_thresholds_test_exactly_like_the_square_root() {
    // Deltas of every scale, and squares around their thresholds to the last ulp.
    let mut x = 0x2545_F491_4F6C_DD1Du64;
    let mut next = || {
        x ^= x << 13;
        x ^= x >> 7;
        x ^= x << 17;
        x
    };
    let mut deltas = vec![0.0, 1.0, 0.041184, 2.0f64.sqrt(), 1e-300, 1e200, f64::MAX];
    deltas.extend((0..2000).map(|_| f64::from_bits(next() >> 1)));
    for d in deltas {
        let t = square_threshold(d);
        let mut sq = (d * d).min(f64::MAX);
        // Squares are never negative.
        for _ in 0..4 {
            sq = sq.next_down().max(0.0);
        }
        for _ in 0..8 {
            assert_eq!(sq.sqrt() > d, sq > t, "delta {d:e}, sq {sq:e}");
            assert_eq!(sq.sqrt() <= d, sq <= t, "delta {d:e}, sq {sq:e}");
            sq = sq.next_up();
        }
    }
    let special = [0.0, 1.0, f64::MAX, f64::INFINITY, f64::NAN];
    for d in [-1.0, 0.0, f64::MAX, f64::INFINITY, f64::NAN] {
        let t = square_threshold(d);
        for sq in special {
            assert_eq!(sq.sqrt() > d, sq > t, "delta {d:e}, sq {sq:e}");
            assert_eq!(sq.sqrt() <= d, sq <= t, "delta {d:e}, sq {sq:e}");
        }
    }
}
