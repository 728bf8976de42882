//! A measurement set: each measurement validated, gated and fused on its own, one
//! reset at the end, the report.

use super::*;

impl<const H: usize> Mekf<H> {
    /// Fuse a set of measurements (Murrell's sequential method, thesis §V.C): each
    /// measurement on its own — validated, gated and fused or refused independently of
    /// the others — with the error-state correction `δx` accumulated over the set and
    /// one reset at its end (`q ← q ⊗ δq(δα)`, `β ← β + δβ`).
    ///
    /// Per measurement, as PX4's EKF2 lays a fusion out: innovation
    /// `innov = ν₀ − H δx`, innovation covariance `S = H P Hᵀ + R`, NIS `innovᵀ S⁻¹ innov`
    /// and test ratio `NIS / gate` (χ²(3) for the star tracker, χ²(2) for a vector
    /// sensor, at [`FilterConfig::gate_probability`]), gain `K = P Hᵀ S⁻¹`,
    /// covariance update (module docs), status record. The residuals `ν₀`:
    ///
    /// - star tracker: `2·vec(δq)/δq4`, `δq = q̂⁻¹ ⊗ q_C⁻¹ ⊗ q_meas` (the Gibbs form, which
    ///   the reset undoes exactly at any angle, so a 30° error goes in one update),
    ///   `H = [I 0]`, `R = (C A(q̂))ᵀ diag(σ²) (C A(q̂))` — the tracker's per-axis noise
    ///   in ECI axes;
    /// - vector sensor `i`: `b_I = A(q̂)ᵀ Mᵢᵀ b` and `ν = 2 (b_I − r c)/(1 + c)`,
    ///   `c = r·b_I` (the tangent-plane residual of length `2 tan(angle/2)`), projected
    ///   on `t₁ = r × e_k` and `t₂ = r × t₁` (`e_k` the axis least aligned with `r`; both
    ///   of length `L = √(1 − r_k²)`), `H_α` rows `tⱼ × r`,
    ///   `R = (σ² + ¼ tr P_αα (tr P_αα − rᵀ P_αα r)) L² I`: the second term is the
    ///   variance scale of the second-order error `½ δα × (δα × r)`, whose tangent
    ///   part has length `½ |δα| |δα × r|`, so a poorly known attitude does not
    ///   collapse P around a wrong answer. Uncertainty about `r` itself moves no
    ///   reading and adds nothing (docs/filter.md, "The vector sensors' second-order
    ///   term", has the measurement that chose this form).
    ///
    /// Late measurements (older than a quarter step, up to
    /// [`FilterConfig::max_latency_s`]) are fused at their epoch with their exact
    /// correlation to the current state (module docs).
    ///
    /// `Err` only for an uninitialised filter or a set of more than [`MAX_SET`]; every
    /// other problem is a per-measurement [`Outcome`]. A numerical failure takes the
    /// recovery path (covariance reset, [`Health::reinit_requested`]); so do
    /// [`FilterConfig::divergence_gated_in_row`] sets in a row in which every
    /// measurement was gated.
    ///
    /// The report is the filter's own ([`Mekf::last_report`]), lent out rather than
    /// returned by value: a report is [`MAX_SET`] statuses, and building and copying one
    /// per call cost more than the star-tracker update itself on a Cortex-M4F
    /// (BENCHMARKS.md).
    pub fn update(&mut self, set: &[Measurement]) -> Result<&UpdateReport, FilterError> {
        self.fuse_set(set)?;
        Ok(&self.report)
    }

    /// What the last [`Mekf::update`] did (empty before the first, and after one that
    /// returned `Err`).
    #[must_use]
    pub fn last_report(&self) -> &UpdateReport {
        &self.report
    }

