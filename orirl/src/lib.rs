//! ORIRL: max-margin Observational Repeated Inverse Reinforcement Learning (thesis ch. 4) for the
//! `prehab-rsi` session MDP (SPEC §3). Pure library: no HTTP, database or async runtime.
#![forbid(unsafe_code)]
#![warn(missing_docs)]
