//! Descriptive statistics and classification metrics used by the study's reports.
//!
//! - [`Confusion`]: a confusion matrix, rows = true class, columns = declared class
//!   (DESIGN.md section 6), with [`macro_f1`] over it.
//! - [`mean_std`], [`pearson`], [`spearman`], [`ranks`]: summary statistics and the
//!   rank correlation used to compare template rankings (study, Section 4.3.3).
//! - [`confusion_mae`], [`mean_abs_error`]: the mean absolute differences between
//!   CAD-domain and image-domain results (Sections 4.3.1-4.3.2).
//!
//! Every function is deterministic and NaN-free on valid input: a statistic that is
//! undefined (zero variance, mismatched lengths, too few samples) is `None`, not NaN.

pub mod anova;
pub mod error;

pub use error::StatsError;

/// A square confusion matrix over `n` classes: rows are the true class, columns the
/// declared class, `counts[t * n + d]` the number of samples of true class `t`
/// declared `d`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Confusion {
    /// Number of classes.
    pub n: usize,
    /// Row-major counts, `n * n` of them.
    pub counts: Vec<u64>,
}

impl Confusion {
    /// An all-zero confusion matrix over `n` classes.
    pub fn new(n: usize) -> Self {
        Confusion {
            n,
            counts: vec![0; n * n],
        }
    }

    /// Counts one sample of true class `truth` declared as class `declared`.
    ///
    /// Errors (and changes nothing) if either index is not below `n`.
    pub fn add(&mut self, truth: usize, declared: usize) -> Result<(), StatsError> {
        if truth >= self.n || declared >= self.n {
            return Err(format!(
                "confusion: class ({truth}, {declared}) outside a {n}x{n} matrix",
                n = self.n
            )
            .into());
        }
        self.counts[truth * self.n + declared] += 1;
        Ok(())
    }

    /// The count of samples of true class `t` declared `d`; 0 outside the matrix.
    pub fn get(&self, t: usize, d: usize) -> u64 {
        if t >= self.n || d >= self.n {
            return 0;
        }
        self.counts.get(t * self.n + d).copied().unwrap_or(0)
    }

    /// Total number of samples counted.
    pub fn total(&self) -> u64 {
        self.counts.iter().sum()
    }

    /// Number of samples whose true class is `t`.
    pub fn row_total(&self, t: usize) -> u64 {
        (0..self.n).map(|d| self.get(t, d)).sum()
    }

    /// Number of samples declared as class `d`.
    pub fn col_total(&self, d: usize) -> u64 {
        (0..self.n).map(|t| self.get(t, d)).sum()
    }

    /// Fraction of samples on the diagonal; 0 for an empty matrix.
    pub fn accuracy(&self) -> f64 {
        let total = self.total();
        if total == 0 {
            return 0.0;
        }
        let diag: u64 = (0..self.n).map(|c| self.get(c, c)).sum();
        diag as f64 / total as f64
    }

    /// Row-major matrix with each row divided by its total (so each non-empty row sums
    /// to 1); a row with no samples stays all zeros.
    pub fn row_normalized(&self) -> Vec<f64> {
        let mut out = vec![0.0; self.n * self.n];
        for t in 0..self.n {
            let row = self.row_total(t);
            if row == 0 {
                continue;
            }
            for d in 0..self.n {
                out[t * self.n + d] = self.get(t, d) as f64 / row as f64;
            }
        }
        out
    }

    /// Adds `other`'s counts into `self` (e.g. pooling the runs of one configuration).
    ///
    /// Errors (and changes nothing) if the matrices have different sizes.
    pub fn merge(&mut self, other: &Confusion) -> Result<(), StatsError> {
        if other.n != self.n || other.counts.len() != self.counts.len() {
            return Err(format!(
                "confusion: cannot merge a {m}x{m} matrix into a {n}x{n} one",
                m = other.n,
                n = self.n
            )
            .into());
        }
        for (a, b) in self.counts.iter_mut().zip(&other.counts) {
            *a += b;
        }
        Ok(())
    }

