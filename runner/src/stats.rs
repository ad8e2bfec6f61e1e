//! Descriptive statistics for the tables.

/// Arithmetic mean; NaN for no values.
pub fn mean(xs: &[f64]) -> f64 {
    if xs.is_empty() {
        return f64::NAN;
    }
    xs.iter().sum::<f64>() / xs.len() as f64
}

/// Sample standard deviation (n − 1 in the denominator); 0 for a single value, NaN for none.
pub fn std_dev(xs: &[f64]) -> f64 {
    match xs.len() {
        0 => f64::NAN,
        1 => 0.0,
        n => {
            let m = mean(xs);
            (xs.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (n - 1) as f64).sqrt()
        }
    }
}

/// The q-quantile with linear interpolation between order statistics (numpy's default).
pub fn quantile(xs: &[f64], q: f64) -> f64 {
    if xs.is_empty() {
        return f64::NAN;
    }
    let mut v = xs.to_vec();
    v.sort_by(|a, b| a.total_cmp(b));
    let pos = q.clamp(0.0, 1.0) * (v.len() - 1) as f64;
    let (lo, hi) = (pos.floor() as usize, pos.ceil() as usize);
    v[lo] + (v[hi] - v[lo]) * (pos - lo as f64)
}

pub fn median(xs: &[f64]) -> f64 {
    quantile(xs, 0.5)
}

/// Which distribution a Mann–Whitney p-value comes from.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum PMethod {
    /// The exact distribution of U (no ties, small samples).
    Exact,
    /// The normal approximation with tie and continuity corrections.
    Normal,
}

impl PMethod {
    pub fn name(self) -> &'static str {
        match self {
            PMethod::Exact => "exact",
            PMethod::Normal => "normal",
        }
    }
}

/// The Mann–Whitney U test of two independent samples.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MannWhitney {
    /// U of the first sample: how often one of its values exceeds one of the second's (ties ½).
    pub u: f64,
    /// Two-sided p-value.
    pub p: f64,
    pub method: PMethod,
}

/// Samples up to this many pairs without ties get the exact p-value.
const EXACT_MAX_PAIRS: usize = 2500;

/// How much lower `mean` is than `baseline`, in % of the baseline (the reduction every
/// comparison reports; negative when `mean` is higher).
pub fn reduction_pct(mean: f64, baseline: f64) -> f64 {
    100.0 * (baseline - mean) / baseline
}

/// The rank sum of `a` over the pooled sample of `a` and `b` (average ranks for ties) and the
/// tie correction Σ (t³ − t) over the tie groups.
fn rank_sum_and_ties(a: &[f64], b: &[f64]) -> (f64, f64) {
    let pooled: Vec<f64> = a.iter().chain(b).copied().collect();
    let ranks = average_ranks(&pooled);
    let rank_sum_a: f64 = ranks[..a.len()].iter().sum();
    let mut sorted = pooled;
    sorted.sort_by(f64::total_cmp);
    let tie_term: f64 = sorted
        .chunk_by(|x, y| x == y)
        .map(|g| {
            let t = g.len() as f64;
            t * t * t - t
        })
        .sum();
    (rank_sum_a, tie_term)
}

/// Two-sided Mann–Whitney U test; `None` when a sample is empty.
pub fn mann_whitney(a: &[f64], b: &[f64]) -> Option<MannWhitney> {
    let (n1, n2) = (a.len(), b.len());
    if n1 == 0 || n2 == 0 {
        return None;
    }
    let (rank_sum_a, tie_term) = rank_sum_and_ties(a, b);
    let (f1, f2) = (n1 as f64, n2 as f64);
    let u = rank_sum_a - f1 * (f1 + 1.0) / 2.0;
    let u_small = u.min(f1 * f2 - u);
    if tie_term == 0.0 && n1 * n2 <= EXACT_MAX_PAIRS {
        let p = (2.0 * exact_cdf(n1, n2, u_small.round() as usize)).min(1.0);
        return Some(MannWhitney {
            u,
            p,
            method: PMethod::Exact,
        });
    }
    let nf = f1 + f2;
    let variance = f1 * f2 / 12.0 * ((nf + 1.0) - tie_term / (nf * (nf - 1.0)));
    let p = if variance <= 0.0 {
        1.0 // every value equal: no evidence either way
    } else {
        let z = ((f1 * f2 / 2.0 - u_small) - 0.5).max(0.0) / variance.sqrt();
        (2.0 * normal_upper_tail(z)).min(1.0)
    };
    Some(MannWhitney {
        u,
        p,
        method: PMethod::Normal,
    })
}

