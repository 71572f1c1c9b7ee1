//! The additive model of region effects, `mean_c = mu + sum_r beta_r x_cr + e_c`, fitted on the
//! configuration means: what the design identifies (its rank, and for every region whether its
//! centred effect is estimable or which regions it is aliased with), the variance components
//! that weight the configurations (seed-to-seed and configuration-to-configuration), and the
//! weighted least-squares fit through the pseudo-inverse, so that nothing the design cannot
//! separate is split by a ridge.
//!
//! A configuration mean has variance `tau^2 + sigma^2 / n_c` (`tau`: how far a configuration
//! lies off the additive model, `sigma`: seed-to-seed noise, `n_c` seeds), so configurations are
//! weighted by its inverse. The centred effect of region `r` is `beta_r - mean(beta)` over the
//! regions that vary (present in some configurations and absent from others); it is estimable
//! when the design's null space does not move it.

use crate::stats::{self, PseudoInverse};
use serde::Serialize;
use tactile_core::TactileConfig;
use tactile_core::regions::REGION_COUNT;

/// Runs grouped by configuration (sorted by configuration id, deterministic).
#[derive(Debug, Clone)]
pub(crate) struct Groups {
    /// The distinct configurations.
    pub configs: Vec<TactileConfig>,
    /// The scores of each, in seed order.
    pub scores: Vec<Vec<f64>>,
}

impl Groups {
    /// Group observations `(config, seed, score)` by configuration.
    pub fn of<'a>(obs: impl IntoIterator<Item = (TactileConfig, u64, f64)> + 'a) -> Groups {
        let mut runs: Vec<(TactileConfig, u64, f64)> = obs.into_iter().collect();
        runs.sort_by(|a, b| a.0.cmp(&b.0).then(a.1.cmp(&b.1)));
        let mut configs: Vec<TactileConfig> = Vec::new();
        let mut scores: Vec<Vec<f64>> = Vec::new();
        for (c, _, s) in runs {
            if configs.last() != Some(&c) {
                configs.push(c);
                scores.push(Vec::new());
            }
            if let Some(last) = scores.last_mut() {
                last.push(s);
            }
        }
        Groups { configs, scores }
    }

    /// The mean score of every configuration.
    pub fn means(&self) -> Vec<f64> {
        self.scores.iter().map(|s| stats::mean(s)).collect()
    }
}

/// Whether the design can estimate a region's centred effect, and why not.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
#[serde(tag = "status", rename_all = "snake_case")]
pub enum RegionStatus {
    /// Estimable.
    Estimable,
    /// In no configuration.
    Absent,
    /// In every configuration (a fixed region): its effect is part of the intercept.
    InEvery,
    /// The design cannot separate it from these regions (for example, they always appear
    /// together): only a combination of their effects is estimable.
    Aliased {
        /// The regions it is aliased with.
        with: Vec<String>,
    },
}

impl RegionStatus {
    /// Why the effect is not estimable, in words (`None` when it is).
    pub fn reason(&self) -> Option<String> {
        match self {
            RegionStatus::Estimable => None,
            RegionStatus::Absent => Some("in no configuration".into()),
            RegionStatus::InEvery => Some("in every configuration (its effect is part of the intercept)".into()),
            RegionStatus::Aliased { with } if with.is_empty() => Some("aliased with the intercept".into()),
            RegionStatus::Aliased { with } => {
                Some(format!("aliased with {}: the design cannot separate them", with.join(", ")))
            }
        }
    }
}

/// The design's rows: an intercept and one indicator column per varying region.
#[derive(Debug, Clone)]
pub(crate) struct Design {
    /// The region of every column after the intercept.
    pub columns: Vec<usize>,
    /// One row per configuration, `1 + columns.len()` values.
    pub rows: Vec<Vec<f64>>,
}

