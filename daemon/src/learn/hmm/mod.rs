//! The discrete hidden Markov model: score, decode, fit (and, in the modified model, generate).
