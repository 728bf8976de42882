//! Late measurements: the window back to a measurement's epoch from the gyro history,
//! and the exact correlation through it (docs/filter.md, "Late measurements").

use super::*;

impl<const H: usize> Mekf<H> {
    /// The age of a tag, µs: 0 when on time (within a quarter step of the clock).
    pub(super) fn age_us(&self, st: &State, t_us: u64) -> Result<u64, FilterError> {
        if t_us > st.t_us.saturating_add(st.tol_us) {
            return Err(FilterError::FromTheFuture);
        }
        let age_us = st.t_us.saturating_sub(t_us);
        if age_us <= st.tol_us {
            return Ok(0);
        }
        if age_us > self.max_latency_us {
            return Err(FilterError::TooOld);
        }
        Ok(age_us)
    }

    /// The window back to a late measurement `age_us` old.
    pub(super) fn window(&self, st: &State, age_us: u64) -> Result<Window, FilterError> {
        let mut remaining = age_us;
        let mut delta = Quat::IDENTITY;
        let mut a_end = Mat3::identity();
        let mut v = Mat3::zeros();
        for step in self.history.iter().rev() {
            if remaining == 0 {
                break;
            }
            let span_us = u64::from(step.dt_us).min(remaining);
            let span = span_us as u32 as f32 * 1e-6;
            let omega = self.cal.correct(&(Vec3::from(step.gyro) - st.bias));
            delta = delta.mul(&propagate::increment(&omega, span));
            let a_start = delta.attitude_matrix();
            v += (a_end + a_start) * (0.5 * span);
            a_end = a_start;
            remaining -= span_us;
        }
        if remaining > 0 {
            return Err(FilterError::BeyondHistory);
        }
        Ok(Window {
            a_delta: a_end,
            delta,
            w: st.att.transpose() * v,
            age_s: age_us as u32 as f32 * 1e-6,
            age_us,
        })
    }
}

/// Most strong fusions one late window carries its noise through ([`StrongFusions`]).
pub(super) const MAX_STRONG_FUSIONS: usize = 8;

/// A fusion is strong when it takes more than this fraction off a diagonal term of
/// `P_αα`. A weaker one leaves the gyro noise of a window in P to within that fraction,
/// and the window's noise is carried past it unchanged (docs/filter.md, "Late
/// measurements").
pub(super) const STRONG_FUSION_FRACTION: f32 = 1e-3;

/// The last strong fusions, oldest first, each with its time and `M = P⁺_αα P_αα⁻¹`
/// (ECI axes): what the fusion did to the attitude error, and so to the window noise
/// still in it.
#[derive(Clone, Copy, Debug)]
pub(super) struct StrongFusions {
    t_us: [u64; MAX_STRONG_FUSIONS],
    m: [Mat3; MAX_STRONG_FUSIONS],
    /// Slot of the oldest entry.
    head: usize,
    len: usize,
    /// Whether fusions are kept: from the first late measurement on. Until then each
    /// fusion, of any strength, starts the windows afresh (`t_settled_us`), so the
    /// first late measurement sees only the noise since the last fusion, and a filter
    /// fed on time pays nothing.
    tracking: bool,
}

impl StrongFusions {
    pub(super) fn new() -> StrongFusions {
        StrongFusions {
            t_us: [0; MAX_STRONG_FUSIONS],
            m: [Mat3::zeros(); MAX_STRONG_FUSIONS],
            head: 0,
            len: 0,
            tracking: false,
        }
    }

    pub(super) fn tracking(&self) -> bool {
        self.tracking
    }

    pub(super) fn start_tracking(&mut self) {
        self.tracking = true;
    }

    /// Whether going from `before` to `after` is a strong fusion.
    #[inline(always)]
    pub(super) fn is_strong(before: &Mat3, after: &Mat3) -> bool {
        (0..3).any(|i| before[(i, i)] - after[(i, i)] > STRONG_FUSION_FRACTION * before[(i, i)])
    }

    /// Keep a strong fusion at `t_us` that took `P_αα` from `before` to `after` (a
    /// `before` that will not invert keeps `M = 0`: the window starts afresh there).
    /// With the list full the oldest goes; if it is younger than `horizon_us` a window
    /// may still reach back past it, and its time is returned: from then on such a
    /// window counts only the noise since it.
    pub(super) fn record(
        &mut self,
        t_us: u64,
        (before, after): (&Mat3, &Mat3),
        horizon_us: u64,
    ) -> Option<u64> {
        let mut settle = None;
        if self.len == MAX_STRONG_FUSIONS {
            let oldest = self.t_us[self.head];
            if oldest.saturating_add(horizon_us) > t_us {
                settle = Some(oldest);
            }
            self.head = (self.head + 1) % MAX_STRONG_FUSIONS;
            self.len -= 1;
        }
        let slot = (self.head + self.len) % MAX_STRONG_FUSIONS;
        self.t_us[slot] = t_us;
        self.m[slot] = spd_inverse3(before).map_or(Mat3::zeros(), |inv| after * inv);
        self.len += 1;
        settle
    }