impl Design {
    /// The design of `configs`: a column for every region present in some of them and absent
    /// from others.
    pub fn of(configs: &[TactileConfig]) -> Design {
        let columns: Vec<usize> = (0..REGION_COUNT)
            .filter(|&r| {
                let k = configs.iter().filter(|c| c.contains(r)).count();
                k > 0 && k < configs.len()
            })
            .collect();
        let rows = configs.iter().map(|c| Design::row_of(&columns, *c)).collect();
        Design { columns, rows }
    }

    /// The row of configuration `c` on `columns`.
    pub fn row_of(columns: &[usize], c: TactileConfig) -> Vec<f64> {
        std::iter::once(1.0).chain(columns.iter().map(|r| if c.contains(*r) { 1.0 } else { 0.0 })).collect()
    }

    /// Parameters (columns, the intercept included).
    pub fn width(&self) -> usize {
        self.columns.len() + 1
    }

    /// `Z^T W Z` with weights `w`.
    pub fn information(&self, w: &[f64]) -> Vec<f64> {
        let p = self.width();
        let mut m = vec![0.0; p * p];
        for (z, wc) in self.rows.iter().zip(w) {
            for i in 0..p {
                if z[i] == 0.0 {
                    continue;
                }
                for j in 0..p {
                    m[i * p + j] += wc * z[i] * z[j];
                }
            }
        }
        m
    }

    /// The contrast of region `r`'s centred effect (`beta_r - mean beta` over the columns), in
    /// parameter coordinates; `None` where `r` has no column.
    pub fn centred_contrast(&self, r: usize) -> Option<Vec<f64>> {
        let j = self.columns.iter().position(|c| *c == r)?;
        let m = self.columns.len() as f64;
        let mut c = vec![-1.0 / m; self.width()];
        c[0] = 0.0;
        c[j + 1] += 1.0;
        Some(c)
    }

    /// The contrast `beta_a - beta_b` in parameter coordinates.
    pub fn difference(&self, a: usize, b: usize) -> Option<Vec<f64>> {
        let ja = self.columns.iter().position(|c| *c == a)?;
        let jb = self.columns.iter().position(|c| *c == b)?;
        let mut c = vec![0.0; self.width()];
        c[ja + 1] = 1.0;
        c[jb + 1] = -1.0;
        Some(c)
    }
}

/// Relative size below which a contrast counts as untouched by the null space.
const ESTIMABLE_TOL: f64 = 1e-7;

/// The variance components of the configuration means.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct VarianceComponents {
    /// Seed-to-seed variance within a configuration (`None` without a configuration run twice).
    pub seed: Option<f64>,
    /// Variance of the configurations around the additive model beyond seed noise.
    pub config: f64,
}

/// The additive model fitted to the configuration means of some runs.
#[derive(Debug, Clone)]
pub(crate) struct Model {
    /// The design.
    pub design: Design,
    /// The configurations.
    pub configs: Vec<TactileConfig>,
    /// Their mean scores.
    pub means: Vec<f64>,
    /// Their weights (mean 1).
    pub weights: Vec<f64>,
    /// The pseudo-inverse of `Z^T W Z`, its rank and null space.
    pub info: PseudoInverse,
    /// `(Z^T W Z)^+ Z^T W`, row-major `width x configs`: coefficients from means.
    pub solve: Vec<f64>,
    /// The minimum-norm coefficients.
    pub coef: Vec<f64>,
    /// What the design identifies, per region.
    pub status: Vec<RegionStatus>,
    /// Per region, the contrast of its centred effect where estimable.
    pub contrasts: Vec<Option<Vec<f64>>>,
    /// Residual degrees of freedom at the configuration level (configurations minus rank).
    pub df: usize,
    /// Weighted residual variance per unit weight (NaN without degrees of freedom).
    pub phi: f64,
    /// The variance components behind the weights.
    pub components: VarianceComponents,
}

