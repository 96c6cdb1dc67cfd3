//! The discrete HMM, as in hmmlearn one type and small functions over it: [`score`], [`posteriors`],
//! [`decode`] (Viterbi), [`fit`] (Baum-Welch) and [`Hmm::left_right`]. Scaled recursions and a
//! log-space Viterbi never underflow; bad input is an error, never a NaN or -inf.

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
