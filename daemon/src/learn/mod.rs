//! The learner: demonstrations, trimming, Lloyd codebooks, key-points, the discrete HMM, the
//! modified HMM's auxiliary outputs, trajectory generation and the skill file.

pub mod hmm;