    /// Precision, recall and F1 of each class, with its support (true samples) and
    /// the samples declared as it. Precision is `None` for a class never declared,
    /// recall `None` for a class with no true sample, F1 as [`Confusion::per_class_f1`].
    pub fn per_class(&self) -> Vec<ClassScores> {
        let f1 = self.per_class_f1();
        (0..self.n)
            .map(|c| {
                let tp = self.get(c, c) as f64;
                let (support, declared) = (self.row_total(c), self.col_total(c));
                ClassScores {
                    support,
                    declared,
                    precision: (declared > 0).then(|| tp / declared as f64),
                    recall: (support > 0).then(|| tp / support as f64),
                    f1: f1.get(c).copied().flatten(),
                }
            })
            .collect()
    }

    /// F1 score of each class, or `None` for a class that is neither a true label nor
    /// a declared one (no row and no column samples).
    ///
    /// A class that occurs only in one of them has F1 = 0 (scikit-learn's
    /// `zero_division=0`): its precision or recall is 0 or undefined.
    pub fn per_class_f1(&self) -> Vec<Option<f64>> {
        (0..self.n)
            .map(|c| {
                let tp = self.get(c, c) as f64;
                let row = self.row_total(c) as f64; // tp + fn
                let col = self.col_total(c) as f64; // tp + fp
                if row == 0.0 && col == 0.0 {
                    None
                } else {
                    // F1 = 2 tp / (2 tp + fp + fn) = 2 tp / (row + col)
                    Some(2.0 * tp / (row + col))
                }
            })
            .collect()
    }
}

/// One class's scores in a confusion matrix ([`Confusion::per_class`]).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct ClassScores {
    /// Samples whose true class it is (its row's total).
    pub support: u64,
    /// Samples declared as it (its column's total).
    pub declared: u64,
    /// tp / declared; `None` if never declared.
    pub precision: Option<f64>,
    /// tp / support; `None` if it has no true sample.
    pub recall: Option<f64>,
    /// 2 tp / (support + declared); `None` if neither true nor declared.
    pub f1: Option<f64>,
}

/// Macro-averaged F1: the unweighted mean of the per-class F1 scores.
///
/// The average is over the classes that occur as a true label or as a declared label
/// (scikit-learn's `f1_score(average="macro")` with its default labels = the union of
/// `y_true` and `y_pred`, and `zero_division=0`). A class that is neither true nor
/// declared for any sample is left out; one that is only declared (never true) counts
/// with F1 = 0. In the study every test set holds every class, so this is the mean over
/// all classes. An empty matrix gives 0.
pub fn macro_f1(confusion: &Confusion) -> f64 {
    let f1s: Vec<f64> = confusion.per_class_f1().into_iter().flatten().collect();
    if f1s.is_empty() {
        return 0.0;
    }
    f1s.iter().sum::<f64>() / f1s.len() as f64
}

/// Mean and sample standard deviation (divisor n - 1) of `xs`.
///
/// The standard deviation is 0 for fewer than two values; both are 0 for no values.
pub fn mean_std(xs: &[f64]) -> (f64, f64) {
    if xs.is_empty() {
        return (0.0, 0.0);
    }
    let n = xs.len() as f64;
    let mean = xs.iter().sum::<f64>() / n;
    if xs.len() < 2 {
        return (mean, 0.0);
    }
    let ss: f64 = xs.iter().map(|x| (x - mean) * (x - mean)).sum();
    (mean, (ss / (n - 1.0)).sqrt())
}

/// Pearson's correlation coefficient of `x` and `y`.
///
/// `None` if the lengths differ, there are fewer than two pairs, either variance is
/// zero, or a value is not finite. The result is clamped to [-1, 1].
pub fn pearson(x: &[f64], y: &[f64]) -> Option<f64> {
    if x.len() != y.len() || x.len() < 2 || x.iter().chain(y).any(|v| !v.is_finite()) {
        return None;
    }
    let n = x.len() as f64;
    let mx = x.iter().sum::<f64>() / n;
    let my = y.iter().sum::<f64>() / n;
    let (mut sxy, mut sxx, mut syy) = (0.0, 0.0, 0.0);
    for (a, b) in x.iter().zip(y) {
        let (dx, dy) = (a - mx, b - my);
        sxy += dx * dy;
        sxx += dx * dx;
        syy += dy * dy;
    }
    if sxx <= 0.0 || syy <= 0.0 {
        return None;
    }
    let r = sxy / (sxx.sqrt() * syy.sqrt());
    if r.is_finite() { Some(r.clamp(-1.0, 1.0)) } else { None }
}