    /// The entries after `t_us`, oldest first: (time, `M`).
    fn since(&self, t_us: u64) -> impl Iterator<Item = (u64, &Mat3)> {
        (0..self.len)
            .map(move |k| (self.head + k) % MAX_STRONG_FUSIONS)
            .filter(move |&i| self.t_us[i] > t_us)
            .map(move |i| (self.t_us[i], &self.m[i]))
    }
}

/// What a late measurement's window does to its update (module docs): `D`, the share
/// of the window's process noise `w` still in P as the current error's covariance with
/// it, symmetrised, so that the kernel runs on `P − D`; and `E = Q_w − D`, attitude
/// block, ECI axes, which the innovation's covariance gains (`None` when it is zero).
pub(super) struct WindowNoise {
    pub(super) d: Cov,
    pub(super) e: Option<Mat3>,
}

/// The window noise of a late measurement (module docs). The gyro's white noise
/// enters the window at `σ_v² Δt`; each strong fusion since its start maps the
/// current error's covariance with what has entered by `M = P⁺_αα P_αα⁻¹`, and a weak
/// one leaves it as it is. A reset or ceiling inside the window starts it there.
/// `P − D` need not be positive definite (after strong fusions the share of the
/// window's noise in P can exceed what the fusions left of the rest); the update it
/// feeds, `P − U S⁻¹ Uᵀ` with `S` including `E`, is, and [`fuse`] checks it.
#[inline(never)]
pub(super) fn window_noise(
    w: &Window,
    cfg: &FilterConfig,
    st: &State,
    fusions: &StrongFusions,
) -> WindowNoise {
    let g = cfg.gyro;
    let (sv2, su2) = (
        g.arw_rad_sqrt_s * g.arw_rad_sqrt_s,
        g.rrw_rad_s_sqrt_s * g.rrw_rad_s_sqrt_s,
    );
    let span = |from: u64, to: u64| to.saturating_sub(from) as u32 as f32 * 1e-6;
    let start_us = st.t_us.saturating_sub(w.age_us).max(st.t_settled_us);
    // C = Cov(δα(now), w_α): C ← M (C + σ_v² Δt I) at each strong fusion.
    let mut c = Mat3::zeros();
    let mut t_prev = start_us;
    let mut any = false;
    for (t, m) in fusions.since(start_us) {
        c = m * (c + Mat3::identity() * (sv2 * span(t_prev, t)));
        t_prev = t;
        any = true;
    }
    c += Mat3::identity() * (sv2 * span(t_prev, st.t_us));
    let t = span(start_us, st.t_us);
    let d_a = (c + c.transpose()) * 0.5;
    let e = any.then(|| Mat3::identity() * (sv2 * t) - d_a);
    let share = if w.age_s > 0.0 { t / w.age_s } else { 0.0 };
    WindowNoise {
        d: Cov {
            a: d_a + Mat3::identity() * (su2 * t * t * t / 3.0),
            b: w.w * (-0.5 * su2 * t * share),
            c: Mat3::identity() * (su2 * t),
        },
        e,
    }
}

/// Run `kernel` on P itself (on-time measurement), or on `P̃ = P − D` and set
/// `P = P̃⁺ + D` if it fused (late measurement). A gated or refused measurement
/// leaves P exactly as it was.
pub(super) fn with_window(
    p: &mut Cov,
    x: &mut Consider,
    q_w: Option<&Cov>,
    kernel: impl FnOnce(&mut Cov, &mut Consider) -> Result<KernelOut, FilterError>,
) -> Result<KernelOut, FilterError> {
    match q_w {
        None => kernel(p, x),
        Some(q) => {
            let mut pt = Cov {
                a: p.a - q.a,
                b: p.b - q.b,
                c: p.c - q.c,
            };
            let out = kernel(&mut pt, x)?;
            if out.correction.is_some() {
                *p = Cov {
                    a: pt.a + q.a,
                    b: pt.b + q.b,
                    c: pt.c + q.c,
                };
            }
            Ok(out)
        }
    }
}
