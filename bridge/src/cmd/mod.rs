//! One module per `serocs` subcommand.

pub(crate) mod arg;
pub(crate) mod experiment;
pub(crate) mod predict_eval;
pub(crate) mod replay;
pub(crate) mod run;
pub(crate) mod sim_controller;
pub(crate) mod train;