/// P(U ≤ k) for samples of sizes m and n without ties: the share of the C(m+n, m) orderings
/// with at most k inversions, counted by the recurrence f(m, n) = f(m−1, n) shifted by n
/// plus f(m, n−1).
fn exact_cdf(m: usize, n: usize, k: usize) -> f64 {
    let max_u = m * n;
    // counts[j][u]: orderings of m' = current row's first sample size and j of the second.
    let mut prev: Vec<Vec<f64>> = (0..=n).map(|_| vec![0.0; max_u + 1]).collect();
    for row in prev.iter_mut() {
        row[0] = 1.0; // m' = 0: one ordering, U = 0
    }
    for _ in 1..=m {
        let mut cur: Vec<Vec<f64>> = (0..=n).map(|_| vec![0.0; max_u + 1]).collect();
        cur[0][0] = 1.0;
        for j in 1..=n {
            for u in 0..=max_u {
                let from_first = if u >= j { prev[j][u - j] } else { 0.0 };
                cur[j][u] = from_first + cur[j - 1][u];
            }
        }
        prev = cur;
    }
    let counts = &prev[n];
    let total: f64 = counts.iter().sum();
    counts[..=k.min(max_u)].iter().sum::<f64>() / total
}

/// 1 − Φ(z) for the standard normal, by the complementary error function.
fn normal_upper_tail(z: f64) -> f64 {
    0.5 * erfc(z / std::f64::consts::SQRT_2)
}

/// Complementary error function (Numerical Recipes' Chebyshev fit, relative error < 1.2e-7).
fn erfc(x: f64) -> f64 {
    let z = x.abs();
    let t = 1.0 / (1.0 + 0.5 * z);
    let poly = -z * z - 1.265_512_23
        + t * (1.000_023_68
            + t * (0.374_091_96
                + t * (0.096_784_18
                    + t * (-0.186_288_06
                        + t * (0.278_868_07
                            + t * (-1.135_203_98
                                + t * (1.488_515_87 + t * (-0.822_152_23 + t * 0.170_872_77))))))));
    let r = t * poly.exp();
    if x >= 0.0 {
        r
    } else {
        2.0 - r
    }
}

/// Percentile bootstrap confidence interval of mean(a) − mean(b): both samples resampled with
/// replacement `resamples` times from a seeded generator. `None` when a sample has fewer
/// than two values.
pub fn bootstrap_mean_difference(
    a: &[f64],
    b: &[f64],
    resamples: u32,
    level: f64,
    seed: u64,
) -> Option<(f64, f64)> {
    // one stratum: the same draws, in the same order, as the stratified bootstrap's
    bootstrap_stratified_difference(&[(a, b)], resamples, level, seed)
}

/// Van Elteren's stratified rank-sum test: two-sided p of "within every stratum, `a` and `b`
/// come from one distribution". Each stratum is ranked on its own (so a stratum where every
/// value is higher — one seed's mannequins — cannot fake a difference) and weighted
/// 1/(N + 1), N its size. Exact (every arrangement of each stratum's ranks counted) when
/// there are at most [`EXACT_MAX_ARRANGEMENTS`] — a few trials per seed, where the normal
/// approximation claims far too much (4 seeds of one trial each, all one way: 0.046 against
/// the exact 0.125) — else the normal approximation, ties corrected. Strata with an empty
/// sample are left out; `None` when none is left.
pub fn van_elteren(strata: &[(&[f64], &[f64])]) -> Option<f64> {
    let used: Vec<(&[f64], &[f64])> = strata
        .iter()
        .filter(|(a, b)| !a.is_empty() && !b.is_empty())
        .copied()
        .collect();
    if used.is_empty() {
        return None;
    }
    let arrangements = used.iter().try_fold(1u64, |acc, (a, b)| {
        acc.checked_mul(binomial(a.len() + b.len(), a.len())?)
            .filter(|&n| n <= EXACT_MAX_ARRANGEMENTS)
    });
    Some(match arrangements {
        Some(_) => van_elteren_exact(&used),
        None => van_elteren_normal(&used),
    })
}