/// 1-based ranks of `xs`, ties given the average of the ranks they span
/// (`[10, 20, 20, 30]` -> `[1, 2.5, 2.5, 4]`), as `scipy.stats.rankdata`.
///
/// Values are ordered by `f64::total_cmp`, so the result is deterministic for any input
/// (NaNs rank above every number).
pub fn ranks(xs: &[f64]) -> Vec<f64> {
    let mut order: Vec<usize> = (0..xs.len()).collect();
    // Stable sort: equal values keep index order, which does not matter for the average.
    order.sort_by(|&a, &b| xs[a].total_cmp(&xs[b]));
    let mut out = vec![0.0; xs.len()];
    let mut i = 0;
    while i < order.len() {
        let mut j = i + 1;
        while j < order.len() && xs[order[j]].total_cmp(&xs[order[i]]).is_eq() {
            j += 1;
        }
        // Positions i..j (0-based) hold ranks i+1..=j; their mean is (i + 1 + j) / 2.
        let avg = (i + 1 + j) as f64 / 2.0;
        for &k in &order[i..j] {
            out[k] = avg;
        }
        i = j;
    }
    out
}

/// Spearman's rank correlation: Pearson's correlation of the average ranks.
///
/// `None` under the same conditions as [`pearson`] (including all-tied input).
pub fn spearman(x: &[f64], y: &[f64]) -> Option<f64> {
    if x.len() != y.len() || x.iter().chain(y).any(|v| !v.is_finite()) {
        return None;
    }
    pearson(&ranks(x), &ranks(y))
}

/// Mean absolute difference between `a` and `b`, element by element.
///
/// `None` if the lengths differ or both are empty.
pub fn mean_abs_error(a: &[f64], b: &[f64]) -> Option<f64> {
    if a.len() != b.len() || a.is_empty() {
        return None;
    }
    Some(a.iter().zip(b).map(|(x, y)| (x - y).abs()).sum::<f64>() / a.len() as f64)
}