    fn fuse_set(&mut self, set: &[Measurement]) -> Result<(), FilterError> {
        let report = &mut self.report;
        report.clear();
        if self.state.is_none() {
            return Err(FilterError::NotInitialised);
        }
        if set.len() > MAX_SET {
            return Err(FilterError::SetTooLarge);
        }
        let mut dx = [0.0f32; 6];
        let mut any = false;
        let mut last_gated = None;
        for m in set {
            let sensor = m.sensor();
            let fused = match m {
                Measurement::Star(s) => self.fuse_star(s, &mut dx, any),
                Measurement::Vector(v) => self.fuse_vector(v, &mut dx, any),
            };
            let status = match fused {
                Ok(s) => s,
                Err(e) => FusionStatus::invalid(sensor, e),
            };
            let mut recovery = None;
            match status.outcome {
                Outcome::Fused { .. } => {
                    any = true;
                    if let Some(st) = self.state.as_mut()
                        && let Err(cause) =
                            condition(&mut st.p, &self.cfg.p_floor, &mut self.health)
                    {
                        recovery = Some(cause);
                    }
                }
                Outcome::Invalid(FilterError::Numerical) => {
                    recovery = Some(RecoveryCause::NotPositiveDefinite);
                }
                _ => {}
            }
            if let Some(h) = self.health.sensor_mut(sensor)
                && count(h, &status)
            {
                last_gated = Some(sensor);
            }
            if let (Some(cause), Some(st)) = (recovery, self.state.as_mut()) {
                // Corrections computed with the failed covariance are dropped (the
                // recovery drops the gyro-calibration terms' own).
                dx = [0.0; 6];
                any = false;
                recover(st, &mut self.cal, &self.cfg, &mut self.health, cause);
            }
            self.report.push(status);
        }
        self.close_set(&dx, any, last_gated);
        Ok(())
    }

    /// The end of a set: the reset (when anything fused), the divergence count, trace P.
    #[inline(always)]
    fn close_set(&mut self, dx: &[f32; 6], any: bool, last_gated: Option<SensorId>) {
        if let Some(st) = self.state.as_mut() {
            if any {
                reset(st, dx);
                if self.cal.on() {
                    self.cal.apply();
                }
                if st.q.is_finite()
                    && st.bias.iter().all(|c| c.is_finite())
                    && cov_finite(&st.p)
                    && (!self.cal.on() || self.cal.is_finite())
                {
                    self.health.resets = self.health.resets.wrapping_add(1);
                } else {
                    // Unreachable with finite P and innovations; kept so no input can
                    // leave a NaN state.
                    recover(
                        st,
                        &mut self.cal,
                        &self.cfg,
                        &mut self.health,
                        RecoveryCause::NonFinite,
                    );
                }
            }
            // Divergence: sets in a row in which measurements came and every one was
            // gated — the estimate has left all of its sensors.
            if self.report.fused > 0 {
                self.health.gated_sets_in_row = 0;
            } else if let Some(sensor) = last_gated {
                self.health.gated_sets_in_row = self.health.gated_sets_in_row.saturating_add(1);
                if self.health.gated_sets_in_row >= self.cfg.divergence_gated_in_row {
                    self.health.gated_sets_in_row = 0;
                    recover(
                        st,
                        &mut self.cal,
                        &self.cfg,
                        &mut self.health,
                        RecoveryCause::Divergence(sensor),
                    );
                }
            }
            self.health.trace_p = trace(&st.p);
        }
    }
}

/// A measurement's outcome in its sensor's counters; true when it was gated.
#[inline(always)]
fn count(h: &mut crate::types::SensorHealth, status: &FusionStatus) -> bool {
    match status.outcome {
        Outcome::Fused { test_ratio } => {
            h.fused = h.fused.wrapping_add(1);
            h.gated_in_row = 0;
            h.last_test_ratio = test_ratio;
            h.last_nis = status.nis;
            false
        }
        Outcome::Gated { test_ratio } => {
            h.gated = h.gated.wrapping_add(1);
            h.gated_in_row = h.gated_in_row.saturating_add(1);
            h.last_test_ratio = test_ratio;
            h.last_nis = status.nis;
            true
        }
        Outcome::Invalid(_) => {
            h.invalid = h.invalid.wrapping_add(1);
            false
        }
    }
}

/// What a fusion kernel found: NIS, diag S, and — when the gate passed, and the
/// covariance was updated in place — the state correction.
pub(super) struct KernelOut {
    pub(super) nis: f32,
    pub(super) s_diag: [f32; 3],
    pub(super) correction: Option<[f32; 6]>,
}

/// `S⁻¹` and `S⁻¹ ν` of a fusion (2 × 2 and 2 for a vector sensor, zero beyond), which
/// a kernel hands out only when the gyro-calibration states ask for them.
pub(super) struct Gain {
    pub(super) s_inv: Mat3,
    pub(super) w: Vec3,
}

