//! Bit-identity of the split passes of [`FusedMlp`](super::FusedMlp) with the full ones, and
//! the weight transpose on any shape.

use super::kernels::transpose;
use super::*;

use rand::{Rng, SeedableRng};

fn uniform(r: &mut ChaCha8Rng, n: usize) -> Vec<f32> {
    (0..n).map(|_| r.random_range(-1.0f32..1.0)).collect()
}

/// `input_grad_rows` on subsets of every size equals the full pass: bit for bit on
/// the rows computed (where `row_subset_exact` allows the split; the full pass runs
/// otherwise), and zero (as the full pass's ±0) on the others. Sizes include the
/// learning check's nets (15 → 64² → 1, batch 64), where small subsets must not split.
#[test]
fn row_subsets_match_the_full_input_gradient() {
    let mut r = ChaCha8Rng::seed_from_u64(11);
    for (inp, hidden, b, ncols) in [
        (15, vec![64, 64], 64, 3),
        (24, vec![16, 16], 32, 3),
        (135, vec![256, 256, 256], 128, 3),
        (9, vec![8], 6, 2),
    ] {
        let net = FusedMlp::new("q", inp, &hidden, 1, &mut r).unwrap();
        let x = uniform(&mut r, b * inp);
        let mut cache = net.cache(b);
        net.forward_batch(&x, b, &mut cache);
        let mut wts = WeightsT::default();
        net.transpose_weights(&mut wts);
        let mut scratch = BackScratch::for_nets(&[&net], b);
        let mut sub = RowSubset::default();
        let mut split_seen = false;
        for n in 0..=b {
            // n rows chosen at random carry −1/B, the rest −0 (SAC's min mask)
            let mut rows: Vec<usize> = (0..b).collect();
            for i in 0..b {
                rows.swap(i, r.random_range(i..b));
            }
            rows.truncate(n);
            rows.sort_unstable();
            let mut gout = vec![-0.0f32; b];
            for &i in &rows {
                gout[i] = -1.0 / b as f32;
            }
            let first_col = inp - ncols;
            let mut full = vec![0.0; b * ncols];
            net.backward_transposed(
                &[],
                &cache,
                &gout,
                &mut scratch,
                &wts,
                None,
                Some(InputGrad {
                    first_col,
                    out: &mut full,
                }),
            );
            let mut part = vec![7.0; b * ncols];
            net.input_grad_rows(
                &cache,
                &gout,
                &rows,
                &mut scratch,
                &wts,
                &mut sub,
                InputGrad {
                    first_col,
                    out: &mut part,
                },
            );
            split_seen |= n < b && net.row_subset_exact(b, n, ncols);
            for i in 0..b * ncols {
                let row = i / ncols;
                if rows.binary_search(&row).is_ok() {
                    assert_eq!(
                        full[i].to_bits(),
                        part[i].to_bits(),
                        "{inp}→{hidden:?}, {n} of {b} rows: row {row}"
                    );
                } else {
                    assert!(full[i] == 0.0 && part[i] == 0.0, "row {row} not zero");
                }
            }
        }
        if hidden[0] >= 16 {
            assert!(split_seen, "{inp}→{hidden:?}: the subset path never ran");
        }
    }
}

/// The first layer split at the state columns (lead product, then the FMA chains
/// continued over the action columns) equals the full forward pass bit for bit where
/// `first_layer_splits` holds, and is refused where `gemm` would sum in blocks.
#[test]
fn split_first_layer_matches_the_full_forward() {
    let mut r = ChaCha8Rng::seed_from_u64(12);
    for (cols, tail, hidden, b) in [
        (132, 3, vec![256, 256, 256], 128),
        (12, 3, vec![64, 64], 64),
        (21, 3, vec![16, 16], 32),
        (3, 2, vec![4], 2),
        (500, 12, vec![32], 16),
    ] {
        let net = FusedMlp::new("q", cols + tail, &hidden, 1, &mut r).unwrap();
        assert!(net.first_layer_splits(b, cols));
        let lead_x = uniform(&mut r, b * cols);
        let tail_x = uniform(&mut r, b * tail);
        let mut x = vec![0.0; b * (cols + tail)];
        super::super::concat_rows(&mut x, &lead_x, cols, &tail_x, tail);
        let mut full = net.cache(b);
        net.forward_batch(&x, b, &mut full);
        let mut lead = vec![0.0; b * hidden[0]];
        net.first_layer_lead(&lead_x, cols, cols, b, &mut lead);
        let mut split = net.cache(b);
        net.forward_batch_from_lead(&lead, &tail_x, b, &mut split);
        for l in 0..hidden.len() + 1 {
            let (a, c) = (full.layer(l), split.layer(l));
            assert!(
                a.iter().zip(c).all(|(p, q)| p.to_bits() == q.to_bits()),
                "{cols}+{tail} → {hidden:?}, batch {b}: layer {l} differs"
            );
        }
    }
    let big = FusedMlp::new("q", 600, &[8], 1, &mut r).unwrap();
    assert!(!big.first_layer_splits(4, 590), "k > 512 must not split");
    assert!(!big.first_layer_splits(1, 300), "batch 1 must not split");
    let small = FusedMlp::new("q", 5, &[8], 1, &mut r).unwrap();
    assert!(!small.first_layer_splits(4, 2), "k ≤ 2 must not split");
}

#[test]
fn transpose_any_shape() {
    for (r, c) in [
        (1, 1),
        (8, 8),
        (13, 7),
        (16, 24),
        (9, 8),
        (8, 9),
        (33, 256),
        (256, 6),
    ] {
        let src: Vec<f32> = (0..r * c).map(|i| i as f32).collect();
        let mut dst = vec![-1.0; r * c];
        transpose(&src, r, c, &mut dst);
        for i in 0..r {
            for j in 0..c {
                assert_eq!(dst[j * r + i], src[i * c + j], "{r}×{c} at ({i}, {j})");
            }
        }
    }
}
