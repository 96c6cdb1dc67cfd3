//! The discrete hidden Markov model: score, decode, fit (and, in the modified model, generate).
//!
//! One model type, [`Hmm`], and small functions over it, as in hmmlearn: [`score`] (log P(O)),
//! [`posteriors`] (gamma), [`decode`] (Viterbi), [`fit`] (multi-sequence Baum-Welch), plus the
//! left-right initialisation [`Hmm::left_right`] of METHOD.md step 4. Everything is f64; the
//! forward-backward recursions are scaled and Viterbi runs in log space, so long sequences never
//! underflow. Bad input (a symbol out of range, a sequence the model cannot produce) is an error,
//! never a NaN or -inf.

mod baum_welch;
mod forward_backward;
mod init;
mod model;
mod score;
mod viterbi;

pub use baum_welch::{FitError, FitOptions, FitReport, FitWorkspace, fit, fit_with};
pub use forward_backward::ScoreError;
pub use model::{Hmm, ModelError, ROW_SUM_TOLERANCE};
pub use score::{Posteriors, posteriors, score};
pub use viterbi::decode;
