//! The integration tests of the learner, one binary: each module is one former test file.

mod hmm_golden;
mod hmm_model;
mod hmm_props;
mod learn_accuracy;
mod learn_bad_input;
mod learn_baseline;
mod learn_human;
mod learn_props;
mod learn_skill;
mod learn_timing;
mod python_demo_csv;