impl Model {
    /// Fit the model to the groups' runs.
    pub fn fit(g: &Groups) -> Model {
        let design = Design::of(&g.configs);
        let means = g.means();
        let n: Vec<f64> = g.scores.iter().map(|s| s.len() as f64).collect();
        // Unweighted first, for the variance components; then weighted by them.
        let flat = Model::weighted(&design, &g.configs, &means, vec![1.0; means.len()]);
        let components = variance_components(g, &flat);
        let weights = weights_of(&n, components);
        let mut model = Model::weighted(&design, &g.configs, &means, weights);
        model.components = components;
        model
    }

    /// The fit with given weights.
    fn weighted(design: &Design, configs: &[TactileConfig], means: &[f64], weights: Vec<f64>) -> Model {
        let p = design.width();
        let info = PseudoInverse::of(&design.information(&weights), p);
        let nc = means.len();
        let mut solve = vec![0.0; p * nc];
        for (c, (z, w)) in design.rows.iter().zip(&weights).enumerate() {
            let col = info.apply(z);
            for i in 0..p {
                solve[i * nc + c] = col[i] * w;
            }
        }
        let status = identification(design, &info, configs);
        let contrasts = (0..REGION_COUNT)
            .map(|r| if status[r] == RegionStatus::Estimable { design.centred_contrast(r) } else { None })
            .collect();
        let mut model = Model {
            design: design.clone(),
            configs: configs.to_vec(),
            means: means.to_vec(),
            weights,
            df: nc.saturating_sub(info.rank),
            info,
            solve,
            coef: Vec::new(),
            status,
            contrasts,
            phi: f64::NAN,
            components: VarianceComponents { seed: None, config: 0.0 },
        };
        model.coef = model.coef_of(means);
        model.phi = model.phi_of(means, &model.coef);
        model
    }

    /// Coefficients fitted to configuration means `y`.
    pub fn coef_of(&self, y: &[f64]) -> Vec<f64> {
        let nc = y.len();
        (0..self.design.width())
            .map(|i| self.solve[i * nc..(i + 1) * nc].iter().zip(y).map(|(a, b)| a * b).sum())
            .collect()
    }

    /// The fitted mean of every configuration.
    pub fn fitted(&self, coef: &[f64]) -> Vec<f64> {
        self.design.rows.iter().map(|z| dot(z, coef)).collect()
    }

    /// Weighted residual variance of means `y` around `coef` (NaN without degrees of freedom).
    pub fn phi_of(&self, y: &[f64], coef: &[f64]) -> f64 {
        if self.df == 0 {
            return f64::NAN;
        }
        let rss: f64 =
            self.design.rows.iter().zip(y).zip(&self.weights).map(|((z, yc), w)| w * (yc - dot(z, coef)).powi(2)).sum();
        rss / self.df as f64
    }

    /// Centred effects of `coef`, NaN where not estimable.
    pub fn effects(&self, coef: &[f64]) -> [f64; REGION_COUNT] {
        std::array::from_fn(|r| self.contrasts[r].as_ref().map_or(f64::NAN, |c| dot(c, coef)))
    }

    /// The design factor of a contrast: its standard error is `sqrt(phi)` times this.
    pub fn scale(&self, contrast: &[f64]) -> f64 {
        self.info.form(contrast, contrast).max(0.0).sqrt()
    }

    /// Is `contrast` estimable (untouched by the null space)?
    pub fn estimable(&self, contrast: &[f64]) -> bool {
        let p = self.design.width();
        let norm = contrast.iter().map(|v| v * v).sum::<f64>().sqrt().max(f64::MIN_POSITIVE);
        let moved: f64 = (0..p)
            .map(|i| (0..p).map(|j| self.info.null[i * p + j] * contrast[j]).sum::<f64>().powi(2))
            .sum::<f64>()
            .sqrt();
        moved <= ESTIMABLE_TOL * norm
    }