/// Up to this many joint arrangements of the strata's ranks, [`van_elteren`] counts them all.
pub const EXACT_MAX_ARRANGEMENTS: u64 = 100_000;

/// C(n, k), `None` past u64.
fn binomial(n: usize, k: usize) -> Option<u64> {
    let k = k.min(n - k) as u64;
    (0..k).try_fold(1u64, |acc, i| {
        Some(acc.checked_mul(n as u64 - i)? / (i + 1))
    })
}

/// Each stratum's weight 1/(N + 1), its pooled ranks (ties averaged) and `a`'s rank sum.
fn weighted_ranks(a: &[f64], b: &[f64]) -> (f64, Vec<f64>, f64) {
    let pooled: Vec<f64> = a.iter().chain(b).copied().collect();
    let ranks = average_ranks(&pooled);
    let sum = ranks[..a.len()].iter().sum();
    (1.0 / (pooled.len() as f64 + 1.0), ranks, sum)
}

/// The exact two-sided p: the share of the equally likely assignments of each stratum's
/// ranks to `a` (C(N, n₁) per stratum, independent across strata) whose weighted, centred
/// statistic is at least as far from 0 as the observed one.
fn van_elteren_exact(strata: &[(&[f64], &[f64])]) -> f64 {
    let mut totals = vec![0.0f64];
    let mut observed = 0.0;
    for (a, b) in strata {
        let (w, ranks, sum) = weighted_ranks(a, b);
        let centre = a.len() as f64 * (ranks.len() as f64 + 1.0) / 2.0;
        observed += w * (sum - centre);
        let mut sums = Vec::new();
        subset_sums(&ranks, a.len(), 0.0, &mut sums);
        totals = totals
            .iter()
            .flat_map(|t| sums.iter().map(move |s| t + w * (s - centre)))
            .collect();
    }
    // the observed value is one of the totals: allow for the sums' rounding
    let at_least = observed.abs() - 1e-9 * (1.0 + observed.abs());
    totals.iter().filter(|t| t.abs() >= at_least).count() as f64 / totals.len() as f64
}

/// The sum of every `k`-subset of `values` (with its multiplicity), appended to `out`.
fn subset_sums(values: &[f64], k: usize, partial: f64, out: &mut Vec<f64>) {
    match (k, values.split_first()) {
        (0, _) => out.push(partial),
        (_, None) => {}
        (_, Some((first, rest))) => {
            if rest.len() >= k {
                subset_sums(rest, k, partial, out);
            }
            subset_sums(rest, k - 1, partial + first, out);
        }
    }
}

/// The normal approximation of [`van_elteren`], ties corrected.
fn van_elteren_normal(strata: &[(&[f64], &[f64])]) -> f64 {
    let (mut t, mut v) = (0.0, 0.0);
    for (a, b) in strata {
        let (n1, n2) = (a.len() as f64, b.len() as f64);
        let n = n1 + n2;
        let (w_a, ties) = rank_sum_and_ties(a, b);
        let tie_share = if n > 1.0 { ties / (n * (n - 1.0)) } else { 0.0 };
        let var = n1 * n2 / 12.0 * ((n + 1.0) - tie_share);
        let w = 1.0 / (n + 1.0);
        t += w * (w_a - n1 * (n + 1.0) / 2.0);
        v += w * w * var;
    }
    if v <= 0.0 {
        return 1.0;
    }
    (2.0 * normal_upper_tail(t.abs() / v.sqrt())).min(1.0)
}