impl KernelOut {
    /// Fused or gated, with the test ratio against `gate`.
    pub(super) fn outcome(&self, gate: f32) -> Outcome {
        let test_ratio = self.nis / gate;
        if self.correction.is_some() {
            Outcome::Fused { test_ratio }
        } else {
            Outcome::Gated { test_ratio }
        }
    }
}

/// Keep a strong fusion for the late windows ([`StrongFusions`]).
#[inline(never)]
fn track_fusion(
    (st, fusions): (&mut State, &mut StrongFusions),
    cfg: &FilterConfig,
    before: &Mat3,
) {
    if StrongFusions::is_strong(before, &st.p.a) {
        let horizon_us = (cfg.max_latency_s * 1e6) as u64;
        if let Some(t) = fusions.record(st.t_us, (before, &st.p.a), horizon_us) {
            st.t_settled_us = st.t_settled_us.max(t);
        }
    }
}

/// A fusion kernel: on the (windowed) covariance and the consider cross-covariance,
/// handing out its gain when asked, with a late measurement's `E`.
pub(super) trait Kernel:
    FnOnce(
    &mut Cov,
    &mut Consider,
    Option<&mut Option<Gain>>,
    Option<&Mat3>,
) -> Result<KernelOut, FilterError>
{
}

impl<F> Kernel for F where
    F: FnOnce(
        &mut Cov,
        &mut Consider,
        Option<&mut Option<Gain>>,
        Option<&Mat3>,
    ) -> Result<KernelOut, FilterError>
{
}

/// The kernel on P, or on `P − D` for a late measurement ([`with_window`]), and the
/// gyro-calibration states' share of the fusion.
#[inline(always)]
fn run_kernel(
    (st, cal): (&mut State, &mut GyroCal),
    (q_w, e): (Option<&Cov>, Option<&Mat3>),
    (rows, n_corr): (Rows<'_>, usize),
    kernel: impl Kernel,
) -> Result<KernelOut, FilterError> {
    // With gyro-calibration states, `P Hᵀ` of the covariance the kernel updates, and
    // its gain.
    if cal.on() {
        let mut pht = None;
        let mut gain = None;
        let out = with_window(&mut st.p, &mut st.x, q_w, |p, x| {
            pht = Some(GyroCal::pht(p, x, n_corr, &rows));
            kernel(p, x, Some(&mut gain), e)
        })?;
        if let (Some(pht), Some(g)) = (&pht, &gain) {
            cal.fused((&rows, n_corr), pht, &g.s_inv, &g.w);
        }
        Ok(out)
    } else {
        with_window(&mut st.p, &mut st.x, q_w, |p, x| kernel(p, x, None, e))
    }
}

/// One fusion on the state: the kernel on P (or, for a late measurement, on `P − D`
/// with `E` in its innovation covariance, [`window_noise`]); when it fused, the
/// correction is added to the set's `dx`, a strong fusion is kept for later windows
/// (or, until the first late measurement, the settle time moves to now), and a late
/// fusion — whose change of coordinates can lose
/// definiteness in f32 when many late solutions meet a bias still degrees per second
/// uncertain — is checked positive definite (`Err(Numerical)` sends the caller down
/// the recovery path). Inlined into both callers, as the code it replaced was.
#[inline(always)]
pub(super) fn fuse(
    (st, cal, fusions): (&mut State, &mut GyroCal, &mut StrongFusions),
    (cfg, win, rows, n_corr): (&FilterConfig, Option<&Window>, Rows<'_>, usize),
    dx: &mut [f32; 6],
    kernel: impl Kernel,
) -> Result<KernelOut, FilterError> {
    // `P_αα` before, kept only once a late measurement has been seen.
    let before = fusions.tracking().then_some(st.p.a);
    let noise = win.map(|w| window_noise(w, cfg, st, fusions));
    let window = noise
        .as_ref()
        .map_or((None, None), |n| (Some(&n.d), n.e.as_ref()));
    let out = run_kernel((st, cal), window, (rows, n_corr), kernel)?;
    if let Some(corr) = out.correction {
        match &before {
            Some(before) => track_fusion((st, fusions), cfg, before),
            None => {
                st.t_settled_us = st.t_us;
                if win.is_some() {
                    fusions.start_tracking();
                }
            }
        }
        if win.is_some() && !cov_positive_definite(&st.p) {
            return Err(FilterError::Numerical);
        }
        for (x, c) in dx.iter_mut().zip(corr.iter()) {
            *x += c;
        }
    }
    Ok(out)
}