/// Mean absolute difference of the row-normalised confusion matrices `a` and `b`, over
/// all `n * n` cells (the confusion error of Section 4.3.2).
///
/// Errors if the matrices differ in size or have no cells.
pub fn confusion_mae(a: &Confusion, b: &Confusion) -> Result<f64, StatsError> {
    if a.n != b.n {
        return Err(format!("confusion_mae: {}x{} vs {}x{}", a.n, a.n, b.n, b.n).into());
    }
    mean_abs_error(&a.row_normalized(), &b.row_normalized()).ok_or_else(|| "confusion_mae: empty matrices".into())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn close(a: f64, b: f64, tol: f64) -> bool {
        (a - b).abs() <= tol
    }

    fn confusion_from(n: usize, pairs: &[(usize, usize)]) -> Confusion {
        let mut c = Confusion::new(n);
        for &(t, d) in pairs {
            c.add(t, d).unwrap();
        }
        c
    }

    #[test]
    fn confusion_counts_and_errors() {
        let mut c = Confusion::new(3);
        c.add(0, 0).unwrap();
        c.add(0, 2).unwrap();
        c.add(2, 2).unwrap();
        assert!(c.add(3, 0).is_err());
        assert!(c.add(0, 3).is_err());
        assert_eq!(c.total(), 3);
        assert_eq!(c.get(0, 2), 1);
        assert_eq!(c.get(2, 0), 0);
        assert_eq!(c.get(9, 9), 0);
        assert_eq!(c.counts, vec![1, 0, 1, 0, 0, 0, 0, 0, 1]);
        assert_eq!(c.row_normalized(), vec![0.5, 0.0, 0.5, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0]);
        let other = c.clone();
        c.merge(&other).unwrap();
        assert_eq!(c.get(0, 0), 2);
        assert_eq!(c.total(), 6);
        assert!(c.merge(&Confusion::new(2)).is_err());
        assert_eq!(c.total(), 6);
        assert!(close(c.accuracy(), 4.0 / 6.0, 1e-15));
    }

    #[test]
    fn macro_f1_matches_sklearn() {
        // y_true = [0,0,0,1,1,2], y_pred = [0,1,0,1,2,2]
        // sklearn f1_score(average="macro"): class0 P=1 R=2/3 F=0.8; class1 P=.5 R=.5 F=.5;
        // class2 P=.5 R=1 F=2/3 -> mean 0.655555...
        let c = confusion_from(3, &[(0, 0), (0, 1), (0, 0), (1, 1), (1, 2), (2, 2)]);
        assert!(close(macro_f1(&c), (0.8 + 0.5 + 2.0 / 3.0) / 3.0, 1e-12));
        // Perfect classification.
        let p = confusion_from(2, &[(0, 0), (1, 1), (1, 1)]);
        assert!(close(macro_f1(&p), 1.0, 1e-15));
        // Class 2 absent from truth and predictions: excluded, not counted as 0.
        let absent = confusion_from(3, &[(0, 0), (1, 1)]);
        assert!(close(macro_f1(&absent), 1.0, 1e-15));
        // Class 1 only declared (never true): F1 = 0 and counted.
        // y_true=[0,0], y_pred=[0,1]: class0 P=1 R=.5 F=2/3, class1 F=0 -> 1/3.
        let declared_only = confusion_from(2, &[(0, 0), (0, 1)]);
        assert!(close(macro_f1(&declared_only), 1.0 / 3.0, 1e-12));
        assert_eq!(macro_f1(&Confusion::new(4)), 0.0);
        assert_eq!(macro_f1(&Confusion::new(0)), 0.0);
    }

    #[test]
    fn per_class_precision_recall_f1_by_hand() {
        // Rows true, columns declared:
        //        a  b  c
        //   a [  5  1  0 ]   support 6
        //   b [  2  3  1 ]   support 6
        //   c [  0  0  0 ]   support 0, declared 1
        let mut c = Confusion::new(3);
        for (t, d, k) in [(0, 0, 5), (0, 1, 1), (1, 0, 2), (1, 1, 3), (1, 2, 1)] {
            for _ in 0..k {
                c.add(t, d).unwrap();
            }
        }
        let s = c.per_class();
        // a: P = 5/7, R = 5/6, F1 = 10/13.
        assert_eq!((s[0].support, s[0].declared), (6, 7));
        assert!(close(s[0].precision.unwrap(), 5.0 / 7.0, 1e-15));
        assert!(close(s[0].recall.unwrap(), 5.0 / 6.0, 1e-15));
        assert!(close(s[0].f1.unwrap(), 10.0 / 13.0, 1e-15));
        // F1 is the harmonic mean of P and R.
        let (p, r) = (s[0].precision.unwrap(), s[0].recall.unwrap());
        assert!(close(s[0].f1.unwrap(), 2.0 * p * r / (p + r), 1e-15));
        // b: P = 3/4, R = 1/2, F1 = 3/5.
        assert!(close(s[1].precision.unwrap(), 0.75, 1e-15));
        assert!(close(s[1].recall.unwrap(), 0.5, 1e-15));
        assert!(close(s[1].f1.unwrap(), 0.6, 1e-15));
        // c: declared once, never true: P = 0, R undefined, F1 = 0.
        assert_eq!((s[2].precision, s[2].recall, s[2].f1), (Some(0.0), None, Some(0.0)));
        // Macro F1 is their mean.
        assert!(close(macro_f1(&c), (10.0 / 13.0 + 0.6 + 0.0) / 3.0, 1e-15));
        // A class neither true nor declared has nothing defined.
        let e = Confusion::new(1).per_class();
        assert_eq!((e[0].precision, e[0].recall, e[0].f1), (None, None, None));
    }

    #[test]
    fn mean_std_sample() {
        let (m, s) = mean_std(&[2.0, 4.0, 4.0, 4.0, 5.0, 5.0, 7.0, 9.0]);
        assert!(close(m, 5.0, 1e-15));
        // population sd is 2; sample sd = sqrt(32/7)
        assert!(close(s, (32.0f64 / 7.0).sqrt(), 1e-12));
        assert_eq!(mean_std(&[3.5]), (3.5, 0.0));
        assert_eq!(mean_std(&[]), (0.0, 0.0));
    }

    #[test]
    fn pearson_known_and_degenerate() {
        let x = [1.0, 2.0, 3.0, 4.0, 5.0];
        let y = [2.0, 4.0, 5.0, 4.0, 5.0];
        // r = 6 / sqrt(10 * 6) = 0.7745966692
        assert!(close(pearson(&x, &y).unwrap(), 6.0 / 60.0f64.sqrt(), 1e-12));
        assert!(close(pearson(&x, &x).unwrap(), 1.0, 1e-15));
        let neg: Vec<f64> = x.iter().map(|v| -3.0 * v + 1.0).collect();
        assert!(close(pearson(&x, &neg).unwrap(), -1.0, 1e-15));
        assert_eq!(pearson(&x, &[1.0; 5]), None);
        assert_eq!(pearson(&x, &y[..4]), None);
        assert_eq!(pearson(&[1.0], &[2.0]), None);
        assert_eq!(pearson(&[1.0, f64::NAN], &[2.0, 3.0]), None);
    }

    #[test]
    fn ranks_average_ties() {
        assert_eq!(ranks(&[10.0, 20.0, 20.0, 30.0]), vec![1.0, 2.5, 2.5, 4.0]);
        assert_eq!(ranks(&[3.0, 1.0, 2.0]), vec![3.0, 1.0, 2.0]);
        assert_eq!(ranks(&[5.0, 5.0, 5.0]), vec![2.0, 2.0, 2.0]);
        assert_eq!(ranks(&[]), Vec::<f64>::new());
        assert_eq!(ranks(&[0.0, -1.0, 0.0, -1.0, 7.0]), vec![3.5, 1.5, 3.5, 1.5, 5.0]);
    }

    #[test]
    fn spearman_known_values() {
        // Monotone but non-linear: rho = 1 while Pearson < 1.
        let x = [1.0, 2.0, 3.0, 4.0, 5.0];
        let y: Vec<f64> = x.iter().map(|v: &f64| v.powi(3)).collect();
        assert!(close(spearman(&x, &y).unwrap(), 1.0, 1e-15));
        assert!(pearson(&x, &y).unwrap() < 0.99);
        // scipy.stats.spearmanr([1,2,3,4,5],[5,6,7,8,7]) = 0.8207826816681233 (ties averaged).
        let r = spearman(&x, &[5.0, 6.0, 7.0, 8.0, 7.0]).unwrap();
        assert!(close(r, 0.820_782_681_668_123_3, 1e-12), "{r}");
        // No ties, classic formula 1 - 6 sum d^2 / (n (n^2 - 1)): d = [0,-2,1,1,0] -> 1 - 36/120 = 0.7
        let r2 = spearman(&x, &[1.0, 4.0, 2.0, 3.0, 5.0]).unwrap();
        assert!(close(r2, 0.7, 1e-12), "{r2}");
        assert_eq!(spearman(&x, &[2.0; 5]), None);
    }

    #[test]
    fn mae_and_confusion_mae() {
        assert_eq!(mean_abs_error(&[1.0, 2.0, 3.0], &[1.5, 2.0, 1.0]), Some(2.5 / 3.0));
        assert_eq!(mean_abs_error(&[1.0], &[1.0, 2.0]), None);
        assert_eq!(mean_abs_error(&[], &[]), None);
        let a = confusion_from(2, &[(0, 0), (0, 0), (1, 1), (1, 0)]); // [[1,0],[.5,.5]]
        let b = confusion_from(2, &[(0, 0), (0, 1), (1, 1)]); // [[.5,.5],[0,1]]
        // |1-.5| + |0-.5| + |.5-0| + |.5-1| = 2 over 4 cells
        assert!(close(confusion_mae(&a, &b).unwrap(), 0.5, 1e-15));
        assert_eq!(confusion_mae(&a, &a).unwrap(), 0.0);
        assert!(confusion_mae(&a, &Confusion::new(3)).is_err());
        assert!(confusion_mae(&Confusion::new(0), &Confusion::new(0)).is_err());
    }
}