/// Percentile bootstrap CI of mean(all a) − mean(all b) over strata: every resample draws each
/// stratum's samples within that stratum, so the strata keep their sizes. `None` when a
/// stratum has fewer than two values on a side: its resamples would all be that one value,
/// and an interval of zero width is no confidence interval.
pub fn bootstrap_stratified_difference(
    strata: &[(&[f64], &[f64])],
    resamples: u32,
    level: f64,
    seed: u64,
) -> Option<(f64, f64)> {
    use rand::{Rng, SeedableRng};
    let (na, nb): (usize, usize) = strata
        .iter()
        .fold((0, 0), |(x, y), (a, b)| (x + a.len(), y + b.len()));
    let thin = strata.iter().any(|(a, b)| a.len() < 2 || b.len() < 2);
    if na == 0 || nb == 0 || resamples == 0 || thin {
        return None;
    }
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let draw_sum = |xs: &[f64], rng: &mut rand_chacha::ChaCha8Rng| -> f64 {
        (0..xs.len())
            .map(|_| xs[rng.gen_range(0..xs.len())])
            .sum::<f64>()
    };
    let diffs: Vec<f64> = (0..resamples)
        .map(|_| {
            let (mut sa, mut sb) = (0.0, 0.0);
            for (a, b) in strata {
                sa += draw_sum(a, &mut rng);
                sb += draw_sum(b, &mut rng);
            }
            sa / na as f64 - sb / nb as f64
        })
        .collect();
    let tail = (1.0 - level) / 2.0;
    Some((quantile(&diffs, tail), quantile(&diffs, 1.0 - tail)))
}

/// Ranks 1..=n of `xs`, ties sharing their average rank.
fn average_ranks(xs: &[f64]) -> Vec<f64> {
    let mut order: Vec<usize> = (0..xs.len()).collect();
    order.sort_by(|&a, &b| xs[a].total_cmp(&xs[b]));
    let mut ranks = vec![0.0; xs.len()];
    let mut i = 0;
    while i < order.len() {
        let mut j = i + 1;
        while j < order.len() && xs[order[j]] == xs[order[i]] {
            j += 1;
        }
        for &k in &order[i..j] {
            ranks[k] = (i + j + 1) as f64 / 2.0;
        }
        i = j;
    }
    ranks
}

/// Spearman's rank correlation of paired samples (Pearson's on average ranks); `None` with
/// fewer than 3 pairs, unequal lengths, or a sample without spread.
pub fn spearman(a: &[f64], b: &[f64]) -> Option<f64> {
    if a.len() != b.len() {
        return None;
    }
    pearson(&average_ranks(a), &average_ranks(b))
}

