//! Trained templates in f64 and the configuration they were trained with: what
//! [`crate::train`] produces, [`crate::pack_write`] rounds into a pack and
//! [`mod@crate::reference`] classifies with. It depends on no other module of this
//! crate, so the trainer can use the reference's float front end without the
//! reference depending on the trainer.

/// What the templates are for.
#[derive(Clone, Debug, PartialEq)]
pub struct TrainConfig {
    /// Image rows.
    pub rows: usize,
    /// Image columns.
    pub cols: usize,
    /// Quantization levels nQ, 2..=16.
    pub n_levels: u8,
    /// Quantization floor tau, dB below the image maximum.
    pub tau_db: f64,
    /// Pose-bin size in degrees (integer millidegrees after rounding).
    pub bin_deg: f64,
    /// MPM hedge v.
    pub hedge: f64,
    /// Class names in class-index order.
    pub class_names: Vec<String>,
}

impl TrainConfig {
    /// Bin size in millidegrees.
    pub fn bin_mdeg(&self) -> u32 {
        (self.bin_deg * 1000.0).round().clamp(0.0, 360_000.0) as u32
    }
    /// Number of pose bins, `ceil(360 / bin)`.
    pub fn n_bins(&self) -> usize {
        atr_core::pose::bin_count(self.bin_mdeg()) as usize
    }
    /// Pixels per image.
    pub fn pixels(&self) -> usize {
        self.rows * self.cols
    }
}

/// Trained templates in f64: what a pack is rounded from, and what the float
/// reference classifies with.
#[derive(Clone, Debug, PartialEq)]
pub struct Templates {
    /// The configuration they were trained with.
    pub cfg: TrainConfig,
    /// Number of pose bins.
    pub n_bins: usize,
    /// Training images per `[bin][class]`.
    pub n_images: Vec<u32>,
    /// QMSE means `[bin][class][pixel]`, levels in `[1, nQ]`.
    pub qmse: Vec<f64>,
    /// MPM penalties `[bin][class][pixel][level-1]`.
    pub mpm: Vec<f64>,
}

impl Templates {
    /// The QMSE means of `(bin, class)`.
    pub fn qmse_template(&self, bin: usize, class: usize) -> &[f64] {
        let px = self.cfg.pixels();
        let t = bin * self.cfg.class_names.len() + class;
        &self.qmse[t * px..(t + 1) * px]
    }
    /// The MPM penalties of `(bin, class)`, `[pixel][level-1]`.
    pub fn mpm_template(&self, bin: usize, class: usize) -> &[f64] {
        let px = self.cfg.pixels() * usize::from(self.cfg.n_levels);
        let t = bin * self.cfg.class_names.len() + class;
        &self.mpm[t * px..(t + 1) * px]
    }
}
