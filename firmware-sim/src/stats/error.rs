//! The statistics' error type.

/// Why a statistic could not be computed: mismatched sizes, indices outside a
/// matrix, or a degenerate ANOVA design (the message says which).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct StatsError(String);

impl std::fmt::Display for StatsError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for StatsError {}

impl From<String> for StatsError {
    fn from(m: String) -> Self {
        StatsError(m)
    }
}

impl From<&str> for StatsError {
    fn from(m: &str) -> Self {
        StatsError(m.to_string())
    }
}
