//! A first-order low-pass filter, `H(s) = 1 / (1 + s / w_c)`, discretised exactly for an input
//! held constant over each period (zero-order hold): `y_k = a y_{k-1} + (1 - a) u_k`, with
//! `a = exp(-w_c h)`. Exact for any period `h`, stable for any cutoff, and a cutoff of `+inf`
//! (`a = 0`) passes the input through unchanged.

/// The cutoff of a first-order low-pass and its coefficient cached for the last period seen.
/// The filter's state (its last output, one per channel) is kept by the caller.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LowPass {
    /// Cutoff angular frequency `w_c`, rad/s (`+inf`: no filtering).
    omega: f64,
    /// The period the cached coefficient was computed for, s.
    period: f64,
    /// `exp(-w_c * period)`.
    a: f64,
}

impl LowPass {
    /// A filter with cutoff `cutoff_hz` (> 0; `f64::INFINITY` for none). A cutoff that is not
    /// positive is treated as no filtering: validate it in the configuration, not here.
    pub fn new(cutoff_hz: f64) -> LowPass {
        let omega = if cutoff_hz > 0.0 {
            2.0 * std::f64::consts::PI * cutoff_hz
        } else {
            f64::INFINITY
        };
        LowPass {
            omega,
            period: f64::NAN,
            a: 0.0,
        }
    }

    /// The coefficient `a = exp(-w_c h)` for period `h` (cached while `h` does not change).
    /// A period that is not positive and finite gives `a = 1`: no time passed, the output holds.
    pub fn coefficient(&mut self, period: f64) -> f64 {
        if period != self.period {
            self.period = period;
            self.a = if period > 0.0 && period.is_finite() {
                (-self.omega * period).exp()
            } else {
                1.0
            };
        }
        self.a
    }

    /// One step for one channel: the new output from the previous output `y` and the input `u`
    /// held over the period whose coefficient is `a` (from [`LowPass::coefficient`]).
    #[inline]
    pub fn step(a: f64, y: f64, u: f64) -> f64 {
        a * y + (1.0 - a) * u
    }
}