    /// The model's prediction for configuration `c`, where the design identifies it.
    pub fn predict(&self, c: TactileConfig) -> Option<f64> {
        let covered = c
            .indices()
            .into_iter()
            .all(|r| self.design.columns.contains(&r) || self.status[r] == RegionStatus::InEvery);
        let fixed_ok = (0..REGION_COUNT).filter(|r| self.status[*r] == RegionStatus::InEvery).all(|r| c.contains(r));
        let z = Design::row_of(&self.design.columns, c);
        (covered && fixed_ok && self.estimable(&z)).then(|| dot(&z, &self.coef))
    }

    /// The rank of the design (intercept included).
    pub fn rank(&self) -> usize {
        self.info.rank
    }

    /// Leverage of every configuration, `w_c z_c^T (Z^T W Z)^+ z_c`.
    pub fn leverages(&self) -> Vec<f64> {
        self.design.rows.iter().zip(&self.weights).map(|(z, w)| w * self.info.form(z, z)).collect()
    }
}

fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

/// Which centred effects the design identifies. A centred effect moves with a null vector `n`
/// of the design by `(Q n)_r`, where `Q` removes the mean over the columns (adding the same
/// amount to every region is invisible to centred effects); `B = Q P_null Q` collects those
/// moves, so region `r` is estimable when `B_rr = 0`, and is aliased with the regions `s`
/// where `B_rs != 0`.
fn identification(design: &Design, info: &PseudoInverse, configs: &[TactileConfig]) -> Vec<RegionStatus> {
    let p = design.width();
    let m = design.columns.len();
    let names: Vec<&str> = tactile_core::regions::names().collect();
    // Null projector restricted to the region columns, then centred on both sides.
    let block = |i: usize, j: usize| info.null[(i + 1) * p + (j + 1)];
    let row_mean: Vec<f64> = (0..m).map(|i| (0..m).map(|j| block(i, j)).sum::<f64>() / m.max(1) as f64).collect();
    let all_mean = row_mean.iter().sum::<f64>() / m.max(1) as f64;
    let b = |i: usize, j: usize| block(i, j) - row_mean[i] - row_mean[j] + all_mean;
    let mut status: Vec<RegionStatus> = (0..REGION_COUNT)
        .map(|r| {
            if !configs.is_empty() && configs.iter().all(|c| c.contains(r)) {
                RegionStatus::InEvery
            } else {
                RegionStatus::Absent
            }
        })
        .collect();
    for (i, &r) in design.columns.iter().enumerate() {
        status[r] = if b(i, i).abs() <= ESTIMABLE_TOL {
            RegionStatus::Estimable
        } else {
            let with = (0..m)
                .filter(|&j| j != i && b(i, j).abs() > ESTIMABLE_TOL)
                .map(|j| names[design.columns[j]].to_string())
                .collect();
            RegionStatus::Aliased { with }
        };
    }
    status
}

/// Seed-to-seed variance (pooled within configurations) and the configurations' variance around
/// the model beyond it: the unweighted residual variance of the means, less the seed share.
fn variance_components(g: &Groups, flat: &Model) -> VarianceComponents {
    let (mut ss, mut df) = (0.0, 0usize);
    for s in g.scores.iter().filter(|s| s.len() >= 2) {
        let m = stats::mean(s);
        ss += s.iter().map(|v| (v - m).powi(2)).sum::<f64>();
        df += s.len() - 1;
    }
    let seed = (df > 0).then(|| ss / df as f64);
    let inv_n = g.scores.iter().map(|s| 1.0 / s.len() as f64).sum::<f64>() / g.scores.len().max(1) as f64;
    let config = if flat.phi.is_finite() { (flat.phi - seed.unwrap_or(0.0) * inv_n).max(0.0) } else { 0.0 };
    VarianceComponents { seed, config }
}