/// Pearson's correlation of paired samples; `None` with fewer than 3 pairs, unequal lengths,
/// or a sample without spread.
pub fn pearson(a: &[f64], b: &[f64]) -> Option<f64> {
    if a.len() != b.len() || a.len() < 3 {
        return None;
    }
    let (ma, mb) = (mean(a), mean(b));
    let (mut ab, mut aa, mut bb) = (0.0, 0.0, 0.0);
    for (x, y) in a.iter().zip(b) {
        ab += (x - ma) * (y - mb);
        aa += (x - ma) * (x - ma);
        bb += (y - mb) * (y - mb);
    }
    (aa > 0.0 && bb > 0.0).then(|| ab / (aa * bb).sqrt())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn van_elteren_ranks_within_strata() {
        // one stratum, approximated: the rank-sum z without continuity correction,
        // (6 − 10.5) / √5.25; counted exactly: 2 of the C(6, 3) = 20 arrangements are as far out
        let normal = van_elteren_normal(&[(&[1.0, 2.0, 3.0], &[4.0, 5.0, 6.0])]);
        assert!((normal - 0.049_535).abs() < 1e-4, "{normal}");
        let p = van_elteren(&[(&[1.0, 2.0, 3.0], &[4.0, 5.0, 6.0])]).unwrap();
        assert!((p - 0.1).abs() < 1e-12, "{p}");
        // four strata of one trial each, all one way: 2 of 2⁴ (the approximation says 0.046)
        let one_each: Vec<(&[f64], &[f64])> = vec![(&[1.0], &[2.0]); 4];
        assert!((van_elteren(&one_each).unwrap() - 0.125).abs() < 1e-12);
        assert!(van_elteren_normal(&one_each) < 0.05);
        // with ties: 1.0 vs {1.0, 2.0} has the ranks 1.5, 1.5, 3 → sums 1.5, 1.5, 3 about 2:
        // |−0.5| is reached by all three arrangements
        assert!((van_elteren(&[(&[1.0], &[1.0, 2.0])]).unwrap() - 1.0).abs() < 1e-12);
        // many arrangements: the approximation
        let big_a: Vec<f64> = (0..12).map(f64::from).collect();
        let big_b: Vec<f64> = (0..12).map(|i| f64::from(i) + 0.5).collect();
        let big: Vec<(&[f64], &[f64])> = vec![(&big_a, &big_b)];
        assert_eq!(van_elteren(&big), Some(van_elteren_normal(&big)));
        // shifting a whole stratum changes nothing
        let a2: Vec<f64> = [1.5, 2.5, 7.0].iter().map(|v| v + 100.0).collect();
        let b2: Vec<f64> = [3.0, 4.0, 8.0].iter().map(|v| v + 100.0).collect();
        let shifted = van_elteren(&[(&[1.0, 2.0, 3.0], &[4.0, 5.0, 6.0]), (&a2, &b2)]).unwrap();
        let plain = van_elteren(&[
            (&[1.0, 2.0, 3.0], &[4.0, 5.0, 6.0]),
            (&[1.5, 2.5, 7.0], &[3.0, 4.0, 8.0]),
        ])
        .unwrap();
        assert!((shifted - plain).abs() < 1e-12);
        // no difference inside either stratum, but `a` has most trials of the high one:
        // pooled ranks call it a difference, stratified ranks do not
        // (12 trials of a stratum spread evenly over [base, base + 3), every 4th taken for the
        // smaller group)
        let spread = |base: f64, every: usize, offset: usize| -> Vec<f64> {
            (0..12)
                .filter(|i| i % every == offset)
                .map(|i| base + 0.25 * i as f64)
                .collect()
        };
        let (lo_a, lo_b) = (spread(0.0, 4, 1), spread(0.01, 1, 0));
        let (hi_a, hi_b) = (spread(10.0, 1, 0), spread(10.01, 4, 2));
        let strat = van_elteren(&[(&lo_a, &lo_b), (&hi_a, &hi_b)]).unwrap();
        let pooled_a: Vec<f64> = lo_a.iter().chain(&hi_a).copied().collect();
        let pooled_b: Vec<f64> = lo_b.iter().chain(&hi_b).copied().collect();
        let pooled = mann_whitney(&pooled_a, &pooled_b).unwrap().p;
        assert!(
            strat > 0.3 && pooled < 0.05,
            "stratified {strat}, pooled {pooled}"
        );
        assert_eq!(van_elteren(&[(&[], &[1.0])]), None);
    }

    #[test]
    fn stratified_bootstrap_brackets_the_difference() {
        let a = [1.0, 1.2, 0.9, 1.1, 1.05];
        let b = [2.0, 2.1, 1.9, 2.2, 2.05];
        let (lo, hi) =
            bootstrap_stratified_difference(&[(&a, &b), (&a, &b)], 2000, 0.95, 7).unwrap();
        assert!(lo < -1.0 && hi > -1.1 && lo < hi, "[{lo}, {hi}]");
    }

    #[test]
    fn spearman_by_hand() {
        // monotone but not linear: 1; reversed: −1
        let a = [1.0, 2.0, 3.0, 4.0, 5.0];
        assert!((spearman(&a, &[1.0, 4.0, 9.0, 16.0, 100.0]).unwrap() - 1.0).abs() < 1e-12);
        assert!((spearman(&a, &[5.0, 4.0, 3.0, 2.0, 1.0]).unwrap() + 1.0).abs() < 1e-12);
        // d = (0, 0, 1, −1, 0): 1 − 6·2 / (5·24) = 0.9
        let r = spearman(&a, &[1.0, 2.0, 4.0, 3.0, 5.0]).unwrap();
        assert!((r - 0.9).abs() < 1e-12, "{r}");
        // ties share their rank: Pearson on (1, 2.5, 2.5, 4) and (1, 2, 3, 4)
        let r = spearman(&[1.0, 2.0, 2.0, 3.0], &[1.0, 2.0, 3.0, 4.0]).unwrap();
        assert!((r - 0.948_683_298_050_513_8).abs() < 1e-12, "{r}");
        assert_eq!(spearman(&a[..2], &a[..2]), None);
        assert_eq!(spearman(&[1.0, 1.0, 1.0], &[1.0, 2.0, 3.0]), None);
    }

    #[test]
    fn known_values() {
        let xs = [2.0, 4.0, 4.0, 4.0, 5.0, 5.0, 7.0, 9.0];
        assert_eq!(mean(&xs), 5.0);
        assert!((std_dev(&xs) - 2.138_089_935_299_395).abs() < 1e-12);
        assert_eq!(median(&xs), 4.5);
        assert_eq!(quantile(&[1.0, 2.0, 3.0, 4.0], 0.25), 1.75);
        assert!(mean(&[]).is_nan());
    }
    #[test]
    fn mann_whitney_by_hand() {
        // [1,2,3] vs [4,5,6]: no value of the first exceeds one of the second, U = 0; of the
        // C(6,3) = 20 orderings only this one and its mirror are as extreme: p = 2/20.
        let r = mann_whitney(&[1.0, 2.0, 3.0], &[4.0, 5.0, 6.0]).unwrap();
        assert_eq!(r.u, 0.0);
        assert!((r.p - 0.1).abs() < 1e-12, "{r:?}");
        assert_eq!(r.method, PMethod::Exact);
        let r = mann_whitney(&[4.0, 5.0, 6.0], &[1.0, 2.0, 3.0]).unwrap();
        assert_eq!(r.u, 9.0);
        assert!((r.p - 0.1).abs() < 1e-12);
    }

    #[test]
    fn mann_whitney_matches_reference_values() {
        // Reference values: scipy.stats.mannwhitneyu, two-sided.
        let a = [0.61, 0.72, 0.58, 0.69, 0.75, 0.66, 0.70, 0.64];
        let b = [0.80, 0.71, 0.92, 0.77, 0.695, 0.85, 0.74, 0.88, 0.79];
        let r = mann_whitney(&a, &b).unwrap();
        assert_eq!((r.u, r.method), (6.0, PMethod::Exact));
        assert!((r.p - 0.002_468_120_115_178_938).abs() < 1e-12, "{r:?}");
        // With ties: normal approximation, tie-corrected variance, continuity correction.
        let c = [1.0, 2.0, 2.0, 3.0, 4.0, 4.0, 5.0];
        let d = [3.0, 4.0, 5.0, 5.0, 6.0, 6.0, 7.0, 8.0];
        let r = mann_whitney(&c, &d).unwrap();
        assert_eq!((r.u, r.method), (6.5, PMethod::Normal));
        assert!((r.p - 0.014_107_907_274_540_636).abs() < 1e-6, "{r:?}");
        // All equal: no evidence.
        assert_eq!(mann_whitney(&[1.0, 1.0], &[1.0, 1.0]).unwrap().p, 1.0);
        assert!(mann_whitney(&[], &[1.0]).is_none());
    }

    #[test]
    fn bootstrap_interval_covers_the_difference_and_is_reproducible() {
        let a: Vec<f64> = (0..20).map(|i| 1.0 + 0.01 * i as f64).collect();
        let b: Vec<f64> = (0..20).map(|i| 0.5 + 0.01 * i as f64).collect();
        let (lo, hi) = bootstrap_mean_difference(&a, &b, 4000, 0.95, 7).unwrap();
        assert!(lo < 0.5 && 0.5 < hi && hi - lo < 0.1, "{lo} {hi}");
        assert_eq!(
            bootstrap_mean_difference(&a, &b, 4000, 0.95, 7),
            Some((lo, hi))
        );
        // Constant samples: the interval collapses onto the difference.
        let (lo, hi) = bootstrap_mean_difference(&[2.0; 5], &[1.5; 5], 100, 0.95, 1).unwrap();
        assert_eq!((lo, hi), (0.5, 0.5));
    }
}