/// Weights `1 / (tau^2 + sigma^2 / n_c)`, scaled to mean 1; equal without seed information,
/// proportional to the seeds where configurations sit on the model.
fn weights_of(n: &[f64], vc: VarianceComponents) -> Vec<f64> {
    let raw: Vec<f64> = match vc.seed {
        None => vec![1.0; n.len()],
        Some(s2) if vc.config + s2 <= 0.0 => n.to_vec(),
        Some(s2) => n.iter().map(|nc| 1.0 / (vc.config + s2 / nc)).collect(),
    };
    let mean = raw.iter().sum::<f64>() / raw.len().max(1) as f64;
    raw.iter().map(|w| w / mean).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cfg(names: &[&str]) -> TactileConfig {
        TactileConfig::from_names(names.iter().copied()).expect("known")
    }

    fn groups(list: &[(&[&str], f64)]) -> Groups {
        Groups::of(list.iter().enumerate().map(|(i, (n, s))| (cfg(n), i as u64, *s)))
    }

    #[test]
    fn regions_that_always_appear_together_are_aliased_not_split() {
        // FFdis and MFdis always together; the others vary freely.
        let g = groups(&[
            (&["FFdis", "MFdis", "RFdis"], 10.0),
            (&["FFdis", "MFdis", "LFdis"], 11.0),
            (&["RFdis", "LFdis", "THdis"], 7.0),
            (&["RFdis", "THdis", "THpalm"], 6.0),
            (&["LFdis", "THdis", "THpalm"], 8.0),
            (&["FFdis", "MFdis", "THpalm"], 9.5),
            (&["RFdis", "LFdis", "THpalm"], 7.5),
        ]);
        let m = Model::fit(&g);
        let i = |n: &str| tactile_core::regions::index_of(n).expect("region");
        assert_eq!(m.status[i("FFdis")], RegionStatus::Aliased { with: vec!["MFdis".into()] });
        assert_eq!(m.status[i("MFdis")], RegionStatus::Aliased { with: vec!["FFdis".into()] });
        for r in ["RFdis", "LFdis", "THdis", "THpalm"] {
            assert_eq!(m.status[i(r)], RegionStatus::Estimable, "{r}");
        }
        // Size 3 everywhere: 1 + 6 columns, less the fixed-size direction and the alias.
        assert_eq!(m.rank(), 5);
        assert_eq!(m.df, 2);
        assert!(m.effects(&m.coef)[i("FFdis")].is_nan());
    }

    #[test]
    fn fixed_size_designs_lose_one_rank_and_keep_centred_effects() {
        let g = groups(&[
            (&["FFdis", "MFdis"], 3.0),
            (&["MFdis", "RFdis"], 5.0),
            (&["FFdis", "RFdis"], 4.0),
            (&["FFdis", "LFdis"], 2.0),
            (&["LFdis", "RFdis"], 3.5),
        ]);
        let m = Model::fit(&g);
        // Four columns and an intercept; a constant size takes one rank away.
        assert_eq!((m.design.width(), m.rank(), m.df), (5, 4, 1));
        assert!(m.status.iter().filter(|s| **s == RegionStatus::Estimable).count() == 4);
        let e = m.effects(&m.coef);
        assert!(e.iter().filter(|v| v.is_finite()).sum::<f64>().abs() < 1e-9, "centred: {e:?}");
        // One configuration alone identifies nothing.
        let one = Model::fit(&groups(&[(&["FFdis", "MFdis"], 3.0)]));
        assert_eq!(one.design.columns.len(), 0);
        assert_eq!(one.rank(), 1);
    }

    #[test]
    fn seeds_and_configuration_noise_set_the_weights() {
        assert_eq!(weights_of(&[1.0, 3.0], VarianceComponents { seed: None, config: 1.0 }), vec![1.0, 1.0]);
        let w = weights_of(&[1.0, 3.0], VarianceComponents { seed: Some(3.0), config: 0.0 });
        assert!((w[1] / w[0] - 3.0).abs() < 1e-12);
        let w = weights_of(&[1.0, 3.0], VarianceComponents { seed: Some(3.0), config: 1.0 });
        assert!((w[1] / w[0] - 2.0).abs() < 1e-12, "1/(1+3) against 1/(1+1)");
    }
}
